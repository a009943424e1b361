"""The full N-oscillator model, Eqs. (4)/(5) (mot1)/(motn), with its forces as named terms.

    theta_1'' = Kbar R sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)        Eq. (4) (mot1)
    theta_n'' = Kbar R sin(Theta - theta_n) - gamma_n theta_n' + k sin(theta_1 - theta_n)    Eq. (5) (motn)

    R exp(i Theta) = (1/(N-1)) sum_{n>=2} exp(i theta_n)                                      Eq. (3) (Z)

The force on oscillator n is the sum of three named terms, whose powers are the three contributions of Eq. (7)
(rate), w_n = w_n^Omega + w_n^Gamma + w_n^F: ``Omega``, coupling to the Omega-set, Kbar R sin(Theta - theta_n);
``Gamma``, friction, -gamma_n theta_n'; ``F``, the drive F sin(tau - theta_1) on oscillator 1, and for n >= 2 the
coupling to oscillator 1, k sin(theta_1 - theta_n), through which the drive reaches the Omega-set. The compiled
kernels of :mod:`hmfreduced.model.kernels` evaluate them in O(N); the right-hand side and the power integrands
both call them, so the rates come from the same code that drives the dynamics.

State ordering: y = [theta_1..theta_N, theta_1'..theta_N'] (length 2N), phases unwrapped. During an averaging
window the accumulators of :mod:`hmfreduced.averaging` follow (tapered integrals of P^X_n = f^X_n theta_n' and of
theta_n').
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ..averaging import accumulator_size
from ..params import Params
from . import _threaded
from .contract import CONSTANT, Model, Phase, Schedule
from .kernels import (
    finish_window,
    force_terms,
    full_rhs_block,
    mean_field,
    mean_field_parts,
    mean_field_total,
    ramped,
    window_outputs,
)
from .parallel import BLOCK, n_blocks

__all__ = ["ForceTerms", "forces", "rhs", "kernel", "kernel_threaded", "use_threads", "THREADED_MIN_N",
           "order_parameter", "model", "initial_state"]

#: Smallest N for which :func:`model` uses the threaded kernels and stepper loops by default
#: (measured on 2 cores by bench/size_bench.py, bench/README.md "Size scaling").
THREADED_MIN_N = 20_000


class ForceTerms(NamedTuple):
    """The three named force terms on every oscillator, each of shape (N,)."""

    Omega: np.ndarray
    Gamma: np.ndarray
    F: np.ndarray


@numba.njit(cache=True)
def state_rhs(tau, y, ydot, offset, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub):
    """Eqs. (4)/(5) (mot1)/(motn) of the state y[:2N] into ydot[:2N] and, with acc, what the window needs at
    ydot[offset:] (by ydot's length: :mod:`hmfreduced.model.kernels`); the full model's and the tangent model's
    (:mod:`hmfreduced.model.variational`) state part.

    Parameters
    ----------
    tau : float
    y, ydot : ndarray
        The state (at least 2N values) and its derivative.
    offset : int
        Where the window's outputs start in ydot (2N for the full model; after the tangent vectors for the tangent
        model).
    gamma : ndarray, shape (N,)
    Kbar, k, F : float
    work : ndarray, shape (2, N)
        Receives sin and cos of the phases.
    acc : bool
        Whether the window's outputs are wanted.
    tau0, sub_len : float
    n_sub : int
        The window (:mod:`hmfreduced.averaging`).

    Returns
    -------
    C, S : float
        The mean field of Eq. (3) (Z).
    """
    N = gamma.shape[0]
    theta = y[:N]
    p = y[N:2 * N]
    sn, cn = work[0], work[1]
    C, S = mean_field(theta, sn, cn)
    qd, gs, gw = window_outputs(tau, ydot, offset, N, acc, tau0, sub_len, n_sub)
    full_rhs_block(tau, theta, p, gamma, Kbar, k, F, C, S, sn, cn, ydot, qd, gs, gw, 0, N)
    finish_window(qd, N, gs, gw)
    return C, S


@numba.njit(cache=True)
def state_rhs_threaded(tau, y, ydot, offset, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub):
    """:func:`state_rhs` on numba's threads, bitwise the same result: the mean field's blocks, then the oscillators'
    blocks (forces, derivatives, window outputs), each handed out dynamically (:mod:`hmfreduced.model.parallel`).

    Parameters
    ----------
    tau, y, ydot, offset, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub
        As :func:`state_rhs`.

    Returns
    -------
    C, S : float
        The mean field of Eq. (3) (Z).
    """
    N = gamma.shape[0]
    theta = y[:N]
    p = y[N:2 * N]
    sn, cn = work[0], work[1]
    part = mean_field_parts(theta, sn, cn)
    _threaded.mean_field_blocks(part.shape[0], (theta, sn, cn, part))
    C, S = mean_field_total(part, N)
    qd, gs, gw = window_outputs(tau, ydot, offset, N, acc, tau0, sub_len, n_sub)
    _threaded.full_rhs_blocks(n_blocks(N, BLOCK), (tau, theta, p, gamma, Kbar, k, F, C, S, sn, cn, ydot, qd, gs, gw,
                                                   BLOCK))
    finish_window(qd, N, gs, gw)
    return C, S


@numba.njit(cache=True)
def _rhs(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub):
    """Right-hand side of Eqs. (4)/(5); with acc also what the window needs after ydot[2N] (:func:`state_rhs`)."""
    state_rhs(tau, y, ydot, 2 * gamma.shape[0], gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub)


@numba.njit(cache=True)
def _rhs_threaded(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub):
    """:func:`_rhs` on numba's threads, bitwise the same result (:func:`state_rhs_threaded`)."""
    state_rhs_threaded(tau, y, ydot, 2 * gamma.shape[0], gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub)


@numba.njit(cache=True)
def kernel(tau, y, ydot, args):
    """:func:`_rhs` with packed args = (gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub): the
    parameters at tau from the schedule (:func:`~hmfreduced.model.kernels.ramped`).

    Eqs. (4)/(5) (mot1)/(motn) with the parameters of the schedule at tau.

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray
        The state [theta, theta'] (2N values), then the window's extra states, if any.
    ydot : ndarray
        Receives dy/dtau: [theta', theta''] in its first 2N entries, then, by its length, what the window needs
        (nothing, the integrands Q or the tapered blocks: :mod:`hmfreduced.model.kernels`).
    args : tuple
        (gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub): the damping before and after the
        ramp and a work array for it during the ramp (shape (N,) each); the schedule array, shape (8,)
        (:meth:`~hmfreduced.model.contract.Schedule.arrays`); work, shape (2, N), for the sines and cosines of the
        phases; acc (bool), whether ydot carries the window's outputs; tau0, sub_len, n_sub the window
        (:func:`~hmfreduced.model.full.window_args`).
    """
    gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub = args
    _, gamma, Kbar, k, F = ramped(tau, schedule, gamma_a, gamma_b, gamma_t)
    _rhs(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub)


@numba.njit(cache=True)
def kernel_threaded(tau, y, ydot, args):
    """:func:`kernel` on numba's threads (same args, bitwise the same ydot); used for N >= THREADED_MIN_N.

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray
        The state [theta, theta'] (2N values), then the window's extra states, if any.
    ydot : ndarray
        Receives dy/dtau: [theta', theta''] in its first 2N entries, then, by its length, what the window needs
        (nothing, the integrands Q or the tapered blocks: :mod:`hmfreduced.model.kernels`).
    args : tuple
        (gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub): the damping before and after the
        ramp and a work array for it during the ramp (shape (N,) each); the schedule array, shape (8,)
        (:meth:`~hmfreduced.model.contract.Schedule.arrays`); work, shape (2, N), for the sines and cosines of the
        phases; acc (bool), whether ydot carries the window's outputs; tau0, sub_len, n_sub the window
        (:func:`~hmfreduced.model.full.window_args`).
    """
    gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub = args
    _, gamma, Kbar, k, F = ramped(tau, schedule, gamma_a, gamma_b, gamma_t)
    _rhs_threaded(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub)


def use_threads(N: int, threaded: bool | None = None) -> bool:
    """Whether runs of N oscillators use the threaded kernels.

    Parameters
    ----------
    N : int
        Number of oscillators.
    threaded : bool or None
        Forced choice; None chooses by size.

    Returns
    -------
    bool
        ``threaded`` if given, else N >= :data:`THREADED_MIN_N` and numba has more than one thread.
    """
    if threaded is not None:
        return bool(threaded)
    return N >= THREADED_MIN_N and numba.get_num_threads() > 1


def _state(y, N: int) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or y.shape[0] < 2 * N:
        raise ValueError(f"state must be one-dimensional with at least 2N = {2 * N} entries, got shape {y.shape}")
    return np.ascontiguousarray(y[:N]), np.ascontiguousarray(y[N:2 * N])


def forces(tau: float, y: np.ndarray, params: Params) -> ForceTerms:
    """The named force terms of Eqs. (4)/(5) (mot1)/(motn) at time tau.

    Parameters
    ----------
    tau : float
        Time (the force F sin(tau - theta_1) depends on it).
    y : ndarray, shape (2N,)
        State [theta_1..theta_N, theta_1'..theta_N'].
    params : Params

    Returns
    -------
    ForceTerms
        Omega (coupling to the Omega-set), Gamma (friction), F (drive on oscillator 1, coupling to oscillator 1 for
        n >= 2), each of shape (N,).
    """
    N = params.N
    theta, p = _state(y, N)
    out = np.empty((5, N))
    force_terms(float(tau), theta, p, params.gamma, params.Kbar, params.k, params.F, out[0], out[1], out[2], out[3],
                out[4])
    return ForceTerms(out[0].copy(), out[1].copy(), out[2].copy())


def rhs(tau: float, y: np.ndarray, params: Params) -> np.ndarray:
    """d/dtau of the state for Eqs. (4)/(5) (mot1)/(motn): the sum of :func:`forces`.

    Parameters
    ----------
    tau : float
    y : ndarray, shape (2N,)
        State [theta, theta'].
    params : Params

    Returns
    -------
    ndarray, shape (2N,)
        [theta', theta''].
    """
    N = params.N
    y = np.ascontiguousarray(y, dtype=float)
    if y.shape != (2 * N,):
        raise ValueError(f"state must have shape (2N,) = ({2 * N},), got {y.shape}")
    ydot = np.empty(2 * N)
    _rhs(float(tau), y, ydot, params.gamma, float(params.Kbar), float(params.k), float(params.F), np.empty((2, N)),
         False, 0.0, 1.0, 1)
    return ydot


def order_parameter(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R and Theta of Eq. (3) (Z) over the Omega-set, theta[..., 1:].

    Parameters
    ----------
    theta : array_like, shape (..., N)
        Phases, oscillator index last (index 0 = oscillator 1, excluded from the mean field).

    Returns
    -------
    R : ndarray, shape (...)
    Theta : ndarray, shape (...)
        In (-pi, pi].
    """
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1] < 2:
        raise ValueError("theta must hold N >= 2 phases along its last axis")
    Z = np.exp(1j * theta[..., 1:]).mean(axis=-1)
    return np.abs(Z), np.angle(Z)


def initial_state(params: Params, initial="rest") -> np.ndarray:
    """An initial state of the full model.

    Parameters
    ----------
    params : Params
    initial : {'rest', 'corotating'} or array_like, shape (2N,)
        'rest': all phases and velocities zero; 'corotating': phases zero, velocities 1 (moving with the force);
        or the state itself.

    Returns
    -------
    ndarray, shape (2N,)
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


def window_args(phase: Phase) -> tuple[bool, float, float, int]:
    """(acc, tau0, sub_len, n_sub) of a phase, as the kernels take them."""
    if phase.window is None:
        return False, 0.0, 1.0, 1
    tau0, sub_len, n_sub = phase.window
    return True, float(tau0), float(sub_len), int(n_sub)


def window_quadrature(phase: Phase, N: int):
    """A window's quadrature (:attr:`~hmfreduced.model.contract.Model.quadrature`): the two tapers of
    :mod:`hmfreduced.averaging` weighting the integrands Q (4N + 1 values); None without a window."""
    if phase.window is None:
        return None
    return accumulator_size(N) // 2, np.array(phase.window, dtype=float)


def model(params: Params, threaded: bool | None = None, *, schedule: Schedule = CONSTANT) -> Model:
    """The full model, Eqs. (4)/(5) (mot1)/(motn), as a :class:`~hmfreduced.model.contract.Model`.

    Parameters
    ----------
    params : Params
        The parameters (after the ramp of ``schedule``, if any).
    threaded : bool or None
        Use the threaded kernel and stepper loops (bitwise the same results); None chooses by size
        (:func:`use_threads`).
    schedule : Schedule
        Parameters moving in time (the ring-down's switched-off force, a sweep's ramp); constant by default.

    Returns
    -------
    Model
    """
    N = params.N
    threaded = use_threads(N, threaded)
    holds = {hold: schedule.arrays(params, hold) for hold in (None, "start", "end")}

    def make_args(phase: Phase):
        sched, gamma_a, gamma_b = holds[phase.hold]
        return (gamma_a, gamma_b, np.empty(N), sched, np.empty((2, N))) + window_args(phase)

    return Model(
        name="full" + schedule.name(), params=params, n_state=2 * N,
        kernel=kernel_threaded if threaded else kernel, make_args=make_args,
        extra=lambda phase: 0 if phase.window is None else accumulator_size(N),
        phases=lambda y: y[..., :N], velocities=lambda y: y[..., N:2 * N],
        initial=lambda initial: initial_state(params, initial),
        compiled="full_threaded" if threaded else "full", threaded=threaded, schedule=schedule,
        quadrature=lambda phase: window_quadrature(phase, N))

