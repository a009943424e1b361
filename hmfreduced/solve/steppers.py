"""Compiled integration loops: DOP853 with dense output and the classical fixed-step RK4.

Both loops are numba functions that take the model's compiled right-hand side ``fun(t, y, ydot, args)`` and one
work structure (:class:`Dop853Work`, :class:`Rk4Work`: the work arrays, the step-size state, the statistics and the
settings), so a whole chunk of steps runs without returning to Python (the cost of a step is the cost of its
stages). They return to the caller at every output time and after at most ``work.max_chunk`` steps, so that a Python
driver can report progress and honour Ctrl-C promptly. They are inlined into per-model loops
(:mod:`hmfreduced.solve._compiled`, generated), whose argument types are plain, so numba caches them on disk.

DOP853 is the explicit Dormand-Prince 8(5,3) pair of Hairer, Norsett & Wanner (Solving ODEs I, Sect. II.10), with
scipy's coefficient tables, its error norm (the 5th- and 3rd-order estimates combined as in Hairer's ``DOP853``),
Hairer's PI step-size controller with beta = 0.04 (Hairer's recommendation; without it 30-40 % of the steps of a
regime-1b run are rejected at rtol 1e-6..1e-8, bench/README.md) and the 7th-order dense output, used for
trajectory samples inside a step (three extra stages per step that holds samples).

Only the dynamical states (the first ``n_dyn`` components) have stored stages, and only the first ``work.n_err``
enter the error norm. The extra states that follow them (the averaging window's accumulators, :mod:`hmfreduced.averaging`;
the ledger's works) are quadratures: blocks k of integrals of g_k(t) Q(t, y_dyn), Q what the kernel writes after the
dynamics (:attr:`hmfreduced.model.contract.Model.quadrature`: for a window Q = [P^Omega, P^Gamma, P^F, theta', 1],
4N + 1 values, and g_k the two tapers). They are integrated with the step's own stages, so they are as accurate as
the trajectory they integrate, but they must not dilute oscillator 1's error in the norm (as CVODES excludes
quadratures with errconQ off). A stage whose solution weight b_j is zero (stages 1-4 of DOP853, and the dense output's
13-15) is evaluated without Q (a kernel given a ydot of length n_dyn computes the dynamics alone); the others keep
their Q in the same row as their dynamical stage (``Kw``, :mod:`hmfreduced.solve._tableau`), and an accepted step adds
hh sum_j b_j g_k(t_j) Q_j to the extra states once. So the window costs the transient's stages plus one write of Q
per weighted stage and one pass over the extra states per step, instead of the 2 (4N + 1) tapered derivatives per
stage and their running sums (bench/README.md, "Roofline").

The function at the step's end (first same as last) is evaluated after the step is accepted, as in Hairer's code:
DOP853's error estimate does not use it, so a rejected step costs 11 evaluations, not 12.

With ``work.threaded`` the element-wise loops of a step run on numba's threads (:mod:`hmfreduced.solve._threaded`);
the error norm's sum is cut into fixed blocks in both paths and the block sums are added in block order, so threaded
and serial steps are bitwise identical. Helpers that call ``fun`` are inlined (numba's cache of functions taking a
dispatcher argument is fragile, numba issue #2956).

Status codes: 0 reached ``t_stop``; 1 chunk done, call again; -1 more than ``limit`` steps in all; -2 step size
underflow; -3 non-finite state or derivative.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from ..model.kernels import quadrature_weights
from . import _threaded
from ._blocks import (
    FSAL_ROW,
    N_NARROW,
    N_STAGES,
    N_STAGES_EXTENDED,
    N_WIDE,
    NARROW,
    QUAD_STAGES,
    WIDE,
    C,
    accept_block,
    dense_body,
    nb,
    quadrature_step_weights,
    solution_block,
    stage_block,
)

__all__ = ["Dop853Work", "Rk4Work", "dop853_work", "with_dense_output", "rk4_work", "dop853_chunk",
           "dop853_initial_step", "rk4_chunk", "N_STAGES_EXTENDED", "STATUS_TEXT"]

# Hairer's DOP853 defaults: safety 0.9, step ratio in [1/3, 6]; PI-controller exponent beta = 0.04.
_SAFE = 0.9
_FAC1 = 1.0 / 3.0
_FAC2 = 6.0
_BETA = 0.04
_EXPO1 = 1.0 / 8.0 - _BETA * 0.2
_GOING = 2      # internal: no status yet, take a step

STATUS_TEXT = {0: "reached the output time", 1: "chunk done", -1: "too many steps",
               -2: "step size underflow", -3: "non-finite state or derivative"}


class Dop853Work(NamedTuple):
    """Everything a DOP853 loop keeps between calls, besides the state y (shape (n,)).

    Kw (N_WIDE, n_dyn + n_q) the stages of nonzero solution weight and the FSAL stage (row 0 = f(t, y) on entry and
    exit), each with its quadrature integrands Q after the n_dyn dynamical derivatives; Kd (N_NARROW, n_dyn) the
    other stages; g (m, N_WIDE) the quadrature's weights at each Kw row's time, wq (m, len(QUAD_STAGES)) a step's
    weights, spec their parameters (:func:`hmfreduced.model.kernels.quadrature_weights`); ystage, ynew (n_dyn,),
    F (7, n_out or 0: allocated when samples are asked for), part (blocks, 2) work arrays; h = [step size (<= 0:
    choose one), facold]; stats int64 [nsteps, nrejected, nfev]; rtol, atol; n_err components in the error norm;
    n_out components sampled; max_chunk steps per call; threaded loops.
    """

    Kw: np.ndarray
    Kd: np.ndarray
    g: np.ndarray
    wq: np.ndarray
    spec: np.ndarray
    ystage: np.ndarray
    ynew: np.ndarray
    F: np.ndarray
    part: np.ndarray
    h: np.ndarray
    stats: np.ndarray
    rtol: float
    atol: float
    n_err: int
    n_out: int
    max_chunk: int
    threaded: bool


class Rk4Work(NamedTuple):
    """Everything an RK4 loop keeps besides the state: stage arrays k1..k4 and ystage (n,), stats int64
    [nsteps, nrejected, nfev], the step dt, n_out components sampled, max_chunk steps per call."""

    k1: np.ndarray
    k2: np.ndarray
    k3: np.ndarray
    k4: np.ndarray
    ystage: np.ndarray
    stats: np.ndarray
    dt: float
    n_out: int
    max_chunk: int


def dop853_work(n_dyn: int, n_q: int, m: int, spec: np.ndarray, n_out: int, *, rtol: float, atol: float, n_err: int,
                max_chunk: int, threaded: bool, h0: float = 0.0) -> Dop853Work:
    """A :class:`Dop853Work` for n_dyn stored components and m quadrature blocks of n_q (weights of ``spec``),
    n_out sampled (the dense output's F is allocated by :func:`with_dense_output`).

    Parameters
    ----------
    n_dyn : int
        Number of components integrated by the stages (the dynamical ones, and any sampled densely).
    n_q : int
        Length of a quadrature block (the integrands Q the kernel writes after the n_dyn derivatives; 0: none).
    m : int
        Number of quadrature blocks (0, 1 or 2).
    spec : ndarray
        The weights' parameters (:func:`hmfreduced.model.kernels.quadrature_weights`).
    n_out : int
        Number of leading components sampled.
    rtol, atol : float
        The tolerances.
    n_err : int
        Number of leading components in the error norm.
    max_chunk : int
        Steps per call of :func:`dop853_chunk` at most.
    threaded : bool
        Whether the element-wise pieces run on numba's threads.
    h0 : float
        The first step size (<= 0: chosen by :func:`dop853_initial_step`).

    Returns
    -------
    Dop853Work
        Zeroed stage arrays, stats [0, 0, 0], h = [h0, 1e-4], F of shape (7, 0).
    """
    return Dop853Work(Kw=np.zeros((N_WIDE, n_dyn + n_q)), Kd=np.zeros((N_NARROW, n_dyn)), g=np.zeros((m, N_WIDE)),
                      wq=np.zeros((m, QUAD_STAGES.shape[0])), spec=np.ascontiguousarray(spec, dtype=float),
                      ystage=np.empty(n_dyn), ynew=np.empty(n_dyn), F=np.empty((7, 0)), part=np.empty((nb(n_dyn), 2)),
                      h=np.array([float(h0), 1e-4]), stats=np.zeros(3, np.int64), rtol=float(rtol), atol=float(atol),
                      n_err=int(n_err), n_out=int(n_out), max_chunk=int(max_chunk), threaded=bool(threaded))


def with_dense_output(w: Dop853Work) -> Dop853Work:
    """``w`` with the dense output's coefficient array allocated (7 x n_out), for a chunk that holds samples.

    Parameters
    ----------
    w : Dop853Work
        The work arrays.

    Returns
    -------
    Dop853Work
        ``w`` itself if its F has n_out columns already, else a copy with a new F (the other arrays shared).
    """
    return w if w.F.shape[1] == w.n_out else w._replace(F=np.empty((7, w.n_out)))


def rk4_work(n: int, n_out: int, *, dt: float, max_chunk: int) -> Rk4Work:
    """An :class:`Rk4Work` for states of n components, n_out sampled.

    Parameters
    ----------
    n : int
        Number of components of the state.
    n_out : int
        Number of leading components sampled.
    dt : float
        The step size.
    max_chunk : int
        Steps per call of :func:`rk4_chunk` at most.

    Returns
    -------
    Rk4Work
        Uninitialised stage arrays, stats [0, 0, 0].
    """
    return Rk4Work(*(np.empty(n) for _ in range(5)), stats=np.zeros(3, np.int64), dt=float(dt), n_out=int(n_out),
                   max_chunk=int(max_chunk))


# ----------------------------------------------------------------- the element-wise pieces, serial or threaded
@numba.njit(cache=True)
def _stage_argument(s, hh, y, w):
    """ystage of stage s (generated tableau, :mod:`hmfreduced.solve._tableau`)."""
    n_dyn = w.Kd.shape[1]
    if w.threaded:
        _threaded.stage_blocks(nb(n_dyn), (s, hh, y, w.Kw, w.Kd, w.ystage, n_dyn))
    else:
        for b in range(nb(n_dyn)):
            stage_block(b, s, hh, y, w.Kw, w.Kd, w.ystage, n_dyn)


@numba.njit(cache=True)
def _solution_sums(hh, y, w):
    """ynew and (err5, err3) over the error-norm components, in fixed blocks added in block order."""
    n_dyn = w.Kd.shape[1]
    if w.threaded:
        _threaded.solution_blocks(w.part.shape[0], (hh, y, w.Kw, w.Kd, w.ynew, w.rtol, w.atol, w.n_err, n_dyn, w.part))
    else:
        for b in range(w.part.shape[0]):
            solution_block(b, hh, y, w.Kw, w.Kd, w.ynew, w.rtol, w.atol, w.n_err, n_dyn, w.part)
    err5 = 0.0
    err3 = 0.0
    for b in range(w.part.shape[0]):
        err5 += w.part[b, 0]
        err3 += w.part[b, 1]
    return err5, err3


@numba.njit(cache=True)
def _accept(y, w, hh):
    """y <- ynew, the extra states' quadrature over the step, the FSAL stage (and its weights) become stage 0."""
    n_dyn = w.Kd.shape[1]
    quadrature_step_weights(hh, w.g, w.wq)
    nd = nb(n_dyn)
    n_all = nd + nb(w.Kw.shape[1] - n_dyn)
    if w.threaded:
        _threaded.accept_blocks(n_all, (y, w.ynew, w.Kw, w.wq, n_dyn, nd))
    else:
        for b in range(n_all):
            accept_block(b, y, w.ynew, w.Kw, w.wq, n_dyn, nd)
    for k in range(w.g.shape[0]):
        w.g[k, 0] = w.g[k, FSAL_ROW]


@numba.njit(cache=True, inline="always")
def _evaluate(fun, args, w, s, t, ys):
    """f at stage s (time t, argument ys) into its row: a Kw row (with Q, and the weights at t) or a Kd row."""
    r = WIDE[s]
    if r >= 0:
        fun(t, ys, w.Kw[r], args)
        if w.g.shape[0] > 0:
            quadrature_weights(t, w.spec, w.g, r)
    else:
        fun(t, ys, w.Kd[NARROW[s]], args)


@numba.njit(cache=True)
def _interpolate(y, w, t, hh, t_new, samples, i_sample, out):
    """Samples in (t, t_new] from the dense output F (or ynew at t_new); returns the next sample index."""
    while i_sample < samples.shape[0] and samples[i_sample] <= t_new:
        ts = samples[i_sample]
        if ts == t_new:
            for i in range(w.n_out):
                out[i_sample, i] = w.ynew[i]
        else:
            x = (ts - t) / hh
            for i in range(w.n_out):
                v = 0.0
                for q in range(6, -1, -1):
                    v += w.F[q, i]
                    v *= x if (6 - q) % 2 == 0 else (1.0 - x)
                out[i_sample, i] = y[i] + v
        i_sample += 1
    return i_sample


# ----------------------------------------------------------------- DOP853
@numba.njit(cache=True, inline="always")
def dop853_initial_step(fun, args, t, y, f0, rtol, atol, n_err, y1, f1):
    """Hairer's starting step (scipy's ``select_initial_step``), from the first n_err components.

    f0 holds f(t, y) for the first n_err components; y1 and f1 (>= n_err) are work arrays.

    Parameters
    ----------
    fun : callable
        The compiled kernel ``fun(t, y, ydot, args)``.
    args : tuple
        Its argument tuple.
    t : float
        The time.
    y : ndarray
        The state.
    f0 : ndarray
        f(t, y).
    rtol, atol : float
        The tolerances.
    n_err : int
        Number of leading components in the norm.
    y1, f1 : ndarray
        Work arrays (length >= n_err): y1 receives y + h0 f0 in its first n_err entries and is passed to fun,
        f1 receives fun's output there.

    Returns
    -------
    float
        The starting step size (one extra evaluation of fun).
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
def _stages(fun, args, w, y, t, hh):
    """Stages 1..11 of a step of length hh."""
    for s in range(1, N_STAGES):
        _stage_argument(s, hh, y, w)
        _evaluate(fun, args, w, s, t + C[s] * hh, w.ystage)
    w.stats[2] += N_STAGES - 1


@numba.njit(cache=True, inline="always")
def _error(y, w, hh):
    """ynew, and the step's scaled error (Hairer's combination of the 5th- and 3rd-order estimates); -1 if ynew is
    not finite."""
    err5, err3 = _solution_sums(hh, y, w)
    if not (math.isfinite(err5) and math.isfinite(err3)):
        for i in range(w.ynew.shape[0]):
            if not math.isfinite(w.ynew[i]):
                return -1.0
        return 1e10
    deno = err5 + 0.01 * err3
    if deno <= 0.0:
        deno = 1.0
    return abs(hh) * err5 * math.sqrt(1.0 / (w.n_err * deno))


@numba.njit(cache=True, inline="always")
def _dense_output(fun, args, w, y, t, hh, t_new, samples, i_sample, out):
    """Samples inside (t, t_new] of an accepted step: three extra stages, the 7th-order interpolant; returns the next
    sample index."""
    if i_sample >= samples.shape[0] or samples[i_sample] > t_new:
        return i_sample
    if samples[i_sample] < t_new:
        for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
            _stage_argument(s, hh, y, w)
            _evaluate(fun, args, w, s, t + C[s] * hh, w.ystage)
        w.stats[2] += N_STAGES_EXTENDED - N_STAGES - 1
        dargs = (hh, y, w.ynew, w.Kw, w.Kd, w.F, w.n_out)
        if w.threaded:
            _threaded.dense_blocks(nb(w.n_out), dargs)
        else:
            for b in range(nb(w.n_out)):
                dense_body(b, dargs)
    return _interpolate(y, w, t, hh, t_new, samples, i_sample, out)


@numba.njit(cache=True)
def _chunk_status(t, t_stop, steps, w, limit, h):
    """Why the loop stops before the next step (a status code), or _GOING."""
    if t >= t_stop:
        return 0
    if steps >= w.max_chunk:
        return 1
    if w.stats[0] + w.stats[1] >= limit:
        return -1
    if h < 10.0 * abs(np.nextafter(t, np.inf) - t):
        return -2
    return _GOING


@numba.njit(cache=True, inline="always")
def dop853_chunk(fun, args, w, y, t, t_stop, limit, samples, i_sample, out):
    """Advance y (in place) from t towards t_stop with DOP853 (module docstring).

    Parameters
    ----------
    fun : callable
        The compiled kernel ``fun(t, y, ydot, args)``.
    args : tuple
        Its argument tuple.
    w : Dop853Work
        The work arrays (step size, stages and stats carried between calls).
    y : ndarray, float64, shape (n,)
        The state at t, advanced in place.
    t : float
        The time.
    t_stop : float
        Where to stop.
    limit : int
        The total of accepted and rejected steps (w.stats) at which to stop with status -1.
    samples : ndarray
        Sample times, increasing.
    i_sample : int
        The first sample not yet filled.
    out : ndarray, shape (len(samples), n_out)
        Receives the states (first w.n_out components) at the samples in (t, t_stop].

    Returns
    -------
    status : int
        0 reached t_stop, 1 w.max_chunk steps done, -1 too many steps, -2 step size underflow, -3 non-finite
        state (:data:`STATUS_TEXT`).
    t : float
        The time reached.
    i_sample : int
        The next sample to fill.
    """
    h = w.h[0]
    facold = w.h[1]
    if h <= 0.0:
        h = dop853_initial_step(fun, args, t, y, w.Kw[0], w.rtol, w.atol, w.n_err, w.ystage, w.Kd[0])
        w.stats[2] += 1
    steps = 0
    rejected_last = False
    while True:
        status = _chunk_status(t, t_stop, steps, w, limit, h)
        if status == _GOING:
            last = t + h >= t_stop
            hh = t_stop - t if last else h
            t_new = t_stop if last else t + hh
            _stages(fun, args, w, y, t, hh)
            err = _error(y, w, hh)
            if err < 0.0:
                status = -3
        if status != _GOING:
            w.h[0] = h
            w.h[1] = facold
            return status, t, i_sample
        fac11 = err ** _EXPO1 if err > 0.0 else 0.0
        steps += 1
        if err <= 1.0:
            # accepted: Hairer's PI controller
            fac = max(1.0 / _FAC2, min(1.0 / _FAC1, fac11 / facold ** _BETA / _SAFE))
            h_next = hh / fac
            facold = max(err, 1e-4)
            if rejected_last:
                h_next = min(h_next, hh)
            rejected_last = False
            _evaluate(fun, args, w, N_STAGES, t_new, w.ynew)
            w.stats[2] += 1
            i_sample = _dense_output(fun, args, w, y, t, hh, t_new, samples, i_sample, out)
            _accept(y, w, hh)
            t = t_new
            # a step clipped to land on t_stop says little about the natural step: keep the larger
            h = max(h_next, h) if last else h_next
            w.stats[0] += 1
        else:
            h = hh / min(1.0 / _FAC1, fac11 / _SAFE)
            rejected_last = True
            w.stats[1] += 1


# ----------------------------------------------------------------- RK4
@numba.njit(cache=True, inline="always")
def rk4_chunk(fun, args, w, y, t, t_stop, limit, samples, i_sample, out):
    """Classical RK4 with step w.dt from t towards t_stop; steps are shortened to land on sample times and on t_stop.

    Same call as :func:`dop853_chunk` (``limit`` is unused: a fixed-step method has no step limit). Returns
    (status, t, i_sample).

    Parameters
    ----------
    fun : callable
        The compiled kernel ``fun(t, y, ydot, args)``.
    args : tuple
        Its argument tuple.
    w : Rk4Work
        The work arrays.
    y : ndarray, float64, shape (n,)
        The state at t, advanced in place (left at the last finite state on status -3).
    t : float
        The time.
    t_stop : float
        Where to stop.
    limit : int
        Unused.
    samples : ndarray
        Sample times, increasing.
    i_sample : int
        The first sample not yet filled.
    out : ndarray, shape (len(samples), n_out)
        Receives the states (first w.n_out components) at the samples in (t, t_stop].

    Returns
    -------
    status : int
        0 reached t_stop, 1 w.max_chunk steps done, -3 non-finite state (:data:`STATUS_TEXT`).
    t : float
        The time reached.
    i_sample : int
        The next sample to fill.
    """
    n = y.shape[0]
    steps = 0
    n_samples = samples.shape[0]
    k1, k2, k3, k4, ys = w.k1, w.k2, w.k3, w.k4, w.ystage
    while True:
        if t >= t_stop:
            return 0, t, i_sample
        if steps >= w.max_chunk:
            return 1, t, i_sample
        t_next = min(t + w.dt, t_stop)
        if i_sample < n_samples and samples[i_sample] < t_next:
            t_next = samples[i_sample]
        h = t_next - t
        fun(t, y, k1, args)
        for i in range(n):
            ys[i] = y[i] + 0.5 * h * k1[i]
        fun(t + 0.5 * h, ys, k2, args)
        for i in range(n):
            ys[i] = y[i] + 0.5 * h * k2[i]
        fun(t + 0.5 * h, ys, k3, args)
        for i in range(n):
            ys[i] = y[i] + h * k3[i]
        fun(t_next, ys, k4, args)
        for i in range(n):
            ys[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        w.stats[0] += 1
        w.stats[2] += 4
        for i in range(n):
            if not math.isfinite(ys[i]):
                return -3, t, i_sample          # y stays the last finite state, as DOP853 leaves it
        y[:] = ys
        t = t_next
        steps += 1
        while i_sample < n_samples and samples[i_sample] <= t:
            for i in range(w.n_out):
                out[i_sample, i] = y[i]
            i_sample += 1
