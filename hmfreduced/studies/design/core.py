"""The design entry point: :func:`design` optimises the damping vector on the closed forms; :class:`Design` is
its result, with both baselines, the regime's conditions at the design and the optimiser's report.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..._checks import check_int
from ..._io import finite_tree
from ...harmonic import conditions as regime_conditions
from ...params import Params
from .baselines import draws as random_draws
from .baselines import ranked_draws, uniform_baseline
from .constraints import bounds, equalities
from .optimise import METHODS, optimise, solve_1a
from .problem import DesignError, Problem, build
from .refined import refine as refine_value

__all__ = ["Design", "design", "DRAWS", "STARTS", "CURVE_POINTS"]

# Random feasible draws of the baseline, and starts of the optimiser (the best uniform damping and the best draws).
# Starts differ mostly in how many oscillators end at each level, which the exchange search then corrects: in the
# problems of docs/findings.md (Sect. 14) 2, 4 and 8 starts end at the same optimum.
DRAWS = 1000
STARTS = 4
# An objective whose gradient, projected on the feasible directions, times the damping range is below this
# fraction of the objective's size is constant under the constraints (e.g. w_1^F of (w1b1) at fixed <gamma>).
CONSTANT = 1e-9
# A baseline beating the design by more than this, relative, is reported (the optimiser resolves ~1e-12).
BEATEN = 1e-9
# Points of the closed-form curves w_n^X(gamma) stored with a design for its figure.
CURVE_POINTS = 100


@dataclass(frozen=True)
class Design:
    """An optimised damping vector and what the closed forms predict for it.

    Attributes
    ----------
    params : Params
        The model with the designed damping (``params.gamma``, shape (N,), index 0 = oscillator 1).
    regime, source, objective, sense : str
    S : tuple of int
        The set (paper numbering, n >= 2).
    constraints : dict
        bounds, mean, total, gamma1 ("fixed"/"free"), gamma1_bounds, sigma, conditions imposed.
    predicted : float
        The objective on the closed forms at the design.
    rates : dict of str -> ndarray, shape (N,)
        Closed-form w_Omega, w_Gamma, w_F at the design.
    baselines : dict
        "uniform" and "random": {"gamma": ndarray (N,), "predicted": float} or {"reason": str}; "random" also
        "feasible" (how many of the draws met the constraints) and "draws".
    conditions : dict
        :func:`hmfreduced.harmonic.conditions` at the design (second-order; 1a: the paper's).
    optimizer : dict
        Method, starts, how many were feasible, the spread of their optima, exchange solves, levels, wall time.
    curves : dict
        Closed-form w_n^X(gamma) of one oscillator of damping ``curves["gamma"]`` in the designed Omega-set.
    notes : tuple of str
    refined : dict or None
        The objective at the design on the second-order reduction solved by harmonic balance to convergence in the
        harmonics (:func:`.refined.refine`: "predicted", "H", "converged", "reason", "rates"), free of the closed
        forms' one-harmonic truncation; None when not computed (``design(..., refine=False)``).
    """

    params: Params
    regime: str
    source: str
    objective: str
    sense: str
    S: tuple
    constraints: dict
    predicted: float
    rates: dict
    baselines: dict
    conditions: dict
    optimizer: dict
    curves: dict
    notes: tuple = ()
    refined: dict | None = None

    @property
    def best_prediction(self) -> float:
        """The most accurate prediction of the objective: the refined one when it converged, else the closed forms'.

        Returns
        -------
        float
        """
        r = self.refined
        return float(r["predicted"]) if r is not None and r.get("converged") else self.predicted

    @property
    def gamma(self) -> np.ndarray:
        """The designed damping vector, shape (N,) (index 0 = oscillator 1).

        Returns
        -------
        ndarray, shape (N,)
        """
        return self.params.gamma

    def gain(self, baseline: str) -> float | None:
        """predicted / the baseline's prediction (None without that baseline).

        Parameters
        ----------
        baseline : {"uniform", "random"}

        Returns
        -------
        float or None
        """
        b = self.baselines.get(baseline, {})
        if "predicted" not in b or b["predicted"] == 0:
            return None
        return self.predicted / b["predicted"]

    def to_dict(self) -> dict:
        """JSON-ready (lists; None for non-finite numbers). ``gamma`` is what ``--gamma-file`` reads back.

        Returns
        -------
        dict
            The design's damping, statement, prediction, rates, baselines and gains, conditions, optimiser report
            (without its log), curves and notes.
        """
        return finite_tree({
            "gamma": self.gamma, "regime": self.regime, "source": self.source, "objective": self.objective,
            "sense": self.sense, "S": list(self.S), "constraints": self.constraints, "predicted": self.predicted,
            "params": self.params.to_dict(), "rates": self.rates, "baselines": self.baselines,
            "gains": {b: self.gain(b) for b in ("uniform", "random")}, "conditions": self.conditions,
            "optimizer": {k: v for k, v in self.optimizer.items() if k != "log"}, "curves": self.curves,
            "notes": list(self.notes), "refined": self.refined})

    def _refined_text(self) -> str:
        r = self.refined
        if r is None:
            return ""
        if not r.get("converged"):
            return f" (no refined value: {r.get('reason')})"
        return f" (harmonic balance, H = {r['H']}: {r['predicted']:.6g})"

    def __str__(self) -> str:
        g = self.gamma[1:]
        lines = [f"design: {self.sense} {self.objective}" + (f" of S = {list(self.S)}" if self.S else "")
                 + f", regime {self.regime} ({self.source} closed forms), N = {self.params.N}",
                 f"  predicted {self.predicted:.6g}{self._refined_text()}; gamma_1 = {self.gamma[0]:.6g}; "
                 f"Omega-set <gamma> = {g.mean():.6g}, sigma = {g.std():.4g}, range [{g.min():.4g}, {g.max():.4g}]"]
        if self.S:
            lines.append(f"  gamma_n in S: {', '.join(f'{self.gamma[n - 1]:.5g}' for n in self.S[:12])}"
                         + (" ..." if len(self.S) > 12 else ""))
        for b in ("uniform", "random"):
            d = self.baselines.get(b, {})
            lines.append(f"  baseline {b}: {d['predicted']:.6g} (design/baseline {self.gain(b):.6g})" if "predicted" in d
                         else f"  baseline {b}: none ({d.get('reason', '')})")
        o = self.optimizer
        lines.append(f"  optimiser: {o['method']}, {o.get('feasible', 1)}/{o.get('starts', 1)} starts feasible, "
                     f"spread of their optima {o.get('spread', 0):.2g}, {o.get('exchanges', 0)} exchange solves, "
                     f"{o['wall_time']:.2f} s")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _baselines(p: Problem, X: np.ndarray, ranked: np.ndarray, vals: np.ndarray, draws: int):
    """The random baseline (the best of the first ``draws`` draws) and the uniform one: (the record, the uniform
    baseline's point or None)."""
    mine = ranked < draws
    N = p.N
    if draws and mine.any():
        i = int(np.flatnonzero(mine)[0])
        out = {"random": {"gamma": p.gamma(X[ranked[i]])[:N], "predicted": float(vals[i]),
                          "feasible": int(mine.sum()), "draws": draws}}
    else:
        out = {"random": {"reason": "no random draw met the constraints" if draws else "no draws asked",
                          "feasible": 0, "draws": draws}}
    ub, ub_value = uniform_baseline(p)
    out["uniform"] = {"gamma": ub[:N], "predicted": ub_value} if ub is not None else {"reason": ub_value}
    return out, ub


def _set_scales(p: Problem, vals: np.ndarray, baselines: dict, points: list) -> None:
    """The objective's typical size over the draws (the optimiser works on O(1) numbers), and w_n^Omega's."""
    typical = np.abs(np.append(vals, [b["predicted"] for b in baselines.values() if "predicted" in b]))
    p.scale = float(np.median(typical)) if typical.size and np.median(typical) > 0 else 1.0
    if p.objective == "pattern" and points:
        w = [np.max(np.abs(p.evaluate(z)[1]["wn_Omega"].v)) for z in points]
        p.wscale = float(np.median(w)) if np.median(w) > 0 else 1.0


def _check_not_constant(p: Problem, points: list) -> None:
    """ValueError when the objective does not depend on the damping in any feasible direction."""
    if p.objective == "pattern" or not points:
        return
    for z in points:
        grad = p.xgrad(p.objective_num(z).grad)
        A = p.xgrad(equalities(p, z)[1])
        proj = grad - A.T @ np.linalg.lstsq(A @ A.T, A @ grad, rcond=None)[0] if A.size else grad
        if np.linalg.norm(proj) * (p.hi - p.lo) > CONSTANT * max(abs(float(p.value(z))), p.scale):
            return
    raise ValueError(f"objective {p.objective!r} is constant in regime {p.regime} ({p.source} closed forms) under these "
                     f"constraints: it does not depend on the damping in any feasible direction")


def _result(p: Problem, x: np.ndarray, info: dict, baselines: dict, gamma1: str, refine: bool) -> Design:
    """The :class:`Design` of the optimiser's vector x (full layout), with its refined prediction if asked."""
    z = p.gamma(np.clip(x, *bounds(p)))
    newp = p.params.replace(gamma=z[:p.N])
    pred = float(p.value(z))
    st, r = p.evaluate(z)
    rates = {f"w_{k}": np.concatenate([[r[f"w1_{k}"].v], r[f"wn_{k}"].v]) for k in ("Omega", "Gamma", "F")}
    grid = np.geomspace(p.lo, p.hi, CURVE_POINTS)
    curves = {"gamma": grid, **{f"w_{k}": v for k, v in p.forms.curves(st, grid).items()}}
    conds = regime_conditions(newp, p.regime, source="second-order" if p.regime != "1a" else "paper")
    notes = list(p.notes)
    for b, d in baselines.items():
        if "predicted" in d and p.better(d["predicted"], pred) and abs(d["predicted"] - pred) > BEATEN * abs(pred):
            notes.append(f"the {b} baseline ({d['predicted']:.6g}) beats the optimiser's design ({pred:.6g})")
    constraints = {"bounds": [p.lo, p.hi], "mean": p.mean, "total": p.total, "gamma1": gamma1,
                   "gamma1_bounds": [p.g1_lo, p.g1_hi] if p.g1_free else None, "sigma": p.sigma,
                   "conditions": list(p.imposed)}
    refined = refine_value(newp, p.regime, p.objective, p.S) if refine else None
    return Design(newp, p.regime, p.source, p.objective, p.sense, p.S, constraints, pred, rates, baselines, conds, info,
                  curves, tuple(notes), refined)


def design(params: Params, regime: str, objective: str, S=None, *, sense: str = "max", bounds=None,
           mean: float | None = None, total: float | None = None, gamma1: str = "fixed", gamma1_bounds=None,
           sigma: float | None = None, conditions: str = "default", source: str = "second-order",
           method: str = "SLSQP", starts: int = STARTS, draws: int = DRAWS, seed: int = 0, refine: bool = True) -> Design:
    """Optimise the damping vector for an objective under constraints, on the closed forms.

    Parameters
    ----------
    params : Params
        N, K, F and gamma_1 (kept when ``gamma1="fixed"``); its Omega-set damping is not used.
    regime : {"1a", "1b", "2"}
        The regime whose closed forms are optimised: Eqs. (35)/(36), (37)/(38), (39)/(40).
    objective : str
        One of :data:`~.objectives.OBJECTIVES`.
    S : sequence of int
        The set of Omega-set oscillators, n = 2..N (paper numbering); none for "absorb".
    sense : {"max", "min"}
    bounds : (lo, hi)
        Bounds on every gamma_n, n >= 2 (required), 0 < lo < hi.
    mean, total : float, optional
        A fixed <gamma> over the Omega-set, or a fixed sum Gamma over all N oscillators (not both).
    gamma1 : {"fixed", "free"}
    gamma1_bounds : (lo, hi), optional
        Bounds on a free gamma_1 (default ``bounds``), intersected with the regime's condition on gamma_1
        ((reg1) gamma_1 <= 0.1 F in 1a and 1b, F <= 0.1 gamma_1 in regime 2).
    sigma : float, optional
        A fixed sigma_gamma (population standard deviation over the Omega-set); not in 1a.
    conditions : {"default", "all", "none"}
        Which a-priori conditions of :func:`hmfreduced.harmonic.conditions` to impose (where they depend on the
        damping): all but :data:`~.conditions.EXCLUDED` (default), all, or none.
    source : {"second-order", "paper"}
        Closed forms optimised in 1b and 2 (1a: Eqs. (35)/(36)).
    method : {"SLSQP", "trust-constr"}
    starts : int
        Optimiser starts: the best uniform damping and the best random draws (then the exchange search).
    draws : int
        Random feasible draws of the baseline.
    seed : int
    refine : bool
        Also evaluate the design on the second-order reduction by harmonic balance (:func:`.refined.refine`,
        ~0.1 s at N = 100): :attr:`Design.refined`, the prediction :func:`~.verification.verify` judges.

    Returns
    -------
    Design

    Examples
    --------
    >>> import hmfreduced as h
    >>> p = h.Params.from_Kbar(12, 0.5, 100.0, h.draw_gamma(12, 0.2, 0.05, seed=1, gamma1=0.22))
    >>> d = design(p, "1b", "dissipate", (2,), mean=0.2, bounds=(0.02, 1.0), source="paper", draws=100)
    >>> round(float(d.gamma[1]), 6)          # the impedance match |Kbar - 1|
    0.5
    """
    t0 = time.perf_counter()
    p = build(params, regime, objective, S, sense=sense, bounds=bounds, mean=mean, total=total, gamma1=gamma1,
              gamma1_bounds=gamma1_bounds, sigma=sigma, conditions=conditions, source=source)
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    starts = check_int("starts", starts, minimum=1, maximum=10_000)
    draws = check_int("draws", draws, minimum=0, maximum=10**7)
    seed = check_int("seed", seed, minimum=0)
    X = random_draws(p, np.random.default_rng(seed), max(draws, starts))
    ranked, vals = ranked_draws(p, X)
    baselines, ub = _baselines(p, X, ranked, vals, draws)
    _set_scales(p, vals, baselines, [p.gamma(X[i]) for i in ranked[:50]])
    _check_not_constant(p, [p.gamma(X[i]) for i in ranked[:3]] + ([ub] if ub is not None else []))
    if regime == "1a":
        x, info = solve_1a(p)
    else:
        start_x = ([p.x_of(ub)] if ub is not None else []) + [X[i] for i in ranked[:starts]]
        if not start_x:
            raise DesignError("no feasible start: no random draw met the constraints and the regime's conditions; "
                              "relax them")
        x, info = optimise(p, start_x[:starts], method)
    info["wall_time"] = time.perf_counter() - t0
    return _result(p, x, info, baselines, gamma1, bool(refine))
