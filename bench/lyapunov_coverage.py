"""Do the Lyapunov exponents' error bars cover the exact exponents of regime 1a?

    .venv/bin/python bench/lyapunov_coverage.py [--N 6 8 20] [--k 12 4 6] [--draws 8] [--seeds 3 3 2]
                                                [--transient T] [--align A] [--out bench/results-lyapunov-coverage.json]

For each N: damping draws gamma = draw_gamma(N, 0.1, 0.02, seed=1..draws), K = N (k = 1, <gamma>/k = 0.1), F = 10
(N = 6) or 20; the exact exponents from :func:`hmfreduced.studies.stability.floquet_1a` (Newton on the locked state,
eigenvalues of the co-rotating frame's Jacobian), and :func:`hmfreduced.studies.stability.lyapunov` with its
defaults (the default transient, lengthened to one window for the alignment) or the given ``--transient`` (then the
alignment is the whole transient), from the locked state displaced by 1e-3, for several seeds of the initial tangent
vectors and intervals. Prints and writes max and quantiles of |estimate - exact| /
error bar (<= 1: covered).
"""
from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import numpy as np

import hmfreduced as h
from hmfreduced.studies.stability import floquet_1a, lyapunov


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[6, 8, 20])
    ap.add_argument("--k", type=int, nargs="+", default=[12, 4, 6])
    ap.add_argument("--seeds", type=int, nargs="+", default=[3, 3, 2])
    ap.add_argument("--draws", type=int, default=8)
    ap.add_argument("--transient", type=float, default=None, help="default: the library's (aligning over a window)")
    ap.add_argument("--align", type=float, default=None, help="alignment span (default: the transient's, <= window)")
    ap.add_argument("--interval", type=float, default=None, help="re-orthonormalisation interval (default: the library's)")
    ap.add_argument("--tangent-rtol", type=float, default=None, help="tangent vectors' tolerance (default: the library's)")
    ap.add_argument("--out", default="bench/results-lyapunov-coverage.json")
    a = ap.parse_args()
    rows, everything = [], []
    for N, k, seeds in zip(a.N, a.k, a.seeds):
        z_all = []
        for draw in range(1, a.draws + 1):
            p = h.Params(N=N, K=float(N), F=10.0 if N <= 6 else 20.0, gamma=h.draw_gamma(N, 0.1, 0.02, seed=draw))
            fl = floquet_1a(p)
            for seed in range(seeds):
                kw = {n: v for n, v in (("interval", a.interval), ("tangent_rtol", a.tangent_rtol)) if v is not None}
                r = lyapunov(p, k=k, initial=fl.state(0.0) + 1e-3, transient=a.transient, align=a.align, seed=seed,
                             exact="never", **kw)
                z = np.abs(r.exponents - fl.exponents[:k]) / r.exponents_err
                z_all.extend(z)
                rows.append({"N": N, "k": k, "draw": draw, "seed": seed, "z": z.tolist(),
                             "err": r.exponents_err.tolist(), "verdict": r.verdict, "align": r.align})
                print(f"N={N} k={k} draw {draw} seed {seed}: max |error|/bar {z.max():.2f}, error bars "
                      f"{r.exponents_err.min():.1e}-{r.exponents_err.max():.1e}, verdict {r.verdict}", flush=True)
        z_all = np.array(z_all)
        everything.extend(z_all)
        print(f"N={N}: {z_all.size} exponents, |error|/bar median {np.median(z_all):.2f}, 90% "
              f"{np.quantile(z_all, 0.9):.2f}, max {z_all.max():.2f}")
    everything = np.array(everything)
    summary = {"n": int(everything.size), "median": float(np.median(everything)),
               "q90": float(np.quantile(everything, 0.9)), "max": float(everything.max()),
               "covered": float(np.mean(everything <= 1))}
    print(f"all: {summary['n']} exponents, median {summary['median']:.2f}, max {summary['max']:.2f}, covered "
          f"{summary['covered']:.1%}")
    meta = {"machine": platform.platform(), "transient": a.transient, "align": a.align, "interval": a.interval,
            "tangent_rtol": a.tangent_rtol, "hmfreduced": h.__version__}
    Path(a.out).write_text(json.dumps({"meta": meta, "summary": summary, "rows": rows}, indent=1))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
