"""``hmfreduced analytic``: the closed-form amplitudes, frequencies and rates of one regime; with ``--harmonics H`` the
numerical harmonic balance of a reduced model with H harmonics (:mod:`hmfreduced.harmonic.balance`) and its stability.

Exit status: 0; 2 for bad input; 3 when the harmonic balance's Newton does not converge (the line says so). Where a
necessary condition of the regime fails, the rates are undefined and the reason is printed (exit 0).
"""

from __future__ import annotations

import numpy as np

from ..averaging import RATES
from ..harmonic import SOURCES, check_domain, hb_form, summary
from ..harmonic.balance import check_harmonics
from ..regimes import CLOSED_FORM_REGIMES
from ..solve.methods import SolverError
from .common import UsageError, add_param_options, case_of, emit, params_from_args, print_json

NAME = "analytic"
# Closed forms: some tens of per-oscillator float64 arrays (quantities, rates, conditions, JSON lists).
_ANALYTIC_VECTORS = 40


def add_parser(sub) -> None:
    """Add the ``analytic`` subcommand.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None
    """
    a = sub.add_parser(NAME, help="closed-form amplitudes, frequencies and rates of one regime")
    add_param_options(a)
    a.add_argument("--regime", choices=CLOSED_FORM_REGIMES, help="regime (default with --case: the case's)")
    a.add_argument("--source", choices=SOURCES, default="paper",
                   help="the paper's printed formulas (default), the consistent derivation (derived), with the sum "
                        "rules built in (consistent), or the O(sigma_gamma^2) reduction (second-order); with "
                        "--harmonics, second-order solves the second-order reduced model, any other the first-order one")
    a.add_argument("--harmonics", type=int, help="numerical harmonic balance of the reduced model with H harmonics "
                   "instead of the closed forms (with its Floquet stability)")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=run)


def run(args) -> int:
    """Run ``hmfreduced analytic``: print the regime's closed forms (or, with ``--harmonics``, its harmonic
    balance and Floquet stability), as text or JSON.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (0; a bad input raises UsageError, a harmonic balance whose Newton does not converge
        raises SolverError, mapped by :func:`hmfreduced.cli.main`).
    """
    params = params_from_args(args, memory_vectors=_ANALYTIC_VECTORS)
    regime = args.regime
    if regime is None:
        if args.case is None:
            raise UsageError("give --regime {1a,1b,2} (or --case NAME, whose regime is the default)")
        regime = case_of(args).regime
    try:
        check_domain(params, regime)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.harmonics is not None:
        check_harmonics(args.harmonics, params, hb_form(args.source))
    s = summary(params, regime, source=args.source, harmonics=args.harmonics)
    if args.harmonics is not None and s["reason"] and s["reason"].startswith("Newton"):
        raise SolverError(f"harmonic balance with --harmonics {args.harmonics}: {s['reason']}; try other --harmonics")
    if args.json:
        print_json(s)
        return 0
    what = "closed forms" if args.harmonics is None else f"harmonic balance, H = {args.harmonics}"
    lines = [f"regime {regime} {what} ({s['source']}), {params!r}"] + ([f"  no solution: {s['reason']}"]
                                                                      if s["reason"] else [])
    if "stability" in s and s["reason"] is None:
        st = s["stability"]
        mu = complex(*st["deciding"])
        lines.append(f"  stability: {st['verdict']} (deciding Floquet multiplier {mu.real:.6g}{mu.imag:+.6g}i, "
                     f"|mu| = {abs(mu):.6g})")
    for key, val in s["quantities"].items():
        if isinstance(val, list):
            v = np.asarray([np.nan if x is None else x for x in val], dtype=float)
            rng = "undefined" if not np.any(np.isfinite(v)) else f"[{np.nanmin(v):.6g}, {np.nanmax(v):.6g}]"
            lines.append(f"  {key:10s} n=2..{params.N}: range {rng}")
        else:
            lines.append(f"  {key:10s} = {'undefined' if val is None else val}")
    for key in RATES:
        w = np.asarray([np.nan if x is None else x for x in s[key]], dtype=float)
        lines.append(f"  {key:10s}: oscillator 1 {w[0]: .6e}; Omega-set mean {np.mean(w[1:]): .6e} "
                     f"range [{np.min(w[1:]): .6e}, {np.max(w[1:]): .6e}]")
    lines.append("  a-priori conditions:")
    for name, c in s["conditions"].items():
        ratio = "nan" if c["ratio"] is None else f"{c['ratio']:.4g}"
        lines.append(f"    {name:20s} {ratio:>10s}  {'holds' if c['holds'] else 'FAILS'}  ({c['meaning']})")
    emit("\n".join(lines))
    return 0
