"""Benchmark of the damping design (hmfreduced.studies.design): a design on the closed forms, and its full-model check.

Run from the repository root::

    .venv/bin/python bench/design_bench.py                     # N = 30, 100, 300 (a few minutes on 2 shared cores)
    .venv/bin/python bench/design_bench.py --quick             # N = 30 only: checks that it runs, measures little
    .venv/bin/python bench/design_bench.py --N 100 --reference-tree /path/to/other/checkout --repeat 3

Per size N (Fig. 3A's Kbar = 0.8, F = 100, gamma_1 = 0.22; objective: the dissipation of S = {2, 3, 4} at
<gamma> = 0.2, bounds [0.02, 1]; regime 1b, second-order closed forms; N - 1 dampings): the wall time of
``design`` at its defaults (1000 random draws, 4 starts, the exchange search, the whole-vector polish) with the
SLSQP iterations and variables of its local solves, and the wall time of the full-model check (one run of
``hmfreduced.simulate``, default options) with the objective it reaches beside the prediction.

``--reference-tree DIR`` times another implementation on the same problems, in subprocesses interleaved with this
one's repetitions (the machine's load changes over minutes, so ratios are measured side by side): DIR is a source
tree whose package offers ``hmfreduced.design.design`` (the first implementation, in the old layout) or
``hmfreduced.studies.design.design``. The 1-minute load average before and after each size is recorded.
Writes bench/design-results.json (bench/design-results-quick.json with --quick).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import hmfreduced as h  # noqa: E402
from hmfreduced._io import atomic_write_text  # noqa: E402
from hmfreduced.studies import design as dz  # noqa: E402

# The problem timed, as code that any implementation's tree can run (the reference is run by it in a subprocess).
PROBLEM = """
import json, sys, time
import hmfreduced as h
try:
    from hmfreduced.studies.design import design
except ImportError:
    from hmfreduced.design import design
N = int(sys.argv[1])
p = h.Params.from_Kbar(N, 0.8, 100.0, h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22))
t0 = time.perf_counter()
d = design(p, "1b", "dissipate", (2, 3, 4), mean=0.2, bounds=(0.02, 1.0))
print(json.dumps({"wall_s": time.perf_counter() - t0, "predicted": d.predicted}))
"""


def problem(N: int):
    return h.Params.from_Kbar(N, 0.8, 100.0, h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22))


def timed_reference(tree: Path, N: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", PROBLEM, str(N)], cwd=tree, env=env, capture_output=True, text=True,
                         check=True, timeout=3600).stdout
    return json.loads(out.strip().splitlines()[-1])


def point(N: int, repeat: int, reference: Path | None) -> dict:
    p = problem(N)
    walls, ref, d = [], [], None
    load0 = os.getloadavg()[0]
    for _ in range(repeat):
        t0 = time.perf_counter()
        d = dz.design(p, "1b", "dissipate", (2, 3, 4), mean=0.2, bounds=(0.02, 1.0))
        walls.append(time.perf_counter() - t0)
        if reference is not None:
            ref.append(timed_reference(reference, N))
    log = d.optimizer["log"]
    t0 = time.perf_counter()
    v = dz.verify(d, baselines=False)
    check = time.perf_counter() - t0
    row = {"N": N, "variables": N - 1, "design_wall_s": statistics.median(walls), "walls_s": walls,
           "starts": d.optimizer["starts"], "slsqp_iterations": sum(e["nit"] for e in log),
           "iterations_on_the_whole_vector": sum(e["nit"] for e in log if e["variables"] >= N - 1),
           "largest_reduced_problem": max(e["variables"] for e in log if e["variables"] < N - 1),
           "exchange_solves": d.optimizer["exchanges"], "local_solves": len(log), "levels": d.optimizer["levels"],
           "predicted": d.predicted, "gain_uniform": d.gain("uniform"), "gain_random": d.gain("random"),
           "full_check_wall_s": check, "full": v.full, "error": v.error, "regime": v.regime,
           "load_average_1min": [load0, os.getloadavg()[0]]}
    if ref:
        row["reference_walls_s"] = [r["wall_s"] for r in ref]
        row["reference_predicted"] = ref[-1]["predicted"]
        row["reference_over_this"] = statistics.median(r["wall_s"] for r in ref) / row["design_wall_s"]
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 30 only")
    ap.add_argument("--N", type=int, nargs="+", default=None, help="sizes (default 30 100 300)")
    ap.add_argument("--repeat", type=int, default=1, help="repetitions per size (medians are reported)")
    ap.add_argument("--reference-tree", type=Path, default=None, help="another implementation's source tree")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    sizes = a.N or ((30,) if a.quick else (30, 100, 300))
    rows = []
    for N in sizes:
        row = point(N, a.repeat, a.reference_tree)
        rows.append(row)
        ref = (f"; reference {statistics.median(row['reference_walls_s']):.2f} s (x{row['reference_over_this']:.1f}), "
               f"predicted {row['reference_predicted']:.9g}") if "reference_walls_s" in row else ""
        print(f"N = {N:4d}: design {row['design_wall_s']:6.2f} s ({row['slsqp_iterations']} SLSQP iterations in "
              f"{row['local_solves']} local solves, {row['iterations_on_the_whole_vector']} on the whole vector; "
              f"{row['exchange_solves']} exchanges; {row['levels']} levels; gain over uniform "
              f"{row['gain_uniform']:.4f}){ref}; full-model check {row['full_check_wall_s']:.2f} s, {row['full']:.6g} vs "
              f"predicted {row['predicted']:.9g} ({row['error']:+.3%}), regime {row['regime']}; load average "
              f"{row['load_average_1min']}", flush=True)
    out = a.out or HERE / ("design-results-quick.json" if a.quick else "design-results.json")
    meta = {"machine": platform.platform(), "python": platform.python_version(), "when": time.strftime("%Y-%m-%d"),
            "reference_tree": str(a.reference_tree) if a.reference_tree else None}
    atomic_write_text(out, json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
