"""The atlas's store: an xarray Dataset in a zarr store (format 2, consolidated metadata), written point by point.

Dimensions (y axis, x axis, ``start``) plus ``oscillator`` and ``source`` where needed; parameters, settings, the
package version and the arguments' key are attributes. The store is created complete (every point "not run") and
then written point by point by the one process that runs the command: a chunk holds a block of up to 16 x 16 grid
cells (:data:`CHUNK_SIDE`; a 100 x 100 atlas is a few thousand files), zarr replaces each chunk file atomically,
and a point's ``status`` is written after its data, so an interruption loses at most the points in flight. A store
made with other arguments is refused; an exclusive lock (:func:`lock_store`) refuses a second writer.
``xr.open_zarr(out)`` gives everything.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import hashlib
import json
import math
from pathlib import Path

import numpy as np

from .. import harmonic
from .._io import atomic_dir
from .._version import __version__
from .axes import axis_attrs, is_log, point_params
from .record import dataset_attrs, empty_dataset, record_arrays
from .sweep import same_state

__all__ = ["spec", "key", "template", "create", "open_atlas", "Writer", "summarize", "SIGNATURE_FIELDS", "lock_store",
           "options_dict", "STATUS_NOT_RUN", "STATUS_DONE", "STATUS_FAILED", "ZARR_FORMAT"]

STATUS_NOT_RUN, STATUS_DONE, STATUS_FAILED = 0, 1, 2
#: the record fields that tell one state from another (:func:`hmfreduced.studies.sweep.same_state`)
SIGNATURE_FIELDS = ("regime", "frequency_1", "frequency_omega", "max_frequency_err", "w1_Omega", "w1_Omega_err",
                    "w1_Gamma", "w1_Gamma_err", "w1_F", "w1_F_err")
# A chunk holds a block of up to CHUNK_SIDE x CHUNK_SIDE grid cells: a 100 x 100 atlas is then 7 x 7 chunks per
# variable (a few thousand files in all), and a block's chunk of a per-oscillator variable at N = 100 and four
# starts is 0.8 MB, which a point's write rewrites
CHUNK_SIDE = 16
# a block is made smaller where its chunk would exceed this (large N): a point's write stays ~10 ms of disk
CHUNK_BYTES = 1 << 20
ZARR_FORMAT = 2   # consolidated metadata is part of the format-2 specification (format 3 warns)
# How the up/down starts are computed: part of a store's key, so that a store whose sweeps jumped between points
# (before issue 20) is not resumed with ramped ones
SWEEPS = "quasi-static: C-infinity ramps between points (studies.continuation)"


def options_dict(opts) -> dict:
    """RunOptions fields of every point (initial, progress, checkpoint and t0 are the atlas's own).

    Parameters
    ----------
    opts : RunOptions

    Returns
    -------
    dict
    """
    d = opts.to_dict()
    for k in ("initial", "progress", "checkpoint", "t0"):
        d.pop(k, None)
    if d.get("error_target") is None:
        d.pop("error_target", None)      # the fixed run length: the spec (and the key) of the stores made before it
    return d


def spec(base, x, y, starts, sweep_axis, initial, opts, ramp_time=None, depth=0, criteria=(), stability=None) -> dict:
    """The atlas's arguments as plain data (what keys a store: a rerun with the same spec resumes it).

    Parameters
    ----------
    base : Params
    x, y : (str, array_like)
        The axes.
    starts : sequence of str
    sweep_axis : str
        The name of the axis the up/down sweeps follow.
    initial : str or array_like
    opts : RunOptions
    ramp_time : float, optional
        The sweeps' ramp time (None: the continuation's rule; then not part of the spec, so that older stores
        resume).
    depth : int
        The refinement depth (:mod:`hmfreduced.studies.refine`; part of the spec when > 0, with ``criteria``).
    criteria : sequence of str
        The refinement criteria.
    stability : StabilityOptions, optional
        The Lyapunov exponents of every point (part of the spec when given, so that a store is resumed with the same
        exponents only; without, the spec of the stores made before them).

    Returns
    -------
    dict
    """
    init = initial if isinstance(initial, str) else np.asarray(initial, float).tolist()
    d = {"base": base.to_dict(), "x": [x[0], [float(v) for v in x[1]]], "y": [y[0], [float(v) for v in y[1]]],
         "starts": list(starts), "sweep_axis": sweep_axis, "initial": init, "options": options_dict(opts),
         "hmfreduced_version": __version__, "sweeps": SWEEPS}
    if ramp_time is not None:
        d["ramp_time"] = float(ramp_time)
    if depth:
        d.update(depth=int(depth), refine=list(criteria))
    if stability is not None:
        d["stability"] = stability.to_dict()
    return d


def key(spec: dict) -> str:
    """The SHA-256 of a spec.

    Parameters
    ----------
    spec : dict
        :func:`spec`.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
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


def template(base, x, y, starts, spec, key, opts, level0=None, *, logs=(None, None)):
    """The complete not-run atlas Dataset (every point status 'not run'), with the a-priori conditions.

    Parameters
    ----------
    base : Params
    x, y : (str, array_like)
        The axes (of the fine grid for a refined atlas).
    starts : sequence of str
    spec : dict
        :func:`spec`.
    key : str
        :func:`key` of ``spec``.
    opts : RunOptions
    level0 : ndarray of bool, optional
        (ny, nx): the points of refinement level 0 (default: all).
    logs : (bool or None, bool or None)
        Whether the x and y axes are log-spaced (None: inferred from 3+ values, :func:`~.axes.is_log`).

    Returns
    -------
    xarray.Dataset
    """
    (xn, xv), (yn, yv) = x, y
    x_log, y_log = (is_log(v) if lg is None else bool(lg) for v, lg in zip((xv, yv), logs))
    n_osc = max(point_params(base, **{xn: xx, yn: yy}).N for xx in (min(xv), max(xv)) for yy in (min(yv), max(yv)))
    n_exponents = spec["stability"]["k"] if "stability" in spec else 0
    ds = empty_dataset({yn: np.asarray(yv, float), xn: np.asarray(xv, float),
                        "start": np.array(starts, dtype=object)}, n_osc, base, n_exponents=n_exponents)
    ds[xn].attrs.update(axis_attrs(xn, xv, x_log))
    ds[yn].attrs.update(axis_attrs(yn, yv, y_log))
    ds["start"].attrs["long_name"] = ("initial condition: rest, corotating, given (the initial array), "
                                      "up/down (branches of a quasi-static sweep along the sweep axis)")
    shape2 = (len(yv), len(xv))
    ds["status"] = ((yn, xn, "start"), np.full(shape2 + (len(starts),), STATUS_NOT_RUN, "i1"),
                    {"long_name": "point status", "flag_values": np.array([0, 1, 2], "i1"),
                     "flag_meanings": "not_run done failed"})
    level = np.zeros(shape2, "i1") if level0 is None else np.where(level0, 0, -1).astype("i1")
    ds["level"] = ((yn, xn), level, {"long_name": "refinement level at which the point ran (0: the given grid; -1: "
                                    "never run, inside a cell whose corners agree: see studies.refine)", "units": "1"})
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


def _chunk_side(v, yn, xn) -> int:
    """Grid cells per chunk along each grid axis for the variable ``v`` (:data:`CHUNK_SIDE`, :data:`CHUNK_BYTES`)."""
    per_cell = v.dtype.itemsize * int(np.prod([v.sizes[d] for d in v.dims if d not in (yn, xn)], dtype=np.int64))
    return int(max(1, min(CHUNK_SIDE, math.isqrt(max(1, CHUNK_BYTES // max(1, per_cell))))))


def _encoding(ds, yn, xn):
    """Blocks of up to 16 x 16 grid cells (all starts) per chunk, uncompressed: a 100 x 100 atlas is then 49 chunks
    per variable (~2,700 files, 0.07 per point for four starts), where one chunk per cell made ~55 files per point.
    A point's write rewrites its block's chunk of every variable (zarr replaces a chunk file atomically, so an
    interruption still loses at most the points in flight); :data:`CHUNK_BYTES` bounds what that rewrites. No
    compressor: the codec costs the client more time than the few bytes it saves."""
    enc = {}
    for k, v in ds.data_vars.items():
        if v.dims[:2] == (yn, xn):
            side = _chunk_side(v, yn, xn)
            enc[k] = {"chunks": tuple(min(side, ds.sizes[d]) if d in (yn, xn) else ds.sizes[d] for d in v.dims),
                      "compressors": None}
    return enc


def create(out: Path, ds, yn, xn) -> None:
    """Write the complete not-run store beside ``out`` and rename it into place (:func:`hmfreduced._io.atomic_dir`).

    Parameters
    ----------
    out : Path
    ds : xarray.Dataset
        :func:`template`.
    yn, xn : str
        The y and x axes' names (the chunk blocks are along them).
    """
    atomic_dir(out, lambda target: ds.to_zarr(target, mode="w-", encoding=_encoding(ds, yn, xn), consolidated=True,
                                              zarr_format=ZARR_FORMAT))


def open_atlas(path):
    """``xarray.open_zarr`` of an atlas store (lazy); ValueError (one line) if it is not one.

    Parameters
    ----------
    path : path

    Returns
    -------
    xarray.Dataset
    """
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
        # the stability fields are stored where the store was made with them (record.empty_dataset's 'exponent')
        self.n_exponents = self.g["exponent"].shape[0] if "exponent" in self.g else 0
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
        """Store the record ``rec`` at grid cell (j, i) and start s (its data, then its status).

        Parameters
        ----------
        j, i, s : int
        rec : dict
            :func:`hmfreduced.studies.record.point_record`.
        """
        async def point():
            items = [(await self._array(k), v) for k, v in record_arrays(rec, self.n_osc, self.n_exponents).items()]
            await asyncio.gather(*(a.setitem((j, i, s), v) for a, v in items))
            status = await self._array("status")
            await status.setitem((j, i, s), STATUS_FAILED if rec["regime"] == "failed" else STATUS_DONE)

        _run(point())

    def status(self):
        """The status of every point.

        Returns
        -------
        ndarray of int8
            (ny, nx, n_start).
        """
        return np.asarray(self.g["status"][...])

    def regimes(self):
        """The regime stored at every point (ny, nx, n_start).

        Returns
        -------
        ndarray of str
        """
        return np.asarray(self.g["regime"][...], dtype=object)

    def fields(self, names=SIGNATURE_FIELDS) -> dict:
        """Stored variables at every point (default: those that tell states apart, :data:`SIGNATURE_FIELDS`).

        Parameters
        ----------
        names : sequence of str

        Returns
        -------
        dict
            name -> ndarray (ny, nx, n_start, ...).
        """
        return {k: np.asarray(self.g[k][...]) for k in names}


def _run(coroutine):
    """``asyncio.run``, also where this thread's event loop is already running (a Jupyter kernel's): there the
    coroutine runs to completion on a thread of its own, since a running loop cannot be re-entered."""
    try:
        asyncio.get_running_loop()
    except RuntimeError:
        return asyncio.run(coroutine)
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        return pool.submit(asyncio.run, coroutine).result()


def summarize(fields: dict, status: np.ndarray):
    """(coexist, regimes_reached) over the grid: do the starts of a point reach different states?

    Two starts reach different states when their regimes differ or, in one regime, the sweeps' test of one state
    (:func:`hmfreduced.studies.sweep.same_state`: locking, frequencies or oscillator 1's rates differing beyond their
    error bars) tells them apart, so that a locked and a running state of one regime count as coexisting.

    Parameters
    ----------
    fields : dict
        :data:`SIGNATURE_FIELDS` -> arrays of shape (ny, nx, n_start), as stored.
    status : ndarray
        The points' status, shape (ny, nx, n_start).

    Returns
    -------
    coexist : ndarray of int8
        (ny, nx): 1 where done starts reach different states, 0 where all starts are done and agree (or the only
        start is done), -1 unknown.
    regimes_reached : ndarray of str
        (ny, nx): the regimes, '/'-separated in the order of start ('-' for a start not done).
    """
    regimes = np.asarray(fields["regime"], dtype=object)
    ny, nx, n_start = regimes.shape
    co = np.full((ny, nx), -1, "i1")
    reached = np.full((ny, nx), "", dtype=object)
    for j in range(ny):
        for i in range(nx):
            st = status[j, i]
            reached[j, i] = "/".join(str(r) if s == STATUS_DONE else "-" for r, s in zip(regimes[j, i], st))
            done = [_point_record(fields, j, i, s) for s in range(n_start) if st[s] == STATUS_DONE]
            if len(done) >= 2:
                co[j, i] = int(any(a["regime"] != b["regime"] or not same_state(a, b)
                                   for k, a in enumerate(done) for b in done[k + 1:]))
            elif len(done) == 1 and n_start == 1:
                co[j, i] = 0
    return co, reached


def _point_record(fields: dict, j: int, i: int, s: int) -> dict:
    return {k: (str(v[j, i, s]) if k == "regime" else float(v[j, i, s])) for k, v in fields.items()}


def lock_store(out: Path):
    """An exclusive lock on ``out`` (a sibling file ``out.lock``), held for the whole run: a second
    atlas on the same store is refused instead of duplicating work and losing updates.

    Parameters
    ----------
    out : Path

    Returns
    -------
    file
        The open lock file; closing it releases the lock.
    """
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


