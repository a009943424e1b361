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

Only the first ``n_err`` components enter the error norm: the dynamical states. The accumulators
that follow them (tapered integrals of the power terms, :mod:`hmfreduced.averaging`) are
integrated with the same stages, so they are as accurate as the trajectory they integrate, but they
must not dilute oscillator 1's error in the norm (as CVODES excludes quadratures with errconQ off).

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


@numba.njit(cache=True)
def _rms(v, n):
    s = 0.0
    for i in range(n):
        s += v[i] * v[i]
    return math.sqrt(s / n)


@numba.njit(cache=True, inline="always")
def dop853_initial_step(fun, args, t, y, f0, rtol, atol, n_err, work):
    """Hairer's starting step (scipy's ``select_initial_step``), from the first n_err components."""
    n = y.shape[0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n_err):
        sc = atol + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = math.sqrt(d0 / n_err)
    d1 = math.sqrt(d1 / n_err)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    y1 = work[0]
    f1 = work[1]
    for i in range(n):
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
                 max_steps, max_chunk, K, ystage, ynew, F, stats):
    """Advance y (in place) from t towards t_stop with DOP853; see the module docstring.

    state : float64[2] -- [h, facold] carried between calls (h <= 0: choose the initial step).
    K : float64[16, n] -- K[0] must hold f(t, y) on entry (FSAL) and holds it on exit.
    samples, sample_out : increasing sample times and their states (first n_out components), filled
        from index i_sample for the samples in (t, t_stop].
    stats : int64[3] -- nsteps, nrejected, nfev, incremented.
    Returns (status, t, i_sample, steps taken in this call).
    """
    n = y.shape[0]
    h = state[0]
    facold = state[1]
    if h <= 0.0:
        h = dop853_initial_step(fun, args, t, y, K[0], rtol, atol, n_err, F)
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
        # stages 2..12
        for s in range(1, N_STAGES):
            for i in range(n):
                acc = 0.0
                for j in range(s):
                    acc += _A[s, j] * K[j, i]
                ystage[i] = y[i] + hh * acc
            fun(t + _C[s] * hh, ystage, K[s], args)
        for i in range(n):
            acc = 0.0
            for j in range(N_STAGES):
                acc += _B[j] * K[j, i]
            ynew[i] = y[i] + hh * acc
        t_new = t_stop if last else t + hh
        fun(t_new, ynew, K[N_STAGES], args)
        stats[2] += N_STAGES
        # error estimate over the dynamical states
        err5 = 0.0
        err3 = 0.0
        finite = True
        for i in range(n_err):
            sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
            e5 = 0.0
            e3 = 0.0
            for j in range(N_STAGES + 1):
                e5 += _E5[j] * K[j, i]
                e3 += _E3[j] * K[j, i]
            err5 += (e5 / sc) ** 2
            err3 += (e3 / sc) ** 2
        if not (math.isfinite(err5) and math.isfinite(err3)):
            finite = False
        if not finite:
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
            # samples inside (t, t_new]: 7th-order dense output
            if i_sample < n_samples and samples[i_sample] <= t_new:
                if samples[i_sample] < t_new:
                    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
                        for i in range(n):
                            acc = 0.0
                            for j in range(s):
                                acc += _A[s, j] * K[j, i]
                            ystage[i] = y[i] + hh * acc
                        fun(t + _C[s] * hh, ystage, K[s], args)
                    stats[2] += N_STAGES_EXTENDED - N_STAGES - 1
                    for i in range(n_out):
                        dy = ynew[i] - y[i]
                        F[0, i] = dy
                        F[1, i] = hh * K[0, i] - dy
                        F[2, i] = 2.0 * dy - hh * (K[N_STAGES, i] + K[0, i])
                        for r in range(4):
                            acc = 0.0
                            for j in range(N_STAGES_EXTENDED):
                                acc += _D[r, j] * K[j, i]
                            F[3 + r, i] = hh * acc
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
            for i in range(n):
                y[i] = ynew[i]
                K[0, i] = K[N_STAGES, i]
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
