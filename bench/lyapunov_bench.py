"""Cost of k Lyapunov exponents beside a run against the plain run (the issue's goal: <= (k + 1) x).

    .venv/bin/python bench/lyapunov_bench.py [--N 100 10000] [--k 1 4] [--reps 3] [--periods 32] [--whole]
                                             [--out bench/results-lyapunov.json]

Problem: Fig. 3A's case (regime 1b: Kbar = 0.8, F = 100, gamma = draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22))
and, at N <= 1000, Fig. 2's damping at Kbar = 50 (regime 1a, locked; also with the tangent vectors at a looser
tolerance, 1e-4). Side by side in one process, interleaved repetitions, medians:

On the locked state the default (``exact='auto'``) takes the exact exponents; ``exact=never`` rows integrate tangent
vectors there too.

* the same span (``--periods`` forcing periods) from a warm state (a run of 300 tau from rest, or co-rotating for 1a,
  then continued: the force's phase is continuous): ``plain`` = :func:`hmfreduced.simulate` (the window with its
  accumulators, 2 sub-windows); ``k = ...`` = the same run with ``stability=StabilityOptions(k, align=0)``: the state
  and k tangent vectors in one DOP853 integration, re-orthonormalised at the default interval, the method restarted at
  each (the cost of the exponents per unit tau);
* with ``--whole`` (N <= 1000), the whole default run from rest: ``h.simulate(p)`` against ``h.simulate(p,
  stability=k)`` (its transient lengthened to one window for the alignment when it is shorter): what a user pays.

Ratio = median wall time / the plain run's median; the same of the process's CPU time (steadier on a shared machine);
also the steps of the window.
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

import hmfreduced as h
from hmfreduced.studies.stability import StabilityOptions

TWO_PI = 2 * math.pi
#: looser tangent tolerance tried on the locked state (bench/README.md: what it costs in error bars)
LOOSE_TANGENT_RTOL = 1e-4


def cases(N: int) -> dict:
    g = h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22)
    out = {"fig3A (1b)": (h.Params.from_Kbar(N, 0.8, 100.0, g), "rest")}
    if N <= 1000:
        out["fig2 at Kbar=50 (1a)"] = (h.Params.from_Kbar(N, 50.0, 100.0, g), "corotating")
    return out


def span_jobs(p, warm, span: float, ks, locked: bool) -> dict:
    kw = dict(initial=warm, transient=0, window=span, n_sub=2)
    jobs = {"plain": (0, lambda: h.simulate(p, **kw))}
    for k in ks:
        jobs[f"k={k}"] = (k, lambda k=k: h.simulate(p, stability=StabilityOptions(k=k, align=0), **kw))
        if locked:
            st = StabilityOptions(k=k, align=0, exact="never")
            jobs[f"k={k} exact=never"] = (k, lambda st=st: h.simulate(p, stability=st, **kw))
            st = StabilityOptions(k=k, align=0, tangent_rtol=LOOSE_TANGENT_RTOL, exact="never")
            jobs[f"k={k} exact=never tangent_rtol={LOOSE_TANGENT_RTOL:g}"] = (
                k, lambda st=st: h.simulate(p, stability=st, **kw))
    return jobs


def whole_jobs(p, init: str, ks, locked: bool) -> dict:
    jobs = {"plain (whole run)": (0, lambda: h.simulate(p, initial=init))}
    for k in ks:
        jobs[f"k={k} (whole run)"] = (k, lambda k=k: h.simulate(p, initial=init, stability=k))
        if locked:
            st = StabilityOptions(k=k, exact="never")
            jobs[f"k={k} exact=never (whole run)"] = (k, lambda st=st: h.simulate(p, initial=init, stability=st))
    return jobs


def measure(jobs: dict, reps: int) -> dict:
    """{job: (median s, (min, max), window steps, the last result, median CPU s)}, interleaved repetitions after a
    warm-up call. The process's CPU time is kept beside the wall time: on a shared machine the wall time of the same
    run varies by 3x (other processes take the cores), its CPU time much less."""
    for _, job in jobs.values():             # compile and load caches outside the timings
        job()
    times, cpu, last = {j: [] for j in jobs}, {j: [] for j in jobs}, {}
    for _ in range(reps):
        for j, (_, job) in jobs.items():
            c0, p0 = time.perf_counter(), time.process_time()
            last[j] = job()
            times[j].append(time.perf_counter() - c0)
            cpu[j].append(time.process_time() - p0)
    return {j: (float(np.median(t)), (min(t), max(t)), int(last[j].stats["window"]["nsteps"]), last[j],
                float(np.median(cpu[j]))) for j, t in times.items()}


def report(N: int, name: str, jobs: dict, res: dict, base_job: str, rows: list) -> None:
    base, base_cpu = res[base_job][0], res[base_job][4]
    for j, (k, _) in jobs.items():
        med, (lo, hi), steps, run, cpu = res[j]
        st = run.stability
        row = {"N": N, "case": name, "job": j, "k": k, "median_s": med, "range_s": [lo, hi], "steps": steps,
               "ratio": med / base, "cpu_s": cpu, "cpu_ratio": cpu / base_cpu, "goal": None if k == 0 else k + 1,
               "exponents": None if st is None else st.exponents.tolist(),
               "exponents_err": None if st is None else st.exponents_err.tolist(),
               "tau": run.t_end - run.t_start, "method": None if st is None else st.method}
        rows.append(row)
        extra = "" if st is None else (f"  {st.method}: max err {st.exponents_err.max():.1e}, lambda_1 "
                                       f"{st.exponents[0]:.4g}")
        print(f"N={N:6d} {name:22s} {j:28s} {med:8.3f} s ({lo:.3f}-{hi:.3f})  steps {steps:7d}  ratio "
              f"{med / base:5.2f}, CPU {cpu:.3f} s ratio {cpu / base_cpu:5.2f}" + ("" if k == 0 else f" (goal <= {k + 1})")
              + extra, flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[100, 10000])
    ap.add_argument("--k", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--periods", type=int, default=32, help="span of each measured run, forcing periods")
    ap.add_argument("--warm", type=float, default=300.0, help="tau of the warm-up run from the initial state")
    ap.add_argument("--whole", action="store_true", help="also the whole default runs (N <= 1000)")
    ap.add_argument("--out", default="bench/results-lyapunov.json")
    a = ap.parse_args()
    span = a.periods * TWO_PI
    rows = []
    for N in a.N:
        for name, (p, init) in cases(N).items():
            warm = h.simulate(p, initial=init, transient=a.warm, window=2 * 16 * TWO_PI, n_sub=2)
            jobs = span_jobs(p, warm, span, a.k, locked="1a" in name)
            report(N, name, jobs, measure(jobs, a.reps), "plain", rows)
            if a.whole and N <= 1000:
                jobs = whole_jobs(p, init, a.k, locked="1a" in name)
                report(N, name, jobs, measure(jobs, a.reps), "plain (whole run)", rows)
    meta = {"machine": platform.platform(), "processor": platform.processor(), "reps": a.reps, "span_tau": span,
            "warm_tau": a.warm, "hmfreduced": h.__version__}
    Path(a.out).write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
