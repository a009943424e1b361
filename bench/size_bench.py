"""Size scaling of the full model: cost per unit tau and peak memory from N = 10^2 to 10^6, optionally side by side
with another checkout of the package.

Run from the repository root::

    .venv/bin/python bench/size_bench.py                 # N = 1e2..1e6, ~15 min on 2 cores
    .venv/bin/python bench/size_bench.py --quick         # N = 1e2..1e4, ~1 min
    .venv/bin/python bench/size_bench.py --N 1000 100000 --reps 3 --out bench/results-size.json
    .venv/bin/python bench/size_bench.py --compare ../main  # every run also with ../main's hmfreduced, interleaved
    .venv/bin/python bench/size_bench.py --N 1000000 --periods 1 20 --kernels threaded --compare ../main

Problem: Fig. 3A's damping law at every N (Kbar = 0.8, F = 100, gamma_n ~ Normal(0.2, 0.05) with
seed 1, gamma_1 = 0.22), truncated to mean +- 3 std (``draw_gamma(..., truncate=3.0)``) so that
min(gamma) >= 0.05 at every N (untruncated it falls to ~2e-4 at N = 10^6). Default method
(compiled DOP853, rtol 1e-10, atol 1e-12), serial and threaded kernels side by side.

Start state: warm, so that the start-up ringing of oscillator 1 does not set the step size. A
reference run at N = 100 from rest (60 forcing periods, phases reduced mod 2 pi at a whole number of
periods) gives oscillator 1's (theta_1, theta_1') and the Omega-set's mean (Theta, Theta'); at
every N oscillator 1 starts there and the whole Omega-set at (Theta, Theta') (R = 1). Each timed
run then has both phases of ``run_model``: a dynamics-only transient (2N states) and an averaging
window (2N + 2 (4N + 1) states, 2 sub-windows), both short at large N: the cost per unit tau is what
is measured, not stationary rates.

Every (N, kernel, checkout, repetition) runs in a fresh subprocess, so that its peak RSS (``ru_maxrss``) is its
own; repetitions are interleaved (serial, threaded, serial, ... with the order alternating; with ``--compare`` the
two checkouts back to back, their order alternating too) because the machine is shared. The subprocess first runs
a tiny problem at N = 100 to load the compiled code (the same for every N); "RSS before" is measured after that,
so peak - before is what the run's arrays cost. The other checkout runs this file's child code on its own package
(the public API and ``solve.methods.memory_estimate``, ``solve.options.default_transient``, which both have), with
its own numba cache.
Reported: wall time per unit tau of each phase (median over repetitions), CPU time, step counts,
peak RSS, the fitted exponent of window time vs N over N >= 10^4, the threaded speed-up with
the load average of the machine during the run, and with ``--compare`` the paired speed-ups over the other checkout.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

TWO_PI = 2 * math.pi
HERE = Path(__file__).resolve().parent
#: the checkout whose package a child process imports (set by the parent for --compare)
TREE = Path(os.environ.get("HMFREDUCED_BENCH_TREE", HERE.parent))
sys.path.insert(0, str(TREE))      # that checkout's hmfreduced, also in the child processes
# spans in forcing periods (dynamics-only transient, window of 2 sub-windows) and repetitions per N
SPANS = {100: (20, 20), 1000: (10, 10), 10_000: (3, 4), 100_000: (1, 2), 1_000_000: (0.5, 2)}
REPS = {100: 3, 1000: 3, 10_000: 3, 100_000: 2, 1_000_000: 2}
KBAR, F, GAMMA_MEAN, GAMMA_STD, GAMMA1, SEED, TRUNCATE = 0.8, 100.0, 0.2, 0.05, 0.22, 1, 3.0
KERNELS = {"serial": False, "threaded": True}


def params(N):
    import hmfreduced as h
    g = h.draw_gamma(N, GAMMA_MEAN, GAMMA_STD, seed=SEED, gamma1=GAMMA1, truncate=TRUNCATE)
    return h.Params.from_Kbar(N, KBAR, F, g)


def warm_reference(path: Path) -> dict:
    """Oscillator 1 and the Omega-set mean after 60 forcing periods at N = 100 (cached in ``path``)."""
    if path.exists():
        return json.loads(path.read_text())
    import hmfreduced as h
    from hmfreduced._io import atomic_write
    p = params(100)
    T = 60 * TWO_PI
    r = h.simulate(p, transient=T - 16 * TWO_PI, window=16 * TWO_PI, n_sub=2)
    th, v = r.theta_final, r.dtheta_final
    ref = {"t": r.t_end, "theta1": float(th[0] % TWO_PI), "dtheta1": float(v[0]),
           "Theta": float(np.mean(th[1:]) % TWO_PI), "dTheta": float(np.mean(v[1:])), "N": 100,
           "periods": 60}
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda fh: fh.write(json.dumps(ref).encode()))
    return ref


def warm_state(N, ref):
    y = np.empty(2 * N)
    y[0], y[N] = ref["theta1"], ref["dtheta1"]
    y[1:N], y[N + 1:] = ref["Theta"], ref["dTheta"]
    return y


def child(N: int, threaded: bool, ref_path: str, spans) -> dict:
    """One timed run (in a fresh process); returns its measurements."""
    import warnings

    import numba

    import hmfreduced as h
    from hmfreduced.solve.methods import memory_estimate
    from hmfreduced.solve.options import default_transient
    warnings.simplefilter("ignore", RuntimeWarning)       # short sub-windows: costs, not rates
    ref = json.loads(Path(ref_path).read_text())
    p = params(N)
    y0 = warm_state(N, ref)
    t0 = round(ref["t"] / TWO_PI) * TWO_PI                # a whole number of periods: the force's phase
    # load the compiled code (the same for every N) outside the measurement, on a small problem so
    # that the high-water mark of the RSS afterwards is the interpreter and the code, not the arrays
    small = params(100)
    h.simulate(small, initial=warm_state(100, ref), t0=t0, transient=0.01, window=2 * TWO_PI, n_sub=2,
               threaded=threaded)
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    tr, win = spans
    c0, w0 = time.process_time(), time.perf_counter()
    r = h.simulate(p, initial=y0, t0=t0, transient=tr * TWO_PI, window=win * TWO_PI, n_sub=2,
                   threaded=threaded)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    st = r.stats
    return {
        "N": N, "threaded": threaded, "numba_threads": numba.get_num_threads(), "tree": str(TREE),
        "transient_tau": tr * TWO_PI, "window_tau": win * TWO_PI, "wall_s": wall,
        "ms_per_tau_transient": 1e3 * st["transient"]["wall_time"] / (tr * TWO_PI),
        "ms_per_tau_window": 1e3 * st["window"]["wall_time"] / (win * TWO_PI),
        "ms_per_tau_total": 1e3 * wall / ((tr + win) * TWO_PI), "cpu_per_wall": cpu / wall, "cpu_s": cpu,
        "nsteps": st["nsteps"], "nrejected": st["nrejected"], "nfev": st["nfev"],
        "rss_before": rss_before, "rss_peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        "estimate": memory_estimate(N, "dop853", n_sub=2),
        "load_before": os.getloadavg()[0], "w1_F": float(r.w_F[0]), "frequency_1": float(r.frequency[0]),
        "min_gamma": float(p.gamma.min()), "default_transient": float(default_transient(p)),
    }


def fit_exponent(Ns, ts):
    Ns, ts = np.asarray(Ns, float), np.asarray(ts, float)
    if len(Ns) < 2:
        return float("nan")
    return float(np.polyfit(np.log(Ns), np.log(ts), 1)[0])


def _run_child(N, threaded, spans, tree: Path | None) -> dict:
    env = dict(os.environ)
    if tree is not None:
        env["HMFREDUCED_BENCH_TREE"] = str(tree)
    res = subprocess.run([sys.executable, __file__, "--child", str(N), "1" if threaded else "0", str(spans[0]),
                          str(spans[1])], capture_output=True, text=True, cwd=HERE.parent, env=env)
    if res.returncode != 0:
        print(res.stderr, file=sys.stderr)
        raise SystemExit(f"child N={N} threaded={threaded} tree={tree} failed")
    return json.loads(res.stdout.strip().splitlines()[-1])


def measure(Ns, kernels, reps_of, spans_of, compare: Path | None):
    """Every (N, kernel, checkout, repetition) in its own process, interleaved; returns (rows, load averages)."""
    rows, loads = [], []
    trees = [None] if compare is None else [None, compare]
    for N in Ns:
        for rep in range(reps_of(N)):
            order = kernels if rep % 2 == 0 else kernels[::-1]
            for kernel in order:
                for tree in (trees if rep % 2 == 0 else trees[::-1]):
                    loads.append(os.getloadavg()[0])
                    row = _run_child(N, KERNELS[kernel], spans_of(N), tree)
                    row.update(rep=rep, kernel=kernel, checkout="compare" if tree is not None else "this")
                    rows.append(row)
                    print(f"N={N:>8} {kernel:8s} {row['checkout']:7s} rep {rep}: window "
                          f"{row['ms_per_tau_window']:.4g} ms/tau, transient {row['ms_per_tau_transient']:.4g} ms/tau, "
                          f"total {row['wall_s']:.1f} s, peak RSS {row['rss_peak'] / 2**20:.0f} MB, "
                          f"load {row['load_before']:.1f}", file=sys.stderr, flush=True)
    return rows, loads


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--N", type=int, nargs="+", default=sorted(SPANS))
    ap.add_argument("--reps", type=int, default=None, help="repetitions per N (default: 3, 2 for N >= 1e5)")
    ap.add_argument("--quick", action="store_true", help="N = 1e2, 1e3, 1e4, 2 repetitions")
    ap.add_argument("--periods", type=float, nargs=2, metavar=("TRANSIENT", "WINDOW"), default=None,
                    help="forcing periods of the transient and of the window at every N (default: SPANS by N)")
    ap.add_argument("--kernels", nargs="+", choices=sorted(KERNELS), default=["serial", "threaded"])
    ap.add_argument("--compare", type=Path, default=None, help="another checkout, run side by side (e.g. today's main)")
    ap.add_argument("--out", default=None, help="JSON output (default bench/results-size[-quick].json)")
    ap.add_argument("--child", nargs=4, metavar=("N", "THREADED", "T", "W"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    ref_path = HERE / "build" / "size_warm_state.json"
    if a.child:
        print(json.dumps(child(int(a.child[0]), a.child[1] == "1", str(ref_path), (float(a.child[2]),
                                                                                   float(a.child[3])))))
        return 0
    Ns = [100, 1000, 10_000] if a.quick else a.N
    out = Path(a.out) if a.out else HERE / ("results-size-quick.json" if a.quick else "results-size.json")
    ref = warm_reference(ref_path)
    print(f"warm reference: {ref}", file=sys.stderr)
    t_start = time.perf_counter()
    rows, loads = measure(Ns, a.kernels, lambda N: a.reps or (2 if a.quick else REPS.get(N, 2)),
                          lambda N: tuple(a.periods) if a.periods else SPANS.get(N, (1, 2)),
                          a.compare.resolve() if a.compare else None)
    summary = summarise(rows, Ns, a.kernels)
    import numba
    meta = {"machine": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
            "wall_s": time.perf_counter() - t_start,
            "load_average_during": [min(loads), float(np.median(loads)), max(loads)],
            "command": " ".join(["bench/size_bench.py"] + (argv if argv is not None else sys.argv[1:])),
            "compare": str(a.compare) if a.compare else None, "warm_reference": ref, "truncate": TRUNCATE}
    from hmfreduced._io import atomic_write
    atomic_write(out, lambda fh: fh.write(json.dumps({"meta": meta, "rows": rows, "summary": summary},
                                                     indent=1).encode()))
    print(render(summary, meta))
    return 0


_KEYS = ("ms_per_tau_window", "ms_per_tau_transient", "ms_per_tau_total", "cpu_per_wall", "rss_peak", "rss_before",
         "nsteps", "nfev", "wall_s", "cpu_s")


def _medians(rs) -> dict:
    line = {k: float(np.median([r[k] for r in rs])) for k in _KEYS}
    line["ms_per_tau_window_min"] = float(min(r["ms_per_tau_window"] for r in rs))
    return line


def _paired(rows, N, key, a, b):
    """Median over repetitions of row a's key / row b's key (a, b: (kernel, checkout) run back to back)."""
    ratios = []
    for rep in sorted({r["rep"] for r in rows if r["N"] == N}):
        x = [r for r in rows if r["N"] == N and r["rep"] == rep and (r["kernel"], r["checkout"]) == a]
        y = [r for r in rows if r["N"] == N and r["rep"] == rep and (r["kernel"], r["checkout"]) == b]
        if x and y:
            ratios.append(x[0][key] / y[0][key])
    return float(np.median(ratios)) if ratios else float("nan")


def summarise(rows, Ns, kernels):
    table = []
    checkouts = sorted({r["checkout"] for r in rows}, reverse=True)       # "this", then "compare"
    for N in Ns:
        line = {"N": N}
        for kernel in kernels:
            for co in checkouts:
                rs = [r for r in rows if r["N"] == N and r["kernel"] == kernel and r["checkout"] == co]
                line[f"{kernel}/{co}"] = _medians(rs)
            if "compare" in checkouts:
                line[f"{kernel}/speedup"] = {k: _paired(rows, N, k, (kernel, "compare"), (kernel, "this")) for k in
                                             ("ms_per_tau_window", "ms_per_tau_transient", "wall_s", "cpu_s")}
        if {"serial", "threaded"} <= set(kernels):
            line["threads_speedup_paired_median"] = _paired(rows, N, "ms_per_tau_window", ("serial", "this"),
                                                            ("threaded", "this"))
        r0 = [r for r in rows if r["N"] == N][0]
        line.update({k: r0[k] for k in ("transient_tau", "window_tau", "min_gamma", "default_transient", "estimate")})
        t = line[f"{kernels[0]}/this"]
        line["bytes_per_osc"] = (t["rss_peak"] - t["rss_before"]) / N
        table.append(line)
    big = [row for row in table if row["N"] >= 10_000]
    exps = {k: fit_exponent([row["N"] for row in big], [row[f"{k}/this"]["ms_per_tau_window"] for row in big])
            for k in kernels}
    return {"table": table, "exponent_window_N_ge_1e4": exps, "kernels": kernels, "checkouts": checkouts}


def render(summary, meta) -> str:
    lines = [f"Machine: {meta['machine']}, {meta['cores']} cores; Python {meta['python']}, numpy {meta['numpy']}, "
             f"numba {meta['numba']}. Run: `{meta['command']}`, {meta['wall_s'] / 60:.1f} min; 1-min load "
             f"average during the run {meta['load_average_during'][0]:.1f}-{meta['load_average_during'][2]:.1f} "
             f"(median {meta['load_average_during'][1]:.1f}).", "",
             "| N | kernel | timed transient + window (tau) | window ms/tau | transient ms/tau | total s (CPU s) | steps | "
             "peak RSS (MB) | arrays (peak - before) B/osc | compare: window ms/tau | transient ms/tau | total s (CPU s) "
             "| peak RSS (MB) (arrays) | speed-up window / transient / total / CPU (paired) |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for row in summary["table"]:
        for kernel in summary["kernels"]:
            s = row[f"{kernel}/this"]
            text = (f"| {row['N']:.0e} | {kernel} | {row['transient_tau']:.3g} + {row['window_tau']:.3g} | "
                    f"{s['ms_per_tau_window']:.4g} | {s['ms_per_tau_transient']:.4g} | {s['wall_s']:.3g} "
                    f"({s['cpu_s']:.3g}) | "
                    f"{s['nsteps']:.0f} | {s['rss_peak'] / 2**20:.0f} | "
                    f"{(s['rss_peak'] - s['rss_before']) / row['N']:.0f} |")
            c = row.get(f"{kernel}/compare")
            if c:
                sp = row[f"{kernel}/speedup"]
                text += (f" {c['ms_per_tau_window']:.4g} | {c['ms_per_tau_transient']:.4g} | {c['wall_s']:.3g} "
                         f"({c['cpu_s']:.3g}) | {c['rss_peak'] / 2**20:.0f} "
                         f"({(c['rss_peak'] - c['rss_before']) / row['N']:.0f} B/osc) | **{sp['ms_per_tau_window']:.2f}** / "
                         f"{sp['ms_per_tau_transient']:.2f} / {sp['wall_s']:.2f} / {sp['cpu_s']:.2f} |")
            else:
                text += " | | | | |"
            lines.append(text)
    e = summary["exponent_window_N_ge_1e4"]
    lines += ["", "Fitted exponent of window time per unit tau vs N over N >= 1e4: "
              + ", ".join(f"{k} {v:.3f}" for k, v in e.items()) + "."]
    sp = [f"{row['N']:.0e}: {row['threads_speedup_paired_median']:.2f}" for row in summary["table"]
          if "threads_speedup_paired_median" in row]
    if sp:
        lines.append("Threaded over serial (window, paired medians): " + ", ".join(sp) + ".")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
