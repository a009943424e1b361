"""Fig. 2: regime 1a rates w_n^Omega, w_n^Gamma, w_n^F of the Omega-set against gamma_n (Eqs. w1a).

Drawing code: hmfreduced.plotting; data: hmfreduced.pipeline (cached).
Usage: python figures/fig2.py [--quick] [--outdir DIR]
"""
import sys

from hmfreduced.pipeline import script_main

if __name__ == "__main__":
    sys.exit(script_main("fig2", sys.argv[1:]))
