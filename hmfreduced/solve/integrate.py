"""Time integration: the one segment runner every study uses, and the stationary-rate run built on it.

A run is a *plan* of segments (:class:`Segment`) from a start time t0: on each, the model's kernel computes what
the segment's :class:`~hmfreduced.model.contract.Phase` says (the dynamics, plus accumulators or a ledger), and a
change of phase starts a new solver (carrying the step size). :func:`run_segments` integrates a plan: progress (a
tqdm bar or one line per segment), Ctrl-C (KeyboardInterrupt within about a second, any checkpoint left
consistent), a checkpoint after every segment (a rerun with the same arguments resumes; a corrupt one is recomputed
with a warning), trajectory samples on the way, the states kept at the segments that ask, and an optional operation
on the state between segments (``between``: the re-orthonormalisation of tangent vectors), whose records are
checkpointed with the rest. It knows nothing of the methods beyond the adapter contract of
:mod:`hmfreduced.solve.methods`.

:func:`run_model` is the stationary run of the rates of Eq. (7) (rate):

1. transient, tau in [t0, t0 + transient]: the dynamics alone, cut into up to 10 segments for progress reports and
   checkpoints (and at the ends of a parameter ramp of the model's schedule, so that no step crosses them);
2. averaging window, tau in [t0 + transient, t0 + transient + window], one segment per sub-window: the dynamics
   plus the accumulators of :mod:`hmfreduced.averaging` (tapered integrals of the power terms P^Omega, P^Gamma, P^F
   and the velocity, d acc/dtau = g(tau) P(tau)), kept at the sub-window boundaries. Nothing dense is stored unless
   trajectory samples are asked for (``t_eval``).

The force F sin(tau - theta_1) is evaluated at absolute tau, so a run that continues another one (``initial=run``:
it starts at ``run.t_end`` from ``run``'s state) sees the force's phase continue.

**Run length from the state** (``RunOptions(error_target=e)``): after the minimum transient (``transient``, default
0), the run is a sequence of *blocks*, each a complete averaging window of two sub-windows of L forcing periods
(both tapers, so each block gives rates and error bars exactly as a fixed window does). With v_k the block averages
(the rates w_n^Omega, w_n^Gamma, w_n^F of every oscillator and the mean frequencies) and D_k = ``|v_k - v_(k-1)|``
per component, the state is **stationary** at block k >= 2 when every component satisfies D_k <= tol and either
D_k <= tol / 8 (the drift per block is an eighth of the target) or the drift decays geometrically (q = D_k / D_(k-1)
< 1) and the extrapolated rest of it, D_k q / (1 - q), is <= tol: an exponential relaxation at any rate is caught
(q is its decay per block), and a slow linear drift is not called stationary. tol is e x ``|w_1^X|`` for
oscillator 1's rates, e x RMS_n ``|w_n^X|`` for the Omega-set's (their individual rates cross zero) and
min(e ``|f|`` + 1e-9, 1e-6) for a frequency f (the classifier's stationarity threshold is 1e-5). The **window** is
then the last block, as long as the target needs: while its error bar exceeds tol (the sub-window taper's leakage
bound falls fast with L),
L doubles from 16 up to 64 periods. Its error bars are the block's, at least the extrapolated rest of the drift
(D_k q / (1 - q), or D_k when it did not decay). A run never integrates longer than the fixed run's default
transient + window (it stops before a block that would pass that); one that stops there without being stationary
reports its last block with those inflated error bars (``Run.settings['stationary']`` False). Each block is one
plan of :func:`run_segments`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import signal
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write, json_default, progress_bar
from .._version import __version__
from ..averaging import RATES, TERMS, accumulator_size, window_statistics
from ..model.contract import WINDOW_OFF, Model, Phase
from .methods import INTERRUPT, METHOD_TABLE, check_memory
from .options import MIN_PERIODS_PER_SUB, RunOptions, default_transient, default_window
from .result import Run, State

__all__ = ["Segment", "run_segments", "run_model", "start_state", "SegmentsResult", "StopSegments", "stationary_plan",
           "transient_segments", "check_run", "window_keep", "continued_step", "assemble_run"]

TWO_PI = 2.0 * math.pi
# A requested dense trajectory above this many bytes is refused (use fewer t_eval points).
_MAX_TRAJECTORY_BYTES = 2 * 1024**3
# A sample time this close (relative) below a segment end is the segment end (t_eval built with linspace may land
# 1 ulp short of a boundary computed another way).
_TIME_EPS = 8 * np.finfo(float).eps
# Transient segments: one per 20 forcing periods, at most 10 (progress reports and checkpoints between them).
_TRANSIENT_SEGMENT = 20 * TWO_PI
_MAX_TRANSIENT_SEGMENTS = 10
# Run length from the state (module docstring). Blocks start with sub-windows of 16 periods: the block's own taper
# (32 periods) then leaks ~5e-9 of the oscillating powers, far below any target >= 1e-6, while the sub-window
# bound on it is ~5e-3 of a small rate (averaging.py's table), which doubling L to 32/64 brings to 1e-5 / 1e-8.
ADAPTIVE_FIRST_PERIODS = 16
ADAPTIVE_MAX_PERIODS = 64
ADAPTIVE_SUBS = 2
# three blocks give two successive differences: the least that tells a decaying drift from a steady one
ADAPTIVE_MIN_BLOCKS = 3
# a drift per block below this fraction of the target counts as settled (a steady drift that small would need 8
# more blocks to reach the target, and the error bar still includes one block's drift)
ADAPTIVE_SLOW_DRIFT = 1.0 / 8.0
# frequencies: agreement to 1e-6 at most (a tenth of regimes.STATIONARY_FREQ_ERR), 1e-9 at least (the taper's
# leakage of a frequency's oscillation over a block)
ADAPTIVE_FREQ_ATOL = 1e-6
ADAPTIVE_FREQ_FLOOR = 1e-9


@dataclass(frozen=True)
class Segment:
    """One segment of a plan: integrate to ``t_end`` in ``phase``; keep the state there if ``keep``.

    ``label`` names the segment in progress lines and in the statistics ('transient', 'window', 'ramp', ...).
    """

    t_end: float
    phase: Phase = WINDOW_OFF
    keep: bool = False
    label: str = "run"


@dataclass
class SegmentsResult:
    """What :func:`run_segments` did: the end time and state, the kept states, the samples, the solver work.

    Attributes
    ----------
    seg_done : int
        Segments completed (all of them when returned).
    t, y : float, ndarray
        End time and the model's whole state there (extra states included).
    kept : list of ndarray
        ``keep(y)`` at the start (``keep_initial``) and at the end of every segment with ``keep``.
    samples : ndarray, shape (n_t, n_out)
        The first n_out components of the state at the sample times.
    n_samples : int
    times : ndarray, shape (n_t,)
        The sample times (checked and clipped to the run).
    stats : dict
        'nsteps', 'nrejected', 'nfev', 'wall_time' in all and per segment label; 'h_last' the last step size.
    records : list of ndarray
        The records returned by ``between`` (one per call that returned one), in segment order.
    stopped : bool
        True if ``between`` ended the run early (:class:`StopSegments`).
    """

    seg_done: int
    t: float
    y: np.ndarray
    kept: list
    samples: np.ndarray
    n_samples: int
    stats: dict
    times: np.ndarray = None
    records: list = field(default_factory=list)
    stopped: bool = False


class StopSegments(Exception):
    """Raised by a :func:`run_segments` ``between`` hook to end the run after the segment just finished: the result
    is returned with ``stopped`` set, its state that segment's end state (unchanged by the hook), no checkpoint
    written for it."""


# --------------------------------------------------------------------------- Ctrl-C
@contextlib.contextmanager
def _interrupt_guard():
    """Turn SIGINT into a flag the adapters check (CVODE would otherwise report it as a solver failure)."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    INTERRUPT.clear()
    signal.signal(signal.SIGINT, lambda signum, frame: INTERRUPT.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        if INTERRUPT.is_set():
            INTERRUPT.clear()
            raise KeyboardInterrupt


# --------------------------------------------------------------------------- checkpoints
def _plan_key(model: Model, settings: dict, t0: float, y0: np.ndarray, segments, t_eval: np.ndarray) -> str:
    blob = json.dumps({"model": model.name, "params": model.params.to_dict(), "settings": settings, "t0": t0,
                       "y0": hashlib.sha256(y0.tobytes()).hexdigest(),
                       "plan": [(s.t_end, s.phase.window, s.keep) for s in segments],
                       "t_eval": hashlib.sha256(t_eval.tobytes()).hexdigest(), "version": __version__},
                      sort_keys=True, default=json_default)
    return hashlib.sha256(blob.encode()).hexdigest()


def _stack(rows: list) -> np.ndarray:
    return np.array(rows, dtype=float).reshape(len(rows), -1) if rows else np.zeros((0, 0))


def _save_checkpoint(path: Path, key: str, pr: SegmentsResult) -> None:
    atomic_write(path, lambda fh: np.savez(
        fh, key=np.array(key), seg_done=np.array(pr.seg_done), t=np.array(pr.t), y=pr.y, kept=_stack(pr.kept),
        samples=pr.samples[:pr.n_samples], stats=np.array(json.dumps(pr.stats)), records=_stack(pr.records)))


def _load_checkpoint(path: Path, key: str, expect: Callable, n_t: int, n_out: int, name: str, say):
    """The progress stored at ``path`` if it is for these arguments and intact; None otherwise (warned).

    ``expect(seg_done) -> (t, state size, kept count, kept size)`` says what a checkpoint after that many segments
    holds.
    """
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            if str(z["key"]) != key:
                say(f"{name}: checkpoint {path} is for other arguments; starting afresh")
                return None
            seg, t = int(z["seg_done"]), float(z["t"])
            y, kept, samples = (np.array(z[k], dtype=float) for k in ("y", "kept", "samples"))
            records = np.array(z["records"], dtype=float) if "records" in z.files else np.zeros((0, 0))
            stats = json.loads(str(z["stats"]))
    except Exception as exc:  # truncated (BadZipFile), flipped bytes (bad CRC), missing members, bad JSON
        warnings.warn(f"checkpoint {path} is unreadable ({type(exc).__name__}: {exc}); recomputing from the start",
                      RuntimeWarning, stacklevel=4)
        return None
    ok = False
    want = expect(seg)
    if want is not None:
        t_want, n_y, n_kept, kept_size = want
        ok = (math.isclose(t, t_want) and y.shape == (n_y,) and kept.shape[0] == n_kept
              and (n_kept == 0 or kept.shape == (n_kept, kept_size)) and samples.ndim == 2 and samples.shape[1] == n_out
              and samples.shape[0] <= n_t and isinstance(stats, dict) and "nsteps" in stats
              and records.ndim == 2 and records.shape[0] <= seg)
    if not ok or not all(np.all(np.isfinite(a)) for a in (y, kept, samples, records)):
        warnings.warn(f"checkpoint {path} holds arrays of the wrong shape or non-finite values; recomputing from "
                      f"the start", RuntimeWarning, stacklevel=4)
        return None
    full = np.empty((n_t, n_out))
    full[:samples.shape[0]] = samples
    return SegmentsResult(seg, t, y, list(kept), full, samples.shape[0], stats, records=list(records))


# --------------------------------------------------------------------------- the runner
def _reporter(progress, total: float, name: str):
    """(line callback, bar or None): the package's progress bar for progress=True (:func:`hmfreduced._io.progress_bar`:
    a notebook widget, a terminal bar, nothing on a file or pipe); a callable gets lines."""
    if callable(progress):
        return progress, None
    if progress:
        bar = progress_bar(total, unit="tau", desc=name, leave=False,
                           bar_format="{desc}: {percentage:3.0f}%|{bar}| tau {n:.0f}/{total:.0f} [{elapsed}<{remaining}]")
        return (lambda line: None), bar
    return (lambda line: None), None


def _zero_stats(labels) -> dict:
    zero = {"nsteps": 0, "nrejected": 0, "nfev": 0, "wall_time": 0.0}
    return {**{lab: dict(zero) for lab in labels}, **zero}


def _check_samples(t_eval, t0: float, t_end: float, n_out: int) -> np.ndarray:
    t_eval = np.zeros(0) if t_eval is None else np.asarray(t_eval, dtype=float).ravel()
    if t_eval.size:
        if not np.all(np.isfinite(t_eval)) or np.any(np.diff(t_eval) <= 0):
            raise ValueError("t_eval must be strictly increasing and finite")
        slack = _TIME_EPS * max(1.0, abs(t_end))
        if t_eval[0] < t0 - slack or t_eval[-1] > t_end + slack:
            raise ValueError(f"t_eval must lie within the run [{t0:.6g}, {t_end:.6g}], got "
                             f"[{t_eval[0]:.6g}, {t_eval[-1]:.6g}]")
        t_eval = np.clip(t_eval, t0, t_end)
        nbytes = t_eval.size * n_out * 8
        if nbytes > _MAX_TRAJECTORY_BYTES:
            raise ValueError(f"the requested trajectory ({t_eval.size} times x {n_out} values = "
                             f"{nbytes / 2**30:.1f} GiB) is too large to keep in memory; ask for fewer t_eval points")
    return t_eval


def run_segments(model: Model, segments, t0: float, y0: np.ndarray, options: RunOptions, *, t_eval=None,
                 n_out: int | None = None, keep: Callable | None = None, keep_initial: bool = False,
                 settings: dict | None = None, h0: float = 0.0, between: Callable | None = None) -> SegmentsResult:
    """Integrate ``model`` along a plan of segments (module docstring): the one runner every study uses.

    Parameters
    ----------
    model : Model
    segments : sequence of Segment
        Increasing end times after t0.
    t0 : float
        Start time.
    y0 : ndarray, shape (n_state,) or with the first phase's extra states
        Start state; extra states missing at a phase that has them start at 0.
    options : RunOptions
        Method and its options, progress, checkpoint (``transient``, ``window``, ``initial`` are not used here).
    t_eval : array_like, optional
        Increasing sample times within [t0, last segment end].
    n_out : int, optional
        Components of the state kept at the samples (default: n_state).
    keep : callable, optional
        ``keep(y) -> 1-D array`` stored at the segments with ``keep`` (and at t0 with ``keep_initial``).
    settings : dict, optional
        The run's settings (part of the checkpoint's key).
    h0 : float
        Step size to start with (0: the method chooses).
    between : callable, optional
        ``between(i, t, y) -> (y_new, record)``, called when segment i (counted from 0) ends at t with the state y,
        before the state is kept and checkpointed: an operation on the state between segments (the QR
        re-orthonormalisation of tangent vectors). ``y_new`` (None: unchanged) is the state to go on with, and the
        method restarts there with its last step size; ``record`` (a 1-D array of the same size at every call, or
        None) is appended to ``SegmentsResult.records``. Records are checkpointed with the state, so ``between``
        must depend on its arguments only: a resumed run does not repeat the calls before its checkpoint. Raising
        :class:`StopSegments` ends the run there (``SegmentsResult.stopped``).

    Returns
    -------
    SegmentsResult
    """
    segments = tuple(segments)
    if not segments or any(b.t_end <= a for a, b in zip([t0, *(s.t_end for s in segments)], segments)):
        raise ValueError("a plan needs segments with increasing end times after its start")
    n_out = model.n_state if n_out is None else int(n_out)
    t_eval = _check_samples(t_eval, t0, segments[-1].t_end, n_out)
    y0 = np.ascontiguousarray(y0, dtype=float)
    keep = keep or (lambda y: y)
    say, bar = _reporter(options.progress, segments[-1].t_end - t0, model.name)
    ckpt = options.checkpoint
    key = _plan_key(model, settings or options.settings(model.params), t0, y0, segments, t_eval) if ckpt else None
    pr = None
    if ckpt is not None and ckpt.exists():
        pr = _load_checkpoint(ckpt, key, _expectation(model, segments, t0, y0, keep_initial, np.size(keep(y0))),
                              t_eval.size, n_out, model.name, say)
        if pr is not None:
            say(f"{model.name}: resuming from checkpoint {ckpt} at tau={pr.t:.6g}")
    if pr is None:
        pr = SegmentsResult(0, t0, y0, [keep(y0)] if keep_initial else [], np.empty((t_eval.size, n_out)), 0,
                            _zero_stats(dict.fromkeys(s.label for s in segments)))
        if t_eval.size and t_eval[0] == t0:
            pr.samples[0] = y0[:n_out]
            pr.n_samples = 1
    pr.times = t_eval
    if bar is not None:
        bar.update(pr.t - t0)
    try:
        with _interrupt_guard():
            _loop(model, segments, options, t_eval, pr, keep, say, bar, ckpt, key, h0, between)
    finally:
        if bar is not None:
            bar.close()
    return pr


def _expectation(model: Model, segments, t0: float, y0: np.ndarray, keep_initial: bool, kept_size: int):
    """seg_done -> (t, state size, kept count, kept size) of a checkpoint after that many segments (None:
    impossible)."""
    def expect(seg: int):
        if not 0 < seg <= len(segments):
            return None
        n_y = max(y0.size, model.n_state + max(model.extra(s.phase) for s in segments[:seg]))
        return segments[seg - 1].t_end, n_y, int(keep_initial) + sum(s.keep for s in segments[:seg]), kept_size
    return expect


def _loop(model, segments, opts, t_eval, pr, keep, say, bar, ckpt, key, h0, between):
    """Integrate segment by segment (a phase change, or a state changed by ``between``, starts a new solver), saving
    a checkpoint after each."""
    n_out = pr.samples.shape[1]
    driver, phase, restart = None, None, False
    for i in range(pr.seg_done, len(segments)):
        seg = segments[i]
        if phase != seg.phase or driver is None or restart:
            n_y = model.n_state + model.extra(seg.phase)
            if pr.y.shape[0] < n_y:                       # extra states start at 0 (a window's accumulators)
                pr.y = np.concatenate([pr.y, np.zeros(n_y - pr.y.shape[0])])
            h0 = driver.last_step if driver is not None else h0
            driver = None   # free the finished phase's work arrays before the next phase allocates its own
            driver = METHOD_TABLE[opts.method](model, seg.phase, opts, n_out)
            driver.start(pr.t, pr.y, h0)
            counted = (driver.nsteps, driver.nrejected, driver.nfev)
            phase, restart = seg.phase, False
        slack = _TIME_EPS * max(1.0, abs(seg.t_end))
        inside = np.minimum(t_eval[(t_eval > pr.t + slack) & (t_eval <= seg.t_end + slack)], seg.t_end)
        c0 = time.perf_counter()
        ys, s_out = driver.advance(np.array([seg.t_end]), inside)
        wall = time.perf_counter() - c0
        new = (driver.nsteps, driver.nrejected, driver.nfev)
        for d in (pr.stats[seg.label], pr.stats):
            for k, a, b in zip(("nsteps", "nrejected", "nfev"), new, counted):
                d[k] += a - b
            d["wall_time"] += wall
        counted = new
        pr.samples[pr.n_samples:pr.n_samples + inside.size] = s_out
        pr.n_samples += inside.size
        if bar is not None:
            bar.update(seg.t_end - pr.t)
        pr.t, pr.y = seg.t_end, ys[-1]
        if between is not None:
            try:
                new, record = between(i, pr.t, pr.y)
            except StopSegments:
                pr.seg_done, pr.stopped = i + 1, True
                pr.stats["h_last"] = float(driver.last_step)
                return
            if record is not None:
                pr.records.append(np.array(record, dtype=float).ravel())
            if new is not None:
                pr.y, restart = np.array(new, dtype=float), True
        if seg.keep:
            pr.kept.append(np.array(keep(pr.y), dtype=float))     # a copy, never a view of the whole state
        pr.seg_done = i + 1
        say(f"{model.name}: tau {pr.t:.6g}/{segments[-1].t_end:.6g} ({seg.label}, segment {i + 1}/{len(segments)}, "
            f"{pr.stats['wall_time']:.1f} s)")
        if ckpt is not None:
            _save_checkpoint(ckpt, key, pr)
    if driver is not None:
        pr.stats["h_last"] = float(driver.last_step)


# --------------------------------------------------------------------------- the stationary run
def start_state(model: Model, options: RunOptions) -> tuple[float, np.ndarray]:
    """(t0, y0): the start time and the model's initial state, continuation included.

    Parameters
    ----------
    model : Model
    options : RunOptions
        ``initial`` ('rest', 'corotating', an array, a Run or a State) and ``t0``.

    Returns
    -------
    t0 : float
        ``options.t0``, else the end time of a Run/State given as ``initial``, else 0.
    y0 : ndarray, shape (n_state,)
    """
    init = options.initial
    N = model.params.N
    if isinstance(init, (Run, State)):
        if init.theta_final.shape != (N,):
            raise ValueError(f"cannot continue from a state of N={init.theta_final.shape[0]} oscillators "
                             f"with N={N}")
        if init.model == model.name and np.shape(init.state) == (model.n_state,):
            y0 = np.array(init.state, dtype=float)
        else:
            y0 = model.initial(np.concatenate([init.theta_final, init.dtheta_final]))
        t0 = float(init.t_end) if options.t0 is None else options.t0
    else:
        y0 = model.initial(init)
        t0 = 0.0 if options.t0 is None else options.t0
    return t0, np.ascontiguousarray(y0, dtype=float)


def continued_step(initial, method: str) -> float:
    """The last step size of the run being continued (so that continuing costs no restart), else 0.

    Parameters
    ----------
    initial : Run, State or any other ``initial``
    method : str

    Returns
    -------
    float
        The continued run's last step if it used ``method``, else 0 (the method chooses).
    """
    if isinstance(initial, Run):
        initial = initial.end_state()
    if isinstance(initial, State) and initial.method == method:
        return max(0.0, float(initial.h_last))
    return 0.0


def check_run(model: Model, opts: RunOptions, window: float, t_eval=None, *, stacklevel: int = 3) -> None:
    """Before a stationary run allocates anything: refuse it if its arrays do not fit, warn if its sub-windows are
    short.

    Parameters
    ----------
    model : Model
    opts : RunOptions
    window : float
        The resolved window length.
    t_eval : array_like, optional
        The trajectory samples asked for.
    stacklevel : int
        Of the warning (the user's call).
    """
    check_memory(model.params.N, opts.method, n_sub=opts.n_sub, n_state=model.n_state,
                 n_t=0 if t_eval is None else int(np.size(t_eval)))
    if window / opts.n_sub < MIN_PERIODS_PER_SUB * TWO_PI:
        warnings.warn(f"sub-windows of {window / opts.n_sub:.3g} tau hold fewer than {MIN_PERIODS_PER_SUB} forcing "
                      f"periods: the tapered averages leak up to ~1e-3 of the oscillating power terms (the error bars "
                      f"include it); use a longer window or fewer sub-windows", RuntimeWarning, stacklevel=stacklevel)


def transient_segments(model: Model, t0: float, transient: float, *, keep_end: bool = False) -> tuple:
    """The segments of a transient: up to 10 for progress reports and checkpoints, cut at a ramp's ends.

    Parameters
    ----------
    model : Model
        Its schedule's ramp ends inside the transient become segment ends (no step crosses them).
    t0, transient : float
        Start and length (0: no segment).
    keep_end : bool
        Keep the state at the transient's end (t0 + transient).

    Returns
    -------
    tuple of Segment
        Labelled 'transient', in the phase without a window.
    """
    n_tr = 0 if transient == 0 else max(1, min(_MAX_TRANSIENT_SEGMENTS, int(transient // _TRANSIENT_SEGMENT)))
    ends = [t0 + transient * (i + 1) / n_tr for i in range(n_tr)]
    if n_tr:
        ends[-1] = t0 + transient
    t1 = t0 + transient
    ends = sorted(set(ends) | set(model.schedule.cuts(t0, t1)))
    return tuple(Segment(e, WINDOW_OFF, keep=keep_end and e == t1, label="transient") for e in ends)


def stationary_plan(model: Model, t0: float, transient: float, window: float, n_sub: int) -> tuple:
    """The segments of a stationary run: the transient (:func:`transient_segments`), then one per sub-window.

    Parameters
    ----------
    model : Model
    t0, transient, window : float
        Start, transient length and window length (the window starts at t0 + transient).
    n_sub : int
        Sub-windows of the window.

    Returns
    -------
    tuple of Segment
        The transient's segments, the last one kept, then the sub-windows' (label 'window', kept at their ends), in
        the phase of the window's accumulators. ValueError if the model's parameter ramp ends inside the window.
    """
    tau0 = t0 + transient
    _refuse_late_ramp(model, t0, tau0)
    return transient_segments(model, t0, transient, keep_end=True) + _window_segments(tau0, window, n_sub)


def _refuse_late_ramp(model: Model, t0: float, tau0: float) -> None:
    """ValueError if the model's parameter ramp ends after tau0, where the averaging window starts."""
    if any(c > tau0 for c in model.schedule.cuts(t0, math.inf)):
        raise ValueError(f"the parameter ramp of {model.name} ends at tau={model.schedule.end:.6g}, after the "
                         f"averaging window starts ({tau0:.6g}): give a longer transient")


def _window_segments(tau0: float, window: float, n_sub: int) -> tuple:
    """The sub-windows' segments of a window from tau0 (label 'window', kept at their ends)."""
    sub_len = window / n_sub
    phase = Phase((tau0, sub_len, n_sub))
    subs = tau0 + sub_len * np.arange(1, n_sub + 1)
    subs[-1] = tau0 + window
    return tuple(Segment(float(s), phase, keep=True, label="window") for s in subs)


def run_model(model: Model, options: RunOptions | None = None, *, t_eval=None, **overrides) -> Run:
    """Integrate ``model`` through a transient and an averaging window; return the stationary rates of Eq. (7).

    Parameters
    ----------
    model : Model
        From :func:`hmfreduced.model.full.model` or :func:`hmfreduced.model.reduced.model`.
    options : RunOptions, optional
        The run options (defaults: :class:`~hmfreduced.solve.options.RunOptions`); keyword ``overrides``
        (``transient=``, ``window=``, ``n_sub=``, ``method=``, ``rtol=``, ``atol=``, ``dt=``, ``initial=``, ``t0=``,
        ``max_steps=``, ``cvode_max_order=``, ``progress=``, ``checkpoint=``) replace single fields. ``initial`` may be
        a :class:`Run` or a :class:`State`: the run then starts at its end time with its state (the force's phase
        continues), for the same or other parameters.
    t_eval : array_like or callable, optional
        Increasing times within the run at which to keep theta, theta' (``Run.t``, ``theta``, ``dtheta``); or a
        function of the run's end time returning them (for a run whose length the state decides,
        ``options.error_target``: times after the end it reaches are not sampled).

    Returns
    -------
    Run
    """
    opts = RunOptions.build(options, **overrides)
    params = model.params
    transient, window = opts.resolve(params)
    if opts.error_target is not None:
        return _run_from_state(model, opts, t_eval)
    t0, y0 = start_state(model, opts)
    plan = stationary_plan(model, t0, transient, window, opts.n_sub)
    if callable(t_eval):
        t_eval = t_eval(plan[-1].t_end)
    check_run(model, opts, window, t_eval, stacklevel=4)
    settings = dict(opts.settings(params), t_start=t0)
    pr = run_segments(model, plan, t0, y0, opts, t_eval=t_eval, keep=window_keep(model), keep_initial=transient == 0,
                      settings=settings, h0=continued_step(opts.initial, opts.method))
    return assemble_run(model, plan, t0, pr, settings)


def window_keep(model: Model) -> Callable:
    """The ``keep`` of a stationary run (:func:`run_segments`): what :func:`assemble_run` needs at a window boundary.

    Parameters
    ----------
    model : Model

    Returns
    -------
    callable
        ``keep(y)``: the sub-window taper's accumulators (zeros before the window) and the N phases.
    """
    B = accumulator_size(model.params.N) // 2
    n_state = model.n_state

    def keep(y):
        acc = y[n_state:n_state + B] if y.shape[0] > n_state else np.zeros(B)
        return np.concatenate([acc, np.asarray(model.phases(y[:n_state]), dtype=float)])
    return keep


def assemble_run(model: Model, plan, t0: float, pr: SegmentsResult, settings: dict) -> Run:
    """The :class:`Run` of a stationary plan integrated by :func:`run_segments`: rates, error bars, samples, end state.

    Parameters
    ----------
    model : Model
    plan : sequence of Segment
        Ending with the averaging window, whose sub-window boundaries are the window's segments with ``keep``
        (a window may hold more segments than sub-windows).
    t0 : float
        Start of the run.
    pr : SegmentsResult
        Of ``run_segments(..., keep=...)`` keeping the sub-window accumulators and the phases (:func:`run_model`'s
        ``keep``) at the window's start and at each sub-window boundary.
    settings : dict
        The run's settings (``Run.settings``; 'method' names the method of the integration floor).

    Returns
    -------
    Run
    """
    N, n_state = model.params.N, model.n_state
    B = accumulator_size(N) // 2
    part = {nm: slice(j * N, (j + 1) * N) for j, nm in enumerate(TERMS)}
    whole = pr.y[n_state + B:n_state + 2 * B]
    value = whole[:-1] / whole[-1] if whole[-1] > 0 else np.zeros(B - 1)
    power = sum(np.abs(value[part[nm]]) for nm in RATES)
    scale = np.concatenate([power, power, power, np.abs(value[part["frequency"]])])
    kept = np.array(pr.kept)
    pr.kept = []      # the list's (n_sub + 1) arrays are now one array: keep one copy at the peak
    st = window_statistics(kept[:, :B], whole, rtol=METHOD_TABLE[settings["method"]].floor_rtol(settings),
                           power_scale=scale)
    val, err = st["value"], st["err"]
    for label in ("transient", "window"):
        pr.stats.setdefault(label, {"nsteps": 0, "nrejected": 0, "nfev": 0, "wall_time": 0.0})
    y = pr.y[:n_state].copy()
    samples = pr.samples[:pr.n_samples]
    theta = np.asarray(model.phases(samples), dtype=float)
    dtheta = np.asarray(model.velocities(samples), dtype=float)
    window = [s.t_end for s in plan if s.phase.window is not None and s.keep]
    tau0 = plan[-1].phase.window[0]
    return Run(
        params=model.params, model=model.name,
        w_Omega=val[part["w_Omega"]], w_Gamma=val[part["w_Gamma"]], w_F=val[part["w_F"]],
        w_Omega_err=err[part["w_Omega"]], w_Gamma_err=err[part["w_Gamma"]], w_F_err=err[part["w_F"]],
        frequency=val[part["frequency"]], frequency_err=err[part["frequency"]],
        sub={nm: st["sub"][:, part[nm]] for nm in TERMS},
        boundary_t=np.array([tau0, *window]), boundary_theta=kept[:, B:].copy(),
        t=np.asarray(pr.times[:pr.n_samples], dtype=float).copy(),
        theta=theta.reshape(pr.n_samples, N).copy(), dtheta=dtheta.reshape(pr.n_samples, N).copy(),
        t_start=t0, t_end=plan[-1].t_end, state=y,
        theta_final=np.asarray(model.phases(y), dtype=float).copy(),
        dtheta_final=np.asarray(model.velocities(y), dtype=float).copy(),
        stats=pr.stats, settings=settings,
    )


# --------------------------------------------------------------------------- the run length from the state
def _block_vector(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """(values, err) of a block: the rates of every oscillator and the frequencies, in one vector."""
    return (np.concatenate([run.w_Omega, run.w_Gamma, run.w_F, run.frequency]),
            np.concatenate([run.w_Omega_err, run.w_Gamma_err, run.w_F_err, run.frequency_err]))


def _tolerances(run: Run, target: float) -> np.ndarray:
    """Per component of :func:`_block_vector`: the tolerance of the stationarity test (module docstring)."""
    parts = []
    for w in (run.w_Omega, run.w_Gamma, run.w_F):
        w = np.abs(np.asarray(w, float))
        scale = np.full(w.shape, math.sqrt(np.mean(w[1:] ** 2)) if w.size > 1 else w[0])
        scale[0] = w[0]
        parts.append(target * scale)
    f = np.abs(np.asarray(run.frequency, float))
    parts.append(np.minimum(target * f + ADAPTIVE_FREQ_FLOOR, ADAPTIVE_FREQ_ATOL))
    return np.concatenate(parts)


def _stationary(D: np.ndarray, D_prev: np.ndarray, tol: np.ndarray) -> tuple[bool, np.ndarray]:
    """(stationary, the extrapolated rest of the drift) from two successive block differences."""
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.where(D_prev > 0, D / D_prev, np.inf)
        rest = np.where(q < 1.0, D * q / (1.0 - q), D)
    ok = (D <= tol) & ((D <= ADAPTIVE_SLOW_DRIFT * tol) | ((q < 1.0) & (rest <= tol)))
    return bool(np.all(ok)), np.maximum(rest, D * (q >= 1.0))


def _run_from_state(model: Model, opts: RunOptions, t_eval) -> Run:
    """:func:`run_model` with the run length read from the state (module docstring): blocks until stationary."""
    params = model.params
    # the cap: the fixed run's default length (a longer minimum transient extends it)
    t_cap = max(opts.transient or 0.0, default_transient(params)) + default_window(opts.n_sub)
    target = float(opts.error_target)
    t0, y = start_state(model, opts)
    check_memory(params.N, opts.method, n_sub=ADAPTIVE_SUBS, n_state=model.n_state,
                 n_t=0 if t_eval is None or callable(t_eval) else int(np.size(t_eval)))
    times_of = t_eval if callable(t_eval) else (lambda t_end, a=np.zeros(0) if t_eval is None else
                                                np.asarray(t_eval, float): a)
    settings = dict(opts.settings(params), t_start=t0)
    quiet = opts if callable(opts.progress) else opts.replace(progress=False)
    h = continued_step(opts.initial, opts.method)
    t, samples, stats = t0, [], _zero_stats(("transient", "window"))
    transient = opts.transient or 0.0
    if transient > 0:
        _refuse_late_ramp(model, t0, t0 + transient)
        pr = run_segments(model, transient_segments(model, t0, transient, keep_end=True), t0, y, quiet,
                          t_eval=_inside(times_of(t0 + transient), t0, t0 + transient, True), settings=settings, h0=h)
        t, y, h = pr.t, pr.y[:model.n_state], float(pr.stats.get("h_last", h))
        samples.append((pr.times[:pr.n_samples], pr.samples[:pr.n_samples]))
        _add_stats(stats, pr.stats, "transient")
    else:
        _refuse_late_ramp(model, t0, t0)             # a ramp may not end inside the first block
    periods, blocks, prev, D_prev, last = ADAPTIVE_FIRST_PERIODS, 0, None, None, None
    stationary, rest = False, None
    while True:
        L = periods * TWO_PI
        plan = _window_segments(t, ADAPTIVE_SUBS * L, ADAPTIVE_SUBS)
        pr = run_segments(model, plan, t, y, quiet, t_eval=_inside(times_of(plan[-1].t_end), t, plan[-1].t_end,
                                                                     t == t0), keep=window_keep(model), keep_initial=True,
                          settings=settings, h0=h)
        run = assemble_run(model, plan, t, pr, settings)
        if last is not None:
            _add_stats(stats, last[1].stats, "transient")
        last = (pr, run, plan, t)
        samples.append((pr.times[:pr.n_samples], pr.samples[:pr.n_samples]))
        t, y, h = pr.t, pr.y[:model.n_state], float(pr.stats.get("h_last", h))
        blocks += 1
        v, err = _block_vector(run)
        tol = _tolerances(run, target)
        if prev is not None:
            D = np.abs(v - prev)
            if D_prev is not None:
                stationary, rest = _stationary(D, D_prev, tol)
            D_prev = D
        prev = v
        if stationary and blocks >= ADAPTIVE_MIN_BLOCKS:
            if np.all(np.maximum(err, rest) <= tol) or periods >= ADAPTIVE_MAX_PERIODS:
                break
            periods = min(2 * periods, ADAPTIVE_MAX_PERIODS)   # the window from the target: a longer block
        if t - t0 + ADAPTIVE_SUBS * periods * TWO_PI > t_cap * (1 + _TIME_EPS):     # the next block would pass it
            break
    return _final_block(model, last, t0, samples, times_of, stats, settings, stationary, rest, blocks)


def _inside(times, t_a: float, t_b: float, first: bool) -> np.ndarray:
    """The sample times in (t_a, t_b] ([t_a, t_b] for the run's first plan)."""
    times = np.asarray(times, float)
    return times[((times > t_a) | (first & (times == t_a))) & (times <= t_b)]


def _add_stats(total: dict, part: dict, label: str) -> None:
    for k in ("nsteps", "nrejected", "nfev", "wall_time"):
        total[k] += part[k]
        total[label][k] += part[k]


def _final_block(model, last, t0, samples, times_of, stats, settings, stationary, rest, blocks) -> Run:
    """The Run of the last block, its error bars at least the rest of the drift, with every sample asked for."""
    pr, run, plan, tau0 = last
    _add_stats(stats, pr.stats, "window")
    stats["h_last"] = pr.stats.get("h_last", 0.0)
    N = model.params.N
    t_all = np.concatenate([a for a, _ in samples])
    y_all = np.concatenate([b for _, b in samples])
    want = np.isin(t_all, np.asarray(times_of(pr.t), float))
    t_kept, y_kept = t_all[want], y_all[want]
    st = dict(settings, transient=tau0 - t0, window=plan[-1].t_end - tau0, n_sub=ADAPTIVE_SUBS,
              stationary=bool(stationary), blocks=blocks)
    errs = {}
    if rest is not None:
        for j, name in enumerate(("w_Omega_err", "w_Gamma_err", "w_F_err", "frequency_err")):
            errs[name] = np.maximum(getattr(run, name), rest[j * N:(j + 1) * N])
    return dataclasses.replace(
        run, t_start=t0, stats=stats, settings=st, t=t_kept.copy(),
        theta=np.asarray(model.phases(y_kept), dtype=float).reshape(t_kept.size, N).copy(),
        dtheta=np.asarray(model.velocities(y_kept), dtype=float).reshape(t_kept.size, N).copy(), **errs)
