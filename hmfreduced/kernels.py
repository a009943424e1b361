"""Compiled kernels shared by every model: the named force terms, their powers and the accumulators.

The force on oscillator n of Eqs. (mot1)/(motn) is the sum of three named terms, whose powers are the
three contributions of Eq. (rate), w_n = w_n^Omega + w_n^Gamma + w_n^F:

* ``Omega``: coupling to the Omega-set, Kbar R sin(Theta - theta_n), with
  R exp(i Theta) = (1/(N-1)) sum_{n>=2} exp(i theta_n)                                     (Z);
* ``Gamma``: friction, -gamma_n theta_n';
* ``F``: the drive F sin(tau - theta_1) on oscillator 1; for n >= 2 the coupling to oscillator 1,
  k sin(theta_1 - theta_n), through which the drive reaches the Omega-set.

:func:`force_terms` evaluates them in O(N) (the mean field expanded with the angle-difference
identity: one sin and one cos per oscillator). The full model's right-hand side, the reduced models'
power integrands (on the reconstructed phases) and :func:`accumulate` all call it, so the rates come
from the same code that drives the dynamics. The accumulator layout is :mod:`hmfreduced.averaging`'s.

Threaded variants. :func:`force_terms_threaded` and :func:`accumulate_threaded` are the same
computations spread over numba's threads (``parallel=True``, ``prange``), for large N. Their results
are **bitwise identical** to the serial kernels, by construction rather than by luck: every
element-wise operation is the same expression in both (a shared block function), and the only
reduction, the mean field's sums over the Omega-set, is cut into fixed blocks of
:data:`MEAN_FIELD_BLOCK` oscillators in *both* kernels: each block is summed in index order, then the
block sums are added in block order on one thread. The summation order therefore does not depend on
the number of threads (for N - 1 <= MEAN_FIELD_BLOCK it is one block: the plain left-to-right sum).
No fast-math flags are used, so the compiler may not reorder the sums either.
"""

from __future__ import annotations

import math
import os

# How numba's OpenMP threads (libgomp, loaded at the first threaded call) wait between parallel
# loops. libgomp's default spins ~3 ms before sleeping: with more runnable processes than cores the
# spinning threads took the cores the working threads needed (N = 30001, 1 + 1 tau: 29 s threaded
# vs 1.4 s serial at load 12 on 2 cores). Passive waiting (no spin) avoids that but makes every
# parallel loop pay a thread wake-up (~60 us here against ~2 us when spinning; a DOP853 step has
# ~40 loops), which held the speed-up at N = 1e5 to 1.4x on 2 free cores. A short spin, 10^4
# iterations (~0.1 ms by libgomp's estimate), gets 1.7-1.8x there and costs little at load 5
# (bench/README.md, "Size scaling"). A user's OMP_WAIT_POLICY or GOMP_SPINCOUNT wins.
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["GOMP_SPINCOUNT"] = "10000"

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import types  # noqa: E402
from numba.core import cgutils  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

from .averaging import taper

__all__ = ["force_terms", "accumulate", "force_terms_threaded", "accumulate_threaded", "MEAN_FIELD_BLOCK",
           "BLOCK", "LANES", "fetch_add", "lanes", "force_amplitude", "check_switch"]

#: Oscillators per block of the mean-field sums (and of the threaded loops). 4096 values of sin and
#: cos (64 KB) fit in L2; at N = 10^6 this gives 245 blocks, enough to balance any thread count.
MEAN_FIELD_BLOCK = 4096
#: Components per block of the element-wise threaded loops.
BLOCK = 8192


@numba.njit(cache=True)
def _n_blocks(n, block):
    return (n + block - 1) // block


# ------------------------------------------------------------- dynamic scheduling of the blocks
# numba's prange is scheduled statically: each thread gets an equal contiguous share of the
# iterations, decided before the loop starts. On shared cores one thread is often slower (its vCPU
# descheduled or slowed by the host), and the other then waits at the loop's end: at N = 1e5 runs
# reached 1.4-1.8x on 2 threads with both threads busy all along. The threaded loops therefore hand
# out their blocks dynamically: ``LANES`` lanes (prange iterations, at least one per thread) each
# take the next block from a shared counter, incremented atomically, until none is left. Which
# thread computes a block never changes what is computed, and every reduction is stored per block
# and summed in block order afterwards, so the results stay bitwise those of the serial loops.
#: prange iterations of a dynamically scheduled loop (>= any thread count used here)
LANES = 64


@intrinsic
def fetch_add(typingctx, counter, index):
    """Atomically ``old = counter[index]; counter[index] += 1; return old`` (int64 array)."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64 and isinstance(index, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary, idx = args
        a = context.make_array(aryty)(context, builder, ary)
        idx = context.cast(builder, idx, idxty, types.intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, a, [idx])
        return builder.atomic_rmw("add", ptr, context.get_constant(types.int64, 1), "monotonic")

    return types.int64(counter, index), codegen


@numba.njit(cache=True)
def lanes(nb):
    """Lanes of a dynamically scheduled loop over nb blocks."""
    return min(nb, LANES)


@numba.njit(cache=True)
def _sincos_block(theta, sn, cn, lo, hi):
    """sn, cn = sin, cos of theta[lo:hi]; returns (sum of cn, sum of sn) over [lo, hi), in index order."""
    c = 0.0
    s = 0.0
    for n in range(lo, hi):
        sn[n] = np.sin(theta[n])
        cn[n] = np.cos(theta[n])
        c += cn[n]
        s += sn[n]
    return c, s


@numba.njit(cache=True)
def _terms_block(tau, theta, p, gamma, Kbar, k, F, C, S, fO, fG, fF, sn, cn, lo, hi):
    # Kbar R sin(Theta - theta_n) = Kbar (R sin Theta cos theta_n - R cos Theta sin theta_n)
    for n in range(lo, hi):
        fO[n] = Kbar * (S * cn[n] - C * sn[n])
        fG[n] = -gamma[n] * p[n]
    if lo == 0:
        fF[0] = F * np.sin(tau - theta[0])
    s1 = sn[0]
    c1 = cn[0]
    for n in range(max(lo, 1), hi):
        fF[n] = k * (s1 * cn[n] - c1 * sn[n])


@numba.njit(cache=True)
def _mean_field(theta, sn, cn):
    """C = R cos Theta, S = R sin Theta of Eq. (Z), in fixed blocks (see the module docstring)."""
    N = theta.shape[0]
    sn[0] = np.sin(theta[0])
    cn[0] = np.cos(theta[0])
    nb = _n_blocks(N - 1, MEAN_FIELD_BLOCK)
    C = 0.0
    S = 0.0
    for b in range(nb):
        c, s = _sincos_block(theta, sn, cn, 1 + b * MEAN_FIELD_BLOCK, min(N, 1 + (b + 1) * MEAN_FIELD_BLOCK))
        C += c
        S += s
    return C / (N - 1), S / (N - 1)


@numba.njit(cache=True, parallel=True)
def _mean_field_threaded(theta, sn, cn):
    """:func:`_mean_field` with the blocks on numba's threads; the block sums are added in block order."""
    N = theta.shape[0]
    sn[0] = np.sin(theta[0])
    cn[0] = np.cos(theta[0])
    nb = _n_blocks(N - 1, MEAN_FIELD_BLOCK)
    part = np.empty((nb, 2))
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(lanes(nb)):
        while True:
            b = fetch_add(ctr, 0)
            if b >= nb:
                break
            c, s = _sincos_block(theta, sn, cn, 1 + b * MEAN_FIELD_BLOCK, min(N, 1 + (b + 1) * MEAN_FIELD_BLOCK))
            part[b, 0] = c
            part[b, 1] = s
    C = 0.0
    S = 0.0
    for b in range(nb):
        C += part[b, 0]
        S += part[b, 1]
    return C / (N - 1), S / (N - 1)


@numba.njit(cache=True)
def force_terms(tau, theta, p, gamma, Kbar, k, F, fO, fG, fF, sn, cn):
    """Fill fO, fG, fF (shape (N,)) with the three force terms; sn, cn are work arrays of shape (N,).

    theta, p : phases and velocities, shape (N,), index 0 = oscillator 1.
    """
    C, S = _mean_field(theta, sn, cn)
    _terms_block(tau, theta, p, gamma, Kbar, k, F, C, S, fO, fG, fF, sn, cn, 0, theta.shape[0])


@numba.njit(cache=True, parallel=True)
def force_terms_threaded(tau, theta, p, gamma, Kbar, k, F, fO, fG, fF, sn, cn):
    """:func:`force_terms` on numba's threads; bitwise the same result (module docstring)."""
    N = theta.shape[0]
    C, S = _mean_field_threaded(theta, sn, cn)
    nb = _n_blocks(N, BLOCK)
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(lanes(nb)):
        while True:
            b = fetch_add(ctr, 0)
            if b >= nb:
                break
            _terms_block(tau, theta, p, gamma, Kbar, k, F, C, S, fO, fG, fF, sn, cn, b * BLOCK, min(N, (b + 1) * BLOCK))


@numba.njit(cache=True)
def _accumulate_block(gs, gw, p, fO, fG, fF, ydot, offset, lo, hi):
    N = p.shape[0]
    B = 4 * N + 1
    for n in range(lo, hi):
        pO = fO[n] * p[n]
        pG = fG[n] * p[n]
        pF = fF[n] * p[n]
        ydot[offset + n] = gs * pO
        ydot[offset + N + n] = gs * pG
        ydot[offset + 2 * N + n] = gs * pF
        ydot[offset + 3 * N + n] = gs * p[n]
        ydot[offset + B + n] = gw * pO
        ydot[offset + B + N + n] = gw * pG
        ydot[offset + B + 2 * N + n] = gw * pF
        ydot[offset + B + 3 * N + n] = gw * p[n]


@numba.njit(cache=True)
def accumulate(tau, p, fO, fG, fF, ydot, offset, tau0, sub_len, n_sub):
    """Accumulator derivatives at ydot[offset:], in the layout of :mod:`hmfreduced.averaging`.

    Two blocks of 4N + 1: g P^Omega, g P^Gamma, g P^F, g theta' (each (N,)) and g itself, first with
    the sub-window taper g_s (n_sub bumps of length sub_len from tau0), then with the whole-window
    taper g_w (one bump over [tau0, tau0 + n_sub sub_len]). They depend on the dynamical state only,
    never on the accumulators (the compiled DOP853 relies on this to skip their stage vectors).
    """
    N = p.shape[0]
    B = 4 * N + 1
    gs = taper(tau, tau0, sub_len, n_sub)
    gw = taper(tau, tau0, sub_len * n_sub, 1)
    _accumulate_block(gs, gw, p, fO, fG, fF, ydot, offset, 0, N)
    ydot[offset + 4 * N] = gs
    ydot[offset + B + 4 * N] = gw


@numba.njit(cache=True, parallel=True)
def accumulate_threaded(tau, p, fO, fG, fF, ydot, offset, tau0, sub_len, n_sub):
    """:func:`accumulate` on numba's threads (element-wise: bitwise the same result)."""
    N = p.shape[0]
    B = 4 * N + 1
    gs = taper(tau, tau0, sub_len, n_sub)
    gw = taper(tau, tau0, sub_len * n_sub, 1)
    nb = _n_blocks(N, BLOCK)
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(lanes(nb)):
        while True:
            b = fetch_add(ctr, 0)
            if b >= nb:
                break
            _accumulate_block(gs, gw, p, fO, fG, fF, ydot, offset, b * BLOCK, min(N, (b + 1) * BLOCK))
    ydot[offset + 4 * N] = gs
    ydot[offset + B + 4 * N] = gw


# ------------------------------------------------------------------ switched force (ring-down)
@numba.njit(cache=True)
def force_amplitude(tau, F, tau_off, ramp):
    """The force amplitude F(tau): F before tau_off, 0 from tau_off + ramp on.

    ramp = 0 switches abruptly (F(tau_off) = 0); ramp > 0 lowers F over [tau_off, tau_off + ramp]
    along the C-infinity step S(x) = e^{-1/(1-x)} / (e^{-1/x} + e^{-1/(1-x)}), x = (tau - tau_off)/ramp,
    so that an adaptive solver sees a smooth right-hand side. tau_off = inf: a constant force.
    """
    if tau < tau_off:
        return F
    if ramp <= 0.0 or tau >= tau_off + ramp:
        return 0.0
    x = (tau - tau_off) / ramp
    if x <= 0.0:
        return F
    a = math.exp(-1.0 / x)
    b = math.exp(-1.0 / (1.0 - x))
    return F * b / (a + b)


def check_switch(tau_off, ramp) -> tuple[float, float]:
    """(tau_off, ramp) as floats, or ValueError with one line (tau_off may be inf: never switched)."""
    try:
        t_off, r = float(tau_off), float(ramp)
    except (TypeError, ValueError):
        raise ValueError(f"tau_off and ramp must be real numbers, got {tau_off!r}, {ramp!r}") from None
    if math.isnan(t_off) or t_off == -math.inf:
        raise ValueError(f"tau_off must be a real number or inf, got {tau_off!r}")
    if not math.isfinite(r) or r < 0:
        raise ValueError(f"ramp must be finite and >= 0, got {ramp!r}")
    return t_off, r
