"""The atlas's store: an xarray Dataset in a zarr store (format 2, consolidated metadata), written point by point.

Dimensions (y axis, x axis, ``start``) plus ``oscillator`` and ``source`` where needed; parameters, settings, the
package version and the arguments' key are attributes. The store is created complete (every point "not run") and
then written point by point by the one process that runs the command: one chunk per grid cell, zarr replaces each
chunk file atomically, and a point's ``status`` is written after its data, so an interruption loses at most the
points in flight. A store made with other arguments is refused; an exclusive lock (:func:`lock_store`) refuses a
second writer. ``xr.open_zarr(out)`` gives everything.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import hashlib
import json
from pathlib import Path

import numpy as np

from .. import harmonic
from .._io import atomic_dir
from .._version import __version__
from .axes import axis_attrs, is_log, point_params
from .record import dataset_attrs, empty_dataset, record_arrays

__all__ = ["spec", "key", "template", "create", "open_atlas", "Writer", "summarize", "lock_store", "options_dict",
           "STATUS_NOT_RUN", "STATUS_DONE", "STATUS_FAILED", "ZARR_FORMAT"]

STATUS_NOT_RUN, STATUS_DONE, STATUS_FAILED = 0, 1, 2
ZARR_FORMAT = 2   # consolidated metadata is part of the format-2 specification (format 3 warns)
# How the up/down starts are computed: part of a store's key, so that a store whose sweeps jumped between points
# (before issue 20) is not resumed with ramped ones
SWEEPS = "quasi-static: C-infinity ramps between points (studies.continuation)"


def options_dict(opts) -> dict:
    """RunOptions fields of every point (initial, progress, checkpoint and t0 are the atlas's own)."""
    d = opts.to_dict()
    for k in ("initial", "progress", "checkpoint", "t0"):
        d.pop(k, None)
    return d


def spec(base, x, y, starts, sweep_axis, initial, opts) -> dict:
    """The atlas's arguments as plain data (what keys a store: a rerun with the same spec resumes it)."""
    init = initial if isinstance(initial, str) else np.asarray(initial, float).tolist()
    return {"base": base.to_dict(), "x": [x[0], [float(v) for v in x[1]]], "y": [y[0], [float(v) for v in y[1]]],
            "starts": list(starts), "sweep_axis": sweep_axis, "initial": init, "options": options_dict(opts),
            "hmfreduced_version": __version__, "sweeps": SWEEPS}


def key(spec: dict) -> str:
    """The SHA-256 of a spec."""
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def _conditions_grid(base, xn, xv, yn, yv):
    """Condition names, thresholds, strictness, and ratios (len(yv), len(xv), n_cond) of harmonic.conditions."""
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


def template(base, x, y, starts, spec, key, opts, *, logs=(None, None)):
    """The complete not-run atlas Dataset (every point status 'not run'), with the a-priori conditions.

    ``logs``: whether the x and y axes are log-spaced (None: inferred from 3+ values, :func:`~.axes.is_log`).
    """
    (xn, xv), (yn, yv) = x, y
    x_log, y_log = (is_log(v) if lg is None else bool(lg) for v, lg in zip((xv, yv), logs))
    n_osc = max(point_params(base, **{xn: xx, yn: yy}).N for xx in (min(xv), max(xv)) for yy in (min(yv), max(yv)))
    ds = empty_dataset({yn: np.asarray(yv, float), xn: np.asarray(xv, float),
                        "start": np.array(starts, dtype=object)}, n_osc, base)
    ds[xn].attrs.update(axis_attrs(xn, xv, x_log))
    ds[yn].attrs.update(axis_attrs(yn, yv, y_log))
    ds["start"].attrs["long_name"] = ("initial condition: rest, corotating, given (the initial array), "
                                      "up/down (branches of a quasi-static sweep along the sweep axis)")
    shape2 = (len(yv), len(xv))
    ds["status"] = ((yn, xn, "start"), np.full(shape2 + (len(starts),), STATUS_NOT_RUN, "i1"),
                    {"long_name": "point status", "flag_values": np.array([0, 1, 2], "i1"),
                     "flag_meanings": "not_run done failed"})
    ds["coexist"] = ((yn, xn), np.full(shape2, -1, "i1"),
                     {"long_name": "whether the starts reach different regimes", "flag_values": np.array([-1, 0, 1], "i1"),
                      "flag_meanings": "unknown agree coexist"})
    ds["regimes_reached"] = ((yn, xn), np.full(shape2, "", dtype=object),
                             {"long_name": "the regimes the starts reached, '/'-separated in the order of start"})
    names, thr, strict, ratios = _conditions_grid(base, xn, xv, yn, yv)
    ds = ds.assign_coords(condition=("condition", np.array(names, dtype=object),
                                     {"long_name": "a-priori condition of harmonic.conditions, 'regime: name'"}))
    ds["cond_threshold"] = (("condition",), thr, {"long_name": "the condition holds when ratio <= threshold "
                                                  "(< for strict conditions)", "units": "1"})
    ds["cond_strict"] = (("condition",), strict.astype("i1"), {"long_name": "strict inequality", "flag_values":
                                                               np.array([0, 1], "i1"), "flag_meanings": "no yes"})
    ds["cond_ratio"] = ((yn, xn, "condition"), ratios, {"long_name": "the condition's ratio (harmonic.conditions)",
                                                        "units": "1"})
    holds = np.where(strict, ratios < thr, ratios <= thr) & np.isfinite(ratios)
    ds["cond_holds"] = ((yn, xn, "condition"), holds.astype("i1"), {"long_name": "the condition holds", "flag_values":
                                                                    np.array([0, 1], "i1"), "flag_meanings": "no yes"})
    initial = spec["initial"]
    if not isinstance(initial, str):
        ds["initial_state"] = (("state",), np.asarray(initial, float),
                               {"long_name": "initial state of the 'given' start and the sweeps: theta_1..theta_N, "
                                "then theta_1'..theta_N'", "units": "1"})
    ds.attrs.update(dataset_attrs(base, opts))
    # the spec's base and initial array are the variables base_gamma / initial_state and the attributes above (a
    # JSON list of N numbers is no readable attribute); the key is the SHA-256 of the whole spec
    short = {k: v for k, v in spec.items() if k not in ("base", "initial")}
    ds.attrs.update({"title": f"hmfreduced atlas over ({yn}, {xn}) (Sosa & Zanette, PRE 102, 2020, Eqs. mot1/motn)",
                     "x_axis": xn, "y_axis": yn, "x_log": int(x_log), "y_log": int(y_log),
                     "starts": ",".join(starts), "sweep_axis": spec["sweep_axis"],
                     "initial": initial if isinstance(initial, str) else "the array initial_state", "atlas_key": key,
                     "atlas_spec": json.dumps(short), "MUCH_LESS": harmonic.MUCH_LESS})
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


def create(out: Path, ds, yn, xn) -> None:
    """Write the complete not-run store beside ``out`` and rename it into place (:func:`hmfreduced._io.atomic_dir`)."""
    atomic_dir(out, lambda target: ds.to_zarr(target, mode="w-", encoding=_encoding(ds, yn, xn), consolidated=True,
                                              zarr_format=ZARR_FORMAT))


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


class Writer:
    """Writes points into the store: data first, the status last (one process writes).

    A point's ~55 arrays are written concurrently through zarr's asynchronous API (one event-loop round trip, not
    55: ~3x faster, and the client shares the cores with the workers); the arrays are opened once (opening reads
    their metadata from disk).
    """

    def __init__(self, out: Path):
        import zarr

        self.out = str(out)
        self.g = zarr.open_group(self.out, mode="r+", zarr_format=ZARR_FORMAT)
        self.n_osc = self.g["oscillator"].shape[0]
        self._arrays = {}
        self._group = None

    async def _array(self, name):
        import zarr.api.asynchronous as za

        if self._group is None:
            self._group = await za.open_group(self.out, mode="r+", zarr_format=ZARR_FORMAT)
        if name not in self._arrays:
            self._arrays[name] = await self._group.getitem(name)
        return self._arrays[name]

    def write(self, j, i, s, rec) -> None:
        """Store the record ``rec`` at grid cell (j, i) and start s."""
        async def point():
            items = [(await self._array(k), v) for k, v in record_arrays(rec, self.n_osc).items()]
            await asyncio.gather(*(a.setitem((j, i, s), v) for a, v in items))
            status = await self._array("status")
            await status.setitem((j, i, s), STATUS_FAILED if rec["regime"] == "failed" else STATUS_DONE)

        _run(point())

    def status(self):
        """The status of every point (ny, nx, n_start)."""
        return np.asarray(self.g["status"][...])

    def regimes(self):
        """The regime stored at every point (ny, nx, n_start)."""
        return np.asarray(self.g["regime"][...], dtype=object)


def _run(coroutine):
    """``asyncio.run``, also where this thread's event loop is already running (a Jupyter kernel's): there the
    coroutine runs to completion on a thread of its own, since a running loop cannot be re-entered."""
    try:
        asyncio.get_running_loop()
    except RuntimeError:
        return asyncio.run(coroutine)
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        return pool.submit(asyncio.run, coroutine).result()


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




def lock_store(out: Path):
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


