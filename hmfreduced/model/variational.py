"""The full model with its tangent (variational) equations, integrated beside it: the Lyapunov exponents' model.

The full model, Eqs. (4)/(5) (mot1)/(motn),

    theta_1'' = Kbar R sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)        Eq. (4) (mot1)
    theta_n'' = Kbar R sin(Theta - theta_n) - gamma_n theta_n' + k sin(theta_1 - theta_n)    Eq. (5) (motn)

with R exp(i Theta) of Eq. (3) (Z), and n_vec tangent vectors v_j' = J(tau, y) v_j, the Jacobian-vector products of
:mod:`hmfreduced.model.tangent` (O(N) through the mean field, no transcendental function beyond the state's own).
With a parameter ramp (:class:`~hmfreduced.model.contract.Schedule`) J is taken at the parameters of time tau: the
ramp moves them in time only, never with the state.

State ordering: y = [theta_1..theta_N, theta_1'..theta_N', v_1, ..., v_n_vec] (n_state = 2N (n_vec + 1)), each v_j =
(dtheta_1..dtheta_N, dtheta_1'..dtheta_N'); during an averaging window the accumulators of
:mod:`hmfreduced.averaging` of the state follow, so that one integration gives the rates of Eq. (7) (rate) and the
exponents. The state's part of the derivative and its accumulators are computed by the same block functions as
:func:`hmfreduced.model.full.kernel`, so they are bitwise the full model's. The tangent equations are linear: the
tangent vectors may be scaled freely (the studies scale them so that the adaptive methods' error norm holds them to a
tolerance of their own).
"""

from __future__ import annotations

import numba
import numpy as np

from ..params import Params
from . import _threaded, full
from .contract import CONSTANT, Model, Phase, Schedule
from .kernels import ramped
from .parallel import BLOCK, MEAN_FIELD_BLOCK, block_bounds, n_blocks
from .sincos import sincos
from .tangent import tangent_block, tangent_block_sums, tangent_totals

__all__ = ["kernel", "kernel_threaded", "model", "jvp", "ERROR_NORMS"]

#: Which components enter the adaptive methods' error norm: the state and the tangent vectors ("all", the default)
#: or the state alone ("state", :attr:`Model.n_err` = 2N). The state alone is not enough: a locked state (regime 1a)
#: is a straight line tau -> (tau + phi, 1) whose local error vanishes, so the steps grow until the tangent vectors,
#: which ring at the modes' frequencies, are integrated with large errors (tests/test_stability.py measures it).
ERROR_NORMS = ("all", "state")


@numba.njit(cache=True)
def _rhs(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub, n_vec):
    """The extended state's derivative (module docstring): the state's part is the full model's
    (:func:`hmfreduced.model.full.state_rhs`, the window's outputs after the tangent vectors), then J v_j."""
    N = gamma.shape[0]
    theta = y[:N]
    sn, cn = work[0], work[1]
    C, S = full.state_rhs(tau, y, ydot, 2 * N * (n_vec + 1), gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub)
    nm = n_blocks(N - 1, MEAN_FIELD_BLOCK)
    Fc1 = F * sincos(tau - theta[0])[1]
    # The threaded kernel's sums (tangent_block_sums per (vector, block), added in block order as tangent_totals does)
    # and products (tangent_block), called directly: the same operations in the same order, so bitwise the same,
    # without the per-call block-sum array, argument tuples and views that cost ~0.4 us a call at N = 100 (a stability
    # run's steps are dispatch-bound there).
    for j in range(n_vec):
        off = 2 * N * (j + 1)
        c = 0.0
        s = 0.0
        for b in range(nm):
            lo, hi = block_bounds(b, MEAN_FIELD_BLOCK, 1, N)
            cb, sb = tangent_block_sums(sn, cn, y, off, lo, hi)
            c += cb
            s += sb
        tangent_block(gamma, Kbar, k, Fc1, C, S, c / (N - 1), s / (N - 1), sn, cn, y[off:off + 2 * N],
                      ydot[off:off + 2 * N], 0, N)


@numba.njit(cache=True)
def _rhs_threaded(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub, n_vec):
    """:func:`_rhs` on numba's threads, bitwise the same result: the mean field's blocks; the state's blocks; the
    tangent sums by (vector, mean-field block), added in block order; the tangent products by (vector, block)."""
    N = gamma.shape[0]
    theta = y[:N]
    sn, cn = work[0], work[1]
    C, S = full.state_rhs_threaded(tau, y, ydot, 2 * N * (n_vec + 1), gamma, Kbar, k, F, work, acc, tau0, sub_len,
                                   n_sub)
    nb = n_blocks(N, BLOCK)
    nm = n_blocks(N - 1, MEAN_FIELD_BLOCK)
    tpart = np.empty((n_vec * nm, 2))
    _threaded.tangent_sums_blocks(n_vec * nm, (sn, cn, y, tpart, nm))
    dC, dS = tangent_totals(tpart, n_vec, nm, N)
    Fc1 = F * sincos(tau - theta[0])[1]
    _threaded.tangent_blocks(n_vec * nb, (gamma, Kbar, k, Fc1, C, S, dC, dS, sn, cn, y, ydot, nb, BLOCK))


@numba.njit(cache=True)
def kernel(tau, y, ydot, args):
    """:func:`_rhs` with packed args = (gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub, n_vec):
    those of :func:`hmfreduced.model.full.kernel` and the number of tangent vectors; the parameters at tau from the
    schedule (:func:`~hmfreduced.model.kernels.ramped`).

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray
        The extended state [theta, p, v_1, ..., v_n_vec] (2N (n_vec + 1) values), then the window's extra states of
        the state, if any (layout: :mod:`hmfreduced.model.tangent`).
    ydot : ndarray
        Receives dy/dtau of the same layout: Eqs. (4)/(5) (mot1)/(motn) for the state, J v_j for the tangent vectors,
        then, by its length, what the window needs (:mod:`hmfreduced.model.kernels`).
    args : tuple
        (gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub, n_vec): those of
        :func:`hmfreduced.model.full.kernel`, then the number of tangent vectors (int).
    """
    gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub, n_vec = args
    _, gamma, Kbar, k, F = ramped(tau, schedule, gamma_a, gamma_b, gamma_t)
    _rhs(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub, n_vec)


@numba.njit(cache=True)
def kernel_threaded(tau, y, ydot, args):
    """:func:`kernel` on numba's threads (same args, bitwise the same ydot).

    Parameters
    ----------
    tau : float
        The time.
    y : ndarray
        The extended state [theta, p, v_1, ..., v_n_vec] (2N (n_vec + 1) values), then the window's extra states of
        the state, if any (layout: :mod:`hmfreduced.model.tangent`).
    ydot : ndarray
        Receives dy/dtau of the same layout: Eqs. (4)/(5) (mot1)/(motn) for the state, J v_j for the tangent vectors,
        then, by its length, what the window needs (:mod:`hmfreduced.model.kernels`).
    args : tuple
        (gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub, n_vec): those of
        :func:`hmfreduced.model.full.kernel`, then the number of tangent vectors (int).
    """
    gamma_a, gamma_b, gamma_t, schedule, work, acc, tau0, sub_len, n_sub, n_vec = args
    _, gamma, Kbar, k, F = ramped(tau, schedule, gamma_a, gamma_b, gamma_t)
    _rhs_threaded(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub, n_vec)


def model(params: Params, n_vec: int, threaded: bool | None = None, *, schedule: Schedule = CONSTANT,
          error_norm: str = "all") -> Model:
    """The full model with ``n_vec`` tangent vectors, as a :class:`~hmfreduced.model.contract.Model`.

    Parameters
    ----------
    params : Params
        The parameters (after the ramp of ``schedule``, if any).
    n_vec : int
        Number of tangent vectors, 1 <= n_vec <= 2N.
    threaded : bool or None
        The threaded kernel and stepper loops (bitwise the same results); None chooses by size
        (:func:`hmfreduced.model.full.use_threads`).
    schedule : Schedule
        Parameters moving in time, as for :func:`hmfreduced.model.full.model`.
    error_norm : {'all', 'state'}
        Components in the adaptive methods' error norm (:data:`ERROR_NORMS`): ``n_err`` = n_state or 2N.

    Returns
    -------
    Model
        State of length 2N (n_vec + 1) (module docstring); ``initial(spec)`` gives the full model's initial state
        followed by zero tangent vectors (the caller seeds them), or the model's own state if ``spec`` has that size.
    """
    if error_norm not in ERROR_NORMS:
        raise ValueError(f"error_norm must be one of {', '.join(ERROR_NORMS)}, got {error_norm!r}")
    N = params.N
    if isinstance(n_vec, bool) or not isinstance(n_vec, (int, np.integer)) or not 1 <= n_vec <= 2 * N:
        raise ValueError(f"the number of tangent vectors must be an integer in [1, 2N] = [1, {2 * N}], got {n_vec!r}")
    n_vec = int(n_vec)
    M = 2 * N
    base = full.model(params, threaded, schedule=schedule)

    def make_args(phase: Phase):
        return base.make_args(phase) + (n_vec,)

    def initial(spec):
        if not isinstance(spec, str) and np.shape(spec) == (M * (n_vec + 1),):
            return np.array(spec, dtype=float)
        return np.concatenate([full.initial_state(params, spec), np.zeros(M * n_vec)])

    return Model(
        name=f"full+tangent[{n_vec}]" + schedule.name(), params=params, n_state=M * (n_vec + 1),
        kernel=kernel_threaded if base.threaded else kernel, make_args=make_args,
        extra=base.extra,
        phases=lambda y: y[..., :N], velocities=lambda y: y[..., N:M], initial=initial,
        compiled="variational_threaded" if base.threaded else "variational", threaded=base.threaded,
        schedule=schedule, n_err=None if error_norm == "all" else M, quadrature=base.quadrature)


def jvp(tau: float, y, V, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """The state's derivative and the Jacobian-vector products J(tau, y) V of Eqs. (4)/(5) (mot1)/(motn).

    Parameters
    ----------
    tau : float
    y : array_like, shape (2N,)
        The state [theta, theta'].
    V : array_like, shape (2N,) or (2N, m)
        Tangent vectors (dtheta, dtheta') as columns.
    params : Params

    Returns
    -------
    ydot : ndarray, shape (2N,)
        d y / d tau (bitwise :func:`hmfreduced.model.full.rhs`).
    JV : ndarray, shape of V
        J(tau, y) V.

    Examples
    --------
    >>> import numpy as np, hmfreduced as h
    >>> p = h.Params(N=3, K=1.0, F=2.0, gamma=[0.2, 0.3, 0.4])
    >>> ydot, Jv = jvp(0.0, np.zeros(6), np.eye(6)[:, 3], p)     # a unit velocity of oscillator 1
    >>> Jv[:3].tolist(), float(Jv[3])                            # moves theta_1, damped by gamma_1
    ([1.0, 0.0, 0.0], -0.2)
    """
    N = params.N
    y = np.asarray(y, dtype=float)
    V = np.asarray(V, dtype=float)
    if y.shape != (2 * N,):
        raise ValueError(f"state must have shape (2N,) = ({2 * N},), got {y.shape}")
    W = V[:, None] if V.ndim == 1 else V
    if W.ndim != 2 or W.shape[0] != 2 * N or W.shape[1] < 1:
        raise ValueError(f"tangent vectors must have shape (2N,) or (2N, m) with 2N = {2 * N}, got {V.shape}")
    m = W.shape[1]
    ext = np.concatenate([y, np.ascontiguousarray(W.T).ravel()])
    out = np.empty_like(ext)
    _rhs(float(tau), ext, out, params.gamma, float(params.Kbar), float(params.k), float(params.F), np.empty((2, N)),
         False, 0.0, 1.0, 1, m)
    JV = out[2 * N:].reshape(m, 2 * N).T
    return out[:2 * N].copy(), (JV[:, 0].copy() if V.ndim == 1 else JV.copy())
