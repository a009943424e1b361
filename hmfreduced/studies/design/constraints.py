"""The constraints of a design problem as functions of its point: bounds, the equalities (a fixed mean or sum, a
fixed sigma_gamma, the weights of a relaxed layout), the regime's conditions (:mod:`.conditions`) and the largest
violation of them all.

Every function takes the :class:`~.problem.Problem` and a point z = (gamma_1, g_1..g_J, c_1..c_J) (or the
optimiser's vector x); values are scaled to O(1), Jacobians are over z (the optimiser keeps the columns of its
variables, :meth:`~.problem.Problem.xgrad`).
"""

from __future__ import annotations

import numpy as np

from .conditions import CONDITIONS, FEASIBILITY
from .forms import Num
from .problem import Problem

__all__ = ["bounds", "linear_eq", "equalities", "condition_rows", "row_counts", "conditions_ok", "violation"]


def bounds(p: Problem) -> tuple[np.ndarray, np.ndarray]:
    """The box of the optimiser's variables: the damping bounds, and on a relaxed layout 0 <= c_j <= group size.

    Parameters
    ----------
    p : Problem

    Returns
    -------
    lo, hi : ndarray, shape (p.n_var,)
        Lower and upper bounds of the optimiser's vector x.
    """
    lo, hi = np.full(1 + 2 * p.J, p.lo), np.full(1 + 2 * p.J, p.hi)
    lo[0], hi[0] = p.g1_lo, p.g1_hi
    lo[1 + p.J:], hi[1 + p.J:] = 0.0, _group_sizes(p)
    return lo[p.variables], hi[p.variables]


def _group_sizes(p: Problem) -> np.ndarray:
    """Per value, the size of its group (S or the rest): the largest weight it can take."""
    return np.where(p.layout.in_S, len(p.S), p.m - len(p.S)).astype(float)


def linear_eq(p: Problem):
    """(a, b) of the one linear equality a . x = b (fixed mean or sum) of a layout with fixed weights, or None.

    Parameters
    ----------
    p : Problem
        A problem on a layout with fixed weights (a relaxed one raises ValueError).

    Returns
    -------
    tuple of (ndarray, float) or None
        The coefficients over x, shape (p.n_var,), and the right-hand side; None without a fixed mean or sum.
    """
    if p.layout.relaxed:
        raise ValueError("a relaxed layout's mean is bilinear in its values and weights (see equalities)")
    if p.mean is None and p.total is None:
        return None
    a = np.zeros(1 + 2 * p.J)
    a[1:1 + p.J] = p.layout.counts / (p.m if p.mean is not None else 1.0)
    a[0] = 1.0 if p.mean is None else 0.0
    b = p.mean if p.mean is not None else p.total
    return p.xgrad(a), b - (0.0 if p.g1_free or p.mean is not None else p.params.gamma1)


def equalities(p: Problem, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The equality constraints at the point z, each scaled to O(1), and their Jacobian over z: the fixed mean or
    sum, a fixed sigma_gamma, and on a relaxed layout the weights of each group summing to its size.

    Parameters
    ----------
    p : Problem
    z : ndarray, shape (1 + 2J,)
        The point.

    Returns
    -------
    values : ndarray, shape (rows,)
        The residuals (zero when the equalities hold).
    jac : ndarray, shape (rows, 1 + 2J)
        Their Jacobian over z.
    """
    st = p.forms.stats(z[0], z[1:1 + p.J], z[1 + p.J:])
    span = p.hi - p.lo
    rows = []
    if p.mean is not None:
        rows.append(st.mean_num().scaled(1.0 / span) + Num(-p.mean / span, 0.0))
    if p.total is not None:
        rows.append(st.Gamma_num().scaled(1.0 / (span * p.N)) + Num(-p.total / (span * p.N), 0.0))
    if p.sigma is not None:
        rows.append(st.var_num().scaled(1.0 / span**2) + Num(-p.sigma**2 / span**2, 0.0))
    if p.layout.relaxed:
        for grp, size in ((p.layout.in_S, len(p.S)), (~p.layout.in_S, p.m - len(p.S))):
            if grp.any():
                grad = np.zeros(1 + 2 * p.J)
                grad[1 + p.J:] = grp / size
                rows.append(Num(float(z[1 + p.J:] @ grp) / size - 1.0, grad))
    if not rows:
        return np.zeros(0), np.zeros((0, z.size))
    return np.array([r.v for r in rows], dtype=float), np.array([np.broadcast_to(r.grad, z.shape) for r in rows])


def condition_rows(p: Problem, z: np.ndarray, *, jac: bool = True, working: bool = False):
    """Values (rows on the last axis) and, when ``jac``, the Jacobian over z, shape (rows, 1 + 2J), of the
    imposed conditions; ``working``: only the rows of the optimiser's working set.

    Parameters
    ----------
    p : Problem
    z : ndarray, shape (1 + 2J,) or (B, 1 + 2J)
        The point, or a batch of them (then without ``jac``).
    jac : bool
        Also return the Jacobian.
    working : bool
        Only the rows of ``p.working`` (when it is set).

    Returns
    -------
    ndarray or tuple of ndarray
        The rows' values (>= 0 where a condition holds), and with ``jac`` their Jacobian.
    """
    J = p.J
    st = p.forms.stats(z[..., 0], z[..., 1:1 + J], z[..., 1 + J:])
    vals, jacs, pos = [], [], 0
    counts = row_counts(p)
    for nm in p.imposed:
        sel = None
        if working and p.working is not None:
            sel = p.working[pos:pos + counts[nm]]
        pos += counts[nm]
        v, Jc = CONDITIONS[p.regime][nm][1](p, st, jac, sel)
        vals.append(v)
        jacs.append(Jc)
    v = np.concatenate(vals, axis=-1) if vals else np.zeros(np.shape(z)[:-1] + (0,))
    if not jac:
        return v
    return v, (np.concatenate(jacs) if jacs else np.zeros((0, z.size)))


def row_counts(p: Problem) -> dict:
    """Rows of each imposed condition on this layout.

    Parameters
    ----------
    p : Problem

    Returns
    -------
    dict
        Condition name -> its number of rows.
    """
    return {nm: {"max|eps_n|": p.J * (2 if p.regime == "1a" else 1), "eta_mean": 2, "|Theta0|": 2}.get(nm, 1)
            for nm in p.imposed}


def conditions_ok(p: Problem, z: np.ndarray):
    """Whether the conditions hold (a batch gives a boolean array).

    Parameters
    ----------
    p : Problem
    z : ndarray, shape (1 + 2J,) or (B, 1 + 2J)
        A point or a batch of them.

    Returns
    -------
    bool or ndarray of bool, shape (B,)
        Every row >= -FEASIBILITY.
    """
    return np.all(condition_rows(p, z, jac=False) >= -FEASIBILITY, axis=-1)


def violation(p: Problem, x: np.ndarray) -> float:
    """The largest relative constraint violation of the optimiser's ``x`` (0 when feasible).

    Parameters
    ----------
    p : Problem
    x : ndarray, shape (p.n_var,)
        The optimiser's vector.

    Returns
    -------
    float
        The largest of the scaled bound violations, equality residuals and condition violations.
    """
    lo, hi = bounds(p)
    scale = np.maximum(hi - lo, p.hi - p.lo)
    v = max(0.0, float(np.max((lo - x) / scale)), float(np.max((x - hi) / scale)))
    z = p.gamma(np.clip(x, lo, hi))
    eq, _ = equalities(p, z)
    if eq.size:
        v = max(v, float(np.max(np.abs(eq))))
    c = condition_rows(p, z, jac=False)
    return max(v, float(np.max(-c))) if c.size else v
