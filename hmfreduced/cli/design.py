"""``hmfreduced design``: optimise the damping vector for an objective on the closed forms, optionally judged by
the full model (:mod:`hmfreduced.studies.design`).

    hmfreduced design --case fig3A --objective dissipate --set 2,3,4 --mean 0.2 --bounds 0.02:1 --json --out d.json
    hmfreduced simulate --N 100 --Kbar 0.8 --F 100 --gamma-file d.json      # the designed damping read back

Exit 0; 2 on bad input (one line, before any work); 3 when the optimiser finds no feasible design or the full
model's run fails.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .._io import atomic_write, atomic_write_text, json_default, write_or_keep
from ..studies.design import (
    CONDITION_SETS,
    DRAWS,
    METHODS,
    OBJECTIVES,
    REGIMES,
    SENSES,
    SOURCES,
    STARTS,
    DesignError,
    design,
    verify,
)
from .common import (
    EXIT_SOLVER,
    UsageError,
    add_param_options,
    add_run_options,
    case_of,
    check_outputs,
    emit,
    params_from_args,
    print_json,
    run_options_from_args,
)

NAME = "design"


def add_parser(sub) -> None:
    """Add the ``design`` subcommand.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.
    """
    p = sub.add_parser(NAME, help="optimise the damping vector for an objective on the closed forms (issue 25), "
                       "optionally checked by the full model")
    add_param_options(p)
    p.add_argument("--regime", choices=REGIMES, help="regime of the design (default with --case: the case's)")
    p.add_argument("--objective", required=True, choices=OBJECTIVES, help="what to optimise (hmfreduced.studies.design)")
    p.add_argument("--sense", choices=SENSES, default="max", help="maximise (default) or minimise")
    p.add_argument("--set", dest="set_", help="the set S: oscillators n >= 2, e.g. 2,3,4 or 2-10 (none for absorb)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--mean", type=float, help="fixed <gamma> over the Omega-set")
    g.add_argument("--total", type=float, help="fixed sum Gamma of all N dampings")
    p.add_argument("--bounds", required=True, help="bounds lo:hi of every gamma_n, n >= 2")
    p.add_argument("--gamma1-free", action="store_true", help="let gamma_1 vary too (default: fixed)")
    p.add_argument("--gamma1-bounds", help="bounds lo:hi of a free gamma_1 (default --bounds)")
    p.add_argument("--sigma", type=float, help="fixed sigma_gamma over the Omega-set (not in regime 1a)")
    p.add_argument("--conditions", choices=CONDITION_SETS, default="default",
                   help="a-priori conditions imposed (default: all but sigma_gamma/<gamma>, and eta in 1a)")
    p.add_argument("--source", choices=SOURCES, default="second-order", help="closed forms optimised (1b, 2)")
    p.add_argument("--optimizer", choices=METHODS, default="SLSQP", help="optimiser (default SLSQP)")
    p.add_argument("--starts", type=int, default=STARTS, help=f"optimiser starts (default {STARTS})")
    p.add_argument("--draws", type=int, default=DRAWS, help=f"random draws of the baseline (default {DRAWS})")
    p.add_argument("--design-seed", type=int, default=0, help="seed of the random draws (default 0)")
    p.add_argument("--verify", action="store_true", help="run the design through the full model (one run)")
    p.add_argument("--verify-baselines", action="store_true", help="with --verify: also run both baselines")
    add_run_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", type=Path, help="write the design: .json (the record; --gamma-file reads its 'gamma'), "
                   ".npy or text (the N dampings)")
    p.set_defaults(func=run)


def parse_set(text: str | None) -> tuple:
    """``--set`` as oscillator numbers: "2,3,4", "2-10" or both ("2,5-7"); () when not given.

    Parameters
    ----------
    text : str or None
        The option's text.

    Returns
    -------
    tuple of int
        The oscillator numbers in the order given (ranges expanded; checked further by the design).

    Raises
    ------
    UsageError
        On an empty item, a non-integer or an empty range.
    """
    if text is None:
        return ()
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            raise UsageError(f"--set {text!r}: empty item; give oscillator numbers like 2,3,4 or 2-10")
        try:
            a, b = (int(x) for x in part.split("-", 1)) if "-" in part[1:] else (int(part), None)
        except ValueError:
            raise UsageError(f"--set {text!r}: {part!r} is not an oscillator number or a range lo-hi") from None
        if b is not None and b < a:
            raise UsageError(f"--set: range {part} is empty (give lo-hi with lo <= hi)")
        out.extend(range(a, b + 1) if b is not None else [a])
    return tuple(out)


def parse_interval(flag: str, text: str | None):
    """``lo:hi`` as two floats (checked further by the design), None when not given.

    Parameters
    ----------
    flag : str
        The option's name, for the error message.
    text : str or None
        The option's text.

    Returns
    -------
    tuple of float or None
        (lo, hi).

    Raises
    ------
    UsageError
        Unless the text is two numbers separated by one colon.
    """
    if text is None:
        return None
    parts = text.split(":")
    if len(parts) != 2:
        raise UsageError(f"{flag} {text!r}: give lo:hi")
    try:
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise UsageError(f"{flag} {text!r}: lo and hi must be numbers") from None


def _write(path: Path, record: dict, gamma: np.ndarray) -> None:
    """The record (.json), or the damping vector (.npy, else text), atomically."""
    suffix = path.suffix.lower()
    if suffix == ".json":
        text = json.dumps(record, default=json_default, allow_nan=False)
        write_or_keep(path, lambda f: atomic_write_text(f, text + "\n"), "design")
    elif suffix == ".npy":
        write_or_keep(path, lambda f: atomic_write(f, lambda fh: np.save(fh, gamma)), "damping vector")
    else:
        text = "\n".join(f"{g:.17g}" for g in gamma)
        write_or_keep(path, lambda f: atomic_write_text(f, text + "\n"), "damping vector")


def _arguments(args):
    """Everything checked before any work: (params, regime, keyword arguments of design, run options)."""
    params = params_from_args(args)
    regime = args.regime
    if regime is None:
        if args.case is None:
            raise UsageError("give --regime {1a,1b,2} (or --case NAME, whose regime is the default)")
        regime = case_of(args).regime
    if args.verify_baselines and not args.verify:
        raise UsageError("--verify-baselines needs --verify")
    g1b = parse_interval("--gamma1-bounds", args.gamma1_bounds)
    if g1b is not None and not args.gamma1_free:
        raise UsageError("--gamma1-bounds needs --gamma1-free")
    check_outputs(("--out", args.out))
    opts, _ = run_options_from_args(args, params)  # checked even without --verify: bad input is refused
    kw = dict(sense=args.sense, bounds=parse_interval("--bounds", args.bounds), mean=args.mean, total=args.total,
              gamma1="free" if args.gamma1_free else "fixed", gamma1_bounds=g1b, sigma=args.sigma,
              conditions=args.conditions, source=args.source, method=args.optimizer, starts=args.starts,
              draws=args.draws, seed=args.design_seed)
    return params, regime, parse_set(args.set_), kw, opts


def run(args) -> int:
    """Run ``hmfreduced design``: optimise, optionally verify, then print and write the record.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status: 0, or 3 (``EXIT_SOLVER``) when the optimiser finds no feasible design (bad input raises
        :class:`~hmfreduced.cli.common.UsageError`).
    """
    params, regime, S, kw, opts = _arguments(args)
    try:
        d = design(params, regime, args.objective, S, **kw)
    except DesignError as exc:
        print(f"hmfreduced design: optimiser failure: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_SOLVER
    result = verify(d, opts, baselines=args.verify_baselines) if args.verify else d
    record = result.to_dict()
    if args.out is not None:
        _write(args.out, record, d.gamma)
    if args.json:
        print_json(record)
    else:
        emit(str(result))
    return 0
