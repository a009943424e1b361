"""``hmfreduced ringdown``: switch the force off in a stationary state; full vs reduced vs closed forms."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

from .._io import write_netcdf, write_or_keep
from ..cases import regime_case
from ..regimes import CLOSED_FORM_REGIMES
from ..solve.methods import METHODS
from ..studies.ringdown import ringdown
from .common import DEFAULT_N, PARAM_DESTS, UsageError, add_param_options, check_outputs, emit, given, params_from_args

NAME = "ringdown"


def add_parser(sub) -> None:
    """Add the ``ringdown`` subcommand.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None
    """
    r = sub.add_parser(NAME, help="switch the force off in a stationary state: full vs reduced vs closed forms")
    r.add_argument("--from-regime", choices=CLOSED_FORM_REGIMES, required=True,
                   help="stationary regime to start from; without --K/--Kbar/--F its paper panel (1a: Fig. 2 at "
                        "Kbar=50, 1b: Fig. 3A, 2: Fig. 4A) at --N oscillators")
    add_param_options(r, required=False)
    r.add_argument("--ramp", type=float, default=0.0, help="switch-off ramp length in tau (default 0: abrupt)")
    r.add_argument("--delay", type=float, default=0.0, help="switch off this long after the stationary run's end")
    r.add_argument("--duration", type=float, help="ring-down length in tau (default: 10 decays of the slowest mode)")
    r.add_argument("--method", choices=METHODS, default=None, help="integrator (default dop853)")
    r.add_argument("--rtol", type=float, default=None, help="relative tolerance (default 1e-10)")
    r.add_argument("--atol", type=float, default=None, help="absolute tolerance (default 1e-12)")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument("--out", type=Path, help="write both runs (theta, energies, works per oscillator against tau) and "
                   "the table as netCDF-4 to this file")
    r.set_defaults(func=run)


def _panel(regime: str, N: int | None):
    """The regime's paper panel at N oscillators, and its honest name: the panel's own at its N, else 'fig3A at N=20'
    (at another N it is not the paper's panel: other k = K/N, other damping draw)."""
    case = regime_case(regime)
    N = DEFAULT_N if N is None else N
    return replace(case, N=N).params(), case.name if N == case.N else f"{case.name} at N={N}"


def run(args) -> int:
    """Run ``hmfreduced ringdown``: :func:`hmfreduced.studies.ringdown.ringdown` from the stationary state
    of ``--from-regime``; print the table (or JSON), optionally write both runs to ``--out``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (0; errors are raised and mapped by :func:`hmfreduced.cli.main`).
    """
    if args.case is not None or given(args, [d for d in PARAM_DESTS if d != "N"]):
        params, name = params_from_args(args), (args.case or "custom")
    else:
        if args.N is not None and args.N < 2:
            raise UsageError(f"--N must be >= 2 (oscillator 1 plus a non-empty Omega-set), got {args.N}")
        params, name = _panel(args.from_regime, args.N)
    check_outputs(("--out", args.out))
    solver = {k: getattr(args, k) for k in ("method", "rtol", "atol") if getattr(args, k) is not None}
    c = ringdown(params, args.from_regime, name=name, ramp=args.ramp, delay=args.delay, duration=args.duration,
                 **solver)
    emit(json.dumps(c.to_dict(), allow_nan=False) if args.json else c.table())
    for msg in c.flagged:
        print(f"hmfreduced ringdown: warning: {msg}", file=sys.stderr)
    if args.out is not None:
        ds = c.to_xarray()
        write_or_keep(args.out, lambda path: write_netcdf(ds, path), "ring-down data")
    return 0
