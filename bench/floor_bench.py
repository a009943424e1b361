"""Floor comparison: hmfreduced's default method against a compiled-loop DOP853, and the paper's RK4.

    .venv/bin/python bench/floor_bench.py [--N 100 10000] [--reps 7] [--out bench/results-floor.json]
    .venv/bin/python bench/floor_bench.py --N 100000 --periods 2 --warm 20 --reps 3

Problem: Fig. 3A's case (Kbar = 0.8, F = 100, gamma = draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22)),
the dynamics (2N states) over 20 forcing periods from a warm state (a stationary run's end state,
continued: the force's phase is continuous). Methods, side by side in one process, interleaved
repetitions, medians:

* ``hmf-dop853``: hmfreduced's default method (``hmfreduced.solve.steppers.dop853_chunk`` compiled with
  the full model's kernel), driven exactly as :func:`hmfreduced.solve.integrate.run_model` drives it;
* ``numbalsoda-dop853``: Hairer's DOP853 in C++ (the ``numbalsoda`` package, used only here)
  driving a numba ``cfunc`` right-hand side with the same O(N) mean field, each oscillator's sin and cos
  computed once (libm, through numba) and kept for the force loop; the compiled-loop floor;
* ``hmf-rk4``: the paper's RK4 at dt = 2 pi/100 (hmfreduced's ``method='rk4'``).

Every method's final state is compared with a DOP853 reference at rtol 1e-13. Requires
``pip install numbalsoda`` (not a dependency of hmfreduced).
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from numba import carray, cfunc, types

import hmfreduced as h
from hmfreduced._io import atomic_write_text
from hmfreduced.model import full
from hmfreduced.model.contract import Phase
from hmfreduced.solve.methods import METHOD_TABLE
from hmfreduced.solve.options import RunOptions

TWO_PI = 2 * math.pi
SIG = types.void(types.double, types.CPointer(types.double), types.CPointer(types.double),
                 types.CPointer(types.double))


def make_cfunc(N: int):
    """The right-hand side as a C callback; data = [Kbar, k, F, gamma (N), scratch for sin and cos (2N)]."""
    @cfunc(SIG)
    def rhs(t, u_, du_, p_):
        u = carray(u_, (2 * N,))
        du = carray(du_, (2 * N,))
        p = carray(p_, (3 + 3 * N,))
        Kbar, k, F = p[0], p[1], p[2]
        sn = p[3 + N:3 + 2 * N]
        cn = p[3 + 2 * N:3 + 3 * N]
        C = 0.0
        S = 0.0
        sn[0] = math.sin(u[0])
        cn[0] = math.cos(u[0])
        for n in range(1, N):             # one pass: sin, cos and the Omega-set's sums
            sn[n] = math.sin(u[n])
            cn[n] = math.cos(u[n])
            C += cn[n]
            S += sn[n]
        C /= N - 1
        S /= N - 1
        s1 = sn[0]
        c1 = cn[0]
        for n in range(N):
            f = Kbar * (S * cn[n] - C * sn[n]) - p[3 + n] * u[N + n]
            if n == 0:
                f += F * math.sin(t - u[0])
            else:
                f += k * (s1 * cn[n] - c1 * sn[n])
            du[n] = u[N + n]
            du[N + n] = f
    return rhs


def hmf_advance(p, y0, t0, t1, method, rtol, atol):
    model = full.model(p)
    # RK4 has a fixed step: RunOptions refuses tolerances for it
    opts = RunOptions(method=method) if method == "rk4" else RunOptions(method=method, rtol=rtol, atol=atol)
    drv = METHOD_TABLE[method](model, Phase(), opts, n_out=model.n_state)
    drv.start(t0, y0)
    ys, _ = drv.advance(np.array([t1]))
    return ys[-1], drv.nsteps, drv.nfev


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[100, 10000])
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--periods", type=float, default=20.0)
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--warm", type=float, default=300.0, help="transient (tau) of the run whose end state starts them")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("results-floor.json"))
    a = ap.parse_args()
    from numbalsoda import dop853 as nbl_dop853

    results = []
    for N in a.N:
        g = h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22)
        p = h.Params.from_Kbar(N, 0.8, 100.0, g)
        warm = h.simulate(p, transient=a.warm, window=2 * 12 * TWO_PI, n_sub=2)
        t0, y0 = warm.t_end, warm.state.copy()
        t1 = t0 + a.periods * TWO_PI
        rtol, atol = a.rtol, a.rtol * 1e-2
        ref, _, _ = hmf_advance(p, y0, t0, t1, "dop853", 1e-13, 1e-15)
        data = np.concatenate([[p.Kbar, p.k, p.F], p.gamma, np.zeros(2 * N)])
        fp = make_cfunc(N).address
        t_eval = np.array([t0, t1])
        # warm up every compiled path once
        nbl_dop853(fp, y0.copy(), t_eval, data=data, rtol=rtol, atol=atol, mxstep=10**8)
        hmf_advance(p, y0, t0, t0 + 1.0, "dop853", rtol, atol)
        hmf_advance(p, y0, t0, t0 + 1.0, "rk4", rtol, atol)
        times = {"hmf-dop853": [], "numbalsoda-dop853": [], "hmf-rk4": []}
        info = {}
        for rep in range(a.reps):
            order = list(times)[rep % 3:] + list(times)[:rep % 3]
            for name in order:
                c = time.perf_counter()
                if name == "numbalsoda-dop853":
                    usol, ok = nbl_dop853(fp, y0.copy(), t_eval, data=data, rtol=rtol, atol=atol, mxstep=10**8)
                    assert ok
                    y, steps, nfev = usol[-1], None, None
                else:
                    y, steps, nfev = hmf_advance(p, y0, t0, t1, name.split("-")[1], rtol, atol)
                times[name].append(time.perf_counter() - c)
                info[name] = {"steps": steps, "nfev": nfev,
                              "err_theta": float(np.max(np.abs(y[:N] - ref[:N]))),
                              "err_dtheta": float(np.max(np.abs(y[N:] - ref[N:])))}
        span = t1 - t0
        row = {"N": N, "span_tau": span, "rtol": rtol}
        for name, ts in times.items():
            row[name] = dict(info[name], median_s=float(np.median(ts)), min_s=float(np.min(ts)),
                             max_s=float(np.max(ts)), ms_per_tau=1e3 * float(np.median(ts)) / span)
        row["ratio_hmf_over_floor"] = row["hmf-dop853"]["median_s"] / row["numbalsoda-dop853"]["median_s"]
        results.append(row)
        print(f"N={N}: " + ", ".join(f"{k} {row[k]['ms_per_tau']:.3f} ms/tau (err {row[k]['err_theta']:.1e})"
                                      for k in times) + f"; hmf/floor = {row['ratio_hmf_over_floor']:.2f}")
    atomic_write_text(a.out, json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
