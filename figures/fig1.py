"""Fig. 1: phases in the three regimes (oscillator 1, the mean field Theta, five Omega-set deviations).

Drawing code: hmfreduced.plotting; data: hmfreduced.pipeline (cached).
Usage: python figures/fig1.py [--quick] [--outdir DIR]
"""
import sys

from hmfreduced.pipeline import script_main

if __name__ == "__main__":
    sys.exit(script_main("fig1", sys.argv[1:]))
