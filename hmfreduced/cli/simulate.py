"""``hmfreduced simulate``: integrate the full model, Eqs. (4)/(5), and print the stationary rates of Eq. (7); with
``--stability`` also the leading Lyapunov exponents of the state (:mod:`hmfreduced.studies.stability`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._io import OutputError, atomic_write, format_bytes, netcdf_bytes, require_memory, write_or_keep
from ..regimes import classify
from ..solve.methods import check_memory
from ..solve.result import State, save_state
from ..studies import stability
from .common import (
    TRAJECTORY_COPIES,
    UsageError,
    add_param_options,
    add_run_options,
    add_stability_options,
    check_outputs,
    check_run_memory,
    emit,
    params_from_args,
    print_json,
    run_options_from_args,
    stability_options,
    warn_invariants,
)

NAME = "simulate"


def add_parser(sub) -> None:
    """Add the ``simulate`` subcommand.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None
    """
    s = sub.add_parser(NAME, help="integrate the full model and print the stationary rates")
    add_param_options(s)
    add_run_options(s, checkpoint=True)
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--save-state", type=Path, help="write the end state (tau and the state) to this .npz; "
                   "--initial FILE continues from it")
    s.add_argument("--trajectory", type=Path, help="write theta, theta', R, Theta and the rates as netCDF-4 "
                   "(compressed, CF labels) to this file")
    s.add_argument("--every", type=float, help="time between trajectory samples (tau)")
    add_stability_options(s)
    s.set_defaults(func=run)


def trajectory_times(opts, params, every: float) -> np.ndarray:
    """Sample times every ``every`` over the whole run (UsageError if too many to hold).

    Parameters
    ----------
    opts : RunOptions
        The run's options (transient, window, ``t0`` and ``initial``: the run starts at ``t0``, else at a State's
        ``t_end``, else at 0).
    params : Params
        The parameters (N, and the resolved transient and window).
    every : float
        Time between samples (tau), finite and > 0 (else UsageError).

    Returns
    -------
    ndarray, shape (n,)
        The times t0, t0 + every, ... up to the run's end t0 + transient + window (the last clipped to it).
    """
    if not (math.isfinite(every) and every > 0):
        raise UsageError(f"--every must be a finite time > 0, got {every:g}")
    T, W = opts.resolve(params)
    init = opts.initial
    t0 = opts.t0 if opts.t0 is not None else (float(init.t_end) if isinstance(init, State) else 0.0)
    span = T + W
    n = int(math.floor(span / every * (1 + 1e-12))) + 1
    nbytes = 8.0 * n * 2 * params.N
    if n > 10**9:
        raise UsageError(f"--every {every:g} over tau {t0:.6g}..{t0 + span:.6g} asks for {n:.3g} samples "
                         f"({format_bytes(nbytes)}); use a larger --every")
    require_memory(TRAJECTORY_COPIES * nbytes, f"--every {every:g} over tau {t0:.6g}..{t0 + span:.6g} "
                   f"({n} samples x {2 * params.N} values)")
    return np.minimum(t0 + every * np.arange(n), t0 + span)


def run(args) -> int:
    """Run ``hmfreduced simulate``: integrate the full model, Eqs. (4)/(5) (mot1)/(motn), print the
    stationary rates of Eq. (7) (rate), the regime and, with ``--stability``, the Lyapunov exponents;
    optionally write the end state and the trajectory.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (0; an output that could not be written raises OutputError after the others are
        written; errors are mapped by :func:`hmfreduced.cli.main`).
    """
    if args.every is not None and args.trajectory is None:
        raise UsageError("--every sets the sampling of --trajectory; give --trajectory FILE.nc too")
    if args.trajectory is not None and args.every is None:
        raise UsageError("--trajectory needs --every DT, the time between samples (in tau)")
    params = params_from_args(args)
    opts, _ = run_options_from_args(args, params)
    stab = stability_options(args, params, opts)
    check_run_memory(params, opts)
    if stab is not None:       # the tangent vectors are part of the integrated state
        check_memory(params.N, opts.method, n_sub=opts.n_sub, n_state=2 * params.N * (stab.k + 1))
    check_outputs(("--save-state", args.save_state), ("--trajectory", args.trajectory),
                  ("--checkpoint", args.checkpoint))
    t_eval = None
    if args.trajectory is not None:
        t_eval = trajectory_times(opts, params, args.every)
        check_run_memory(params, opts, t_eval.size)
    result = stability.simulate(params, opts, stability=stab, t_eval=t_eval)     # stab None: the plain run
    warn_invariants(result)
    out = result.to_dict()
    out["regime"] = classify(result).to_dict()
    if args.json:
        print_json(out)
    else:
        emit(result.summary() + f"\nregime (numerical): {out['regime']['regime']}  ({out['regime']['reason']})")
    failures = []
    if args.save_state is not None:
        try:
            write_or_keep(args.save_state, lambda path: save_state(result, path), "state")
        except OutputError as exc:
            failures.append(str(exc))
    if args.trajectory is not None:
        data = netcdf_bytes(result.to_xarray())
        try:
            write_or_keep(args.trajectory, lambda path: atomic_write(path, lambda fh: fh.write(data)), "trajectory")
        except OutputError as exc:
            failures.append(str(exc))
    if failures:
        raise OutputError("; ".join(failures))
    return 0
