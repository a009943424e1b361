"""Throughput of the atlas on dask.distributed: points per hour per worker, and the 1 -> 2 worker speed-up.

Run from the repository root::

    .venv/bin/python bench/atlas_bench.py              # N = 100, 6 x 4 grid from rest, 2 rounds (~4 min)
    .venv/bin/python bench/atlas_bench.py --grid 4 2   # the 8-point grid of the first measurements
    .venv/bin/python bench/atlas_bench.py --quick      # N = 20, short windows, 1 round

Each configuration (1 worker, 2 workers) runs the same atlas (``hmfreduced.atlas.atlas``, default run
settings unless --quick: DOP853 rtol 1e-10, transient 60/min(gamma), window 8 x 32 periods) into a
fresh store, on a LocalCluster of single-threaded worker processes that are warmed first (one short
run per worker, so that the per-process compilation of the integration loop is not timed; it is
reported separately). The configurations alternate (1, 2, 1, 2, ...) so that a change of the load
on shared cores affects both; the medians and the load average are reported. Output: JSON
(``--out``) and a markdown table on stdout.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import hmfreduced as h  # noqa: E402
from hmfreduced.atlas import atlas  # noqa: E402
from hmfreduced.validate import CASES  # noqa: E402


def _warm(N):
    import hmfreduced as hh
    p = hh.Params.from_Kbar(N, 0.8, 10.0, hh.draw_gamma(N, 0.2, 0.05, seed=1))
    t = time.perf_counter()
    hh.simulate(p, transient=0.0, window=2 * 12 * 2 * np.pi, n_sub=2)
    return time.perf_counter() - t


def one(n_workers, base, x, y, opts, tmp):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL) as lc, Client(lc) as client:
        warm = client.run(_warm, base.N)
        out = Path(tempfile.mkdtemp(dir=tmp)) / "a.zarr"
        load0 = os.getloadavg()[0]
        t0, c0 = time.perf_counter(), time.process_time()
        ds = atlas(base, x, y, out=out, starts=("rest",), options=opts, client=client)
        wall = time.perf_counter() - t0
        load1 = os.getloadavg()[0]
    n = int(ds["status"].size)
    return {"workers": n_workers, "points": n, "wall_s": wall, "points_per_hour_per_worker": n / wall * 3600 / n_workers,
            "sum_point_wall_s": float(np.nansum(ds["wall_time"].values)), "warmup_s": sorted(warm.values()),
            "client_cpu_s": time.process_time() - c0, "load_avg": [load0, load1]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--grid", type=int, nargs=2, metavar=("NF", "NKBAR"), default=None,
                    help="points along F (1..300, log) and Kbar (0.8..30, log); default 6 4 (4 2 with --quick)")
    a = ap.parse_args(argv)
    case = CASES["fig3A"]
    if a.grid is not None and min(a.grid) < 1:
        ap.error("--grid needs two integers >= 1")
    if a.quick:
        base = h.Params.from_Kbar(20, 0.8, 100.0, h.draw_gamma(20, 0.2, 0.05, seed=1, gamma1=0.22))
        opts = h.RunOptions(transient=100.0, window=4 * 16 * 2 * np.pi, n_sub=4)
        nf, nk = a.grid or (4, 2)
        x, y = ("F", np.geomspace(0.3, 100, nf)), ("Kbar", np.geomspace(0.8, 30.0, nk))
        rounds = a.rounds or 1
    else:
        base = case.params()
        opts = h.RunOptions()
        nf, nk = a.grid or (6, 4)
        x, y = ("F", np.geomspace(1.0, 300, nf)), ("Kbar", np.geomspace(0.8, 30.0, nk))
        rounds = a.rounds or 2
    out = a.out or Path(__file__).with_name("atlas-results-quick.json" if a.quick else "atlas-results.json")
    tmp = tempfile.mkdtemp(prefix="atlas-bench-")
    res = []
    try:
        for r in range(rounds):
            for n in (1, 2):
                print(f"round {r + 1}/{rounds}: {n} worker(s) ...", file=sys.stderr, flush=True)
                res.append(one(n, base, x, y, opts, tmp))
                print(f"  {res[-1]['wall_s']:.1f} s, load {res[-1]['load_avg']}", file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    med = {n: statistics.median(q["wall_s"] for q in res if q["workers"] == n) for n in (1, 2)}
    npts = res[0]["points"]
    summary = {"N": base.N, "grid": [x[0], list(map(float, x[1])), y[0], list(map(float, y[1]))], "points": npts,
               "run_options": opts.to_dict(), "median_wall_s": med,
               "points_per_hour_per_worker": {n: npts / med[n] * 3600 / n for n in (1, 2)},
               "speedup_1_to_2": med[1] / med[2], "runs": res,
               "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                           "processor": platform.processor()}}
    out.write_text(json.dumps(summary, indent=1, default=str))
    print("| workers | points | median wall (s) | points / hour / worker |\n|---:|---:|---:|---:|")
    for n in (1, 2):
        print(f"| {n} | {npts} | {med[n]:.1f} | {summary['points_per_hour_per_worker'][n]:.0f} |")
    print(f"\nspeed-up 1 -> 2 workers: {summary['speedup_1_to_2']:.2f}x (load averages: "
          f"{[q['load_avg'] for q in res]}); results in {out}")


if __name__ == "__main__":
    main()
