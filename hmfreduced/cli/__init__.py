"""The ``hmfreduced`` command line::

    hmfreduced simulate  [parameters] [run options] [--json] [--save-state F] [--trajectory F.nc --every DT]
                         [--stability [--exponents K] [--reorth-interval T]]   Lyapunov exponents beside the run
    hmfreduced analytic  [parameters] --regime {1a,1b,2} [--source paper|derived|consistent|second-order] [--harmonics H]
                         [--json]                                     closed forms, or the harmonic balance to H
    hmfreduced branches  [parameters] --param NAME=lo:hi [--regime R] [--harmonics H] [--out F.nc] [--json]
                                                                      steady-state branches, stability, folds
    hmfreduced validate  [parameters] [--regime R] [run options] [--json] [--csv F]  full vs reduced vs analytic
    hmfreduced map       [parameters] [run options] --x F=lo:hi:n[:log] --y Kbar=... --out F   a one-start atlas
    hmfreduced sweep     [parameters] [run options] --param F=lo:hi:n[:log] [--directions up,down]   hysteresis
                         [--ramp-time T] [--precision P]   quasi-static ramps, switching points located
    hmfreduced atlas     [parameters] [run options] --x ... --y ... --out atlas.zarr [--scheduler ADDRESS]   atlas
    hmfreduced figures   [--quick] [--outdir D]                      regenerate the paper's figures (main job)
    hmfreduced derive    [--check]                                    regenerate the SymPy derivations
    hmfreduced ringdown  [parameter options] --from-regime {1a,1b,2} [--ramp T] [--delay T] [--json]
                                                                      the force switched off: full vs reduced vs closed
    hmfreduced design    [parameters] --objective O [--set 2,3,4] --bounds lo:hi [--mean M] [--verify] [--out F]
                                     damping design on the closed forms; --gamma-file reads F back

Parameters (every command that takes a parameter set): ``--case NAME`` (a figure caption of the paper), or
``--N``, ``--K`` | ``--Kbar``, ``--F``, ``--gamma-mean``, ``--gamma-std``, ``--seed`` | ``--gamma-file``,
``--gamma1``. Run options build one :class:`~hmfreduced.options.RunOptions`, which owns their defaults and
checks: ``--transient``, ``--window``, ``--n-sub``, ``--method {dop853,cvode,rk4}``, ``--rtol``,
``--atol``, ``--dt``, ``--cvode-max-order``, ``--t0``, ``--initial``, ``--max-steps``, ``--progress`` |
``--quiet``.

Exit status: 0 done; 2 bad input (one line on stderr, before any work); 3 solver failure (one line with
what to change, in terms of these options), or the atlas's dask scheduler lost (one line; a rerun resumes); 4 a
result computed but not written where asked (the line says where it was kept); 130 interrupted (Ctrl-C); 141
stdout closed early (``| head``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings

from .._version import __version__
from ..solve.methods import SolverError
from ..studies.engine import ClusterError
from . import analytic, atlas, branches, derive, design, figures, ringdown, simulate, sweep, validate
from .common import (
    EXIT_INTERRUPT,
    EXIT_OUTPUT,
    EXIT_PIPE,
    EXIT_SOLVER,
    EXIT_USAGE,
    OutputError,
    Parser,
    UsageError,
    add_param_options,
    cli_terms,
    params_from_args,
    run_options_from_args,
    silence_stdout,
)

__all__ = ["main", "build_parser", "add_param_options", "params_from_args", "run_options_from_args", "COMMANDS",
           "EXIT_USAGE", "EXIT_SOLVER", "EXIT_OUTPUT", "EXIT_INTERRUPT", "UsageError"]

#: the subcommands, each a module with ``add_parser(subparsers)`` (which sets ``func``) and ``run(args)``
COMMANDS = (simulate, analytic, validate, figures, derive, sweep, atlas, ringdown, branches, design)


def build_parser() -> Parser:
    """The argparse parser of every subcommand (one-line errors, exit status 2).

    Returns
    -------
    Parser
        An :class:`argparse.ArgumentParser` (one-line errors, exit status 2) with one subparser per module of
        :data:`COMMANDS`, each setting ``func`` to its command's ``run``.
    """
    p = Parser(prog="hmfreduced", description="Energy exchange in globally coupled mechanical phase oscillators "
               "(Sosa & Zanette, PRE 102, 2020): full model, reduced models, closed forms.")
    p.add_argument("--version", action="version", version=f"hmfreduced {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def _show_warning(command: str):
    def show(message, category, filename, lineno, file=None, line=None):
        with contextlib.suppress(Exception):
            print(f"hmfreduced {command}: warning: {cli_terms(message)}", file=sys.stderr, flush=True)
    return show


def main(argv=None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    Parameters
    ----------
    argv : list of str or None
        The arguments after the program name; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: the command's (0 on success), the ``SystemExit`` code of ``--help``/``--version`` or of a
        usage error (:data:`EXIT_USAGE`), :data:`EXIT_INTERRUPT` on an interrupt, or the status of the error's kind
        (:data:`EXIT_OUTPUT` for an output error, :data:`EXIT_SOLVER` for a solver or cluster failure, ...), with a
        one-line message on stderr.
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:                       # --help, --version, or a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
    cmd = f"hmfreduced {args.command}"
    with warnings.catch_warnings():
        warnings.simplefilter("default")        # the interpreter's defaults, whatever the caller's filters
        for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", category)
        warnings.showwarning = _show_warning(args.command)
        try:
            return int(args.func(args) or 0)
        except KeyboardInterrupt:
            ckpt = getattr(args, "checkpoint", None)
            hint = f"; rerun the same command to resume from {ckpt}" if ckpt is not None else ""
            print(f"{cmd}: interrupted{hint}", file=sys.stderr)
            return EXIT_INTERRUPT
        except BrokenPipeError:
            silence_stdout()
            return EXIT_PIPE
        except OutputError as exc:
            print(f"{cmd}: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return EXIT_OUTPUT
        except Exception as exc:
            return _report(cmd, exc)


def _report(cmd: str, exc: Exception) -> int:
    if isinstance(exc, ClusterError):
        print(f"{cmd}: cluster failure: {cli_terms(exc)}", file=sys.stderr)
        return EXIT_SOLVER
    if isinstance(exc, SolverError):
        print(f"{cmd}: solver failure: {cli_terms(exc)}", file=sys.stderr)
        return EXIT_SOLVER
    if isinstance(exc, ValueError):
        print(f"{cmd}: error: {cli_terms(exc)}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(exc, MemoryError):
        print(f"{cmd}: error: not enough memory for this problem size", file=sys.stderr)
        return EXIT_USAGE
    if os.environ.get("HMFREDUCED_DEBUG"):
        raise exc
    print(f"{cmd}: internal error ({type(exc).__name__}: {' '.join(str(exc).split())}); please report it "
          f"(HMFREDUCED_DEBUG=1 shows the traceback)", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
