"""Harmonic-balance closed forms of the three regimes (Sosa & Zanette, Sects. III-IV).

Thin wrappers over the SymPy-generated code in :mod:`hmfreduced._generated` (written by
``python3 -m derivations.generate``; see derivations/REPORT.md for every formula's derivation and its
agreement with the paper). For a :class:`~hmfreduced.params.Params` and a regime:

* regime "1a" -- oscillator 1 and the Omega-set locked to the force: Phi, (eta1a), (epsr1a); rates
  (w1a1), (w1a);
* regime "1b" -- oscillator 1 entrained, the Omega-set precessing: (A1b), (nu1b), (etar1b), (eps1b); rates
  (w1b1), (w1b);
* regime "2" -- weak forcing, everything precessing: a_1, (A2), (nu2), (r), Theta_0; rates (w21), (w2).

``source`` chooses the formulas:

* ``"paper"`` (default, the lines of the paper's figures): the printed formulas. Quantities the paper does
  not print (Psi, psi_1, Theta_0) are then taken from the derivation.
* ``"derived"``: the derivation with the same ansatz carried consistently -- in 1a the exact locked state
  (sin eta = Gamma/F, sin(theta_1 - Theta) = <gamma>/k); in 1b the O(A^2) mean of eta and the
  -gamma_1 <eta'^2> part of w_1^Gamma; everywhere the k-coupling of the deviations that (mea) drops kept
  at its mean (stiffness Kbar + k cos(theta_1 - Theta)), so that every per-oscillator balance
  w_n^Omega + w_n^Gamma + w_n^F = 0 holds exactly.
* ``"consistent"``: "derived", with the deviations' common mode fixed by the definition of Theta (the
  correlation C = <(gamma_n - <gamma>) eps_n'> kept in their equation), so that sum_{n>=2} eps_n = 0 and
  sum_n w_n^Omega = 0 hold by construction; Theta as in "derived".
* ``"second-order"``: the O(sigma_gamma^2) reduction (derivations/second_order.py): C also in the equation
  of Theta, where it acts as the effective damping gamma_R + i gamma_I = <chi gamma>/<chi>,
  chi_n = 1/(Kd - 1 + i gamma_n) (Omega-set means over the actual dampings); consistent deviations;
  w_1^Omega = (N-1) <w_n^Gamma>, so all exact sum rules hold. In regime 1a both equal "derived": in the
  locked state C = 0 and the static response of the deviations is uniform.

A quantity a source does not define is taken from the next source of ``FALLBACK`` (said in ``notes``).

Rates are arrays of shape (N,), index 0 = oscillator 1 as in ``Params.gamma``. Per-oscillator
deviations (eps, eps_amp, eps_mean) have shape (N-1,), aligned with ``Params.gamma_omega`` (n = 2..N).
:func:`conditions` measures the a-priori hypotheses of each regime as ratios.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .._generated import regime1a as _g1a
from .._generated import regime1b as _g1b
from .._generated import regime2 as _g2
from .._io import finite_tree
from ..averaging import KINDS
from ..params import Params
from ..regimes import CLOSED_FORM_REGIMES

__all__ = ["closed_form", "check_domain", "DOMAIN", "REGIMES", "SOURCES", "RATE_KINDS", "HarmonicSolution", "solve",
           "regime_1a", "regime_1b", "regime_2", "conditions", "summary", "existence", "follow_reason", "MUCH_LESS",
           "LESS", "SMALL", "MEASURED"]

# the regimes with closed forms: those of the numerical classification except "other"
REGIMES = CLOSED_FORM_REGIMES
SOURCES = ("paper", "derived", "consistent", "second-order")
# where a source takes a quantity it does not define (the quantity is then identical, or not printed)
FALLBACK = {"paper": "derived", "consistent": "derived", "second-order": "consistent"}

# "a << b" is taken to hold when a/b <= MUCH_LESS: one decade, the separation the paper's own examples
# come closest to (e.g. Kbar/F = 0.1 in Fig. 2); a looser reading would call every O(1) ratio "small".
MUCH_LESS = 0.1
# "a < b" (strict inequalities of the paper, e.g. (reg1a) <gamma> < k) holds when a/b < LESS.
LESS = 1.0
# amplitudes, phases and frequencies the ansatz assumes small (eta, A, nu, a_1, eps_n, Theta_0): |x| <= SMALL.
SMALL = 0.1

_MODULES = {"1a": _g1a, "1b": _g1b, "2": _g2}
# the rates w_Omega, w_Gamma, w_F (Eq. rate); the generated code has one function per kind for oscillator 1
# (<source>_w1_<kind>) and one for the Omega-set (<source>_wn_<kind>), joined here into arrays of shape (N,)
RATE_KINDS = KINDS
# quantities of each regime: (name, per-oscillator?)
_QUANTITIES = {
    "1a": (("Phi", False), ("eta", False), ("eps", True)),
    "1b": (("A", False), ("nu", False), ("Psi", False), ("eta_mean", False), ("eta_amp", False), ("psi1", False),
           ("eps_amp", True), ("eps_mean", True)),
    "2": (("r", False), ("a1", False), ("A", False), ("nu", False), ("Theta0", False), ("eps_amp", True),
          ("eps_mean", True)),
}


def _check_regime(regime: str) -> str:
    if regime not in REGIMES:
        raise ValueError(f"unknown regime {regime!r}; expected one of " + ", ".join(repr(r) for r in REGIMES))
    return regime


def _check_source(source: str) -> str:
    if source not in SOURCES:
        raise ValueError(f"unknown source {source!r}; expected one of " + ", ".join(repr(s) for s in SOURCES))
    return source


def _function(mod, source: str, name: str):
    """The generated function of ``name`` for ``source``, following FALLBACK; (function, source used)."""
    src = source
    while True:
        fn = getattr(mod, f"{src.replace('-', '_')}_{name}", None)
        if fn is not None:
            return fn, src
        src = FALLBACK[src]


def _call(fn, values: dict):
    names = list(inspect.signature(fn).parameters)
    # float64 scalars, not Python floats: an overflow or a division by an underflowed zero at an extreme
    # parameter (<gamma> = 1e300 or 1e-300) gives inf/nan (a condition that does not hold) instead of raising
    with np.errstate(all="ignore"):
        return fn(**{n: np.float64(values[n]) if isinstance(values[n], float) else values[n] for n in names})


def _values(params: Params) -> dict:
    return {"N": params.N, "Kbar": params.Kbar, "k": params.k, "F": params.F, "gamma1": params.gamma1,
            "gamma_mean": params.gamma_mean, "gamma_n": params.gamma_omega}


@dataclass(frozen=True)
class HarmonicSolution:
    """Closed-form solution of one regime for one parameter set.

    Attributes
    ----------
    regime : {"1a", "1b", "2"}
    source : {"paper", "derived", "consistent", "second-order"}
    params : Params
    quantities : mapping
        Amplitudes, phases and frequencies of the regime (floats), and per-oscillator deviations
        (ndarray, shape (N-1,), aligned with ``params.gamma_omega``); also readable as attributes
        (``sol.A``, ``sol.nu`` ...).
    w_Omega, w_Gamma, w_F : ndarray, shape (N,)
        Rates of energy exchange with the Omega-set, by friction and with the force (n = 1) or
        oscillator 1 (n >= 2); index 0 is oscillator 1.
    status : mapping
        Agreement of each derived quantity with the paper (from the derivation).
    notes : tuple of str
    reason : str or None
        Why the regime's steady state does not exist here (a necessary condition fails, :func:`existence`, or the
        numerical harmonic balance found no solution); then every rate is NaN. Also in :func:`summary`'s JSON.
    hb : HBSolution or None
        The numerical harmonic-balance solution (``harmonic.solve(..., harmonics=H)``) with its Fourier
        coefficients; None for the closed forms.
    """

    regime: str
    source: str
    params: Params
    quantities: Mapping[str, Any]
    w_Omega: np.ndarray
    w_Gamma: np.ndarray
    w_F: np.ndarray
    status: Mapping[str, str] = field(default_factory=dict)
    notes: tuple = ()
    reason: str | None = None
    hb: Any = None

    def __getattr__(self, name: str):
        q = object.__getattribute__(self, "quantities")
        if name in q:
            return q[name]
        raise AttributeError(f"{type(self).__name__} of regime {self.regime} has no quantity {name!r}; "
                             f"available: {', '.join(q)}")

    @property
    def w(self) -> np.ndarray:
        """w_Omega + w_Gamma + w_F, shape (N,): zero in a stationary state (Eq. rate).

        Returns
        -------
        ndarray, shape (N,)
            The total rate of each oscillator, Eq. (7) (rate), index 0 oscillator 1 (NaN with ``reason``).
        """
        return self.w_Omega + self.w_Gamma + self.w_F

    def __str__(self) -> str:
        q = ", ".join(f"{k}={v:.4g}" for k, v in self.quantities.items() if np.ndim(v) == 0)
        return (f"HarmonicSolution(regime {self.regime}, {self.source}: {q}; w_1 = ({self.w_Omega[0]:.4g}, "
                f"{self.w_Gamma[0]:.4g}, {self.w_F[0]:.4g}); max |balance| = {np.nanmax(np.abs(self.w)):.2g})")


#: What a run's trajectory measures (:func:`hmfreduced.studies.measure.measure_amplitudes`) -> the closed-form
#: quantity of :func:`solve` that predicts it, per regime. The one map from measured to predicted names.
MEASURED = {
    "1a": {"eta": "eta", "Phi": "Phi", "eps": "eps"},
    "1b": {"eta": "eta_mean", "eta_amp": "eta_amp", "A": "A", "nu": "nu", "eps": "eps_amp"},
    "2": {"A": "A", "nu": "nu", "a1": "a1", "r": "r", "eps": "eps_amp"},
}

#: Parameters each regime's closed forms divide by: they are defined only where these are > 0.
DOMAIN = {"1a": ("K", "F"), "1b": ("F",), "2": ("K",)}


def closed_form(regime: str, name: str, *, source: str = "paper"):
    """The closed form ``name`` of ``regime`` and ``source`` as a vectorised function of plain arrays.

    ``f = closed_form("1b", "A")`` takes keyword arguments among N, Kbar, k, F, gamma1, gamma_mean
    (numbers or arrays that broadcast together: a grid of parameters in, an array out) and, for the
    per-oscillator forms and those that average over the Omega-set, gamma_n (the Omega-set's damping,
    shape (N-1,)); ``inspect.signature(f)`` lists what it takes. ``name`` is a quantity of
    ``solve(...).quantities`` ("A", "nu", "eta_mean", "a1", "r", "eps_amp", ...) or a rate
    "w1_Omega", "wn_Gamma", ... (oscillator 1, the Omega-set). The functions are the SymPy-generated
    code of :mod:`hmfreduced._generated` (derivations/REPORT.md lists each formula); outside a
    regime's domain (:data:`DOMAIN`) they return inf or nan.

    Parameters
    ----------
    regime : {"1a", "1b", "2"}
    name : str
        A quantity or rate of the regime (a ValueError lists the known names otherwise).
    source : {"paper", "derived", "consistent", "second-order"}
        Which version of the formula (:func:`solve`).

    Returns
    -------
    callable
        The generated function, taking the parameters as keyword arguments.
    """
    _check_regime(regime)
    _check_source(source)
    try:
        fn, _ = _function(_MODULES[regime], source, name)
    except KeyError:
        known = sorted({q for q, _ in _QUANTITIES[regime]} | {f"w1_{k}" for k in RATE_KINDS} |
                       {f"wn_{k}" for k in RATE_KINDS})
        raise ValueError(f"regime {regime} has no closed form {name!r}; known: {', '.join(known)}") from None
    return fn


def check_domain(params: Params, regime: str) -> None:
    """ValueError (one line) unless ``params`` is a Params inside the closed forms' domain of ``regime``.

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}
        Its closed forms need the parameters of :data:`DOMAIN` [regime] > 0.
    """
    if not isinstance(params, Params):
        raise ValueError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    _check_regime(regime)
    zero = [name for name in DOMAIN[regime] if not getattr(params, name) > 0]
    if zero:
        raise ValueError(f"the closed forms of regime {regime} are not defined at "
                         f"{' and '.join(f'{z} = 0' for z in zero)} (they divide by {' and '.join(zero)}); "
                         f"regime {regime} needs {' > 0 and '.join(zero)} > 0")


def solve(params: Params, regime: str, *, source: str = "paper") -> HarmonicSolution:
    """Closed-form amplitudes and rates of ``regime`` ("1a", "1b" or "2") for ``params``.

    ``source`` is one of SOURCES: the printed formulas ("paper"), the derivation carried consistently
    ("derived"), with the sum rules by construction ("consistent"), or the O(sigma_gamma^2) reduction
    ("second-order"); see the module docstring. Where a necessary condition of the regime fails
    (:func:`existence`; in regime 2 also :func:`follow_reason` of its nu) every rate is NaN and ``reason`` says
    why; quantities without a solution are NaN too (e.g. Phi when <gamma> > k): check :func:`conditions`.

    Parameters
    ----------
    params : Params
        Inside the regime's domain (:func:`check_domain`).
    regime : {"1a", "1b", "2"}
    source : {"paper", "derived", "consistent", "second-order"}

    Returns
    -------
    HarmonicSolution
        The regime's quantities, the rates w_Omega, w_Gamma, w_F of Eq. (7) (rate) for each oscillator (read-only
        arrays), the derivation's status, notes on substituted formulas, and ``reason``.
    """
    check_domain(params, regime)
    _check_source(source)
    mod = _MODULES[regime]
    vals = _values(params)
    N = params.N
    quantities, notes = {}, []
    for name, per_osc in _QUANTITIES[regime]:
        fn, used = _function(mod, source, name)
        if used != source:
            notes.append(f"{name} is not printed in the paper; its derived value is used" if source == "paper"
                         else f"{name} of {source!r} is that of {used!r}")
        v = _call(fn, vals)
        if per_osc:
            quantities[name] = np.broadcast_to(np.asarray(v, dtype=float), (N - 1,)).copy()
        else:
            quantities[name] = float(v)
    if regime == "2":
        quantities["rbar"] = 1.0 - quantities["r"]
    out = {}
    for kind in RATE_KINDS:
        arr = np.empty(N)
        arr[0] = float(_call(_function(mod, source, f"w1_{kind}")[0], vals))
        arr[1:] = _call(_function(mod, source, f"wn_{kind}")[0], vals)
        out[kind] = arr
    reason = existence(params, regime) or (follow_reason(params, quantities["nu"]) if regime == "2" else None)
    for arr in out.values():
        if reason is not None:
            arr[:] = np.nan
        arr.setflags(write=False)
    for v in quantities.values():
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    return HarmonicSolution(regime, source, params, MappingProxyType(quantities), out["Omega"], out["Gamma"],
                            out["F"], MappingProxyType(dict(mod.STATUS)), tuple(notes), reason)


def existence(params: Params, regime: str) -> str | None:
    """Why ``regime`` has no steady state at ``params``: a necessary condition of the two-body model (m1a)/(mna),
    Eqs. (13)/(14), fails.

    * 1a (the locked state): sin(theta_1 - Theta) = <gamma>/k <= 1 (reg1a) and sin(eta) = Gamma/F <= 1 (the force
      must supply the ensemble's friction Gamma at frequency 1, Eq. (eta1a));
    * 1b (oscillator 1 entrained): the mean of (m1a) at <theta_1'> = 1 needs gamma_1 <= F + Kbar;
    * 2: none a priori (:func:`follow_reason` checks a solution's nu).

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}

    Returns
    -------
    str or None
        The reason (one line, with the failing ratio), None when the conditions hold.
    """
    if regime == "1a":
        if not params.k > params.gamma_mean:
            ratio = params.gamma_mean / params.k if params.k > 0 else math.inf
            return f"no locked state: (reg1a) needs sin(theta_1 - Theta) = <gamma>/k <= 1, here <gamma>/k = {ratio:.4g}"
        if not params.F >= params.Gamma:
            return (f"no locked state: sin(eta) = Gamma/F <= 1 is needed, here Gamma/F = "
                    f"{params.Gamma / params.F if params.F > 0 else math.inf:.4g}")
    if regime == "1b" and not params.F + params.Kbar > params.gamma1:
        return (f"oscillator 1 cannot be entrained: the mean of (m1a) needs F + Kbar >= gamma_1, here "
                f"(F + Kbar)/gamma_1 = {(params.F + params.Kbar) / params.gamma1:.4g}")
    return None


def follow_reason(params: Params, nu: float) -> str | None:
    """Why a regime-2 state precessing at ``nu`` cannot exist: the mean of (mna), Eq. (14), <gamma> <Theta'> =
    k <sin(theta_1 - Theta)>, needs nu <gamma>/k <= 1 (the Omega-set follows oscillator 1).

    Parameters
    ----------
    params : Params
    nu : float

    Returns
    -------
    str or None
        The reason, None when the condition holds.
    """
    if params.k > 0 and math.isfinite(nu) and nu * params.gamma_mean / params.k > 1:
        return (f"nu <gamma>/k = {nu * params.gamma_mean / params.k:.4g} > 1: the Omega-set cannot follow oscillator 1 "
                f"(mean of (mna))")
    return None


def regime_1a(params: Params, *, source: str = "paper") -> HarmonicSolution:
    """Regime 1a: Phi, eta (eta1a), eps_n (epsr1a), rates (w1a1), (w1a).

    Parameters
    ----------
    params : Params
    source : {"paper", "derived", "consistent", "second-order"}

    Returns
    -------
    HarmonicSolution
        ``solve(params, "1a", source=source)``: eta by Eq. (21) (eta1a), eps_n by Eq. (22) (epsr1a), the rates
        by Eqs. (35) (w1a1) and (36) (w1a).
    """
    return solve(params, "1a", source=source)


def regime_1b(params: Params, *, source: str = "paper") -> HarmonicSolution:
    """Regime 1b: A (A1b), nu (nu1b), eta (etar1b), eps_n (eps1b), rates (w1b1), (w1b).

    Parameters
    ----------
    params : Params
    source : {"paper", "derived", "consistent", "second-order"}

    Returns
    -------
    HarmonicSolution
        ``solve(params, "1b", source=source)``: A by Eq. (25) (A1b), nu by Eq. (26) (nu1b), eta by Eq. (27)
        (etar1b), eps_n by Eq. (28) (eps1b), the rates by Eqs. (37) (w1b1) and (38) (w1b).
    """
    return solve(params, "1b", source=source)


def regime_2(params: Params, *, source: str = "paper") -> HarmonicSolution:
    """Regime 2: a_1, A (A2), nu (nu2), r (r), Theta_0, eps_n, rates (w21), (w2).

    Parameters
    ----------
    params : Params
    source : {"paper", "derived", "consistent", "second-order"}

    Returns
    -------
    HarmonicSolution
        ``solve(params, "2", source=source)``: a_1 by Eq. (31) (a1), A by Eq. (32) (A2), nu by Eq. (33) (nu2),
        r by Eq. (34) (r), the rates by Eqs. (39) (w21) and (40) (w2).
    """
    return solve(params, "2", source=source)


# ----------------------------------------------------------------------------------- conditions
def _cond(ratio: float, threshold: float, meaning: str, strict: bool = False) -> dict:
    ratio = float(ratio)
    holds = bool(math.isfinite(ratio) and (ratio < threshold if strict else ratio <= threshold))
    return {"ratio": ratio, "holds": holds, "meaning": meaning, "threshold": threshold}


def conditions(params: Params, regime: str, *, source: str = "paper") -> dict:
    """The a-priori hypotheses of ``regime`` as measures: {name: {"ratio", "holds", "meaning", "threshold"}}.

    "a << b" holds when a/b <= MUCH_LESS, "a < b" when a/b < LESS, and a quantity the ansatz assumes
    small when its modulus is <= SMALL. Common to all regimes: sigma_gamma/<gamma> (small dispersion,
    Sect. III) and k/Kbar = 1/(N-1) (Kbar >> k in (mea)). Regime 1: (reg1) Kbar/F, gamma_1/F; 1a: (reg1a)
    <gamma>/k, Gamma/F, eta, max|eps_n|; 1b: (reg1b) k/<gamma>, A, nu, eta mean and amplitude,
    max|eps_n| amplitude; 2: F/Kbar, F/gamma_1, a_1, A, nu, ``|Theta_0|`` = <gamma> nu/k, max|eps_n|.
    The solution-dependent measures use :func:`solve` with ``source``.

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}
    source : {"paper", "derived", "consistent", "second-order"}

    Returns
    -------
    dict
        For each condition's name a dict: "ratio" (float), "holds" (bool; False for a non-finite ratio),
        "meaning" (str) and "threshold" (float).
    """
    _check_regime(regime)
    p = params
    c = {
        "sigma_gamma/<gamma>": _cond(p.sigma_gamma / p.gamma_mean, MUCH_LESS,
                                     "small damping dispersion sigma_gamma << <gamma> (Sect. III)"),
        "k/Kbar": _cond(p.k / p.Kbar if p.Kbar > 0 else math.inf, MUCH_LESS,
                        "Kbar >> k, i.e. N >> 1: the k-coupling dropped in (mea)"),
    }
    sol = solve(p, regime, source=source)
    q = sol.quantities

    def maxabs(a):
        a = np.abs(np.asarray(a, dtype=float))
        return float(np.max(a)) if a.size else 0.0

    if regime in ("1a", "1b"):
        c["Kbar/F"] = _cond(p.Kbar / p.F if p.F > 0 else math.inf, MUCH_LESS, "(reg1) F >> Kbar")
        c["gamma1/F"] = _cond(p.gamma1 / p.F if p.F > 0 else math.inf, MUCH_LESS, "(reg1) F >> gamma_1")
    if regime == "1a":
        c["<gamma>/k"] = _cond(p.gamma_mean / p.k if p.k > 0 else math.inf, LESS,
                               "(reg1a) <gamma> < k: the Omega-set can lock (also necessary in the full model)",
                               strict=True)
        c["Gamma/F"] = _cond(p.Gamma / p.F if p.F > 0 else math.inf, LESS,
                             "sin(eta) = Gamma/F: a locked state needs Gamma < F", strict=True)
        c["eta"] = _cond(abs(q["eta"]), SMALL, "|eta| << 1 (Eq. theta1)")
        c["max|eps_n|"] = _cond(maxabs(q["eps"]), SMALL, "small deviations eps_n in the Omega-set")
    elif regime == "1b":
        c["k/<gamma>"] = _cond(p.k / p.gamma_mean, MUCH_LESS, "(reg1b) <gamma> >> k")
        c["A"] = _cond(q["A"], SMALL, "A << 1 (anz1)")
        c["nu"] = _cond(q["nu"], SMALL, "nu << 1 (anz1)")
        c["eta_mean"] = _cond(abs(q["eta_mean"]), SMALL, "|eta| << 1: mean of (etar1b)")
        c["eta_amp"] = _cond(q["eta_amp"], SMALL, "|eta| << 1: oscillation of (etar1b)")
        c["max|eps_n|"] = _cond(maxabs(q["eps_amp"]) + maxabs(q["eps_mean"]), SMALL,
                                "small deviations eps_n (eps1b)")
    else:
        c["F/Kbar"] = _cond(p.F / p.Kbar if p.Kbar > 0 else math.inf, MUCH_LESS, "regime 2: F << Kbar")
        c["F/gamma1"] = _cond(p.F / p.gamma1, MUCH_LESS, "regime 2: F << gamma_1")
        c["a1"] = _cond(q["a1"], SMALL, "a_1 << 1 (small oscillation of theta_1)")
        c["A"] = _cond(q["A"], SMALL, "A << 1 (A2)")
        c["nu"] = _cond(q["nu"], SMALL, "nu << 1 (nu2)")
        c["|Theta0|"] = _cond(abs(q["Theta0"]), SMALL, "small phase offset Theta_0 = -<gamma> nu/k of the Omega-set "
                              "behind oscillator 1 (> 1: the Omega-set cannot follow)")
        c["max|eps_n|"] = _cond(maxabs(q["eps_amp"]) + maxabs(q["eps_mean"]), SMALL, "small deviations eps_n")
    return c


def summary(params: Params, regime: str, *, source: str = "paper") -> dict:
    """JSON-ready summary: parameters, ``reason`` (None, or why the regime cannot exist here), quantities, the three
    rates (lists of N floats), balance, conditions.

    Non-finite numbers (a regime whose solution does not exist) become None.

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}
    source : {"paper", "derived", "consistent", "second-order"}

    Returns
    -------
    dict
        Keys regime, source, params, reason, quantities, w_Omega, w_Gamma, w_F, balance (their sum),
        conditions (:func:`conditions`), status and notes.
    """
    sol = solve(params, regime, source=source)
    return finite_tree({
        "regime": regime, "source": source, "params": params.to_dict(), "reason": sol.reason,
        "quantities": dict(sol.quantities),
        "w_Omega": sol.w_Omega, "w_Gamma": sol.w_Gamma, "w_F": sol.w_F, "balance": sol.w,
        "conditions": conditions(params, regime, source=source),
        "status": dict(sol.status), "notes": list(sol.notes),
    })
