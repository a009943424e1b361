"""hmfreduced: energy exchange in globally coupled mechanical phase oscillators.

Full model (Eqs. mot1/motn) integrated with SUNDIALS CVODE, reduced two-body and deviation models
(Eqs. m1a/mna/mea), and harmonic-balance closed forms derived with SymPy, after
R. I. Sosa and D. H. Zanette, "Energy exchange in globally coupled mechanical phase oscillators",
Phys. Rev. E 102 (2020).
"""

__version__ = "0.1.0"

from . import _numba_cache  # noqa: E402

_numba_cache.refresh()  # before any compiled function is loaded (see its docstring)

from .full import forces, order_parameter, simulate  # noqa: E402
from .integrate import Run, SolverError, State, default_transient, default_window, load_state, save_state  # noqa: E402
from .options import RunOptions  # noqa: E402
from .params import Params, draw_gamma, nondimensionalize  # noqa: E402
from .reduced import simulate_reduced  # noqa: E402
from .regimes import classify  # noqa: E402

__all__ = [
    "Params", "draw_gamma", "nondimensionalize",
    "Run", "RunOptions", "State", "SolverError", "default_transient", "default_window", "save_state", "load_state",
    "simulate", "forces", "order_parameter", "simulate_reduced", "classify",
]
