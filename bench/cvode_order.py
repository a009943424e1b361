"""CVODE's maximum Adams order: steps, wall time and rate error at order 12 (SUNDIALS' default) vs 5.

    .venv/bin/python bench/cvode_order.py

N = 100, Fig. 3A-like (regime 1b) and Fig. 4A-like (regime 2, gamma_1 = 10) parameters, default
transient and window; error = max over rates and oscillators of |w - w_ref| / max |w_ref|, with the
reference hmfreduced DOP853 at rtol 1e-12.
"""
import time

import numpy as np

import hmfreduced as h

CASES = {
    "1b": h.Params.from_Kbar(100, 0.8, 100.0, h.draw_gamma(100, 0.2, 0.05, seed=1)),
    "2": h.Params.from_Kbar(100, 0.8, 0.5, h.draw_gamma(100, 0.2, 0.05, seed=1, gamma1=10)),
}
print("| regime | max order | rtol | steps | wall s | rate error | w_1^Omega rel. error |")
print("|---|---:|---:|---:|---:|---:|---:|")
for name, p in CASES.items():
    ref = h.simulate(p, method="dop853", rtol=1e-12, atol=1e-14)
    for order in (12, 5):
        for rtol in (1e-8, 1e-10):
            t = time.perf_counter()
            r = h.simulate(p, method="cvode", rtol=rtol, atol=rtol * 1e-2, cvode_max_order=order)
            wall = time.perf_counter() - t
            err = max(np.max(np.abs(getattr(r, k) - getattr(ref, k))) / np.max(np.abs(getattr(ref, k)))
                      for k in ("w_Omega", "w_Gamma", "w_F"))
            e1 = abs(r.w_Omega[0] - ref.w_Omega[0]) / abs(ref.w_Omega[0])
            print(f"| {name} | {order} | {rtol:g} | {r.stats['nsteps']} | {wall:.2f} | {err:.1e} | {e1:.1e} |")
