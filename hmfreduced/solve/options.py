"""Run options: every option of a stationary-rate run, its default and its validation, in one place.

A :class:`RunOptions` is frozen and validated when it is built, so that the Python API, the command line, the
validation, the figure pipeline and the sweeps all pass one checked object down to
:func:`hmfreduced.solve.integrate.run_model` (as diffrax's ``SaveAt``/``PIDController`` or the keyword checks of
scipy's ``OdeSolver.__init__``). Which method-specific options a method takes, and their defaults, are the method
adapter's rules (:data:`hmfreduced.solve.methods.METHOD_TABLE`): RunOptions asks the table. Options that depend on
the parameters (the default transient, which follows min(gamma)) stay ``None`` here and are resolved by
:meth:`RunOptions.resolve`.

    RunOptions(transient=None, window=None, n_sub=8, method="dop853", rtol=None (1e-10), atol=None (1e-12),
               dt=None (rk4: 2 pi/100), initial="rest", t0=None, max_steps=None (500_000),
               cvode_max_order=None (5), progress=False, checkpoint=None, error_target=None)

``error_target`` switches the run length from fixed (``transient``, ``window``) to one read from the state: the
transient ends when the state is stationary and the window is as long as the target needs
(:func:`hmfreduced.solve.integrate.run_model` states the criterion).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import check_int, check_number
from ..averaging import DEFAULT_N_SUB, DEFAULT_PERIODS_PER_SUB
from .methods import DEFAULT_METHOD, METHOD_TABLE, METHODS

__all__ = ["RunOptions", "METHODS", "DEFAULT_METHOD", "default_transient", "default_window", "MIN_PERIODS_PER_SUB",
           "METHOD_OPTIONS", "MAX_ERROR_TARGET"]

TWO_PI = 2.0 * math.pi

# Smallest tolerance accepted: scikits.odes 2.7 hands CVODE float32-rounded tolerances, and a value below float32's
# smallest normal (1.2e-38) would silently become 0 or a denormal there; far above that, double precision cannot
# deliver a relative accuracy below ~1e-15 anyway.
MIN_RTOL = 1e-15
MIN_ATOL = 1e-30
# Transient: amplitudes of the slowest free mode decay as exp(-gamma_min tau / 2); 60/gamma_min leaves exp(-30) of
# an O(1) start (at 30/gamma_min, w_1^Omega of a regime-1b case still drifted by 1e-5 relative across the window).
# Never shorter than 50 forcing periods.
TRANSIENT_DAMPING_TIMES = 60.0
MIN_TRANSIENT = 50 * TWO_PI
# Sub-windows shorter than this leak more than ~1e-3 of the oscillating integrands into the averages
# (tests/test_averaging.py: 1.3e-1 relative error on w_1^Omega of Fig. 3A at 10 periods, 4.6e-3 at 16, 6e-6 at 32);
# below it we warn. The reported error bars include the leakage either way.
MIN_PERIODS_PER_SUB = 12
#: error targets at or above this are refused: a rate known to 10 % cannot place a closed form's 10 % contour
MAX_ERROR_TARGET = 0.1
# float64 must resolve the force's phase at the end of a run: a forcing period spans at least this many units in
# the last place of tau there (tau < ~2.8e10), so that F sin(tau - theta_1) is evaluated to ~1e-5 rad and the
# solvers' steps (~1e-2 tau) are represented. Beyond it a run cannot be carried out at all (at a transient of
# 1e300 the window's sub-window ends round to its start); only a run of that length is refused, none that is merely slow.
MIN_ULPS_PER_PERIOD = 1e6

#: The method-specific options (each taken by some methods of METHOD_TABLE), in a stable order.
METHOD_OPTIONS = tuple(dict.fromkeys(o for m in METHOD_TABLE.values() for o in m.OPTIONS))
# where an option's default comes from when the chosen method does not take it: the first method that does
_OWNER_DEFAULTS = {o: next(m.DEFAULTS[o] for m in METHOD_TABLE.values() if o in m.OPTIONS) for o in METHOD_OPTIONS}
_CHECKS = {
    "rtol": lambda v: check_number("rtol", v, at_least=MIN_RTOL, below=1.0),
    "atol": lambda v: check_number("atol", v, at_least=MIN_ATOL),
    "dt": lambda v: check_number("dt", v, positive=True),
    "max_steps": lambda v: check_int("max_steps", v, minimum=1, maximum=10**12),
    "cvode_max_order": lambda v: check_int("cvode_max_order", v, minimum=1, maximum=12),
}
assert set(_CHECKS) == set(METHOD_OPTIONS)


def _refuse_foreign(method: str, given) -> None:
    """ValueError naming the given options that ``method`` does not take, and the methods that do."""
    foreign = [o for o in METHOD_OPTIONS if o in given and o not in METHOD_TABLE[method].OPTIONS]
    if not foreign:
        return
    parts = []
    for o in foreign:
        owners = [m for m, cls in METHOD_TABLE.items() if o in cls.OPTIONS]
        parts.append(f"{o} applies to method{'s' if len(owners) > 1 else ''} "
                     f"{', '.join(repr(m) for m in owners)} only")
    raise ValueError(f"{'; '.join(parts)}, not to method {method!r}")


def default_transient(params) -> float:
    """Default transient length: 60 / min(gamma), at least 50 forcing periods.

    Parameters
    ----------
    params : Params

    Returns
    -------
    float
        The transient in tau (:data:`TRANSIENT_DAMPING_TIMES`, :data:`MIN_TRANSIENT`).
    """
    return max(MIN_TRANSIENT, TRANSIENT_DAMPING_TIMES / float(np.min(params.gamma)))


def default_window(n_sub: int = DEFAULT_N_SUB) -> float:
    """Default window: n_sub sub-windows of 32 forcing periods each.

    Parameters
    ----------
    n_sub : int
        Number of sub-windows.

    Returns
    -------
    float
        The window in tau.
    """
    return n_sub * DEFAULT_PERIODS_PER_SUB * TWO_PI


@dataclass(frozen=True)
class RunOptions:
    """Options of one run of :func:`hmfreduced.integrate.run_model`; validated on construction.

    Attributes
    ----------
    transient : float or None
        Length in tau of the discarded transient (>= 0); None: :func:`default_transient` of the
        parameters (60 / min(gamma), at least 50 forcing periods).
    window : float or None
        Length in tau of the averaging window (> 0); None: n_sub sub-windows of 32 forcing periods.
    n_sub : int
        Number of sub-windows of the window (>= 2), for the error estimate.
    method : {'dop853', 'cvode', 'rk4'}
        Integrator (:data:`hmfreduced.integrate.METHOD_TABLE`).
    rtol, atol : float or None
        Tolerances of the adaptive methods; None: 1e-10, 1e-12. 1e-15 <= rtol < 1; atol >= 1e-30.
        Refused with rk4 (a fixed-step method has none).
    dt : float or None
        rk4's fixed step (default 2 pi / 100, the paper's); refused for the adaptive methods.
    initial : 'rest', 'corotating', array, Run or State
        Initial condition. A :class:`~hmfreduced.integrate.Run` or a
        :class:`~hmfreduced.integrate.State` continues from its end (time and state).
    t0 : float or None
        Start time; None: the end time of a Run/State given as ``initial``, else 0. The force
        F sin(tau - theta_1) is evaluated at absolute tau, so its phase is continuous.
    max_steps : int or None
        Step limit of the adaptive methods per output interval (None: 500000; refused with rk4).
    cvode_max_order : int or None
        Maximum Adams order of CVODE (1..12; None: 5; refused with the other methods).
    progress : bool or callable
        True: a progress bar (:func:`hmfreduced._io.progress_bar`, tqdm.auto: a widget in a Jupyter notebook, a
        bar on a terminal, nothing when stderr is a file or a pipe); a callable receives one line per segment.
    checkpoint : path or None
        An .npz written atomically after every segment; a rerun with the same arguments resumes.
    error_target : float or None
        None (default): the fixed ``transient`` and ``window``. A relative error in (0, 0.1): the run length is
        read from the state (:func:`hmfreduced.solve.integrate.run_model`): ``transient`` is then the minimum
        transient (default 0; a parameter ramp must end within it), the window is chosen from the target, and the
        whole run is at most the fixed run's default length; ``window`` and ``checkpoint`` are refused.
    """

    transient: float | None = None
    window: float | None = None
    n_sub: int = DEFAULT_N_SUB
    method: str = DEFAULT_METHOD
    rtol: float | None = None
    atol: float | None = None
    dt: float | None = None
    initial: Any = "rest"
    t0: float | None = None
    max_steps: int | None = None
    cvode_max_order: int | None = None
    progress: bool | Callable[[str], None] = False
    checkpoint: str | os.PathLike | None = None
    error_target: float | None = None
    #: which of the method-specific options (rtol, atol, max_steps, cvode_max_order) were given
    given: frozenset = field(default=frozenset(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen dataclass
        if self.transient is not None:
            set_("transient", check_number("transient", self.transient, nonnegative=True))
        set_("n_sub", check_int("n_sub", self.n_sub, minimum=2, maximum=100_000))
        if self.window is not None:
            set_("window", check_number("window", self.window, positive=True))
            if self.window / self.n_sub < TWO_PI:
                raise ValueError(f"sub-windows of {self.window / self.n_sub:.3g} tau (window {self.window:.6g} / n_sub "
                                 f"{self.n_sub}) are shorter than one forcing period (2 pi): nothing can be averaged")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        given = frozenset(k for k in METHOD_OPTIONS if getattr(self, k) is not None)
        set_("given", given)
        _refuse_foreign(self.method, given)
        own = METHOD_TABLE[self.method].DEFAULTS
        for k in METHOD_OPTIONS:
            v = getattr(self, k) if k in given else own.get(k, _OWNER_DEFAULTS[k])
            set_(k, _CHECKS[k](v))
        if self.t0 is not None:
            set_("t0", check_number("t0", self.t0))
        if not (isinstance(self.progress, bool) or callable(self.progress)):
            raise ValueError(f"progress must be True, False or a callable, got {self.progress!r}")
        if self.checkpoint is not None:
            try:
                set_("checkpoint", Path(self.checkpoint))
            except TypeError:
                raise ValueError(f"checkpoint must be a path, got {self.checkpoint!r}") from None
        _check_initial_spec(self.initial)
        if self.error_target is not None:
            set_("error_target", check_number("error_target", self.error_target, positive=True))
            if self.error_target >= MAX_ERROR_TARGET:
                raise ValueError(f"error_target must be in (0, {MAX_ERROR_TARGET:g}) (relative), got {self.error_target:g}")
            for name in ("window", "checkpoint"):
                if getattr(self, name) is not None:
                    raise ValueError(f"error_target sets the window and the run length from the state: drop {name}")

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def build(cls, options: RunOptions | None = None, **overrides) -> RunOptions:
        """``options`` (or the defaults) with ``overrides`` applied; unknown names are refused.

        Parameters
        ----------
        options : RunOptions, optional
            The options to start from (default: the defaults).
        **overrides
            Fields to replace.

        Returns
        -------
        RunOptions
            Checked on construction (ValueError, one line).
        """
        known = {f.name for f in fields(cls)}
        bad = sorted(set(overrides) - known)
        if bad:
            raise ValueError(f"unknown run option{'s' if len(bad) > 1 else ''} {', '.join(bad)}; "
                             f"known: {', '.join(sorted(known))}")
        if options is None:
            return cls(**overrides)
        if not isinstance(options, cls):
            raise ValueError(f"options must be a RunOptions, got {type(options).__name__}")
        if not overrides:
            return options
        kw = {f.name: getattr(options, f.name) for f in fields(cls) if f.init}
        for k in METHOD_OPTIONS:         # defaults stay defaults: only given values count as given
            if k not in options.given:
                kw[k] = None
        kw.update(overrides)
        return cls(**kw)

    def replace(self, **changes) -> RunOptions:
        """These options with ``changes`` applied (:meth:`build`).

        Parameters
        ----------
        **changes
            Fields to replace.

        Returns
        -------
        RunOptions
        """
        return RunOptions.build(self, **changes)

    def resolve(self, params) -> tuple[float, float]:
        """(transient, window) for ``params``, defaults filled in.

        With ``error_target`` these are the fixed run's lengths, which bound the run read from the state.

        Parameters
        ----------
        params : Params
            The parameters (the default transient follows their min(gamma)).

        Returns
        -------
        (float, float)
            The transient and the averaging window, in tau. ValueError (one line) when float64 cannot resolve
            the force's phase at the run's end (:data:`MIN_ULPS_PER_PERIOD`), from ``t0`` (0 if not given).
        """
        T = default_transient(params) if self.transient is None else self.transient
        W = default_window(self.n_sub) if self.window is None else self.window
        end = (self.t0 or 0.0) + T + W
        if not (math.isfinite(end) and np.spacing(abs(end)) * MIN_ULPS_PER_PERIOD <= TWO_PI):
            what = f"transient {T:.3g}" + (" (the default 60/min(gamma))" if self.transient is None else "")
            raise ValueError(f"a run to tau={end:.3g} ({what}, window {W:.3g}) is beyond what float64 resolves "
                             f"of the forcing phase (tau <= {TWO_PI / MIN_ULPS_PER_PERIOD / np.finfo(float).eps:.2g});"
                             f" give {self._shorter_run_hint(T + W)}")
        return T, W

    def _shorter_run_hint(self, span: float) -> str:
        if abs(self.t0 or 0.0) > span:
            return "a smaller t0"
        return "a shorter transient" + (" or larger damping" if self.transient is None else "")

    def settings(self, params) -> dict:
        """The JSON-safe record of what a run used (kept in ``Run.settings``).

        Parameters
        ----------
        params : Params
            The run's parameters (the default transient follows them).

        Returns
        -------
        dict
            transient, window, n_sub, method, initial and the method's own options.
        """
        T, W = self.resolve(params)
        d = {"transient": T, "window": W, "n_sub": self.n_sub, "method": self.method,
             "initial": describe_initial(self.initial)}
        if self.error_target is not None:
            d.update(error_target=self.error_target, transient=self.transient or 0.0, window=None)
        d.update({k: getattr(self, k) for k in METHOD_TABLE[self.method].OPTIONS})
        return d

    def to_dict(self) -> dict:
        """JSON-safe dictionary of the options (initial described, callables dropped).

        Method-specific options left at their defaults are None, so that ``RunOptions(**d)`` (with
        ``initial`` supplied) rebuilds the same options; :meth:`settings` records the values used.

        Returns
        -------
        dict
        """
        d = asdict(self)
        d.pop("given")
        for k in METHOD_OPTIONS:
            if k not in self.given:
                d[k] = None
        d["initial"] = describe_initial(self.initial)
        d["progress"] = bool(self.progress)
        d["checkpoint"] = None if self.checkpoint is None else str(self.checkpoint)
        return d


def describe_initial(initial) -> str:
    """A short JSON-safe description of an initial condition ('rest', 'corotating', a state's tau, an array's size).

    Parameters
    ----------
    initial : str, Run, State or array_like

    Returns
    -------
    str
        'rest', 'corotating', 'array', or 'continued from Run|State at tau=...'.
    """
    if isinstance(initial, str):
        return initial
    tau = getattr(initial, "t_end", None)
    if tau is not None:
        return f"continued from {type(initial).__name__} at tau={float(tau):.17g}"
    return "array"


def _check_initial_spec(initial) -> None:
    if isinstance(initial, str):
        if initial not in ("rest", "corotating"):
            raise ValueError(f"initial must be 'rest', 'corotating', an array, a Run or a State, got {initial!r}")
        return
    if hasattr(initial, "t_end") and hasattr(initial, "state"):
        return
    try:
        a = np.asarray(initial)
    except Exception:
        raise ValueError(f"initial must be 'rest', 'corotating', an array, a Run or a State, got {initial!r}") from None
    if a.dtype.kind not in "iuf" or a.ndim != 1:
        raise ValueError(f"an initial state must be a one-dimensional array of real numbers, got "
                         f"dtype {a.dtype} and shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("initial state must be finite")
