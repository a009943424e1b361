"""Stability of the harmonic-balance steady states: Floquet exponents by Hill's method, and the slow flow.

A perturbation of a steady state of :mod:`hmfreduced.harmonic.balance` of the form e^{lambda tau} p(phi), p with
the solution's 2H + 1 harmonics, obeys the quadratic eigenproblem (Hill's method)

    (lambda^2 I + lambda M1 + M0) p = 0,      M0 = the residual's Jacobian at fixed Omega,
                                              M1 = 2 Omega D - P diag(df/dv) E

(:func:`hmfreduced.harmonic.balance.operators`). Its 2 n (2H + 1) eigenvalues (n variables) come in families
lambda + i h Omega; the *physical* Floquet exponents are one member of each family, the one whose eigenvector is
centred on the lowest harmonics (the centroid of ``|p_h|^2`` over the complex harmonics h = -H..H nearest 0); the
multipliers are mu = exp(lambda T), T = 2 pi / Omega. At the fixed point of 1a the coefficients are constant and the
exponents are the eigenvalues of the constant Jacobian (Hill's method with no harmonic is then exact).

Cost: the two-body form's problem is small (4 (2H + 1) after linearisation) and solved densely; its deviations'
exponents are exact, lambda^2 + gamma_n lambda + Kbar = 0 of (mea), Eq. (15), since they do not act back. In the
second-order form the deviations couple through m2 and C; up to DENSE_LIMIT unknowns (linearised) the problem is solved
densely, beyond it in its block structure (:class:`~hmfreduced.harmonic._bordered.Bordered`): every variable's own
block is solved first (the core and each deviation alone: exponents good to the coupling, ~1e-3 here), then the
exponents that can decide -- the core's and the REFINE_CANDIDATES rightmost deviations' -- are refined in the coupled
problem by shift-and-invert iteration with Rayleigh-Ritz projection (each shift one structured solve) until their
residual is below REFINE_TOL. The others keep their block estimates, with an error bar twice the largest shift seen
among the refined deviations; more candidates are refined while an estimate's bar reaches a refined exponent.

The verdict (stable / unstable / neutral) is the Floquet one: the deciding multiplier is the largest in modulus
other than the orbit's trivial one (the exponent nearest 0, the orbit's phase). The slow flow (the harmonic
amplitudes made slowly varying, their second derivatives dropped: M1 dU/dT = -M0 dU, the criterion of
HarmonicBalance.jl) is reported beside it, never in its place: it calls attracting regime-2 orbits unstable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..model.reduced import second_order_jac, two_body_jac
from . import balance
from ._bordered import Bordered, pencil_solve

__all__ = ["Stability", "stability", "hill_problem", "monodromy", "NEUTRAL_TOL", "DENSE_LIMIT", "REFINE_TOL",
           "REFINE_CANDIDATES"]

# Harmonics of the (eta, psi) perturbation beyond the solution's: Hill's exponents converge geometrically in them
# (~20x per harmonic at Kbar = 0.1); the slowest are those at the strip's edge (negative multipliers, period
# doubling), whose error against a DOP853 monodromy along the same orbit falls from 7e-5 (none) to 2e-7 (4).
HILL_EXTRA = 4
# A multiplier within this of the unit circle is "neutral" (the orbit's trivial multiplier 1 is one such): ten times
# the largest difference between Hill's exponents and a DOP853 monodromy (rtol 1e-11) seen in the tests (1e-6).
NEUTRAL_TOL = 1e-5
# Eigenvalues of one Hill problem closer than this (relative), modulo i Omega, are members of one family (copies of one
# exponent): the truncation moves the copies at the strip's edge (Im lambda = Omega/2, a negative multiplier) by up
# to ~1e-5 here; distinct exponents that close have equal multipliers to that precision anyway.
FAMILY_TOL = 1e-4
# Linearised Hill problems up to this size are solved by one dense eigenproblem (~20 ms); larger ones in their
# block structure.
DENSE_LIMIT = 256
# Rightmost deviation exponents refined in the coupled problem (besides the core's): the deciding multiplier of a
# strongly damped deviation cluster is among the first few; more are taken when the estimates' bars demand it.
REFINE_CANDIDATES = 2
# A refined exponent is converged when |L z - lambda z| <= REFINE_TOL |z| max(1, |lambda|): the exponent's error is
# then of that order (eigenvectors here are well conditioned), far below NEUTRAL_TOL and Hill's truncation error.
REFINE_TOL = 1e-9
# Iterations of the refinement: from the block estimates (~1e-3 off) two or three reach REFINE_TOL for all but a
# candidate whose near-degenerate neighbour was left out, which converges linearly; its residual is then its bar.
REFINE_MAX_ITER = 3
# An estimate's error bar: this many times the largest shift of a refined deviation exponent from its estimate. An
# empirical bar: against the dense solution at 8 cases (N = 30-60, Kbar = 0.1-3, both regimes) the estimates' errors
# reached 4.4 times that shift; 10 covers them with a margin of two.
ESTIMATE_SAFETY = 10.0


@dataclass(frozen=True)
class Stability:
    """Stability of one harmonic-balance solution.

    Attributes
    ----------
    verdict : {"stable", "unstable", "neutral", "undefined"}
        From the Floquet multipliers (regime 1a: the exact eigenvalues of the fixed point).
    deciding : complex
        The multiplier that decides: the largest in modulus other than the orbit's trivial one.
    multipliers : ndarray of complex
        Floquet multipliers exp(lambda T), T = 2 pi / Omega (1a: 2 pi), sorted by decreasing modulus; the trivial
        one included.
    exponents : ndarray of complex
        The physical Floquet exponents lambda, in the order of ``multipliers``.
    errors : ndarray of float
        Error bar of each exponent: the residual of a refined or dense one, the bar of an estimate.
    exact : ndarray of bool
        Whether each exponent was solved in the coupled problem (dense or refined) rather than estimated.
    slow_flow : ndarray of complex
        Eigenvalues of the slow-flow Jacobian (HarmonicBalance.jl's criterion), by decreasing real part; on an orbit
        one is ~0 (the phase) and is listed. Empty unless asked for.
    slow_flow_verdict : str
        The slow flow's own verdict (its phase eigenvalue set aside), or "not computed".
    method : {"dense", "structured", "none"}
    period : float
        T of the multipliers (2 pi / Omega; 2 pi, the force's period, at the fixed point).
    """

    verdict: str
    deciding: complex
    multipliers: np.ndarray
    exponents: np.ndarray
    errors: np.ndarray
    exact: np.ndarray
    slow_flow: np.ndarray
    slow_flow_verdict: str
    method: str
    period: float

    @property
    def deciding_error(self) -> float:
        """Error bar of the deciding multiplier's modulus (``|mu|`` T times its exponent's bar).

        Returns
        -------
        float
            ``|mu| T err``, for the multiplier mu nearest to ``deciding`` and its exponent's error ``err``.
        """
        i = int(np.argmin(np.abs(self.multipliers - self.deciding)))
        return float(abs(self.multipliers[i]) * self.period * self.errors[i])

    def to_dict(self, n: int = 8) -> dict:
        """JSON-ready summary.

        Parameters
        ----------
        n : int
            Multipliers and slow-flow eigenvalues kept.

        Returns
        -------
        dict
            Verdict, deciding multiplier and its error bar, the ``n`` largest multipliers, the method, the slow flow's
            first ``n`` eigenvalues and verdict (complex numbers as [re, im]).
        """
        def c(z):
            return [float(np.real(z)), float(np.imag(z))]
        return {"verdict": self.verdict, "deciding": c(self.deciding), "deciding_error": self.deciding_error,
                "multipliers": [c(z) for z in self.multipliers[:n]], "method": self.method,
                "slow_flow": [c(z) for z in self.slow_flow[:n]], "slow_flow_verdict": self.slow_flow_verdict}


# --------------------------------------------------------------------------------- Hill's problem
def hill_problem(sol: balance.HBSolution, harmonics: int | None = None) -> tuple[Bordered, Bordered, float, int]:
    """Hill's matrices of a solution (module docstring).

    The perturbation of (eta, psi) keeps ``harmonics`` harmonics (default: the solution's H + HILL_EXTRA), that of
    each deviation the solution's H; the fixed point of 1a none (its coefficients are constant: exact).

    Parameters
    ----------
    sol : HBSolution
    harmonics : int, optional

    Returns
    -------
    M0, M1 : Bordered
    T : float
        The period of the multipliers.
    n_vars : int
        2 in the two-body form, N + 1 in the second-order form.
    """
    prob = sol.problem()
    orbit = sol.regime != "1a"
    Hc = (sol.H + HILL_EXTRA if harmonics is None else harmonics) if orbit else 0
    Hd = min(sol.H, Hc)
    M = balance.n_samples(max(Hc, sol.H))
    core, dev = balance.Basis.make(Hc, M), balance.Basis.make(Hd, M)
    U = np.vstack([sol.U, sol.eps]) if prob.m else sol.U
    if not orbit:
        U = U[:, :1]
    q, v, _ = balance.states(U, sol.Omega, core.phi, sol.regime)
    lin = prob.linearization(q, v, core.phi / sol.Omega)
    M0, M1 = balance.operators(lin, core, sol.Omega, dev)
    return M0, M1, 2 * math.pi / sol.Omega, 2 + prob.m


def _centroids(X, parts) -> np.ndarray:
    """|centroid| of |p_h|^2 over the complex harmonics h = -H..H of eigenvectors X (..., rows, k) whose first rows
    hold the variables ``parts`` = [(n_vars, 2H+1), ...] in order: near 0 for the physical member of each family,
    shifted by one per multiple of i Omega."""
    num = den = 0.0
    row = 0
    for nvars, nh in parts:
        H = (nh - 1) // 2
        Xr = X[..., row:row + nvars * nh, :]
        Xr = Xr.reshape(Xr.shape[:-2] + (nvars, nh, X.shape[-1]))
        row += nvars * nh
        a, b = Xr[..., 1::2, :], Xr[..., 2::2, :]                    # cos and sin coefficients of h = 1..H
        wp = np.sum(np.abs(a - 1j * b) ** 2, axis=-3) / 4          # e^{+i h phi}, (..., H, k)
        wm = np.sum(np.abs(a + 1j * b) ** 2, axis=-3) / 4          # e^{-i h phi}
        h = np.arange(1, H + 1)[:, None]
        num = num + np.sum(h * (wp - wm), axis=-2)
        den = den + np.sum(np.abs(Xr[..., 0, :]) ** 2, axis=-2) + np.sum(wp + wm, axis=-2)
    return np.abs(num / np.where(den > 0, den, 1.0))


def _physical(lam, X, parts, Om: float):
    """Two eigenpairs per variable of ``parts`` (:func:`_centroids`), the most central, one per family (eigenvalues
    congruent modulo i Omega are one exponent: a negative real multiplier's exponents lambda and conj(lambda) =
    lambda - i Omega both sit at the strip's edge, and only one of them may count)."""
    want = 2 * sum(nv for nv, _ in parts)
    if all(nh == 1 for _, nh in parts):
        return lam, X
    order = np.argsort(_centroids(X, parts), kind="stable")
    chosen = []
    for i in order:
        d = (lam[i] - lam[chosen]) if chosen else np.array([])
        k = np.round(d.imag / Om)
        tol = FAMILY_TOL * (1 + abs(lam[i]))
        if not np.any((np.abs(d.real) <= tol) & (np.abs(d.imag - k * Om) <= tol)):
            chosen.append(i)
            if len(chosen) == want:
                break
    if len(chosen) < want:          # a genuinely double exponent: its twin is taken as well
        chosen += [i for i in order if i not in chosen][:want - len(chosen)]
    chosen = np.array(chosen, dtype=int)
    return lam[chosen], X[:, chosen]


def _physical_blocks(lam, X, nh: int, Om: float):
    """:func:`_physical` of every deviation's block at once (lam (m, k), X (m, rows, k)): the two most central,
    unless they are one family (a negative multiplier), where :func:`_physical` decides for that block."""
    order = np.argsort(_centroids(X, [(1, nh)]), axis=1, kind="stable")[:, :2]
    lam2 = np.take_along_axis(lam, order, axis=1)
    X2 = np.take_along_axis(X, order[:, None, :], axis=2)
    d = lam2[:, 1] - lam2[:, 0]
    tol = FAMILY_TOL * (1 + np.abs(lam2[:, 1]))
    same = (np.abs(d.real) <= tol) & (np.abs(d.imag - np.round(d.imag / Om) * Om) <= tol)
    for i in np.flatnonzero(same):
        lam2[i], X2[i] = _physical(lam[i], X[i], [(1, nh)], Om)
    return lam2, X2


def _linearised(M0, M1, degree: int):
    """The dense linearisation of lambda^degree I + ... (degree 2: companion; 1: -M1^{-1} M0)."""
    n = M0.shape[-1]
    if degree == 1:
        return -np.linalg.solve(M1, M0)
    Z, eye = np.zeros(M0.shape), np.broadcast_to(np.eye(n), M0.shape)
    return np.concatenate([np.concatenate([Z, eye], axis=-1), np.concatenate([-M0, -M1], axis=-1)], axis=-2)


def _dense_eigs(M0: Bordered, M1: Bordered, nvars: int, degree: int, Om: float):
    """All physical eigenvalues of the whole problem, densely (exact to rounding)."""
    c, m, nh = M0.sizes
    L = _linearised(M0.dense(), M1.dense(), degree)
    lam, X = np.linalg.eig(L)
    if degree == 2:
        lam, X = _physical(lam, X, [(2, c // 2), (m, nh)], Om)
    return lam, np.zeros(lam.size), np.ones(lam.size, dtype=bool)


# --------------------------------------------------------------------------------- structured refinement
class _Coupled:
    """The coupled problem's linearisation L as an operator: products and shifted inverses in the block structure."""

    def __init__(self, M0: Bordered, M1: Bordered, degree: int):
        self.M0, self.M1, self.degree = M0, M1, degree
        self.n = M0.n

    def apply(self, Z):
        """L Z for real columns Z of shape (degree n, k)."""
        n = self.n
        if self.degree == 1:
            return -self.M1.solve(self.M0.matvec(Z))
        x1, x2 = Z[:n], Z[n:]
        return np.concatenate([x2, -(self.M0.matvec(x1) + self.M1.matvec(x2))])

    def shifted_solve(self, Z, shifts):
        """Column j of (L - shift_j)^{-1} Z, one structured solve per shift (batched)."""
        n = self.n
        s = np.asarray(shifts, dtype=complex)
        if self.degree == 1:
            rhs = self.M1.matvec(Z).T[:, :, None]
            return -pencil_solve(self.M0, self.M1, s, rhs, quadratic=False)[:, :, 0].T
        b1, b2 = Z[:n], Z[n:]
        rhs = (b2 + self.M1.matvec(b1) + s[None, :] * b1).T[:, :, None]
        x1 = -pencil_solve(self.M0, self.M1, s, rhs)[:, :, 0].T
        return np.concatenate([x1, b1 + s[None, :] * x1])


def _block_eigs(M0: Bordered, M1: Bordered, degree: int, Om: float):
    """Each variable alone: the core's eigenpairs and every deviation's (with its own share of the common row),
    embedded in the coupled problem's linearised space. Returns (lam, Z, is_core)."""
    c, m, nh = M0.sizes
    n = M0.n
    per = 2 if degree == 2 else nh
    lam_c, X_c = np.linalg.eig(_linearised(M0.C, M1.C, degree))
    if degree == 2:
        lam_c, X_c = _physical(lam_c, X_c, [(2, c // 2)], Om)
    own0, own1 = M0.B + M0.W, M1.B + M1.W
    lam_d, X_d = np.linalg.eig(_linearised(own0, own1, degree))          # batched over the m deviations
    if degree == 2 and nh > 1:
        lam_d, X_d = _physical_blocks(lam_d, X_d, nh, Om)
    Z = np.zeros((degree * n, lam_c.size + m * per), dtype=complex)
    Z[:c, :lam_c.size] = X_c[:c]
    if degree == 2:
        Z[n:n + c, :lam_c.size] = X_c[c:]
    for i in range(m):
        cols = slice(lam_c.size + i * per, lam_c.size + (i + 1) * per)
        Z[c + i * nh:c + (i + 1) * nh, cols] = X_d[i, :nh]
        if degree == 2:
            Z[n + c + i * nh:n + c + (i + 1) * nh, cols] = X_d[i, nh:]
    lam = np.concatenate([lam_c, lam_d.ravel()])
    return lam, Z, np.arange(lam.size) < lam_c.size


def _upper(theta, Z):
    """One member of each conjugate pair (the one with Im >= 0; L is real, so the other is its conjugate)."""
    up = theta.imag >= 0
    lone = np.flatnonzero(~up)
    if lone.size:
        partner = np.min(np.abs(theta[up][None, :] - np.conj(theta[lone])[:, None]), axis=1, initial=np.inf)
        add = lone[partner > 1e-9 * (1 + np.abs(theta[lone]))]
        return np.concatenate([theta[up], np.conj(theta[add])]), np.column_stack([Z[:, up], np.conj(Z[:, add])])
    return theta[up], Z[:, up]


def _refine(op: _Coupled, lam0, Z0):
    """Shift-and-invert iteration with Rayleigh-Ritz on a real subspace (module docstring): (eigenvalues,
    residuals) of the coupled problem near lam0. Each conjugate pair costs one complex solve, whose real and
    imaginary parts span the pair's two directions."""
    theta, Z = np.asarray(lam0, dtype=complex), np.asarray(Z0, dtype=complex)
    res = np.full(theta.size, np.inf)
    for _ in range(REFINE_MAX_ITER):
        theta, Z = _upper(theta, Z)
        shifts = theta + 1e-12 * (1 + np.abs(theta))          # an exact eigenvalue would make the shift singular
        X = op.shifted_solve(Z, shifts)
        cplx = theta.imag > 0
        Q, _ = np.linalg.qr(np.column_stack([X.real, X[:, cplx].imag]))
        LQ = op.apply(Q)
        theta, Y = np.linalg.eig(Q.T @ LQ)
        Z = Q @ Y
        res = np.linalg.norm(LQ @ Y - Z * theta, axis=0) / np.maximum(1.0, np.abs(theta))
        if np.max(res) <= REFINE_TOL:
            break
    return theta, res


def _match(new, old):
    """For each of ``old``, the nearest of ``new`` (a permutation when they are close)."""
    d = np.abs(new[None, :] - old[:, None])
    out = np.full(old.size, -1)
    for _ in range(old.size):
        i, j = np.unravel_index(np.argmin(d), d.shape)
        out[i] = j
        d[i, :] = np.inf
        d[:, j] = np.inf
    return out


def _structured_eigs(M0: Bordered, M1: Bordered, degree: int, Om: float):
    """Block estimates for every exponent, the core and the rightmost deviations refined (module docstring)."""
    lam, Z, is_core = _block_eigs(M0, M1, degree, Om)
    op = _Coupled(M0, M1, degree)
    dev = np.flatnonzero(~is_core)
    dev = dev[np.argsort(-lam[dev].real, kind="stable")]
    k = REFINE_CANDIDATES
    while True:
        pick = np.concatenate([np.flatnonzero(is_core), dev[:k]])
        theta, res = _refine(op, lam[pick], Z[:, pick])
        j = _match(theta, lam[pick])
        out, err = lam.astype(complex).copy(), np.zeros(lam.size)
        exact = np.zeros(lam.size, dtype=bool)
        out[pick], err[pick], exact[pick] = theta[j], res[j], True
        shift = np.abs(out[dev[:k]] - lam[dev[:k]])
        bar = ESTIMATE_SAFETY * (float(np.max(shift)) if shift.size else 0.0)
        rest = dev[k:]
        err[rest] = bar
        if not rest.size or np.max(lam[rest].real) + bar < np.max(out[dev[:k]].real) or k >= dev.size:
            return out, err, exact
        k *= 2


# --------------------------------------------------------------------------------- the monodromy (reference)
def monodromy(sol: balance.HBSolution, *, rtol: float = 1e-11) -> np.ndarray:
    """The monodromy matrix of the co-rotating variational equations along a harmonic-balance orbit, integrated over
    one period (scipy's DOP853) with the models' dense Jacobians: the reference Hill's method is checked against.

    Slow (dense 2n x 2n products, n = 2 or N + 1): for tests and benchmarks, not for branches.

    Parameters
    ----------
    sol : HBSolution
        An orbit (regime 1b or 2) without a ``reason``.
    rtol : float
        DOP853's relative tolerance (atol 1e-13).

    Returns
    -------
    ndarray, shape (2n, 2n)
        Its eigenvalues are the Floquet multipliers of (eta, psi(, eps_n)); in the two-body form the deviations'
        are apart (they do not act back: :func:`stability` adds their exact ones).
    """
    if sol.reason is not None or sol.regime == "1a":
        raise ValueError("the monodromy needs an orbit of regime 1b or 2 (the fixed point's exponents are exact)")
    p, prob = sol.params, sol.problem()
    second = sol.form == "second-order"
    nq = p.N + 1 if second else 2
    S = np.concatenate([[-1.0, -1.0], np.ones(nq - 2)] * 2)          # co-rotating signs of eta, psi
    U = np.vstack([sol.U, sol.eps]) if second else sol.U

    def rhs(tau, y):
        q, v, _ = balance.states(U, sol.Omega, np.atleast_1d(sol.Omega * tau), sol.regime)
        lab = prob.lab_state(q, v, np.atleast_1d(tau))
        J = (second_order_jac(tau, lab, *prob.args, prob.gamma_n).dense() if second
             else two_body_jac(tau, lab, *prob.args, float(p.gamma_mean)))[..., 0]
        return ((S[:, None] * J * S[None, :]) @ y.reshape(2 * nq, 2 * nq)).ravel()
    r = solve_ivp(rhs, (0.0, sol.period), np.eye(2 * nq).ravel(), method="DOP853", rtol=rtol, atol=1e-13)
    return r.y[:, -1].reshape(2 * nq, 2 * nq)


# --------------------------------------------------------------------------------- verdict
def _verdict(values, trivial: bool, log: bool):
    """(verdict, deciding) from multipliers (log=False: |mu| against 1) or exponents (log=True: Re lambda)."""
    vals = np.asarray(values)
    meas = (np.abs(vals) - 1) if not log else vals.real
    order = np.argsort(-meas, kind="stable")
    vals, meas = vals[order], meas[order]
    if trivial and vals.size:
        i = int(np.argmin(np.abs(vals - 1) if not log else np.abs(vals)))      # the orbit's phase
        vals, meas = np.delete(vals, i), np.delete(meas, i)
    if vals.size == 0:
        return "stable", complex(0)
    if meas[0] > NEUTRAL_TOL:
        return "unstable", complex(vals[0])
    if meas[0] >= -NEUTRAL_TOL:
        return "neutral", complex(vals[0])
    return "stable", complex(vals[0])


def _eigs(M0, M1, nvars: int, degree: int, method: str | None, Om: float):
    method = method or ("dense" if degree * M0.n <= DENSE_LIMIT else "structured")
    if method == "dense":
        return (*_dense_eigs(M0, M1, nvars, degree, Om), "dense")
    return (*_structured_eigs(M0, M1, degree, Om), "structured")


def _deviation_exponents(sol: balance.HBSolution) -> np.ndarray:
    """Exact exponents of (mea)'s homogeneous part, lambda^2 + gamma_n lambda + Kbar = 0, per oscillator."""
    g = np.asarray(sol.params.gamma_omega, dtype=complex)
    disc = np.sqrt(g * g - 4 * sol.params.Kbar)
    return np.concatenate([(-g + disc) / 2, (-g - disc) / 2])


def stability(sol: balance.HBSolution, *, slow_flow: bool = False, method: str | None = None) -> Stability:
    """Floquet multipliers (the verdict) and, optionally, the slow flow's eigenvalues of a harmonic-balance solution.

    Parameters
    ----------
    sol : HBSolution
    slow_flow : bool
        Also the slow-flow eigenvalues (module docstring).
    method : {None, "dense", "structured"}
        How the coupled problem of the second-order form is solved (default: dense up to DENSE_LIMIT unknowns).

    Returns
    -------
    Stability
        "undefined" (NaN) for a solution with a ``reason``.
    """
    if method not in (None, "dense", "structured"):
        raise ValueError(f"method must be None, 'dense' or 'structured', got {method!r}")
    if sol.reason is not None:
        nan = np.array([complex(np.nan)])
        return Stability("undefined", complex(np.nan), nan, nan, np.array([np.nan]), np.array([False]), nan,
                         "undefined", "none", math.nan)
    M0, M1, T, nvars = hill_problem(sol)
    lam, err, exact, used = _eigs(M0, M1, nvars, 2, method, 2 * math.pi / T)
    if sol.form == "two-body":
        dev = _deviation_exponents(sol)
        lam, err = np.concatenate([lam, dev]), np.concatenate([err, np.zeros(dev.size)])
        exact = np.concatenate([exact, np.ones(dev.size, dtype=bool)])
    mult = np.exp(lam * T)
    order = np.argsort(-np.abs(mult), kind="stable")
    lam, mult, err, exact = lam[order], mult[order], err[order], exact[order]
    orbit = sol.regime != "1a"
    verdict, deciding = _verdict(mult, orbit, False)
    sf, sfv = np.array([], dtype=complex), "not computed"
    if slow_flow:
        sf = _eigs(M0, M1, nvars, 1, method, 2 * math.pi / T)[0]
        sf = sf[np.argsort(-sf.real, kind="stable")]
        sfv = _verdict(sf, orbit, True)[0]
    return Stability(verdict, deciding, mult, lam, err, exact, sf, sfv, used, T)
