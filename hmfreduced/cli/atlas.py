"""``hmfreduced atlas``: regimes and closed-form validity on a grid of two parameters and several starts; and
``hmfreduced map``, its one-start form (a thin alias)."""

from __future__ import annotations

import contextlib
import logging
import sys
import warnings
from pathlib import Path

import numpy as np

from .._io import check_output_path
from ..solve.options import MAX_ERROR_TARGET
from ..studies.atlas import atlas, boundary_markdown, map_table
from ..studies.axes import check_axes, parse_axis, point_params
from ..studies.continuation import check_ramp_time
from ..studies.record import check_stability, save_dataset
from ..studies.refine import CRITERIA, check_refinement
from ..studies.store import STATUS_FAILED
from .common import (
    UsageError,
    add_param_options,
    add_run_options,
    add_stability_options,
    check_outputs,
    emit,
    params_from_args,
    stability_options,
    warn_points_invariants,
)
from .sweep import sweep_options

NAME = "atlas"


def add_parser(sub) -> None:
    """Add the ``atlas`` and ``map`` subcommands.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None
    """
    a = sub.add_parser(NAME, help="regimes and closed-form validity on a grid of two parameters x starts "
                       "(zarr store, resumable, dask.distributed)")
    add_param_options(a)
    add_run_options(a)
    _add_axes(a)
    a.add_argument("--out", type=Path, required=True,
                   help="zarr store (rerun with the same arguments to resume; other arguments are refused)")
    a.add_argument("--starts", default="rest,corotating,up,down",
                   help="starts: rest, corotating, given (the --initial file), up, down (sweeps along --sweep-axis "
                   "from --initial); default rest,corotating,up,down")
    a.add_argument("--sweep-axis", choices=("x", "y"), default="x", help="axis of the up/down sweeps (default x)")
    a.add_argument("--ramp-time", type=float, help="length in tau of the smooth ramp between the up/down sweeps' "
                   "points (default: the rule of hmfreduced.studies.continuation.ramp_time, as hmfreduced sweep)")
    a.add_argument("--error-target", type=float,
                   help=f"run length from the state: stop each point's transient when it is stationary and size the "
                   f"window for this relative error of the rates, in (0, {MAX_ERROR_TARGET:g}) (default: the fixed "
                   f"--transient and --window; --transient is then the minimum transient)")
    a.add_argument("--depth", type=int, default=0,
                   help="adaptive refinement: subdivide DEPTH times the cells whose corners disagree (default 0: the "
                   "given grid only); boundaries are then resolved 2^DEPTH times finer")
    a.add_argument("--refine", default=",".join(CRITERIA),
                   help=f"what makes corners disagree, comma-separated of {', '.join(CRITERIA)} (default all)")
    a.add_argument("--scheduler", help="address of a running dask scheduler (default: start a LocalCluster)")
    a.add_argument("--workers", type=int, help="worker processes of the LocalCluster (default: one per core)")
    a.add_argument("--netcdf", type=Path, help="also write the Dataset as one netCDF-4 file")
    a.add_argument("--figures", type=Path, help="draw regime_map and validity_map (.png, 300 dpi, and .pdf) into this "
                   "folder")
    add_stability_options(a)      # every point's exponents, in the store (about k + 1 runs per point)
    a.set_defaults(func=run)

    m = sub.add_parser("map", help="the atlas with one start (rest, corotating or the --initial file): "
                       "hmfreduced atlas --starts ... in short")
    add_param_options(m)
    add_run_options(m)
    _add_axes(m)
    m.add_argument("--out", type=Path, required=True, help="the atlas's zarr store (a .npz name becomes .zarr)")
    m.add_argument("--processes", type=int, default=2, help="worker processes (default 2)")
    m.set_defaults(func=run_map)


def _add_axes(p) -> None:
    p.add_argument("--x", required=True,
                   help="x axis NAME=lo:hi:n[:log], NAME in F, K, Kbar, gamma1, gamma_mean, sigma_gamma, N")
    p.add_argument("--y", required=True, help="y axis, same form")


def _axes(args, params):
    x, y = parse_axis(args.x), parse_axis(args.y)
    check_axes(params, [x, y])
    return x, y


def _run_atlas(args, params, x, y, starts, initial, opts, out, workers, ramp_time=None, depth=0, refine_by=CRITERIA,
               stability=None):
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.progress else None
    with _quiet_dask_logs():
        ds = atlas(params, x, y, out=out, starts=starts, sweep_axis=getattr(args, "sweep_axis", "x"), initial=initial,
                   options=opts, scheduler=getattr(args, "scheduler", None), workers=workers, progress=True,
                   on_event=say, ramp_time=ramp_time, depth=depth, refine_by=refine_by, stability=stability)
    emit(map_table(ds) + "\n\n" + boundary_markdown(ds))
    _warn_failed(ds)
    warn_points_invariants(ds)
    return ds


@contextlib.contextmanager
def _quiet_dask_logs():
    """dask's client logs a lost scheduler as tracebacks on stderr; the command says it in one line instead
    (:class:`~hmfreduced.studies.engine.ClusterError`), so its loggers only pass CRITICAL while the atlas runs."""
    import distributed  # noqa: F401 -- creates and configures its loggers (dask only for the atlas commands)

    loggers = [logging.getLogger(n) for n in list(logging.Logger.manager.loggerDict)
               if n == "distributed" or n.startswith("distributed.")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


def _warn_failed(ds) -> None:
    """One warning line when points failed: they are stored as failed with their reasons, not as results."""
    failed = np.asarray(ds["status"].values) == STATUS_FAILED
    if failed.any():
        first = str(np.asarray(ds["reason"].values)[failed][0])
        warnings.warn(f"{int(failed.sum())} of {failed.size} points failed (stored as failed with their reasons, "
                      f"variable 'reason'; the first: {first}); a rerun of the same command retries them", stacklevel=2)


def run(args) -> int:
    """Run ``hmfreduced atlas``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (0; errors are raised and mapped by :func:`hmfreduced.cli.main`).
    """
    params = params_from_args(args)
    x, y = _axes(args, params)
    starts = tuple(s.strip() for s in args.starts.split(","))
    opts, initial = sweep_options(args, params, state_ok=False)
    n_axis = [v for name, v in (x, y) if name == "N"]      # k <= 2N at the grid's smallest N
    stab = stability_options(args, point_params(params, N=int(min(n_axis[0]))) if n_axis else params, opts)
    try:
        ramp_time = None if args.ramp_time is None else check_ramp_time(args.ramp_time)
        if args.error_target is not None:
            opts = opts.replace(error_target=args.error_target)
        check_stability(stab, params.N, opts)           # with --error-target: refused
    except ValueError as exc:
        raise UsageError(str(exc).replace("ramp time", "--ramp-time").replace("error_target", "--error-target")
                         .replace("drop window", "drop --window")) from None
    check_outputs(("--netcdf", args.netcdf))
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    refine_by = tuple(c.strip() for c in args.refine.split(","))
    try:
        check_refinement(args.depth, refine_by, len(x[1]), len(y[1]), len(starts))
    except ValueError as exc:
        raise UsageError(str(exc).replace("depth", "--depth", 1).replace("refinement criterion", "--refine criterion")) from None
    ds = _run_atlas(args, params, x, y, starts, initial, opts, args.out, args.workers, ramp_time, args.depth, refine_by,
                    stab)
    if args.netcdf is not None:
        save_dataset(ds, args.netcdf)
    if args.figures is not None:
        from ..plotting import style  # matplotlib only for --figures
        from ..plotting.maps import plot_regime_map, plot_validity_map

        style.save_both(plot_regime_map(ds), args.figures / "regime_map")
        style.save_both(plot_validity_map(ds, start=starts[0]), args.figures / "validity_map")
    emit(f"data in {args.out}" + (f" and {args.netcdf}" if args.netcdf is not None else ""))
    return 0


def run_map(args) -> int:
    """Run ``hmfreduced map``: the atlas with one start ('rest' or 'corotating' as --initial says, or 'given' for an
    --initial file).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (0; errors are raised and mapped by :func:`hmfreduced.cli.main`).
    """
    params = params_from_args(args)
    x, y = _axes(args, params)
    if args.processes < 1:
        raise UsageError(f"--processes must be >= 1, got {args.processes}")
    check_output_path(args.out, "--out")
    opts, initial = sweep_options(args, params, state_ok=False)
    start = initial if isinstance(initial, str) else "given"
    out = args.out.with_suffix(".zarr")
    _run_atlas(args, params, x, y, (start,), initial, opts, out, min(args.processes, len(x[1]) * len(y[1])))
    emit(f"data in {out} (the atlas of start {start!r}: hmfreduced atlas --starts {start})")
    return 0
