"""Where the docs atlas's CPU time goes: its level-0 tasks run one by one in this process, per Kbar row.

    .venv/bin/python bench/atlas_cost_rows.py        # ~3 min

The atlas of docs/findings.md Sect. 9 (N = 100, Fig. 3A's damping, F = geomspace(0.1, 300, 10), Kbar =
geomspace(0.1, 100, 8), ``--error-target 1e-3``): per row, the up/down sweep line's task (20 point-starts, with the
quasi-static ramps between the F values) and the 20 rest/co-rotating point tasks, in CPU seconds. Their sum is to be
compared with the whole command's CPU time (bench/fine_atlas_bench.py): the difference is the command's own overhead
(the workers' start-up, scheduling, the store).
"""
from __future__ import annotations

import time

import numpy as np

import hmfreduced as h
from hmfreduced.studies.atlas import run_point, run_sweep_line

N = 100
OPTIONS = {"error_target": 1e-3}
F_AXIS = list(np.geomspace(0.1, 300, 10))
KBAR_AXIS = list(np.geomspace(0.1, 100, 8))


def cpu(task, spec: dict) -> float:
    """CPU seconds of one task."""
    c = time.process_time()
    task(spec)
    return time.process_time() - c


def main() -> None:
    base = h.Params.from_Kbar(N, 0.8, 100.0, h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22)).to_dict()
    total_lines = total_points = 0.0
    print("| Kbar row | up/down sweep line (20 point-starts) CPU-s | rest + co-rotating (20 point-starts) CPU-s |")
    print("|---:|---:|---:|")
    for K in KBAR_AXIS:
        line = cpu(run_sweep_line, {"base": base, "axis": "F", "values": F_AXIS, "fixed": {"Kbar": K},
                                    "options": OPTIONS, "initial": "rest", "ramp_time": None})
        points = sum(cpu(run_point, {"base": base, "values": {"F": F, "Kbar": K}, "options": OPTIONS,
                                     "initial": init})
                     for init in ("rest", "corotating") for F in F_AXIS)
        total_lines += line
        total_points += points
        print(f"| {K:.3g} | {line:.1f} | {points:.1f} |", flush=True)
    print(f"| all | {total_lines:.1f} | {total_points:.1f} |  (sum {total_lines + total_points:.1f} CPU-s)")


if __name__ == "__main__":
    main()
