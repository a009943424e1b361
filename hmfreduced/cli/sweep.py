"""``hmfreduced sweep``: an adiabatic sweep along one parameter, up and down (hysteresis)."""

from __future__ import annotations

import sys
from pathlib import Path

from ..solve.result import State
from ..studies.axes import check_axes, parse_axis
from ..studies.record import save_dataset
from ..studies.sweep import hysteresis, report, sweep
from .common import (
    RUN_FIELDS,
    UsageError,
    add_param_options,
    add_run_options,
    check_outputs,
    emit,
    params_from_args,
    print_json,
    run_options_from_args,
)

NAME = "sweep"


def add_parser(sub) -> None:
    s = sub.add_parser(NAME, help="adiabatic sweep along one parameter, up and down (hysteresis)")
    add_param_options(s)
    add_run_options(s)
    s.add_argument("--param", required=True,
                   help="swept parameter NAME=lo:hi:n[:log], NAME in F, K, Kbar, gamma1, gamma_mean, sigma_gamma")
    s.add_argument("--directions", default="up,down",
                   help="up, down or both in order (default up,down: up from --initial, then down from where up ended)")
    s.add_argument("--out", type=Path, help="write the sweep Dataset (.nc netCDF-4 or .zarr)")
    s.add_argument("--figure", type=Path, help="draw the hysteresis figure to this file (.png, .pdf)")
    s.add_argument("--json", action="store_true", help="print the branches, switching points and loops as JSON")
    s.set_defaults(func=run)


def sweep_options(args, params, *, state_ok: bool):
    """RunOptions (progress and checkpoint off: the commands report per point) and the initial condition."""
    opts, given = run_options_from_args(args, params, fields=tuple(f for f in RUN_FIELDS if f != "checkpoint"))
    initial = given.get("initial", "rest")
    if isinstance(initial, State) and not state_ok:
        raise UsageError("the atlas starts every point at tau = 0: give --initial rest, corotating or a text/.npy "
                         "file of 2N values, not a state file")
    return opts.replace(progress=False, initial="rest"), initial


def run(args) -> int:
    params = params_from_args(args)
    axis, values = spec = parse_axis(args.param)
    check_axes(params, [(axis, values)])
    dirs = tuple(d.strip() for d in args.directions.split(","))
    if not dirs or any(d not in ("up", "down") for d in dirs) or len(set(dirs)) != len(dirs):
        raise ValueError(f"--directions must be up, down, up,down or down,up; got {args.directions!r}")
    opts, initial = sweep_options(args, params, state_ok=True)
    check_outputs(("--out", args.out), ("--figure", args.figure))

    def say(d, v, rec):
        if args.progress:
            print(f"  {d} {axis}={v:.6g}: {rec['regime']}", file=sys.stderr, flush=True)

    ds = sweep(params, axis, values, directions=dirs, options=opts.replace(initial=initial), progress=say, log=spec.log)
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
