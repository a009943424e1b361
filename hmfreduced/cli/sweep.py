"""``hmfreduced sweep``: a quasi-static sweep along one parameter, up and down (hysteresis), switching points located."""

from __future__ import annotations

import sys
from pathlib import Path

from ..solve.result import State
from ..studies.axes import RAMPABLE, check_axes, parse_axis
from ..studies.continuation import DEFAULT_PRECISION, MAX_PRECISION, check_precision, check_ramp_time
from ..studies.record import save_dataset
from ..studies.sweep import hysteresis, report, sweep
from .common import (
    RUN_FIELDS,
    UsageError,
    add_param_options,
    add_run_options,
    add_stability_options,
    check_outputs,
    emit,
    params_from_args,
    print_json,
    run_options_from_args,
    stability_options,
    swept_parameter_default,
    warn_points_invariants,
)

NAME = "sweep"


def add_parser(sub) -> None:
    """Add the ``sweep`` subcommand.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None
    """
    s = sub.add_parser(NAME, help="quasi-static sweep along one parameter, up and down (hysteresis, located edges)")
    add_param_options(s)
    add_run_options(s)
    s.add_argument("--param", required=True,
                   help="swept parameter NAME=lo:hi:n[:log], NAME in F, K, Kbar, gamma1, gamma_mean, sigma_gamma "
                   "(it sets NAME: --F, --K or --Kbar need not be given)")
    s.add_argument("--ramp-time", type=float, help="length in tau of the smooth ramp between points (default: "
                   "a rule on the state's slowest relaxation rate, hmfreduced.studies.continuation.ramp_time)")
    s.add_argument("--precision", type=float, default=DEFAULT_PRECISION,
                   help=f"relative precision of the located switching points, in (0, {MAX_PRECISION:g}) "
                   f"(default {DEFAULT_PRECISION:g})")
    s.add_argument("--directions", default="up,down",
                   help="up, down or both in order (default up,down: up from --initial, then down from where up ended)")
    s.add_argument("--out", type=Path, help="write the sweep Dataset (.nc netCDF-4 or .zarr)")
    s.add_argument("--figure", type=Path, help="draw the hysteresis figure to this file (.png, .pdf)")
    s.add_argument("--json", action="store_true", help="print the branches, switching points and loops as JSON")
    add_stability_options(s)      # each point's exponents, in the --out Dataset
    s.set_defaults(func=run)


def sweep_options(args, params, *, state_ok: bool):
    """RunOptions (progress and checkpoint off: the commands report per point) and the initial condition.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of :func:`hmfreduced.cli.common.add_run_options` (its checkpoint is not taken).
    params : Params
        The base parameters.
    state_ok : bool
        Whether ``--initial`` may be a state file (a State); False: UsageError for one.

    Returns
    -------
    opts : RunOptions
        The options with ``progress=False`` and ``initial='rest'``.
    initial : str, State or ndarray
        The initial condition given (default 'rest').
    """
    opts, given = run_options_from_args(args, params, fields=tuple(f for f in RUN_FIELDS if f != "checkpoint"))
    initial = given.get("initial", "rest")
    if isinstance(initial, State) and not state_ok:
        raise UsageError("the atlas starts every point at tau = 0: give --initial rest, corotating or a text/.npy "
                         "file of 2N values, not a state file")
    return opts.replace(progress=False, initial="rest"), initial


def run(args) -> int:
    """Run ``hmfreduced sweep``: :func:`hmfreduced.studies.sweep.sweep` along ``--param`` in the
    ``--directions``; print the report (or the hysteresis JSON), optionally write the Dataset and the figure.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (0; errors are raised and mapped by :func:`hmfreduced.cli.main`).
    """
    axis, values = spec = parse_axis(args.param)
    if axis not in RAMPABLE:
        raise UsageError(f"--param {axis}: a sweep cannot ramp {axis} (a state cannot be carried from one {axis} to "
                         f"another); sweep one of {', '.join(RAMPABLE)}")
    try:
        ramp_time = None if args.ramp_time is None else check_ramp_time(args.ramp_time)
        precision = check_precision(args.precision)
    except ValueError as exc:
        raise UsageError(str(exc).replace("ramp time", "--ramp-time").replace("precision", "--precision", 1)) from None
    swept_parameter_default(args, axis, float(values[0]))
    params = params_from_args(args)
    check_axes(params, [(axis, values)])
    dirs = tuple(d.strip() for d in args.directions.split(","))
    if not dirs or any(d not in ("up", "down") for d in dirs) or len(set(dirs)) != len(dirs):
        raise ValueError(f"--directions must be up, down, up,down or down,up; got {args.directions!r}")
    opts, initial = sweep_options(args, params, state_ok=True)
    stab = stability_options(args, params, opts)
    check_outputs(("--out", args.out), ("--figure", args.figure))

    def say(d, v, rec):
        if args.progress:
            print(f"  {d} {axis}={v:.6g}: {rec['regime']}", file=sys.stderr, flush=True)

    ds = sweep(params, axis, values, directions=dirs, options=opts.replace(initial=initial), progress=say,
               ramp_time=ramp_time, precision=precision, log=spec.log, stability=stab)
    warn_points_invariants(ds)
    if args.out is not None:
        save_dataset(ds, args.out)
    if args.figure is not None:
        from ..plotting.maps import plot_hysteresis  # matplotlib only when a figure is asked for

        plot_hysteresis(ds, args.figure)
    if args.json:
        print_json(hysteresis(ds))
    else:
        emit(report(ds) + (f"\ndata in {args.out}" if args.out is not None else ""))
    return 0
