"""Fig. 4: regime 2 normalised rates u_n = 2 w_n / A^2 against gamma_n, cases A, B, C (Eqs. w2).

Drawing code: hmfreduced.plotting; data: hmfreduced.pipeline (cached).
Usage: python figures/fig4.py [--quick] [--outdir DIR]
"""
import sys

from hmfreduced.pipeline import script_main

if __name__ == "__main__":
    sys.exit(script_main("fig4", sys.argv[1:]))
