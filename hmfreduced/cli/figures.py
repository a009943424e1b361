"""``hmfreduced figures``: the main job (every figure of the paper, the validation summary, the studies' figures)."""

from __future__ import annotations

from pathlib import Path

from .._io import check_output_path
from .common import UsageError, emit

NAME = "figures"


def add_parser(sub) -> None:
    """Add the ``figures`` subcommand.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None
    """
    f = sub.add_parser(NAME, help="regenerate every figure of the paper and the validation summary (main job)")
    f.add_argument("--quick", action="store_true", help="low-cost version (small N, short windows)")
    f.add_argument("--outdir", type=Path, help="where to write the figures (default: figures/)")
    f.add_argument("--no-check", action="store_true", help="skip the check that the derivations are current")
    f.set_defaults(func=run)


def run(args) -> int:
    """Run ``hmfreduced figures``: :func:`hmfreduced.pipeline.run_all`; print the files written and the wall time.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (0; errors are raised and mapped by :func:`hmfreduced.cli.main`).
    """
    if args.outdir is not None:
        out = Path(args.outdir)
        if out.exists() and not out.is_dir():
            raise UsageError(f"--outdir {out} exists and is not a directory")
        check_output_path(out / "fig1.png", f"--outdir {out}: the figure")
    from ..pipeline import run_all  # matplotlib and the figure code: only for this command (CLI start-up)

    out = run_all(quick=args.quick, outdir=args.outdir, check_derivations=not args.no_check)
    emit("\n".join(str(f) for f in out["files"]) + f"\ntotal wall time: {out['wall_time']:.1f} s")
    return 0
