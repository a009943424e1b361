"""The ``hmfreduced`` command line.

    hmfreduced simulate  [parameter options] [run options] [--json]   full model, stationary rates
    hmfreduced analytic  [parameter options] --regime {1a,1b,2} [--json]   closed forms
    hmfreduced validate  --case NAME | [parameter options] --regime R  full vs reduced vs analytic
    hmfreduced map       [parameter options] --x F=lo:hi:n[:log] --y Kbar=... --out FILE   regime map
    hmfreduced sweep     [parameter options] --param F=lo:hi:n[:log] [--directions up,down]   hysteresis
    hmfreduced atlas     [parameter options] --x ... --y ... --out atlas.zarr [--scheduler ADDRESS]   the atlas
    hmfreduced figures   [--quick]                                    regenerate the paper's figures (main job)
    hmfreduced derive    [--check]                                    regenerate the SymPy derivations

Parameter options, shared by every command that takes a parameter set:
    --N, --K | --Kbar, --F, --gamma-mean, --gamma-std, --seed | --gamma-file, --gamma1

Bad input exits with status 2 and a one-line message; a solver failure exits with status 3.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ._io import atomic_write_text, json_default

__all__ = ["main", "add_param_options", "params_from_args"]

EXIT_USAGE = 2
EXIT_SOLVER = 3


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (no usage dump) and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def add_param_options(p: argparse.ArgumentParser, required: bool = True) -> None:
    """The parameter-set options shared by every command (see module docstring)."""
    g = p.add_argument_group("parameters (non-dimensional, Eqs. mot1/motn)")
    g.add_argument("--N", type=int, default=100, help="number of oscillators (default 100)")
    kk = g.add_mutually_exclusive_group(required=required)
    kk.add_argument("--K", type=float, help="coupling strength K")
    kk.add_argument("--Kbar", type=float, help="coupling Kbar = (N-1)K/N")
    g.add_argument("--F", type=float, required=required, help="force amplitude F on oscillator 1")
    g.add_argument("--gamma-mean", type=float, default=0.2, help="mean of the normal damping draw (default 0.2)")
    g.add_argument("--gamma-std", type=float, default=0.05, help="std of the normal damping draw (default 0.05)")
    gg = g.add_mutually_exclusive_group()
    gg.add_argument("--seed", type=int, default=0, help="seed of the damping draw (default 0)")
    gg.add_argument("--gamma-file", type=Path, help="file with the N damping coefficients (text or .npy)")
    g.add_argument("--gamma1", type=float, help="set gamma_1 (oscillator 1) to this value")


def add_run_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("integration")
    g.add_argument("--transient", type=float, help="transient length in tau (default 60/min(gamma), >= 50 periods)")
    g.add_argument("--window", type=float, help="averaging window in tau (default n_sub x 32 periods)")
    g.add_argument("--n-sub", type=int, default=8, help="sub-windows for the error estimate (default 8)")
    g.add_argument("--method", choices=("dop853", "cvode"), default=None,
                   help="integrator (default dop853; validate: cvode, the reference)")
    g.add_argument("--rtol", type=float, default=None, help="relative tolerance (default 1e-10)")
    g.add_argument("--atol", type=float, default=None, help="absolute tolerance (default 1e-12)")
    g.add_argument("--initial", default="rest",
                   help="initial condition: rest, corotating, or a file (text or .npy) with 2N values theta, theta'")
    g.add_argument("--max-steps", type=int, default=500_000, help="solver step limit per output interval")
    g.add_argument("--progress", action="store_true", help="print progress to stderr")


def _load_array(path: Path, what: str) -> np.ndarray:
    if not path.exists():
        raise ValueError(f"{what} file {path} does not exist")
    try:
        a = np.load(path) if path.suffix == ".npy" else np.loadtxt(path, dtype=float, ndmin=1)
    except Exception as exc:  # any unreadable file is bad input
        raise ValueError(f"cannot read {what} file {path}: {exc}") from None
    return np.asarray(a, dtype=float).ravel()


def params_from_args(args):
    """Build a Params from the shared options; raises ValueError on bad input."""
    from .params import Params, draw_gamma

    if args.gamma_file is not None:
        gamma = _load_array(args.gamma_file, "gamma")
        if gamma.shape[0] != args.N:
            raise ValueError(f"gamma file {args.gamma_file} holds {gamma.shape[0]} values, need N={args.N}")
        if args.gamma1 is not None:
            gamma[0] = args.gamma1
    else:
        gamma = draw_gamma(args.N, args.gamma_mean, args.gamma_std, seed=args.seed, gamma1=args.gamma1)
    if args.Kbar is not None:
        return Params.from_Kbar(args.N, args.Kbar, args.F, gamma)
    return Params(N=args.N, K=args.K, F=args.F, gamma=gamma)


def _initial_from_args(args):
    if args.initial in ("rest", "corotating"):
        return args.initial
    return _load_array(Path(args.initial), "initial-state")


def _solver_args(args) -> dict:
    """method/rtol/atol given on the command line (the library's defaults otherwise)."""
    return {k: getattr(args, k) for k in ("method", "rtol", "atol") if getattr(args, k) is not None}


def _print_json(d) -> None:
    print(json.dumps(d, default=json_default))


# --------------------------------------------------------------------------- commands
def _cmd_simulate(args) -> int:
    from .full import simulate
    from .regimes import classify

    params = params_from_args(args)
    run = simulate(params, transient=args.transient, window=args.window, n_sub=args.n_sub,
                   initial=_initial_from_args(args), max_steps=args.max_steps, progress=args.progress,
                   **_solver_args(args))
    out = run.to_dict()
    out["regime"] = classify(run).to_dict()
    if args.json:
        _print_json(out)
    else:
        print(run.summary())
        print(f"regime (numerical): {out['regime']['regime']}  ({out['regime']['reason']})")
    return 0


def _cmd_analytic(args) -> int:
    from .harmonic import summary

    params = params_from_args(args)
    s = summary(params, args.regime, source=args.source)
    if args.json:
        _print_json(s)
        return 0
    print(f"regime {args.regime} closed forms ({args.source}), {params!r}")
    for key, val in s["quantities"].items():
        if isinstance(val, list):
            v = np.asarray([np.nan if x is None else x for x in val], dtype=float)
            print(f"  {key:10s} n=2..{params.N}: range [{np.nanmin(v):.6g}, {np.nanmax(v):.6g}]")
        else:
            print(f"  {key:10s} = {val}")
    for key in ("w_Omega", "w_Gamma", "w_F"):
        w = np.asarray(s[key], dtype=float)
        print(f"  {key:10s}: oscillator 1 {w[0]: .6e}; Omega-set mean {w[1:].mean(): .6e} "
              f"range [{w[1:].min(): .6e}, {w[1:].max(): .6e}]")
    print("  a-priori conditions:")
    for name, c in s["conditions"].items():
        ratio = "nan" if c["ratio"] is None else f"{c['ratio']:.4g}"
        print(f"    {name:20s} {ratio:>10s}  {'holds' if c['holds'] else 'FAILS'}  ({c['meaning']})")
    return 0


def _cmd_validate(args) -> int:
    from .validate import CASES, validate

    if args.case is not None:
        if args.case not in CASES:
            raise ValueError(f"unknown case {args.case!r}; known: {', '.join(CASES)}")
        case = CASES[args.case]
        params, regime, name = case.params(), args.regime or case.regime, case.name
    else:
        if (args.K is None and args.Kbar is None) or args.F is None or args.regime is None:
            raise ValueError("give --case NAME, or --K/--Kbar, --F and --regime")
        params, regime, name = params_from_args(args), args.regime, "custom"
    v = validate(params, regime, name=name, transient=args.transient, window=args.window,
                 initial=_initial_from_args(args), progress=args.progress, **_solver_args(args))
    if args.csv is not None:
        atomic_write_text(args.csv, v.to_csv())
    if args.json:
        print(v.to_json())
    else:
        print(v.table())
    for msg in v.flagged:
        print(f"hmfreduced validate: WARNING: {msg}", file=sys.stderr)
    return 0


def _cmd_figures(args) -> int:
    from .pipeline import run_all

    out = run_all(quick=args.quick, outdir=args.outdir, check_derivations=not args.no_check)
    for f in out["files"]:
        print(f)
    print(f"total wall time: {out['wall_time']:.1f} s")
    return 0


def _cmd_map(args) -> int:
    from .sweep import parse_axis, regime_map

    base = params_from_args(args)
    x, y = parse_axis(args.x), parse_axis(args.y)
    opts = {k: v for k, v in dict(transient=args.transient, window=args.window, n_sub=args.n_sub,
                                  initial=_initial_from_args(args), max_steps=args.max_steps).items() if v is not None}
    opts.update(_solver_args(args))
    m = regime_map(base, x, y, out=args.out, run_options=opts, processes=args.processes)
    names = {i: r for i, r in enumerate(("1a", "1b", "2", "other"))}
    print(f"{m.y_name:>10s} \\ {m.x_name}: " + " ".join(f"{v:9.3g}" for v in m.x))
    for i, yv in enumerate(m.y):
        print(f"{yv:10.4g}    " + " ".join(f"{names.get(int(c), 'failed'):>9s}" for c in m.code[i]))
    print(f"counts: {m.counts()}; data in {args.out}")
    return 0


def _cmd_derive(args) -> int:
    from .derive import run

    return run(check=args.check)


# --------------------------------------------------------------------------- sweep and atlas
def _sweep_atlas_options(args, params):
    """RunOptions and the initial condition of the sweep/atlas commands."""
    from .options import RunOptions

    opts = {k: v for k, v in dict(transient=args.transient, window=args.window, n_sub=args.n_sub,
                                  max_steps=args.max_steps).items() if v is not None}
    opts.update(_solver_args(args))
    initial = _initial_from_args(args)
    if not isinstance(initial, str) and initial.shape != (2 * params.N,):
        raise ValueError(f"the initial-state file holds {initial.size} values, need 2N = {2 * params.N}")
    return RunOptions(**opts), initial


def _cmd_sweep(args) -> int:
    from .sweep import check_axes, hysteresis, parse_axis, report, save_dataset, sweep

    params = params_from_args(args)
    axis, values = parse_axis(args.param)
    check_axes(params, [(axis, values)])
    dirs = tuple(d.strip() for d in args.directions.split(","))
    if not dirs or any(d not in ("up", "down") for d in dirs) or len(set(dirs)) != len(dirs):
        raise ValueError(f"--directions must be up, down, up,down or down,up; got {args.directions!r}")
    opts, initial = _sweep_atlas_options(args, params)

    def say(d, v, rec):
        if args.progress:
            print(f"  {d} {axis}={v:.6g}: {rec['regime']}", file=sys.stderr, flush=True)

    ds = sweep(params, axis, values, directions=dirs, options=opts.replace(initial=initial), progress=say)
    if args.out is not None:
        save_dataset(ds, args.out)
    if args.figure is not None:
        from .atlas import plot_hysteresis
        plot_hysteresis(ds, args.figure)
    if args.json:
        _print_json(hysteresis(ds))
    else:
        print(report(ds))
        if args.out is not None:
            print(f"data in {args.out}")
    return 0


def _cmd_atlas(args) -> int:
    from .atlas import atlas, boundary_markdown, map_table, plot_regime_map, plot_validity_map
    from .sweep import check_axes, parse_axis, save_dataset

    params = params_from_args(args)
    x, y = parse_axis(args.x), parse_axis(args.y)
    check_axes(params, [x, y])
    starts = tuple(s.strip() for s in args.starts.split(","))
    opts, initial = _sweep_atlas_options(args, params)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.progress else None
    ds = atlas(params, x, y, out=args.out, starts=starts, sweep_axis=args.sweep_axis, initial=initial, options=opts,
               scheduler=args.scheduler, workers=args.workers, progress=True, on_event=say)
    print(map_table(ds))
    print()
    print(boundary_markdown(ds))
    if args.netcdf is not None:
        save_dataset(ds, args.netcdf)
    if args.figures is not None:
        plot_regime_map(ds, args.figures / "regime_map.png")
        plot_validity_map(ds, args.figures / "validity_map.png", start=starts[0])
    print(f"data in {args.out}" + (f" and {args.netcdf}" if args.netcdf is not None else ""))
    return 0


def _add_sweep_atlas_parsers(sub) -> None:
    s = sub.add_parser("sweep", help="adiabatic sweep along one parameter, up and down (hysteresis)")
    add_param_options(s)
    add_run_options(s)
    s.add_argument("--param", required=True,
                   help="swept parameter NAME=lo:hi:n[:log], NAME in F, K, Kbar, gamma1, gamma_mean, sigma_gamma")
    s.add_argument("--directions", default="up,down",
                   help="up, down or both in order (default up,down: up from --initial, then down from where up ended)")
    s.add_argument("--out", type=Path, help="write the sweep Dataset (.nc netCDF-4 or .zarr)")
    s.add_argument("--figure", type=Path, help="draw the hysteresis figure to this file (.png, .pdf)")
    s.add_argument("--json", action="store_true", help="print the branches, switching points and loops as JSON")
    s.set_defaults(func=_cmd_sweep)

    a = sub.add_parser("atlas", help="regimes and closed-form validity on a grid of two parameters x starts "
                       "(zarr store, resumable, dask.distributed)")
    add_param_options(a)
    add_run_options(a)
    a.add_argument("--x", required=True,
                   help="x axis NAME=lo:hi:n[:log], NAME in F, K, Kbar, gamma1, gamma_mean, sigma_gamma, N")
    a.add_argument("--y", required=True, help="y axis, same form")
    a.add_argument("--out", type=Path, required=True,
                   help="zarr store (rerun with the same arguments to resume; other arguments are refused)")
    a.add_argument("--starts", default="rest,corotating,up,down",
                   help="starts: rest, corotating, given (the --initial file), up, down (sweeps along --sweep-axis "
                   "from --initial); default rest,corotating,up,down")
    a.add_argument("--sweep-axis", choices=("x", "y"), default="x", help="axis of the up/down sweeps (default x)")
    a.add_argument("--scheduler", help="address of a running dask scheduler (default: start a LocalCluster)")
    a.add_argument("--workers", type=int, help="worker processes of the LocalCluster (default: one per core)")
    a.add_argument("--netcdf", type=Path, help="also write the Dataset as one netCDF-4 file")
    a.add_argument("--figures", type=Path, help="draw regime_map.png and validity_map.png into this folder")
    a.set_defaults(func=_cmd_atlas)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="hmfreduced", description="Energy exchange in globally coupled mechanical phase oscillators "
                "(Sosa & Zanette, PRE 102, 2020): full model, reduced models, closed forms.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("simulate", help="integrate the full model and print the stationary rates")
    add_param_options(s)
    add_run_options(s)
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=_cmd_simulate)

    a = sub.add_parser("analytic", help="closed-form amplitudes, frequencies and rates of one regime")
    add_param_options(a)
    a.add_argument("--regime", choices=("1a", "1b", "2"), required=True)
    a.add_argument("--source", choices=("paper", "derived"), default="paper",
                   help="the paper's printed formulas (default) or the consistent derivation")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=_cmd_analytic)

    v = sub.add_parser("validate", help="full vs reduced vs analytic, term by term, for a paper case or parameters")
    v.add_argument("--case", help="a named paper case: fig2, fig3A, fig3B, fig3C, fig4A, fig4B, fig4C")
    v.add_argument("--regime", choices=("1a", "1b", "2"), help="regime to validate (default: the case's)")
    add_param_options(v, required=False)
    add_run_options(v)
    v.add_argument("--json", action="store_true", help="print one JSON object")
    v.add_argument("--csv", type=Path, help="also write the table as CSV to this file")
    v.set_defaults(func=_cmd_validate)

    f = sub.add_parser("figures", help="regenerate every figure of the paper and the validation summary (main job)")
    f.add_argument("--quick", action="store_true", help="low-cost version (small N, short windows)")
    f.add_argument("--outdir", type=Path, help="where to write the figures (default: figures/)")
    f.add_argument("--no-check", action="store_true", help="skip the check that the derivations are current")
    f.set_defaults(func=_cmd_figures)

    m = sub.add_parser("map", help="numerical regime on a grid of two parameters (resumable)")
    add_param_options(m)
    add_run_options(m)
    m.add_argument("--x", required=True, help="x axis NAME=lo:hi:n[:log], NAME in F, K, Kbar, gamma1, gamma_mean")
    m.add_argument("--y", required=True, help="y axis, same form")
    m.add_argument("--out", type=Path, required=True, help="results .npz (rerun to resume)")
    m.add_argument("--processes", type=int, default=2, help="worker processes (default 2)")
    m.set_defaults(func=_cmd_map)

    d = sub.add_parser("derive", help="regenerate the SymPy derivations (hmfreduced/_generated, derivations/REPORT.md)")
    d.add_argument("--check", action="store_true", help="only check that the checked-in files are current")
    d.set_defaults(func=_cmd_derive)

    _add_sweep_atlas_parsers(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from .integrate import SolverError

    try:
        return int(args.func(args) or 0)
    except SolverError as exc:
        print(f"hmfreduced {args.command}: solver failure: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    except ValueError as exc:
        print(f"hmfreduced {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
