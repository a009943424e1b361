"""Cost of the branches: a 200-point branch with stability at N = 100, Hill's multipliers against a monodromy, and
the harmonic balance at one point against a full-model run -- side by side in one run (same machine state).

* a 200-point branch (``continue_branch``, Floquet multipliers at every point) of regime 1b in F in [20, 100] at
  N = 100 (Fig. 3A's damping), for the first-order (two-body) and the second-order reduced model, and the
  second-order one without stability;
* one point's stability of the second-order model (its deviations couple back: a 2(N+1) = 202-dimensional
  variational problem) by Hill's method in the block structure (the package) against the monodromy matrix
  integrated along the same orbit (DOP853, scipy, dense 202 x 202 products: the earlier approach): seconds per
  point and the largest difference of the 8 largest multipliers, at a regime-1b and a regime-2 point;
* the harmonic balance with H = 3 at one point (Fig. 3A), both forms, against ``hmfreduced.simulate`` of the full
  model (default method) at the same point.

CPU seconds (``time.process_time``) are reported beside wall seconds: the machine is shared, and CPU time is what the
code costs. ``--quick``: N = 8, 20 points, no monodromy (a check that the script runs, not a measurement).
Writes bench/results-branches.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from hmfreduced.cases import CASES  # noqa: E402
from hmfreduced.harmonic import balance, floquet  # noqa: E402
from hmfreduced.solve.simulate import simulate  # noqa: E402
from hmfreduced.studies.branches import continue_branch  # noqa: E402


def timed(fn, reps=1):
    """(best wall seconds, CPU seconds of that repetition, result)."""
    best, cpu, out = float("inf"), float("inf"), None
    for _ in range(reps):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        t, c = time.perf_counter() - t0, time.process_time() - c0
        if t < best:
            best, cpu = t, c
    return best, cpu, out


def hill_vs_monodromy(p, regime):
    s = balance.solve(p, regime, 3, form="second-order")
    t_h, c_h, st = timed(lambda: floquet.stability(s), reps=3)
    t_m, c_m, Phi = timed(lambda: floquet.monodromy(s, rtol=1e-10))
    mono = np.linalg.eigvals(Phi)
    # each Hill multiplier against the nearest of the monodromy's: the refined ones and the block estimates apart,
    # the estimates' differences against their error bars (|mu| T times the exponent's bar)
    d = np.array([float(np.min(np.abs(mono - z))) for z in st.multipliers])
    bars = np.abs(st.multipliers) * st.period * st.errors
    top = mono[np.argsort(-np.abs(mono))]
    return {"regime": regime, "F": p.F, "Kbar": p.Kbar, "hill_seconds": t_h, "hill_cpu": c_h, "monodromy_seconds": t_m,
            "monodromy_cpu": c_m, "ratio_cpu": c_m / c_h, "method": st.method,
            "deciding_hill": [st.deciding.real, st.deciding.imag],
            "deciding_difference": float(np.min(np.abs(top[:3] - st.deciding))),
            "max_difference_refined": float(d[st.exact].max()),
            "max_difference_estimates": float(d[~st.exact].max()) if (~st.exact).any() else 0.0,
            "max_estimate_difference_over_bar": float((d[~st.exact] / bars[~st.exact]).max())
            if (~st.exact).any() else 0.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    N, n_pts = (8, 20) if args.quick else (100, 200)
    p = replace(CASES["fig3A"], N=N).params()
    floquet.stability(balance.solve(p, "1b", 3, form="second-order"))            # warm numba's force kernels
    res = {"N": N, "points": n_pts}

    def branch(form, stability):
        # F in [20, 100] from 20: the step is capped so that the branch takes n_pts points in one direction
        return timed(lambda: continue_branch(p, "1b", "F", 20.0, 100.0, start=20.0, harmonics=3, form=form,
                                             ds=80.0 / n_pts, ds_max=80.0 / (n_pts - 1), max_points=n_pts,
                                             stability=stability))

    for form, stab in (("two-body", True), ("second-order", True), ("second-order", False)):
        t, c, br = branch(form, stab)
        key = f"branch_{form}_{'with' if stab else 'without'}_stability"
        res[key] = {"seconds": t, "cpu": c, "points": len(br.lam), "cpu_per_point": c / len(br.lam)}
    if not args.quick:
        res["hill_vs_monodromy"] = [hill_vs_monodromy(p, "1b"),
                                    hill_vs_monodromy(replace(CASES["fig3A"], N=N, Kbar=0.1, F=0.8).params(), "2")]
    for form in balance.FORMS:
        t, c, _ = timed(lambda: balance.solve(p, "1b", 3, form=form), reps=3)
        res[f"hb_{form}"] = {"seconds": t, "cpu": c}
    t, c, _ = timed(lambda: simulate(p))
    res["full_simulate"] = {"seconds": t, "cpu": c}
    for form in balance.FORMS:
        res[f"ratio_full_over_hb_{form}_cpu"] = c / res[f"hb_{form}"]["cpu"]
    print(json.dumps(res, indent=1))
    if not args.quick:
        (HERE / "results-branches.json").write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
