"""Time integration (the only module that imports scikits.odes): the method table and the run plan.

A run of :func:`run_model` follows a *plan* of segments from its start time t0 (0, or the end of the
run it continues):

1. transient, tau in [t0, t0 + transient]: the dynamics alone (``Model.n_state`` states), cut into
   up to 10 segments for progress reports and checkpoints;
2. averaging window, tau in [t0 + transient, t0 + transient + window], one segment per sub-window:
   the dynamics plus the accumulators of :mod:`hmfreduced.averaging` (tapered integrals of the power
   terms P^Omega, P^Gamma, P^F and the velocity, d acc/dtau = g(tau) P(tau)), read at the sub-window
   boundaries. Nothing dense is stored unless trajectory samples are asked for (``t_eval``).

The force F sin(tau - theta_1) is evaluated at absolute tau, so a run that continues another one
(``initial=run``: it starts at ``run.t_end`` from ``run``'s state) sees the force's phase continue.

Methods (``METHOD_TABLE``; measured in bench/README.md), each a small adapter with one contract —
``start(t0, y0)``, ``advance(times) -> states``, ``stats``, ``advice(status)``:

* ``"dop853"`` (default, rtol 1e-10, atol 1e-12): the Dormand-Prince 8(5,3) pair compiled together
  with the model's right-hand side (:mod:`hmfreduced._steppers`), one solver per phase, dense output
  for trajectory samples, the accumulators outside the error norm;
* ``"cvode"``: SUNDIALS CVODE through scikits.odes, Adams-Moulton with fixed-point iteration (the
  model is not stiff: BDF with a dense Jacobian is 7-11x slower at N = 100), maximum order
  ``RunOptions.cvode_max_order`` (default 5). The independent reference of the validation;
* ``"rk4"``: the paper's fixed-step classical Runge-Kutta (default dt = 2 pi/100), compiled, so its
  error against the adaptive methods can be seen (bench/README.md).

A solver failure raises :class:`SolverError` with what to change; Ctrl-C raises KeyboardInterrupt
within about a second, with any checkpoint left consistent.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _io, _numba_cache, _steppers
from ._io import atomic_write, finite_tree, json_default
from .averaging import TERMS, accumulator_size, window_statistics
from .options import METHODS, MIN_PERIODS_PER_SUB, RunOptions, default_transient, default_window

__all__ = ["Model", "Run", "State", "SolverError", "run_model", "default_transient", "default_window",
           "METHODS", "METHOD_TABLE", "RunOptions", "save_state", "load_state", "memory_estimate",
           "check_memory"]

TWO_PI = 2.0 * math.pi
# A requested dense trajectory above this many bytes is refused (use fewer t_eval points).
_MAX_TRAJECTORY_BYTES = 2 * 1024**3
# Work per compiled chunk (state components x stages) before control returns to Python: ~0.1-0.5 s,
# so that progress is reported and Ctrl-C is honoured promptly at every size.
_CHUNK_WORK = 20_000_000
# A sample time this close (relative) below a segment end is the segment end (t_eval built with
# linspace may land 1 ulp short of a boundary computed another way).
_TIME_EPS = 8 * np.finfo(float).eps
STATE_FORMAT = "hmfreduced-state-1"


class SolverError(RuntimeError):
    """The integrator could not reach an output time; the message says what to change."""


# --------------------------------------------------------------------------- models and results
@dataclass(frozen=True)
class Model:
    """A model as data: what :func:`run_model` needs to integrate it and average its powers.

    Attributes
    ----------
    name : str
    params : Params
    n_state : int
        Number of dynamical states (the accumulators of :mod:`hmfreduced.averaging` follow them).
    kernel : numba function
        ``kernel(tau, y, ydot, args)`` filling ydot in place; with accumulating ``args`` it also
        fills the ``accumulator_size(N)`` accumulator derivatives y[n_state:].
    make_args : callable
        ``make_args(acc, tau0=0., sub_len=1., n_sub=1) -> args`` (a tuple) for ``kernel``.
    phases, velocities : callable
        Map a state array (..., n_state) to the N phases / velocities theta_n, theta_n'.
    initial : callable
        ``initial(spec) -> y0`` of shape (n_state,), for 'rest', 'corotating', a full state
        [theta, theta'] of shape (2N,) or the model's own state.
    threaded : bool
        ``kernel`` runs on numba's threads; the compiled steppers then thread their loops too.

    Contract: the accumulator derivatives depend on tau and the dynamical states y[:n_state] only
    (d acc/dtau = g(tau) P(tau)), and ``kernel`` never reads y[n_state:].
    steppers : dict, optional
        The compiled loops of :mod:`hmfreduced._steppers` specialised to ``kernel`` ('dop853', 'rk4';
        see :func:`hmfreduced._steppers` and ``full.py``): module-level functions, so numba's on-disk
        cache serves them across processes. Without them the generic loops are called with the kernel
        as an argument, which numba compiles anew in every process (~10 s).
    """

    name: str
    params: object
    n_state: int
    kernel: Callable
    make_args: Callable
    phases: Callable
    velocities: Callable
    initial: Callable
    threaded: bool = False
    steppers: dict | None = None

    def rhs(self, acc: bool = False, tau0: float = 0.0, sub_len: float = 1.0, n_sub: int = 1):
        """A Python callable f(tau, y, ydot) (for solvers that call back into Python)."""
        kernel, args = self.kernel, self.make_args(acc, tau0, sub_len, n_sub)

        def f(tau, y, ydot):
            kernel(tau, y, ydot, args)
        return f


@dataclass(frozen=True)
class State:
    """A point to continue from: the time ``t_end`` and the model's state there.

    Written by :func:`save_state` / ``simulate --save-state`` and read by :func:`load_state`; a valid
    ``initial`` of every run (which then starts at ``t_end`` unless ``t0`` is given).

    Attributes
    ----------
    t_end : float
    model : str
        Name of the model whose state ``state`` is.
    state : ndarray, shape (n_state,)
    theta_final, dtheta_final : ndarray, shape (N,)
        Phases and velocities of the N oscillators (what another model starts from).
    params : dict
        ``Params.to_dict()`` of the run that produced the state (informative; a continuation may use
        other parameters: natural-parameter continuation).
    method, h_last : str, float
        The method of that run and its last step size, so that a continuation with the same method
        goes on with the same step instead of restarting (0: unknown).
    """

    t_end: float
    model: str
    state: np.ndarray
    theta_final: np.ndarray
    dtheta_final: np.ndarray
    params: dict = field(default_factory=dict)
    method: str = ""
    h_last: float = 0.0


@dataclass(frozen=True)
class Run:
    """Result of :func:`run_model`. Arrays of shape (N,) are indexed by oscillator (0 = oscillator 1).

    Attributes
    ----------
    params : Params
    model : str
    w_Omega, w_Gamma, w_F : ndarray, shape (N,)
        Stationary rates of Eq. (rate): whole-window tapered averages.
    w_Omega_err, w_Gamma_err, w_F_err : ndarray, shape (N,)
        Their averaging error: max(taper leakage, sub-window scatter, drift); see
        :mod:`hmfreduced.averaging`. Excludes integration error.
    frequency, frequency_err : ndarray, shape (N,)
        Mean frequency <theta_n'> and its error estimate.
    sub : dict of str -> ndarray, shape (n_sub, N)
        Per-sub-window averages of 'w_Omega', 'w_Gamma', 'w_F', 'frequency'.
    boundary_t : ndarray, shape (n_sub + 1,)
        Sub-window boundary times.
    boundary_theta : ndarray, shape (n_sub + 1, N)
        Unwrapped phases at the boundaries (phase slips relative to the force follow from them).
    t : ndarray, shape (n_t,)
        Times of the requested trajectory samples (empty if none asked).
    theta, dtheta : ndarray, shape (n_t, N)
        Phases and velocities at ``t``.
    t_start, t_end : float
        Start and end time of the run (continuation starts at ``t_end``).
    state : ndarray, shape (n_state,)
        The model's dynamical state at ``t_end``.
    theta_final, dtheta_final : ndarray, shape (N,)
        Phases and velocities of the N oscillators at ``t_end``.
    stats : dict
        Solver statistics: 'nsteps' (accepted), 'nrejected', 'nfev', 'wall_time' (s), and per phase.
    settings : dict
        What the run used (:meth:`RunOptions.settings`) and ``t_start``.
    """

    params: object
    model: str
    w_Omega: np.ndarray
    w_Gamma: np.ndarray
    w_F: np.ndarray
    w_Omega_err: np.ndarray
    w_Gamma_err: np.ndarray
    w_F_err: np.ndarray
    frequency: np.ndarray
    frequency_err: np.ndarray
    sub: dict
    boundary_t: np.ndarray
    boundary_theta: np.ndarray
    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    t_start: float
    t_end: float
    state: np.ndarray
    theta_final: np.ndarray
    dtheta_final: np.ndarray
    stats: dict
    settings: dict = field(default_factory=dict)

    @property
    def y_final(self) -> np.ndarray:
        """The model's state at ``t_end`` (alias of ``state``; pass the Run itself to continue)."""
        return self.state

    @property
    def balance(self) -> np.ndarray:
        """w_Omega + w_Gamma + w_F per oscillator: zero in a stationary state (never imposed)."""
        return self.w_Omega + self.w_Gamma + self.w_F

    @property
    def balance_err(self) -> np.ndarray:
        """Error estimate of :attr:`balance`: the sum of the three rates' error bars."""
        return self.w_Omega_err + self.w_Gamma_err + self.w_F_err

    def end_state(self) -> State:
        """The :class:`State` at ``t_end`` (what :func:`save_state` writes)."""
        return State(self.t_end, self.model, self.state.copy(), self.theta_final.copy(), self.dtheta_final.copy(),
                     self.params.to_dict(), self.settings.get("method", ""), float(self.stats.get("h_last", 0.0)))

    def to_dict(self) -> dict:
        """JSON-safe dictionary (lists of N floats for per-oscillator quantities; NaN -> None)."""
        d = {
            "model": self.model,
            "params": self.params.to_dict(),
            "settings": self.settings,
            "t_start": self.t_start, "t_end": self.t_end,
            "w_Omega": self.w_Omega, "w_Gamma": self.w_Gamma, "w_F": self.w_F,
            "w_Omega_err": self.w_Omega_err, "w_Gamma_err": self.w_Gamma_err, "w_F_err": self.w_F_err,
            "frequency": self.frequency, "frequency_err": self.frequency_err,
            "balance": self.balance,
            "stats": self.stats,
        }
        return finite_tree(d)

    def to_xarray(self):
        """The trajectory samples as an ``xarray.Dataset`` on a ``tau`` coordinate.

        Variables: theta, dtheta (tau, oscillator); R, Theta (tau) of Eq. (Z) over the Omega-set
        (Theta unwrapped); for a reduced model also eps (tau, oscillator), eps_n = theta_n - Theta for
        the Omega-set (NaN for oscillator 1). Rates per oscillator: w_Omega, w_Gamma, w_F, frequency
        with their errors. Parameters, settings and the package version are attributes.
        """
        import xarray as xr

        from . import __version__

        N = self.params.N
        tau = xr.DataArray(self.t, dims="tau", attrs={"long_name": "time", "units": "1 (omega t)"})
        osc = np.arange(1, N + 1)
        Z = np.exp(1j * self.theta[:, 1:]).mean(axis=1) if self.t.size else np.zeros(0, complex)
        Theta = np.unwrap(np.angle(Z)) if self.t.size else np.zeros(0)
        if self.t.size:
            Theta = Theta + TWO_PI * np.round((self.theta[:, 1:].mean(axis=1) - Theta).mean() / TWO_PI)
        data = {
            "theta": (("tau", "oscillator"), self.theta, {"long_name": "phase theta_n", "units": "rad"}),
            "dtheta": (("tau", "oscillator"), self.dtheta, {"long_name": "velocity theta_n'", "units": "1"}),
            "R": (("tau",), np.abs(Z), {"long_name": "order parameter R of the Omega-set (Eq. Z)"}),
            "Theta": (("tau",), Theta, {"long_name": "mean phase Theta of the Omega-set (Eq. Z), unwrapped",
                                        "units": "rad"}),
        }
        if self.model.startswith("reduced"):
            eps = np.full(self.theta.shape, np.nan)
            if self.t.size:
                eps[:, 1:] = self.theta[:, 1:] - self.theta[:, 1:].mean(axis=1, keepdims=True)
            data["eps"] = (("tau", "oscillator"), eps, {"long_name": "deviation eps_n = theta_n - Theta (Eq. mea)",
                                                        "units": "rad"})
        for name in ("w_Omega", "w_Gamma", "w_F", "frequency"):
            data[name] = (("oscillator",), getattr(self, name), {"long_name": f"stationary {name} (Eq. rate)"})
            data[name + "_err"] = (("oscillator",), getattr(self, name + "_err"), {"long_name": f"error of {name}"})
        ds = xr.Dataset(data, coords={"tau": tau, "oscillator": ("oscillator", osc, {"long_name": "oscillator n"}),
                                      "gamma": ("oscillator", np.asarray(self.params.gamma),
                                                {"long_name": "damping gamma_n"})})
        p = self.params
        ds.attrs.update({"model": self.model, "N": p.N, "K": p.K, "Kbar": p.Kbar, "k": p.k, "F": p.F,
                         "gamma_mean": p.gamma_mean, "sigma_gamma": p.sigma_gamma,
                         "settings": json.dumps(self.settings, default=json_default),
                         "t_start": self.t_start, "t_end": self.t_end,
                         "hmfreduced_version": __version__,
                         "title": "hmfreduced trajectory (Sosa & Zanette, PRE 102, 2020, Eqs. mot1/motn)"})
        return ds

    def summary(self) -> str:
        """A short readable summary: oscillator 1, Omega-set statistics, balance, solver cost."""
        p, st = self.params, self.settings
        w = (self.w_Omega, self.w_Gamma, self.w_F)
        e = (self.w_Omega_err, self.w_Gamma_err, self.w_F_err)
        solver = (f"rk4 dt={st['dt']:g}" if st["method"] == "rk4"
                  else f"{st['method']} rtol={st['rtol']:g} atol={st['atol']:g}")
        lines = [
            f"{self.model} model, {p!r}",
            f"tau: {self.t_start:.6g} -> {self.t_end:.6g} (transient {st['transient']:.6g}, window "
            f"{st['window']:.6g} in {st['n_sub']} sub-windows); {solver}",
            f"oscillator 1: frequency {self.frequency[0]:.8g} +- {self.frequency_err[0]:.1e}",
        ]
        for name, v, err in zip(("w_1^Omega", "w_1^Gamma", "w_1^F"), w, e):
            lines.append(f"  {name:10s} = {v[0]: .8e} +- {err[0]:.1e}")
        lines.append(f"Omega-set (n=2..{p.N}): frequency mean {self.frequency[1:].mean():.8g}, "
                     f"range [{self.frequency[1:].min():.6g}, {self.frequency[1:].max():.6g}]")
        for name, v in zip(("w_n^Omega", "w_n^Gamma", "w_n^F"), w):
            lines.append(f"  {name:10s}: mean {v[1:].mean(): .6e}, min {v[1:].min(): .6e}, max {v[1:].max(): .6e}")
        lines.append(f"balance |w^Omega + w^Gamma + w^F|: max {np.max(np.abs(self.balance)):.2e} "
                     f"(stationary state: 0 within errors)")
        s = self.stats
        lines.append(f"solver: {s['nsteps']} steps, {s['nfev']} rhs evaluations, {s['wall_time']:.2f} s")
        return "\n".join(lines)


# --------------------------------------------------------------------------- saved states
def save_state(source, path) -> None:
    """Write the end state of a :class:`Run` (or a :class:`State`) to ``path`` (.npz), atomically.

    Format ``hmfreduced-state-1``: an .npz with 'format', 'tau' (float), 'model' (str), 'state'
    (n_state,), 'theta' and 'dtheta' (N,), 'params' (JSON text), 'method' and 'h_last' (the step size
    to go on with) and 'sha256' of the numbers.
    """
    st = source.end_state() if isinstance(source, Run) else source
    if not isinstance(st, State):
        raise ValueError(f"save_state needs a Run or a State, got {type(source).__name__}")
    arrays = {"tau": np.array(float(st.t_end)), "state": np.asarray(st.state, float),
              "theta": np.asarray(st.theta_final, float), "dtheta": np.asarray(st.dtheta_final, float),
              "h_last": np.array(float(st.h_last))}
    arrays["sha256"] = np.array(_digest(arrays, st.model))
    atomic_write(path, lambda fh: np.savez(fh, format=np.array(STATE_FORMAT), model=np.array(st.model),
                                           method=np.array(st.method),
                                           params=np.array(json.dumps(st.params, default=json_default)), **arrays))


def _digest(arrays: dict, model: str) -> str:
    h = hashlib.sha256(model.encode())
    for k in ("tau", "state", "theta", "dtheta", "h_last"):
        h.update(np.ascontiguousarray(arrays[k], dtype="<f8").tobytes())
    return h.hexdigest()


def load_state(path) -> State:
    """Read a state written by :func:`save_state`; ValueError (one line) if it is not one or is corrupt."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"state file {path} does not exist")
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            if "format" not in z.files or str(z["format"]) != STATE_FORMAT:
                raise ValueError("not a hmfreduced state file")
            arrays = {k: np.asarray(z[k]) for k in ("tau", "state", "theta", "dtheta", "h_last")}
            model, sha, params, method = str(z["model"]), str(z["sha256"]), str(z["params"]), str(z["method"])
    except ValueError as exc:
        raise ValueError(f"cannot read state file {path}: {exc}") from None
    except Exception as exc:  # truncated zip, bad CRC, missing member: all "corrupt"
        raise ValueError(f"cannot read state file {path}: corrupt or truncated ({type(exc).__name__})") from None
    for k, v in arrays.items():
        if v.dtype.kind != "f" or (k in ("tau", "h_last") and v.shape != ()) or \
                (k not in ("tau", "h_last") and v.ndim != 1):
            raise ValueError(f"cannot read state file {path}: '{k}' has dtype {v.dtype} and shape {v.shape}")
    if arrays["theta"].shape != arrays["dtheta"].shape or _digest(arrays, model) != sha:
        raise ValueError(f"cannot read state file {path}: checksum mismatch (the file was modified or is corrupt)")
    if not all(np.all(np.isfinite(v)) for v in arrays.values()):
        raise ValueError(f"cannot read state file {path}: non-finite values")
    try:
        params = json.loads(params)
    except json.JSONDecodeError:
        params = {}
    return State(float(arrays["tau"]), model, arrays["state"], arrays["theta"], arrays["dtheta"], params, method,
                 float(arrays["h_last"]))


def _start(model: Model, options: RunOptions) -> tuple[float, np.ndarray]:
    """(t0, y0): the start time and the model's initial state, continuation included."""
    init = options.initial
    N = model.params.N
    if isinstance(init, (Run, State)):
        if init.theta_final.shape != (N,):
            raise ValueError(f"cannot continue from a state of N={init.theta_final.shape[0]} oscillators "
                             f"with N={N}")
        if init.model == model.name and np.shape(init.state) == (model.n_state,):
            y0 = np.array(init.state, dtype=float)
        else:
            y0 = model.initial(np.concatenate([init.theta_final, init.dtheta_final]))
        t0 = float(init.t_end) if options.t0 is None else options.t0
    else:
        y0 = model.initial(init)
        t0 = 0.0 if options.t0 is None else options.t0
    return t0, np.ascontiguousarray(y0, dtype=float)


# --------------------------------------------------------------------------- memory
# Resident memory of the interpreter, numpy, scipy and the compiled kernels before any array of the
# run: 143 MB after import, up to ~280 MB once the threaded kernels are compiled (bench/README.md).
BASELINE_BYTES = 300 * 2**20
_DOUBLE = 8
# CVODE's Adams order assumed by memory_estimate (RunOptions' default maximum order)
DEFAULT_CVODE_ORDER_FOR_MEMORY = 5


def memory_estimate(N: int, method: str = "dop853", *, n_sub: int = 8, n_state: int | None = None,
                    n_t: int = 0) -> int:
    """Peak bytes of the arrays one run of N oscillators allocates (without :data:`BASELINE_BYTES`).

    The peak is the larger of the averaging window (state of n_state dynamical values plus the
    2 (4N + 1) accumulators, the method's work arrays, the boundary values of the n_sub sub-windows)
    and the final statistics over the sub-windows. n_state: 2N (full model, default) or 2N + 2
    (reduced); n_t: trajectory samples asked for. Checked against tracemalloc in tests/test_threaded.py
    and against the peak RSS in bench/size_bench.py. Full model, n_sub = 8: ~1.5 KB per oscillator for
    'dop853' and 'rk4', set by the statistics over the sub-windows (the window itself: ~1.2 KB, of
    which the 16 stage vectors of the 2N dynamical values take 256 B); 'cvode' ~2.3 KB (rough:
    SUNDIALS' own vectors are not traced).
    """
    N = int(N)
    if N < 2:
        raise ValueError(f"N must be >= 2, got {N}")
    if method not in METHOD_TABLE:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    n_dyn = 2 * N if n_state is None else int(n_state)
    n_acc = accumulator_size(N)
    n = n_dyn + n_acc
    block = n_acc // 2
    if method == "dop853":
        # K (16 x n_dyn), dense output (7 x n_dyn), stage argument; accumulators' FSAL stage;
        # y, ynew, f(t, y) of the whole state
        work = 24 * n_dyn + n_acc + 3 * n
    elif method == "rk4":
        work = 6 * n
    else:
        # Nordsieck history (order + 1 vectors), ~12 SUNDIALS work vectors, scikits.odes' copies
        work = (DEFAULT_CVODE_ORDER_FOR_MEMORY + 1 + 12) * n + 3 * n
    samples = 2 * N * n_t
    # model work arrays (<= 7N), damping N, state at a boundary + the previous one, boundary values
    common = 8 * N + 2 * n + (n_sub + 1) * (block + N) + samples
    loop = work + common
    # statistics: boundary values, their differences, the sub-window averages and numpy temporaries
    final = n + (n_sub + 1) * N + samples + (n_sub + 1) * block + 4 * n_sub * block + 8 * N
    return int(_DOUBLE * max(loop, final))


def check_memory(N: int, method: str = "dop853", *, n_sub: int = 8, n_state: int | None = None, n_t: int = 0,
                 available: int | None = None) -> int:
    """The :func:`memory_estimate` of a run; ValueError (one line, with the estimate) if it and
    :data:`BASELINE_BYTES` exceed the available memory (``available`` bytes, default:
    :func:`hmfreduced._io.available_memory`)."""
    need = memory_estimate(N, method, n_sub=n_sub, n_state=n_state, n_t=n_t)
    avail = _io.available_memory() if available is None else int(available)
    if avail is not None and need + BASELINE_BYTES > avail:
        raise ValueError(f"N={N} does not fit in memory: a {method} run needs about {need / 2**30:.2f} GiB of arrays "
                         f"({need / N:.0f} bytes per oscillator) plus ~{BASELINE_BYTES / 2**30:.1f} GiB for the "
                         f"interpreter, but {avail / 2**30:.2f} GiB are available; use a smaller N")
    return need


# --------------------------------------------------------------------------- the method table
_CVODE_ADVICE = {
    -1: "too many steps before the next output: raise max_steps (now {max_steps}) or shorten the output interval",
    -2: "too much accuracy requested: loosen rtol/atol (now {rtol:g}/{atol:g})",
    -3: "repeated error-test failures (step size too small): loosen rtol/atol, or the solution may be blowing up",
    -4: "repeated convergence failures of the fixed-point iteration: the problem may be stiff here; "
        "try method 'dop853' or smaller tolerances",
    -8: "the right-hand side failed (non-finite values?): check the parameters",
}


class _Method:
    """The adapter contract: ``start(t0, y0)``, ``advance(times) -> (len(times), n) states``,
    ``stats`` (nsteps, nrejected, nfev), ``advice(status)``."""

    def __init__(self, model: Model, acc: bool, accargs: tuple, options: RunOptions, n_out: int):
        self.model, self.options, self.n_out = model, options, n_out
        self.args = model.make_args(acc, *accargs)
        self.nsteps = self.nrejected = self.nfev = 0

    def fail(self, t, what: str, advice: str):
        raise SolverError(f"{self.options.method} failed at tau={t:.6g} ({what}): {advice}")


class _Compiled(_Method):
    """Shared driver of the compiled loops (dop853, rk4): chunks, samples, Ctrl-C, statistics."""

    def start(self, t0, y0, h0=0.0):
        self.t = float(t0)
        self.y = np.array(y0, dtype=float)
        n = self.y.shape[0]
        self.stats = np.zeros(3, dtype=np.int64)
        self.max_chunk = max(1, _CHUNK_WORK // (n * 16))
        self._alloc(n, h0)

    def advance(self, times, samples=np.zeros(0)):
        """Integrate to each output time; samples (a subset of the way there) are filled on the fly.

        Returns the states at ``times`` (all components) and the first n_out components at ``samples``.
        """
        out = np.empty((len(times), self.y.shape[0]))
        s_out = np.empty((len(samples), self.n_out))
        i_s = 0
        for i, t_stop in enumerate(times):
            base = int(self.stats[0] + self.stats[1])
            while True:
                _check_interrupt()
                status, self.t, i_s = _stale_cache_guard(self._chunk, float(t_stop), samples, i_s, s_out, base)
                if status == 0:
                    break
                if status < 0:
                    self.fail(self.t, _steppers.STATUS_TEXT[status], self.advice(status))
            out[i] = self.y
        self.nsteps, self.nrejected, self.nfev = (int(v) for v in self.stats)
        return out, s_out


def _stale_cache_guard(chunk, *args):
    """Call a compiled loop; if numba's on-disk cache holds a stale entry, recompile without it.

    The loops take the model's kernel (a numba dispatcher) as an argument, and numba keys their
    cache entries by that dispatcher; after the kernel's source changes, loading such an entry raises
    ReferenceError ("underlying object has vanished"). Then the loops are recompiled in memory.
    """
    try:
        return chunk(*args)
    except ReferenceError:
        from numba.core.caching import NullCache
        for fn in (_steppers.dop853_chunk, _steppers.rk4_chunk, _steppers.dop853_initial_step):
            fn._cache = NullCache()
        return chunk(*args)


class _Dop853(_Compiled):
    def _alloc(self, n, h0):
        # stages of the dynamical states (and of any component sampled densely) only: the other
        # accumulators' B-weighted stage sum is formed on the fly (_steppers.dop853_chunk)
        n_dyn = max(self.model.n_state, self.n_out)
        self.K = np.zeros((_steppers.N_STAGES_EXTENDED, n_dyn))
        self.kacc0 = np.zeros(n - n_dyn)
        self.ystage, self.ynew, self.fbuf = np.empty(n_dyn), np.empty(n), np.empty(n)
        self.F = np.empty((7, self.n_out))
        self.hstate = np.array([float(h0), 1e-4])
        _numba_cache.call(self.model.kernel, self.t, self.y, self.fbuf, self.args)
        self.K[0] = self.fbuf[:n_dyn]
        self.kacc0[:] = self.fbuf[n_dyn:]
        self.stats[2] += 1

    def _chunk(self, t_stop, samples, i_s, s_out, base):
        o = self.options
        rest = (self.args, self.t, self.y, self.hstate, t_stop, samples, i_s, s_out, self.n_out, o.rtol, o.atol,
                self.model.n_state, base + o.max_steps, self.max_chunk, self.K, self.kacc0, self.ystage, self.ynew,
                self.fbuf, self.F, self.stats, bool(self.model.threaded))
        own = (self.model.steppers or {}).get("dop853")
        status, t, i_s, _ = (_numba_cache.call(own, *rest) if own is not None
                             else _numba_cache.call(_steppers.dop853_chunk, self.model.kernel, *rest))
        return status, t, i_s

    def advice(self, status):
        o = self.options
        if status == -1:
            return f"raise max_steps (now {o.max_steps}) or loosen rtol/atol (now {o.rtol:g}/{o.atol:g})"
        if status == -2:
            return (f"the step size became too small: loosen rtol/atol (now {o.rtol:g}/{o.atol:g}); if the "
                    f"solution is smooth the problem may be stiff here: try method 'cvode'")
        return "the solution became non-finite: check the parameters, or tighten rtol/atol"


class _Rk4(_Compiled):
    def _alloc(self, n, h0):
        self.k = [np.empty(n) for _ in range(5)]

    def _chunk(self, t_stop, samples, i_s, s_out, base):
        k1, k2, k3, k4, ys = self.k
        rest = (self.args, self.t, self.y, self.options.dt, t_stop, samples, i_s, s_out, self.n_out, self.max_chunk,
                k1, k2, k3, k4, ys, self.stats)
        own = (self.model.steppers or {}).get("rk4")
        status, t, i_s, _ = (_numba_cache.call(own, *rest) if own is not None
                             else _numba_cache.call(_steppers.rk4_chunk, self.model.kernel, *rest))
        return status, t, i_s

    def advice(self, status):
        return f"the solution became non-finite: use a smaller step dt (now {self.options.dt:g}) or an adaptive method"


class _Cvode(_Method):
    def start(self, t0, y0, h0=0.0):
        from scikits.odes import ode  # the package's only import of scikits.odes (see module docstring)

        o = self.options
        self.t = float(t0)
        self._messages = []
        kernel, args = self.model.kernel, self.args

        def rhs(t, y, ydot):
            if _INTERRUPT.is_set():
                return -1          # unrecoverable: CVODE returns at once, the driver raises KeyboardInterrupt
            kernel(t, y, ydot, args)
            return 0

        def err_handler(error_code, module, function, msg, user_data=None):
            self._messages.append(msg.decode() if isinstance(msg, bytes) else str(msg))

        self._solver = ode("cvode", rhs, old_api=False, lmm_type="ADAMS", nonlinsolver="fixedpoint",
                           rtol=o.rtol, atol=o.atol, max_steps=o.max_steps, order=o.cvode_max_order,
                           err_handler=err_handler)
        self._solver.init_step(self.t, np.array(y0, dtype=float))

    def advance(self, times, samples=np.zeros(0)):
        allt = np.union1d(times, samples)
        out = np.empty((len(times), 0))
        s_out = np.empty((len(samples), self.n_out))
        res = {}
        for t in allt:
            r = self._solver.step(float(t))
            _check_interrupt()
            if r.flag < 0:
                t_err = r.errors.t if r.errors.t is not None else self.t
                detail = "; ".join(m.strip() for m in self._messages[-2:]) or str(r.message)
                self.fail(float(np.atleast_1d(t_err)[0]), f"flag {r.flag}: {detail}", self.advice(int(r.flag)))
            res[float(t)] = np.array(r.values.y)
            self.t = float(t)
        out = np.array([res[float(t)] for t in times])
        for i, t in enumerate(samples):
            s_out[i] = res[float(t)][:self.n_out]
        info = self._solver.get_info()
        self.nsteps, self.nrejected, self.nfev = (int(info["NumSteps"]), int(info["NumErrTestFails"]),
                                                  int(info["NumRhsEvals"]))
        return out, s_out

    def advice(self, flag):
        o = self.options
        return _CVODE_ADVICE.get(flag, "loosen rtol/atol or raise max_steps").format(max_steps=o.max_steps, rtol=o.rtol,
                                                                                      atol=o.atol)


#: method name -> adapter class (the runner knows nothing of the methods beyond the adapter contract)
METHOD_TABLE = {"dop853": _Dop853, "cvode": _Cvode, "rk4": _Rk4}
assert tuple(sorted(METHOD_TABLE)) == tuple(sorted(METHODS))


# --------------------------------------------------------------------------- Ctrl-C
_INTERRUPT = threading.Event()


def _check_interrupt():
    if _INTERRUPT.is_set():
        _INTERRUPT.clear()
        raise KeyboardInterrupt


@contextlib.contextmanager
def _interrupt_guard():
    """Turn SIGINT into a flag the drivers check (CVODE would otherwise report it as a solver failure)."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    _INTERRUPT.clear()
    signal.signal(signal.SIGINT, lambda signum, frame: _INTERRUPT.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        if _INTERRUPT.is_set():
            _INTERRUPT.clear()
            raise KeyboardInterrupt


# --------------------------------------------------------------------------- the plan
@dataclass(frozen=True)
class _Plan:
    """Segment ends of a run and the phase of each: transient segments, then one per sub-window."""

    t0: float
    transient: float
    window: float
    n_sub: int
    ends: tuple        # segment end times
    n_transient: int   # how many of them belong to the transient

    @property
    def tau0(self) -> float:
        return self.t0 + self.transient

    @property
    def sub_len(self) -> float:
        return self.window / self.n_sub

    @property
    def boundaries(self) -> np.ndarray:
        b = self.tau0 + self.sub_len * np.arange(self.n_sub + 1)
        b[-1] = self.t_end
        return b

    @property
    def t_end(self) -> float:
        return self.ends[-1]


def _make_plan(t0: float, transient: float, window: float, n_sub: int) -> _Plan:
    n_tr = 0 if transient == 0 else max(1, min(10, int(transient // (20 * TWO_PI))))
    ends = [t0 + transient * (i + 1) / n_tr for i in range(n_tr)]
    if n_tr:
        ends[-1] = t0 + transient
    tau0 = t0 + transient
    sub = tau0 + (window / n_sub) * np.arange(1, n_sub + 1)
    sub[-1] = tau0 + window
    return _Plan(t0, transient, window, n_sub, tuple(ends) + tuple(float(s) for s in sub), n_tr)


def _check_t_eval(t_eval, plan: _Plan, N: int) -> np.ndarray:
    t_eval = np.zeros(0) if t_eval is None else np.asarray(t_eval, dtype=float).ravel()
    if t_eval.size:
        lo, hi = plan.t0, plan.t_end
        if not np.all(np.isfinite(t_eval)) or np.any(np.diff(t_eval) <= 0):
            raise ValueError("t_eval must be strictly increasing and finite")
        slack = _TIME_EPS * max(1.0, abs(hi))
        if t_eval[0] < lo - slack or t_eval[-1] > hi + slack:
            raise ValueError(f"t_eval must lie within the run [{lo:.6g}, {hi:.6g}], got "
                             f"[{t_eval[0]:.6g}, {t_eval[-1]:.6g}]")
        t_eval = np.clip(t_eval, lo, hi)
        nbytes = t_eval.size * 2 * N * 8
        if nbytes > _MAX_TRAJECTORY_BYTES:
            raise ValueError(f"the requested trajectory ({t_eval.size} times x {2 * N} values = "
                             f"{nbytes / 2**30:.1f} GiB) is too large to keep in memory; ask for fewer t_eval points")
    return t_eval


# --------------------------------------------------------------------------- checkpoints
def _run_key(model: Model, settings: dict, t0: float, y0: np.ndarray, t_eval: np.ndarray) -> str:
    from . import __version__
    blob = json.dumps({"model": model.name, "params": model.params.to_dict(), "settings": settings, "t0": t0,
                       "y0": hashlib.sha256(y0.tobytes()).hexdigest(),
                       "t_eval": hashlib.sha256(t_eval.tobytes()).hexdigest(), "version": __version__},
                      sort_keys=True, default=json_default)
    return hashlib.sha256(blob.encode()).hexdigest()


@dataclass
class _Progress:
    """What the loop has done so far: everything a checkpoint holds."""

    seg_done: int
    t: float
    y: np.ndarray
    acc_at: list          # sub-window-block accumulators at the boundaries so far
    theta_at: list        # phases at the boundaries so far
    samples: np.ndarray   # (len(t_eval), 2N), filled up to n_samples
    n_samples: int
    stats: dict


def _save_checkpoint(path: Path, key: str, pr: _Progress) -> None:
    atomic_write(path, lambda fh: np.savez(
        fh, key=np.array(key), seg_done=np.array(pr.seg_done), t=np.array(pr.t), y=pr.y,
        acc_at=np.array(pr.acc_at, dtype=float).reshape(len(pr.acc_at), -1) if pr.acc_at else np.zeros((0, 0)),
        theta_at=np.array(pr.theta_at, dtype=float).reshape(len(pr.theta_at), -1) if pr.theta_at else np.zeros((0, 0)),
        samples=pr.samples[:pr.n_samples], stats=np.array(json.dumps(pr.stats))))


def _load_checkpoint(path: Path, key: str, plan: _Plan, model: Model, n_t: int, say) -> _Progress | None:
    """The progress stored at ``path`` if it is for these arguments and intact; None otherwise (warned)."""
    N, n_state = model.params.N, model.n_state
    n_acc = accumulator_size(N)
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            if str(z["key"]) != key:
                say(f"{model.name}: checkpoint {path} is for other arguments; starting afresh")
                return None
            seg = int(z["seg_done"])
            t = float(z["t"])
            y = np.array(z["y"], dtype=float)
            acc_at = np.array(z["acc_at"], dtype=float)
            theta_at = np.array(z["theta_at"], dtype=float)
            samples = np.array(z["samples"], dtype=float)
            stats = json.loads(str(z["stats"]))
    except Exception as exc:  # truncated (BadZipFile), flipped bytes (bad CRC), missing members, bad JSON
        warnings.warn(f"checkpoint {path} is unreadable ({type(exc).__name__}: {exc}); recomputing from the start",
                      RuntimeWarning, stacklevel=4)
        return None
    n_win = max(0, seg - plan.n_transient)
    expect_y = n_state + (n_acc if seg > plan.n_transient else 0)
    shapes_ok = (0 < seg <= len(plan.ends) and math.isclose(t, plan.ends[seg - 1]) and y.shape == (expect_y,)
                 and (acc_at.shape == (n_win + 1, n_acc // 2) if n_win else acc_at.size == 0)
                 and (theta_at.shape == (n_win + 1, N) if n_win else theta_at.size == 0)
                 and samples.ndim == 2 and samples.shape[1] == 2 * N and samples.shape[0] <= n_t
                 and isinstance(stats, dict) and "nsteps" in stats)
    if not shapes_ok or not (np.all(np.isfinite(y)) and np.all(np.isfinite(acc_at)) and np.all(np.isfinite(samples))):
        warnings.warn(f"checkpoint {path} holds arrays of the wrong shape or non-finite values; recomputing from "
                      f"the start", RuntimeWarning, stacklevel=4)
        return None
    full = np.empty((n_t, 2 * N))
    full[:samples.shape[0]] = samples
    return _Progress(seg, t, y, list(acc_at), list(theta_at), full, samples.shape[0], stats)


# --------------------------------------------------------------------------- the runner
def _reporter(progress, total: float, name: str):
    """(line callback, bar or None): tqdm on a terminal for progress=True; a callable gets lines."""
    if callable(progress):
        return progress, None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=total, unit="tau", desc=name, leave=False, file=sys.stderr,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| tau {n:.0f}/{total:.0f} [{elapsed}<{remaining}]")
        return (lambda line: None), bar
    return (lambda line: None), None


def run_model(model: Model, options: RunOptions | None = None, *, t_eval=None, **overrides) -> Run:
    """Integrate ``model`` through a transient and an averaging window; return the stationary rates.

    Parameters
    ----------
    model : Model
        From :func:`hmfreduced.full.model` or :func:`hmfreduced.reduced.model`.
    options : RunOptions, optional
        The run options (defaults: :class:`~hmfreduced.options.RunOptions`); keyword ``overrides``
        (``transient=``, ``window=``, ``n_sub=``, ``method=``, ``rtol=``, ``atol=``, ``dt=``,
        ``initial=``, ``t0=``, ``max_steps=``, ``cvode_max_order=``, ``progress=``, ``checkpoint=``)
        replace single fields.
    t_eval : array_like, optional
        Increasing times within the run at which to keep theta, theta' (``Run.t``, ``theta``,
        ``dtheta``).

    ``initial`` may be a :class:`Run` or a :class:`State`: the run then starts at its end time with
    its state (the force's phase continues), for the same or other parameters.
    """
    opts = RunOptions.build(options, **overrides)
    params = model.params
    N = params.N
    transient, window = opts.resolve(params)
    check_memory(N, opts.method, n_sub=opts.n_sub, n_state=model.n_state,
                 n_t=0 if t_eval is None else int(np.size(t_eval)))      # before the state is allocated
    if window / opts.n_sub < MIN_PERIODS_PER_SUB * TWO_PI:
        warnings.warn(f"sub-windows of {window / opts.n_sub:.3g} tau hold fewer than {MIN_PERIODS_PER_SUB} forcing "
                      f"periods: the tapered averages leak up to ~1e-3 of the oscillating power terms (the error bars "
                      f"include it); use a longer window or fewer sub-windows", RuntimeWarning, stacklevel=3)
    t0, y0 = _start(model, opts)
    h0 = _continued_step(opts.initial, opts.method)
    plan = _make_plan(t0, transient, window, opts.n_sub)
    t_eval = _check_t_eval(t_eval, plan, N)
    settings = dict(opts.settings(params), t_start=t0)
    say, bar = _reporter(opts.progress, plan.t_end - t0, model.name)
    ckpt = opts.checkpoint
    key = _run_key(model, settings, t0, y0, t_eval) if ckpt is not None else None
    pr = None
    if ckpt is not None and ckpt.exists():
        pr = _load_checkpoint(ckpt, key, plan, model, t_eval.size, say)
        if pr is not None:
            say(f"{model.name}: resuming from checkpoint {ckpt} at tau={pr.t:.6g}")
    if pr is None:
        zero = {"nsteps": 0, "nrejected": 0, "nfev": 0, "wall_time": 0.0}
        pr = _Progress(0, t0, y0, [], [], np.empty((t_eval.size, 2 * N)), 0,
                       {"transient": dict(zero), "window": dict(zero), **zero})
        if t_eval.size and t_eval[0] == t0:
            pr.samples[0] = np.concatenate([model.phases(y0), model.velocities(y0)])
            pr.n_samples = 1
    try:
        with _interrupt_guard():
            _loop(model, opts, plan, t_eval, pr, say, bar, ckpt, key, h0)
    finally:
        if bar is not None:
            bar.close()
    return _assemble(model, plan, t_eval, pr, settings)


def _continued_step(initial, method) -> float:
    """The last step size of the run being continued (so that continuing costs no restart), else 0."""
    if isinstance(initial, Run):
        initial = initial.end_state()
    if isinstance(initial, State) and initial.method == method:
        return max(0.0, float(initial.h_last))
    return 0.0


def _loop(model, opts, plan, t_eval, pr, say, bar, ckpt, key, h0=0.0):
    """Integrate segment by segment (a phase change starts a new solver), saving a checkpoint after each."""
    N, n_state = model.params.N, model.n_state
    n_acc = accumulator_size(N)
    driver, phase = None, None
    if bar is not None:
        bar.update(pr.t - plan.t0)
    for i in range(pr.seg_done, len(plan.ends)):
        in_window = i >= plan.n_transient
        want = "window" if in_window else "transient"
        if phase != want:
            if in_window and pr.y.shape[0] == n_state:      # window starts: add the accumulators
                pr.theta_at = [np.array(model.phases(pr.y), dtype=float)]
                pr.acc_at = [np.zeros(n_acc // 2)]
                pr.y = np.concatenate([pr.y, np.zeros(n_acc)])
            accargs = (plan.tau0, plan.sub_len, plan.n_sub) if in_window else ()
            h0 = getattr(driver, "hstate", [h0])[0] if driver is not None else h0
            driver = None   # free the finished phase's work arrays before the next phase allocates its own
            driver = METHOD_TABLE[opts.method](model, in_window, accargs, opts, n_out=n_state)
            driver.start(pr.t, pr.y, h0)
            counted = (driver.nsteps, driver.nrejected, driver.nfev)
            phase = want
        t_stop = plan.ends[i]
        slack = _TIME_EPS * max(1.0, abs(t_stop))
        inside = t_eval[(t_eval > pr.t + slack) & (t_eval <= t_stop + slack)]
        inside = np.minimum(inside, t_stop)
        c0 = time.perf_counter()
        ys, s_out = driver.advance(np.array([t_stop]), inside)
        dt = time.perf_counter() - c0
        new = (driver.nsteps, driver.nrejected, driver.nfev)
        for d in (pr.stats[phase], pr.stats):
            for k, a, b in zip(("nsteps", "nrejected", "nfev"), new, counted):
                d[k] += a - b
            d["wall_time"] += dt
        counted = new
        for j in range(inside.size):
            st = s_out[j]
            pr.samples[pr.n_samples] = np.concatenate([model.phases(st), model.velocities(st)])
            pr.n_samples += 1
        if bar is not None:
            bar.update(t_stop - pr.t)
        pr.t, pr.y = t_stop, ys[-1]
        if in_window:
            pr.acc_at.append(pr.y[n_state:n_state + n_acc // 2].copy())
            # a copy: model.phases returns a view, which would keep the whole state of every boundary alive
            pr.theta_at.append(np.array(model.phases(pr.y[:n_state]), dtype=float))
        pr.seg_done = i + 1
        say(f"{model.name}: tau {pr.t:.6g}/{plan.t_end:.6g} ({phase}, segment {i + 1}/{len(plan.ends)}, "
            f"{pr.stats['wall_time']:.1f} s)")
        if ckpt is not None:
            _save_checkpoint(ckpt, key, pr)
    if driver is not None and hasattr(driver, "hstate"):
        pr.stats["h_last"] = float(driver.hstate[0])


def _assemble(model: Model, plan: _Plan, t_eval, pr: _Progress, settings: dict) -> Run:
    N, n_state = model.params.N, model.n_state
    B = accumulator_size(N) // 2
    part = {nm: slice(j * N, (j + 1) * N) for j, nm in enumerate(TERMS)}
    whole = pr.y[n_state + B:n_state + 2 * B]
    value = whole[:-1] / whole[-1] if whole[-1] > 0 else np.zeros(B - 1)
    power = sum(np.abs(value[part[nm]]) for nm in ("w_Omega", "w_Gamma", "w_F"))
    scale = np.concatenate([power, power, power, np.abs(value[part["frequency"]])])
    rtol = 0.0 if settings["method"] == "rk4" else settings["rtol"]
    boundary_values = np.array(pr.acc_at)
    pr.acc_at = []      # the list's (n_sub + 1) arrays are now one array: keep one copy at the peak
    st = window_statistics(boundary_values, whole, rtol=rtol, power_scale=scale)
    del boundary_values
    val, err = st["value"], st["err"]
    y = pr.y[:n_state].copy()
    samples = pr.samples[:pr.n_samples]
    return Run(
        params=model.params, model=model.name,
        w_Omega=val[part["w_Omega"]], w_Gamma=val[part["w_Gamma"]], w_F=val[part["w_F"]],
        w_Omega_err=err[part["w_Omega"]], w_Gamma_err=err[part["w_Gamma"]], w_F_err=err[part["w_F"]],
        frequency=val[part["frequency"]], frequency_err=err[part["frequency"]],
        sub={nm: st["sub"][:, part[nm]] for nm in TERMS},
        boundary_t=plan.boundaries, boundary_theta=np.array(pr.theta_at),
        t=np.asarray(t_eval[:pr.n_samples], dtype=float), theta=samples[:, :N].copy(), dtheta=samples[:, N:].copy(),
        t_start=plan.t0, t_end=plan.t_end, state=y,
        theta_final=np.asarray(model.phases(y), dtype=float).copy(),
        dtheta_final=np.asarray(model.velocities(y), dtype=float).copy(),
        stats=pr.stats, settings=settings,
    )
