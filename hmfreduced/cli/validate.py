"""``hmfreduced validate``: full vs reduced vs closed forms, term by term, for a paper case or parameters."""

from __future__ import annotations

import sys
from pathlib import Path

from .._io import atomic_write_text, write_or_keep
from ..regimes import CLOSED_FORM_REGIMES
from ..studies.validate import validate
from .common import (
    UsageError,
    add_param_options,
    add_run_options,
    case_of,
    check_outputs,
    check_run_memory,
    emit,
    params_from_args,
    params_requested,
    print_json,
    progress_spec,
    run_options_from_args,
)

NAME = "validate"


def add_parser(sub) -> None:
    """Add the ``validate`` subcommand.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None
    """
    v = sub.add_parser(NAME, help="full vs reduced vs analytic, term by term, for a paper case or parameters")
    v.add_argument("--regime", choices=CLOSED_FORM_REGIMES, help="regime to validate (default: the case's)")
    add_param_options(v, required=False)
    add_run_options(v)
    v.add_argument("--json", action="store_true", help="print one JSON object")
    v.add_argument("--csv", type=Path, help="also write the table as CSV to this file")
    v.set_defaults(func=run)


def run(args) -> int:
    """Run ``hmfreduced validate``: :func:`hmfreduced.studies.validate.validate` for ``--case`` or the
    parameters and ``--regime``; print the table (or JSON), optionally write it as CSV.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (0; errors are raised and mapped by :func:`hmfreduced.cli.main`).
    """
    if args.case is not None:
        params = params_from_args(args)
        regime, name = args.regime or case_of(args).regime, args.case
    else:
        if not params_requested(args) or args.regime is None:
            raise UsageError("give --case NAME, or the parameters (--K/--Kbar, --F, ...) and --regime")
        params, regime, name = params_from_args(args), args.regime, "custom"
    opts, given = run_options_from_args(args, params)
    check_run_memory(params, opts)
    check_outputs(("--csv", args.csv))
    v = validate(params, regime, name=name, progress=progress_spec(args), **given)
    if args.json:
        print_json(v.to_dict())
    else:
        emit(v.table())
    for msg in v.flagged:
        print(f"hmfreduced validate: warning: {' '.join(str(msg).split())}", file=sys.stderr)
    if args.csv is not None:
        text = v.to_csv()
        write_or_keep(args.csv, lambda path: atomic_write_text(path, text), "CSV table")
    return 0
