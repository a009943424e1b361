"""Compiled integration loops: DOP853 with dense output and the classical fixed-step RK4.

Both loops are numba functions that take the model's compiled right-hand side ``fun(t, y, ydot,
args)`` as an argument, so a whole chunk of steps runs without returning to Python (the cost of a
step is the cost of its stages). They return to the caller at every output time and after at most
``max_chunk`` steps, so that a Python driver can report progress and honour Ctrl-C promptly.

DOP853 is the explicit Dormand-Prince 8(5,3) pair of Hairer, Norsett & Wanner (Solving ODEs I,
Sect. II.10), with scipy's coefficient tables (``scipy.integrate._ivp.dop853_coefficients``), its
error norm (the 5th- and 3rd-order estimates combined as in Hairer's ``DOP853``), Hairer's PI
step-size controller with beta = 0.04 (Hairer's recommendation; without it 30-40 % of the steps of a
regime-1b run are rejected at rtol 1e-6..1e-8, bench/README.md) and the 7th-order dense output,
used for trajectory samples inside a step (three extra stages per step that holds samples).

Only the dynamical states (the first ``n_dyn = K.shape[1]`` components) enter the error norm. The
accumulators that follow them (tapered integrals of the power terms, :mod:`hmfreduced.averaging`)
are integrated with the same stages, so they are as accurate as the trajectory they integrate, but
they must not dilute oscillator 1's error in the norm (as CVODES excludes quadratures with errconQ
off). Their derivatives depend on the dynamical stage values only, so their stages are never
stored: each stage's accumulator derivative is added, weighted by b_j, to a running sum (the same
floating-point operations in the same order as summing stored stages, so bitwise the same result).
That keeps 16 stage vectors of the 2N dynamical states instead of 16 of the whole 10N + 2 state.

With ``threaded=True`` the element-wise loops of a step run on numba's threads, their blocks handed
out dynamically (:func:`hmfreduced.kernels.fetch_add`); the error norm's sum is cut into fixed
blocks in both paths and the block sums are added in block order, so threaded and serial steps are
bitwise identical.

Caching: numba keys a compiled function by its argument types, and the type of a dispatcher
argument is the dispatcher's identity, different in every process, so a loop called with the kernel
as an argument is compiled anew in every process (~10 s). Each model module therefore defines its
own thin wrappers, ``dop853_<model>(args, ...) = dop853_chunk(kernel, args, ...)``, whose types are
plain and which numba caches on disk (``full.py``, ``reduced.py``). As for every numba cache, a
change to this file does not invalidate those wrappers' cache entries: clear ``__pycache__`` (or touch
the model module) after editing the loops.

Status codes: 0 reached ``t_stop``; 1 chunk done, call again; -1 more than ``max_steps`` steps;
-2 step size underflow; -3 non-finite state or derivative.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _c

from .kernels import BLOCK, _n_blocks, fetch_add, lanes

__all__ = ["dop853_chunk", "dop853_initial_step", "rk4_chunk", "N_STAGES_EXTENDED", "STATUS_TEXT"]

N_STAGES = _c.N_STAGES                      # 12
N_STAGES_EXTENDED = _c.N_STAGES_EXTENDED    # 16
_A = np.ascontiguousarray(_c.A, dtype=np.float64)
_B = np.ascontiguousarray(_c.B, dtype=np.float64)
_C = np.ascontiguousarray(_c.C, dtype=np.float64)
_E3 = np.ascontiguousarray(_c.E3, dtype=np.float64)
_E5 = np.ascontiguousarray(_c.E5, dtype=np.float64)
_D = np.ascontiguousarray(_c.D, dtype=np.float64)

# Hairer's DOP853 defaults: safety 0.9, step ratio in [1/3, 6]; PI-controller exponent beta = 0.04.
_SAFE = 0.9
_FAC1 = 1.0 / 3.0
_FAC2 = 6.0
_BETA = 0.04
_EXPO1 = 1.0 / 8.0 - _BETA * 0.2

STATUS_TEXT = {0: "reached the output time", 1: "chunk done", -1: "too many steps",
               -2: "step size underflow", -3: "non-finite state or derivative"}


# Components per block of the threaded loops (the kernels' BLOCK), and of the error norm's sums
# (which are cut into these blocks in the serial loop too, so that serial and threaded steps are
# bitwise identical).
_BLOCK = BLOCK


@numba.njit(cache=True)
def _nb(n):
    return _n_blocks(n, _BLOCK)


# ----------------------------------------------------------------- element-wise pieces of a step
# Each piece is a block function (the arithmetic, shared) and a threaded driver over blocks; the
# serial path calls the block function over the whole range. Element-wise, so bitwise equal. The
# pieces are fused so that a step has few parallel regions (each costs a thread wake-up).
@numba.njit(cache=True)
def _stage_block(y, K, s, hh, ystage, lo, hi):
    for i in range(lo, hi):
        acc = 0.0
        for j in range(s):
            acc += _A[s, j] * K[j, i]
        ystage[i] = y[i] + hh * acc


# The threaded loops hand their blocks out dynamically (kernels.fetch_add: a shared counter, taken
# atomically by each lane), not in numba's static equal shares: on shared cores one thread is often
# slower, and with static shares the other waited for it at every loop's end.
@numba.njit(cache=True, parallel=True)
def _stage_threaded(y, K, s, hh, ystage, n):
    nb = _nb(n)
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(lanes(nb)):
        while True:
            b = fetch_add(ctr, 0)
            if b >= nb:
                break
            _stage_block(y, K, s, hh, ystage, b * _BLOCK, min(n, (b + 1) * _BLOCK))


@numba.njit(cache=True)
def _stage(y, K, s, hh, ystage, n, threaded):
    if threaded:
        _stage_threaded(y, K, s, hh, ystage, n)
    else:
        _stage_block(y, K, s, hh, ystage, 0, n)


@numba.njit(cache=True)
def _after_stage_block(s, hh, y, K, kacc0, ystage, ynew, fbuf, n_dyn, lo, hi):
    """After stage s (0 = step start, K[0] and kacc0 known; s >= 1: f of stage s in K[s] or fbuf).

    Dynamical components: K[s] <- fbuf (with accumulators), then stage s+1's argument ystage, or
    after the last stage ynew = y + hh sum_j b_j K_j. Accumulators (i >= n_dyn): their stages are not
    stored; the B-weighted sum is built in ynew as the stages come (``acc = 0.0; acc += b_j k_j`` in
    the order of j, exactly as for stored stages), and ynew = y + hh * sum after the last stage.
    """
    copy = fbuf.shape[0] != n_dyn
    if lo < n_dyn:
        for i in range(lo, hi):
            if copy and s >= 1:
                K[s, i] = fbuf[i]
            if s + 1 < N_STAGES:
                acc = 0.0
                for j in range(s + 1):
                    acc += _A[s + 1, j] * K[j, i]
                ystage[i] = y[i] + hh * acc
            else:
                acc = 0.0
                for j in range(N_STAGES):
                    acc += _B[j] * K[j, i]
                ynew[i] = y[i] + hh * acc
    else:
        if s == 0:
            for i in range(lo, hi):
                v = 0.0
                v += _B[0] * kacc0[i - n_dyn]
                ynew[i] = v
        else:
            cb = _B[s]
            for i in range(lo, hi):
                ynew[i] += cb * fbuf[i]
        if s == N_STAGES - 1:
            for i in range(lo, hi):
                ynew[i] = y[i] + hh * ynew[i]


# The dynamical blocks (s + 1 stage vectors read per component) cost several accumulator blocks (one
# vector): they go first, so that the cheap ones fill the end. (With numba's static schedule one
# loop over both kinds gave one thread all the dynamical work: 1.4x instead of 1.8x at N = 1e5.)
@numba.njit(cache=True)
def _block_range(b, nd, n_dyn, n):
    """[lo, hi) of block b of the dynamical components (b < nd) then of the accumulators."""
    if b < nd:
        return b * _BLOCK, min(n_dyn, (b + 1) * _BLOCK)
    return n_dyn + (b - nd) * _BLOCK, min(n, n_dyn + (b - nd + 1) * _BLOCK)


@numba.njit(cache=True, parallel=True)
def _after_stage_threaded(s, hh, y, K, kacc0, ystage, ynew, fbuf, n_dyn, n):
    nd = _nb(n_dyn)
    nb = nd + _nb(n - n_dyn)
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(lanes(nb)):
        while True:
            b = fetch_add(ctr, 0)
            if b >= nb:
                break
            lo, hi = _block_range(b, nd, n_dyn, n)
            _after_stage_block(s, hh, y, K, kacc0, ystage, ynew, fbuf, n_dyn, lo, hi)


@numba.njit(cache=True)
def _after_stage(s, hh, y, K, kacc0, ystage, ynew, fbuf, n_dyn, n, threaded):
    if threaded:
        _after_stage_threaded(s, hh, y, K, kacc0, ystage, ynew, fbuf, n_dyn, n)
    else:
        _after_stage_block(s, hh, y, K, kacc0, ystage, ynew, fbuf, n_dyn, 0, n_dyn)
        if n > n_dyn:
            _after_stage_block(s, hh, y, K, kacc0, ystage, ynew, fbuf, n_dyn, n_dyn, n)


@numba.njit(cache=True)
def _err_block(y, ynew, K, fbuf, rtol, atol, n_err, lo, hi):
    """K[12] <- fbuf over [lo, hi) (with unstored accumulators), then the 5th- and 3rd-order error
    sums over [lo, min(hi, n_err))."""
    if fbuf.shape[0] != K.shape[1]:
        for i in range(lo, hi):
            K[N_STAGES, i] = fbuf[i]
    err5 = 0.0
    err3 = 0.0
    for i in range(lo, min(hi, n_err)):
        sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
        e5 = 0.0
        e3 = 0.0
        for j in range(N_STAGES + 1):
            e5 += _E5[j] * K[j, i]
            e3 += _E3[j] * K[j, i]
        err5 += (e5 / sc) ** 2
        err3 += (e3 / sc) ** 2
    return err5, err3


@numba.njit(cache=True)
def _err_serial(y, ynew, K, fbuf, rtol, atol, n_err, n):
    err5 = 0.0
    err3 = 0.0
    for b in range(_nb(n)):
        e5, e3 = _err_block(y, ynew, K, fbuf, rtol, atol, n_err, b * _BLOCK, min(n, (b + 1) * _BLOCK))
        err5 += e5
        err3 += e3
    return err5, err3


@numba.njit(cache=True, parallel=True)
def _err_threaded(y, ynew, K, fbuf, rtol, atol, n_err, n):
    nb = _nb(n)
    part = np.empty((nb, 2))
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(lanes(nb)):
        while True:
            b = fetch_add(ctr, 0)
            if b >= nb:
                break
            e5, e3 = _err_block(y, ynew, K, fbuf, rtol, atol, n_err, b * _BLOCK, min(n, (b + 1) * _BLOCK))
            part[b, 0] = e5
            part[b, 1] = e3
    err5 = 0.0
    err3 = 0.0
    for b in range(nb):      # block sums in block order, as in _err_serial
        err5 += part[b, 0]
        err3 += part[b, 1]
    return err5, err3


@numba.njit(cache=True)
def _dense_block(y, ynew, K, hh, F, lo, hi):
    for i in range(lo, hi):
        dy = ynew[i] - y[i]
        F[0, i] = dy
        F[1, i] = hh * K[0, i] - dy
        F[2, i] = 2.0 * dy - hh * (K[N_STAGES, i] + K[0, i])
        for r in range(4):
            acc = 0.0
            for j in range(N_STAGES_EXTENDED):
                acc += _D[r, j] * K[j, i]
            F[3 + r, i] = hh * acc


@numba.njit(cache=True, parallel=True)
def _dense_threaded(y, ynew, K, hh, F, n):
    nb = _nb(n)
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(lanes(nb)):
        while True:
            b = fetch_add(ctr, 0)
            if b >= nb:
                break
            _dense_block(y, ynew, K, hh, F, b * _BLOCK, min(n, (b + 1) * _BLOCK))


@numba.njit(cache=True)
def _keep_fsal_block(fbuf, kacc0, n_dyn, lo, hi):
    for i in range(lo, hi):
        kacc0[i - n_dyn] = fbuf[i]


@numba.njit(cache=True)
def _accept_block(y, ynew, K, fbuf, kacc0, n_dyn, fsal_acc, lo, hi):
    """y <- ynew; the FSAL stage becomes stage 0 (K[0] <- K[12]; kacc0 <- fbuf if fsal_acc)."""
    for i in range(lo, hi):
        y[i] = ynew[i]
    if lo < n_dyn:
        for i in range(lo, hi):
            K[0, i] = K[N_STAGES, i]
    elif fsal_acc:
        _keep_fsal_block(fbuf, kacc0, n_dyn, lo, hi)


@numba.njit(cache=True, parallel=True)
def _accept_threaded(y, ynew, K, fbuf, kacc0, n_dyn, fsal_acc, n):
    nd = _nb(n_dyn)
    nb = nd + _nb(n - n_dyn)
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(lanes(nb)):
        while True:
            b = fetch_add(ctr, 0)
            if b >= nb:
                break
            lo, hi = _block_range(b, nd, n_dyn, n)
            _accept_block(y, ynew, K, fbuf, kacc0, n_dyn, fsal_acc, lo, hi)


@numba.njit(cache=True, inline="always")
def dop853_initial_step(fun, args, t, y, f0, rtol, atol, n_err, y1, f1):
    """Hairer's starting step (scipy's ``select_initial_step``), from the first n_err components.

    f0 holds f(t, y) for the first n_err components; y1 (>= n_err) and f1 (len(y)) are work arrays.
    """
    d0 = 0.0
    d1 = 0.0
    for i in range(n_err):
        sc = atol + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = math.sqrt(d0 / n_err)
    d1 = math.sqrt(d1 / n_err)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    for i in range(n_err):
        y1[i] = y[i] + h0 * f0[i]
    fun(t + h0, y1, f1, args)
    d2 = 0.0
    for i in range(n_err):
        sc = atol + abs(y[i]) * rtol
        d2 += ((f1[i] - f0[i]) / sc) ** 2
    d2 = math.sqrt(d2 / n_err) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1)


@numba.njit(cache=True, inline="always")
def dop853_chunk(fun, args, t, y, state, t_stop, samples, i_sample, sample_out, n_out, rtol, atol, n_err,
                 max_steps, max_chunk, K, kacc0, ystage, ynew, fbuf, F, stats, threaded):
    """Advance y (in place) from t towards t_stop with DOP853; see the module docstring.

    y : float64[n] -- the state: the first n_err components (the dynamics) enter the error norm; the
        rest are accumulators, whose derivatives must not depend on the accumulators. The stages of
        the first n_dyn = K.shape[1] >= n_err, n_out components are stored (dense output needs them);
        those of the components beyond n_dyn are never stored.
    state : float64[2] -- [h, facold] carried between calls (h <= 0: choose the initial step).
    K : float64[16, n_dyn] -- stages of the stored components; K[0] must hold f(t, y)[:n_dyn] on
        entry (FSAL) and holds it on exit.
    kacc0 : float64[n - n_dyn] -- f(t, y)[n_dyn:] (the accumulators' FSAL stage), in and out.
    ystage : float64[n_dyn]; ynew, fbuf : float64[n]; F : float64[7, n_out] -- work arrays.
    samples, sample_out : increasing sample times and their states (first n_out <= n_dyn
        components), filled from index i_sample for the samples in (t, t_stop].
    stats : int64[3] -- nsteps, nrejected, nfev, incremented.
    threaded : run the element-wise loops on numba's threads (bitwise the same steps).
    Returns (status, t, i_sample, steps taken in this call).

    Memory: 16 + 7 + 1 vectors of n_dyn plus 4 of n (y, ynew, fbuf, kacc0 ~ n - n_dyn), instead of
    16 + 7 + 3 of n with every stage of the accumulators stored.
    """
    n = y.shape[0]
    n_dyn = K.shape[1]
    acc_state = n > n_dyn
    h = state[0]
    facold = state[1]
    if h <= 0.0:
        h = dop853_initial_step(fun, args, t, y, K[0], rtol, atol, n_err, ystage, fbuf)
        stats[2] += 1
    steps = 0
    rejected_last = False
    n_samples = samples.shape[0]
    while True:
        if t >= t_stop:
            state[0] = h
            state[1] = facold
            return 0, t, i_sample, steps
        if steps >= max_chunk:
            state[0] = h
            state[1] = facold
            return 1, t, i_sample, steps
        if stats[0] + stats[1] >= max_steps:
            state[0] = h
            state[1] = facold
            return -1, t, i_sample, steps
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h < min_step:
            state[0] = h
            state[1] = facold
            return -2, t, i_sample, steps
        last = False
        hh = h
        if t + hh >= t_stop:
            hh = t_stop - t
            last = True
        # stages 2..12 (the argument of stage s+1 is formed right after stage s)
        _after_stage(0, hh, y, K, kacc0, ystage, ynew, fbuf, n_dyn, n, threaded)
        for s in range(1, N_STAGES):
            # f(stage s) into K[s], or into fbuf with accumulators (K[s] <- fbuf in _after_stage)
            # (written out here, not in a helper: numba's cache of functions taking a dispatcher
            # argument is fragile, numba issue #2956, so no more of them than needed)
            if acc_state:
                fun(t + _C[s] * hh, ystage, fbuf, args)
            else:
                fun(t + _C[s] * hh, ystage, K[s], args)
            _after_stage(s, hh, y, K, kacc0, ystage, ynew, fbuf, n_dyn, n, threaded)
        t_new = t_stop if last else t + hh
        if acc_state:
            fun(t_new, ynew, fbuf, args)
        else:
            fun(t_new, ynew, K[N_STAGES], args)
        stats[2] += N_STAGES
        # error estimate over the dynamical states
        if threaded:
            err5, err3 = _err_threaded(y, ynew, K, fbuf, rtol, atol, n_err, n_dyn)
        else:
            err5, err3 = _err_serial(y, ynew, K, fbuf, rtol, atol, n_err, n_dyn)
        if not (math.isfinite(err5) and math.isfinite(err3)):
            for i in range(n):
                if not math.isfinite(ynew[i]):
                    state[0] = h
                    state[1] = facold
                    return -3, t, i_sample, steps
            err = 1e10
        else:
            deno = err5 + 0.01 * err3
            if deno <= 0.0:
                deno = 1.0
            err = abs(hh) * err5 * math.sqrt(1.0 / (n_err * deno))
        fac11 = err ** _EXPO1 if err > 0.0 else 0.0
        if err <= 1.0:
            # accepted: Hairer's PI controller
            fac = fac11 / facold ** _BETA
            fac = max(1.0 / _FAC2, min(1.0 / _FAC1, fac / _SAFE))
            h_next = hh / fac
            facold = max(err, 1e-4)
            if rejected_last:
                h_next = min(h_next, hh)
            rejected_last = False
            fsal_acc = True
            # samples inside (t, t_new]: 7th-order dense output
            if i_sample < n_samples and samples[i_sample] <= t_new:
                if samples[i_sample] < t_new:
                    # the accumulators' FSAL stage, before fbuf is reused by the dense-output stages
                    _keep_fsal_block(fbuf, kacc0, n_dyn, n_dyn, n)
                    fsal_acc = False
                    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
                        _stage(y, K, s, hh, ystage, n_dyn, threaded)
                        if acc_state:
                            fun(t + _C[s] * hh, ystage, fbuf, args)
                            K[s, :] = fbuf[:n_dyn]
                        else:
                            fun(t + _C[s] * hh, ystage, K[s], args)
                    stats[2] += N_STAGES_EXTENDED - N_STAGES - 1
                    if threaded:
                        _dense_threaded(y, ynew, K, hh, F, n_out)
                    else:
                        _dense_block(y, ynew, K, hh, F, 0, n_out)
                while i_sample < n_samples and samples[i_sample] <= t_new:
                    ts = samples[i_sample]
                    if ts == t_new:
                        for i in range(n_out):
                            sample_out[i_sample, i] = ynew[i]
                    else:
                        x = (ts - t) / hh
                        for i in range(n_out):
                            v = 0.0
                            for q in range(6, -1, -1):
                                v += F[q, i]
                                v *= x if (6 - q) % 2 == 0 else (1.0 - x)
                            sample_out[i_sample, i] = y[i] + v
                    i_sample += 1
            if threaded:
                _accept_threaded(y, ynew, K, fbuf, kacc0, n_dyn, fsal_acc, n)
            else:
                _accept_block(y, ynew, K, fbuf, kacc0, n_dyn, fsal_acc, 0, n_dyn)
                _accept_block(y, ynew, K, fbuf, kacc0, n_dyn, fsal_acc, n_dyn, n)
            t = t_new
            # a step clipped to land on t_stop says little about the natural step: keep the larger
            h = max(h_next, h) if last else h_next
            stats[0] += 1
            steps += 1
        else:
            h = hh / min(1.0 / _FAC1, fac11 / _SAFE)
            rejected_last = True
            stats[1] += 1
            steps += 1


@numba.njit(cache=True, inline="always")
def rk4_chunk(fun, args, t, y, dt, t_stop, samples, i_sample, sample_out, n_out, max_chunk, k1, k2, k3, k4,
              ystage, stats):
    """Classical RK4 with step dt from t towards t_stop; steps are shortened to land on sample times
    and on t_stop. Returns (status, t, i_sample, steps)."""
    n = y.shape[0]
    steps = 0
    n_samples = samples.shape[0]
    while True:
        if t >= t_stop:
            return 0, t, i_sample, steps
        if steps >= max_chunk:
            return 1, t, i_sample, steps
        t_next = t + dt
        if t_next > t_stop:
            t_next = t_stop
        if i_sample < n_samples and samples[i_sample] < t_next:
            t_next = samples[i_sample]
        h = t_next - t
        fun(t, y, k1, args)
        for i in range(n):
            ystage[i] = y[i] + 0.5 * h * k1[i]
        fun(t + 0.5 * h, ystage, k2, args)
        for i in range(n):
            ystage[i] = y[i] + 0.5 * h * k2[i]
        fun(t + 0.5 * h, ystage, k3, args)
        for i in range(n):
            ystage[i] = y[i] + h * k3[i]
        fun(t_next, ystage, k4, args)
        for i in range(n):
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        t = t_next
        stats[0] += 1
        stats[2] += 4
        steps += 1
        for i in range(n):
            if not math.isfinite(y[i]):
                return -3, t, i_sample, steps
        while i_sample < n_samples and samples[i_sample] <= t:
            for i in range(n_out):
                sample_out[i_sample, i] = y[i]
            i_sample += 1
