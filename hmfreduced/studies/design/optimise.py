"""The optimiser: SLSQP (or trust-constr) on mixtures of a few levels, their weights rounded to counts, an exchange
search over the counts, a polish on the whole damping vector; regime 1a as a linear program.

Regimes 1b and 2. The rates depend on the Omega-set only through each oscillator's own damping and the means
<gamma>, M_0, M_1 (:mod:`.forms`), so oscillators with equal damping and the same role (in S or not) are
interchangeable, and optimal profiles have a few levels (the extreme points of a moment problem). The optimiser
works on such profiles (:class:`~.problem.Layout`). Each start -- the best uniform damping and the best random
draws (:mod:`.baselines`) -- is reduced to at most :data:`START_LEVELS` levels per group (S, the rest) by its
quantiles, which keeps the mean exactly; SLSQP optimises the levels' values *and weights* (a mixture: the weights
are real, each group's summing to its size), a handful of variables instead of N - 1 (SLSQP's dense subproblem
costs O(n^3) per iteration: 0.1 s at n = 99 on this machine, 1 ms at n = 16). The weights are rounded to counts
(largest remainders) and the values optimised again; levels that meet are merged. Rounding can leave a count one
or a few off its best, and a gradient method cannot move an oscillator between levels (the path between two counts
is worse), so the exchange search (:func:`exchange`) then moves 1, 2, 4, ... oscillators between the largest level
of a group and each other level or a bound, re-optimises the values, and keeps what improves. The best profile is
expanded and polished by the same solver on the whole damping vector (every gamma_n a variable), a check that it is
a local optimum there too.

Regime 1a. The rates of Eqs. (35)/(36) (w1a1)/(w1a) and the conditions are affine in the damping: a design is a
linear program (a linear-fractional one for "share", by Dinkelbach's iteration) solved exactly by HiGHS on the
whole vector: the optimum is a vertex, every gamma_n at a bound except as many as there are active constraints.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import optimize

from .constraints import bounds, condition_rows, equalities, linear_eq, violation
from .objectives import parts, signs
from .problem import FEASIBILITY, DesignError, Layout, Problem

__all__ = ["optimise", "solve_1a", "local_solve", "exchange", "METHODS", "START_LEVELS"]

METHODS = ("SLSQP", "trust-constr")
# SLSQP's tolerance on the objective, which is scaled to O(1) by its typical size over the random draws: far
# below the 1 % goal and the closed forms' own accuracy (1e-4, docs/findings.md Sect. 8), above the round-off of
# the generated rates (~1e-15), where the line search would stall.
FTOL = 1e-12
MAX_ITER = 1000
# trust-constr's tolerances on the Lagrangian's gradient and the step (as tight as SLSQP's FTOL asks), and its
# iterations: its interior point creeps when a mixture's weight sits at a bound (1000 iterations without meeting
# the tolerances at N = 8, where SLSQP takes 20), and the rounded profile is solved again anyway.
GTOL, XTOL = 1e-12, 1e-14
TRUST_MAX_ITER = 200
# Levels per group (S, the rest) a start is reduced to: optimal profiles have one to three levels in the problems
# of docs/findings.md (Sect. 14), and a level that is not needed merges with another or empties in the exchange search.
START_LEVELS = 4
# Dampings closer than this fraction of the bounds' range form one level (SLSQP resolves ~1e-7 of it).
LEVEL_TOL = 1e-4
# Local solves the exchange search may spend, and the relative gain that counts as an improvement there (far above
# the optimiser's tolerance, far below the closed forms' accuracy).
EXCHANGES = 64
EXCHANGE_GAIN = 1e-9
# Rounded starts of distinct value the exchange search runs from: its moves are greedy, so the best rounded start
# does not always lead to the best profile (Fig. 3A's dissipation of S = {2..11}: the second best ended 9e-5
# higher); each run costs a few solves of at most 2 x START_LEVELS + 1 variables.
EXCHANGE_STARTS = 2
# The optimiser carries only the condition rows that are below this at a start, i.e. whose measure has used half
# its allowance; the others are far from active (A, nu, eps_n ~ k << 0.1 in the paper's panels) and are checked on
# the result, which adds any it violates and solves again.
WORKING_SET = 0.5


# Dinkelbach's iteration (regime 1a's share) stops when the ratio changes by less than this, relative (its
# convergence is superlinear: the last step is at round-off), or after this many linear programs.
DINKELBACH_TOL = 1e-14
DINKELBACH_MAX = 100


# --------------------------------------------------------------------------------------- one local solve
def _scipy_problem(p: Problem, pattern: bool):
    """(objective with gradient, equalities (fun, jac) or None, inequalities (fun, jac) or None) in the variables
    y = x (+ the margin t of a pattern)."""
    n, sgn = p.n_var, (-1.0 if p.sense == "max" else 1.0)

    def fun(y):
        if pattern:
            return -y[n], -np.eye(n + 1)[n]
        f = p.objective_num(p.gamma(y))
        return sgn * f.v / p.scale, sgn * p.xgrad(f.grad) / p.scale

    def pad(J):
        return np.hstack([J, np.zeros((J.shape[0], 1))]) if pattern else J

    def ineq(y):
        z = p.gamma(y[:n])
        c = condition_rows(p, z, jac=False, working=True)
        if pattern:
            c = np.concatenate([c, signs(p.layout.in_S) * p.evaluate(z)[1]["wn_Omega"].v / p.wscale - y[n]])
        return c

    def ineq_jac(y):
        z = p.gamma(y[:n])
        J = pad(p.xgrad(condition_rows(p, z, working=True)[1]))
        if pattern:
            Jp = signs(p.layout.in_S)[:, None] * p.evaluate(z)[1]["wn_Omega"].jac() / p.wscale
            J = np.vstack([J, np.hstack([p.xgrad(Jp), -np.ones((Jp.shape[0], 1))])])
        return J

    def eq(y):
        return equalities(p, p.gamma(y[:n]))[0]

    def eq_jac(y):
        return pad(p.xgrad(equalities(p, p.gamma(y[:n]))[1]))

    has_eq = equalities(p, p.gamma(np.zeros(n) + 0.5 * sum(bounds(p))))[0].size > 0
    has_ineq = pattern or (p.working is not None and bool(p.working.any()))
    return fun, ((eq, eq_jac) if has_eq else None), ((ineq, ineq_jac) if has_ineq else None)


def _minimize(y0, bounds, method: str, problem):
    fun, eqs, ineq = problem
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if method == "SLSQP":
            cons = [{"type": kind, "fun": c[0], "jac": c[1]} for kind, c in (("eq", eqs), ("ineq", ineq)) if c]
            return optimize.minimize(fun, y0, jac=True, method="SLSQP", bounds=bounds, constraints=cons,
                                     options={"maxiter": MAX_ITER, "ftol": FTOL})
        cons = [optimize.NonlinearConstraint(c[0], lb, ub, jac=c[1]) for c, lb, ub in ((eqs, 0.0, 0.0),
                                                                                      (ineq, 0.0, np.inf)) if c]
        with warnings.catch_warnings():
            # its quasi-Newton update skips steps that leave a (linear) constraint's gradient unchanged
            warnings.filterwarnings("ignore", message="delta_grad == 0.0", category=UserWarning)
            return optimize.minimize(fun, y0, jac=True, method="trust-constr", bounds=bounds, constraints=cons,
                                     options={"maxiter": TRUST_MAX_ITER, "gtol": GTOL, "xtol": XTOL})


def local_solve(p: Problem, x0: np.ndarray, method: str, tag) -> tuple[np.ndarray, float | None, dict]:
    """One local solve from the optimiser vector x0 on p's layout: (x, objective or None when infeasible, log).

    The condition rows near their threshold at x0 are carried (:data:`WORKING_SET`); rows the result violates
    join them and the solve is repeated.

    Parameters
    ----------
    p : Problem
        The problem on its layout (its working set is set here).
    x0 : ndarray, shape (p.n_var,)
        The start.
    method : {"SLSQP", "trust-constr"}
        The scipy method.
    tag : object
        A label of the solve in its log entry.

    Returns
    -------
    x : ndarray, shape (p.n_var,)
        The result, clipped to the bounds.
    value : float or None
        Its objective, None when it is infeasible.
    log : dict
        The start, the number of variables, scipy's success, message and iterations, the violation and the value.
    """
    pattern = p.objective == "pattern"
    lo, hi = bounds(p)
    box = optimize.Bounds(np.append(lo, -np.inf), np.append(hi, np.inf)) if pattern else optimize.Bounds(lo, hi)
    p.working = condition_rows(p, p.gamma(x0), jac=False) < WORKING_SET
    y0 = x0
    if pattern:
        y0 = np.append(x0, float(np.min(signs(p.layout.in_S) * p.evaluate(p.gamma(x0))[1]["wn_Omega"].v)) / p.wscale)
    for _ in range(p.working.size + 1):
        res = _minimize(y0, box, method, _scipy_problem(p, pattern))
        x = np.clip(res.x[:p.n_var], lo, hi)
        missing = (condition_rows(p, p.gamma(x), jac=False) < -FEASIBILITY) & ~p.working
        if not missing.any():
            break
        p.working = p.working | missing
    viol = violation(p, x)
    feasible = bool(np.all(np.isfinite(res.x))) and viol <= FEASIBILITY
    val = float(p.value(p.gamma(x))) if feasible else None
    return x, val, {"start": tag, "variables": p.n_var, "success": bool(res.success), "message": str(res.message),
                    "nit": int(getattr(res, "nit", 0)), "violation": viol, "value": val}


# ------------------------------------------------------------------------------------------- levels
def _groups(layout: Layout) -> list[np.ndarray]:
    """Indices of the layout's values in S and outside it (the two groups whose members are interchangeable)."""
    return [g for g in (np.flatnonzero(layout.in_S), np.flatnonzero(~layout.in_S)) if g.size]


def _relayout(p: Problem, z: np.ndarray, parts: list, relaxed: bool = False) -> tuple[Problem, np.ndarray]:
    """The problem on the layout of ``parts`` [(members, in S, value, weight)], and its optimiser vector."""
    q = p.on(Layout(tuple(m for m, _, _, _ in parts), np.array([s for _, s, _, _ in parts]), relaxed))
    point = np.concatenate([[z[0]], [v for _, _, v, _ in parts], [w for _, _, _, w in parts]])
    return q, q.x_of(point)


def compress(p: Problem, x: np.ndarray, levels: int, relaxed: bool = False) -> tuple[Problem, np.ndarray]:
    """The vector x of a layout with fixed weights reduced to at most ``levels`` levels per group, each the mean of
    a quantile of the group's dampings (the mean and the bounds are kept exactly); ``relaxed``: their weights become
    variables."""
    z = p.gamma(x)
    g = z[1:1 + p.J]
    parts = []
    for grp in _groups(p.layout):
        order = grp[np.argsort(g[grp], kind="stable")]
        for chunk in np.array_split(order, min(levels, order.size)):
            mem = np.concatenate([p.layout.members[j] for j in chunk])
            parts.append((mem, bool(p.layout.in_S[chunk[0]]), float(g[chunk] @ p.layout.counts[chunk] / mem.size),
                          float(mem.size)))
    return _relayout(p, z, parts, relaxed)


def merge(p: Problem, x: np.ndarray) -> tuple[Problem, np.ndarray]:
    """Values of one group within :data:`LEVEL_TOL` of the range merged into one level (at their weighted mean)."""
    z = p.gamma(x)
    g, w, tol = z[1:1 + p.J], p.layout.counts, LEVEL_TOL * (p.hi - p.lo)
    parts = []
    for grp in _groups(p.layout):
        order = grp[np.argsort(g[grp], kind="stable")]
        for run in np.split(order, np.flatnonzero(np.diff(g[order]) > tol) + 1):
            parts.append((np.concatenate([p.layout.members[j] for j in run]), bool(p.layout.in_S[run[0]]),
                          float(g[run] @ w[run] / w[run].sum()), float(w[run].sum())))
    return _relayout(p, z, parts)


def _pay_mean(q: Problem, y: np.ndarray):
    """y with the values inside the bounds shifted together to meet the fixed mean or sum again, or None."""
    eq = linear_eq(q)
    if eq is None:
        return y
    a, b = eq
    lo, hi = bounds(q)
    tol = LEVEL_TOL * (q.hi - q.lo)
    inside = (y > lo + tol) & (y < hi - tol) & (a > 0)
    if not inside.any():
        return None
    y = y.copy()
    y[inside] += (b - a @ y) / a[inside].sum()
    return y if np.all(y >= lo) and np.all(y <= hi) else None


def _level_runs(values: np.ndarray, weights: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """One group's levels within ``tol`` of each other merged: (values at their weighted means, summed weights)."""
    order = np.argsort(values, kind="stable")
    runs = np.split(order, np.flatnonzero(np.diff(values[order]) > tol) + 1)
    w = np.array([weights[r].sum() for r in runs])
    return np.array([values[r] @ weights[r] for r in runs]) / w, w


def _roundings(share: np.ndarray, size: int):
    """Counts summing to ``size`` near the real ``share``: the largest remainders first, then that rounding with one
    oscillator moved between two levels (the mean may be payable only after a count one off its nearest)."""
    counts = np.floor(share).astype(int)
    counts[np.argsort(counts - share, kind="stable")[:size - counts.sum()]] += 1
    yield counts
    for i in range(counts.size):
        for j in range(counts.size):
            if i != j and counts[i] > 0:
                alt = counts.copy()
                alt[i] -= 1
                alt[j] += 1
                yield alt


def _group_roundings(q: Problem, g: np.ndarray, w: np.ndarray, tol: float) -> list:
    """Per group (members, in S, level values, candidate counts) with the levels within ``tol`` merged first."""
    groups = []
    for grp in _groups(q.layout):
        pool = np.concatenate([q.layout.members[j] for j in grp])
        vals, wts = _level_runs(g[grp], w[grp], tol)
        groups.append((pool, bool(q.layout.in_S[grp[0]]), vals, list(_roundings(wts * pool.size / wts.sum(),
                                                                                  pool.size))))
    return groups


def round_weights(q: Problem, y: np.ndarray):
    """A relaxed layout's weights rounded to counts, each group keeping its size, the mean paid again: (problem, x)
    on a layout with fixed weights, or None.

    Tried in turn until the mean can be paid: every level rounded by the largest remainders (a level that met
    another keeps its own count: a fixed sigma_gamma may need it to part again), then the levels that met merged
    first (three levels at one value, each of weight 4.24, are one of 12.71, not three of 4: rounding them apart
    can give the level at a bound a count that pushes the interior levels past the other bound), then the merged
    roundings one oscillator off the largest remainders, in each group in turn."""
    z = q.gamma(y)
    g, w = z[1:1 + q.J], z[1 + q.J:]
    separate = _group_roundings(q, g, w, -np.inf)
    merged = _group_roundings(q, g, w, LEVEL_TOL * (q.hi - q.lo))
    tries = [(separate, [c[0] for *_, c in separate])]
    first = [c[0] for *_, c in merged]
    tries += [(merged, first[:k] + [alt] + first[k + 1:])
              for k, (*_, cands) in enumerate(merged) for alt in (cands[1:] if k else cands)]
    for groups, counts in tries:
        parts = [(pool[start:start + c], in_S, float(v), float(c))
                 for (pool, in_S, vals, _), cs in zip(groups, counts)
                 for v, c, start in zip(vals, cs, np.cumsum(cs) - cs) if c]
        r, x = _relayout(q, z, parts)
        x = _pay_mean(r, x)
        if x is not None:
            return r, x
    return None


def _move(p: Problem, x: np.ndarray, src: int, dst, delta: int):
    """``delta`` oscillators of level ``src`` moved to level ``dst`` (an index, or a new level at the value dst[0]),
    the change of the mean paid by every level inside the bounds: (problem, x) or None when that is impossible."""
    z = p.gamma(x)
    members = list(p.layout.members)
    moved, members[src] = members[src][-delta:], members[src][:-delta]
    in_S, vals = list(p.layout.in_S), list(z[1:1 + p.J])
    if isinstance(dst, tuple):
        members.append(moved)
        in_S.append(p.layout.in_S[src])
        vals.append(dst[0])
    else:
        members[dst] = np.concatenate([members[dst], moved])
    parts = [(members[j], in_S[j], vals[j], float(members[j].size)) for j in range(len(members)) if members[j].size]
    q, y = _relayout(p, z, parts)
    y = _pay_mean(q, y)
    return None if y is None else (q, y)


def _candidates(p: Problem, x: np.ndarray):
    """(src, dst) moves of the exchange search: between the largest level of each group and every other level, and
    from it to a bound that is not a level yet."""
    g = p.gamma(x)[1:1 + p.J]
    tol = LEVEL_TOL * (p.hi - p.lo)
    w = p.layout.counts
    for grp in _groups(p.layout)[::-1]:  # the rest first: in the problems studied the set stays at one level
        big = int(grp[np.argmax(w[grp])])
        for j in grp:
            if j != big:
                yield big, int(j)
                yield int(j), big
        for edge in (p.lo, p.hi):
            if not np.any(np.abs(g[grp] - edge) <= tol):
                yield big, (edge,)


def exchange(p: Problem, x: np.ndarray, val: float, method: str, log: list):
    """Discrete local search over the counts of the levels (module docstring): (problem, x, value, solves).

    Parameters
    ----------
    p : Problem
        The problem on a layout of levels with fixed weights.
    x : ndarray
        Its optimised vector.
    val : float
        Its objective value.
    method : {"SLSQP", "trust-constr"}
    log : list
        Receives the log entry of every local solve.

    Returns
    -------
    tuple
        (the problem on the best layout found, its vector, its value, the number of local solves).
    """
    n, improved = 0, True
    while improved and n < EXCHANGES:
        improved = False
        for src, dst in _candidates(p, x):
            delta, best = 1, None
            while n < EXCHANGES and p.layout.members[src].size > delta:
                moved = _move(p, x, src, dst, delta)
                if moved is None:
                    break
                y, vy, entry = local_solve(*moved, method, f"exchange {delta}")
                n += 1
                log.append(entry)
                ref = val if best is None else best[2]
                if vy is None or not (p.better(vy, ref) and abs(vy - ref) > EXCHANGE_GAIN * abs(ref)):
                    break
                best = (moved[0], y, vy)
                delta *= 2
            if best is not None:
                p, x = merge(best[0], best[1])
                val, improved = best[2], True
                break
    return p, x, val, n


# ---------------------------------------------------------------------------------------- the optimiser
def _from_start(p: Problem, x0: np.ndarray, method: str, tag, log: list):
    """A start reduced to levels, their values and weights optimised (a mixture), the weights rounded to counts and
    the values optimised again: (problem, x, value) on a layout with fixed weights, or None."""
    q, y0 = compress(p, x0, START_LEVELS, relaxed=True)
    y, val, entry = local_solve(q, y0, method, f"{tag} mixture")
    log.append(entry)
    rounded = round_weights(q, y) if val is not None else None
    if rounded is None:
        return None
    y, val, entry = local_solve(*rounded, method, tag)
    log.append(entry)
    return None if val is None else (*merge(rounded[0], y), val)


def optimise(p: Problem, starts: list, method: str) -> tuple[np.ndarray, dict]:
    """Optimise from the full-layout vectors ``starts``: (the best full-layout vector, a report).

    Parameters
    ----------
    p : Problem
        The problem on the full layout.
    starts : list of ndarray
        Start vectors, each of shape (p.n_var,).
    method : {"SLSQP", "trust-constr"}

    Returns
    -------
    x : ndarray, shape (p.n_var,)
        The best vector found.
    info : dict
        The method, starts, feasible starts, spread of their values, exchanges, levels, the final polish's gain
        and the log of the local solves.

    Raises
    ------
    DesignError
        When no start reaches a feasible design.
    """
    log, found = [], []
    for i, x0 in enumerate(starts):
        r = _from_start(p, x0, method, i, log)
        if r is not None:
            found.append(r)
    if not found:
        worst = min(log, key=lambda e: e["violation"])
        raise DesignError(f"{method} found no feasible design from {len(starts)} starts (smallest violation "
                          f"{worst['violation']:.2g}: {' '.join(worst['message'].split())}); relax the constraints or "
                          f"the conditions")
    vals = [v for _, _, v in found]
    ranked = sorted(found, key=lambda r: -r[2] if p.sense == "max" else r[2])
    distinct = [r for i, r in enumerate(ranked)
                if i == 0 or abs(r[2] - ranked[i - 1][2]) > EXCHANGE_GAIN * abs(ranked[i - 1][2])]
    n, q, y, val = 0, None, None, None
    for r in distinct[:EXCHANGE_STARTS]:
        q_r, y_r, val_r, n_r = exchange(*r, method, log)
        n += n_r
        if q is None or p.better(val_r, val):
            q, y, val = q_r, y_r, val_r
    x_full = p.x_of(p.point(q.expand(q.gamma(y))))
    x, val_full, entry = local_solve(p, x_full, method, "whole vector")
    log.append(entry)
    if val_full is None or p.better(val, val_full):
        x, val_full = x_full, val
    gain = (val_full - val) / abs(val) if val else 0.0
    info = {"method": method, "starts": len(starts), "feasible": len(vals), "spread": float(max(vals) - min(vals)),
            "exchanges": n, "levels": int(q.J), "polish_gain": gain, "log": log}
    return x, info


def _affine(p: Problem, num, x_ref):
    gx = p.xgrad(num.grad)
    return gx, float(num.v - gx @ x_ref)


def _linprog(p: Problem, c, A_ub, b_ub, extra: int = 0):
    lo, hi = bounds(p)
    eq = linear_eq(p)
    res = optimize.linprog(c, A_ub=A_ub if A_ub.size else None, b_ub=b_ub if A_ub.size else None,
                           A_eq=None if eq is None else np.append(eq[0], np.zeros(extra))[None, :],
                           b_eq=None if eq is None else [eq[1]], bounds=list(zip(lo, hi)) + [(None, None)] * extra,
                           method="highs")
    if res.status != 0:
        raise DesignError(f"the linear program of regime 1a has no solution ({res.message}); relax the constraints")
    return res.x


def solve_1a(p: Problem) -> tuple[np.ndarray, dict]:
    """Regime 1a as a linear program (exact): the objective and the conditions are affine in the damping.

    The rates are those of Eqs. (35)/(36) (w1a1)/(w1a); a ratio objective is solved by Dinkelbach's iteration.

    Parameters
    ----------
    p : Problem
        A regime-1a problem on the full layout.

    Returns
    -------
    x : ndarray, shape (p.n_var,)
        The optimum.
    info : dict
        The method and the number of linear programs.
    """
    n = p.n_var
    lo, hi = bounds(p)
    x_ref = 0.5 * (lo + hi)
    g_ref = p.gamma(x_ref)
    c_rows, J = condition_rows(p, g_ref)
    Jx = p.xgrad(J)
    A_ub, b_ub = -Jx, c_rows - Jx @ x_ref          # c(x) = c(x_ref) + Jx (x - x_ref) >= 0
    st, r = p.evaluate(g_ref)
    sgn = -1.0 if p.sense == "max" else 1.0
    if p.objective == "pattern":
        # max t subject to s_n w_n^Omega(x) >= t: w_n^Omega is affine, so this is one linear program
        W = r["wn_Omega"]
        Jw = p.xgrad(W.jac())
        s = signs(p.layout.in_S)
        A = np.vstack([np.hstack([A_ub, np.zeros((A_ub.shape[0], 1))]),
                       np.hstack([-(s[:, None] * Jw), np.ones((Jw.shape[0], 1))])])
        b = np.concatenate([b_ub, s * (W.v - Jw @ x_ref)])
        x = _linprog(p, np.append(np.zeros(n), -1.0), A, b, extra=1)[:n]
        return x, {"method": "linear program (HiGHS)", "iterations": 1}
    num, den = parts(p.objective, p.layout.in_S, r, st)
    cn, c0n = _affine(p, num, x_ref)
    if den is None:
        return _linprog(p, sgn * cn, A_ub, b_ub), {"method": "linear program (HiGHS)", "iterations": 1}
    cd, c0d = _affine(p, den, x_ref)
    lam = (cn @ x_ref + c0n) / (cd @ x_ref + c0d)
    for it in range(1, DINKELBACH_MAX + 1):  # the ratio's optimum is that of num - lam den at the fixed point
        x = _linprog(p, sgn * (cn - lam * cd), A_ub, b_ub)
        new = (cn @ x + c0n) / (cd @ x + c0d)
        if abs(new - lam) <= DINKELBACH_TOL * abs(new):
            return x, {"method": "linear-fractional program (Dinkelbach + HiGHS)", "iterations": it}
        lam = new
    raise DesignError(f"Dinkelbach's iteration did not converge in {DINKELBACH_MAX} linear programs")
