"""``hmfreduced branches``: continued steady states of the reduced models, with their stability, folds and bifurcations.

    hmfreduced branches [parameters] --param NAME=lo:hi [--regime R ...] [--harmonics H] [--form F]
                        [--starts a,b,...] [--max-points N] [--no-stability] [--out F.nc|F.zarr] [--json]

Exit status: 0; 2 for bad input (one line: an unknown parameter, H < 1 or too large to fit, a bad interval); 3 when
no start has a steady state (a necessary condition of the regime fails, or Newton does not converge), or when a
branch stopped for a reason other than the interval's end or the point limit (it left the regime's ansatz, or Newton
stopped converging): the line names the reason and the last parameter reached, after the output has been written.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..harmonic.balance import FORMS, check_harmonics
from ..regimes import CLOSED_FORM_REGIMES
from ..solve.methods import SolverError
from ..studies.branches import ORDINARY_STOPS, PARAMETERS, branches, loop_edges
from ..studies.record import save_dataset
from .common import (
    UsageError,
    add_param_options,
    check_outputs,
    emit,
    params_from_args,
    print_json,
    swept_parameter_default,
)

NAME = "branches"
_PARAM_RE = re.compile(r"^\s*(\w+)\s*=\s*([^:]+):([^:]+)\s*$")
# A branch's Dataset holds some tens of numbers per point and oscillator (rates, unknowns of the second-order form).
_BRANCH_VECTORS = 64


def add_parser(sub) -> None:
    """Add the ``branches`` subcommand.

    Parameters
    ----------
    sub : argparse subparsers
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None
    """
    b = sub.add_parser(NAME, help="steady-state branches of the reduced models by harmonic balance and pseudo-arclength "
                       "continuation: stability, folds, torus and period-doubling points")
    add_param_options(b)
    b.add_argument("--regime", action="append", choices=CLOSED_FORM_REGIMES,
                   help="regime to continue (repeat for several; default 1b and 2)")
    b.add_argument("--param", required=True, help="continuation parameter and interval NAME=lo:hi, NAME in "
                   + ", ".join(PARAMETERS))
    b.add_argument("--harmonics", type=int, default=3, help="harmonics H of the harmonic balance (default 3)")
    b.add_argument("--form", choices=FORMS, default="two-body",
                   help="reduced model: first-order Eqs. (13)-(15) (default) or the O(sigma_gamma^2) reduction")
    b.add_argument("--starts", help="comma-separated starting values of the parameter (default: 5 evenly spaced)")
    b.add_argument("--max-points", type=int, default=200, help="points per direction of each branch (default 200)")
    b.add_argument("--no-stability", action="store_true", help="skip the Floquet multipliers")
    b.add_argument("--out", type=Path, help="write the branches Dataset (.nc netCDF-4 or .zarr)")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.set_defaults(func=run)


def parse_param(text: str) -> tuple[str, float, float]:
    """Parse ``--param``.

    Parameters
    ----------
    text : str
        NAME=lo:hi, e.g. 'F=0.2:0.9'.

    Returns
    -------
    (str, float, float)
        ("F", 0.2, 0.9); UsageError (one line) otherwise.
    """
    m = _PARAM_RE.match(text or "")
    if not m:
        raise UsageError(f"--param must be NAME=lo:hi (e.g. F=0.2:0.9), got {text!r}")
    name, lo, hi = m.group(1), m.group(2), m.group(3)
    if name not in PARAMETERS:
        raise UsageError(f"--param {name}: unknown parameter; choose from {', '.join(PARAMETERS)}")
    try:
        lo, hi = float(lo), float(hi)
    except ValueError:
        raise UsageError(f"--param {text!r}: lo and hi must be numbers") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise UsageError(f"--param {text!r}: need finite lo < hi")
    return name, lo, hi


def _starts(text, lo, hi):
    if text is None:
        return None
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"--starts must be comma-separated numbers, got {text!r}") from None
    bad = [v for v in vals if not lo <= v <= hi]
    if not vals or bad:
        raise UsageError(f"--starts must lie in the interval [{lo:g}, {hi:g}]" + (f"; got {bad[0]:g}" if bad else ""))
    return vals


def report(ds) -> dict:
    """JSON-ready digest of a branches Dataset.

    Parameters
    ----------
    ds : xarray.Dataset
        Of :func:`hmfreduced.studies.branches.branches`.

    Returns
    -------
    dict
        The summary, each branch's range and stops, the special points and the predicted loop edges
        (:func:`hmfreduced.studies.branches.loop_edges`).
    """
    param = ds.attrs["parameter"]
    brs = []
    for i in range(ds.sizes["branch"]):
        v = ds.valid.values[i]
        lam = ds[param].values[i][v]
        brs.append({"regime": str(ds.regime.values[i]), "points": int(v.sum()),
                    "range": [float(lam.min()), float(lam.max())], "stable_points": int(ds.stable.values[i][v].sum()),
                    "stops": [str(ds.stop_start.values[i]), str(ds.stop_end.values[i])]})
    sps = [{"kind": str(k), "branch": int(b), param: float(x), "precision": float(pr)}
           for k, b, x, pr in zip(ds.special_kind.values, ds.special_branch.values, ds[f"special_{param}"].values,
                                  ds.special_precision.values)]
    return {"summary": ds.attrs["summary"], "parameter": param, "harmonics": int(ds.attrs["harmonics"]),
            "form": ds.attrs["form"], "branches": brs, "special_points": sps, "loop_edges": loop_edges(ds)}


def _text(d: dict, name: str, lo: float, hi: float, out) -> str:
    lines = [f"branches in {name} = {lo:g}..{hi:g}, H = {d['harmonics']}, {d['form']} reduced model: {d['summary']}"]
    for i, b in enumerate(d["branches"]):
        lines.append(f"  branch {i} (regime {b['regime']}): {b['points']} points, {name} in [{b['range'][0]:.6g}, "
                     f"{b['range'][1]:.6g}], {b['stable_points']} stable; ends: {b['stops'][0]} | {b['stops'][1]}")
    for s in d["special_points"]:
        lines.append(f"  {s['kind']} on branch {s['branch']} at {name} = {s[name]:.9g} (+- {s['precision']:.1e})")
    if out is not None:
        lines.append(f"  written: {out}")
    return "\n".join(lines)


def run(args) -> int:
    """Run ``hmfreduced branches``: continue the reduced models' branches along ``--param`` and print them
    (text or JSON), optionally writing the Dataset to ``--out``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status (0; a branch stopped by anything but an ordinary stop raises SolverError, after the
        output is printed and written; errors are mapped by :func:`hmfreduced.cli.main`).
    """
    name, lo, hi = parse_param(args.param)
    if args.max_points < 2:
        raise UsageError(f"--max-points must be >= 2, got {args.max_points}")
    check_outputs(("--out", args.out))
    swept_parameter_default(args, name, lo)
    params = params_from_args(args, memory_vectors=_BRANCH_VECTORS)
    check_harmonics(args.harmonics, params, args.form)
    ds = branches(params, name, lo, hi, regimes=tuple(args.regime or ("1b", "2")), starts=_starts(args.starts, lo, hi),
                  harmonics=args.harmonics, form=args.form, max_points=args.max_points,
                  stability=not args.no_stability)
    if args.out is not None:
        save_dataset(ds, args.out)
    d = report(ds)
    if args.json:
        print_json(d)
    else:
        emit(_text(d, name, lo, hi, args.out))
    for i, b in enumerate(d["branches"]):
        for stop in b["stops"]:
            if not any(o in stop for o in ORDINARY_STOPS):
                raise SolverError(f"branch {i} (regime {b['regime']}) {stop}; the branch up to there is in the output "
                                  f"(narrow --param to stay inside it)")
    return 0
