"""Roofline of the default method: bytes and flops per oscillator per DOP853 step, the machine's streaming bandwidth
(measured here), and how close each piece of a step comes to it.

    .venv/bin/python bench/roofline.py                 # ~2 min; writes bench/results-roofline.json
    .venv/bin/python bench/roofline.py --N 10000 1000000 --reps 9

A DOP853 step of the full model, Eqs. (4)/(5) (mot1)/(motn), is made of (per oscillator, 2 components):

* ``kernel``: 12 right-hand sides (11 stages, the FSAL stage after acceptance), each two passes over the
  oscillators: the mean field (sin and cos of theta_n, their sums), then the forces and the derivative
  (hmfreduced.model.full._rhs); in the averaging window 8 of them (the stages of nonzero weight) also write the
  integrands Q (4 values per oscillator);
* ``stages``: the 11 stage arguments y + h sum_j a_sj k_j over their nonzero coefficients (solve/_tableau.py);
* ``solution``: ynew = y + h sum_j b_j k_j and the error sums, one pass;
* ``accept``: y <- ynew, the FSAL stage becomes stage 0, and in the window the quadrature of Q into the 8N + 2
  accumulators.

Bytes count each array element read or written once per pass, as STREAM counts (a written cache line is not
counted twice); flops count the additions, multiplications and divisions of the source (sincos: 58 per angle).
The bandwidth is STREAM's triad (a = b + s c) and a read-only sum, on 1 and 2 threads, in cache (1 MB) and out of
cache (384 MB); each piece is timed alone, serially, on the same arrays a run uses (medians of interleaved
repetitions; the stepper's pieces block by block, as a step runs them), and its achieved bandwidth (bytes / time)
is compared with the triad's.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numba
import numpy as np

# scipy's DOP853 tables, which solve/_tableau.py unrolls (no public name in scipy)
from scipy.integrate._ivp import dop853_coefficients as _dop

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hmfreduced._io import atomic_write_text  # noqa: E402
from hmfreduced.model import full  # noqa: E402
from hmfreduced.model.sincos import sincos_array  # noqa: E402
from hmfreduced.solve import _blocks, _tableau, steppers  # noqa: E402  (the stepper's pieces, block by block)

DOUBLE = 8
#: additions, multiplications, divisions of one model.sincos call (its source, the selects not counted)
SINCOS_FLOPS = 58
#: per oscillator and evaluation: the forces (fO 4, fG 2, fF 4, their sum 2) and the mean-field sums (2)
FORCE_FLOPS = 14
#: the window's three powers P = f theta'
POWER_FLOPS = 3
#: seconds per timing sample (far above the timer's resolution)
SAMPLE_SECONDS = 0.05
STREAM_SIZES_MB = (1, 384)


@numba.njit(cache=False)
def _triad(a, b, c, s):
    for i in range(a.shape[0]):
        a[i] = b[i] + s * c[i]


@numba.njit(cache=False, parallel=True)
def _triad_2(a, b, c, s):
    n = a.shape[0]
    m = (n + 63) // 64
    for lane in numba.prange(64):
        lo = lane * m
        hi = min(n, lo + m)
        for i in range(lo, hi):
            a[i] = b[i] + s * c[i]


@numba.njit(cache=False)
def _read(b):
    s0 = s1 = s2 = s3 = 0.0
    for i in range(0, b.shape[0] - 3, 4):
        s0 += b[i]
        s1 += b[i + 1]
        s2 += b[i + 2]
        s3 += b[i + 3]
    return s0 + s1 + s2 + s3


def _time(f, reps):
    """Median and minimum seconds of f() over reps samples of >= SAMPLE_SECONDS each."""
    f()
    t = time.perf_counter()
    f()
    inner = max(1, int(SAMPLE_SECONDS / max(time.perf_counter() - t, 1e-9)))
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(inner):
            f()
        ts.append((time.perf_counter() - t) / inner)
    return float(np.median(ts)), float(min(ts))


def stream(reps) -> list:
    """GB/s of the triad (24 B per element) on 1 and 2 threads and of a read-only sum (8 B), in and out of cache."""
    rows = []
    for mb in STREAM_SIZES_MB:
        n = mb * 2**20 // (3 * DOUBLE)
        a, b, c = np.zeros(n), np.ones(n), np.ones(n)
        for name, f, nbytes in (("triad, 1 thread", lambda: _triad(a, b, c, 0.5), 3 * DOUBLE * n),
                                ("triad, 2 threads", lambda: _triad_2(a, b, c, 0.5), 3 * DOUBLE * n),
                                ("read, 1 thread", lambda: _read(b), DOUBLE * n)):
            med, best = _time(f, reps)
            rows.append({"test": name, "working_set_MB": mb, "GB_s": nbytes / med / 1e9, "GB_s_best": nbytes / best / 1e9})
    return rows


def counts() -> dict:
    """Bytes and flops per oscillator per step of each piece (module docstring), from the generated tableau."""
    nnz = {s: int(np.count_nonzero(_dop.A[s, :s])) for s in range(1, _blocks.N_STAGES)}
    n_b = int(_tableau.QUAD_STAGES.shape[0])
    stage_reads = sum(nnz.values()) + 11                       # the stages' k_j and y, per component
    c = {
        "kernel": {"bytes": 12 * 9 * DOUBLE, "flops": 12 * (SINCOS_FLOPS + FORCE_FLOPS)},
        "stages": {"bytes": 2 * (stage_reads + 11) * DOUBLE, "flops": 2 * sum(2 * v + 2 for v in nnz.values())},
        "solution": {"bytes": 2 * (n_b + 2) * DOUBLE, "flops": 2 * (3 * 2 * n_b + 2 + 3 + 2 + 4)},
        "accept": {"bytes": 2 * 4 * DOUBLE, "flops": 0},
    }
    window = {k: dict(v) for k, v in c.items()}
    window["kernel"]["bytes"] += (n_b * 4) * DOUBLE           # Q written by the weighted stages (8 of 12)
    window["kernel"]["flops"] += n_b * POWER_FLOPS
    # accept: read the 8 Q rows, read and write both accumulator blocks, copy Q's FSAL row
    window["accept"]["bytes"] += (4 * n_b + 2 * 2 * 4 + 2 * 4) * DOUBLE
    window["accept"]["flops"] += 2 * 4 * 2 * n_b
    return {"transient": c, "window": window}


def pieces(N, reps) -> dict:
    """Seconds per step of each piece at N (serial), transient and window."""
    rng = np.random.default_rng(1)
    gamma = rng.uniform(0.15, 0.25, N)
    y = np.concatenate([rng.uniform(-50, 50, N), rng.normal(1.0, 0.3, N)])
    work = np.empty((2, N))
    out = {}
    for phase, n_q in (("transient", 0), ("window", 4 * N + 1)):
        w = steppers.dop853_work(2 * N, n_q, 2 if n_q else 0, np.array([0.0, 50.0, 2.0]) if n_q else np.zeros(0), 0,
                                 rtol=1e-10, atol=1e-12, n_err=2 * N, max_chunk=1, threaded=False)
        w.Kw[:] = rng.normal(size=w.Kw.shape)
        w.Kd[:] = rng.normal(size=w.Kd.shape)
        ys = np.concatenate([y, np.zeros(2 * n_q)])
        row = w.Kw[1]

        def kernel():
            full._rhs(3.0, y, row, gamma, 0.8, 0.8 / N, 100.0, work, n_q > 0, 0.0, 50.0, 2)

        def kernel_dyn():
            full._rhs(3.0, y, w.Kd[0], gamma, 0.8, 0.8 / N, 100.0, work, False, 0.0, 50.0, 2)

        def stages():
            for s in range(1, _blocks.N_STAGES):
                steppers._stage_argument(s, 0.1, y, w)

        def solution():
            steppers._solution_sums(0.1, y, w)

        def accept():
            steppers._accept(ys, w, 0.1)

        k_w, k_d = _time(kernel, reps)[0], _time(kernel_dyn, reps)[0]
        n_w = int(_tableau.QUAD_STAGES.shape[0]) if n_q else 12
        out[phase] = {"kernel": n_w * k_w + (12 - n_w) * k_d, "stages": _time(stages, reps)[0],
                      "solution": _time(solution, reps)[0], "accept": _time(accept, reps)[0]}
    return out


def sincos_rate(reps) -> float:
    """ns per angle of sincos_array in L1 (4096 angles): the compute-bound ceiling of the kernels' sin/cos."""
    x = np.random.default_rng(2).uniform(-1e3, 1e3, 4096)
    s, c = np.empty_like(x), np.empty_like(x)
    return _time(lambda: sincos_array(x, s, c), reps)[0] / x.size * 1e9


def render(res) -> str:
    triad = {r["working_set_MB"]: r["GB_s"] for r in res["stream"] if r["test"] == "triad, 1 thread"}
    lines = ["| test | working set (MB) | GB/s (median) | best |", "|---|---:|---:|---:|"]
    lines += [f"| {r['test']} | {r['working_set_MB']} | {r['GB_s']:.1f} | {r['GB_s_best']:.1f} |" for r in res["stream"]]
    lines += ["", f"sincos_array in L1: {res['sincos_ns']:.2f} ns per angle ({SINCOS_FLOPS / res['sincos_ns']:.1f} GFlop/s).",
              "", "| N | phase | piece | bytes/osc/step | flops/osc/step | ns/osc/step | GB/s | of the triad out of cache | "
              "GFlop/s |", "|---:|---|---|---:|---:|---:|---:|---:|---:|"]
    bw = triad[max(triad)]
    for N, ph in res["pieces"].items():
        for phase, t in ph.items():
            tot_b = tot_f = tot_t = 0.0
            for piece, sec in t.items():
                c = res["counts"][phase][piece]
                ns = sec / int(N) * 1e9
                tot_b, tot_f, tot_t = tot_b + c["bytes"], tot_f + c["flops"], tot_t + ns
                lines.append(f"| {int(N):.0e} | {phase} | {piece} | {c['bytes']} | {c['flops']} | {ns:.1f} | "
                             f"{c['bytes'] / ns:.1f} | {c['bytes'] / ns / bw:.0%} | {c['flops'] / ns:.2f} |")
            lines.append(f"| {int(N):.0e} | {phase} | **step** | {tot_b:.0f} | {tot_f:.0f} | {tot_t:.1f} | "
                         f"{tot_b / tot_t:.1f} | {tot_b / tot_t / bw:.0%} | {tot_f / tot_t:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results-roofline.json")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = {"stream": stream(a.reps), "sincos_ns": sincos_rate(a.reps), "counts": counts(),
           "pieces": {str(N): pieces(N, a.reps) for N in a.N}}
    res["meta"] = {"wall_s": time.perf_counter() - t0, "load_average": os.getloadavg(), "numba": numba.__version__,
                   "threads": numba.get_num_threads(), "date": time.strftime("%Y-%m-%d %H:%M")}
    atomic_write_text(a.out, json.dumps(res, indent=1) + "\n")
    print(render(res))
    print(f"({res['meta']['wall_s']:.0f} s, load {res['meta']['load_average'][0]:.1f}; wrote {a.out})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
