"""Fig. 3: regime 1b normalised rates u_n = 2 w_n / A^2 against gamma_n, cases A, B, C (Eqs. w1b).

Drawing code: hmfreduced.plotting; data: hmfreduced.pipeline (cached).
Usage: python figures/fig3.py [--quick] [--outdir DIR]
"""
import sys

from hmfreduced.pipeline import script_main

if __name__ == "__main__":
    sys.exit(script_main("fig3", sys.argv[1:]))
