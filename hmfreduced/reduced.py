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
C = <(gamma_n - <gamma>) eps_n'>, and the coupling of the deviations to oscillator 1 to second order in eps:

    theta_1'' = Kbar R sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)
    Theta''   = -<gamma> Theta' - C + k R sin(theta_1 - Theta)
    eps_n''   = -Kbar eps_n - gamma_n eps_n' - (gamma_n - <gamma>) Theta' + C
                - k cos(theta_1 - Theta) eps_n - (k/2) sin(theta_1 - Theta) (eps_n^2 - m2)

Averaged over the Omega-set the last equation is homogeneous in <eps>, so sum_n eps_n = 0 holds
exactly (C is the force that keeps the mean of the deviations at zero); dropped: O(sigma^3) (the
third moment <eps^3>, the cubic terms of Kbar R sin(Theta_Z - theta_n)).

The rates are computed exactly as for the full
model (:func:`hmfreduced.kernels.force_terms` and the same accumulators) on the reconstructed phases
theta_n = Theta + epsilon_n - <epsilon>, so reduced and full numerics differ only by their dynamics.
The mean deviation is removed because Theta is the mean phase <theta> by definition, while (mea)
keeps sum_n epsilon_n = 0 only to O(sigma_gamma^2): its oscillation at the forcing frequency,
multiplied by the O(Kbar) swing of the coupling power, would otherwise bias w_1^Omega (by 13% in
Fig. 3A's case; see tests/test_reduced.py).

State ordering: positions q = [theta_1, Theta, epsilon_2..epsilon_N] (N + 1), then their
velocities; n_state = 2N + 2. Accumulators follow as in :mod:`hmfreduced.full`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._steppers import dop853_chunk, rk4_chunk
from .full import _switch_name
from .integrate import Model, Run, run_model
from .kernels import accumulate, check_switch, force_amplitude, force_terms
from .options import RunOptions
from .params import Params

__all__ = ["FORMS", "model", "simulate_reduced", "rhs", "to_reduced_state", "two_body_rhs", "two_body_jac",
           "linearised_rhs", "linearised_jac", "deviation_rhs", "two_body_args"]

FORMS = ("two-body", "linearised", "second-order")


@numba.njit(cache=True)
def _rhs(tau, y, ydot, gamma, Kbar, k, F, gmean, form, work, acc, tau0, sub_len, n_sub):
    N = gamma.shape[0]
    M = N + 1
    th1 = y[0]
    Th = y[1]
    v1 = y[M]
    V = y[M + 1]
    for i in range(M):
        ydot[i] = y[M + i]
    if form == _SECOND:
        # O(sigma_gamma^2): the Omega-set moments m2 = <eps^2> (R = 1 - m2/2, <cos eps> = R) and the
        # friction-velocity correlation C = <(gamma_n - <gamma>) eps_n'>
        m2 = 0.0
        C = 0.0
        for n in range(1, N):
            m2 += y[1 + n] * y[1 + n]
            C += (gamma[n] - gmean) * y[M + 1 + n]
        m2 /= N - 1
        C /= N - 1
        R = 1.0 - 0.5 * m2
        s1 = np.sin(th1 - Th)
        c1 = np.cos(th1 - Th)
        ydot[M] = -Kbar * R * s1 - gamma[0] * v1 + F * np.sin(tau - th1)
        ydot[M + 1] = -gmean * V - C + k * R * s1
        for n in range(1, N):
            e = y[1 + n]
            ydot[M + 1 + n] = (-Kbar * e - gamma[n] * y[M + 1 + n] - (gamma[n] - gmean) * V + C
                               - k * c1 * e - 0.5 * k * s1 * (e * e - m2))
    else:
        if form == _LINEAR:
            # (m1r1) with eta = tau - theta_1, eta'' = -theta_1'', eta' - 1 = -theta_1'
            ydot[M] = -Kbar * np.sin(tau - Th) - gamma[0] * v1 + F * (tau - th1)
            ydot[M + 1] = -gmean * V + k * np.sin(tau - Th)                             # (mnr1)
        else:
            ydot[M] = Kbar * np.sin(Th - th1) - gamma[0] * v1 + F * np.sin(tau - th1)     # (m1a)
            ydot[M + 1] = -gmean * V + k * np.sin(th1 - Th)                             # (mna)
        for n in range(1, N):
            ydot[M + 1 + n] = -Kbar * y[1 + n] - gamma[n] * y[M + 1 + n] - (gamma[n] - gmean) * V   # (mea)
    if acc:
        theta = work[5]
        p = work[6]
        # theta_n = Theta + eps_n - <eps>: Theta is the mean phase <theta> by definition, so the
        # reconstruction keeps sum_n eps_n = 0, which (mea) conserves only to O(sigma_gamma^2)
        e_mean = 0.0
        v_mean = 0.0
        for n in range(1, N):
            e_mean += y[1 + n]
            v_mean += y[M + 1 + n]
        e_mean /= N - 1
        v_mean /= N - 1
        theta[0] = th1
        p[0] = v1
        for n in range(1, N):
            theta[n] = Th + y[1 + n] - e_mean
            p[n] = V + y[M + 1 + n] - v_mean
        force_terms(tau, theta, p, gamma, Kbar, k, F, work[0], work[1], work[2], work[3], work[4])
        accumulate(tau, p, work[0], work[1], work[2], ydot, 2 * M, tau0, sub_len, n_sub)


@numba.njit(cache=True)
def kernel(tau, y, ydot, args):
    """:func:`_rhs` with packed args = (gamma, Kbar, k, F, tau_off, ramp, gmean, form, work, acc, tau0, sub_len,
    n_sub); the force amplitude is F(tau) of :func:`~hmfreduced.kernels.force_amplitude`."""
    gamma, Kbar, k, F, tau_off, ramp, gmean, form, work, acc, tau0, sub_len, n_sub = args
    _rhs(tau, y, ydot, gamma, Kbar, k, force_amplitude(tau, F, tau_off, ramp), gmean, form, work, acc, tau0,
         sub_len, n_sub)

# The compiled loops specialised to this module's kernel (cached on disk; see hmfreduced._steppers).
@numba.njit(cache=True)
def _dop853_chunk(args, t, y, state, t_stop, samples, i_sample, sample_out, n_out, rtol, atol, n_err, max_steps,
                  max_chunk, K, kacc0, ystage, ynew, fbuf, F, stats, threaded):
    return dop853_chunk(kernel, args, t, y, state, t_stop, samples, i_sample, sample_out, n_out, rtol, atol,
                        n_err, max_steps, max_chunk, K, kacc0, ystage, ynew, fbuf, F, stats, threaded)


@numba.njit(cache=True)
def _rk4_chunk(args, t, y, dt, t_stop, samples, i_sample, sample_out, n_out, max_chunk, k1, k2, k3, k4, ystage,
               stats):
    return rk4_chunk(kernel, args, t, y, dt, t_stop, samples, i_sample, sample_out, n_out, max_chunk, k1, k2, k3, k4,
                     ystage, stats)


STEPPERS = {"dop853": _dop853_chunk, "rk4": _rk4_chunk}



_TWO_BODY, _LINEAR, _SECOND = 0, 1, 2  # form codes of the kernel: FORMS.index(form)


def _check_form(form: str) -> int:
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    return FORMS.index(form)


def rhs(tau: float, y: np.ndarray, params: Params, form: str = "two-body") -> np.ndarray:
    """d/dtau of the reduced state y (shape (2N+2,)): Eqs. (m1a)/(mna)/(mea), (m1r1)/(mnr1)/(mea), or the
    second-order reduction (``form="second-order"``, see the module docstring)."""
    code = _check_form(form)
    N = params.N
    y = np.ascontiguousarray(y, dtype=float)
    if y.shape != (2 * N + 2,):
        raise ValueError(f"reduced state must have shape (2N+2,) = ({2 * N + 2},), got {y.shape}")
    ydot = np.empty(2 * N + 2)
    _rhs(float(tau), y, ydot, params.gamma, float(params.Kbar), float(params.k), float(params.F),
         float(params.gamma_mean), code, np.empty((7, N)), False, 0.0, 1.0, 1)
    return ydot


def to_reduced_state(y_full: np.ndarray, N: int) -> np.ndarray:
    """Map a full state [theta, theta'] (2N) to [theta_1, Theta, eps, theta_1', Theta', eps'] (2N+2).

    Theta is the arithmetic mean phase <theta> of the Omega-set, as in the paper's reduction.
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


def model(params: Params, form: str = "two-body", *, tau_off: float = math.inf, ramp: float = 0.0) -> Model:
    """The reduced model as a :class:`~hmfreduced.integrate.Model`.

    ``tau_off``, ``ramp``: the force is switched off at tau_off, abruptly or over a ramp
    (:func:`~hmfreduced.kernels.force_amplitude`); the default is a constant force.
    """
    code = _check_form(form)
    N = params.N
    M = N + 1
    gamma, Kbar, k, F = params.gamma, float(params.Kbar), float(params.k), float(params.F)
    gmean = float(params.gamma_mean)
    tau_off, ramp = check_switch(tau_off, ramp)

    def make_args(acc: bool, tau0: float = 0.0, sub_len: float = 1.0, n_sub: int = 1):
        return (gamma, Kbar, k, F, tau_off, ramp, gmean, int(code), np.empty((7, N)), bool(acc), float(tau0),
                float(sub_len), int(n_sub))

    def phases(y):
        y = np.asarray(y)
        eps = y[..., 2:M] - y[..., 2:M].mean(axis=-1, keepdims=True)
        return np.concatenate([y[..., 0:1], y[..., 1:2] + eps], axis=-1)

    def velocities(y):
        y = np.asarray(y)
        deps = y[..., M + 2:2 * M] - y[..., M + 2:2 * M].mean(axis=-1, keepdims=True)
        return np.concatenate([y[..., M:M + 1], y[..., M + 1:M + 2] + deps], axis=-1)

    return Model(name=f"reduced ({form})" + _switch_name(tau_off, ramp), params=params, n_state=2 * M, kernel=kernel,
                 make_args=make_args, phases=phases, velocities=velocities, initial=lambda spec: _initial(params, spec),
                 steppers=STEPPERS)


def simulate_reduced(params: Params, form: str = "two-body", options: RunOptions | None = None, *, t_eval=None,
                     **overrides) -> Run:
    """Integrate a reduced model and return its rates, with the options of :func:`hmfreduced.simulate`.

    The rates and frequencies are those of the reconstructed oscillators theta_n = Theta + eps_n,
    so the result is directly comparable with :func:`hmfreduced.simulate` of the full model. A full
    run (or state) given as ``initial`` is mapped to the reduced state by :func:`to_reduced_state`.
    """
    if not isinstance(params, Params):
        raise TypeError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    return run_model(model(params, form), options, t_eval=t_eval, **overrides)


# --------------------------------------------------------------------------- parameter-level API
# Plain functions of scalar parameters, arrays in and out, for use with scipy.integrate.solve_ivp:
#     solve_ivp(two_body_rhs, (0, T), y0, args=(Kbar, k, F, gamma1, gamma_mean), jac=two_body_jac)
# State of the two-body problem: y = [theta_1, Theta, theta_1', Theta'].

def two_body_rhs(tau, y, Kbar, k, F, gamma1, gamma_mean):
    """Eqs. (m1a)/(mna): d/dtau of y = [theta_1, Theta, theta_1', Theta'] (4 states).

    theta_1'' = Kbar sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)      (m1a)
    Theta''   = -<gamma> Theta' + k sin(theta_1 - Theta)                                (mna)

    ``y`` may carry extra trailing axes (vectorised: shape (4, m)).
    """
    th1, Th, v1, V = y[0], y[1], y[2], y[3]
    return np.array([v1, V,
                     Kbar * np.sin(Th - th1) - gamma1 * v1 + F * np.sin(tau - th1),
                     -gamma_mean * V + k * np.sin(th1 - Th)])


def two_body_jac(tau, y, Kbar, k, F, gamma1, gamma_mean):
    """Jacobian d(two_body_rhs)/dy, shape (4, 4)."""
    th1, Th = y[0], y[1]
    c = np.cos(Th - th1)
    cf = np.cos(tau - th1)
    return np.array([[0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0],
                     [-Kbar * c - F * cf, Kbar * c, -gamma1, 0.0],
                     [k * c, -k * c, 0.0, -gamma_mean]])


def linearised_rhs(tau, y, Kbar, k, F, gamma1, gamma_mean):
    """Eqs. (m1r1)/(mnr1) in terms of theta_1 = tau - eta: d/dtau of [theta_1, Theta, theta_1', Theta'].

    eta''   = Kbar sin(tau - Theta) - gamma_1 (eta' - 1) - F eta                         (m1r1)
    Theta'' = -<gamma> Theta' + k sin(tau - Theta)                                       (mnr1)
    """
    th1, Th, v1, V = y[0], y[1], y[2], y[3]
    return np.array([v1, V,
                     -Kbar * np.sin(tau - Th) - gamma1 * v1 + F * (tau - th1),
                     -gamma_mean * V + k * np.sin(tau - Th)])


def linearised_jac(tau, y, Kbar, k, F, gamma1, gamma_mean):
    """Jacobian d(linearised_rhs)/dy, shape (4, 4)."""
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
    """
    g = np.asarray(gamma_n, dtype=float)
    m = g.shape[0]
    V = Theta_dot(tau) if callable(Theta_dot) else Theta_dot
    eps, deps = y[:m], y[m:]
    return np.concatenate([deps, -Kbar * eps - g * deps - (g - gamma_mean) * V])


def two_body_args(params: Params) -> tuple:
    """(Kbar, k, F, gamma_1, <gamma>) of a Params, in the order the functions above take them."""
    return (float(params.Kbar), float(params.k), float(params.F), float(params.gamma1), float(params.gamma_mean))
