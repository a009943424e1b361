"""The atlas: regimes and closed-form validity on a grid of two parameters, from several starts.

For every point of a grid of two axes (any two of :data:`hmfreduced.studies.axes.AXES`: F, K or Kbar,
gamma1, gamma_mean, sigma_gamma, N) and every *start* the full model, Eqs. (mot1)/(motn), is run and
recorded by :func:`hmfreduced.studies.record.point_record`: the regime reached with the classifier's evidence,
the frequencies, w_1^Omega, w_1^Gamma, w_1^F, the Omega-set rates' RMS, the amplitudes (A, nu; a_1,
r in regime 2; eta, Phi in 1a) and the relative error of every closed form (every source of
``harmonic.SOURCES``) of the regime reached. Starts (:data:`STARTS`):

* ``rest`` and ``corotating``: each point on its own (all phases 0; velocities 0 or 1);
* ``given``: each point from the ``initial`` state array;
* ``up`` and ``down``: the two branches of one quasi-static sweep along ``sweep_axis`` per value of the
  other axis (:func:`hmfreduced.studies.sweep.sweep_history`: up from ``initial``, then down from where up
  ended, the parameter ramped smoothly between points by the rule of :mod:`hmfreduced.studies.continuation`
  so that no step of the grid kicks a state off its branch; a sweep is one task, its points sequential by
  nature; each point records its ramp and where the ramp saw the state leave its branch).

Points where starts reach different regimes are marked (``coexist``), as are the 'other' states
with the classifier's reason. The a-priori conditions of :func:`hmfreduced.harmonic.conditions`
are stored at every point (``cond_ratio``, ``cond_holds``); :func:`boundary_table` measures how well
each predicts where its regime is found, and the figures draw them as curves.

With ``stability=k`` every point also records the state's k leading Lyapunov exponents, their error bars and the
verdict (stable point, torus, chaotic; :mod:`hmfreduced.studies.stability`), as a sweep's points do: a point start's
run is the stability run itself, an up/down point's exponents come from a run continued from its state on the
branch (:func:`hmfreduced.studies.sweep.point_stability`). Each point then costs about k + 1 plain runs.

Storage: an xarray Dataset in a zarr store (format 2, consolidated metadata), dimensions (y axis,
x axis, ``start``) plus ``oscillator`` and ``source`` where needed; parameters, settings, the package
version and the arguments' key are attributes. The store is created complete (every point "not run")
and then written point by point by the one process that runs the command: a chunk per block of up to
16 x 16 grid cells, zarr replaces each chunk file atomically, and a point's ``status`` is written after its data, so an
interruption loses at most the points in flight. A rerun with the same arguments runs only the
points not stored or stored as failed; an existing store made with other arguments is refused.
``xr.open_zarr(out)`` gives everything.

Engine: dask.distributed. Tasks are the pure functions :func:`run_point` and :func:`run_sweep_line`
of plain arguments, all submitted as ``client.submit(f, spec, key=..., retries=1)`` before the store
is created (so that the workers start at once) and gathered with ``distributed.as_completed``.
Without a scheduler address the command starts a ``LocalCluster`` (one single-threaded worker
process per core, on 127.0.0.1). A worker that dies mid-task has its task rescheduled by the
scheduler (or retried); a task that still fails is stored as failed with its reason and rerun by
the next invocation.
"""

from __future__ import annotations

import contextlib
import errno
import math
import sys
import warnings
from pathlib import Path

import numpy as np

from .._io import OutputError, progress_bar
from ..params import Params
from ..solve.options import RunOptions
from . import engine, refine, store
from .axes import check_axes, point_params
from .record import check_stability, run_with_record
from .stability import StabilityOptions
from .store import STATUS_DONE, STATUS_FAILED, STATUS_NOT_RUN
from .sweep import sweep_history

__all__ = ["STARTS", "atlas", "run_point", "run_sweep_line", "open_atlas", "summarize", "boundary_table",
           "boundary_markdown", "map_table", "local_cluster", "SCHEDULER_TIMEOUT"]

STARTS = ("rest", "corotating", "given", "up", "down")
DEFAULT_STARTS = ("rest", "corotating", "up", "down")
POINT_STARTS = ("rest", "corotating", "given")
SWEEP_STARTS = ("up", "down")
open_atlas = store.open_atlas
summarize = store.summarize
local_cluster = engine.local_cluster
SCHEDULER_TIMEOUT = engine.SCHEDULER_TIMEOUT


# --------------------------------------------------------------------------- tasks
def _initial(spec_initial):
    return spec_initial if isinstance(spec_initial, str) else np.asarray(spec_initial, dtype=float)


def _with_warnings(task):
    """Run ``task()`` recording the warnings it raises: they travel with its result (key "warnings": [(category,
    message)]) and the client warns them once each (:func:`_rewarn`); a worker process would print each with its
    Python source line, once per task."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = task()
    out["warnings"] = list(dict.fromkeys((w.category, str(w.message)) for w in caught))
    return out


def _point(spec: dict) -> dict:
    base = Params.from_dict(spec["base"])
    try:
        p = point_params(base, **spec["values"])
        opts = RunOptions(**spec["options"], initial=_initial(spec["initial"]))
    except ValueError as exc:
        return {"regime": "failed", "reason": f"ValueError: {exc}", "N": base.N}
    return run_with_record(p, opts, stability=_stability(spec))[1]


def _stability(spec: dict):
    """The StabilityOptions of a task's spec (its plain 'stability' dict), None without."""
    d = spec.get("stability")
    return None if d is None else StabilityOptions(**d)


def run_point(spec: dict) -> dict:
    """Task: one grid point from one start. ``spec``: {"base": Params.to_dict(), "values": {axis: value},
    "options": RunOptions fields, "initial": 'rest' | 'corotating' | list of 2N floats}. Returns the record, with
    the warnings of the run under "warnings".

    Parameters
    ----------
    spec : dict
        {"base": Params.to_dict(), "values": {axis: value}, "options": RunOptions fields,
        "initial": 'rest' | 'corotating' | list of 2N floats}, and optionally "stability": StabilityOptions
        fields (the point's run is then :func:`hmfreduced.studies.stability.simulate`'s, with its exponents).

    Returns
    -------
    dict
        The point's record (:func:`hmfreduced.studies.record.run_with_record`; regime 'failed' with the reason when
        the parameters or options are refused), with "warnings": [(category, message)].
    """
    return _with_warnings(lambda: _point(spec))


def run_sweep_line(spec: dict) -> dict:
    """Task: one quasi-static history along ``spec['axis']`` at ``spec['fixed']`` (the same continuation as
    ``hmfreduced sweep``, without locating the switching points).

    Parameters
    ----------
    spec : dict
        {"base": Params.to_dict(), "axis": name, "values": ascending values, "fixed": {other axis: value},
        "options": RunOptions fields, "initial": start of the up sweep, "ramp_time": float or None}, and optionally
        "stability": StabilityOptions fields (each point's exponents, from its state on the branch:
        :func:`hmfreduced.studies.sweep.point_stability`).

    Returns
    -------
    dict
        {"up": [record per value], "down": [record per value], "warnings": [(category, message)]}.
    """
    base = Params.from_dict(spec["base"])
    opts = RunOptions(**spec["options"], initial=_initial(spec["initial"]))
    return _with_warnings(lambda: sweep_history(base, spec["axis"], spec["values"], directions=("up", "down"),
                                                options=opts, fixed=spec["fixed"], ramp_time=spec.get("ramp_time"),
                                                stability=_stability(spec)))


def _rewarn(result, seen: set) -> None:
    """The warnings a task recorded, warned here where the caller's filters and display apply (one line each on the
    command line), each message once per atlas (``seen``: those already warned)."""
    for category, message in (result or {}).get("warnings", ()):
        if (category, message) in seen:
            continue
        seen.add((category, message))
        warnings.warn(message, category if isinstance(category, type) and issubclass(category, Warning)
                      else RuntimeWarning, stacklevel=2)




# --------------------------------------------------------------------------- the atlas
def _check_atlas_args(base, x, y, starts, sweep_axis, initial, opts):
    """(xv, yv, starts, the sweep axis's name) checked: one-line ValueErrors before anything runs (at the axes'
    corners, also what ``simulate`` refuses of the run options there, with its message)."""
    (xn, xv), (yn, yv) = x, y
    xv, yv = np.asarray(xv, float), np.asarray(yv, float)
    check_axes(base, [(xn, xv), (yn, yv)], opts)
    for name, v in ((xn, xv), (yn, yv)):
        if np.any(np.diff(v) <= 0):
            raise ValueError(f"axis {name}: values must be increasing")
    starts = tuple(starts)
    if not starts or len(set(starts)) != len(starts) or any(s not in STARTS for s in starts):
        raise ValueError(f"starts must be distinct names of {', '.join(STARTS)}, got {','.join(starts)}")
    if sweep_axis not in ("x", "y"):
        raise ValueError(f"sweep_axis must be 'x' or 'y', got {sweep_axis!r}")
    sname = xn if sweep_axis == "x" else yn
    if any(s in SWEEP_STARTS for s in starts) and sname == "N":
        raise ValueError("a sweep along N cannot continue a state from one N to another; sweep along the other axis")
    if isinstance(initial, str):
        if initial not in ("rest", "corotating"):
            raise ValueError(f"initial must be 'rest', 'corotating' or an array, got {initial!r}")
    elif "N" in (xn, yn):
        raise ValueError("an initial array fixes N; it cannot be used with an N axis")
    if "given" in starts and isinstance(initial, str):
        raise ValueError("start 'given' needs an initial array")
    return xv, yv, starts, sname


def _existing_status(out: Path, key: str, shape) -> tuple[bool, np.ndarray]:
    """(exists, status of every point): a store with other arguments is refused."""
    if not out.exists():
        return False, np.zeros(shape, "i1")
    try:
        old = store.open_atlas(out).attrs.get("atlas_key")
    except ValueError:
        old = None
    if old != key:
        raise ValueError(f"{out} exists and holds another atlas (other arguments); give another --out, or the "
                         f"same arguments to resume")
    return True, store.Writer(out).status()


def atlas(base: Params, x, y, *, out, starts=DEFAULT_STARTS, sweep_axis: str = "x", initial="rest",
          options: RunOptions | None = None, client=None, scheduler: str | None = None, workers: int | None = None,
          progress: bool = False, on_event=None, ramp_time: float | None = None, depth: int = 0,
          refine_by=refine.CRITERIA, stability=None):
    """Run (or resume) the atlas of ``base`` over the axes ``x`` = (name, values) and ``y`` into the zarr store ``out``.

    Parameters
    ----------
    base : Params
        The parameters the axes modify (:func:`hmfreduced.sweep.point_params`).
    x, y : (str, array_like) or Axis
        Axis names (two different ones of :data:`hmfreduced.sweep.AXES`) and increasing values; an
        :class:`~hmfreduced.studies.axes.Axis` (:func:`~hmfreduced.studies.axes.parse_axis`) also says whether it
        is log-spaced, else 3 or more values in geometric progression are taken as log-spaced.
    out : path
        The zarr store. Created if missing; resumed if made with the same arguments; refused otherwise.
    starts : sequence of :data:`STARTS`
    sweep_axis : {'x', 'y'}
        The axis the 'up'/'down' sweeps follow (one sweep per value of the other axis).
    initial : 'rest', 'corotating' or array of 2N floats
        The start of the sweeps and of the 'given' start.
    options : RunOptions
        Run options of every point (``initial``, ``progress`` and ``checkpoint`` are ignored).
    client : distributed.Client, 'serial' or None
        An existing client; 'serial' runs every task in this process (the reference); None connects
        to ``scheduler`` or starts a LocalCluster of ``workers`` processes (default: one per core).
    progress : bool
        A progress bar (:func:`hmfreduced._io.progress_bar`: a notebook widget, a bar on a terminal, nothing when
        stderr is a file or a pipe).
    on_event : callable, optional
        Receives one line per stored task (and at the start).
    ramp_time : float, optional
        The ramp time between the up/down sweeps' points (default: the rule of
        :func:`hmfreduced.studies.continuation.ramp_time`).
    depth : int
        Adaptive refinement (:mod:`hmfreduced.studies.refine`): 0 runs the given grid; D runs it, then D times
        subdivides the cells whose corners disagree, on the grid 2^D times finer (``level`` stores each point's level,
        -1 where none ran).
    refine_by : sequence of str
        The criteria of disagreement (:data:`hmfreduced.studies.refine.CRITERIA`).
    stability : int, StabilityOptions or None
        Also every point's leading Lyapunov exponents (k of them, or these options;
        :mod:`hmfreduced.studies.stability`): the stability fields of
        :func:`hmfreduced.studies.record.empty_dataset` ('exponent' dimension of size k). A point start's run is then
        the stability run itself; an up/down point's exponents come from a run continued from its state on the branch
        (:func:`hmfreduced.studies.sweep.point_stability`, as ``hmfreduced sweep``). They are part of the store's
        arguments (a store is resumed with the same ones only). None: none (they cost about k + 1 times a run each).

    Returns
    -------
    xarray.Dataset
        The store's contents, loaded.
    """
    import xarray as xr

    (xn, _), (yn, _) = x, y
    opts, starts, sname, depth, criteria, spec, fx, fy = _prepare(base, x, y, starts, sweep_axis, initial, options,
                                                                 ramp_time, depth, refine_by, stability)
    key = store.key(spec)
    out = Path(out)
    lock = store.lock_store(out)
    try:
        exists, status = _existing_status(out, key, (len(fy[1]), len(fx[1]), len(starts)))
        mask = refine.coarse_mask(status.shape[:2], depth)
        jobs = _jobs(spec, key, status, starts, fx, fy, sname, mask, 0)
        objs, eng, say = [], engine.Serial().submit(jobs), on_event or (lambda line: None)
        try:
            # connect first: an unreachable scheduler is refused before anything is written
            if (jobs or depth) and client != "serial":
                c, objs = engine.connect(client, scheduler, workers)
                eng = engine.Distributed(c).submit(jobs)   # the workers start while the store is created
            if not exists:
                logs = (getattr(x, "log", None), getattr(y, "log", None))
                store.create(out, store.template(base, fx, fy, starts, spec, key, opts, mask, logs=logs), yn, xn)
            with _full_disk_is_an_output_error(out):
                for level in range(depth + 1):
                    if level:       # the next level's points, from the stored ones, on the same engine
                        mask = _refined(out, depth, level, criteria)
                        jobs = _jobs(spec, key, store.Writer(out).status(), starts, fx, fy, sname, mask, level)
                        eng = (engine.Serial() if client == "serial" else engine.Distributed(c)).submit(jobs)
                    _gather(out, eng, jobs, starts, int(mask.sum()) * len(starts),
                            f"{yn} x {xn} x start" + (f", level {level} of {depth}" if depth else ""), progress, say)
        finally:
            eng.cancel()     # what did not run (an interruption, or the store could not be made)
            engine.close(objs, hurry=sys.exc_info()[0] is not None)
        return xr.open_zarr(out, chunks=None).load()     # without dask: the same data, ~3x faster to load
    finally:
        lock.close()      # releases the lock


def _prepare(base, x, y, starts, sweep_axis, initial, options, ramp_time, depth, refine_by, stability=None):
    """Every argument of :func:`atlas` checked before anything runs (one-line ValueErrors), and what follows from
    them: (options, starts, the sweep axis's name, depth, criteria, the store's spec, the fine x and y axes)."""
    (xn, _), (yn, _) = x, y
    opts = RunOptions.build(options, initial="rest", progress=False, checkpoint=None, t0=None)
    xv, yv, starts, sname = _check_atlas_args(base, x, y, starts, sweep_axis, initial, opts)
    depth, criteria = refine.check_refinement(depth, refine_by, len(xv), len(yv), len(starts))
    RunOptions.build(opts, initial=_initial(initial))  # checks an initial array's form
    # k <= 2N at the smallest N of the grid (an N axis) holds at every point
    n_min = min(point_params(base, **{xn: float(a), yn: float(b)}).N for a in (xv[0], xv[-1]) for b in (yv[0], yv[-1]))
    st = check_stability(stability, n_min, opts)
    spec = store.spec(base, (xn, xv), (yn, yv), starts, sname, initial, opts, ramp_time, depth, criteria, st)
    return opts, starts, sname, depth, criteria, spec, (xn, refine.fine_axis(xv, depth)), (yn, refine.fine_axis(yv, depth))


@contextlib.contextmanager
def _full_disk_is_an_output_error(out: Path):
    """A full disk (or quota) while the store is written becomes an OutputError of one line: zarr writes each chunk
    to a temporary file renamed into place, so the points stored so far are whole and a point not written stays
    'not run'."""
    try:
        yield
    except OSError as exc:
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        raise OutputError(f"no space left on the device of {out} ({exc.strerror}): the points stored so far "
                          f"are kept; free space and rerun the same command to resume") from None


def _refined(out: Path, depth: int, level: int, criteria) -> np.ndarray:
    """The points of ``level`` (the midpoints of the disagreeing cells of level - 1), recorded in ``level``."""
    w = store.Writer(out)
    level_var = np.asarray(w.g["level"][...])
    mask = refine.select(w.fields(refine.FIELDS), w.status(), level_var >= 0, depth, level - 1, criteria)
    new = mask & (level_var < 0)
    if new.any():
        level_var[new] = level
        w.g["level"][...] = level_var
    return mask


def _gather(out: Path, eng, jobs, starts, n_all: int, label: str, progress: bool, say) -> None:
    """Store every result as it comes (data, then status), then the coexistence summary."""
    w = store.Writer(out)
    n_points = int(sum(len(j["cells"]) for j in jobs))
    say(f"atlas {label}: {n_points} of {n_all} points to run in {len(jobs)} tasks")
    bar = None
    try:
        if jobs and progress:
            bar = progress_bar(n_points, unit="point", desc="atlas")
        warned = set()
        for job, result, error in eng.run():
            _rewarn(result, warned)
            _store(w, job, result, error, starts)
            if bar is not None:
                bar.update(len(job["cells"]))
            say(f"stored {job['label']}: " + (error if error is not None else
                                               "cancelled, not stored" if result is None else _describe(job, result)))
    finally:
        if bar is not None:
            bar.close()
        co, reached = store.summarize(w.fields(), w.status())
        w.g["coexist"][...] = co
        w.g["regimes_reached"][...] = reached


def _jobs(spec, key, status, starts, x, y, sname, mask, level):
    """The tasks of the points of ``mask`` not yet done: one per point of a point start, one per line of the sweep
    axis for the up/down starts (along the line's points of ``mask`` and its two ends, where every sweep starts)."""
    (xn, xv), (yn, yv) = x, y
    jobs = []
    todo = (status != STATUS_DONE) & mask[..., None]
    base = spec["base"]
    for si, s in enumerate(starts):
        if s not in POINT_STARTS:
            continue
        init = spec["initial"] if s == "given" else s
        for j, i in zip(*np.nonzero(todo[..., si])):
            jobs.append({"fn": run_point, "key": f"atlas-{key[:16]}-point-{j}-{i}-{s}",
                         "label": f"{yn}={yv[j]:.4g} {xn}={xv[i]:.4g} from {s}", "cells": [(j, i, si)],
                         "spec": {"base": base, "values": {xn: float(xv[i]), yn: float(yv[j])},
                                  "options": spec["options"], "initial": init, "stability": spec.get("stability")}})
    sweep_idx = [starts.index(s) for s in SWEEP_STARTS if s in starts]
    if sweep_idx:
        along, other = ((xn, xv), (yn, yv)) if sname == xn else ((yn, yv), (xn, xv))
        line_mask = mask if sname == xn else mask.T
        for m in range(len(other[1])):
            on = np.nonzero(line_mask[m])[0]
            if not on.size:
                continue
            idx = sorted({0, len(along[1]) - 1} | set(on.tolist()))
            cells, where = [], []
            for n in on:
                j, i = (m, n) if sname == xn else (n, m)
                cells += [(j, i, si) for si in sweep_idx]
                where += [idx.index(n)] * len(sweep_idx)
            if any(todo[c] for c in cells):
                jobs.append({"fn": run_sweep_line, "key": f"atlas-{key[:16]}-L{level}-sweep-{m}",
                             "label": f"sweep along {along[0]} at {other[0]}={other[1][m]:.4g}", "cells": cells,
                             "index": where,
                             "spec": {"base": base, "axis": along[0], "values": [float(along[1][n]) for n in idx],
                                      "fixed": {other[0]: float(other[1][m])}, "options": spec["options"],
                                      "initial": spec["initial"], "ramp_time": spec.get("ramp_time"),
                                      "stability": spec.get("stability")}})
    # longest first, so that the workers finish together (a short task is what fills the last gap):
    # the sweeps (a whole history each), then the points by their estimated cost
    points = [jb for jb in jobs if jb["fn"] is run_point]
    for rank, jb in enumerate(sorted(points, key=lambda jb: _cost_estimate(base, jb["spec"]))):
        jb["priority"] = rank
    for jb in jobs:
        if jb["fn"] is run_sweep_line:
            jb["priority"] = len(points)          # above every point
    jobs.sort(key=lambda jb: -jb["priority"])
    return jobs


def _cost_estimate(base: dict, spec: dict) -> float:
    """Rough relative cost of a point, only to order the tasks (longest first; a wrong guess costs time,
    never a result): N x the integrated span x the steps per unit tau, which grow with the coupling
    and the force roughly as (1 + Kbar)^0.25 (1 + F)^0.15 (fitted by eye to the step counts of the
    N = 100 atlas of docs/findings.md section 9: 5.6e3 steps at F = Kbar = 0.1, 3.2e4 at Kbar = 100,
    1.8e4 at F = 300)."""
    try:
        p = point_params(Params.from_dict(base), **spec["values"])
        T0, W = RunOptions(**spec["options"]).resolve(p)
    except (ValueError, TypeError):
        return 0.0                      # fails fast when it runs
    return p.N * (T0 + W) * (1.0 + abs(p.Kbar)) ** 0.25 * (1.0 + abs(p.F)) ** 0.15


def _store(w: store.Writer, job, result, error, starts):
    if result is None and error is None:
        return  # cancelled: not stored, the next invocation runs it
    if job["fn"] is run_point:
        (j, i, si), = job["cells"]
        rec = result if error is None else {"regime": "failed", "reason": f"task failed: {error}"}
        w.write(j, i, si, rec)
        return
    for (j, i, si), k in zip(job["cells"], job["index"]):
        d = starts[si]
        if error is not None:
            rec = {"regime": "failed", "reason": f"sweep task failed: {error}"}
        else:
            rec = result[d][k]
        w.write(j, i, si, rec)


def _describe(job, result) -> str:
    if job["fn"] is run_point:
        return (f"{result['regime']}" + (f" ({result['reason']})" if result["regime"] in ("other", "failed") else "")
                + (f", {result['stability']}" if "stability" in result else ""))
    return "; ".join(f"{d}: " + " ".join(r["regime"] for r in recs) for d, recs in result.items() if d != "warnings")


# --------------------------------------------------------------------------- reading the atlas
def map_table(ds) -> str:
    """The regimes per grid cell, one row per y value, '/'-joined over the starts; '*' marks coexistence.

    A refined atlas (:mod:`hmfreduced.studies.refine`) is shown on its given grid (level 0), with a line on the
    points of the finer levels (the figures draw them all).

    Parameters
    ----------
    ds : xarray.Dataset

    Returns
    -------
    str
    """
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    starts = [str(s) for s in ds["start"].values]
    corner = yn + " \\ " + xn
    level = np.asarray(ds["level"].values) if "level" in ds else np.zeros((ds.sizes[yn], ds.sizes[xn]), "i1")
    rows, cols = np.nonzero((level == 0).any(axis=1))[0], np.nonzero((level == 0).any(axis=0))[0]
    lines = [f"regimes from the starts {'/'.join(starts)} ('*': states coexist, '-': not run)",
             f"{corner:>14s} " + " ".join(f"{float(ds[xn].values[i]):>11.4g}" for i in cols)]
    for j in rows:
        cells = []
        for i in cols:
            r = str(ds["regimes_reached"].values[j, i])
            cells.append(("*" if int(ds["coexist"].values[j, i]) == 1 else "") + r)
        lines.append(f"{float(ds[yn].values[j]):>14.4g} " + " ".join(f"{c:>11s}" for c in cells))
    if level.max() > 0:
        lines.append(f"refined: {int((level > 0).sum())} more points at levels 1-{int(level.max())} on the "
                     f"{level.shape[0]} x {level.shape[1]} grid (counts below include them)")
    st = np.asarray(ds["status"].values)
    reg = np.asarray(ds["regime"].values, dtype=object)
    counts = {r: int(np.sum((reg == r) & (st == STATUS_DONE))) for r in ("1a", "1b", "2", "other")}
    counts["failed"] = int(np.sum(st == STATUS_FAILED))
    counts["not run"] = int(np.sum(st == STATUS_NOT_RUN))
    lines.append("counts: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return "\n".join(lines)


def _found(ds, regime: str, max_err: float | None = None, source: str = "paper") -> np.ndarray:
    """(ny, nx) bool: some start reached ``regime`` (with |error of w_1^Omega| <= max_err if given)."""
    reg = np.asarray(ds["regime"].values, dtype=object) == regime
    ok = reg & (np.asarray(ds["status"].values) == STATUS_DONE)
    if max_err is not None:
        e = np.abs(np.asarray(ds["err_w1_Omega"].sel(source=source).values))
        ok &= np.nan_to_num(e, nan=np.inf) <= max_err
    return ok.any(axis=-1)


def boundary_table(ds, source: str = "paper") -> list[dict]:
    """How well each a-priori condition predicts where its regime is found numerically (any start).

    One row per condition of :func:`hmfreduced.harmonic.conditions` that varies over the plane:
    'holds' (points where it holds), 'precision' (fraction of those where the regime is found),
    'recall' (fraction of the regime's points where it holds), 'agreement' (fraction of all points
    where 'holds' equals 'found'), and 'relax_10' / 'relax_1' (largest ratio/threshold among the
    points where the regime is found with w_1^Omega of the closed form within 10 % / 1 %: a value
    above 1 means the condition can be relaxed at least that far on this grid). Conditions constant
    over the plane are returned with 'constant' set. A refined atlas counts every point of its finest grid, those
    never run with the nearest point's values (:func:`hmfreduced.studies.refine.filled`).

    Parameters
    ----------
    ds : xarray.Dataset
    source : str
        The closed forms' source of the 'relax' columns.

    Returns
    -------
    list of dict
    """
    ds = refine.filled(ds)
    rows = []
    ratio = np.asarray(ds["cond_ratio"].values)
    holds = np.asarray(ds["cond_holds"].values).astype(bool)
    n_all = ratio.shape[0] * ratio.shape[1]
    for c, name in enumerate(ds["condition"].values):
        name = str(name)
        regime, cname = name.split(": ", 1)
        r = ratio[..., c]
        thr = float(ds["cond_threshold"].values[c])
        found = _found(ds, regime)
        fin = r[np.isfinite(r)]
        row = {"regime": regime, "condition": cname, "threshold": thr, "n_points": n_all}
        if fin.size and np.allclose(fin, fin[0], rtol=1e-9) and fin.size == n_all:
            row.update(constant=True, ratio=float(fin[0]), holds=int(holds[..., c].sum()))
            rows.append(row)
            continue
        h = holds[..., c]
        row.update(constant=False, holds=int(h.sum()), found=int(found.sum()),
                   precision=float((h & found).sum() / h.sum()) if h.sum() else math.nan,
                   recall=float((h & found).sum() / found.sum()) if found.sum() else math.nan,
                   agreement=float((h == found).sum() / n_all))
        for tag, e in (("relax_10", 0.1), ("relax_1", 0.01)):
            good = _found(ds, regime, e, source)
            vals = r[good & np.isfinite(r)] / thr
            row[tag] = float(vals.max()) if vals.size else math.nan
        rows.append(row)
    return rows


def boundary_markdown(ds, source: str = "paper") -> str:
    """:func:`boundary_table` as a markdown table (varying conditions), plus a line for the constant ones.

    Parameters
    ----------
    ds : xarray.Dataset
    source : str
        The closed forms' source for the 10 % / 1 % columns.

    Returns
    -------
    str
    """
    rows = boundary_table(ds, source)
    def f(v, spec):
        return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)
    out = ["| regime | condition | threshold | holds at | regime found where it holds | holds where regime found "
           "| agreement | max ratio/threshold, w_1^Omega within 10 % | within 1 % |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    const = []
    for r in rows:
        if r["constant"]:
            const.append(f"{r['regime']}: {r['condition']} = {r['ratio']:.3g} ({'holds' if r['holds'] else 'fails'})")
            continue
        condition = r["condition"].replace("|", r"\|")      # "max|eps_n|": a '|' ends a cell unless escaped
        out.append(f"| {r['regime']} | {condition} | {r['threshold']:g} | {r['holds']}/{r['n_points']} | "
                   f"{f(r['precision'], '.0%')} | {f(r['recall'], '.0%')} | {f(r['agreement'], '.0%')} | "
                   f"{f(r['relax_10'], '.3g')} | {f(r['relax_1'], '.3g')} |")
    if const:
        out.append("")
        out.append("Constant over the plane: " + "; ".join(dict.fromkeys(const)) + ".")
    return "\n".join(out)


