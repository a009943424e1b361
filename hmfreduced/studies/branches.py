"""Branches of steady states of the reduced models: pseudo-arclength continuation of the harmonic balance.

The steady states are those of :mod:`hmfreduced.harmonic.balance` (co-rotating frame eta = tau - theta_1,
psi = tau - Theta; Eqs. (13)-(15) (m1a)/(mna)/(mea), or the O(sigma_gamma^2) reduction): regime 1a a fixed point,
1b and 2 periodic orbits. With G(x, lambda) = 0 the harmonic-balance equations (x: Fourier coefficients and, on an
orbit, the frequency Omega = 1 - nu) and lambda one parameter (an axis of :mod:`hmfreduced.studies.axes`: F, K,
Kbar, gamma1, gamma_mean, sigma_gamma, with the meaning those axes give them), a branch is followed by
pseudo-arclength continuation (Keller): tangent t from [G_x G_lambda] t = 0, predictor z + ds t, corrector Newton on
G = 0 and t . (z - z_i) = ds. G_x is analytic; G_lambda a central difference. Every linear system keeps the
harmonic balance's block structure (:class:`hmfreduced.harmonic._bordered.Bordered`, bordered by lambda and the
arclength condition).

Special points, each located by bisection along the arclength between the two points that bracket it:

* fold: d lambda / ds changes sign (a saddle-node of steady states);
* stability changes from the Floquet multipliers (:func:`hmfreduced.harmonic.floquet.stability`): a real multiplier
  through +1 (a branch point, when lambda does not turn), through -1 (period doubling), a complex pair through the
  unit circle (torus, Neimark-Sacker; at the fixed point of 1a a Hopf point).

A located parameter value carries its precision: the width of the last bracket in lambda (the harmonic balance's own
truncation error in H is not included; refine H to see it). Several starts (by default five parameter values per
regime, each solved from the closed forms) find coexisting branches; a start on a branch already followed is
skipped. :func:`branches` returns one xarray Dataset per continuation (dims ``branch``, ``point``, ``oscillator``,
``multiplier``, ``special``); its ``summary`` attribute, shown first in its repr, says e.g.
"3 branches, 2 stable, 1 fold at F = 0.2216".
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from .._version import __version__
from ..harmonic import balance, floquet
from ..params import Params
from ..regimes import CLOSED_FORM_REGIMES
from ..solve.methods import SolverError
from .axes import RAMPABLE, axis_attrs, check_axes, point_params

__all__ = ["PARAMETERS", "Branch", "continue_branch", "branches", "to_dataset", "summary", "loop_edges",
           "ContinuationError", "NoSolutionError", "ORDINARY_STOPS", "FOLD_TOL", "N_MULT"]

#: the parameters a branch can be continued in (every axis that a state can be carried along)
PARAMETERS = RAMPABLE
# Bisection of a special point stops when its bracket in lambda is narrower than this, relative to max(1, |lambda|):
# far below the harmonic balance's truncation error at the H used here (>= 1e-6).
FOLD_TOL = 1e-9
_MAX_BISECT = 60
# Corrector iterations per step; a step needing more is retried at half the length.
_CORRECTOR_ITER = 10
# Relative step of the central difference G_lambda: its error ~ step^2 and rounding 1e-16/step, both ~1e-10.
_DLAM = 1e-6
# Two solutions at the same parameter are the same branch when their unknowns differ by less than this relative to
# their size: distinct coexisting states here differ by O(1) (a winding, a phase of pi).
_DUPLICATE_TOL = 1e-3
#: the multipliers stored per point (largest modulus first): the trivial one and the few that can decide
N_MULT = 8
# A continuation stops when harmonic H carries more than this fraction of harmonic 1: the truncation no longer
# resolves the orbit (an approach to a homoclinic orbit, where the period diverges).
TAIL_MAX = 1e-2
# Step control: the first and largest arclength steps as fractions of the interval, the growth after a success and
# the smallest step (relative to the largest) before a continuation gives up.
_DS_FIRST, _DS_MAX, _DS_GROW, _DS_MIN = 1 / 200, 1 / 40, 1.5, 1e-6


class ContinuationError(ValueError):
    """A continuation that cannot start (bad input); one line."""


class NoSolutionError(SolverError):
    """No steady state to start from (a necessary condition fails, or Newton does not converge); one line."""


#: Stops of a continuation that are not failures: it reached an end of the interval or the point limit.
ORDINARY_STOPS = ("reached ", " points")


@dataclass
class Branch:
    """One continued branch: points in order of arclength, and the special points on it.

    Attributes
    ----------
    regime : str
    lam : ndarray, shape (n,)
        Parameter values.
    sols : list of HBSolution
    stab : list of Stability or None
    specials : list of dict
        {"kind", "value", "precision", "multiplier", "point"} for each located special point (it lies between the
        branch's points ``point`` and ``point + 1``).
    stops : tuple of str
        Why the continuation stopped at either end (backward end first).
    z : list of ndarray
        The continuation's unknowns at each point (for the duplicate test of other starts).
    """

    regime: str
    lam: np.ndarray
    sols: list
    stab: list
    specials: list = field(default_factory=list)
    stops: tuple = ("", "")
    z: list = field(default_factory=list, repr=False)


def _check_interval(base: Params, param: str, lo, hi) -> tuple[float, float]:
    if param not in PARAMETERS:
        raise ContinuationError(f"unknown continuation parameter {param!r}; known: {', '.join(PARAMETERS)}")
    try:
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        raise ContinuationError(f"the interval of {param} must be two numbers, got {lo!r}, {hi!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ContinuationError(f"the interval of {param} must be finite with lo < hi, got {lo:g}:{hi:g}")
    if lo <= 0 and param != "sigma_gamma":
        raise ContinuationError(f"{param} must stay > 0 along the continuation, got lo = {lo:g}")
    if lo < 0:
        raise ContinuationError(f"sigma_gamma must stay >= 0, got lo = {lo:g}")
    try:
        check_axes(base, [(param, np.array([lo, hi]))])
    except ValueError as exc:
        raise ContinuationError(str(exc)) from None
    return lo, hi


class _Continuation:
    """G(z) = 0 of one regime along one parameter; z = [core unknowns, lambda, deviations' unknowns] (the layout of
    the Jacobian bordered by lambda)."""

    def __init__(self, base: Params, regime: str, param: str, H: int, form: str):
        self.base, self.regime, self.param, self.H, self.form = base, regime, param, H, form
        self.basis = balance.Basis.make(H)
        prob = self.problem(getattr(base, param))
        self.nc, self.scale = prob.n_core, prob.scale
        self.tol = balance.NEWTON_TOL * prob.scale

    def problem(self, lam: float) -> balance.Problem:
        return balance.Problem(point_params(self.base, **{self.param: float(lam)}), self.regime, self.H, self.form,
                               basis=self.basis)

    def x_lam(self, z):
        return np.concatenate([z[:self.nc], z[self.nc + 1:]]), float(z[self.nc])

    def z_of(self, x, lam):
        return np.concatenate([x[:self.nc], [lam], x[self.nc:]])

    def G_lam(self, x, lam):
        d = _DLAM * max(1.0, abs(lam))
        return (self.problem(lam + d).residual(x, jacobian=False) - self.problem(lam - d).residual(x, jacobian=False)) \
            / (2 * d)

    def extended(self, z, t, g=None):
        """(G, arclength-bordered Jacobian) at z, with the row t; the bordered system's unknowns are z. ``g``: a
        G_lambda to use instead of computing it here (the corrector keeps the predictor's: a chord in lambda)."""
        x, lam = self.x_lam(z)
        G, J = self.problem(lam).residual(x)
        g = self.G_lam(x, lam) if g is None else g
        m, nh = J.sizes[1], J.sizes[2]
        tx, tl = self.x_lam(t)
        A = J.extend(g[:self.nc], g[self.nc:].reshape(m, nh), tx[:self.nc], tx[self.nc:].reshape(m, nh), tl)
        return G, A

    def tangent(self, z, t_prev, A=None):
        """The unit tangent at z oriented by t_prev (``A``: the bordered Jacobian at z with the row t_prev, if known)."""
        if A is None:
            _, A = self.extended(z, t_prev)
        b = np.zeros(A.n)
        b[self.nc] = 1.0                               # the bordered row is the last core row
        t = A.solve(b)
        return t / np.linalg.norm(t)

    def correct(self, z_pred, t, z_ref, ds):
        """Newton on G = 0, t . (z - z_ref) = ds from z_pred; (z, converged, the bordered Jacobian at z or None). An
        iterate whose parameter leaves the parameters' domain (F < 0, ...) is no convergence: the caller shortens the
        step."""
        try:
            return self._correct(z_pred, t, z_ref, ds)
        except ValueError:
            return z_pred, False, None

    def _correct(self, z_pred, t, z_ref, ds):
        z = z_pred.copy()
        g = self.G_lam(*self.x_lam(z))
        for _ in range(_CORRECTOR_ITER):
            G, A = self.extended(z, t, g)
            arc = t @ (z - z_ref) - ds
            r = max(float(np.max(np.abs(G))), abs(arc))
            if not np.isfinite(r):
                return z, False, None
            if r <= self.tol:
                return z, True, A
            rhs = np.concatenate([G[:self.nc], [arc], G[self.nc:]])
            try:
                z = z - A.solve(rhs)
            except np.linalg.LinAlgError:
                return z, False, None
        x, lam = self.x_lam(z)
        G = self.problem(lam).residual(x, jacobian=False)
        return z, bool(max(float(np.max(np.abs(G))), abs(t @ (z - z_ref) - ds)) <= self.tol), None

    def solution(self, z) -> balance.HBSolution:
        x, lam = self.x_lam(z)
        return balance.finish(self.problem(lam), x, True, 0, 0.0)

    def at_edge(self, z_a, z_b, edge):
        """Natural-parameter Newton at lambda = edge from the interpolation of z_a, z_b: z, or None."""
        f = (edge - z_a[self.nc]) / (z_b[self.nc] - z_a[self.nc])
        xa, _ = self.x_lam(z_a)
        xb, _ = self.x_lam(z_b)
        prob = self.problem(edge)
        x, ok, _, _ = balance.newton(lambda y: prob.residual(y), xa + f * (xb - xa), self.tol)
        return self.z_of(x, edge) if ok else None


def _left_ansatz(sol: balance.HBSolution, H: int) -> str | None:
    if sol.reason is not None:
        return sol.reason
    if sol.tail() > TAIL_MAX:
        return (f"harmonic H = {H} carries {sol.tail():.1e} of the first (> {TAIL_MAX:g}): the truncation does not "
                f"resolve the orbit; raise the harmonics")
    return None


def _march(cont: _Continuation, z0, t0, lo, hi, ds, ds_max, max_points, with_stability):
    """One direction from z0 along t0: (points z, tangents, stabilities, stop reason)."""
    def stab(z):
        return floquet.stability(cont.solution(z)) if with_stability else None

    zs, ts, stabs = [z0], [t0], [stab(z0)]
    stop = f"{max_points} points"
    while len(zs) < max_points:
        z, t = zs[-1], ts[-1]
        z_new, ok, A = cont.correct(z + ds * t, t, z, ds)
        if not ok:
            ds *= 0.5
            if ds < ds_max * _DS_MIN:
                stop = f"Newton did not converge beyond {cont.param} = {z[cont.nc]:.6g} (step {ds:.1e})"
                break
            continue
        lam = z_new[cont.nc]
        if lam < lo or lam > hi:
            edge = lo if lam < lo else hi
            ze = cont.at_edge(z, z_new, edge)
            if ze is not None:
                zs.append(ze)
                ts.append(cont.tangent(ze, t))
                stabs.append(stab(ze))
            stop = f"reached {cont.param} = {edge:.6g}"
            break
        sol = cont.solution(z_new)
        left = _left_ansatz(sol, cont.H)
        if left is not None:
            stop = f"left the ansatz of regime {cont.regime} beyond {cont.param} = {z[cont.nc]:.6g}: {left}"
            break
        zs.append(z_new)
        ts.append(cont.tangent(z_new, t, A))
        stabs.append(floquet.stability(sol) if with_stability else None)
        ds = min(ds * _DS_GROW, ds_max)
    return zs, ts, stabs, stop


def _indicator(st) -> float:
    """|deciding multiplier| - 1: > 0 unstable."""
    return float(abs(st.deciding) - 1.0) if st is not None and np.isfinite(abs(st.deciding)) else math.nan


def _bisect(cont, z_a, t_a, s_b, f_a, kind):
    """Bisection on the arclength s in (0, s_b) from z_a along t_a for a sign change of d lambda/ds (kind "fold") or
    of |deciding multiplier| - 1 (kind "stability"); f_a is its value at z_a.

    Returns (z, precision, stability at z): z the bracket's end past the change (at a fold, the end with the smaller
    |d lambda/ds|); the precision bounds the parameter's error: |lambda_hi - lambda_lo| plus, at a fold,
    |d lambda/ds| times the bracket's length (lambda is quadratic in s there, its extremum inside the bracket)."""
    nc = cont.nc
    lo, hi = 0.0, s_b
    z_lo, z_hi, st_hi, tl_lo, tl_hi = z_a, None, None, t_a[nc], None
    prec = math.inf
    for _ in range(_MAX_BISECT):
        mid = 0.5 * (lo + hi)
        z, ok, A = cont.correct(z_a + mid * t_a, t_a, z_a, mid)
        if not ok:
            break
        t = cont.tangent(z, t_a, A)
        st = floquet.stability(cont.solution(z)) if kind == "stability" else None
        v = t[nc] if kind == "fold" else _indicator(st)
        if np.sign(v) == np.sign(f_a):
            lo, z_lo, tl_lo = mid, z, t[nc]
        else:
            hi, z_hi, st_hi, tl_hi = mid, z, st, t[nc]
        if z_hi is not None:
            prec = abs(z_hi[nc] - z_lo[nc]) + (max(abs(tl_lo), abs(tl_hi)) * (hi - lo) if kind == "fold" else 0.0)
            if prec < FOLD_TOL * max(1.0, abs(z_lo[nc])):
                break
    z_end = z_hi if z_hi is not None else z_lo
    if kind == "fold" and z_hi is not None and abs(tl_lo) < abs(tl_hi):
        z_end = z_lo
    return z_end, prec, st_hi


def _kind(regime: str, mu: complex) -> str:
    if abs(mu.imag) > 1e-3 * abs(mu):
        return "hopf" if regime == "1a" else "torus"
    return "period-doubling" if mu.real < 0 else "branch point"


def _locate(cont, zs, ts, stabs) -> list:
    """The folds and stability changes between consecutive points, each located by :func:`_bisect`."""
    out, nc = [], cont.nc
    for i in range(len(zs) - 1):
        s_b = float(ts[i] @ (zs[i + 1] - zs[i]))
        if s_b <= 0:
            continue
        fold = np.sign(ts[i][nc]) != np.sign(ts[i + 1][nc])
        if fold:
            z, prec, _ = _bisect(cont, zs[i], ts[i], s_b, ts[i][nc], "fold")
            out.append({"kind": "fold", "value": float(z[nc]), "precision": float(prec), "multiplier": complex(1.0),
                        "point": i})
        a, b = _indicator(stabs[i]), _indicator(stabs[i + 1])
        if not fold and np.isfinite(a) and np.isfinite(b) and np.sign(a) != np.sign(b):
            z, prec, st = _bisect(cont, zs[i], ts[i], s_b, a, "stability")
            mu = st.deciding if st is not None else stabs[i + 1].deciding
            out.append({"kind": _kind(cont.regime, complex(mu)), "value": float(z[nc]), "precision": float(prec),
                        "multiplier": complex(mu), "point": i})
    return out


def continue_branch(params: Params, regime: str, param: str, lo: float, hi: float, *, start: float | None = None,
                    harmonics: int = 3, form: str = "two-body", ds: float | None = None, ds_max: float | None = None,
                    max_points: int = 200, stability: bool = True, sol0: balance.HBSolution | None = None) -> Branch:
    """Continue the steady state of ``regime`` in ``param`` over [lo, hi] from ``start`` (both directions).

    Parameters
    ----------
    params : Params
        The other parameters (``param`` is set to ``start`` by :func:`hmfreduced.studies.axes.point_params`).
    regime : {"1a", "1b", "2"}
    param : one of PARAMETERS
    lo, hi : float
        The interval; the continuation stops at its ends.
    start : float, optional
        Where to start (default: the middle of [lo, hi]), solved from the closed forms.
    harmonics : int
    form : {"two-body", "second-order"}
    ds, ds_max : float, optional
        First and largest arclength step (default (hi - lo)/200 and (hi - lo)/40).
    max_points : int
        Points per direction at most.
    stability : bool
        Floquet multipliers at every point (and the stability changes located).
    sol0 : HBSolution, optional
        The solution at ``start``, if already known.

    Returns
    -------
    Branch
        Raises NoSolutionError (one line, with the reason) when the start has no solution.
    """
    lo, hi = _check_interval(params, param, lo, hi)
    H = balance.check_harmonics(harmonics, params, form)
    start = 0.5 * (lo + hi) if start is None else float(start)
    if not lo <= start <= hi:
        raise ContinuationError(f"start {param} = {start:g} is outside [{lo:g}, {hi:g}]")
    cont = _Continuation(params, regime, param, H, form)
    sol = sol0 if sol0 is not None else balance.solve(point_params(params, **{param: start}), regime, H, form=form)
    if sol.reason is not None:
        raise NoSolutionError(f"no regime-{regime} solution at {param} = {start:.6g}: {sol.reason}")
    z0 = cont.z_of(sol.x, start)
    ds = (hi - lo) * _DS_FIRST if ds is None else float(ds)
    ds_max = (hi - lo) * _DS_MAX if ds_max is None else float(ds_max)
    halves = []
    for sign in (1.0, -1.0):
        e = np.zeros(z0.size)
        e[cont.nc] = sign
        halves.append(_march(cont, z0, cont.tangent(z0, e), lo, hi, ds, ds_max, max_points, stability))
    (zf, tf, sf, stop_f), (zb, tb, sb, stop_b) = halves
    zs, ts, stabs = zb[::-1] + zf[1:], [-t for t in tb[::-1]] + tf[1:], sb[::-1] + sf[1:]
    br = Branch(regime, np.array([z[cont.nc] for z in zs]), [cont.solution(z) for z in zs], stabs,
                stops=(stop_b, stop_f), z=zs)
    br.specials = _locate(cont, zs, ts, stabs if stability else [None] * len(zs))
    return br


def _on_branch(br: Branch, nc: int, lam: float, z: np.ndarray) -> bool:
    for a, b in zip(br.z[:-1], br.z[1:]):
        if (a[nc] - lam) * (b[nc] - lam) <= 0 and a.size == z.size:
            f = 0.0 if b[nc] == a[nc] else (lam - a[nc]) / (b[nc] - a[nc])
            zi = a + f * (b - a)
            if np.max(np.abs(zi - z)) <= _DUPLICATE_TOL * max(1.0, float(np.max(np.abs(z)))):
                return True
    return False


def branches(params: Params, param: str, lo: float, hi: float, *, regimes=("1b", "2"), starts=None,
             harmonics: int = 3, form: str = "two-body", max_points: int = 200, ds: float | None = None,
             ds_max: float | None = None, stability: bool = True):
    """All branches of ``regimes`` found from several starts in [lo, hi] of ``param``, as one Dataset.

    Parameters
    ----------
    params : Params
    param : one of PARAMETERS
    lo, hi : float
    regimes : sequence of {"1a", "1b", "2"}
    starts : sequence of float, optional
        Starting parameter values (default: 5 evenly spaced in [lo, hi]); each is solved from the closed forms of
        every regime; starts without a solution or on a branch already followed are skipped.
    harmonics, form, max_points, ds, ds_max, stability
        As :func:`continue_branch`.

    Returns
    -------
    xarray.Dataset
        See :func:`to_dataset`; ``attrs["summary"]`` (also first in its repr) counts branches, stable ones and
        special points. Raises NoSolutionError when no start has a solution.
    """
    lo, hi = _check_interval(params, param, lo, hi)
    H = balance.check_harmonics(harmonics, params, form)
    for r in regimes:
        if r not in CLOSED_FORM_REGIMES:
            raise ContinuationError(f"unknown regime {r!r}; expected one of {', '.join(CLOSED_FORM_REGIMES)}")
    starts = np.linspace(lo, hi, 5) if starts is None else np.asarray(starts, dtype=float)
    found, failures = [], []
    for regime in regimes:
        cont = _Continuation(params, regime, param, H, form)
        for s in starts:
            sol = balance.solve(point_params(params, **{param: float(s)}), regime, H, form=form)
            left = _left_ansatz(sol, H)
            if left is not None:
                failures.append(f"regime {regime} at {param} = {s:.6g}: {left}")
                continue
            z = cont.z_of(sol.x, float(s))
            if any(br.regime == regime and _on_branch(br, cont.nc, float(s), z) for br in found):
                continue
            found.append(continue_branch(params, regime, param, lo, hi, start=float(s), harmonics=H, form=form,
                                         ds=ds, ds_max=ds_max, max_points=max_points, stability=stability, sol0=sol))
    if not found:
        raise NoSolutionError(f"no steady state of regime {'/'.join(regimes)} found in {param} = {lo:g}..{hi:g} "
                              f"({failures[0] if failures else 'no start'})")
    return to_dataset(found, params, param, H, form, failures)


# ------------------------------------------------------------------------------------------ Dataset
_QNAMES = ("Omega", "nu", "eta_mean", "eta_amp", "A", "a1", "Theta0")
_LONG = {"Omega": "base frequency of the steady state, 1 - nu (1 at the fixed point)",
         "nu": "precession frequency nu", "eta_mean": "mean lag of oscillator 1 behind the force, <tau - theta_1>",
         "eta_amp": "first-harmonic amplitude of eta (1b)", "A": "first-harmonic amplitude A of Theta (anz1)",
         "a1": "first-harmonic amplitude a_1 of theta_1 (regime 2)", "Theta0": "mean offset Theta_0 (regime 2)"}


def _labels(orbit: bool, second: bool, H: int, N: int) -> list:
    """Names of the harmonic-balance unknowns (:class:`hmfreduced.harmonic.balance.Problem`'s layout)."""
    def coeffs(v):
        return [f"{v}_c0"] + [f"{v}_{ab}{h}" for h in range(1, H + 1) for ab in "ab"]
    lab = coeffs("eta") + coeffs("psi") + (["Omega"] if orbit else [])
    if second:
        lab += [c for n in range(2, N + 1) for c in coeffs(f"eps_{n}")]
    return lab


def _point_arrays(found, N: int, n_x: int, H: int):
    """Per-point arrays (branch, point[, ...]) of the branches' solutions, rates and stability."""
    nb, npt = len(found), max(len(b.lam) for b in found)
    nc = {"1a": 2 * (2 * H + 1), "1b": 2 * (2 * H + 1) + 1, "2": 2 * (2 * H + 1) + 1}
    nan2 = np.full((nb, npt), np.nan)
    a = {"lam": nan2.copy(), "valid": np.zeros((nb, npt), dtype=bool), "stable": np.zeros((nb, npt), dtype=bool),
         "verdict": np.full((nb, npt), "", dtype=object), "unknowns": np.full((nb, npt, n_x), np.nan),
         "mre": np.full((nb, npt, N_MULT), np.nan), "mim": np.full((nb, npt, N_MULT), np.nan),
         "deciding_error": nan2.copy(), **{k: nan2.copy() for k in _QNAMES},
         **{f"w1_{k}": nan2.copy() for k in ("Omega", "Gamma", "F")},
         **{f"wn_{k}": np.full((nb, npt, N - 1), np.nan) for k in ("Omega", "Gamma", "F")}}
    for i, br in enumerate(found):
        for j, (lv, sol, st) in enumerate(zip(br.lam, br.sols, br.stab)):
            a["valid"][i, j], a["lam"][i, j] = True, lv
            qq = sol.quantities()
            a["Omega"][i, j] = sol.Omega
            for k in _QNAMES[1:]:
                a[k][i, j] = qq.get(k, qq.get("eta", np.nan) if k == "eta_mean" else np.nan)
            for kk, arr in zip(("Omega", "Gamma", "F"), sol.rates()):
                a[f"w1_{kk}"][i, j], a[f"wn_{kk}"][i, j] = arr[0], arr[1:]
            x = np.delete(br.z[j], nc[br.regime])
            if br.regime == "1a" and n_x > x.size:           # no Omega: keep the columns of the orbits' layout
                x = np.insert(x, nc["1a"], np.nan)
            a["unknowns"][i, j, :x.size] = x
            if st is not None:
                m = st.multipliers[:N_MULT]
                a["mre"][i, j, :m.size], a["mim"][i, j, :m.size] = m.real, m.imag
                a["stable"][i, j], a["verdict"][i, j] = st.verdict == "stable", st.verdict
                a["deciding_error"][i, j] = st.deciding_error
    return a


def to_dataset(found, params: Params, param: str, H: int, form: str, notes=()):
    """One Dataset from a list of Branch.

    Parameters
    ----------
    found : list of Branch
    params : Params
    param : str
        The continuation parameter (a 2-D coordinate (branch, point) of that name).
    H : int
    form : {"two-body", "second-order"}
    notes : sequence of str
        Starts that were skipped, and why (``attrs["skipped_starts"]``).

    Returns
    -------
    xarray.Dataset
        Dims branch, point (NaN-padded; ``valid`` marks the points), oscillator (n = 2..N), unknown, multiplier (the
        N_MULT largest), special. Per point: Omega, nu, eta_mean, eta_amp, A, a1, Theta0 (NaN where the regime has no
        such quantity), w1_* and wn_* (Eq. (7) rate), the harmonic-balance unknowns, the Floquet multipliers,
        ``stable``, ``verdict`` and the deciding multiplier's error bar; per special point: kind, branch, located
        value, precision, multiplier; per branch: regime and the two stop reasons.
    """
    import xarray as xr  # the labelled output only; the continuation itself needs no xarray

    N = params.N
    labels = _labels(any(b.regime != "1a" for b in found), form == "second-order", H, N)
    a = _point_arrays(found, N, len(labels), H)
    sp = [(i, s) for i, br in enumerate(found) for s in br.specials]
    pp = ("branch", "point")
    data = {
        "regime": (("branch",), np.array([b.regime for b in found], dtype=object)),
        "stop_start": (("branch",), np.array([b.stops[0] for b in found], dtype=object),
                       {"long_name": "why the continuation stopped at the branch's first point"}),
        "stop_end": (("branch",), np.array([b.stops[1] for b in found], dtype=object),
                     {"long_name": "why the continuation stopped at the branch's last point"}),
        "valid": (pp, a["valid"], {"long_name": "point holds a solution (branches are NaN-padded)"}),
        **{k: (pp, a[k], {"long_name": _LONG[k], "units": "1"}) for k in _QNAMES},
        **{f"w1_{k}": (pp, a[f"w1_{k}"], {"long_name": f"w_1^{k} of oscillator 1 (Eq. (7) rate)", "units": "1"})
           for k in ("Omega", "Gamma", "F")},
        **{f"wn_{k}": (pp + ("oscillator",), a[f"wn_{k}"], {"long_name": f"w_n^{k}, n = 2..N", "units": "1"})
           for k in ("Omega", "Gamma", "F")},
        "unknowns": (pp + ("unknown",), a["unknowns"],
                     {"long_name": "harmonic-balance unknowns: Fourier coefficients of u = q - w phi, Omega"}),
        "multiplier_re": (pp + ("multiplier",), a["mre"],
                          {"long_name": "Floquet multipliers (1a: exp(2 pi lambda)), largest modulus first"}),
        "multiplier_im": (pp + ("multiplier",), a["mim"]),
        "deciding_error": (pp, a["deciding_error"], {"long_name": "error bar of the deciding multiplier's modulus"}),
        "stable": (pp, a["stable"], {"long_name": "Floquet-stable (every multiplier but the trivial one inside the "
                                     "unit circle)"}),
        "verdict": (pp, a["verdict"]),
        "special_kind": (("special",), np.array([s["kind"] for _, s in sp], dtype=object)),
        "special_branch": (("special",), np.array([i for i, _ in sp], dtype=int)),
        "special_point": (("special",), np.array([s["point"] for _, s in sp], dtype=int),
                          {"long_name": "the special point lies between this point of its branch and the next"}),
        f"special_{param}": (("special",), np.array([s["value"] for _, s in sp], dtype=float)),
        "special_precision": (("special",), np.array([s["precision"] for _, s in sp], dtype=float),
                              {"long_name": f"width of the last bisection bracket in {param}"}),
        "special_multiplier_re": (("special",), np.array([s["multiplier"].real for _, s in sp], dtype=float)),
        "special_multiplier_im": (("special",), np.array([s["multiplier"].imag for _, s in sp], dtype=float)),
    }
    ds = xr.Dataset(data, coords={"branch": np.arange(len(found)), "point": np.arange(a["lam"].shape[1]),
                                  "oscillator": np.arange(2, N + 1), "unknown": labels,
                                  "multiplier": np.arange(N_MULT), "special": np.arange(len(sp)),
                                  param: (pp, a["lam"], axis_attrs(param))})
    for k in ("regime", "stop_start", "stop_end", "verdict", "special_kind"):
        ds[k] = ds[k].astype(str)
    ds.attrs["summary"] = ""              # first, so that the repr shows it before the other attributes
    ds.attrs.update({"title": f"hmfreduced branches of the {form} reduced model along {param} (harmonic balance, "
                              f"H = {H}; Sosa & Zanette, PRE 102, 2020, Eqs. m1a/mna/mea)",
                     "parameter": param, "harmonics": H, "form": form, "hmfreduced_version": __version__,
                     "params": json.dumps(params.to_dict()), "skipped_starts": json.dumps(list(notes)[:20])})
    ds.attrs["summary"] = summary(ds)
    return ds


_PLURAL = {"fold": "folds", "torus": "tori", "hopf": "Hopf points", "branch point": "branch points",
           "period-doubling": "period doublings"}
_SINGULAR = {"hopf": "Hopf point", "period-doubling": "period doubling"}


def summary(ds) -> str:
    """The one-line summary of a Dataset of :func:`branches`.

    Parameters
    ----------
    ds : xarray.Dataset

    Returns
    -------
    str
        E.g. "3 branches, 2 stable, 1 fold at F = 0.2216": branches, those stable at every point, those stable at
        some, and the special points by kind with their located parameter values.
    """
    param = ds.attrs["parameter"]
    nb = ds.sizes["branch"]
    valid, stable, verdict = ds.valid.values, ds.stable.values, ds.verdict.values
    parts = [f"{nb} branch{'es' if nb != 1 else ''}"]
    if all((verdict[i][valid[i]] != "").all() for i in range(nb)):
        st_all = [bool(stable[i][valid[i]].all()) for i in range(nb)]
        st_some = [bool(stable[i][valid[i]].any()) for i in range(nb)]
        parts.append(f"{sum(st_all)} stable")
        partly = sum(s and not a for s, a in zip(st_some, st_all))
        if partly:
            parts.append(f"{partly} partly stable")
    text = ", ".join(parts)
    groups: dict = {}
    for k, v in zip(ds.special_kind.values, ds[f"special_{param}"].values):
        groups.setdefault(str(k), []).append(float(v))
    sp = [f"{len(v)} {(_PLURAL.get(k, k) if len(v) > 1 else _SINGULAR.get(k, k))} at {param} = "
          + ", ".join(f"{x:.4g}" for x in sorted(v)) for k, v in groups.items()]
    return text + (", " + "; ".join(sp) if sp else "")


def loop_edges(ds) -> dict:
    """Predicted edges of a hysteresis loop from a Dataset of :func:`branches`.

    Parameters
    ----------
    ds : xarray.Dataset

    Returns
    -------
    dict
        {regime: [{"folds": [parameter values], "changes": [{kind, value}], "range": [lo, hi], "stops": [why, why]},
        ...]}, one entry per branch: a steady state disappears at its branch's folds, which are the loop's edges when
        the branch is stable up to them (see its stability changes beside them).
    """
    param = ds.attrs["parameter"]
    out: dict = {}
    for i in range(ds.sizes["branch"]):
        mine = ds.special_branch.values == i
        kinds, vals = ds.special_kind.values[mine], ds[f"special_{param}"].values[mine]
        lam = ds[param].values[i][ds.valid.values[i]]
        out.setdefault(str(ds.regime.values[i]), []).append({
            "folds": [float(v) for k, v in zip(kinds, vals) if k == "fold"],
            "changes": [{"kind": str(k), "value": float(v)} for k, v in zip(kinds, vals) if k != "fold"],
            "range": [float(lam.min()), float(lam.max())],
            "stops": [str(ds.stop_start.values[i]), str(ds.stop_end.values[i])]})
    return out
