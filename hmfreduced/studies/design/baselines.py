"""The baselines a design must beat, under the same constraints: the best uniform damping and the best of many
random feasible draws.

The draws also give the optimiser's starts (:mod:`.optimise`). They are uniform in the box of the bounds, then
shifted (and, for a fixed sigma_gamma, scaled about the mean) with clipping to the bounds, the shift and the scale
found by bisection: a simple law whose draws all meet the linear and sigma constraints exactly. Every draw is
evaluated on the closed forms at once (a batch of profiles, :mod:`.forms`); a draw that breaks an imposed
condition of the regime is not feasible.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from .constraints import bounds, conditions_ok, linear_eq
from .problem import FEASIBILITY, Problem

__all__ = ["draws", "ranked_draws", "uniform_baseline", "BISECT", "UNIFORM_GRID"]

# Bisection steps of the feasible sampler (the shift that meets the mean, the scale that meets sigma_gamma):
# each halves an interval of the damping range, so 60 reach float64 resolution.
BISECT = 60
# Grid of the uniform baseline along each of its (at most two) parameters, before a bounded polish: fine enough
# that the polish starts in the basin of the best uniform damping (the objectives are smooth on this scale).
UNIFORM_GRID = 201
# Evaluations of the two-parameter polish (a uniform Omega-set and a free gamma_1): Nelder-Mead from the best grid
# point of a 50 x 50 grid converges in far fewer.
POLISH_EVALUATIONS = 600


def _fit_shift(Z, target, lo, hi, w, span):
    """clip(Z + c) with the shift c of each row that makes clip(Z + c) @ w = target (bisection)."""
    a, b = np.full(Z.shape[0], -2 * span), np.full(Z.shape[0], 2 * span)
    for _ in range(BISECT):
        c = 0.5 * (a + b)
        up = np.clip(Z + c[:, None], lo, hi) @ w < target
        a, b = np.where(up, c, a), np.where(up, b, c)
    return np.clip(Z + (0.5 * (a + b))[:, None], lo, hi)


def _fit_sigma(p: Problem, X: np.ndarray, span: float) -> np.ndarray:
    """The Omega-set's entries of the draws X as clip(c + s z) with the spread sigma_gamma and the target mean."""
    off = 1 if p.g1_free else 0
    n = X.shape[0]
    Z = X[:, off:]
    if p.mean is not None:
        target = np.full(n, p.mean)
    elif p.total is not None:
        g1 = X[:, 0] if p.g1_free else np.full(n, p.params.gamma1)
        target = (p.total - g1) / p.m
    else:
        target = Z.mean(axis=1)
    zc = Z - Z.mean(axis=1, keepdims=True)
    zc /= np.maximum(zc.std(axis=1, keepdims=True), 1e-300)
    w = np.full(Z.shape[1], 1.0 / Z.shape[1])
    s_lo, s_hi = np.zeros(n), np.full(n, 1e3 * span)
    for _ in range(BISECT):
        s = 0.5 * (s_lo + s_hi)
        up = _fit_shift(zc * s[:, None], target, p.lo, p.hi, w, span).std(axis=1) < p.sigma
        s_lo, s_hi = np.where(up, s, s_lo), np.where(up, s_hi, s)
    Y = _fit_shift(zc * (0.5 * (s_lo + s_hi))[:, None], target, p.lo, p.hi, w, span)
    out = X.copy()
    out[:, off:] = Y
    ok = np.abs(Y.std(axis=1) - p.sigma) <= FEASIBILITY * (p.hi - p.lo)
    ok &= np.abs(Y.mean(axis=1) - target) <= FEASIBILITY * (p.hi - p.lo)
    return out[ok]


def draws(p: Problem, rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` random optimiser vectors of the box meeting the linear equality and sigma_gamma (draws that cannot
    meet sigma_gamma are dropped), shape (<= n, p.n_var), on the full layout.

    Parameters
    ----------
    p : Problem
        The problem on the full layout.
    rng : numpy.random.Generator
        The source of the draws.
    n : int
        The number of draws.

    Returns
    -------
    ndarray, shape (<= n, p.n_var)
        The optimiser vectors.
    """
    lo, hi = bounds(p)
    X = lo + (hi - lo) * rng.random((n, p.n_var))
    span = float(np.max(hi - lo))
    if p.sigma is not None:
        return _fit_sigma(p, X, span)
    eq = linear_eq(p)
    return X if eq is None else _fit_shift(X, eq[1], lo, hi, eq[0], span)


def ranked_draws(p: Problem, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the feasible draws, best first; their objective values), all draws evaluated at once.

    Parameters
    ----------
    p : Problem
    X : ndarray, shape (n, p.n_var)
        Optimiser vectors (:func:`draws`).

    Returns
    -------
    indices : ndarray of int
        Rows of ``X`` whose conditions hold and whose objective is finite, best first.
    values : ndarray
        Their objective values.
    """
    if X.shape[0] == 0:
        return np.zeros(0, dtype=int), np.zeros(0)
    G = p.gamma(X)
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = conditions_ok(p, G)
        vals = np.asarray(p.value(G), dtype=float)
    keep = np.flatnonzero(ok & np.isfinite(vals))
    order = np.argsort(-vals[keep] if p.sense == "max" else vals[keep], kind="stable")
    return keep[order], vals[keep[order]]


def _uniform_family(p: Problem):
    """(fixed point or None, one-parameter family s -> compact point or None, its range, or "two" for (u, gamma_1))."""
    def point(u, g):
        return p.point(np.concatenate([[g], np.full(p.m, u)]))

    g1 = p.params.gamma1
    if p.mean is not None:
        if p.g1_free:
            return None, (lambda s: point(p.mean, s)), (p.g1_lo, p.g1_hi)
        return point(p.mean, g1), None, None
    if p.total is not None:
        if not p.g1_free:
            return point((p.total - g1) / p.m, g1), None, None
        s_lo, s_hi = max(p.g1_lo, p.total - p.m * p.hi), min(p.g1_hi, p.total - p.m * p.lo)
        if not s_hi > s_lo:
            return point((p.total - s_lo) / p.m, s_lo), None, None
        return None, (lambda s: point((p.total - s) / p.m, s)), (s_lo, s_hi)
    if p.g1_free:
        return None, None, "two"
    return None, (lambda s: point(s, g1)), (p.lo, p.hi)


def _scores(p: Problem, G: np.ndarray) -> np.ndarray:
    """Objective of each point of G (a batch), -inf/+inf (the worst) where a condition fails."""
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.asarray(p.value(G), dtype=float)
        ok = conditions_ok(p, G) & np.isfinite(v)
    return np.where(ok, v, -np.inf if p.sense == "max" else np.inf)


def _polish(p: Problem, f, z0, bounds, one: bool):
    """Minimise f (the signed objective, inf where infeasible) from the best grid point."""
    if one:
        a, b = bounds
        return optimize.minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 1e-12 * b}).x
    res = optimize.minimize(f, z0, method="Nelder-Mead", bounds=bounds,
                            options={"xatol": 1e-12, "fatol": 0.0, "maxfev": POLISH_EVALUATIONS})
    return res.x


def uniform_baseline(p: Problem):
    """The best design with a uniform Omega-set (gamma_1 fixed or free), on the full layout: (its point, its
    objective), or (None, the reason there is none).

    Parameters
    ----------
    p : Problem
        The problem on the full layout.

    Returns
    -------
    tuple
        (point, ndarray of shape (2N - 1,); objective, float), or (None, str).
    """
    if p.sigma is not None and p.sigma > 0:
        return None, "a fixed sigma_gamma > 0 excludes a uniform damping"
    fixed, fam, rng_s = _uniform_family(p)
    sgn = -1.0 if p.sense == "max" else 1.0
    if fixed is not None:
        v = _scores(p, fixed[None, :])[0]
        return (fixed, float(v)) if np.isfinite(v) else (None, "the uniform damping violates the regime's conditions")
    if rng_s == "two":
        gu, gs = np.geomspace(p.lo, p.hi, UNIFORM_GRID // 4), np.geomspace(p.g1_lo, p.g1_hi, UNIFORM_GRID // 4)
        U, Sg = np.meshgrid(gu, gs, indexing="ij")
        grid = np.column_stack([U.ravel(), Sg.ravel()])

        def fam(z):
            return p.point(np.concatenate([[z[1]], np.full(p.m, z[0])]))
        bounds = [(p.lo, p.hi), (p.g1_lo, p.g1_hi)]
        G = np.stack([fam(z) for z in grid])
    else:
        grid = np.geomspace(*rng_s, UNIFORM_GRID)
        G = np.stack([fam(s) for s in grid])
    scores = _scores(p, G)
    if not np.any(np.isfinite(scores)):
        return None, "no uniform damping satisfies the regime's conditions"
    i = int(np.argmax(-sgn * scores))
    if rng_s != "two":
        bounds = (grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)])
    z0 = grid[i]

    def f(z):
        z = np.clip(z, *zip(*bounds)) if rng_s == "two" else z
        return sgn * _scores(p, fam(z)[None, :])[0]

    z = _polish(p, f, z0, bounds, rng_s != "two")
    best = fam(z) if f(z) <= sgn * scores[i] else G[i]
    return best, float(p.value(best))
