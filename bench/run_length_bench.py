"""Points per CPU-hour of the atlas's runs: the run length read from the state against the fixed run length.

Run from the repository root::

    .venv/bin/python bench/run_length_bench.py            # N = 100, 6 points of the docs atlas's plane (~3 min)
    .venv/bin/python bench/run_length_bench.py --quick    # N = 20: checks that it runs, measures little

Each point of the docs atlas's (F, Kbar) plane (Fig. 3A's damping: <gamma> = 0.2, sigma = 0.05, seed 1,
gamma_1 = 0.22) is run from rest with the default fixed run (transient 60/min(gamma), window 8 x 32 periods) and with
``RunOptions(error_target=e)``, side by side (alternating, so that the load of the shared cores affects both), and
timed in CPU seconds of this process. Reported: the CPU time of each, their ratio (points per CPU-hour gained), and
the largest deviation of oscillator 1's rates between the two relative to the early-stopped run's error bar (<= 1:
the error bars cover the difference) and to the rate (the accuracy reached). Output: a markdown table on stdout,
JSON with ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import hmfreduced as h  # noqa: E402

POINTS = [(0.1, 0.1), (1.0, 0.27), (10.0, 0.8), (100.0, 0.8), (3.0, 10.0), (30.0, 30.0)]   # (F, Kbar)
RATES = ("w_Omega", "w_Gamma", "w_F")


def _cpu(fn):
    t = time.process_time()
    r = fn()
    return r, time.process_time() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--target", type=float, default=1e-3)
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    N = 20 if a.quick else 100
    g = h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22)
    h.simulate(h.Params.from_Kbar(N, 0.8, 1.0, g), h.RunOptions(transient=0.0, window=2 * 12 * 2 * np.pi, n_sub=2))
    rows = []
    for F, Kbar in POINTS:
        p = h.Params.from_Kbar(N, Kbar, F, g)
        fixed, t_fixed = _cpu(lambda: h.simulate(p, h.RunOptions()))
        short, t_short = _cpu(lambda: h.simulate(p, h.RunOptions(error_target=a.target)))
        dev_bar = max(float(abs(getattr(short, k)[0] - getattr(fixed, k)[0]) / max(getattr(short, k + "_err")[0]
                                                                                   + getattr(fixed, k + "_err")[0], 1e-300))
                      for k in RATES)
        dev_rel = max(float(abs(getattr(short, k)[0] - getattr(fixed, k)[0]) / abs(getattr(fixed, k)[0])) for k in RATES)
        rows.append({"F": F, "Kbar": Kbar, "regime": h.classify(fixed).regime, "regime_short": h.classify(short).regime,
                     "cpu_fixed": t_fixed, "cpu_short": t_short,
                     "tau_fixed": fixed.settings["transient"] + fixed.settings["window"],
                     "tau_short": short.settings["transient"] + short.settings["window"],
                     "stationary": bool(short.settings["stationary"]), "dev_over_bars": dev_bar, "dev_rel": dev_rel})
        print(f"F={F} Kbar={Kbar}: {t_fixed:.2f} s / {t_short:.2f} s", file=sys.stderr, flush=True)
    tf, ts = sum(r["cpu_fixed"] for r in rows), sum(r["cpu_short"] for r in rows)
    print("| F | Kbar | regime (fixed / from the state) | CPU s fixed | CPU s from the state | tau fixed | tau from the "
          "state | stationary | max dev / error bars | max rel. dev |\n|---:|---:|---|---:|---:|---:|---:|---|---:|---:|")
    for r in rows:
        print(f"| {r['F']:g} | {r['Kbar']:g} | {r['regime']} / {r['regime_short']} | {r['cpu_fixed']:.2f} | "
              f"{r['cpu_short']:.2f} | {r['tau_fixed']:.0f} | {r['tau_short']:.0f} | {r['stationary']} | "
              f"{r['dev_over_bars']:.2g} | {r['dev_rel']:.2g} |")
    print(f"\nN = {N}, target {a.target:g}: CPU {tf:.1f} s fixed, {ts:.1f} s from the state: {tf / ts:.2f}x the points "
          f"per CPU-hour")
    if a.out:
        a.out.write_text(json.dumps({"N": N, "target": a.target, "rows": rows, "ratio": tf / ts}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
