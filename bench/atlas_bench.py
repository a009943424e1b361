"""Throughput of the atlas on dask.distributed: points per hour per worker, and the 1 -> 2 worker speed-up.

Run from the repository root::

    .venv/bin/python bench/atlas_bench.py              # N = 100, 6 x 4 grid from rest, 2 rounds (~6 min)
    .venv/bin/python bench/atlas_bench.py --rounds 3 --dask-defaults   # also dask's default settings (~11 min)
    .venv/bin/python bench/atlas_bench.py --grid 4 2   # the 8-point grid of the first measurements
    .venv/bin/python bench/atlas_bench.py --quick      # N = 20, short windows, 1 round: checks that it runs, measures nothing

Each configuration (1 worker, 2 workers) runs the same atlas (``hmfreduced.studies.atlas.atlas``, default run
settings unless --quick: DOP853 rtol 1e-10, transient 60/min(gamma), window 8 x 32 periods) into a
fresh store, on the LocalCluster of single-threaded worker processes that ``hmfreduced atlas``
starts (``atlas.local_cluster``; ``--dask-defaults`` adds the same with dask's default settings),
warmed first (one short run per worker, so that the per-process compilation of the integration
loop is not timed; it is reported separately). The configurations alternate (1, 2, 1, 2, ...) so that a change of the load
on shared cores affects both; the medians and the load average are reported. Each round also runs
the same tasks in 1 and 2 plain processes (no dask, no store; ``--no-ceiling`` skips it): what two
cores give this workload without an engine, the reference for the atlas's speed-up. Output: JSON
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
from hmfreduced.cases import CASES  # noqa: E402
from hmfreduced.studies.atlas import atlas  # noqa: E402
from hmfreduced.studies.engine import local_cluster  # noqa: E402


def _warm(N):
    import hmfreduced as hh
    p = hh.Params.from_Kbar(N, 0.8, 10.0, hh.draw_gamma(N, 0.2, 0.05, seed=1))
    t = time.perf_counter()
    hh.simulate(p, transient=0.0, window=2 * 12 * 2 * np.pi, n_sub=2)
    return time.perf_counter() - t


def _plain_jobs(base, x, y, opts):
    """The atlas's tasks (the same specs, longest first), as ``atlas`` makes them for a new store."""
    from hmfreduced.studies import atlas as A
    from hmfreduced.studies import store
    o = h.RunOptions.build(opts, initial="rest", progress=False, checkpoint=None, t0=None)
    spec = store.spec(base, x, y, ("rest",), x[0], "rest", o)
    shape = (len(y[1]), len(x[1]))
    return A._jobs(spec, store.key(spec), np.zeros(shape + (1,), "i1"), ("rest",), x, y, x[0], np.ones(shape, bool), 0)


def _plain_task(job):
    t = time.perf_counter()
    job["fn"](job["spec"])
    return time.perf_counter() - t


def plain(n_procs, base, x, y, opts):
    """The reference: the same tasks in ``n_procs`` plain worker processes (no dask, no store), handed
    out one at a time longest first, with the environment dask gives its workers (one BLAS thread).
    The ratio of the 1- and 2-process times is what two cores give this workload without an engine."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    jobs = _plain_jobs(base, x, y, opts)
    env = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        with ProcessPoolExecutor(n_procs, mp_context=mp.get_context("spawn")) as ex:
            list(ex.map(_warm, [base.N] * n_procs))
            t0 = time.perf_counter()
            futs = [ex.submit(_plain_task, jb) for jb in jobs]
            tasks = [f.result() for f in futs]
            wall = time.perf_counter() - t0
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return {"procs": n_procs, "points": len(jobs), "wall_s": wall, "sum_task_wall_s": float(sum(tasks))}


def one(n_workers, base, x, y, opts, tmp, dask_defaults=False):
    """The atlas on the LocalCluster that ``hmfreduced atlas`` starts (``atlas.local_cluster``), or on
    one with dask's default settings (``dask_defaults``)."""
    from distributed import Client, LocalCluster

    if dask_defaults:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL)
    else:
        cluster = local_cluster(n_workers, silence_logs=logging.CRITICAL)
    with cluster as lc, Client(lc) as client:
        warm = client.run(_warm, base.N)
        out = Path(tempfile.mkdtemp(dir=tmp)) / "a.zarr"
        load0 = os.getloadavg()[0]
        t0, c0 = time.perf_counter(), time.process_time()
        ds = atlas(base, x, y, out=out, starts=("rest",), options=opts, client=client)
        wall = time.perf_counter() - t0
        load1 = os.getloadavg()[0]
    n = int(ds["status"].size)
    return {"workers": n_workers, "dask_defaults": dask_defaults, "points": n, "wall_s": wall,
            "points_per_hour_per_worker": n / wall * 3600 / n_workers,
            "sum_point_wall_s": float(np.nansum(ds["wall_time"].values)), "warmup_s": sorted(warm.values()),
            "client_cpu_s": time.process_time() - c0, "load_avg": [load0, load1]}


def _problem(a, ap):
    """(base params, run options, x axis, y axis, rounds) of the command line."""
    if a.grid is not None and min(a.grid) < 1:
        ap.error("--grid needs two integers >= 1")
    if a.quick:
        base = h.Params.from_Kbar(20, 0.8, 100.0, h.draw_gamma(20, 0.2, 0.05, seed=1, gamma1=0.22))
        opts = h.RunOptions(transient=100.0, window=4 * 16 * 2 * np.pi, n_sub=4)
        nf, nk = a.grid or (4, 2)
        return base, opts, ("F", np.geomspace(0.3, 100, nf)), ("Kbar", np.geomspace(0.8, 30.0, nk)), a.rounds or 1
    nf, nk = a.grid or (6, 4)
    return (CASES["fig3A"].params(), h.RunOptions(), ("F", np.geomspace(1.0, 300, nf)),
            ("Kbar", np.geomspace(0.8, 30.0, nk)), a.rounds or 2)


def _rounds(a, rounds, base, x, y, opts):
    """Each round: the command's clusters (1, 2 workers), optionally dask's defaults and the plain processes."""
    tmp = tempfile.mkdtemp(prefix="atlas-bench-")
    res, ref, dflt = [], [], []
    kinds = [("", res, lambda n: one(n, base, x, y, opts, tmp))]
    if a.dask_defaults:
        kinds.append((", dask's default settings", dflt, lambda n: one(n, base, x, y, opts, tmp, dask_defaults=True)))
    if not a.no_ceiling:
        kinds.append((" (plain processes, no dask)", ref, lambda n: plain(n, base, x, y, opts)))
    try:
        for r in range(rounds):
            for label, runs, run in kinds:
                for n in (1, 2):
                    print(f"round {r + 1}/{rounds}: {n} worker(s){label} ...", file=sys.stderr, flush=True)
                    runs.append(run(n))
                    print(f"  {runs[-1]['wall_s']:.1f} s, load {runs[-1].get('load_avg')}", file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return res, ref, dflt


def _speedup(runs, key, rounds):
    """Median walls of 1 and 2 workers (or processes), their ratio, the ratio per round, and the runs."""
    if not runs:
        return None
    med = {n: statistics.median(q["wall_s"] for q in runs if q[key] == n) for n in (1, 2)}
    return {"median_wall_s": med, "speedup_1_to_2": med[1] / med[2],
            "per_round": [runs[2 * r]["wall_s"] / runs[2 * r + 1]["wall_s"] for r in range(rounds)], "runs": runs}


def _print(summary, out):
    med, npts, per_round = summary["median_wall_s"], summary["points"], summary["speedup_per_round"]
    ceiling, defaults = summary["plain_processes"], summary["dask_defaults"]
    print("| workers | points | median wall (s) | points / hour / worker |\n|---:|---:|---:|---:|")
    for n in (1, 2):
        print(f"| {n} | {npts} | {med[n]:.1f} | {summary['points_per_hour_per_worker'][n]:.0f} |")
    print(f"\nspeed-up 1 -> 2 workers: {summary['speedup_1_to_2']:.2f}x (rounds: "
          f"{', '.join(f'{v:.2f}x' for v in per_round)}; load averages: {[q['load_avg'] for q in summary['runs']]})")
    if ceiling:
        print(f"the same tasks in 1 and 2 plain processes (no dask, no store): {ceiling['median_wall_s'][1]:.1f} s and "
              f"{ceiling['median_wall_s'][2]:.1f} s, {ceiling['speedup_1_to_2']:.2f}x (rounds: "
              f"{', '.join(f'{v:.2f}x' for v in ceiling['per_round'])}); the atlas's speed-up is "
              f"{summary['speedup_1_to_2'] / ceiling['speedup_1_to_2']:.0%} of it (above 100 %: the noise of both)")
    if defaults:
        print(f"on LocalClusters with dask's default settings: {defaults['median_wall_s'][1]:.1f} s and "
              f"{defaults['median_wall_s'][2]:.1f} s, {defaults['speedup_1_to_2']:.2f}x (rounds: "
              f"{', '.join(f'{v:.2f}x' for v in defaults['per_round'])})")
    print(f"results in {out}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--dask-defaults", action="store_true",
                    help="also run each round on LocalClusters with dask's default settings (profiler, 20 ms tick, ...)")
    ap.add_argument("--no-ceiling", action="store_true",
                    help="skip the plain-process (no dask) reference of each round")
    ap.add_argument("--grid", type=int, nargs=2, metavar=("NF", "NKBAR"), default=None,
                    help="points along F (1..300, log) and Kbar (0.8..30, log); default 6 4 (4 2 with --quick)")
    a = ap.parse_args(argv)
    base, opts, x, y, rounds = _problem(a, ap)
    out = a.out or Path(__file__).with_name("atlas-results-quick.json" if a.quick else "atlas-results.json")
    res, ref, dflt = _rounds(a, rounds, base, x, y, opts)
    atlas = _speedup(res, "workers", rounds)
    med, npts = atlas["median_wall_s"], res[0]["points"]
    summary = {"N": base.N, "grid": [x[0], list(map(float, x[1])), y[0], list(map(float, y[1]))], "points": npts,
               "run_options": opts.to_dict(), "median_wall_s": med,
               "points_per_hour_per_worker": {n: npts / med[n] * 3600 / n for n in (1, 2)},
               "speedup_1_to_2": atlas["speedup_1_to_2"], "speedup_per_round": atlas["per_round"], "runs": res,
               "plain_processes": _speedup(ref, "procs", rounds), "dask_defaults": _speedup(dflt, "workers", rounds),
               "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                           "processor": platform.processor()}}
    out.write_text(json.dumps(summary, indent=1, default=str))
    _print(summary, out)


if __name__ == "__main__":
    main()
