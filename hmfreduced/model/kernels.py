"""Compiled kernels shared by every model: the named force terms, their powers, the window's integrands, ramps.

The force on oscillator n of Eqs. (4)/(5) (mot1)/(motn) is the sum of three named terms, whose powers are the three
contributions of Eq. (7) (rate), w_n = w_n^Omega + w_n^Gamma + w_n^F:

* ``Omega``: coupling to the Omega-set, Kbar R sin(Theta - theta_n), with
  R exp(i Theta) = (1/(N-1)) sum_{n>=2} exp(i theta_n)                                     Eq. (3) (Z);
* ``Gamma``: friction, -gamma_n theta_n';
* ``F``: the drive F sin(tau - theta_1) on oscillator 1; for n >= 2 the coupling to oscillator 1,
  k sin(theta_1 - theta_n), through which the drive reaches the Omega-set.

The mean field is expanded with the angle-difference identity, Kbar R sin(Theta - theta_n) = Kbar (S cos theta_n -
C sin theta_n) with C + i S = R exp(i Theta), so one evaluation costs one sin and one cos per oscillator (O(N)). The
full model's right-hand side, the reduced models' power integrands (on the reconstructed phases), the ledger's
works and :func:`force_terms` all run :func:`full_rhs_block`, so the rates come from the code that drives the
dynamics.

What a kernel writes beside the dynamics (``qd``, the extra states' part of its output), by its length:

* nothing (0): the dynamics alone (a transient; or a DOP853 stage whose quadrature weight is zero);
* 3N: the three powers P_n^X = f_n^X theta_n' (the ledger's cumulative works, :mod:`hmfreduced.model.ledger`);
* 4N + 1 (= :func:`integrand_size`): the averaging window's integrands Q = [P^Omega, P^Gamma, P^F, theta', 1], in
  the layout of :mod:`hmfreduced.averaging`; the integrator weights them with the two tapers itself
  (:func:`quadrature_weights`; the compiled DOP853 stores Q per stage and sums once per step);
* 2 (4N + 1) (= :func:`hmfreduced.averaging.accumulator_size`): the accumulators' derivatives g_s Q and g_w Q, for
  the integrators that integrate them as ordinary states (CVODE, RK4).

How a kernel is written so that LLVM vectorises it (the pattern for every model's kernel, the variational
equations' included): sin and cos only through :mod:`hmfreduced.model.sincos` (``sincos_array`` on a block's slices,
``sincos`` for single angles: branch-free, so its loop is SIMD code; libm's calls are not); element loops run over
slices, ``a = x[lo:hi]`` and ``for i in range(hi - lo)``, because numba keeps a negative-index wrap-around select on
``x[n]`` when it cannot prove n >= 0, and that defeats or slows the vector loop; loop bodies branch-free (a scalar
ternary such as oscillator 1's drive, ``f1 if lo + i == 0 else ...``, becomes a vector select); one loop per block
computes everything its elements need (forces, derivative, integrands), without per-oscillator intermediate arrays;
reductions (the mean-field sums) in a separate loop in index order, which LLVM keeps scalar (an ordered sum cannot be
reordered without fast-math: ~0.6 ns per element, a fraction of the sin/cos pass); never ``fastmath`` in a function
that calls ``sincos`` (reassociation breaks its range reduction). Check the assembly or time it: bench/README.md.

Threads and determinism. The mean field's sums over the Omega-set are cut into fixed blocks of
:data:`~hmfreduced.model.parallel.MEAN_FIELD_BLOCK` oscillators in the serial kernel too: each block is summed in
index order, then the block sums in block order, so the summation order does not depend on the number of threads and
the threaded kernels (:mod:`hmfreduced.model._threaded`, the same block functions on numba's threads) are bitwise the
serial ones. Only IEEE additions, multiplications and divisions, each correctly rounded (no fast-math, so no
contraction into fused multiply-adds): the results are bitwise the same on every x86-64 CPU whatever vector width
LLVM picks (element-wise code; the sums are scalar). What differs across CPUs is the speed only. (libm's sin/cos,
which the kernels called before, pick FMA or non-FMA code paths by CPU in glibc, so their last bits could differ.)
The functions ending in ``_body`` are the loop bodies those drivers run: ``body(b, args)`` for block b.

Parameter ramps. A model's parameters may move in time from a start set (a) to its own (b) along the C-infinity step
s(tau) of :func:`ramp_fraction` over [t_a, t_a + T]: P(tau) = (1 - s) P_a + s P_b, exact at both ends. The ring-down
switches the force off this way (F_b = 0), a quasi-static sweep moves F, K, gamma_1, <gamma> or sigma_gamma.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..averaging import TERMS, taper
from .parallel import MEAN_FIELD_BLOCK, block_bounds, n_blocks
from .sincos import sincos, sincos_array

__all__ = ["force_terms", "mean_field", "mean_field_parts", "mean_field_total", "mean_field_body", "ramp_fraction",
           "blend", "ramped", "full_rhs_block", "full_rhs_body", "integrand_size", "finish_window", "window_outputs",
           "accumulate_weights", "quadrature_weights", "SCHEDULE_SIZE"]

#: Layout of a schedule array: [t_a, T, Kbar_a, Kbar_b, k_a, k_b, F_a, F_b] (:func:`ramped`).
SCHEDULE_SIZE = 8
#: Blocks of N values in the window's integrands (P^Omega, P^Gamma, P^F, theta'), before their constant 1.
_Q_BLOCKS = len(TERMS)


# ------------------------------------------------------------------ parameter ramps
@numba.njit(cache=True)
def ramp_fraction(tau, t_a, T):
    """s(tau) of a ramp: 0 before t_a, 1 from t_a + T on, the C-infinity step between.

    S(x) = e^{-1/x} / (e^{-1/x} + e^{-1/(1-x)}), x = (tau - t_a)/T, so that an adaptive solver sees a smooth
    right-hand side. T = 0 switches at t_a (s(t_a) = 1); t_a = inf never switches.

    Parameters
    ----------
    tau : float
        The time.
    t_a : float
        Start of the ramp (inf: never).
    T : float
        Its length (<= 0: a switch at t_a).

    Returns
    -------
    float
        s in [0, 1].
    """
    if tau < t_a:
        return 0.0
    if T <= 0.0 or tau >= t_a + T:
        return 1.0
    x = (tau - t_a) / T
    if x <= 0.0:
        return 0.0
    a = math.exp(-1.0 / x)
    b = math.exp(-1.0 / (1.0 - x))
    return a / (a + b)


@numba.njit(cache=True)
def blend(a, b, s):
    """(1 - s) a + s b: a at s = 0 and b at s = 1, exactly.

    Parameters
    ----------
    a, b : float
        The values at s = 0 and s = 1.
    s : float
        The ramp's fraction (:func:`ramp_fraction`).

    Returns
    -------
    float
        (1 - s) a + s b.
    """
    return (1.0 - s) * a + s * b


@numba.njit(cache=True)
def ramped(tau, schedule, gamma_a, gamma_b, gamma_t):
    """(s, gamma, Kbar, k, F) at tau for a schedule array (layout :data:`SCHEDULE_SIZE`).

    gamma is gamma_a before the ramp, gamma_b after it, and gamma_t (filled) during it; a constant model passes the
    same array as gamma_a and gamma_b and t_a = inf.

    Parameters
    ----------
    tau : float
        The time.
    schedule : ndarray, shape (8,)
        [t_a, T, Kbar_a, Kbar_b, k_a, k_b, F_a, F_b] (:meth:`hmfreduced.model.contract.Schedule.arrays`).
    gamma_a, gamma_b : ndarray, shape (N,)
        The damping before and after the ramp.
    gamma_t : ndarray, shape (N,)
        Work array, filled with the blended damping when 0 < s < 1.

    Returns
    -------
    s : float
        The ramp's fraction at tau (:func:`ramp_fraction`).
    gamma : ndarray, shape (N,)
        gamma_a (s = 0), gamma_b (s = 1) or gamma_t.
    Kbar, k, F : float
        The blended parameters (:func:`blend`).
    """
    s = ramp_fraction(tau, schedule[0], schedule[1])
    Kbar = blend(schedule[2], schedule[3], s)
    k = blend(schedule[4], schedule[5], s)
    F = blend(schedule[6], schedule[7], s)
    if s == 0.0:
        return s, gamma_a, Kbar, k, F
    if s == 1.0:
        return s, gamma_b, Kbar, k, F
    for n in range(gamma_t.shape[0]):
        gamma_t[n] = blend(gamma_a[n], gamma_b[n], s)
    return s, gamma_t, Kbar, k, F


# ------------------------------------------------------------------ the mean field
@numba.njit(cache=True)
def _sincos_block(theta, sn, cn, lo, hi):
    """sn, cn = sin, cos of theta[lo:hi] (vectorised); returns (sum of cn, sum of sn) over [lo, hi), in index order."""
    sincos_array(theta[lo:hi], sn[lo:hi], cn[lo:hi])
    c_ = cn[lo:hi]
    s_ = sn[lo:hi]
    c = 0.0
    s = 0.0
    for i in range(hi - lo):
        c += c_[i]
        s += s_[i]
    return c, s


@numba.njit(cache=True)
def mean_field_body(b, args):
    """Block b of the mean-field sums: args = (theta, sn, cn, part); part[b] = (sum cos, sum sin).

    Parameters
    ----------
    b : int
        The block: oscillators of the Omega-set (indices 1..N-1) in blocks of
        :data:`~hmfreduced.model.parallel.MEAN_FIELD_BLOCK`.
    args : tuple
        (theta, sn, cn, part): the phases, shape (N,); sn, cn, shape (N,), receive the sines and cosines of the
        block's phases; part, shape (blocks, 2), receives the block's sums of cos and sin (in index order) in part[b].
    """
    theta, sn, cn, part = args
    lo, hi = block_bounds(b, MEAN_FIELD_BLOCK, 1, theta.shape[0])
    c, s = _sincos_block(theta, sn, cn, lo, hi)
    part[b, 0] = c
    part[b, 1] = s


@numba.njit(cache=True)
def mean_field_parts(theta, sn, cn):
    """sin, cos of oscillator 1 into sn[0], cn[0], and the block-sum array for the Omega-set's blocks.

    Parameters
    ----------
    theta : ndarray, shape (N,)
        The phases.
    sn, cn : ndarray, shape (N,)
        Receive sin and cos of theta_1 in their first entries.

    Returns
    -------
    ndarray, shape (blocks, 2)
        Uninitialised, one row per mean-field block of the N - 1 oscillators of the Omega-set (for
        :func:`mean_field_body`).
    """
    sn[0], cn[0] = sincos(theta[0])
    return np.empty((n_blocks(theta.shape[0] - 1, MEAN_FIELD_BLOCK), 2))


@numba.njit(cache=True)
def mean_field_total(part, N):
    """C = R cos Theta, S = R sin Theta of Eq. (3) (Z) from the block sums, added in block order.

    Parameters
    ----------
    part : ndarray, shape (blocks, 2)
        The block sums of cos and sin (:func:`mean_field_body`).
    N : int
        Number of oscillators (the sums are divided by N - 1).

    Returns
    -------
    C, S : float
        R cos Theta and R sin Theta.
    """
    C = 0.0
    S = 0.0
    for b in range(part.shape[0]):
        C += part[b, 0]
        S += part[b, 1]
    return C / (N - 1), S / (N - 1)


@numba.njit(cache=True)
def mean_field(theta, sn, cn):
    """C = R cos Theta, S = R sin Theta of Eq. (3) (Z), in fixed blocks (see the module docstring).

    Also fills sn, cn (shape (N,)) with sin and cos of every theta_n.

    Parameters
    ----------
    theta : ndarray, shape (N,)
        The phases, index 0 = oscillator 1.
    sn, cn : ndarray, shape (N,)
        Receive sin and cos of every phase.

    Returns
    -------
    C, S : float
        R cos Theta and R sin Theta, Eq. (3) (Z), over the Omega-set (oscillators 2..N).
    """
    # mean_field_parts, mean_field_body per block and mean_field_total (the threaded kernel's pieces) inline: the
    # same operations in the same order, so bitwise the same, without the block-sum array and the argument tuple
    # (~0.15 us a call, most of a small system's kernel)
    N = theta.shape[0]
    sn[0], cn[0] = sincos(theta[0])
    C = 0.0
    S = 0.0
    for b in range(n_blocks(N - 1, MEAN_FIELD_BLOCK)):
        lo, hi = block_bounds(b, MEAN_FIELD_BLOCK, 1, N)
        c, s = _sincos_block(theta, sn, cn, lo, hi)
        C += c
        S += s
    return C / (N - 1), S / (N - 1)


# ------------------------------------------------------------------ force terms, derivative, integrands
@numba.njit(cache=True)
def integrand_size(N):
    """Length of the window's integrands Q = [P^Omega, P^Gamma, P^F, theta' (N each), 1]: half the accumulators.

    Parameters
    ----------
    N : int
        Number of oscillators.

    Returns
    -------
    int
        4N + 1.
    """
    return _Q_BLOCKS * N + 1


@numba.njit(cache=True, inline="always")
def _terms(Kbar, k, C, S, s1, c1, f1, first, s, c, g, v):
    """The three force terms (f^Omega, f^Gamma, f^F) of one oscillator; ``first``: it is oscillator 1 (drive f1)."""
    fO = Kbar * (S * c - C * s)
    fG = -g * v
    fF = k * (s1 * c - c1 * s)
    return fO, fG, f1 if first else fF


@numba.njit(cache=True)
def full_rhs_block(tau, theta, p, gamma, Kbar, k, F, C, S, sn, cn, yd, qd, gs, gw, lo, hi):
    """Eqs. (4)/(5) (mot1)/(motn) for oscillators [lo, hi), given the mean field C, S and sn, cn of every phase.

    yd (length >= 2N) receives [theta', theta''] at [lo, hi) and [N + lo, N + hi); qd the extra states' part by its
    length (module docstring): nothing, the three powers, the window's integrands Q or the tapered blocks g_s Q,
    g_w Q (gs, gw: the tapers at tau). The constant entries of Q are :func:`finish_window`'s.

    Parameters
    ----------
    tau : float
        The time.
    theta, p : ndarray, shape (N,)
        Phases and velocities, index 0 = oscillator 1.
    gamma : ndarray, shape (N,)
        The damping.
    Kbar, k, F : float
        Coupling to the Omega-set, coupling to oscillator 1 and the drive's amplitude.
    C, S : float
        The mean field, Eq. (3) (Z) (:func:`mean_field`).
    sn, cn : ndarray, shape (N,)
        sin and cos of every phase.
    yd : ndarray, length >= 2N
        Receives theta' and theta'' of the block.
    qd : ndarray
        Receives the extra states' part; its length (0, 3N, 4N + 1 or 8N + 2) says which (module docstring);
        the powers are P_n^X = f_n^X theta_n' of Eq. (7) (rate).
    gs, gw : float
        The sub-window and whole-window tapers at tau (used for length 8N + 2 only).
    lo, hi : int
        The block of oscillators [lo, hi).
    """
    N = theta.shape[0]
    m = hi - lo
    nq = qd.shape[0]
    if nq != 0 and nq != 3 * N and nq != integrand_size(N) and nq != 2 * integrand_size(N):
        raise ValueError("full_rhs_block: the extra states' output has none of the lengths 0, 3N, 4N + 1, 8N + 2")
    s1 = sn[0]
    c1 = cn[0]
    f1 = F * sincos(tau - theta[0])[0]
    s_, c_, g_, v_ = sn[lo:hi], cn[lo:hi], gamma[lo:hi], p[lo:hi]
    d1, d2 = yd[lo:hi], yd[N + lo:N + hi]
    if nq == 0:
        for i in range(m):
            fO, fG, fF = _terms(Kbar, k, C, S, s1, c1, f1, lo + i == 0, s_[i], c_[i], g_[i], v_[i])
            d1[i] = v_[i]
            d2[i] = (fO + fG) + fF
        return
    qO, qG, qF = qd[lo:hi], qd[N + lo:N + hi], qd[2 * N + lo:2 * N + hi]
    for i in range(m):
        v = v_[i]
        fO, fG, fF = _terms(Kbar, k, C, S, s1, c1, f1, lo + i == 0, s_[i], c_[i], g_[i], v)
        d1[i] = v
        d2[i] = (fO + fG) + fF
        qO[i] = fO * v
        qG[i] = fG * v
        qF[i] = fF * v
    if nq > 3 * N:
        qd[3 * N + lo:3 * N + hi] = v_
    if nq == 2 * integrand_size(N):
        _taper_block(qd, integrand_size(N), gs, gw, lo, hi)


@numba.njit(cache=True)
def _taper_block(qd, B, gs, gw, lo, hi):
    """The two tapered blocks from the integrands in qd[:B]: qd[B + j] = gw Q_j, then qd[j] = gs Q_j (j in the
    oscillators' four blocks [lo, hi))."""
    N = (B - 1) // _Q_BLOCKS
    for j in range(_Q_BLOCKS):
        q = qd[j * N + lo:j * N + hi]
        w = qd[B + j * N + lo:B + j * N + hi]
        for i in range(hi - lo):
            w[i] = gw * q[i]
            q[i] = gs * q[i]


@numba.njit(cache=True)
def full_rhs_body(b, args):
    """Block b of :func:`full_rhs_block`; args as its arguments but lo, hi, then the block length.

    Parameters
    ----------
    b : int
        The block: oscillators [b block, min((b + 1) block, N)).
    args : tuple
        (tau, theta, p, gamma, Kbar, k, F, C, S, sn, cn, yd, qd, gs, gw, block).
    """
    tau, theta, p, gamma, Kbar, k, F, C, S, sn, cn, yd, qd, gs, gw, block = args
    lo, hi = block_bounds(b, block, 0, theta.shape[0])
    full_rhs_block(tau, theta, p, gamma, Kbar, k, F, C, S, sn, cn, yd, qd, gs, gw, lo, hi)


@numba.njit(cache=True)
def window_outputs(tau, ydot, offset, N, acc, tau0, sub_len, n_sub):
    """(qd, gs, gw): the part of ydot after ``offset`` that a window's kernel fills, and the tapers if it is tapered.

    Without acc, or with a ydot of length ``offset`` (a DOP853 stage that needs no integrands), qd is empty.

    Parameters
    ----------
    tau : float
        The time.
    ydot : ndarray
        The kernel's output.
    offset : int
        Where the extra states' part begins (after the dynamical derivatives).
    N : int
        Number of oscillators.
    acc : bool
        Whether the phase has a window.
    tau0, sub_len, n_sub : float, float, int
        The window (:mod:`hmfreduced.averaging`).

    Returns
    -------
    qd : ndarray
        ``ydot[offset:]`` (a view), or an empty slice without acc.
    gs, gw : float
        The tapers at tau (:func:`accumulate_weights`) when qd has the tapered blocks' length 2 (4N + 1), else 0.
    """
    qd = ydot[offset:] if acc else ydot[offset:offset]
    if qd.shape[0] == 2 * integrand_size(N):
        gs, gw = accumulate_weights(tau, tau0, sub_len, n_sub)
        return qd, gs, gw
    return qd, 0.0, 0.0


@numba.njit(cache=True)
def finish_window(qd, N, gs, gw):
    """The constant entries of the window's output: Q's 1, or the tapers themselves in the tapered blocks.

    Parameters
    ----------
    qd : ndarray
        The window's output (:func:`window_outputs`); left alone unless of length 4N + 1 or 2 (4N + 1).
    N : int
        Number of oscillators.
    gs, gw : float
        The tapers at the time of the evaluation.
    """
    B = integrand_size(N)
    if qd.shape[0] == B:
        qd[B - 1] = 1.0
    elif qd.shape[0] == 2 * B:
        qd[B - 1] = gs
        qd[2 * B - 1] = gw


@numba.njit(cache=True)
def force_terms(tau, theta, p, gamma, Kbar, k, F, fO, fG, fF, sn, cn):
    """Fill fO, fG, fF (shape (N,)) with the three force terms; sn, cn are work arrays of shape (N,).

    theta, p : phases and velocities, shape (N,), index 0 = oscillator 1. The terms are the powers of
    :func:`full_rhs_block` divided by theta' (computed here with theta' = 1).

    Parameters
    ----------
    tau : float
        The time.
    theta, p : ndarray, shape (N,)
        Phases and velocities.
    gamma : ndarray, shape (N,)
        The damping.
    Kbar, k, F : float
        Coupling to the Omega-set, coupling to oscillator 1 and the drive's amplitude.
    fO, fG, fF : ndarray, shape (N,)
        Receive the terms f^Omega, f^Gamma = -gamma_n theta_n' and f^F of Eqs. (4)/(5) (mot1)/(motn).
    sn, cn : ndarray, shape (N,)
        Work arrays (left holding sin and cos of the phases).
    """
    N = theta.shape[0]
    C, S = mean_field(theta, sn, cn)
    q = np.empty(3 * N)
    full_rhs_block(tau, theta, np.ones(N), gamma, Kbar, k, F, C, S, sn, cn, np.empty(2 * N), q, 0.0, 0.0, 0, N)
    fO[:] = q[:N]
    fF[:] = q[2 * N:]
    for n in range(N):
        fG[n] = -gamma[n] * p[n]


# ------------------------------------------------------------------ the tapers
@numba.njit(cache=True)
def accumulate_weights(tau, tau0, sub_len, n_sub):
    """(g_s, g_w): the sub-window and the whole-window taper weights at tau (:mod:`hmfreduced.averaging`).

    Parameters
    ----------
    tau : float
        The time.
    tau0 : float
        The window's start.
    sub_len : float
        Length of a sub-window (the whole window is n_sub of them).
    n_sub : int
        Number of sub-windows.

    Returns
    -------
    g_s, g_w : float
        The sub-window taper and the whole-window taper at tau.
    """
    return taper(tau, tau0, sub_len, n_sub), taper(tau, tau0, sub_len * n_sub, 1)


@numba.njit(cache=True)
def quadrature_weights(t, spec, g, col):
    """The weights of the extra states' blocks at t into g[:, col]: spec = [tau0, sub_len, n_sub] of a window (the
    two tapers, :func:`accumulate_weights`), or empty (one block of plain integrals: weight 1).

    Parameters
    ----------
    t : float
        The time.
    spec : ndarray, shape (3,) or (0,)
        [tau0, sub_len, n_sub], or empty.
    g : ndarray, shape (m, columns)
        Receives the weights in column col: g[0, col] (and g[1, col] for a window).
    col : int
        The column.
    """
    if spec.shape[0] == 0:
        g[0, col] = 1.0
    else:
        g[0, col], g[1, col] = accumulate_weights(t, spec[0], spec[1], int(spec[2]))
