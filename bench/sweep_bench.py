"""What locating a loop edge to 1e-3 costs, against a plain grid sweep of 8 points, side by side in one run.

    .venv/bin/python bench/sweep_bench.py              # ~3 min on 2 shared cores; writes bench/results-sweep.json
    .venv/bin/python bench/sweep_bench.py --quick      # a check that the bench runs (N = 20, short runs)

The system is the docs sweep's (docs/findings.md section 9): N = 100, Kbar = 0.1, Fig. 3A's damping, default run
options, F on 8 log-spaced points over [0.1, 2], where the loop of oscillator 1's entrainment has its lower edge
(the locked state's fold, ~0.2216) between the 2nd and 3rd points and its upper edge (the running state's fold,
~1.096) between the 6th and 7th.

Per round, interleaved:

* ``plain sweep``: ``studies.sweep.sweep`` of the 8 points in one direction with nothing located
  (``precision=None``): 8 points, each a ramp, a transient and a window;
* ``locate lower`` / ``locate upper``: ``studies.continuation.locate`` of one edge to 1e-3 from the state on the
  branch at the grid point before it and the event its ramp saw (taken, untimed, from one up-and-down history run
  before the rounds): bisection probes, each a ramp and a hold of one transient, and the confirming hold.

The table gives per variant the median wall time over the rounds, the time integrated (tau) and the ratio to the
plain sweep; the issue's bound is 3 plain sweeps.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import hmfreduced as h  # noqa: E402
from hmfreduced.studies import continuation  # noqa: E402
from hmfreduced.studies.sweep import history, sweep  # noqa: E402

#: the issue's bound: locating one edge costs at most this many plain sweeps of 8 points
BOUND = 3.0
PRECISION = 1e-3


def setup(quick: bool):
    N = 20 if quick else 100
    base = h.Params.from_Kbar(N, 0.1, 1.0, h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22))
    opts = h.RunOptions(transient=300.0, window=4 * 16 * 2 * math.pi, n_sub=4) if quick else h.RunOptions()
    return base, opts, np.geomspace(0.1, 2.0, 8)


def edges(base, opts, values):
    """{'lower': (on, off), 'upper': (on, off)}: the branch state before each edge and the ramp's event beyond it."""
    points = history(base, "F", values, ("up", "down"), opts, {})
    out, last = {}, None
    for pt in points:
        if last is not None and pt.state is not None and continuation.changed(last.record, pt.record):
            off = pt.departure if math.isfinite(pt.departure) else pt.value
            out["upper" if pt.direction == "up" else "lower"] = ((last.value, last.state, last.record), off)
        last = pt
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 20 and short runs: a check that the bench runs")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results-sweep.json")
    a = ap.parse_args(argv)
    base, opts, values = setup(a.quick)
    found = edges(base, opts, values)
    if set(found) != {"lower", "upper"}:
        print(f"expected a lower and an upper edge on this grid, found {sorted(found)}", file=sys.stderr)
        return 1
    times = {k: [] for k in ("plain sweep", "locate lower", "locate upper")}
    info = {}
    for r in range(a.rounds):
        c0 = time.perf_counter()
        ds = sweep(base, "F", values, directions=("up",), options=opts, precision=None)
        times["plain sweep"].append(time.perf_counter() - c0)
        info["plain sweep"] = {"tau": float(np.sum(ds["t_end"].values - ds["t_start"].values))}
        for name in ("lower", "upper"):
            on, off = found[name]
            c0 = time.perf_counter()
            loc = continuation.locate(base, "F", {}, on, off, opts, precision=PRECISION)
            times[f"locate {name}"].append(time.perf_counter() - c0)
            info[f"locate {name}"] = {"tau": loc["tau"], "at": loc["at"], "precision": loc["precision"],
                                      "probes": loc["probes"], "confirmed": loc["confirmed"]}
        print(f"round {r + 1}: " + ", ".join(f"{k} {v[-1]:.2f} s" for k, v in times.items()), flush=True)
    med = {k: statistics.median(v) for k, v in times.items()}
    lines = [f"N = {base.N}, {len(values)} points, precision {PRECISION:g}, {a.rounds} rounds (median wall time)",
             f"{'variant':14s} {'wall s':>8s} {'tau':>9s} {'/ plain':>8s}  located"]
    for k in times:
        ratio = med[k] / med["plain sweep"]
        extra = "" if k == "plain sweep" else (f"F = {info[k]['at']:.6g} +- {info[k]['precision']:.1e} in "
                                               f"{info[k]['probes']} probes")
        lines.append(f"{k:14s} {med[k]:8.2f} {info[k]['tau']:9.0f} {ratio:8.2f}  {extra}")
    print("\n".join(lines))
    worst = max(med["locate lower"], med["locate upper"]) / med["plain sweep"]
    print(f"worst edge / plain sweep = {worst:.2f} (bound {BOUND:g}): {'ok' if worst <= BOUND else 'OVER THE BOUND'}")
    if not a.quick:
        a.out.write_text(json.dumps({"machine": platform.processor() or platform.machine(), "N": base.N,
                                     "times": times, "median": med, "info": info, "bound": BOUND}, indent=1) + "\n")
    return 0 if worst <= BOUND else 1


if __name__ == "__main__":
    sys.exit(main())
