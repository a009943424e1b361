"""hmfreduced: energy exchange in globally coupled mechanical phase oscillators.

The full model, Eqs. (4)/(5) (mot1)/(motn), integrated with SUNDIALS CVODE or a compiled DOP853; the reduced two-body
and deviation models, Eqs. (13)-(15) (m1a)/(mna)/(mea); harmonic-balance closed forms derived with SymPy; after
R. I. Sosa and D. H. Zanette, "Energy exchange in globally coupled mechanical phase oscillators", Phys. Rev. E 102
(2020).

Layers, bottom up (each imports only those below it; tests/test_layout.py holds this): the parameters, cases,
regimes, averaging and closed forms (this folder); :mod:`hmfreduced.model` (the equations as compiled kernels);
:mod:`hmfreduced.solve` (options, methods, runs, results); :mod:`hmfreduced.studies` (validation, sweeps, atlas,
ring-down ...); :mod:`hmfreduced.plotting`; the command line, the figure pipeline and the derivation driver. Importing
the package has no side effects.
"""

from ._version import __version__
from .model.full import forces, order_parameter
from .params import Params, draw_gamma, nondimensionalize
from .regimes import classify
from .solve.methods import SolverError
from .solve.options import RunOptions, default_transient, default_window
from .solve.result import Run, State, load_state, save_state
from .solve.simulate import simulate_reduced

# simulate(..., stability=k): the run, and with stability the state's Lyapunov exponents (without it: the plain run of
# hmfreduced.solve.simulate.simulate, unchanged)
from .studies.stability import StabilityOptions, floquet_1a, lyapunov, simulate

__all__ = [
    "__version__", "Params", "draw_gamma", "nondimensionalize",
    "Run", "RunOptions", "State", "SolverError", "default_transient", "default_window", "save_state", "load_state",
    "simulate", "forces", "order_parameter", "simulate_reduced", "classify",
    "lyapunov", "floquet_1a", "StabilityOptions",
]
