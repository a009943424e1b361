"""Reduced models: the self-consistent two-body problem plus the linear deviations (Sect. III).

Two-body equations for oscillator 1 and the mean phase Theta of the Omega-set, under R = 1,
decorrelated friction and Kbar >> k:

    theta_1'' = Kbar sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)       (m1a)
    Theta''   = -<gamma> Theta' + k sin(theta_1 - Theta)                                 (mna)

and the deviations epsilon_n = theta_n - Theta of the Omega-set (n = 2..N):

    epsilon_n'' = -Kbar epsilon_n - gamma_n epsilon_n' - (gamma_n - <gamma>) Theta'      (mea)

``form="linearised"`` replaces (m1a)/(mna) by their regime-1 linearisation in eta = tau - theta_1
(valid when oscillator 1 is entrained, Eq. reg1):

    eta''   = Kbar sin(tau - Theta) - gamma_1 (eta' - 1) - F eta                          (m1r1)
    Theta'' = -<gamma> Theta' + k sin(tau - Theta)                                        (mnr1)

integrated here in terms of theta_1 = tau - eta.

``form="second-order"`` keeps what the reduction drops at O(sigma_gamma^2) (derivations/second_order.py):
the order parameter's deficit R = 1 - m2/2 with m2 = <eps^2>, the friction-velocity correlation
C = <(gamma_n - <gamma>) eps_n'>, and the coupling of the deviations to oscillator 1 to second order in eps::

    theta_1'' = Kbar R sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)
    Theta''   = -<gamma> Theta' - C + k R sin(theta_1 - Theta)
    eps_n''   = -Kbar eps_n - gamma_n eps_n' - (gamma_n - <gamma>) Theta' + C
                - k cos(theta_1 - Theta) eps_n - (k/2) sin(theta_1 - Theta) (eps_n^2 - m2)

Averaged over the Omega-set the last equation is homogeneous in <eps>, so sum_n eps_n = 0 holds
exactly (C is the force that keeps the mean of the deviations at zero); dropped: O(sigma^3) (the
third moment <eps^3>, the cubic terms of Kbar R sin(Theta_Z - theta_n)).

The rates are computed exactly as for the full
model (:func:`hmfreduced.model.kernels.full_rhs_block` and the same window outputs) on the reconstructed phases
theta_n = Theta + epsilon_n - <epsilon>, so reduced and full numerics differ only by their dynamics.
The mean deviation is removed because Theta is the mean phase <theta> by definition, while (mea)
keeps sum_n epsilon_n = 0 only to O(sigma_gamma^2): its oscillation at the forcing frequency,
multiplied by the O(Kbar) swing of the coupling power, would otherwise bias w_1^Omega (by 13% in
Fig. 3A's case; see tests/test_reduced.py).

State ordering: positions q = [theta_1, Theta, epsilon_2..epsilon_N] (N + 1), then their
velocities; n_state = 2N + 2. Accumulators follow as in :mod:`hmfreduced.full`.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ..averaging import accumulator_size
from ..params import Params
from .contract import CONSTANT, Model, Phase, Schedule
from .full import window_args, window_quadrature
from .kernels import blend, finish_window, full_rhs_block, mean_field, ramped, window_outputs
from .sincos import sincos

__all__ = ["FORMS", "model", "rhs", "to_reduced_state", "two_body_rhs", "two_body_jac", "linearised_rhs",
           "linearised_jac", "deviation_rhs", "second_order_rhs", "second_order_jac", "SecondOrderJacobian",
           "two_body_args"]

FORMS = ("two-body", "linearised", "second-order")


@numba.njit(cache=True)
def _deviations(y, ydot, gamma, Kbar, gmean, V, M):
    """(mea) for the Omega-set's deviations: ydot[M+2:2M] from eps_n, eps_n' (vectorised over slices)."""
    N = gamma.shape[0]
    e, de, g, out = y[2:M], y[M + 2:2 * M], gamma[1:N], ydot[M + 2:2 * M]
    for i in range(N - 1):
        out[i] = -Kbar * e[i] - g[i] * de[i] - (g[i] - gmean) * V


@numba.njit(cache=True)
def _second_order(tau, y, ydot, gamma, Kbar, k, F, gmean, M):
    """The O(sigma_gamma^2) reduction (module docstring) into ydot[M:2M]."""
    N = gamma.shape[0]
    th1, Th, v1, V = y[0], y[1], y[M], y[M + 1]
    e, de, g, out = y[2:M], y[M + 2:2 * M], gamma[1:N], ydot[M + 2:2 * M]
    # O(sigma_gamma^2): the Omega-set moments m2 = <eps^2> (R = 1 - m2/2, <cos eps> = R) and the
    # friction-velocity correlation C = <(gamma_n - <gamma>) eps_n'>
    m2 = 0.0
    C = 0.0
    for i in range(N - 1):
        m2 += e[i] * e[i]
        C += (g[i] - gmean) * de[i]
    m2 /= N - 1
    C /= N - 1
    R = 1.0 - 0.5 * m2
    s1, c1 = sincos(th1 - Th)
    ydot[M] = -Kbar * R * s1 - gamma[0] * v1 + F * sincos(tau - th1)[0]
    ydot[M + 1] = -gmean * V - C + k * R * s1
    for i in range(N - 1):
        ei = e[i]
        out[i] = (-Kbar * ei - g[i] * de[i] - (g[i] - gmean) * V + C - k * c1 * ei - 0.5 * k * s1 * (ei * ei - m2))


@numba.njit(cache=True)
def _window(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub, M):
    """The window's outputs after ydot[2M] (:mod:`hmfreduced.model.kernels`), computed exactly as for the full model
    on the reconstructed phases theta_n = Theta + eps_n - <eps> and velocities (module docstring)."""
    N = gamma.shape[0]
    qd, gs, gw = window_outputs(tau, ydot, 2 * M, N, acc, tau0, sub_len, n_sub)
    if qd.shape[0] == 0:
        return
    theta, p, sn, cn, yd = work[:N], work[N:2 * N], work[2 * N:3 * N], work[3 * N:4 * N], work[4 * N:6 * N]
    e, de = y[2:M], y[M + 2:2 * M]
    # theta_n = Theta + eps_n - <eps>: Theta is the mean phase <theta> by definition, so the
    # reconstruction keeps sum_n eps_n = 0, which (mea) conserves only to O(sigma_gamma^2)
    e_mean = 0.0
    v_mean = 0.0
    for i in range(N - 1):
        e_mean += e[i]
        v_mean += de[i]
    e_mean /= N - 1
    v_mean /= N - 1
    theta[0] = y[0]
    p[0] = y[M]
    th, pv, Th, V = theta[1:], p[1:], y[1], y[M + 1]
    for i in range(N - 1):
        th[i] = Th + e[i] - e_mean
        pv[i] = V + de[i] - v_mean
    C, S = mean_field(theta, sn, cn)
    full_rhs_block(tau, theta, p, gamma, Kbar, k, F, C, S, sn, cn, yd, qd, gs, gw, 0, N)
    finish_window(qd, N, gs, gw)


@numba.njit(cache=True)
def _rhs(tau, y, ydot, gamma, Kbar, k, F, gmean, form, work, acc, tau0, sub_len, n_sub):
    N = gamma.shape[0]
    M = N + 1
    th1 = y[0]
    Th = y[1]
    v1 = y[M]
    V = y[M + 1]
    ydot[:M] = y[M:2 * M]
    if form == _SECOND:
        _second_order(tau, y, ydot, gamma, Kbar, k, F, gmean, M)
    else:
        if form == _LINEAR:
            # (m1r1) with eta = tau - theta_1, eta'' = -theta_1'', eta' - 1 = -theta_1'
            s = sincos(tau - Th)[0]
            ydot[M] = -Kbar * s - gamma[0] * v1 + F * (tau - th1)
            ydot[M + 1] = -gmean * V + k * s                                                   # (mnr1)
        else:
            ydot[M] = Kbar * sincos(Th - th1)[0] - gamma[0] * v1 + F * sincos(tau - th1)[0]      # (m1a)
            ydot[M + 1] = -gmean * V + k * sincos(th1 - Th)[0]                                 # (mna)
        _deviations(y, ydot, gamma, Kbar, gmean, V, M)                                         # (mea)
    _window(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub, M)


@numba.njit(cache=True)
def kernel(tau, y, ydot, args):
    """:func:`_rhs` with packed args = (gamma_a, gamma_b, gamma_t, schedule, gmean_ab, form, work, acc, tau0, sub_len,
    n_sub): the parameters at tau from the schedule (:func:`~hmfreduced.model.kernels.ramped`), <gamma> blended as
    gamma is."""
    gamma_a, gamma_b, gamma_t, schedule, gmean_ab, form, work, acc, tau0, sub_len, n_sub = args
    s, gamma, Kbar, k, F = ramped(tau, schedule, gamma_a, gamma_b, gamma_t)
    _rhs(tau, y, ydot, gamma, Kbar, k, F, blend(gmean_ab[0], gmean_ab[1], s), form, work, acc, tau0, sub_len, n_sub)


_TWO_BODY, _LINEAR, _SECOND = 0, 1, 2  # form codes of the kernel: FORMS.index(form)


def _check_form(form: str) -> int:
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    return FORMS.index(form)


def rhs(tau: float, y: np.ndarray, params: Params, form: str = "two-body") -> np.ndarray:
    """d/dtau of the reduced state y (shape (2N+2,)): Eqs. (m1a)/(mna)/(mea), (m1r1)/(mnr1)/(mea), or the
    second-order reduction (``form="second-order"``, see the module docstring).

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray, shape (2N+2,)
        The reduced state [theta_1, Theta, eps_2..eps_N, theta_1', Theta', eps_2'..eps_N'].
    params : Params
        The parameters.
    form : {'two-body', 'linearised', 'second-order'}
        Eqs. (13)-(15) (m1a)/(mna)/(mea); Eqs. (18)/(19) (m1r1)/(mnr1) with Eq. (15) (mea); or the
        O(sigma_gamma^2) reduction.

    Returns
    -------
    ndarray, shape (2N+2,)
        dy/dtau.
    """
    code = _check_form(form)
    N = params.N
    y = np.ascontiguousarray(y, dtype=float)
    if y.shape != (2 * N + 2,):
        raise ValueError(f"reduced state must have shape (2N+2,) = ({2 * N + 2},), got {y.shape}")
    ydot = np.empty(2 * N + 2)
    _rhs(float(tau), y, ydot, params.gamma, float(params.Kbar), float(params.k), float(params.F),
         float(params.gamma_mean), code, np.empty(6 * N), False, 0.0, 1.0, 1)
    return ydot


def to_reduced_state(y_full: np.ndarray, N: int) -> np.ndarray:
    """Map a full state [theta, theta'] (2N) to [theta_1, Theta, eps, theta_1', Theta', eps'] (2N+2).

    Theta is the arithmetic mean phase <theta> of the Omega-set, as in the paper's reduction.

    Parameters
    ----------
    y_full : array_like, shape (2N,)
        The full state [theta_1..theta_N, theta_1'..theta_N'] (entries after the first 2N are ignored).
    N : int
        Number of oscillators.

    Returns
    -------
    ndarray, shape (2N+2,)
        [theta_1, Theta, eps_2..eps_N, theta_1', Theta', eps_2'..eps_N'], eps_n = theta_n - Theta (and its velocity
        counterpart).
    """
    y = np.asarray(y_full, dtype=float)
    th, v = y[:N], y[N:2 * N]
    Th, V = th[1:].mean(), v[1:].mean()
    return np.concatenate([[th[0], Th], th[1:] - Th, [v[0], V], v[1:] - V])


def _initial(params: Params, spec) -> np.ndarray:
    N = params.N
    if isinstance(spec, str):
        if spec == "rest":
            return np.zeros(2 * N + 2)
        if spec == "corotating":
            return np.concatenate([np.zeros(N + 1), [1.0, 1.0], np.zeros(N - 1)])
        raise ValueError(f"initial must be 'rest', 'corotating' or an array of shape ({2 * N},) (full state) "
                         f"or ({2 * N + 2},) (reduced state), got {spec!r}")
    y0 = np.array(spec, dtype=float)
    if not np.all(np.isfinite(y0)):
        raise ValueError("initial state must be finite")
    if y0.shape == (2 * N,):
        return to_reduced_state(y0, N)
    if y0.shape == (2 * N + 2,):
        return y0
    raise ValueError(f"initial state must have shape ({2 * N},) (full) or ({2 * N + 2},) (reduced), got {y0.shape}")


def model(params: Params, form: str = "two-body", *, schedule: Schedule = CONSTANT) -> Model:
    """A reduced model as a :class:`~hmfreduced.model.contract.Model`.

    Parameters
    ----------
    params : Params
        The parameters (after the ramp of ``schedule``, if any).
    form : {'two-body', 'linearised', 'second-order'}
        Eqs. (13)-(15) (m1a)/(mna)/(mea); Eqs. (18)/(19) (m1r1)/(mnr1) with (mea); or the O(sigma_gamma^2)
        reduction (module docstring).
    schedule : Schedule
        Parameters moving in time (the ring-down's switched-off force, a sweep's ramp); constant by default.

    Returns
    -------
    Model
        State [theta_1, Theta, eps_2..eps_N, and their velocities] (2N + 2 values); its phases and velocities are
        the reconstructed theta_n = Theta + eps_n - <eps>.
    """
    code = _check_form(form)
    N = params.N
    M = N + 1
    holds = {hold: schedule.arrays(params, hold) for hold in (None, "start", "end")}
    start = params if schedule.start is None else schedule.start
    gmean_ab = np.array([start.gamma_mean, params.gamma_mean])

    def make_args(phase: Phase):
        sched, gamma_a, gamma_b = holds[phase.hold]
        return (gamma_a, gamma_b, np.empty(N), sched, gmean_ab, int(code), np.empty(6 * N)) + window_args(phase)

    def phases(y):
        y = np.asarray(y)
        eps = y[..., 2:M] - y[..., 2:M].mean(axis=-1, keepdims=True)
        return np.concatenate([y[..., 0:1], y[..., 1:2] + eps], axis=-1)

    def velocities(y):
        y = np.asarray(y)
        deps = y[..., M + 2:2 * M] - y[..., M + 2:2 * M].mean(axis=-1, keepdims=True)
        return np.concatenate([y[..., M:M + 1], y[..., M + 1:M + 2] + deps], axis=-1)

    return Model(name=f"reduced ({form})" + schedule.name(), params=params, n_state=2 * M, kernel=kernel,
                 make_args=make_args, extra=lambda phase: 0 if phase.window is None else accumulator_size(N),
                 phases=phases, velocities=velocities, initial=lambda spec: _initial(params, spec),
                 compiled="reduced", schedule=schedule, quadrature=lambda phase: window_quadrature(phase, N))


# --------------------------------------------------------------------------- parameter-level API
# Plain functions of scalar parameters, arrays in and out, for use with scipy.integrate.solve_ivp:
#     solve_ivp(two_body_rhs, (0, T), y0, args=(Kbar, k, F, gamma1, gamma_mean), jac=two_body_jac)
# State of the two-body problem: y = [theta_1, Theta, theta_1', Theta'].

def two_body_rhs(tau, y, Kbar, k, F, gamma1, gamma_mean):
    """Eqs. (m1a)/(mna): d/dtau of y = [theta_1, Theta, theta_1', Theta'] (4 states).

    theta_1'' = Kbar sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)      (m1a)
    Theta''   = -<gamma> Theta' + k sin(theta_1 - Theta)                                (mna)

    ``y`` may carry extra trailing axes (vectorised: shape (4, m)).

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray, shape (4,) or (4, m)
        [theta_1, Theta, theta_1', Theta'].
    Kbar, k, F, gamma1, gamma_mean : float
        Coupling to the Omega-set, coupling to oscillator 1, the drive's amplitude, gamma_1 and <gamma>
        (:func:`two_body_args`).

    Returns
    -------
    ndarray, shape (4,) or (4, m)
        dy/dtau, Eqs. (13)/(14) (m1a)/(mna).
    """
    th1, Th, v1, V = y[0], y[1], y[2], y[3]
    return np.array([v1, V,
                     Kbar * np.sin(Th - th1) - gamma1 * v1 + F * np.sin(tau - th1),
                     -gamma_mean * V + k * np.sin(th1 - Th)])


def two_body_jac(tau, y, Kbar, k, F, gamma1, gamma_mean):
    """Jacobian d(two_body_rhs)/dy, shape (4, 4) (or (4, 4, m) for ``y`` of shape (4, m)).

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray, shape (4,) or (4, m)
        [theta_1, Theta, theta_1', Theta'].
    Kbar, k, F, gamma1, gamma_mean : float
        Coupling to the Omega-set, coupling to oscillator 1, the drive's amplitude, gamma_1 and <gamma>
        (:func:`two_body_args`).

    Returns
    -------
    ndarray, shape (4, 4) or (4, 4, m)
        J[i, j] = d(dy_i/dtau)/dy_j of Eqs. (13)/(14) (m1a)/(mna).
    """
    th1, Th = np.asarray(y[0], dtype=float), np.asarray(y[1], dtype=float)
    c = np.cos(Th - th1)
    cf = np.cos(tau - th1)
    J = np.zeros((4, 4) + np.broadcast(c, cf).shape)
    J[0, 2] = J[1, 3] = 1.0
    J[2, 0], J[2, 1], J[2, 2] = -Kbar * c - F * cf, Kbar * c, -gamma1
    J[3, 0], J[3, 1], J[3, 3] = k * c, -k * c, -gamma_mean
    return J


def linearised_rhs(tau, y, Kbar, k, F, gamma1, gamma_mean):
    """Eqs. (m1r1)/(mnr1) in terms of theta_1 = tau - eta: d/dtau of [theta_1, Theta, theta_1', Theta'].

    eta''   = Kbar sin(tau - Theta) - gamma_1 (eta' - 1) - F eta                         (m1r1)
    Theta'' = -<gamma> Theta' + k sin(tau - Theta)                                       (mnr1)

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray, shape (4,) or (4, m)
        [theta_1, Theta, theta_1', Theta'].
    Kbar, k, F, gamma1, gamma_mean : float
        Coupling to the Omega-set, coupling to oscillator 1, the drive's amplitude, gamma_1 and <gamma>
        (:func:`two_body_args`).

    Returns
    -------
    ndarray, shape (4,) or (4, m)
        dy/dtau, Eqs. (18)/(19) (m1r1)/(mnr1).
    """
    th1, Th, v1, V = y[0], y[1], y[2], y[3]
    return np.array([v1, V,
                     -Kbar * np.sin(tau - Th) - gamma1 * v1 + F * (tau - th1),
                     -gamma_mean * V + k * np.sin(tau - Th)])


def linearised_jac(tau, y, Kbar, k, F, gamma1, gamma_mean):
    """Jacobian d(linearised_rhs)/dy, shape (4, 4).

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray, shape (4,)
        [theta_1, Theta, theta_1', Theta'].
    Kbar, k, F, gamma1, gamma_mean : float
        As for :func:`linearised_rhs`.

    Returns
    -------
    ndarray, shape (4, 4)
        J[i, j] = d(dy_i/dtau)/dy_j of Eqs. (18)/(19) (m1r1)/(mnr1).
    """
    c = np.cos(tau - y[1])
    return np.array([[0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0],
                     [-F, Kbar * c, -gamma1, 0.0],
                     [0.0, -k * c, 0.0, -gamma_mean]])


def deviation_rhs(tau, y, Theta_dot, Kbar, gamma_n, gamma_mean):
    """Eq. (mea) for the deviations: d/dtau of y = [eps_2..eps_N, eps_2'..eps_N'] (2(N-1) states).

    eps_n'' = -Kbar eps_n - gamma_n eps_n' - (gamma_n - <gamma>) Theta'                   (mea)

    ``Theta_dot`` is Theta'(tau): a number or a callable of tau (e.g. a dense solution of
    :func:`two_body_rhs`); ``gamma_n`` the Omega-set's damping, shape (N-1,).

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray, shape (2(N-1),)
        [eps_2..eps_N, eps_2'..eps_N'].
    Theta_dot : float or callable
        Theta' at tau, or a function of tau that gives it.
    Kbar : float
        Coupling to the Omega-set.
    gamma_n : array_like, shape (N-1,)
        The Omega-set's damping gamma_2..gamma_N.
    gamma_mean : float
        <gamma>.

    Returns
    -------
    ndarray, shape (2(N-1),)
        dy/dtau, Eq. (15) (mea).
    """
    g = np.asarray(gamma_n, dtype=float)
    m = g.shape[0]
    V = Theta_dot(tau) if callable(Theta_dot) else Theta_dot
    eps, deps = y[:m], y[m:]
    return np.concatenate([deps, -Kbar * eps - g * deps - (g - gamma_mean) * V])


def second_order_rhs(tau, y, Kbar, k, F, gamma1, gamma_n):
    """The O(sigma_gamma^2) reduction (module docstring): d/dtau of y = [theta_1, Theta, eps_2..eps_N, theta_1',
    Theta', eps_2'..eps_N'] (2N + 2 states), ``gamma_n`` the Omega-set's damping, shape (N-1,), <gamma> its mean::

        theta_1'' = Kbar R sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)
        Theta''   = -<gamma> Theta' - C + k R sin(theta_1 - Theta)
        eps_n''   = -Kbar eps_n - gamma_n eps_n' - (gamma_n - <gamma>) Theta' + C
                    - k cos(theta_1 - Theta) eps_n - (k/2) sin(theta_1 - Theta) (eps_n^2 - m2)

    with m2 = <eps^2>, R = 1 - m2/2, C = <(gamma_n - <gamma>) eps_n'>. The same equations as the compiled kernel
    (:func:`rhs` with ``form="second-order"``), as plain arrays.

    Parameters
    ----------
    tau : float or ndarray
    y : ndarray, shape (2N+2,) or (2N+2, m)
    Kbar, k, F, gamma1 : float
    gamma_n : array_like, shape (N-1,)

    Returns
    -------
    ndarray
        dy/dtau, of the shape of y.
    """
    g = np.asarray(gamma_n, dtype=float)
    m = g.shape[0]
    gmean = float(np.mean(g))
    dg = (g - gmean).reshape((m,) + (1,) * (np.ndim(y) - 1))
    y = np.asarray(y, dtype=float)
    th1, Th, e = y[0], y[1], y[2:m + 2]
    v1, V, de = y[m + 2], y[m + 3], y[m + 4:]
    m2 = np.mean(e * e, axis=0)
    C = np.mean(dg * de, axis=0)
    R = 1.0 - 0.5 * m2
    s1, c1 = np.sin(th1 - Th), np.cos(th1 - Th)
    return np.concatenate([y[m + 2:], [-Kbar * R * s1 - gamma1 * v1 + F * np.sin(tau - th1),
                                       -gmean * V - C + k * R * s1],
                           -Kbar * e - g.reshape(dg.shape) * de - dg * V + C - k * c1 * e - 0.5 * k * s1 * (e * e - m2)])


class SecondOrderJacobian(NamedTuple):
    """d(second_order_rhs)/dy in the reduction's structure: each deviation couples to the others only through the
    moments m2 and C, so the (N-1) x (N-1) deviation blocks are diagonal plus one row repeated in every row.

    Accelerations a = (theta_1'', Theta'', eps_n'') against positions q = (theta_1, Theta, eps_l) and velocities v;
    "core" is (theta_1, Theta), n and l run over the Omega-set (N-1 deviations); trailing axes are those of ``y``.

    Attributes
    ----------
    core_q, core_v : ndarray, shape (2, 2, ...)
        d a_core / d q_core and d a_core / d v_core.
    core_eps, core_deps : ndarray, shape (2, N-1, ...) and (2, N-1)
        d a_core / d eps_l and d a_core / d eps_l'.
    eps_q, eps_v : ndarray, shape (N-1, 2, ...) and (N-1, 2)
        d eps_n'' / d q_core and d eps_n'' / d v_core.
    diag_q, diag_v : ndarray, shape (N-1, ...) and (N-1,)
        The own parts d eps_n'' / d eps_n and d eps_n'' / d eps_n' (the repeated row excluded).
    common_q, common_v : ndarray, shape (N-1, ...) and (N-1,)
        d eps_n'' / d eps_l and d eps_n'' / d eps_l', the same for every n (the m2 and C terms).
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

    def dense(self) -> np.ndarray:
        """The full Jacobian.

        Returns
        -------
        ndarray, shape (2N+2, 2N+2, ...)
            d(second_order_rhs)/dy.
        """
        m = self.diag_v.shape[0]
        n = m + 2
        tail = self.core_q.shape[2:]
        J = np.zeros((2 * n, 2 * n) + tail)
        J[np.arange(n), n + np.arange(n)] = 1.0
        aq, av = J[n:, :n], J[n:, n:]
        aq[:2, :2], av[:2, :2] = self.core_q, _expand(self.core_v, tail)
        aq[:2, 2:], av[:2, 2:] = self.core_eps, _expand(self.core_deps, tail)
        aq[2:, :2], av[2:, :2] = self.eps_q, _expand(self.eps_v, tail)
        aq[2:, 2:] = self.common_q[None]
        av[2:, 2:] = _expand(self.common_v, tail)[None]
        idx = np.arange(2, n)
        aq[idx, idx] += self.diag_q
        av[idx, idx] += _expand(self.diag_v, tail)
        return J


def _expand(a, tail):
    a = np.asarray(a, dtype=float)
    return np.broadcast_to(a.reshape(a.shape + (1,) * len(tail)), a.shape + tail)


def second_order_jac(tau, y, Kbar, k, F, gamma1, gamma_n) -> SecondOrderJacobian:
    """Jacobian of :func:`second_order_rhs` in its structure: O(N) numbers per sample instead of (2N + 2)^2.

    Parameters
    ----------
    tau, y, Kbar, k, F, gamma1, gamma_n
        As :func:`second_order_rhs`.

    Returns
    -------
    SecondOrderJacobian
        ``.dense()`` gives the matrix.
    """
    g = np.asarray(gamma_n, dtype=float)
    m = g.shape[0]
    gmean = float(np.mean(g))
    dg = g - gmean
    y = np.asarray(y, dtype=float)
    th1, Th, e = y[0], y[1], y[2:m + 2]
    m2 = np.mean(e * e, axis=0)
    R = 1.0 - 0.5 * m2
    s1, c1 = np.sin(th1 - Th), np.cos(th1 - Th)
    tail = np.shape(th1)
    core_q = np.empty((2, 2) + tail)
    core_q[0, 0] = -Kbar * R * c1 - F * np.cos(tau - th1)
    core_q[0, 1] = Kbar * R * c1
    core_q[1, 0] = k * R * c1
    core_q[1, 1] = -k * R * c1
    half = 0.5 * k * c1 * (e * e - m2)
    eps_q = np.stack([k * s1 * e - half, -k * s1 * e + half], axis=1)
    eps_v = np.zeros((m, 2))
    eps_v[:, 1] = -dg
    core_deps = np.zeros((2, m))
    core_deps[1] = -dg / m
    return SecondOrderJacobian(
        core_q=core_q, core_v=np.diag([-gamma1, -gmean]), core_eps=np.stack([Kbar * s1 * e / m, -k * s1 * e / m]),
        core_deps=core_deps, eps_q=eps_q, eps_v=eps_v, diag_q=-Kbar - k * c1 - k * s1 * e, diag_v=-g,
        common_q=k * s1 * e / m, common_v=dg / m)


def two_body_args(params: Params) -> tuple:
    """(Kbar, k, F, gamma_1, <gamma>) of a Params, in the order the functions above take them.

    Parameters
    ----------
    params : Params
        The parameters.

    Returns
    -------
    tuple of float
        (Kbar, k, F, gamma_1, <gamma>), for :func:`two_body_rhs`, :func:`two_body_jac`, :func:`linearised_rhs` and
        :func:`linearised_jac`.
    """
    return (float(params.Kbar), float(params.k), float(params.F), float(params.gamma1), float(params.gamma_mean))
