"""Set-up step: compile hmfreduced's numba loops once, into numba's on-disk cache.

Run by ``make setup`` (so by ``make run`` and ``make test``) after the installation. A fresh clone
has an empty cache, and the first process to run each integration loop compiles it (~10-20 s in
all on this machine). Doing it here, once and in one process, keeps that one-time cost out of the
main job's wall time (which the README reports) and out of its two worker processes, which would
otherwise wait on each other's compilations. When the cache is current this takes ~2-3 s: every
loop is loaded, not compiled. A change to the compiled modules purges the cache
(``hmfreduced._numba_cache``), and the next set-up compiles again.

What is compiled: the full model under DOP853 (serial and threaded), CVODE's right-hand side and
RK4, the reduced models under DOP853 (what ``validate`` and the figures run), the ring-down's ledger
loops, the full model with tangent vectors under DOP853 (serial and threaded: ``--stability``), each on
a problem of 4 oscillators over two forcing periods.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    t0 = time.perf_counter()
    import hmfreduced as h
    from hmfreduced.model.reduced import FORMS
    from hmfreduced.studies import ringdown

    p = h.Params.from_Kbar(4, 0.8, 10.0, h.draw_gamma(4, 0.2, 0.05, seed=1, gamma1=0.22))
    short = {"transient": 0.5, "window": 2 * 2 * math.pi, "n_sub": 2}
    t_eval = [1.0, 2.0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)       # sub-windows far shorter than 12 periods
        for method in ("dop853", "cvode", "rk4"):
            h.simulate(p, method=method, t_eval=t_eval, **short)
        h.simulate(p, threaded=True, t_eval=t_eval, **short)
        for threaded in (False, True):          # the tangent vectors' loops (simulate --stability)
            h.simulate(p, threaded=threaded, stability=2, **short)
        for form in FORMS:
            run = h.simulate_reduced(p, form, t_eval=t_eval, **short)
        for model in ("full", "reduced"):       # the ring-down's ledger loops (the main job redraws from data)
            ringdown.ringdown_run(p, run, model=model, duration=1.0)
    print(f"setup: numba loops compiled or loaded from the cache in {time.perf_counter() - t0:.1f} s",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
