"""The full N-oscillator model, Eqs. (mot1)/(motn), with its forces as named terms.

    theta_1'' = Kbar R sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)        (mot1)
    theta_n'' = Kbar R sin(Theta - theta_n) - gamma_n theta_n' + k sin(theta_1 - theta_n)    (motn)

    R exp(i Theta) = (1/(N-1)) sum_{n>=2} exp(i theta_n)                                      (Z)

The force on oscillator n is the sum of three named terms, whose powers are the three
contributions of Eq. (rate), w_n = w_n^Omega + w_n^Gamma + w_n^F:

* ``Omega``: coupling to the Omega-set, Kbar R sin(Theta - theta_n);
* ``Gamma``: friction, -gamma_n theta_n';
* ``F``: the drive F sin(tau - theta_1) on oscillator 1; for n >= 2 the coupling to oscillator 1,
  k sin(theta_1 - theta_n), through which the drive reaches the Omega-set.

One compiled kernel, :func:`_terms`, evaluates the three terms in O(N) (the mean field is expanded
with the angle-difference identity: one sin and one cos per oscillator). The right-hand side and
the power integrands both call it, so the rates come from the same code that drives the dynamics.

State ordering: y = [theta_1..theta_N, theta_1'..theta_N'] (length 2N), phases unwrapped. During an
averaging window four accumulators per oscillator and one for the weight follow (see
:mod:`hmfreduced.averaging`): y[2N:3N] = int g P^Omega, y[3N:4N] = int g P^Gamma,
y[4N:5N] = int g P^F, y[5N:6N] = int g theta', y[6N] = int g, where P^X_n = f^X_n theta_n' and g
is the sub-window taper.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .averaging import taper
from .integrate import Model, Run, run_model
from .params import Params

__all__ = ["ForceTerms", "forces", "rhs", "order_parameter", "model", "simulate", "initial_state"]


class ForceTerms(NamedTuple):
    """The three named force terms on every oscillator, each of shape (N,)."""

    Omega: np.ndarray
    Gamma: np.ndarray
    F: np.ndarray


@numba.njit(cache=True)
def _terms(tau, theta, p, gamma, Kbar, k, F, fO, fG, fF, sn, cn):
    """Fill fO, fG, fF (shape (N,)) with the force terms; sn, cn are work arrays of shape (N,)."""
    N = theta.shape[0]
    C = 0.0
    S = 0.0
    for n in range(N):
        sn[n] = np.sin(theta[n])
        cn[n] = np.cos(theta[n])
    for n in range(1, N):
        C += cn[n]
        S += sn[n]
    C /= N - 1
    S /= N - 1
    # Kbar R sin(Theta - theta_n) = Kbar (R sin Theta cos theta_n - R cos Theta sin theta_n)
    for n in range(N):
        fO[n] = Kbar * (S * cn[n] - C * sn[n])
        fG[n] = -gamma[n] * p[n]
    fF[0] = F * np.sin(tau - theta[0])
    s1 = sn[0]
    c1 = cn[0]
    for n in range(1, N):
        fF[n] = k * (s1 * cn[n] - c1 * sn[n])


@numba.njit(cache=True)
def _accumulate(tau, p, fO, fG, fF, ydot, offset, tau0, sub_len, n_sub):
    """Accumulator derivatives g P^Omega, g P^Gamma, g P^F, g theta' (each (N,)) and g at ydot[offset:]."""
    N = p.shape[0]
    g = taper(tau, tau0, sub_len, n_sub)
    for n in range(N):
        gp = g * p[n]
        ydot[offset + n] = fO[n] * gp
        ydot[offset + N + n] = fG[n] * gp
        ydot[offset + 2 * N + n] = fF[n] * gp
        ydot[offset + 3 * N + n] = gp
    ydot[offset + 4 * N] = g


@numba.njit(cache=True)
def _rhs(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub):
    """Right-hand side of (mot1)/(motn); with acc=True also the four accumulators."""
    N = gamma.shape[0]
    theta = y[:N]
    p = y[N:2 * N]
    fO = work[0]
    fG = work[1]
    fF = work[2]
    _terms(tau, theta, p, gamma, Kbar, k, F, fO, fG, fF, work[3], work[4])
    for n in range(N):
        ydot[n] = p[n]
        ydot[N + n] = fO[n] + fG[n] + fF[n]
    if acc:
        _accumulate(tau, p, fO, fG, fF, ydot, 2 * N, tau0, sub_len, n_sub)


def forces(tau: float, y: np.ndarray, params: Params) -> ForceTerms:
    """The named force terms at time tau for the state y = [theta, theta'] (shape (2N,))."""
    N = params.N
    y = np.asarray(y, dtype=float)
    if y.shape[0] < 2 * N:
        raise ValueError(f"state must have at least 2N = {2 * N} entries, got {y.shape}")
    out = np.empty((5, N))
    _terms(float(tau), np.ascontiguousarray(y[:N]), np.ascontiguousarray(y[N:2 * N]), params.gamma,
           params.Kbar, params.k, params.F, out[0], out[1], out[2], out[3], out[4])
    return ForceTerms(out[0].copy(), out[1].copy(), out[2].copy())


def rhs(tau: float, y: np.ndarray, params: Params) -> np.ndarray:
    """d/dtau of y = [theta, theta'] for Eqs. (mot1)/(motn); the sum of :func:`forces`."""
    N = params.N
    y = np.ascontiguousarray(y, dtype=float)
    if y.shape != (2 * N,):
        raise ValueError(f"state must have shape (2N,) = ({2 * N},), got {y.shape}")
    ydot = np.empty(2 * N)
    _rhs(float(tau), y, ydot, params.gamma, params.Kbar, params.k, params.F, np.empty((5, N)),
         False, 0.0, 1.0, 1)
    return ydot


def order_parameter(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R and Theta of Eq. (Z) over the Omega-set, theta[..., 1:]; theta has shape (..., N).

    Theta is returned in (-pi, pi].
    """
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1] < 2:
        raise ValueError("theta must hold N >= 2 phases along its last axis")
    Z = np.exp(1j * theta[..., 1:]).mean(axis=-1)
    return np.abs(Z), np.angle(Z)


def initial_state(params: Params, initial="rest") -> np.ndarray:
    """Initial y = [theta, theta'] (shape (2N,)).

    ``initial`` is ``"rest"`` (all phases and velocities zero), ``"corotating"`` (all phases zero,
    all velocities 1: moving with the force), or an array of shape (2N,).
    """
    N = params.N
    if isinstance(initial, str):
        if initial == "rest":
            return np.zeros(2 * N)
        if initial == "corotating":
            return np.concatenate([np.zeros(N), np.ones(N)])
        raise ValueError(f"initial must be 'rest', 'corotating' or an array of shape ({2 * N},), got {initial!r}")
    y0 = np.array(initial, dtype=float)
    if y0.shape != (2 * N,):
        raise ValueError(f"initial state must have shape (2N,) = ({2 * N},), got {y0.shape}")
    if not np.all(np.isfinite(y0)):
        raise ValueError("initial state must be finite")
    return y0


def model(params: Params) -> Model:
    """The full model as a :class:`~hmfreduced.integrate.Model` for :func:`run_model`."""
    N = params.N
    gamma, Kbar, k, F = params.gamma, params.Kbar, params.k, params.F
    work = np.empty((5, N))

    def make_rhs(acc: bool, tau0: float = 0.0, sub_len: float = 1.0, n_sub: int = 1):
        def f(tau, y, ydot):
            _rhs(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub)
        return f

    return Model(
        name="full",
        params=params,
        n_state=2 * N,
        make_rhs=make_rhs,
        phases=lambda y: y[..., :N],
        velocities=lambda y: y[..., N:2 * N],
        initial=lambda initial: initial_state(params, initial),
    )


def simulate(params: Params, **options) -> Run:
    """Integrate the full model and return the stationary rates (see :func:`run_model`).

    All keyword options of :func:`hmfreduced.integrate.run_model` apply: ``transient``,
    ``window``, ``n_sub``, ``method`` ('cvode' or 'dop853'), ``rtol``, ``atol``, ``initial``,
    ``t_eval``, ``max_steps``, ``progress``, ``checkpoint``.
    """
    if not isinstance(params, Params):
        raise TypeError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    return run_model(model(params), **options)
