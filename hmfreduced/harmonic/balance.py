"""Numerical harmonic balance of the reduced models, to any number of harmonics.

In the co-rotating variables eta = tau - theta_1 and psi = tau - Theta (Theta - theta_1 = eta - psi,
tau - theta_1 = eta) the two-body problem Eqs. (13)/(14) (m1a)/(mna) is autonomous:

    eta''   = gamma_1 (1 - eta') - F sin(eta) + Kbar sin(psi - eta)                        (m1a)
    psi''   = <gamma> (1 - psi') - k sin(psi - eta)                                        (mna)

and the deviations of Eq. (15) (mea) are linear, driven by Theta' = 1 - psi':

    eps_n'' = -Kbar eps_n - gamma_n eps_n' - (gamma_n - <gamma>) (1 - psi')                (mea)

``form="second-order"`` solves the O(sigma_gamma^2) reduction instead, in which the Omega-set's moments
m2 = <eps^2> (R = 1 - m2/2) and C = <(gamma_n - <gamma>) eps_n'> couple the deviations back
(:func:`hmfreduced.model.reduced.second_order_rhs`). Both right-hand sides and their Jacobians are those of
:mod:`hmfreduced.model.reduced` (evaluated in the lab frame at theta_1 = tau - eta, Theta = tau - psi).

The steady states of the three regimes are, in these variables:

* 1a: a fixed point (everything locked to the force);
* 1b: a periodic orbit on which psi advances by 2 pi per period (the Omega-set precesses at nu), eta librates;
* 2: a periodic orbit on which eta and psi both advance by 2 pi per period.

Ansatz: q(tau) = w phi + u(phi), phi = Omega tau, q = [eta, psi(, eps_2..eps_N)], with the winding w (0 or 1) of
the regime and u = c_0 + sum_{h=1}^{H} (a_h cos h phi + b_h sin h phi). On an orbit Omega = 1 - nu is an unknown,
fixed by the phase condition <u_psi> = 0 (1b) or <u_eta> = 0 (2); at the fixed point Omega = 1 and the harmonics
vanish exactly. The residual Omega^2 u'' - f(q, q') is projected on the 2H + 1 harmonics by an M-point trapezoidal
rule (alternating frequency-time; M >= 4H + 4, so the aliasing error is that of harmonic M - H of f, which falls
geometrically on these analytic orbits). The Jacobian is analytic, P diag(df/dq) E + Omega P diag(df/dv) E D with
E the evaluation, P the projection and D the derivative matrices, kept in the structure of
:class:`~hmfreduced.harmonic._bordered.Bordered` (the second-order deviations couple only through m2 and C), so a
Newton step costs O(N H^3) instead of O((N H)^3).

In the first-order form the deviations do not act back on (eta, psi): each harmonic of eps_n is the exact linear
response of (mea) to the same harmonic of 1 - psi', computed after the two-body Newton to the same H. Rates are
period averages of the power terms of Eq. (7) (rate) on the reconstructed phases theta_n = Theta + eps_n - <eps>,
with the full model's force terms (:func:`hmfreduced.model.kernels.force_terms`), as
:func:`hmfreduced.solve.simulate.simulate_reduced` measures them. Stability: :mod:`hmfreduced.harmonic.floquet`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._io import require_memory
from ..model.kernels import force_terms
from ..model.reduced import second_order_jac, second_order_rhs, two_body_jac, two_body_rhs
from ..params import Params
from . import closed
from ._bordered import Bordered

__all__ = ["FORMS", "Basis", "Problem", "Linearization", "HBSolution", "HBError", "solve", "newton",
           "check_harmonics", "initial_guess", "amplitude", "MAX_HARMONICS", "NEWTON_TOL"]

FORMS = ("two-body", "second-order")
# Which variables wind (advance by 2 pi per period) and which one's mean the phase condition pins.
_WINDING = {"1a": (0, 0), "1b": (0, 1), "2": (1, 1)}
_PIN = {"1b": 1, "2": 0}

# Harmonics beyond this are refused: the orbits here are analytic, their harmonics fall geometrically, and 64
# already resolves a coefficient ratio of 1e-16 for a decay ratio of 0.56 per harmonic.
MAX_HARMONICS = 64
# Newton converges when max |residual| <= NEWTON_TOL * scale, scale = 1 + F + Kbar + max gamma (the size of the
# balanced terms): 1e-12 leaves ~3 decades above the double-precision floor of the projection.
NEWTON_TOL = 1e-12
NEWTON_MAX_ITER = 40
# Step halvings of the damped Newton before it gives up (a step 2^-12 of Newton's is no longer a descent).
_MAX_HALVINGS = 12
# Samples per period for the rates (at least 4H + 8): the power products' harmonics fall geometrically, and the
# trapezoidal rule is exact for harmonics below the number of samples (measured: 32 samples agree with 2048 to 1e-15
# at H = 3-6).
_RATE_SAMPLES = 32
# Float64 numbers held per deviation and harmonic pair (the Jacobian's blocks, the Hill matrices, their
# factorisations): the memory estimate behind "too large to fit".
_NUMBERS_PER_BLOCK_ENTRY = 24
# An orbit's frequency outside (_OMEGA_MIN, _OMEGA_MAX) is no precessing state of the ansatz (Omega = 1 - nu with
# nu << 1): nu > 1/2 or nu < -1/2 is no slow precession (the largest nu of the atlas's regime-2 states is ~0.05).
_OMEGA_MIN, _OMEGA_MAX = 0.5, 1.5


class HBError(ValueError):
    """Harmonic balance refused (bad input): a one-line message."""


# --------------------------------------------------------------------------------- Fourier basis
@dataclass(frozen=True)
class Basis:
    """Real Fourier basis of H harmonics sampled at M points of one period.

    Attributes
    ----------
    H, M : int
    phi : ndarray, shape (M,)
        Sample phases 2 pi j / M.
    E : ndarray, shape (M, 2H+1)
        Coefficients [c0, a1, b1, a2, b2, ...] -> samples.
    P : ndarray, shape (2H+1, M)
        Samples -> coefficients (trapezoidal rule; P E = I for M > 2H).
    D : ndarray, shape (2H+1, 2H+1)
        d/dphi on coefficients (column convention: coefficients of u' = D c).
    T : ndarray, shape (M, (2H+1)^2)
        P[a, j] E[j, b] flattened, so that P diag(f) E = (f @ T).reshape(2H+1, 2H+1).
    """

    H: int
    M: int
    phi: np.ndarray
    E: np.ndarray
    P: np.ndarray
    D: np.ndarray
    T: np.ndarray

    @classmethod
    def make(cls, H: int, M: int | None = None) -> Basis:
        """The basis of H harmonics sampled at M equally spaced phases.

        Parameters
        ----------
        H : int
            Harmonics kept.
        M : int, optional
            Samples per period (default :func:`n_samples` (H)).

        Returns
        -------
        Basis
            With its evaluation, projection, derivative and product matrices.
        """
        M = n_samples(H) if M is None else M
        phi = 2 * np.pi * np.arange(M) / M
        E = eval_matrix(H, phi)
        P = E.T * (2.0 / M)
        P[0] *= 0.5
        nh = 2 * H + 1
        T = (P.T[:, :, None] * E[:, None, :]).reshape(M, nh * nh)
        return cls(H, M, phi, E, P, deriv_matrix(H), T)

    @property
    def nh(self) -> int:
        """Number of coefficients.

        Returns
        -------
        int
            2H + 1.
        """
        return 2 * self.H + 1

    def product(self, f, other: Basis | None = None) -> np.ndarray:
        """P diag(f) E for samples f of shape (..., M): shape (..., 2H+1, 2H+1); with ``other`` (sampled at the same
        phases) P diag(f) E_other, shape (..., 2H+1, 2H'+1).

        Parameters
        ----------
        f : array_like, shape (..., M)
            Samples of a function at the basis's phases.
        other : Basis, optional
            A basis of H' harmonics sampled at the same M phases.

        Returns
        -------
        ndarray, shape (..., 2H+1, 2H+1) or (..., 2H+1, 2H'+1)
            The matrix of the multiplication by f on coefficients (from ``other``'s into this basis's).
        """
        f = np.asarray(f, dtype=float)
        if other is None:
            return (f @ self.T).reshape(f.shape[:-1] + (self.nh, self.nh))
        T = (self.P.T[:, :, None] * other.E[:, None, :]).reshape(self.M, self.nh * other.nh)
        return (f @ T).reshape(f.shape[:-1] + (self.nh, other.nh))


def n_samples(H: int) -> int:
    """Samples per period of the projection.

    Parameters
    ----------
    H : int

    Returns
    -------
    int
        max(32, 4H + 4) (module docstring: the aliasing error is that of harmonic M - H).
    """
    return max(32, 4 * H + 4)


def eval_matrix(H: int, phi) -> np.ndarray:
    """The real Fourier basis at the phases ``phi``.

    Parameters
    ----------
    H : int
    phi : array_like, shape (M,)

    Returns
    -------
    ndarray, shape (M, 2H+1)
        [1, cos phi, sin phi, ..., cos H phi, sin H phi].
    """
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    E = np.empty((phi.size, 2 * H + 1))
    E[:, 0] = 1.0
    for h in range(1, H + 1):
        E[:, 2 * h - 1] = np.cos(h * phi)
        E[:, 2 * h] = np.sin(h * phi)
    return E


def deriv_matrix(H: int) -> np.ndarray:
    """d/dphi on the coefficients [c0, a1, b1, ...].

    Parameters
    ----------
    H : int

    Returns
    -------
    ndarray, shape (2H+1, 2H+1)
        D with D c the coefficients of u' for those c of u (column convention).
    """
    D = np.zeros((2 * H + 1, 2 * H + 1))
    for h in range(1, H + 1):
        D[2 * h - 1, 2 * h] = h       # d/dphi (a cos + b sin) = h b cos - h a sin
        D[2 * h, 2 * h - 1] = -h
    return D


def states(U, Om: float, phi, regime: str):
    """The ansatz q = w phi + u(phi) sampled at the phases ``phi`` (module docstring).

    Parameters
    ----------
    U : array_like, shape (n_q, 2H+1)
        Coefficients of the rows eta, psi (, eps_n ...).
    Om : float
        The base frequency (v = Om dq/dphi).
    phi : array_like, shape (M,)
    regime : {"1a", "1b", "2"}
        Sets the windings w.

    Returns
    -------
    q, v, dq : ndarray, each shape (n_q, M)
        Positions, velocities d/dtau and d/dphi of the positions.
    """
    U = np.asarray(U, dtype=float)
    H = (U.shape[1] - 1) // 2
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    E = eval_matrix(H, phi)
    w = np.zeros((U.shape[0], 1))
    w[:2, 0] = _WINDING[regime]
    q = w * phi[None, :] + U @ E.T
    dq = w + (U @ deriv_matrix(H).T) @ E.T
    return q, Om * dq, dq


def amplitude(U, h: int = 1) -> np.ndarray:
    """Amplitude of one harmonic.

    Parameters
    ----------
    U : array_like, shape (..., 2H+1)
    h : int

    Returns
    -------
    ndarray, shape (...)
        sqrt(a_h^2 + b_h^2) of each row (0 beyond H).
    """
    U = np.asarray(U)
    if 2 * h >= U.shape[-1] + 1:
        return np.zeros(U.shape[:-1])
    return np.hypot(U[..., 2 * h - 1], U[..., 2 * h])


# --------------------------------------------------------------------------------- linearisation
@dataclass(frozen=True)
class Linearization:
    """df/dq and df/dv of the co-rotating accelerations at the samples, in the reduced models' structure.

    "core" = (eta, psi); n, l run over the m deviations (m = 0 in the first-order form, whose deviations do not act
    back). Shapes: core_q, core_v (2, 2, M); core_eps (2, m, M), core_deps (2, m); eps_q (m, 2, M), eps_v (m, 2);
    diag_q (m, M), diag_v (m,); common_q (m, M), common_v (m,) -- as
    :class:`hmfreduced.model.reduced.SecondOrderJacobian`, with the co-rotating signs.
    """

    core_q: np.ndarray
    core_v: np.ndarray
    core_eps: np.ndarray
    core_deps: np.ndarray
    eps_q: np.ndarray
    eps_v: np.ndarray
    diag_q: np.ndarray
    diag_v: np.ndarray
    common_q: np.ndarray
    common_v: np.ndarray

    def jv_times(self, dq):
        """(df/dv) dq at each sample, for dq of shape (2 + m, M).

        Parameters
        ----------
        dq : ndarray, shape (2 + m, M)
            Values at the samples of the rows eta, psi, eps_n.

        Returns
        -------
        ndarray, shape (2 + m, M)
            The velocity part of the linearised accelerations applied to ``dq``.
        """
        out = np.einsum("ijM,jM->iM", self.core_v, dq[:2])
        if self.diag_v.size:
            de = dq[2:]
            out = out + self.core_deps @ de
            eps = np.einsum("nj,jM->nM", self.eps_v, dq[:2]) + self.diag_v[:, None] * de + (self.common_v @ de)[None]
            out = np.vstack([out, eps])
        return out


def operators(lin: Linearization, basis: Basis, Om: float, dev: Basis | None = None) -> tuple[Bordered, Bordered]:
    """(M0, M1): the linearised harmonic-balance operator at fixed Omega and its first-order part in a Floquet
    exponent lambda: a perturbation e^{lambda tau} p(phi) of the samples obeys (lambda^2 + lambda M1 + M0) p = 0
    (Hill's method, :mod:`hmfreduced.harmonic.floquet`); M0 is also the Jacobian of the residual in the
    coefficients. Core unknowns: the coefficients of eta then psi in ``basis``; blocks: those of each deviation in
    ``dev`` (default ``basis``; both sampled at the same phases, those of ``lin``).

    Parameters
    ----------
    lin : Linearization
    basis : Basis
    Om : float
    dev : Basis, optional

    Returns
    -------
    M0, M1 : Bordered
    """
    dev = basis if dev is None else dev
    nc, nd, Dc, Dd = basis.nh, dev.nh, basis.D, dev.D
    m = lin.diag_v.shape[0]
    Bq, Bv = basis.product(lin.core_q), basis.product(lin.core_v)          # (2, 2, nc, nc)
    two = np.eye(2)[:, :, None, None]
    C0 = _core_matrix((Om * Om * Dc @ Dc)[None, None] * two - Bq - Om * Bv @ Dc)
    C1 = _core_matrix((2 * Om * Dc)[None, None] * two - Bv)
    Scd, Sdc = basis.P @ dev.E, dev.P @ basis.E                             # the harmonics both keep
    R0 = -(basis.product(lin.core_eps, dev) + Om * lin.core_deps[..., None, None] * (Scd @ Dd))      # (2, m, nc, nd)
    L0 = -(dev.product(lin.eps_q, basis) + Om * lin.eps_v[..., None, None] * (Sdc @ Dc))            # (m, 2, nd, nc)
    R0 = R0.transpose(0, 2, 1, 3).reshape(2 * nc, m, nd)
    L0 = L0.transpose(0, 2, 1, 3).reshape(m, nd, 2 * nc)
    R1 = np.einsum("il,ab->ialb", -lin.core_deps, Scd).reshape(2 * nc, m, nd)
    L1 = np.einsum("nj,ab->najb", -lin.eps_v, Sdc).reshape(m, nd, 2 * nc)
    eye = np.eye(nd)
    B0 = Om * Om * Dd @ Dd - dev.product(lin.diag_q) - Om * lin.diag_v[:, None, None] * Dd
    B1 = 2 * Om * Dd - lin.diag_v[:, None, None] * eye
    W0 = -(dev.product(lin.common_q) + Om * lin.common_v[:, None, None] * Dd)
    W1 = -lin.common_v[:, None, None] * eye
    return Bordered(C0, R0, L0, B0, W0), Bordered(C1, R1, L1, B1, W1)


def _core_matrix(X):
    """(2, 2, nh, nh) blocks -> the (2 nh, 2 nh) matrix."""
    return X.transpose(0, 2, 1, 3).reshape(2 * X.shape[2], 2 * X.shape[3])


# --------------------------------------------------------------------------------- the equations
class Problem:
    """The harmonic-balance equations of one regime, reduced model and parameter set.

    Unknowns x (a flat vector): the coefficients of eta, then of psi, then Omega (orbits only), then the
    deviations' coefficients (second-order form only), each variable's 2H + 1 coefficients [c0, a1, b1, ...].

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}
    H : int
    form : {"two-body", "second-order"}
    basis : Basis, optional
        The Fourier basis of H harmonics (made when not given; a continuation passes one).
    """

    def __init__(self, params: Params, regime: str, H: int, form: str = "two-body", basis: Basis | None = None):
        if not isinstance(params, Params):
            raise HBError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
        if regime not in closed.REGIMES:
            raise HBError(f"unknown regime {regime!r}; expected one of " + ", ".join(repr(r) for r in closed.REGIMES))
        if form not in FORMS:
            raise HBError(f"form must be one of {', '.join(FORMS)}, got {form!r}")
        self.params, self.regime, self.form, self.H = params, regime, form, H
        self.basis = Basis.make(H) if basis is None else basis
        self.nh = self.basis.nh
        self.m = params.N - 1 if form == "second-order" else 0
        self.orbit = regime != "1a"
        self.n_core = 2 * self.nh + (1 if self.orbit else 0)
        self.args = (float(params.Kbar), float(params.k), float(params.F), float(params.gamma1))
        self.gamma_n = np.asarray(params.gamma_omega, dtype=float)
        self.scale = 1.0 + params.F + params.Kbar + float(np.max(params.gamma))

    @property
    def n(self) -> int:
        """Number of unknowns.

        Returns
        -------
        int
            2 (2H+1) core coefficients, 1 for Omega (orbits), and m (2H+1) for the deviations.
        """
        return self.n_core + self.m * self.nh

    def unpack(self, x) -> tuple[np.ndarray, float]:
        """(U, Omega): coefficients of shape (2 + m, 2H+1) and the frequency (1 at the fixed point).

        Parameters
        ----------
        x : ndarray, shape (n,)
            Unknowns (the class docstring's layout).

        Returns
        -------
        U : ndarray, shape (2 + m, 2H+1)
            Coefficients of eta, psi and the deviations.
        Omega : float
            The base frequency (1.0 in regime 1a, which has no Omega unknown).
        """
        nh = self.nh
        core = x[:2 * nh].reshape(2, nh)
        U = np.vstack([core, x[self.n_core:].reshape(self.m, nh)]) if self.m else core
        return U, (float(x[2 * nh]) if self.orbit else 1.0)

    def pack(self, U, Om) -> np.ndarray:
        """Inverse of :meth:`unpack`: the unknowns from the coefficients and the frequency.

        Parameters
        ----------
        U : array_like, shape (2 + m, 2H+1)
            Coefficients of eta, psi and the deviations.
        Om : float
            The base frequency (ignored in regime 1a).

        Returns
        -------
        ndarray, shape (n,)
            Unknowns (the class docstring's layout).
        """
        parts = [np.asarray(U[:2], dtype=float).ravel()]
        if self.orbit:
            parts.append([float(Om)])
        if self.m:
            parts.append(np.asarray(U[2:], dtype=float).ravel())
        return np.concatenate(parts)

    def lab_state(self, q, v, tau):
        """The lab-frame state [theta_1, Theta, eps, theta_1', Theta', eps'] of co-rotating samples (q, v at tau).

        Parameters
        ----------
        q, v : ndarray, shape (2 + m, M)
            Co-rotating positions and velocities: eta, psi (, eps_n).
        tau : ndarray, shape (M,)
            Times of the samples.

        Returns
        -------
        ndarray, shape (2 (2 + m), M)
            theta_1 = tau - eta, Theta = tau - psi, eps_n, and their velocities 1 - eta', 1 - psi', eps_n'.
        """
        return np.vstack([tau - q[0], tau - q[1], q[2:], 1 - v[0], 1 - v[1], v[2:]])

    def accelerations(self, q, v, tau):
        """f(q, v): the co-rotating accelerations (eta'', psi''(, eps_n'')) at the samples.

        Parameters
        ----------
        q, v : ndarray, shape (2 + m, M)
            Co-rotating positions and velocities.
        tau : ndarray, shape (M,)
            Times of the samples.

        Returns
        -------
        ndarray, shape (2 + m, M)
            The accelerations of the reduced model of ``form`` (:mod:`hmfreduced.model.reduced`).
        """
        y = self.lab_state(q, v, tau)
        if self.m:
            a = second_order_rhs(tau, y, *self.args, self.gamma_n)[self.m + 2:]
        else:
            a = two_body_rhs(tau, y, *self.args, float(self.params.gamma_mean))[2:]
        a[:2] *= -1.0               # eta'' = -theta_1'', psi'' = -Theta''
        return a

    def linearization(self, q, v, tau) -> Linearization:
        """df/dq, df/dv at the samples (co-rotating: the core's sign flips cancel in the core block).

        Parameters
        ----------
        q, v : ndarray, shape (2 + m, M)
            Co-rotating positions and velocities.
        tau : ndarray, shape (M,)
            Times of the samples.

        Returns
        -------
        Linearization
            The derivatives of :meth:`accelerations` (empty deviation parts in the two-body form).
        """
        y = self.lab_state(q, v, tau)
        M = q.shape[1]
        if not self.m:
            J = two_body_jac(tau, y, *self.args, float(self.params.gamma_mean))
            e2, e1, e0 = np.zeros((2, 0, M)), np.zeros((2, 0)), np.zeros((0, M))
            return Linearization(J[2:, :2], J[2:, 2:], e2, e1, np.zeros((0, 2, M)), np.zeros((0, 2)), e0,
                                 np.zeros(0), e0, np.zeros(0))
        j = second_order_jac(tau, y, *self.args, self.gamma_n)
        core_v = np.broadcast_to(np.asarray(j.core_v)[:, :, None], (2, 2, M))
        return Linearization(j.core_q, core_v, -j.core_eps, -j.core_deps, -j.eps_q, -j.eps_v, j.diag_q, j.diag_v,
                             j.common_q, j.common_v)

    def residual(self, x, *, jacobian: bool = True):
        """The harmonic-balance residual.

        Parameters
        ----------
        x : ndarray
            Unknowns (the class docstring's layout).
        jacobian : bool

        Returns
        -------
        G : ndarray
            Residual, ordered as the unknowns: eta, psi, the phase condition (orbits), the deviations.
        J : Bordered
            dG/dx (only with ``jacobian``).
        """
        b = self.basis
        U, Om = self.unpack(x)
        q, v, dq = states(U, Om, b.phi, self.regime)
        tau = b.phi / Om
        f = self.accelerations(q, v, tau)
        Rm = Om * Om * (U @ (b.D @ b.D).T) - f @ b.P.T
        G = self._flat(Rm, U)
        if not jacobian:
            return G
        lin = self.linearization(q, v, tau)
        M0, _ = operators(lin, b, Om)
        if not self.orbit:
            return G, M0
        dOm = 2 * Om * (U @ (b.D @ b.D).T) - lin.jv_times(dq) @ b.P.T          # dR/dOmega, (2 + m, nh)
        pin = np.zeros(2 * self.nh)
        pin[_PIN[self.regime] * self.nh] = 1.0
        return G, M0.extend(dOm[:2].ravel(), dOm[2:], pin, np.zeros((self.m, self.nh)), 0.0)

    def _flat(self, Rm, U):
        parts = [Rm[:2].ravel()]
        if self.orbit:
            parts.append([U[_PIN[self.regime], 0]])
        if self.m:
            parts.append(Rm[2:].ravel())
        return np.concatenate(parts)


# --------------------------------------------------------------------------------- Newton
def newton(fun, x0, tol: float, max_iter: int = NEWTON_MAX_ITER):
    """Damped Newton on ``fun(x) -> (G, J)`` with J a :class:`Bordered`.

    A step is halved (up to 12 times) until max|G| decreases; it fails on a singular Jacobian or no descent.

    Parameters
    ----------
    fun : callable
    x0 : ndarray
    tol : float
        Absolute tolerance on max|G|.
    max_iter : int

    Returns
    -------
    x : ndarray
    converged : bool
    iterations : int
    residual : float
        max|G| at x.
    """
    x = np.array(x0, dtype=float)
    G, J = fun(x)
    r = float(np.max(np.abs(G)))
    for it in range(1, max_iter + 1):
        if not np.isfinite(r):
            return x, False, it, r
        if r <= tol:
            return x, True, it - 1, r
        try:
            dx = J.solve(-G)
        except np.linalg.LinAlgError:
            return x, False, it, r
        lam = 1.0
        for _ in range(_MAX_HALVINGS):
            xn = x + lam * dx
            Gn, Jn = fun(xn)
            rn = float(np.max(np.abs(Gn)))
            if (np.isfinite(rn) and rn < r * (1 - 1e-4 * lam)) or rn <= tol:
                break
            lam *= 0.5
        else:
            return x, False, it, r
        x, G, J, r = xn, Gn, Jn, rn
    return x, bool(r <= tol), max_iter, r


# --------------------------------------------------------------------------------- solutions
@dataclass(frozen=True)
class HBSolution:
    """A harmonic-balance steady state of one reduced model.

    Attributes
    ----------
    regime : {"1a", "1b", "2"}
    params : Params
    form : {"two-body", "second-order"}
    H : int
        Harmonics kept.
    U : ndarray, shape (2, 2H+1)
        Fourier coefficients [c0, a1, b1, a2, b2, ...] of u = q - w phi for q = [eta, psi].
    Omega : float
        Base frequency of the orbit in tau (1 - nu; 1 at the fixed point).
    eps : ndarray, shape (N-1, 2H+1)
        Coefficients of the deviations eps_n (the exact per-harmonic response of (mea) in the two-body form).
    converged : bool
    iterations : int
    residual : float
        max ``|G|`` at the end, relative to the size of the balanced terms.
    reason : str or None
        Why there is no solution (then every rate is NaN), None when converged inside the ansatz.
    """

    regime: str
    params: Params
    form: str
    H: int
    U: np.ndarray
    Omega: float
    eps: np.ndarray
    converged: bool
    iterations: int
    residual: float
    reason: str | None = None

    def problem(self) -> Problem:
        """The equations this solution solves.

        Returns
        -------
        Problem
            Made from the solution's params, regime, H and form.
        """
        return Problem(self.params, self.regime, self.H, self.form)

    @property
    def x(self) -> np.ndarray:
        """The Newton unknowns (:class:`Problem`): eta, psi, Omega (orbits), the deviations (second-order form).

        Returns
        -------
        ndarray, shape (n,)
            As :meth:`Problem.pack` lays them out.
        """
        prob = self.problem()
        return prob.pack(np.vstack([self.U, self.eps]) if prob.m else self.U, self.Omega)

    @property
    def nu(self) -> float:
        """The precession frequency 1 - Omega (0 at the fixed point).

        Returns
        -------
        float
            nu (0.0 in regime 1a).
        """
        return 1.0 - self.Omega if self.regime != "1a" else 0.0

    @property
    def period(self) -> float:
        """Period of the orbit in tau.

        Returns
        -------
        float
            2 pi / Omega.
        """
        return 2 * np.pi / self.Omega

    def samples(self, M: int = _RATE_SAMPLES, phi=None, deviations: bool = True):
        """(tau, q, v) at M points of one period (or at the phases ``phi``); q, v of shape (N+1, M): eta, psi,
        eps_2..eps_N (only eta, psi with ``deviations=False``).

        Parameters
        ----------
        M : int
            Number of equally spaced samples of one period (used when ``phi`` is not given).
        phi : array_like, optional
            Phases of the samples (tau = phi / Omega).
        deviations : bool
            Include the deviations' rows.

        Returns
        -------
        tau : ndarray, shape (M,)
            Times of the samples.
        q, v : ndarray, shape (N+1, M) or (2, M)
            Co-rotating positions and velocities.
        """
        phi = 2 * np.pi * np.arange(M) / M if phi is None else np.atleast_1d(np.asarray(phi, dtype=float))
        q, v, _ = states(np.vstack([self.U, self.eps]) if deviations else self.U, self.Omega, phi, self.regime)
        return phi / self.Omega, q, v

    def rates(self, M: int = _RATE_SAMPLES):
        """(w_Omega, w_Gamma, w_F), each shape (N,): period averages of the power terms of Eq. (7) (rate).

        Parameters
        ----------
        M : int
            Samples of the period for the average (raised to at least 4H + 8).

        Returns
        -------
        w_Omega, w_Gamma, w_F : ndarray, each shape (N,)
            Rates of oscillator 1 then the Omega-set's oscillators; NaN when there is no solution (``reason``).
        """
        p = self.params
        N = p.N
        if self.reason is not None:
            return tuple(np.full(N, np.nan) for _ in range(3))
        M = max(M, 4 * self.H + 8)
        tau, q, v = self.samples(M)
        theta = np.empty((N, M))
        vel = np.empty((N, M))
        theta[0], vel[0] = tau - q[0], 1 - v[0]
        theta[1:] = (tau - q[1]) + q[2:] - q[2:].mean(axis=0)
        vel[1:] = (1 - v[1]) + v[2:] - v[2:].mean(axis=0)
        acc = np.zeros((3, N))
        fO, fG, fF, sn, cn = (np.empty(N) for _ in range(5))
        gamma = np.asarray(p.gamma, dtype=float)
        for j in range(M):
            th, pv = np.ascontiguousarray(theta[:, j]), np.ascontiguousarray(vel[:, j])
            force_terms(float(tau[j]), th, pv, gamma, float(p.Kbar), float(p.k), float(p.F), fO, fG, fF, sn, cn)
            acc[0] += fO * pv
            acc[1] += fG * pv
            acc[2] += fF * pv
        acc /= M
        return acc[0], acc[1], acc[2]

    def quantities(self) -> dict:
        """Amplitudes and frequencies named as :func:`hmfreduced.harmonic.solve`'s (first harmonics).

        Returns
        -------
        dict
            Regime 1a: Phi, eta, eps, harmonics; regime 1b: A, nu, eta_mean, eta_amp, eps_amp, eps_mean,
            harmonics; regime 2: a1, A, nu, Theta0, eps_amp, eps_mean, harmonics. Values NaN (all but harmonics)
            when there is no solution (``reason``).
        """
        bad = self.reason is not None
        U = np.full_like(self.U, np.nan) if bad else self.U
        nan_eps = np.full(self.params.N - 1, np.nan)
        eps_amp = nan_eps if bad else amplitude(self.eps)
        eps_mean = nan_eps if bad else self.eps[:, 0].copy()
        nu = math.nan if bad else self.nu
        if self.regime == "1a":
            return {"Phi": float(U[1, 0]), "eta": float(U[0, 0]), "eps": eps_mean, "harmonics": self.H}
        if self.regime == "1b":
            return {"A": float(amplitude(U[1])), "nu": nu, "eta_mean": float(U[0, 0]), "eta_amp": float(amplitude(U[0])),
                    "eps_amp": eps_amp, "eps_mean": eps_mean, "harmonics": self.H}
        return {"a1": float(amplitude(U[0])), "A": float(amplitude(U[1])), "nu": nu, "Theta0": float(-U[1, 0]),
                "eps_amp": eps_amp, "eps_mean": eps_mean, "harmonics": self.H}

    def tail(self) -> float:
        """Largest amplitude of harmonic H relative to that of harmonic 1 (0 at the fixed point).

        Returns
        -------
        float
            max over eta, psi of ``|U_H|``, over max of ``|U_1|`` (0.0 for H < 2 or a zero first harmonic).
        """
        if self.regime == "1a" or self.H < 2:
            return 0.0
        a1 = np.max(amplitude(self.U, 1))
        return float(np.max(amplitude(self.U, self.H)) / a1) if a1 > 0 else 0.0


def deviation_response(params: Params, regime: str, U, Om: float) -> np.ndarray:
    """Exact per-harmonic solution of (mea), Eq. (15), driven by Theta' = 1 - psi'.

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}
    U : array_like, shape (2, 2H+1)
        Coefficients of eta and psi.
    Om : float

    Returns
    -------
    ndarray, shape (N-1, 2H+1)
        Coefficients of eps_2..eps_N.
    """
    H = (np.shape(U)[1] - 1) // 2
    s = -Om * (deriv_matrix(H) @ U[1])                      # Theta' = 1 - Om w - Om u_psi'
    s[0] += 1.0 - Om * _WINDING[regime][1]
    g = np.asarray(params.gamma_omega, dtype=float)
    dg = g - params.gamma_mean
    out = np.zeros((g.size, 2 * H + 1))
    out[:, 0] = -dg * s[0] / params.Kbar
    for h in range(1, H + 1):
        z = s[2 * h - 1] - 1j * s[2 * h]      # a cos + b sin = Re[(a - i b) e^{i h phi}]
        wh = h * Om
        Z = -dg * z / (params.Kbar - wh * wh + 1j * wh * g)
        out[:, 2 * h - 1] = Z.real
        out[:, 2 * h] = -Z.imag
    return out


def check_harmonics(H, params: Params | None = None, form: str = "two-body") -> int:
    """The number of harmonics, checked.

    Parameters
    ----------
    H : int
    params : Params, optional
        With it, the memory the harmonic balance of ``form`` needs is checked too.
    form : {"two-body", "second-order"}

    Returns
    -------
    int
        H; HBError (one line) unless an integer in 1..MAX_HARMONICS whose problem fits in memory.
    """
    if isinstance(H, bool) or not isinstance(H, (int, np.integer)):
        raise HBError(f"harmonics must be an integer >= 1, got {H!r}")
    H = int(H)
    if H < 1:
        raise HBError(f"harmonics must be >= 1, got {H}")
    if H > MAX_HARMONICS:
        raise HBError(f"harmonics = {H} is more than {MAX_HARMONICS}, beyond which the orbits here have no "
                      f"resolvable harmonic left")
    if params is not None:
        m = params.N - 1 if form == "second-order" else 1
        nh = 2 * H + 1
        try:
            require_memory(8.0 * _NUMBERS_PER_BLOCK_ENTRY * m * nh * max(nh, n_samples(H)),
                           f"the harmonic balance with harmonics = {H} at N = {params.N} ({form})")
        except ValueError as exc:
            raise HBError(f"{exc}: too large to fit; use fewer harmonics or a smaller N") from None
    return H


def initial_guess(params: Params, regime: str, H: int) -> np.ndarray:
    """Two-body unknowns from the closed forms (source "derived", :mod:`.closed`): the mean values and the frequency
    from the closed forms, the first harmonic's complex amplitude from the linear response whose modulus they give;
    higher harmonics 0.

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}
    H : int

    Returns
    -------
    ndarray
        The two-body :class:`Problem`'s unknowns (eta, psi, and Omega on an orbit).
    """
    cf = closed.solve(params, regime, source="derived").quantities
    U = np.zeros((2, 2 * H + 1))
    g, g1, Kbar, k, F = params.gamma_mean, params.gamma1, params.Kbar, params.k, params.F
    if regime == "1a":
        U[0, 0] = math.asin(min(max(params.Gamma / F, -1.0), 1.0))
        U[1, 0] = U[0, 0] + math.asin(min(max(g / k, -1.0), 1.0))
        return U.ravel()
    nu = float(cf["nu"]) if np.isfinite(cf["nu"]) else 0.0
    Om = 1.0 - nu
    if regime == "1b":
        # psi = phi + p: Om^2 p'' + g Om p' ~ -k sin(phi); eta'' + g1 eta' + F eta ~ g1 + Kbar sin(phi)
        P1 = 1j * k / (-Om * Om + 1j * g * Om)
        E1 = -1j * Kbar / (F - Om * Om + 1j * g1 * Om)
        U[0, 0] = float(cf["eta_mean"]) if np.isfinite(cf["eta_mean"]) else g1 / F
        U[0, 1], U[0, 2] = E1.real, -E1.imag
        U[1, 1], U[1, 2] = P1.real, -P1.imag
    else:
        # theta_1 = nu tau + x1, Theta = nu tau + Theta0 + X: the linear response to F sin(phi)
        Th0 = float(cf["Theta0"]) if np.isfinite(cf["Theta0"]) else 0.0
        c0 = math.cos(Th0)
        A = np.array([[-Om * Om + 1j * g1 * Om + Kbar * c0, -Kbar * c0], [-k * c0, -Om * Om + 1j * g * Om + k * c0]])
        Z1, Z = np.linalg.solve(A, np.array([-1j * F, 0.0]))
        U[0, 1], U[0, 2] = -Z1.real, Z1.imag              # eta = phi - x1, psi = phi - Theta0 - X
        U[1, 0] = -Th0
        U[1, 1], U[1, 2] = -Z.real, Z.imag
    return np.append(U.ravel(), Om)


def ansatz_left(U, Om: float, regime: str, params: Params) -> str | None:
    """Why a converged solution lies outside its regime's ansatz.

    Parameters
    ----------
    U : ndarray, shape (2, 2H+1)
    Om : float
    regime : {"1a", "1b", "2"}
    params : Params

    Returns
    -------
    str or None
        An orbit's frequency far from 1 (no slow precession), a 1b lag librating by pi or more, a regime-2 nu the
        Omega-set cannot follow (:func:`hmfreduced.harmonic.closed.follow_reason`); None inside the ansatz.
    """
    if regime == "1a":
        return None
    if not _OMEGA_MIN < Om < _OMEGA_MAX:
        return (f"the orbit's frequency Omega = 1 - nu = {Om:.4g} is outside ({_OMEGA_MIN:g}, {_OMEGA_MAX:g}): no slow "
                f"precession (nu << 1)")
    if regime == "1b":
        H = (U.shape[1] - 1) // 2
        phi = 2 * np.pi * np.arange(4 * H + 8) / (4 * H + 8)
        eta = U[0] @ eval_matrix(H, phi).T
        if np.max(np.abs(eta - U[0, 0])) >= np.pi:
            return "eta librates by pi or more: oscillator 1 slips, it is not entrained"
    if regime == "2":
        return closed.follow_reason(params, 1.0 - Om)
    return None


def finish(prob: Problem, x, converged: bool, iterations: int, residual: float) -> HBSolution:
    """The :class:`HBSolution` of unknowns ``x`` of ``prob``.

    Parameters
    ----------
    prob : Problem
    x : ndarray
    converged : bool
    iterations : int
    residual : float

    Returns
    -------
    HBSolution
        With the reason it is no steady state, if any (Newton failed, or :func:`ansatz_left`).
    """
    U, Om = prob.unpack(x)
    if not converged:
        reason = f"Newton did not converge in {iterations} iterations (residual {residual:.2g} of the balanced terms)"
    else:
        reason = ansatz_left(U, Om, prob.regime, prob.params)
    if prob.m:
        eps, U = U[2:].copy(), U[:2].copy()
    else:
        U = U.copy()
        eps = deviation_response(prob.params, prob.regime, U, Om)
    return HBSolution(prob.regime, prob.params, prob.form, prob.H, U, float(Om), eps, bool(converged),
                      int(iterations), float(residual), reason)


def _nan_solution(prob: Problem, reason: str, iterations: int = 0, residual: float = math.nan) -> HBSolution:
    nh = prob.nh
    return HBSolution(prob.regime, prob.params, prob.form, prob.H, np.full((2, nh), np.nan), math.nan,
                      np.full((prob.params.N - 1, nh), np.nan), False, iterations, residual, reason)


def solve(params: Params, regime: str, harmonics: int = 3, *, form: str = "two-body", x0=None,
          tol: float = NEWTON_TOL) -> HBSolution:
    """Harmonic-balance steady state of ``regime`` for a reduced model, by Newton from the closed forms.

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}
        1a: fixed point of (m1a)/(mna), Eqs. (13)/(14); 1b, 2: the periodic orbit (module docstring).
    harmonics : int
        H >= 1 harmonics of the base frequency Omega (1a: exact for any H, its harmonics vanish).
    form : {"two-body", "second-order"}
        The first-order reduction, Eqs. (13)-(15), or the O(sigma_gamma^2) one (:mod:`hmfreduced.model.reduced`).
    x0 : ndarray, optional
        Starting unknowns (:class:`Problem`'s layout); default from the closed forms (:func:`initial_guess`;
        the second-order form starts from the first-order solution).
    tol : float
        Newton tolerance relative to the size of the balanced terms.

    Returns
    -------
    HBSolution
        With ``reason`` set (and NaN rates) when a necessary condition fails or Newton does not converge.

    Examples
    --------
    >>> from hmfreduced.cases import CASES
    >>> from hmfreduced.harmonic import closed
    >>> p = CASES["fig3A"].params()
    >>> s = solve(p, "1b", 3)                  # the paper's one-harmonic nu, Eq. (26) (nu1b), is 1 % off here
    >>> s.reason is None and abs(s.nu / closed.solve(p, "1b").nu - 1) < 0.02
    True
    """
    H = check_harmonics(harmonics, params if isinstance(params, Params) else None, form)
    prob = Problem(params, regime, H, form)
    reason = closed.existence(params, regime)
    if reason is not None:
        return _nan_solution(prob, reason)
    if x0 is None:
        x0 = initial_guess(params, regime, H)
        if prob.m:
            first = solve(params, regime, H, tol=tol)
            if first.reason is not None:
                return _nan_solution(prob, first.reason, first.iterations, first.residual)
            x0 = prob.pack(np.vstack([first.U, first.eps]), first.Omega)
    x, ok, it, r = newton(lambda z: prob.residual(z), x0, tol * prob.scale)
    return finish(prob, x, ok, it, r / prob.scale)
