"""An independent check of a design's optimum: the best profile of two levels, by brute force over the counts.

The designs of docs/findings.md (Sect. 14) put the set S at one value and the rest of the Omega-set at two levels
(one often at a bound). :func:`two_level_scan` searches that family without the optimiser of :mod:`.optimise`:
for every count n_1 = 1 .. M - 1 of the rest (M = N - 1 - ``|S|`` oscillators) at the level v_1, the others at the
value the fixed mean then sets, it minimises over (s, v_1) by bounded Nelder-Mead from a few starts. A design that
is no worse than this scan has found the best two-level profile (or a better one with more levels).
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from .constraints import conditions_ok
from .problem import Problem

__all__ = ["two_level_scan"]

# Nelder-Mead's resolution of the two values, and its budget per count and start: the objectives are smooth on
# the scale of the bounds, and 600 evaluations reach xatol from any of the starts below.
XATOL = 1e-10
EVALUATIONS = 600


def two_level_scan(p: Problem) -> dict:
    """The best two-level profile of a problem with a fixed mean and gamma_1 fixed.

    Parameters
    ----------
    p : Problem
        On the full layout (:func:`~.problem.build`), with ``mean`` set and ``g1_free`` false.

    Returns
    -------
    dict
        "value" (the best objective, None if no profile is feasible) and "at" ({"n1", "s", "v1"}).
    """
    if p.mean is None or p.g1_free or p.sigma is not None:
        raise ValueError("the two-level scan needs a fixed mean, gamma_1 fixed and no fixed sigma")
    S = np.asarray(p.S, dtype=int)
    rest = np.setdiff1d(np.arange(2, p.N + 1), S) - 1     # indices into the damping vector
    sgn = -1.0 if p.sense == "max" else 1.0
    best = (np.inf, None)
    for n1 in range(1, rest.size):
        def f(z, n1=n1):
            s_, v1 = z
            v2 = (p.m * p.mean - S.size * s_ - n1 * v1) / (rest.size - n1)
            if not all(p.lo <= v <= p.hi for v in (s_, v1, v2)):
                return np.inf
            g = np.full(p.N, v2)
            g[0], g[S - 1], g[rest[:n1]] = p.params.gamma1, s_, v1
            point = p.point(g)
            return sgn * float(p.value(point)) if conditions_ok(p, point) else np.inf

        for z0 in ((p.mean, p.lo), (p.hi, p.lo), (p.lo, p.hi), (p.mean, 1.5 * p.mean)):
            if np.isfinite(f(z0)):
                r = optimize.minimize(f, z0, method="Nelder-Mead", bounds=[(p.lo, p.hi), (p.lo, p.hi)],
                                      options={"xatol": XATOL, "fatol": 0.0, "maxfev": EVALUATIONS})
                if r.fun < best[0]:
                    best = (float(r.fun), {"n1": n1, "s": float(r.x[0]), "v1": float(r.x[1])})
    return {"value": sgn * best[0] if best[1] is not None else None, "at": best[1]}
