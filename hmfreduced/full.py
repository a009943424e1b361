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

The compiled kernels of :mod:`hmfreduced.kernels` evaluate the three terms in O(N); the right-hand
side and the power integrands both call them, so the rates come from the same code that drives the
dynamics.

State ordering: y = [theta_1..theta_N, theta_1'..theta_N'] (length 2N), phases unwrapped. During an
averaging window the accumulators of :mod:`hmfreduced.averaging` follow (tapered integrals of
P^X_n = f^X_n theta_n' and of theta_n').
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from ._steppers import dop853_chunk, rk4_chunk
from .averaging import taper
from .integrate import Model, Run, run_model
from .kernels import (
    BLOCK,
    _accumulate_block,
    _mean_field_threaded,
    _terms_block,
    accumulate,
    check_switch,
    fetch_add,
    force_amplitude,
    force_terms,
    lanes,
)
from .options import RunOptions
from .params import Params

__all__ = ["ForceTerms", "forces", "rhs", "kernel", "kernel_threaded", "use_threads", "THREADED_MIN_N",
           "order_parameter", "model", "simulate", "initial_state"]

#: Smallest N for which :func:`model` uses the threaded kernels and stepper loops by default
#: (measured on 2 cores by bench/size_bench.py, bench/README.md "Size scaling").
THREADED_MIN_N = 20_000


class ForceTerms(NamedTuple):
    """The three named force terms on every oscillator, each of shape (N,)."""

    Omega: np.ndarray
    Gamma: np.ndarray
    F: np.ndarray


@numba.njit(cache=True)
def _derivative_block(p, fO, fG, fF, ydot, lo, hi):
    N = p.shape[0]
    for n in range(lo, hi):
        ydot[n] = p[n]
        ydot[N + n] = fO[n] + fG[n] + fF[n]


@numba.njit(cache=True)
def _rhs(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub):
    """Right-hand side of (mot1)/(motn); with acc=True also the four accumulators."""
    N = gamma.shape[0]
    theta = y[:N]
    p = y[N:2 * N]
    fO = work[0]
    fG = work[1]
    fF = work[2]
    force_terms(tau, theta, p, gamma, Kbar, k, F, fO, fG, fF, work[3], work[4])
    _derivative_block(p, fO, fG, fF, ydot, 0, N)
    if acc:
        accumulate(tau, p, fO, fG, fF, ydot, 2 * N, tau0, sub_len, n_sub)


@numba.njit(cache=True, parallel=True)
def _rhs_threaded(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub):
    """:func:`_rhs` on numba's threads, bitwise the same result (see :mod:`hmfreduced.kernels`): the
    mean field, then one parallel loop over blocks of oscillators for forces, derivatives and
    accumulators (the same block functions as the serial kernels)."""
    N = gamma.shape[0]
    theta = y[:N]
    p = y[N:2 * N]
    fO = work[0]
    fG = work[1]
    fF = work[2]
    sn = work[3]
    cn = work[4]
    C, S = _mean_field_threaded(theta, sn, cn)
    gs = taper(tau, tau0, sub_len, n_sub) if acc else 0.0
    gw = taper(tau, tau0, sub_len * n_sub, 1) if acc else 0.0
    nb = (N + BLOCK - 1) // BLOCK
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(lanes(nb)):      # blocks handed out dynamically (hmfreduced.kernels)
        while True:
            b = fetch_add(ctr, 0)
            if b >= nb:
                break
            lo = b * BLOCK
            hi = min(N, (b + 1) * BLOCK)
            _terms_block(tau, theta, p, gamma, Kbar, k, F, C, S, fO, fG, fF, sn, cn, lo, hi)
            _derivative_block(p, fO, fG, fF, ydot, lo, hi)
            if acc:
                _accumulate_block(gs, gw, p, fO, fG, fF, ydot, 2 * N, lo, hi)
    if acc:
        ydot[2 * N + 4 * N] = gs
        ydot[2 * N + 4 * N + 1 + 4 * N] = gw


@numba.njit(cache=True)
def kernel(tau, y, ydot, args):
    """:func:`_rhs` with its arguments packed, args = (gamma, Kbar, k, F, tau_off, ramp, work, acc, tau0,
    sub_len, n_sub); the force amplitude is F(tau) of :func:`~hmfreduced.kernels.force_amplitude`."""
    gamma, Kbar, k, F, tau_off, ramp, work, acc, tau0, sub_len, n_sub = args
    _rhs(tau, y, ydot, gamma, Kbar, k, force_amplitude(tau, F, tau_off, ramp), work, acc, tau0, sub_len, n_sub)


@numba.njit(cache=True)
def kernel_threaded(tau, y, ydot, args):
    """:func:`kernel` on numba's threads (same args, bitwise the same ydot); used for N >= THREADED_MIN_N."""
    gamma, Kbar, k, F, tau_off, ramp, work, acc, tau0, sub_len, n_sub = args
    _rhs_threaded(tau, y, ydot, gamma, Kbar, k, force_amplitude(tau, F, tau_off, ramp), work, acc, tau0, sub_len,
                  n_sub)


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


@numba.njit(cache=True)
def _dop853_chunk_threaded(args, t, y, state, t_stop, samples, i_sample, sample_out, n_out, rtol, atol, n_err,
                           max_steps, max_chunk, K, kacc0, ystage, ynew, fbuf, F, stats, threaded):
    return dop853_chunk(kernel_threaded, args, t, y, state, t_stop, samples, i_sample, sample_out, n_out, rtol,
                        atol, n_err, max_steps, max_chunk, K, kacc0, ystage, ynew, fbuf, F, stats, threaded)


@numba.njit(cache=True)
def _rk4_chunk_threaded(args, t, y, dt, t_stop, samples, i_sample, sample_out, n_out, max_chunk, k1, k2, k3, k4,
                        ystage, stats):
    return rk4_chunk(kernel_threaded, args, t, y, dt, t_stop, samples, i_sample, sample_out, n_out, max_chunk, k1,
                     k2, k3, k4, ystage, stats)


STEPPERS = {"dop853": _dop853_chunk, "rk4": _rk4_chunk}
STEPPERS_THREADED = {"dop853": _dop853_chunk_threaded, "rk4": _rk4_chunk_threaded}


def use_threads(N: int, threaded: bool | None = None) -> bool:
    """Whether runs of N oscillators use the threaded kernels: ``threaded`` if given, else
    N >= :data:`THREADED_MIN_N` and numba has more than one thread."""
    if threaded is not None:
        return bool(threaded)
    return N >= THREADED_MIN_N and numba.get_num_threads() > 1


def forces(tau: float, y: np.ndarray, params: Params) -> ForceTerms:
    """The named force terms at time tau for the state y = [theta, theta'] (shape (2N,))."""
    N = params.N
    y = np.asarray(y, dtype=float)
    if y.shape[0] < 2 * N:
        raise ValueError(f"state must have at least 2N = {2 * N} entries, got {y.shape}")
    out = np.empty((5, N))
    force_terms(float(tau), np.ascontiguousarray(y[:N]), np.ascontiguousarray(y[N:2 * N]), params.gamma,
           params.Kbar, params.k, params.F, out[0], out[1], out[2], out[3], out[4])
    return ForceTerms(out[0].copy(), out[1].copy(), out[2].copy())


def rhs(tau: float, y: np.ndarray, params: Params) -> np.ndarray:
    """d/dtau of y = [theta, theta'] for Eqs. (mot1)/(motn); the sum of :func:`forces`."""
    N = params.N
    y = np.ascontiguousarray(y, dtype=float)
    if y.shape != (2 * N,):
        raise ValueError(f"state must have shape (2N,) = ({2 * N},), got {y.shape}")
    ydot = np.empty(2 * N)
    _rhs(float(tau), y, ydot, params.gamma, float(params.Kbar), float(params.k), float(params.F), np.empty((5, N)),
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


def model(params: Params, threaded: bool | None = None, *, tau_off: float = math.inf,
          ramp: float = 0.0) -> Model:
    """The full model as a :class:`~hmfreduced.integrate.Model` for :func:`run_model`.

    ``threaded``: use the threaded kernel and stepper loops (bitwise the same results); None chooses
    by size (:func:`use_threads`). ``tau_off``, ``ramp``: the force is switched off at tau_off,
    abruptly or over a ramp (:func:`~hmfreduced.kernels.force_amplitude`); the default is a
    constant force.
    """
    N = params.N
    threaded = use_threads(N, threaded)
    gamma, Kbar, k, F = params.gamma, float(params.Kbar), float(params.k), float(params.F)
    tau_off, ramp = check_switch(tau_off, ramp)

    def make_args(acc: bool, tau0: float = 0.0, sub_len: float = 1.0, n_sub: int = 1):
        return (gamma, Kbar, k, F, tau_off, ramp, np.empty((5, N)), bool(acc), float(tau0), float(sub_len),
                int(n_sub))

    return Model(
        name="full" + _switch_name(tau_off, ramp),
        params=params,
        n_state=2 * N,
        kernel=kernel_threaded if threaded else kernel,
        make_args=make_args,
        threaded=threaded,
        phases=lambda y: y[..., :N],
        velocities=lambda y: y[..., N:2 * N],
        initial=lambda initial: initial_state(params, initial),
        steppers=STEPPERS_THREADED if threaded else STEPPERS,
    )


def _switch_name(tau_off: float, ramp: float) -> str:
    """Model-name suffix of a switched force (names key checkpoints, so they must differ)."""
    return "" if tau_off == math.inf else f" (F off at tau={tau_off:.17g}, ramp {ramp:.17g})"


def simulate(params: Params, options: RunOptions | None = None, *, t_eval=None, threaded: bool | None = None,
             **overrides) -> Run:
    """Integrate the full model, Eqs. (mot1)/(motn), and return the stationary rates.

    ``options`` is a :class:`~hmfreduced.options.RunOptions` (defaults if omitted); keyword overrides
    replace single fields (``transient``, ``window``, ``n_sub``, ``method`` ('dop853', 'cvode',
    'rk4'), ``rtol``, ``atol``, ``dt``, ``initial``, ``t0``, ``max_steps``, ``cvode_max_order``,
    ``progress``, ``checkpoint``). ``initial=run`` continues a previous :class:`Run` (or a saved
    :class:`~hmfreduced.integrate.State`) at its end time, with the force's phase continuous.
    ``t_eval`` asks for trajectory samples. ``threaded`` (None: by size, :func:`use_threads`) runs the
    kernels and the stepper's loops on numba's threads, with bitwise the same results.
    See :func:`hmfreduced.integrate.run_model`.
    """
    if not isinstance(params, Params):
        raise TypeError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    return run_model(model(params, threaded), options, t_eval=t_eval, **overrides)
