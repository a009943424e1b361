"""Ring-down figure: the force switched off in a stationary state of regimes 1a, 1b and 2 (and a capture case).

    python figures/ringdown.py            # N = 100, the paper's panels (1a at Kbar = 50), ~10 min
    python figures/ringdown.py --quick    # N = 20, for the tests
    python figures/ringdown.py --redraw   # only redraw from figures/ringdown.json (what the main job does)

Writes figures/ringdown.{png,pdf} and figures/ringdown.json (every number drawn, and each comparison's
table rows). Top row: the energy E(tau) and the kinetic energies of oscillator 1 and of the Omega-set
(log scale); full model = symbols, reduced model = thin line, closed form = dashed. Middle row: the
libration amplitude a of phi = theta_1 - Theta against time (turning points) with the slow flow
J = J0 exp(-gamma_phi tau); bottom row: the libration frequency against amplitude with the backbone
pi sqrt(K)/(2 K(sin^2(a/2))) and its damped form. The data come from hmfreduced.ringdown.figure_data,
the drawing from hmfreduced.plotting.draw_ringdown.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hmfreduced.pipeline import ringdown_figure


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 20 (seconds; for the tests)")
    ap.add_argument("--outdir", type=Path, default=Path(__file__).resolve().parent)
    ap.add_argument("--redraw", action="store_true", help="only redraw from the figure data ringdown.json")
    args = ap.parse_args(argv)
    for p in ringdown_figure(args.outdir, quick=args.quick, recompute=not args.redraw, verbose=True):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
