"""The atlas: regimes and closed-form validity on a grid of two parameters, from several starts.

For every point of a grid of two axes (any two of :data:`hmfreduced.sweep.AXES`: F, K or Kbar,
gamma1, gamma_mean, sigma_gamma, N) and every *start* the full model, Eqs. (mot1)/(motn), is run and
recorded by :func:`hmfreduced.sweep.point_record`: the regime reached with the classifier's evidence,
the frequencies, w_1^Omega, w_1^Gamma, w_1^F, the Omega-set rates' RMS, the amplitudes (A, nu; a_1,
r in regime 2; eta, Phi in 1a) and the relative error of every closed form (every source of
``harmonic.SOURCES``) of the regime reached. Starts (:data:`STARTS`):

* ``rest`` and ``corotating``: each point on its own (all phases 0; velocities 0 or 1);
* ``given``: each point from the ``initial`` state array;
* ``up`` and ``down``: the two branches of one adiabatic sweep along ``sweep_axis`` per value of the
  other axis (:func:`hmfreduced.sweep.sweep_history`: up from ``initial``, then down from where up
  ended; a sweep is one task, its points sequential by nature).

Points where starts reach different regimes are marked (``coexist``), as are the 'other' states
with the classifier's reason. The a-priori conditions of :func:`hmfreduced.harmonic.conditions`
are stored at every point (``cond_ratio``, ``cond_holds``); :func:`boundary_table` measures how well
each predicts where its regime is found, and the figures draw them as curves.

Storage: an xarray Dataset in a zarr store (format 2, consolidated metadata), dimensions (y axis,
x axis, ``start``) plus ``oscillator`` and ``source`` where needed; parameters, settings, the package
version and the arguments' key are attributes. The store is created complete (every point "not run")
and then written point by point by the one process that runs the command: one chunk per grid cell,
zarr replaces each chunk file atomically, and a point's ``status`` is written after its data, so an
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

import hashlib
import json
import logging
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from .options import RunOptions
from .params import Params
from .sweep import (
    _axis_attrs,
    _run_with_record,
    check_axes,
    dataset_attrs,
    empty_dataset,
    point_params,
    record_arrays,
    sweep_history,
)

__all__ = ["STARTS", "atlas", "run_point", "run_sweep_line", "open_atlas", "summarize", "boundary_table",
           "boundary_markdown", "map_table", "plot_regime_map", "plot_validity_map", "plot_hysteresis",
           "SCHEDULER_TIMEOUT"]

STARTS = ("rest", "corotating", "given", "up", "down")
DEFAULT_STARTS = ("rest", "corotating", "up", "down")
POINT_STARTS = ("rest", "corotating", "given")
SWEEP_STARTS = ("up", "down")
#: seconds to wait for a scheduler given by address before calling it unreachable
SCHEDULER_TIMEOUT = 5.0
STATUS_NOT_RUN, STATUS_DONE, STATUS_FAILED = 0, 1, 2
ZARR_FORMAT = 2   # consolidated metadata is part of the format-2 specification (format 3 warns)


# --------------------------------------------------------------------------- tasks
def _options_dict(opts: RunOptions) -> dict:
    d = opts.to_dict()
    for k in ("initial", "progress", "checkpoint", "t0"):
        d.pop(k, None)
    return d


def _initial(spec_initial):
    return spec_initial if isinstance(spec_initial, str) else np.asarray(spec_initial, dtype=float)


def run_point(spec: dict) -> dict:
    """Task: one grid point from one start. ``spec``: {"base": Params.to_dict(), "values": {axis: value},
    "options": RunOptions fields, "initial": 'rest' | 'corotating' | list of 2N floats}. Returns the record."""
    base = Params.from_dict(spec["base"])
    try:
        p = point_params(base, **spec["values"])
        opts = RunOptions(**spec["options"], initial=_initial(spec["initial"]))
    except ValueError as exc:
        return {"regime": "failed", "reason": f"ValueError: {exc}", "N": base.N}
    return _run_with_record(p, opts)[1]


def run_sweep_line(spec: dict) -> dict:
    """Task: one adiabatic history along ``spec['axis']`` at ``spec['fixed']``: {"up": [records], "down": [records]}."""
    base = Params.from_dict(spec["base"])
    opts = RunOptions(**spec["options"], initial=_initial(spec["initial"]))
    return sweep_history(base, spec["axis"], spec["values"], directions=("up", "down"), options=opts,
                         fixed=spec["fixed"])


# --------------------------------------------------------------------------- the engine
def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _connect(client, scheduler, workers):
    """(client, owned objects to close) for an existing client, a scheduler address or a new LocalCluster."""
    if client is not None:
        return client, []
    from distributed import Client

    if scheduler is not None:
        try:
            c = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except Exception as exc:  # OSError/TimeoutError when unreachable, ValueError/TypeError on a bad address
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"cannot reach the dask scheduler at {scheduler!r} within {SCHEDULER_TIMEOUT:g} s "
                             f"({msg})") from None
        return c, [c]
    n = _cores() if not workers else int(workers)
    if n < 1:
        raise ValueError(f"workers must be >= 1, got {n}")
    cluster = local_cluster(n)
    c = Client(cluster)
    return c, [c, cluster]


# The settings of the LocalCluster the atlas starts itself: its tasks are seconds of compiled code, so
# the monitors that dask runs between them at 10-100 ms intervals (the workers' statistical profiler,
# the event-loop tick, the nannies' memory monitor, the system monitor) only take CPU from them: an idle
# cluster of 2 workers used 13 % of a core with dask's defaults, 2 % with these (bench/README.md).
# The memory limit is still enforced, checked every second instead of every 0.1 s.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


def _close(objs, hurry: bool) -> None:
    """Close the client and the cluster the atlas started. ``hurry`` (an interruption or an error):
    the nannies stop their workers at once (0.5 s for a worker to stop, then killed) instead of
    waiting 4 s for the tasks in flight, whose results would be dropped anyway."""
    from distributed import SpecCluster

    for o in objs:
        if hurry and isinstance(o, SpecCluster):       # the LocalCluster (never a user's cluster: not in objs)
            try:
                o.sync(_stop_nannies, list(o.workers.values()))
            except Exception:   # noqa: BLE001 -- the ordinary close below still runs
                pass
        o.close()


async def _stop_nannies(nannies):
    import asyncio
    await asyncio.gather(*(n.close(timeout=0.5, reason="atlas-stopped") for n in nannies), return_exceptions=True)


def local_cluster(n_workers: int, silence_logs=logging.ERROR):
    """The ``distributed.LocalCluster`` of ``n_workers`` single-threaded worker processes on 127.0.0.1
    that the atlas starts when it is given no client or scheduler (:data:`LOCAL_CLUSTER_CONFIG`)."""
    import dask
    from distributed import LocalCluster

    # set while the scheduler and the nannies start (they read it then), and given to the nannies for
    # every worker process they start: a nanny otherwise restarts a killed worker with the settings of
    # the moment (its copy of dask's configuration shares the nested dictionaries that the context restores)
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                            dashboard_address="127.0.0.1:0", silence_logs=silence_logs,
                            config=dict(LOCAL_CLUSTER_CONFIG))


class _Serial:
    """Runs the tasks in this process, in submission order (the reference of the distributed runs)."""

    def submit(self, jobs):
        self.jobs = list(jobs)
        return self

    def run(self):
        for job in self.jobs:
            fn, spec = job["fn"], job["spec"]
            try:
                yield job, fn(spec), None
            except Exception as exc:  # recorded as failed, exactly as a task error on a cluster
                yield job, None, f"{type(exc).__name__}: {exc}"

    def cancel(self):
        self.jobs = []


class _Distributed:
    """The tasks on a dask.distributed cluster: submitted at once (``submit``, so that they run while the
    client still prepares the store), gathered as they complete (``run``); ``cancel`` drops what is left
    (the atlas calls it on every exit)."""

    def __init__(self, client):
        self.client, self.futs = client, {}

    def submit(self, jobs):
        for job in jobs:
            f = self.client.submit(job["fn"], job["spec"], key=job["key"], retries=1, pure=False,
                                   priority=job.get("priority", 0))
            self.futs[f] = job
        return self

    def run(self):
        from distributed import as_completed

        for fut in as_completed(list(self.futs)):
            job = self.futs.pop(fut)
            if fut.status == "finished":
                yield job, fut.result(), None
            elif fut.status == "error":
                exc = fut.exception()
                yield job, None, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            else:  # cancelled (e.g. the scheduler went away): left not run, for the next invocation
                yield job, None, None

    def cancel(self):
        for fut in self.futs:
            fut.cancel()
        self.futs = {}


# --------------------------------------------------------------------------- the store
def _spec(base, x, y, starts, sweep_axis, initial, opts) -> dict:
    from . import __version__
    init = initial if isinstance(initial, str) else np.asarray(initial, float).tolist()
    return {"base": base.to_dict(), "x": [x[0], [float(v) for v in x[1]]], "y": [y[0], [float(v) for v in y[1]]],
            "starts": list(starts), "sweep_axis": sweep_axis, "initial": init, "options": _options_dict(opts),
            "hmfreduced_version": __version__}


def _key(spec: dict) -> str:
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def _is_log(v) -> bool:
    v = np.asarray(v, float)
    if v.size < 3 or np.any(v <= 0):
        return False
    d = np.diff(np.log(v))
    return bool(np.allclose(d, d[0], rtol=1e-6))


def _conditions_grid(base, xn, xv, yn, yv):
    """Condition names, thresholds, strictness, and ratios (len(yv), len(xv), n_cond) of harmonic.conditions."""
    from . import harmonic

    names, thr, strict = [], [], []
    ratios = {}
    for j, yy in enumerate(yv):
        for i, xx in enumerate(xv):
            p = point_params(base, **{xn: xx, yn: yy})
            for reg in harmonic.REGIMES:
                for cname, c in harmonic.conditions(p, reg).items():
                    key = f"{reg}: {cname}"
                    if key not in ratios:
                        names.append(key)
                        thr.append(c["threshold"])
                        # strict "<" conditions carry LESS and a meaning with a single "<"
                        strict.append(bool(c["threshold"] == harmonic.LESS and cname in ("<gamma>/k", "Gamma/F")))
                        ratios[key] = np.full((len(yv), len(xv)), np.nan)
                    ratios[key][j, i] = c["ratio"]
    return names, np.array(thr), np.array(strict), np.stack([ratios[n] for n in names], axis=-1)


def _template(base, x, y, starts, spec, key, opts):
    from . import harmonic

    (xn, xv), (yn, yv) = x, y
    n_osc = max(point_params(base, **{xn: xx, yn: yy}).N for xx in (min(xv), max(xv)) for yy in (min(yv), max(yv)))
    ds = empty_dataset({yn: np.asarray(yv, float), xn: np.asarray(xv, float),
                        "start": np.array(starts, dtype=object)}, n_osc)
    ds[xn].attrs.update(_axis_attrs(xn))
    ds[yn].attrs.update(_axis_attrs(yn))
    ds["start"].attrs["long_name"] = ("initial condition: rest, corotating, given (the initial array), "
                                      "up/down (branches of an adiabatic sweep along the sweep axis)")
    shape2 = (len(yv), len(xv))
    ds["status"] = ((yn, xn, "start"), np.full(shape2 + (len(starts),), STATUS_NOT_RUN, "i1"),
                    {"long_name": "point status", "flag_values": np.array([0, 1, 2], "i1"),
                     "flag_meanings": "not_run done failed"})
    ds["coexist"] = ((yn, xn), np.full(shape2, -1, "i1"),
                     {"long_name": "1 where the starts reach different regimes, 0 where they agree, -1 unknown"})
    ds["regimes_reached"] = ((yn, xn), np.full(shape2, "", dtype=object),
                             {"long_name": "the regimes the starts reached, '/'-separated in the order of start"})
    names, thr, strict, ratios = _conditions_grid(base, xn, xv, yn, yv)
    ds = ds.assign_coords(condition=("condition", np.array(names, dtype=object),
                                     {"long_name": "a-priori condition of harmonic.conditions, 'regime: name'"}))
    ds["cond_threshold"] = (("condition",), thr, {"long_name": "the condition holds when ratio <= threshold "
                                                  "(< for strict conditions)"})
    ds["cond_strict"] = (("condition",), strict.astype("i1"), {"long_name": "1: strict inequality"})
    ds["cond_ratio"] = ((yn, xn, "condition"), ratios, {"long_name": "the condition's ratio (harmonic.conditions)"})
    holds = np.where(strict, ratios < thr, ratios <= thr) & np.isfinite(ratios)
    ds["cond_holds"] = ((yn, xn, "condition"), holds.astype("i1"), {"long_name": "1 where the condition holds"})
    ds.attrs.update(dataset_attrs(base, opts))
    ds.attrs.update({"title": f"hmfreduced atlas over ({yn}, {xn}) (Sosa & Zanette, PRE 102, 2020, Eqs. mot1/motn)",
                     "x_axis": xn, "y_axis": yn, "x_log": int(_is_log(xv)), "y_log": int(_is_log(yv)),
                     "starts": ",".join(starts), "sweep_axis": spec["sweep_axis"],
                     "initial": json.dumps(spec["initial"]), "atlas_key": key, "atlas_spec": json.dumps(spec),
                     "MUCH_LESS": harmonic.MUCH_LESS})
    return ds


def _encoding(ds, yn, xn):
    """One chunk per grid point (a point's write touches only its own chunk files), uncompressed: the
    chunks hold 1-200 numbers, which no compressor shrinks, and the codec costs the client ~15 % of a
    point's write and ~30 % of the final load (measured)."""
    enc = {}
    for k, v in ds.data_vars.items():
        if v.dims[:2] == (yn, xn):
            enc[k] = {"chunks": tuple(1 if d in (yn, xn) else ds.sizes[d] for d in v.dims), "compressors": None}
    return enc


def _create(out: Path, ds, yn, xn):
    """Write the complete not-run store to a temporary folder beside ``out`` and rename it into place."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=out.name + ".", suffix=".tmp"))
    try:
        ds.to_zarr(tmp / "store.zarr", mode="w-", encoding=_encoding(ds, yn, xn), consolidated=True,
                   zarr_format=ZARR_FORMAT)
        os.replace(tmp / "store.zarr", out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def open_atlas(path):
    """``xarray.open_zarr`` of an atlas store (lazy); ValueError (one line) if it is not one."""
    import xarray as xr

    path = Path(path)
    try:
        ds = xr.open_zarr(path)
    except Exception as exc:  # not a zarr store at all
        raise ValueError(f"{path} is not an atlas store ({type(exc).__name__})") from None
    if "atlas_key" not in ds.attrs:
        raise ValueError(f"{path} is not an atlas store (no atlas_key attribute)")
    return ds


class _Writer:
    """Writes points into the store: data first, the status last (one process writes)."""

    def __init__(self, out: Path):
        import zarr

        self.g = zarr.open_group(str(out), mode="r+", zarr_format=ZARR_FORMAT)
        self.n_osc = self.g["oscillator"].shape[0]
        self.names = [k for k in record_arrays({"regime": "failed"}, self.n_osc)]
        self._arrays = {}     # opened once: opening an array reads its metadata from disk

    def _array(self, name):
        if name not in self._arrays:
            self._arrays[name] = self.g[name]
        return self._arrays[name]

    def write(self, j, i, s, rec):
        """The point's ~55 arrays written concurrently (one round trip of zarr's event loop, not 55:
        ~3x faster, and the client shares the cores with the workers), then its status."""
        import asyncio

        arrays = [(self._array(k), v) for k, v in record_arrays(rec, self.n_osc).items()]
        try:
            from zarr.core.sync import sync
            items = [(a._async_array, v) for a, v in arrays]      # zarr 3's asynchronous arrays
        except (ImportError, AttributeError):                     # another zarr: one at a time
            for a, v in arrays:
                a[j, i, s] = v
        else:
            async def data():
                await asyncio.gather(*(a.setitem((j, i, s), v) for a, v in items))

            sync(data())
        self._array("status")[j, i, s] = STATUS_FAILED if rec["regime"] == "failed" else STATUS_DONE

    def status(self):
        return np.asarray(self.g["status"][...])

    def regimes(self):
        return np.asarray(self.g["regime"][...], dtype=object)


def summarize(regimes: np.ndarray, status: np.ndarray):
    """(coexist, regimes_reached) over the grid from per-start regimes and statuses, shape (ny, nx, n_start)."""
    ny, nx, _ = regimes.shape
    co = np.full((ny, nx), -1, "i1")
    reached = np.full((ny, nx), "", dtype=object)
    for j in range(ny):
        for i in range(nx):
            done = [str(r) for r, st in zip(regimes[j, i], status[j, i]) if st == STATUS_DONE]
            reached[j, i] = "/".join(str(r) if st == STATUS_DONE else "-" for r, st in zip(regimes[j, i], status[j, i]))
            if len(done) >= 2:
                co[j, i] = int(len(set(done)) > 1)
            elif len(done) == 1 and len(done) == regimes.shape[2]:
                co[j, i] = 0
    return co, reached


# --------------------------------------------------------------------------- the atlas
def atlas(base: Params, x, y, *, out, starts=DEFAULT_STARTS, sweep_axis: str = "x", initial="rest",
          options: RunOptions | None = None, client=None, scheduler: str | None = None, workers: int | None = None,
          progress: bool = False, on_event=None):
    """Run (or resume) the atlas of ``base`` over the axes ``x`` = (name, values) and ``y`` into the zarr store ``out``.

    Parameters
    ----------
    base : Params
        The parameters the axes modify (:func:`hmfreduced.sweep.point_params`).
    x, y : (str, array_like)
        Axis names (two different ones of :data:`hmfreduced.sweep.AXES`) and increasing values.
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
        A tqdm bar on stderr (when it is a terminal).
    on_event : callable, optional
        Receives one line per stored task (and at the start).

    Returns
    -------
    xarray.Dataset
        The store's contents, loaded.
    """
    import xarray as xr

    (xn, xv), (yn, yv) = x, y
    xv, yv = np.asarray(xv, float), np.asarray(yv, float)
    check_axes(base, [(xn, xv), (yn, yv)])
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
    opts = RunOptions.build(options, initial="rest", progress=False, checkpoint=None, t0=None)
    RunOptions.build(opts, initial=_initial(initial))  # checks an initial array's form
    spec = _spec(base, (xn, xv), (yn, yv), starts, sname, initial, opts)
    key = _key(spec)
    out = Path(out)
    lock = _lock_store(out)
    try:
        say = on_event or (lambda line: None)
        exists = out.exists()
        if exists:
            try:
                old = open_atlas(out).attrs.get("atlas_key")
            except ValueError:
                old = None
            if old != key:
                raise ValueError(f"{out} exists and holds another atlas (other arguments); give another --out, or the "
                                 f"same arguments to resume")
            status = _Writer(out).status()
        else:
            status = np.zeros((len(yv), len(xv), len(starts)), "i1")
        jobs = _jobs(spec, key, status, starts, (xn, xv), (yn, yv), sname)
        n_points = int(sum(len(j["cells"]) for j in jobs))
        engine_objs, bar, engine = [], None, _Serial().submit(jobs)
        try:
            # connect first: an unreachable scheduler is refused before anything is written
            if jobs and client != "serial":
                c, engine_objs = _connect(client, scheduler, workers)
                engine = _Distributed(c).submit(jobs)   # the workers start while the store is created
            if not exists:
                _create(out, _template(base, (xn, xv), (yn, yv), starts, spec, key, opts), yn, xn)
            w = _Writer(out)
            say(f"atlas {yn} x {xn} x start: {n_points} of {status.size} points to run in {len(jobs)} tasks")
            try:
                if jobs:
                    if progress and sys.stderr.isatty():
                        from tqdm import tqdm
                        bar = tqdm(total=n_points, unit="point", desc="atlas", file=sys.stderr)
                    for job, result, error in engine.run():
                        _store(w, job, result, error, starts)
                        if bar is not None:
                            bar.update(len(job["cells"]))
                        say(f"stored {job['label']}: " + (error if error is not None else
                                                           "cancelled, not stored" if result is None else
                                                           _describe(job, result)))
            finally:
                co, reached = summarize(w.regimes(), w.status())
                w.g["coexist"][...] = co
                w.g["regimes_reached"][...] = reached
        finally:
            engine.cancel()     # what did not run (an interruption, or the store could not be made)
            if bar is not None:
                bar.close()
            _close(engine_objs, hurry=sys.exc_info()[0] is not None)
        return xr.open_zarr(out, chunks=None).load()     # without dask: the same data, ~3x faster to load
    finally:
        lock.close()      # releases the lock


def _lock_store(out: Path):
    """An exclusive lock on ``out`` (a sibling file ``out.lock``), held for the whole run: a second
    atlas on the same store is refused instead of duplicating work and losing updates."""
    import fcntl

    path = out.with_name(out.name + ".lock")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(path, "a")
    except OSError as exc:
        raise ValueError(f"cannot create the lock file {path}: {exc.strerror}") from None
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        raise ValueError(f"another process is writing {out} (it holds {path}); wait for it to finish, or give "
                         f"another --out") from None
    return fh


def _jobs(spec, key, status, starts, x, y, sname):
    (xn, xv), (yn, yv) = x, y
    jobs = []
    todo = status != STATUS_DONE
    base = spec["base"]
    for si, s in enumerate(starts):
        if s not in POINT_STARTS:
            continue
        init = spec["initial"] if s == "given" else s
        for j in range(len(yv)):
            for i in range(len(xv)):
                if todo[j, i, si]:
                    jobs.append({"fn": run_point, "key": f"atlas-{key[:16]}-point-{j}-{i}-{s}",
                                 "label": f"{yn}={yv[j]:.4g} {xn}={xv[i]:.4g} from {s}", "cells": [(j, i, si)],
                                 "spec": {"base": base, "values": {xn: float(xv[i]), yn: float(yv[j])},
                                          "options": spec["options"], "initial": init}})
    sweep_idx = [starts.index(s) for s in SWEEP_STARTS if s in starts]
    if sweep_idx:
        along, other = ((xn, xv), (yn, yv)) if sname == xn else ((yn, yv), (xn, xv))
        for m in range(len(other[1])):
            cells = []
            for n in range(len(along[1])):
                j, i = (m, n) if sname == xn else (n, m)
                cells += [(j, i, si) for si in sweep_idx]
            if any(todo[c] for c in cells):
                jobs.append({"fn": run_sweep_line, "key": f"atlas-{key[:16]}-sweep-{m}",
                             "label": f"sweep along {along[0]} at {other[0]}={other[1][m]:.4g}", "cells": cells,
                             "spec": {"base": base, "axis": along[0], "values": [float(v) for v in along[1]],
                                      "fixed": {other[0]: float(other[1][m])}, "options": spec["options"],
                                      "initial": spec["initial"]}, "along_x": sname == xn})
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


def _store(w: _Writer, job, result, error, starts):
    if result is None and error is None:
        return  # cancelled: not stored, the next invocation runs it
    if job["fn"] is run_point:
        (j, i, si), = job["cells"]
        rec = result if error is None else {"regime": "failed", "reason": f"task failed: {error}"}
        w.write(j, i, si, rec)
        return
    for (j, i, si) in job["cells"]:
        d = starts[si]
        if error is not None:
            rec = {"regime": "failed", "reason": f"sweep task failed: {error}"}
        else:
            rec = result[d][i if job["along_x"] else j]
        w.write(j, i, si, rec)


def _describe(job, result) -> str:
    if job["fn"] is run_point:
        return f"{result['regime']}" + (f" ({result['reason']})" if result["regime"] in ("other", "failed") else "")
    return "; ".join(f"{d}: " + " ".join(r["regime"] for r in recs) for d, recs in result.items())


# --------------------------------------------------------------------------- reading the atlas
def map_table(ds) -> str:
    """The regimes per grid cell, one row per y value, '/'-joined over the starts; '*' marks coexistence."""
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    starts = [str(s) for s in ds["start"].values]
    corner = yn + " \\ " + xn
    lines = [f"regimes from the starts {'/'.join(starts)} ('*': states coexist, '-': not run)",
             f"{corner:>14s} " + " ".join(f"{float(v):>11.4g}" for v in ds[xn].values)]
    for j, yv in enumerate(ds[yn].values):
        cells = []
        for i in range(ds.sizes[xn]):
            r = str(ds["regimes_reached"].values[j, i])
            cells.append(("*" if int(ds["coexist"].values[j, i]) == 1 else "") + r)
        lines.append(f"{float(yv):>14.4g} " + " ".join(f"{c:>11s}" for c in cells))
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
    over the plane are returned with 'constant' set.
    """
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
    """:func:`boundary_table` as a markdown table (varying conditions), plus a line for the constant ones."""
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
        out.append(f"| {r['regime']} | {r['condition']} | {r['threshold']:g} | {r['holds']}/{r['n_points']} | "
                   f"{f(r['precision'], '.0%')} | {f(r['recall'], '.0%')} | {f(r['agreement'], '.0%')} | "
                   f"{f(r['relax_10'], '.3g')} | {f(r['relax_1'], '.3g')} |")
    if const:
        out.append("")
        out.append("Constant over the plane: " + "; ".join(dict.fromkeys(const)) + ".")
    return "\n".join(out)


# --------------------------------------------------------------------------- figures
REGIME_COLORS = {"1a": "#1b9e77", "1b": "#7570b3", "2": "#d95f02", "other": "#e7298a", "failed": "#444444",
                 "": "#ffffff"}
# the analytic boundaries drawn: (regime, condition, line style, label)
BOUNDARY_LINES = (
    ("1a", "<gamma>/k", "-", "(reg1a) <gamma> = k"),
    ("1a", "Gamma/F", "--", "F = Gamma"),
    ("1b", "Kbar/F", ":", "(reg1) F = 10 Kbar"),
    ("1b", "gamma1/F", "-.", "(reg1) F = 10 gamma_1"),
    ("1b", "k/<gamma>", (0, (5, 1, 1, 1)), "(reg1b) k = <gamma>/10"),
    ("2", "F/Kbar", (0, (3, 1, 1, 1, 1, 1)), "regime 2: F = Kbar/10"),
    ("2", "F/gamma1", (0, (3, 3)), "regime 2: F = gamma_1/10"),
)


def _edges(v, log):
    v = np.asarray(v, float)
    if v.size == 1:
        return np.array([v[0] / 1.5, v[0] * 1.5]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    if log:
        lv = np.log(v)
        m = (lv[1:] + lv[:-1]) / 2
        return np.exp(np.concatenate([[2 * lv[0] - m[0]], m, [2 * lv[-1] - m[-1]]]))
    m = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - m[0]], m, [2 * v[-1] - m[-1]]])


def _boundary_curves(ax, ds, n_fine: int = 48):
    """Draw the analytic boundaries: contours ratio = threshold of harmonic.conditions on a fine grid."""
    from . import harmonic

    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = bool(ds.attrs["x_log"]), bool(ds.attrs["y_log"])
    base = Params.from_dict(json.loads(ds.attrs["base_params"]))
    xv, yv = np.asarray(ds[xn].values, float), np.asarray(ds[yn].values, float)
    fx = np.geomspace(xv[0], xv[-1], n_fine) if xl else np.linspace(xv[0], xv[-1], n_fine)
    fy = np.geomspace(yv[0], yv[-1], n_fine) if yl else np.linspace(yv[0], yv[-1], n_fine)
    if "N" in (xn, yn):
        return []
    want = {(r, c) for r, c, _, _ in BOUNDARY_LINES}
    Z = {k: np.full((fy.size, fx.size), np.nan) for k in want}
    for j, yy in enumerate(fy):
        for i, xx in enumerate(fx):
            p = point_params(base, **{xn: xx, yn: yy})
            for reg in {r for r, _ in want}:
                cs = harmonic.conditions(p, reg)
                for (r, c) in want:
                    if r == reg and c in cs:
                        Z[(r, c)][j, i] = cs[c]["ratio"] / cs[c]["threshold"]
    handles = []
    import matplotlib.lines as mlines
    for r, c, ls, label in BOUNDARY_LINES:
        z = Z[(r, c)]
        if not np.all(np.isfinite(z)) or np.nanmin(z) >= 1 or np.nanmax(z) <= 1:
            continue  # constant or not crossing the plane
        ax.contour(fx, fy, np.log(z), levels=[0.0], colors="k", linestyles=[ls], linewidths=1.2)
        handles.append(mlines.Line2D([], [], color="k", linestyle=ls, label=label))
    return handles


def _setup_axes(ax, ds):
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    if ds.attrs["x_log"]:
        ax.set_xscale("log")
    if ds.attrs["y_log"]:
        ax.set_yscale("log")
    ax.set_xlabel(xn)
    ax.set_ylabel(yn)


def plot_regime_map(ds, path=None, *, boundaries: bool = True):
    """Regime map: each cell split into one strip per start (left to right in the order of ``start``),
    coloured by the regime reached; hatched where the starts reach different regimes; the analytic
    boundaries of :data:`BOUNDARY_LINES` as lines. Returns the figure (saved to ``path`` if given)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.patches as mpatches
    import matplotlib.pyplot as plt

    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = bool(ds.attrs["x_log"]), bool(ds.attrs["y_log"])
    xe, ye = _edges(ds[xn].values, xl), _edges(ds[yn].values, yl)
    starts = [str(s) for s in ds["start"].values]
    reg = np.asarray(ds["regime"].values, dtype=object)
    st = np.asarray(ds["status"].values)
    fig, ax = plt.subplots(figsize=(8.5, 6.0))
    ns = len(starts)
    for j in range(ye.size - 1):
        for i in range(xe.size - 1):
            x0, x1 = xe[i], xe[i + 1]
            for s in range(ns):
                if xl:
                    a = np.exp(np.log(x0) + (np.log(x1) - np.log(x0)) * s / ns)
                    b = np.exp(np.log(x0) + (np.log(x1) - np.log(x0)) * (s + 1) / ns)
                else:
                    a, b = x0 + (x1 - x0) * s / ns, x0 + (x1 - x0) * (s + 1) / ns
                r = str(reg[j, i, s]) if st[j, i, s] != STATUS_NOT_RUN else ""
                ax.add_patch(mpatches.Rectangle((a, ye[j]), b - a, ye[j + 1] - ye[j], facecolor=REGIME_COLORS.get(r, "w"),
                                                edgecolor="none"))
            if int(ds["coexist"].values[j, i]) == 1:
                ax.add_patch(mpatches.Rectangle((x0, ye[j]), x1 - x0, ye[j + 1] - ye[j], facecolor="none",
                                                edgecolor="k", hatch="///", linewidth=0.8))
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    _setup_axes(ax, ds)
    handles = [mpatches.Patch(color=REGIME_COLORS[r], label=f"regime {r}" if r != "other" else "other (mixed / "
                              "not stationary)") for r in ("1a", "1b", "2", "other")]
    if np.any(st == STATUS_FAILED):
        handles.append(mpatches.Patch(color=REGIME_COLORS["failed"], label="failed"))
    handles.append(mpatches.Patch(facecolor="none", edgecolor="k", hatch="///", label="states coexist"))
    if boundaries:
        handles += _boundary_curves(ax, ds)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    p = json.loads(ds.attrs["base_params"])
    ax.set_title(f"Numerical regime, N = {p['N']}, <gamma> = {p['gamma_mean']:.3g}, gamma_1 = {p['gamma_1']:.3g}\n"
                 f"strips per cell, left to right: {', '.join(starts)}", fontsize=9)
    fig.tight_layout()
    if path is not None:
        _save_fig(fig, path)
    return fig


def _omega_set_error(ds, source):
    e = [np.abs(np.asarray(ds[f"err_wn_{k}"].sel(source=source).values)) for k in ("Omega", "Gamma", "F")]
    return np.max(np.stack(e), axis=0)


def plot_validity_map(ds, path=None, *, start: str = "rest"):
    """Validity map: the closed forms' error for w_1^Omega and the Omega-set rates (max over w_n^Omega,
    w_n^Gamma, w_n^F of the RMS error) of the regime reached from ``start``, per source (rows),
    in filled bands bounded at 0.1 %, 1 %, 10 % and 100 %; the regime reached is written in each cell."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.colors as mcolors
    import matplotlib.pyplot as plt

    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = bool(ds.attrs["x_log"]), bool(ds.attrs["y_log"])
    xv, yv = np.asarray(ds[xn].values, float), np.asarray(ds[yn].values, float)
    xe, ye = _edges(xv, xl), _edges(yv, yl)
    sources = [str(s) for s in ds["source"].values]
    sel = ds.sel(start=start)
    bounds = [-6, -3, -2, -1, 0, 3]
    cmap = mcolors.ListedColormap(["#1a9850", "#91cf60", "#fee08b", "#fc8d59", "#d73027"])
    norm = mcolors.BoundaryNorm(bounds, cmap.N)
    fig, axes = plt.subplots(len(sources), 2, figsize=(11, 4.2 * len(sources)), squeeze=False)
    reg = np.asarray(sel["regime"].values, dtype=object)
    for r, src in enumerate(sources):
        for c, (title, err) in enumerate((("w_1^Omega", np.abs(np.asarray(sel["err_w1_Omega"].sel(source=src).values))),
                                          ("Omega-set rates (max of the RMS errors of w_n^Omega, w_n^Gamma, w_n^F)",
                                           _omega_set_error(sel, src)))):
            ax = axes[r, c]
            le = np.log10(np.clip(err, 1e-6, 1e3))
            m = ax.pcolormesh(xe, ye, np.ma.masked_invalid(le), cmap=cmap, norm=norm)
            ax.set_facecolor("#cccccc")
            for j in range(yv.size):
                for i in range(xv.size):
                    ax.text(xv[i], yv[j], str(reg[j, i]), ha="center", va="center", fontsize=6)
            _setup_axes(ax, ds)
            ax.set_title(f"{src} closed forms:\n{title}", fontsize=8)
            cb = fig.colorbar(m, ax=ax, ticks=bounds)
            cb.ax.set_yticklabels(["1e-6", "0.1 %", "1 %", "10 %", "100 %", ">"])
    fig.suptitle(f"|relative error| of the closed forms of the regime reached from {start} "
                 f"(grey: 'other', no closed form)", fontsize=9)
    fig.tight_layout()
    if path is not None:
        _save_fig(fig, path)
    return fig


def plot_hysteresis(ds, path=None):
    """Hysteresis of a sweep Dataset: Omega-set frequency, oscillator 1's frequency and w_1^Omega against
    the swept parameter, up and down, with the hysteresis loops shaded."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .sweep import hysteresis

    axis = ds.attrs["sweep_axis"]
    x = np.asarray(ds[axis].values, float)
    h = hysteresis(ds)
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 8.0), sharex=True)
    style = {"up": dict(marker="^", color="#d95f02", linestyle="-"), "down": dict(marker="v", color="#7570b3",
                                                                                  linestyle="--")}
    for d in ds["direction"].values:
        d = str(d)
        s = ds.sel(direction=d)
        for ax, var, lab in zip(axes, ("frequency_omega", "frequency_1", "w1_Omega"),
                                ("Omega-set frequency", "oscillator 1's frequency", "w_1^Omega")):
            ax.plot(x, np.asarray(s[var].values), label=d, markersize=4, **style.get(d, {}))
            ax.set_ylabel(lab)
    for ax in axes:
        for lp in h["loops"]:
            lo, hi = lp["from"], lp["to"]
            i0, i1 = int(np.searchsorted(x, lo)), int(np.searchsorted(x, hi))
            a = x[i0 - 1] if i0 > 0 else lo
            b = x[i1 + 1] if i1 + 1 < x.size else hi
            ax.axvspan(np.sqrt(a * lo) if a > 0 and lo > 0 else lo, np.sqrt(b * hi) if b > 0 and hi > 0 else hi,
                       color="0.85", zorder=0)
    if _is_log(x):
        axes[-1].set_xscale("log")
    axes[-1].set_xlabel(axis)
    axes[0].legend(title="sweep direction", fontsize=8)
    p = json.loads(ds.attrs["base_params"])
    fixed = json.loads(ds.attrs.get("fixed", "{}"))
    fx = ", ".join(f"{k} = {v:.3g}" for k, v in fixed.items()) or f"Kbar = {p['Kbar']:.3g}"
    axes[0].set_title(f"Adiabatic sweep along {axis}: N = {p['N']}, {fx}, gamma_1 = {p['gamma_1']:.3g}, "
                      f"<gamma> = {p['gamma_mean']:.3g}\n(grey: hysteresis, up and down reach different regimes)",
                      fontsize=9)
    fig.tight_layout()
    if path is not None:
        _save_fig(fig, path)
    return fig


def _save_fig(fig, path):
    import io

    import matplotlib.pyplot as plt

    from ._io import atomic_write

    path = Path(path)
    buf = io.BytesIO()
    fmt = path.suffix.lstrip(".") or "png"
    meta = {"CreationDate": None} if fmt == "pdf" else ({"Software": None} if fmt == "png" else None)
    fig.savefig(buf, format=fmt, dpi=150, metadata=meta)
    plt.close(fig)
    atomic_write(path, lambda fh: fh.write(buf.getvalue()))

