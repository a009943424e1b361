"""A design problem: the objective, the constraints on the damping, and the variables the optimiser moves.

Constraints: bounds lo <= gamma_n <= hi on every Omega-set damping (n >= 2) and, when it is free, bounds on
gamma_1; a fixed <gamma> (``mean``) or a fixed sum Gamma = sum_{n=1}^N gamma_n (``total``); gamma_1 fixed at the
value of ``params`` or free; optionally a fixed sigma_gamma (the population standard deviation over the
Omega-set); and the a-priori conditions of the regime (:mod:`.conditions`) wherever they depend on the damping.

Variables. The Omega-set is described by a :class:`Layout`: values g_j, each shared by the oscillators of
``members[j]`` (all in S or all outside it). The damping vector is the layout of N - 1 values of one oscillator
each; the optimiser also works on layouts of a few levels (:mod:`.optimise`), on which the rates, the objective and
every constraint are the same functions of weighted means (:mod:`.forms`), and on *relaxed* layouts whose weights
are variables too (a mixture of levels: the weights of each group -- S, the rest -- sum to its size). A *point* is
z = (gamma_1, g_1..g_J, c_1..c_J); the optimiser's vector x holds the free entries of z: gamma_1 when it is free,
the values, and the weights when they are relaxed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..._checks import check_number
from ...harmonic import MUCH_LESS, check_domain
from ...harmonic import conditions as regime_conditions
from ...params import Params
from ...regimes import CLOSED_FORM_REGIMES
from .conditions import CONDITIONS, EXCLUDED, FEASIBILITY, GAMMA1_BOUND
from .forms import forms
from .objectives import OBJECTIVES, SENSES, parts, signs

__all__ = ["Layout", "Statement", "Problem", "build", "DesignError", "REGIMES", "SOURCES", "CONDITION_SETS", "FEASIBILITY"]

REGIMES = CLOSED_FORM_REGIMES
SOURCES = ("second-order", "paper")
CONDITION_SETS = ("default", "all", "none")


class DesignError(RuntimeError):
    """The optimiser found no feasible design (one line: why, and what to change)."""


@dataclass(frozen=True)
class Layout:
    """The Omega-set as values shared by groups of oscillators.

    Attributes
    ----------
    members : tuple of ndarray
        Per value, the Omega-set indices (0 = oscillator 2) of the oscillators sharing it.
    in_S : ndarray of bool, shape (J,)
        Whether the value's oscillators are in the set S.
    relaxed : bool
        The weights are variables (real numbers; ``members`` is then only the split of each group's oscillators).
    """

    members: tuple
    in_S: np.ndarray
    relaxed: bool = False

    @property
    def J(self) -> int:
        """The number of values (groups of oscillators).

        Returns
        -------
        int
        """
        return len(self.members)

    @property
    def counts(self) -> np.ndarray:
        """How many oscillators share each value.

        Returns
        -------
        ndarray of float, shape (J,)
        """
        return np.array([len(m) for m in self.members], dtype=float)

    @classmethod
    def full(cls, in_S: np.ndarray) -> Layout:
        """One value per oscillator.

        Parameters
        ----------
        in_S : ndarray of bool, shape (N - 1,)
            Whether each Omega-set oscillator (index 0 = oscillator 2) is in S.

        Returns
        -------
        Layout
            A layout with fixed weights whose value j is oscillator j + 2's own.
        """
        return cls(tuple(np.array([j]) for j in range(in_S.size)), np.asarray(in_S, dtype=bool))

    def expand(self, g: np.ndarray, m: int) -> np.ndarray:
        """The Omega-set's dampings, shape (m,), from the values ``g``.

        Parameters
        ----------
        g : ndarray, shape (J,)
            The layout's values.
        m : int
            The size of the Omega-set, N - 1.

        Returns
        -------
        ndarray, shape (m,)
            Each oscillator's damping, that of its value (index 0 = oscillator 2).
        """
        out = np.empty(m)
        for j, idx in enumerate(self.members):
            out[idx] = g[j]
        return out


@dataclass
class Statement:
    """A design problem as stated: the model, the regime and its closed forms, the objective and the constraints."""

    params: Params
    regime: str
    source: str
    objective: str
    sense: str
    S: tuple
    lo: float
    hi: float
    g1_free: bool
    g1_lo: float
    g1_hi: float
    mean: float | None
    total: float | None
    sigma: float | None
    imposed: tuple = ()
    notes: list = field(default_factory=list)
    forms: object = None

    @property
    def N(self) -> int:
        """The number of oscillators N, of ``params``.

        Returns
        -------
        int
        """
        return self.params.N

    @property
    def m(self) -> int:
        """The size of the Omega-set, N - 1.

        Returns
        -------
        int
        """
        return self.params.N - 1

    def better(self, a: float, b: float) -> bool:
        """Whether the objective value ``a`` is better than ``b`` in the problem's sense.

        Parameters
        ----------
        a, b : float
            Objective values.

        Returns
        -------
        bool
            ``a > b`` when the sense is "max", ``a < b`` when it is "min".
        """
        return a > b if self.sense == "max" else a < b


@dataclass
class Problem(Statement):
    """A validated design problem (built by :func:`build`) on one :class:`Layout` of its variables."""

    layout: Layout = None
    scale: float = 1.0       # the objective's typical size, by which the optimiser divides it
    wscale: float = 1.0      # the typical size of w_n^Omega (the pattern's margin)
    working: np.ndarray | None = None   # condition rows the optimiser carries (None: all)

    # ---- the layout and the variables
    @property
    def J(self) -> int:
        """The number of values of the problem's layout.

        Returns
        -------
        int
        """
        return self.layout.J

    @property
    def variables(self) -> np.ndarray:
        """Indices into the point z of the optimiser's variables.

        Returns
        -------
        ndarray of int, shape (n_var,)
            0 (gamma_1) when it is free, the values 1..J, and the weights J+1..2J on a relaxed layout.
        """
        J = self.J
        idx = [0] if self.g1_free else []
        return np.array(idx + list(range(1, 1 + J)) + (list(range(1 + J, 1 + 2 * J)) if self.layout.relaxed else []))

    @property
    def n_var(self) -> int:
        """The number of the optimiser's variables.

        Returns
        -------
        int
        """
        return self.variables.size

    def on(self, layout: Layout) -> Problem:
        """The same problem on another layout (no working set yet).

        Parameters
        ----------
        layout : Layout
            The new layout of the variables.

        Returns
        -------
        Problem
            A copy with ``layout`` and ``working=None`` (its own list of notes).
        """
        return replace(self, layout=layout, working=None, notes=list(self.notes))

    def gamma(self, x: np.ndarray) -> np.ndarray:
        """The point z (gamma_1, values, weights) of the optimiser's x (or of a batch of them, shape (B, n_var)).

        Parameters
        ----------
        x : ndarray, shape (n_var,) or (B, n_var)
            The optimiser's vector(s).

        Returns
        -------
        ndarray, shape (1 + 2J,) or (B, 1 + 2J)
            The point(s); the entries not in x are gamma_1 of ``params`` (when fixed) and the layout's counts
            (when the weights are fixed).
        """
        x = np.asarray(x, dtype=float)
        z = np.broadcast_to(np.concatenate([[self.params.gamma1], np.zeros(self.J), self.layout.counts]),
                            x.shape[:-1] + (1 + 2 * self.J,)).copy()
        z[..., self.variables] = x
        return z

    def x_of(self, z: np.ndarray) -> np.ndarray:
        """The optimiser's vector of a point (the inverse of :meth:`gamma`).

        Parameters
        ----------
        z : ndarray, shape (..., 1 + 2J)
            A point (gamma_1, values, weights) or a batch of them.

        Returns
        -------
        ndarray of float, shape (..., n_var)
        """
        return np.array(z[..., self.variables], dtype=float)

    def xgrad(self, grad: np.ndarray) -> np.ndarray:
        """The columns of a gradient or Jacobian over z that belong to the optimiser's variables.

        Parameters
        ----------
        grad : ndarray, shape (..., 1 + 2J)
            A gradient (or Jacobian, rows on the leading axes) with respect to the point z.

        Returns
        -------
        ndarray, shape (..., n_var)
        """
        return grad[..., self.variables]

    def point(self, gamma: np.ndarray) -> np.ndarray:
        """The point of a damping vector, shape (N,), on the full layout.

        Parameters
        ----------
        gamma : ndarray, shape (N,)
            The damping vector (index 0 = oscillator 1).

        Returns
        -------
        ndarray, shape (2N - 1,)
            (gamma_1, gamma_2..gamma_N, weights 1).
        """
        return np.concatenate([gamma, np.ones(self.m)])

    def expand(self, z: np.ndarray) -> np.ndarray:
        """The damping vector, shape (N,), of a point of a layout with integer weights.

        Parameters
        ----------
        z : ndarray, shape (1 + 2J,)
            A point (gamma_1, values, weights); the weights are those of the layout's members.

        Returns
        -------
        ndarray, shape (N,)
            The damping vector (index 0 = oscillator 1).
        """
        return np.concatenate([[z[0]], self.layout.expand(z[1:1 + self.J], self.m)])

    # ---- evaluation (a point, or a batch of them: shape (B, 1 + 2J), values only)
    def evaluate(self, z: np.ndarray):
        """The profile of the point z and its closed-form rates.

        Parameters
        ----------
        z : ndarray, shape (1 + 2J,) or (B, 1 + 2J)
            A point (gamma_1, values, weights) or a batch of them (values only, no gradients).

        Returns
        -------
        tuple of (Stats, dict)
            The profile (:meth:`.forms.Forms.stats`) and its rates (:meth:`.forms.Forms.rates`).
        """
        J = self.J
        st = self.forms.stats(z[..., 0], z[..., 1:1 + J], z[..., 1 + J:])
        return st, self.forms.rates(st)

    def value(self, z: np.ndarray):
        """The objective (a batch gives an array).

        Parameters
        ----------
        z : ndarray, shape (1 + 2J,) or (B, 1 + 2J)
            A point or a batch of points.

        Returns
        -------
        float or ndarray, shape (B,)
            The objective; for "pattern", the smallest signed w_n^Omega, min_n s_n w_n^Omega.
        """
        st, r = self.evaluate(z)
        if self.objective == "pattern":
            return np.min(signs(self.layout.in_S) * r["wn_Omega"].v, axis=-1)
        num, den = parts(self.objective, self.layout.in_S, r, st)
        return num.v / den.v if den is not None else num.v

    def objective_num(self, z: np.ndarray):
        """The scalar objective (not "pattern") with its gradient over z, for one point.

        Parameters
        ----------
        z : ndarray, shape (1 + 2J,)
            One point.

        Returns
        -------
        Num
            The objective's value and its gradient with respect to z.
        """
        st, r = self.evaluate(z)
        num, den = parts(self.objective, self.layout.in_S, r, st)
        return num / den if den is not None else num

# ---------------------------------------------------------------------------------------- building
def _interval(name: str, value) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi), got {value!r}") from None
    lo = check_number(f"{name} lower end", lo, positive=True)
    hi = check_number(f"{name} upper end", hi, positive=True)
    if not lo < hi:
        raise ValueError(f"{name} must have lo < hi, got ({lo:g}, {hi:g})")
    return lo, hi


def _check_set(S, N: int, objective: str) -> tuple:
    if S is None:
        S = ()
    if isinstance(S, (int, np.integer)) and not isinstance(S, bool):
        S = (S,)
    if isinstance(S, (str, bytes)):
        raise ValueError(f"S must hold oscillator numbers (integers n = 2..{N}), got {S!r}")
    try:
        items = list(S)
    except TypeError:
        raise ValueError(f"S must be a sequence of oscillator numbers n = 2..{N}, got {S!r}") from None
    for n in items:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
            raise ValueError(f"S must hold oscillator numbers (integers n = 2..{N}), got {n!r}")
        if int(n) == 1:
            raise ValueError(f"S holds oscillator 1: the set is of Omega-set oscillators n = 2..{N} (oscillator 1 is "
                             f"driven, not designed)")
        if not 2 <= int(n) <= N:
            raise ValueError(f"S holds oscillator {int(n)}, out of range: n = 2..{N}")
    out = [int(n) for n in items]
    dup = sorted({n for n in out if out.count(n) > 1})
    if dup:
        raise ValueError(f"S lists oscillator{'s' if len(dup) > 1 else ''} {', '.join(map(str, dup))} more than once")
    if objective == "absorb" and out:
        raise ValueError("objective 'absorb' is oscillator 1's w_1^F and takes no set S")
    if objective != "absorb" and not out:
        raise ValueError(f"objective {objective!r} needs a non-empty set S of oscillators n = 2..{N}")
    if objective == "pattern" and len(out) == N - 1:
        raise ValueError("objective 'pattern' needs at least one receiver outside S: the Omega-set as a whole "
                         "exchanges nothing in total, sum_{n>=2} w_n^Omega = 0 (an exact sum rule)")
    return tuple(sorted(out))


def _check_choices(params, regime, objective, sense, source, conditions) -> None:
    if regime not in REGIMES:
        raise ValueError(f"unknown regime {regime!r}; a design is made in regime {', '.join(REGIMES)}")
    check_domain(params, regime)
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; expected one of {', '.join(OBJECTIVES)}")
    if sense not in SENSES:
        raise ValueError(f"sense must be 'max' or 'min', got {sense!r}")
    if objective == "pattern" and sense != "max":
        raise ValueError("objective 'pattern' maximises the margin of the asked signs; sense 'min' is not defined")
    if source not in SOURCES:
        raise ValueError(f"unknown source {source!r}; expected one of {', '.join(SOURCES)}")
    if conditions not in CONDITION_SETS:
        raise ValueError(f"conditions must be 'default', 'all' or 'none', got {conditions!r}")
    if params.N < 3:
        raise ValueError(f"a design needs N >= 3 (an Omega-set of at least two oscillators), got N = {params.N}")


def _gamma1_bounds(params, regime, free, gamma1_bounds, bounds, conditions, notes) -> tuple[float, float]:
    """Bounds of a free gamma_1, intersected with the regime's condition on gamma_1 alone."""
    if gamma1_bounds is not None and not free:
        raise ValueError("gamma1_bounds applies to a free gamma_1: pass gamma1='free' as well")
    g1_lo, g1_hi = _interval("gamma1_bounds", gamma1_bounds) if gamma1_bounds is not None else bounds
    if not free or conditions == "none":
        return g1_lo, g1_hi
    name, side, factor = GAMMA1_BOUND[regime]
    edge = factor * params.F
    if side == "hi" and g1_hi > edge:
        g1_hi = edge
        notes.append(f"gamma_1 <= {g1_hi:.4g} ({name} <= {MUCH_LESS:g})")
    if side == "lo" and g1_lo < edge:
        g1_lo = edge
        notes.append(f"gamma_1 >= {g1_lo:.4g} ({name} <= {MUCH_LESS:g})")
    if not g1_lo < g1_hi:
        raise ValueError(f"contradictory constraints: a free gamma_1 must satisfy {name} <= {MUCH_LESS:g} (gamma_1 "
                         f"{'>=' if side == 'lo' else '<='} {edge:.4g}) in regime {regime}, outside its bounds; widen "
                         f"gamma1_bounds")
    return g1_lo, g1_hi


def _check_sums(params, regime, lo, hi, mean, total, sigma, g1_free, g1_lo, g1_hi):
    """The fixed mean, sum and sigma, checked against the bounds: (mean, total, sigma)."""
    if mean is not None and total is not None:
        raise ValueError("give a fixed mean <gamma> or a fixed sum Gamma, not both")
    if mean is not None:
        mean = check_number("mean", mean, positive=True)
        if not lo <= mean <= hi:
            raise ValueError(f"contradictory constraints: the bounds [{lo:g}, {hi:g}] cannot reach the mean "
                             f"<gamma> = {mean:g}")
    if total is not None:
        total = check_number("total", total, positive=True)
        m = params.N - 1
        tlo, thi = (g1_lo if g1_free else params.gamma1) + m * lo, (g1_hi if g1_free else params.gamma1) + m * hi
        if not tlo <= total <= thi:
            raise ValueError(f"contradictory constraints: the bounds cannot reach the sum Gamma = {total:g} "
                             f"(reachable: [{tlo:g}, {thi:g}] with gamma_1 {'free' if g1_free else 'fixed'})")
    if sigma is not None:
        sigma = check_number("sigma", sigma, nonnegative=True)
        if regime == "1a":
            raise ValueError("regime 1a is designed as a linear program (rates (w1a) are linear in the damping); "
                             "a fixed sigma_gamma is not a linear constraint")
        smax = math.sqrt((mean - lo) * (hi - mean)) if mean is not None else (hi - lo) / 2
        if sigma > smax:
            raise ValueError(f"contradictory constraints: sigma_gamma = {sigma:g} exceeds the largest spread the bounds "
                             f"[{lo:g}, {hi:g}] allow{' at this mean' if mean is not None else ''} ({smax:.4g})")
    return mean, total, sigma


def reference_point(p: Problem) -> np.ndarray:
    """A uniform point meeting the sum constraints: where the constraints fix <gamma>, gamma_1 or Gamma, every
    feasible point has this one's."""
    g1 = p.params.gamma1 if not p.g1_free else math.sqrt(p.g1_lo * p.g1_hi)
    if p.mean is not None:
        u = p.mean
    elif p.total is not None:
        if p.g1_free:
            g1 = min(max(p.total - p.m * math.sqrt(p.lo * p.hi), p.g1_lo), p.g1_hi)
        u = (p.total - g1) / p.m
    else:
        u = math.sqrt(p.lo * p.hi)
    return np.concatenate([[g1], np.full(p.J, u), p.layout.counts])


def _fixed_by_constraints(dep: str, p: Problem) -> bool:
    mean_fixed = p.mean is not None or (p.total is not None and not p.g1_free)
    Gamma_fixed = p.total is not None or (p.mean is not None and not p.g1_free)
    return {"gamma1": not p.g1_free, "mean": mean_fixed, "Gamma": Gamma_fixed, "all": False}[dep]


def _impose(p: Problem, conditions: str) -> None:
    """The conditions the optimiser carries: those that depend on the design under the constraints; the others
    are checked once (a failure in 1a's existence conditions is bad input, elsewhere a note)."""
    if conditions == "none":
        return
    excluded = () if conditions == "all" else EXCLUDED[p.regime]
    ref = reference_point(p)
    imposed = []
    for nm, (dep, rows) in CONDITIONS[p.regime].items():
        if nm in excluded:
            continue
        if not _fixed_by_constraints(dep, p):
            imposed.append(nm)
            continue
        st = p.forms.stats(ref[0], ref[1:1 + p.J], ref[1 + p.J:])
        if np.all(rows(p, st, False, None)[0] >= -FEASIBILITY):
            continue
        if p.regime == "1a" and nm in ("<gamma>/k", "Gamma/F"):
            why = "Eq. (20) (reg1a)" if nm == "<gamma>/k" else "a locked state needs Gamma < F"
            raise ValueError(f"regime 1a cannot exist under these constraints: {nm} >= 1 ({why}) and the constraints "
                             f"fix it")
        p.notes.append(f"condition {nm} fails and does not depend on the design under these constraints")
    p.imposed = tuple(imposed)
    if p.regime != "1a":
        for nm, c in regime_conditions(p.params, p.regime, source="second-order").items():
            if nm in ("k/Kbar", "Kbar/F", "F/Kbar") and not c["holds"]:
                p.notes.append(f"condition {nm} = {c['ratio']:.3g} fails (it does not depend on the damping)")


def build(params, regime, objective, S=None, *, sense="max", bounds=None, mean=None, total=None, gamma1="fixed",
          gamma1_bounds=None, sigma=None, conditions="default", source="second-order") -> Problem:
    """Validate a design problem (one-line ValueError) and set it up on the full layout; no optimisation yet.

    Parameters
    ----------
    params : Params
        N, K, F and gamma_1 (kept when ``gamma1="fixed"``).
    regime : {"1a", "1b", "2"}
        The regime whose closed forms are optimised.
    objective : str
        One of :data:`~.objectives.OBJECTIVES`.
    S : int or sequence of int, optional
        The set of Omega-set oscillators, n = 2..N; none for "absorb".
    sense : {"max", "min"}
    bounds : (lo, hi)
        Bounds on every gamma_n, n >= 2 (required), 0 < lo < hi.
    mean, total : float, optional
        A fixed <gamma> over the Omega-set, or a fixed sum Gamma (not both).
    gamma1 : {"fixed", "free"}
    gamma1_bounds : (lo, hi), optional
        Bounds on a free gamma_1 (default ``bounds``).
    sigma : float, optional
        A fixed sigma_gamma; not in 1a.
    conditions : {"default", "all", "none"}
        Which a-priori conditions to impose.
    source : {"second-order", "paper"}
        Closed forms in 1b and 2 (1a always uses the paper's).

    These are those of :func:`hmfreduced.studies.design.design`.

    Returns
    -------
    Problem
        The problem on the full layout, with its notes and imposed conditions.
    """
    if not isinstance(params, Params):
        raise ValueError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    _check_choices(params, regime, objective, sense, source, conditions)
    S = _check_set(S, params.N, objective)
    if bounds is None:
        raise ValueError("give bounds (lo, hi) on the Omega-set's dampings")
    lo, hi = _interval("bounds", bounds)
    if gamma1 not in ("fixed", "free"):
        raise ValueError(f"gamma1 must be 'fixed' or 'free', got {gamma1!r}")
    notes = []
    g1_lo, g1_hi = _gamma1_bounds(params, regime, gamma1 == "free", gamma1_bounds, (lo, hi), conditions, notes)
    mean, total, sigma = _check_sums(params, regime, lo, hi, mean, total, sigma, gamma1 == "free", g1_lo, g1_hi)
    if regime == "1a" and source != "paper":
        notes.append("regime 1a: the rates of Eqs. (35)/(36) (w1a1)/(w1a) (linear; exact or within 0.24 %)")
    in_S = np.zeros(params.N - 1, dtype=bool)
    in_S[np.asarray(S, dtype=int) - 2] = True
    p = Problem(params, regime, "paper" if regime == "1a" else source, objective, sense, S, lo, hi, gamma1 == "free",
                g1_lo, g1_hi, mean, total, sigma, notes=notes, forms=forms(params, regime, source),
                layout=Layout.full(in_S))
    _impose(p, conditions)
    return p
