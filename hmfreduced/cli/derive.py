"""``hmfreduced derive``: regenerate (or check) the SymPy derivations' generated code."""

from __future__ import annotations

from .. import derive

NAME = "derive"


def add_parser(sub) -> None:
    """Add the ``derive`` subcommand.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None
    """
    d = sub.add_parser(NAME, help="regenerate the SymPy derivations (hmfreduced/_generated, derivations/REPORT.md)")
    d.add_argument("--check", action="store_true", help="only check that the checked-in files are current")
    d.set_defaults(func=run)


def run(args) -> int:
    """Run ``hmfreduced derive``: :func:`hmfreduced.derive.run` with ``--check``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (that of :func:`hmfreduced.derive.run`: 0 done or current, 1 the files differ (check),
        2 the derivations are not available).
    """
    return derive.run(check=args.check)
