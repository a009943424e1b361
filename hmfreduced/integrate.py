"""Time integration (the only module that imports scikits.odes) and the stationary-rate runner.

A run has two phases:

1. transient, tau in [0, transient]: the dynamics alone (``Model.n_state`` states);
2. averaging window, tau in [transient, transient + window]: the dynamics plus four accumulators
   per oscillator, d acc/dtau = g(tau) P(tau) for the power terms P^Omega, P^Gamma, P^F and the
   velocity, with the sub-window taper g of :mod:`hmfreduced.averaging`. The rates are read from
   the accumulators at the n_sub + 1 sub-window boundaries; nothing dense is stored unless the
   caller asks for a trajectory with ``t_eval``.

Methods (measured in ``bench/``):

* ``"dop853"`` (default, rtol 1e-10, atol 1e-12): the explicit Dormand-Prince 8(5,3) method
  (scikits.odes' wrapper of Hairer's code). At these tolerances it is 1.5-7x cheaper than CVODE at
  rtol 1e-8 and its rate errors are 1e-13..1e-10 instead of 1e-8..1e-5 (bench/README.md).
* ``"cvode"``: SUNDIALS CVODE, Adams-Moulton with fixed-point iteration (the model is not stiff:
  BDF with a dense Jacobian is 7-11x slower at N = 100), order capped at 5
  (``CVODE_MAX_ORDER``). The independent reference the validation uses.

A solver failure raises :class:`SolverError` with the solver's flag and what to change.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ._io import atomic_write
from .averaging import DEFAULT_N_SUB, DEFAULT_PERIODS_PER_SUB, mean_and_error, subwindow_statistics

__all__ = ["Model", "Run", "SolverError", "run_model", "default_transient", "default_window", "METHODS"]

METHODS = ("cvode", "dop853")
TWO_PI = 2.0 * math.pi

# Adams orders above 5 become stability-limited when some gamma_n is large: in regime 2 with
# gamma_1 = 10 (Fig. 4, N = 100) CVODE at rtol 1e-10 took 584729 steps (34 s) at the default
# maximum order 12 and 55499 steps (2 s) at order 5; in regime 1b order 5 costs 10-20% fewer
# steps at a 4-6x larger (still tolerance-level) rate error. Measured with /tmp scripts recorded
# in bench/README.md.
CVODE_MAX_ORDER = 5
DEFAULT_METHOD = "dop853"
DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-12

# Per-output-interval step limit: generous because steps stay small (h ~ 0.03) when oscillator 1
# rings at sqrt(F) for F ~ 100, and output intervals can be a whole sub-window (~200 tau).
DEFAULT_MAX_STEPS = 500_000
# Transient: amplitudes of the slowest free mode decay as exp(-gamma_min tau / 2); 60/gamma_min
# leaves exp(-30) of an O(1) start (at 30/gamma_min, w_1^Omega of a regime-1b case still drifted
# by 1e-5 relative across the window). Never shorter than 50 forcing periods.
_TRANSIENT_DAMPING_TIMES = 60.0
_MIN_TRANSIENT = 50 * TWO_PI
# A sub-window shorter than this many forcing periods makes tapered averages of the oscillating
# power terms inaccurate (~1e-4 of their amplitude at 10 periods); we warn below it.
_MIN_PERIODS_PER_SUB = 10
# A requested dense trajectory above this many bytes is refused (use fewer t_eval points).
_MAX_TRAJECTORY_BYTES = 2 * 1024**3


class SolverError(RuntimeError):
    """The integrator could not reach an output time; the message says what to change."""


@dataclass(frozen=True)
class Model:
    """A model as data: what :func:`run_model` needs to integrate it and average its powers.

    Attributes
    ----------
    name : str
    params : Params
    n_state : int
        Number of dynamical states (accumulators come after them).
    make_rhs : callable
        ``make_rhs(acc, tau0=0., sub_len=1., n_sub=1) -> f(tau, y, ydot)`` filling ydot in place;
        with ``acc=True`` it also fills the 4N + 1 accumulator derivatives y[n_state:]
        (``ACCUMULATORS`` order: g P^Omega, g P^Gamma, g P^F, g theta', each (N,), then g).
    phases, velocities : callable
        Map a state array (..., n_state) to the N phases / velocities theta_n, theta_n'.
    initial : callable
        ``initial(spec) -> y0`` of shape (n_state,), for spec 'rest', 'corotating' or an array.
    """

    name: str
    params: object
    n_state: int
    make_rhs: Callable
    phases: Callable
    velocities: Callable
    initial: Callable


@dataclass(frozen=True)
class Run:
    """Result of :func:`run_model`. Arrays of shape (N,) are indexed by oscillator (0 = oscillator 1).

    Attributes
    ----------
    params : Params
    model : str
    w_Omega, w_Gamma, w_F : ndarray, shape (N,)
        Stationary rates of Eq. (rate): mean of the tapered sub-window averages.
    w_Omega_err, w_Gamma_err, w_F_err : ndarray, shape (N,)
        Averaging error of those means: sub-window standard error, or the drift between the
        window's halves if larger (see :mod:`hmfreduced.averaging`). Excludes integration error.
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
    y_final : ndarray, shape (n_state,)
        Dynamical state at the end of the window (to continue a run).
    stats : dict
        Solver statistics: 'nsteps' (accepted), 'nrejected', 'nfev', 'wall_time' (s), and per phase.
    settings : dict
        transient, window, n_sub, method, rtol, atol, initial, max_steps.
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
    y_final: np.ndarray
    stats: dict
    settings: dict = field(default_factory=dict)

    @property
    def balance(self) -> np.ndarray:
        """w_Omega + w_Gamma + w_F per oscillator: zero in a stationary state (never imposed)."""
        return self.w_Omega + self.w_Gamma + self.w_F

    @property
    def balance_err(self) -> np.ndarray:
        """Error estimate of :attr:`balance`, as for the rates (:func:`mean_and_error`)."""
        return mean_and_error(self.sub["w_Omega"] + self.sub["w_Gamma"] + self.sub["w_F"])[1]

    def to_dict(self) -> dict:
        """JSON-ready dictionary (lists of N floats for per-oscillator quantities)."""
        return {
            "model": self.model,
            "params": self.params.to_dict(),
            "settings": self.settings,
            "w_Omega": self.w_Omega.tolist(), "w_Gamma": self.w_Gamma.tolist(), "w_F": self.w_F.tolist(),
            "w_Omega_err": self.w_Omega_err.tolist(), "w_Gamma_err": self.w_Gamma_err.tolist(),
            "w_F_err": self.w_F_err.tolist(),
            "frequency": self.frequency.tolist(), "frequency_err": self.frequency_err.tolist(),
            "balance": self.balance.tolist(),
            "stats": self.stats,
        }

    def summary(self) -> str:
        """A short readable summary: oscillator 1, Omega-set statistics, balance, solver cost."""
        p = self.params
        w = (self.w_Omega, self.w_Gamma, self.w_F)
        e = (self.w_Omega_err, self.w_Gamma_err, self.w_F_err)
        lines = [
            f"{self.model} model, {p!r}",
            f"tau: transient {self.settings['transient']:.6g}, window {self.settings['window']:.6g} "
            f"({self.settings['n_sub']} sub-windows); {self.settings['method']} rtol={self.settings['rtol']:g} "
            f"atol={self.settings['atol']:g}",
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


def default_transient(params) -> float:
    """Default transient length: 60 / min(gamma), at least 50 forcing periods."""
    return max(_MIN_TRANSIENT, _TRANSIENT_DAMPING_TIMES / float(np.min(params.gamma)))


def default_window(n_sub: int = DEFAULT_N_SUB) -> float:
    """Default window: n_sub sub-windows of 32 forcing periods each."""
    return n_sub * DEFAULT_PERIODS_PER_SUB * TWO_PI


# --------------------------------------------------------------------------- solver drivers
_CVODE_ADVICE = {
    -1: "too many steps before the next output: raise max_steps (now {max_steps}) or shorten the output interval",
    -2: "too much accuracy requested: loosen rtol/atol (now {rtol:g}/{atol:g})",
    -3: "repeated error-test failures (step size too small): loosen rtol/atol, or the solution may be blowing up",
    -4: "repeated convergence failures of the fixed-point iteration: the problem may be stiff here; "
        "try method='dop853' or smaller tolerances",
    -8: "the right-hand side failed (non-finite values?): check the parameters",
}


class _Driver:
    """Steps one solver forward through increasing output times; counts the work done."""

    def __init__(self, method, rhs, t0, y0, rtol, atol, max_steps):
        self.method = method
        self.rtol, self.atol, self.max_steps = rtol, atol, max_steps
        self.t = float(t0)
        self.y = np.array(y0, dtype=float)
        self.nsteps = 0
        self.nrejected = 0
        self.nfev = 0
        from scikits.odes import ode  # the package's only import of scikits.odes (see module docstring)

        if method == "cvode":
            self._messages = []

            def err_handler(error_code, module, function, msg, user_data=None):
                self._messages.append(msg.decode() if isinstance(msg, bytes) else str(msg))

            self._solver = ode("cvode", rhs, old_api=False, lmm_type="ADAMS", nonlinsolver="fixedpoint",
                               rtol=rtol, atol=atol, max_steps=max_steps, order=CVODE_MAX_ORDER,
                               err_handler=err_handler)
            self._solver.init_step(self.t, self.y)
        elif method == "dop853":
            self._count = [0]

            def counted(t, y, ydot):
                self._count[0] += 1
                rhs(t, y, ydot)

            self._rhs = counted
            self._ode = ode
        else:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")

    def advance(self, times) -> np.ndarray:
        """Integrate to each of the increasing ``times``; return the states there, shape (len, n)."""
        times = np.asarray(times, dtype=float)
        out = np.empty((len(times), self.y.shape[0]))
        if self.method == "cvode":
            for i, t in enumerate(times):
                r = self._solver.step(t)
                if r.flag < 0:
                    self._fail(r.flag, r.errors.t, r.message)
                out[i] = r.values.y
            info = self._solver.get_info()
            self.nsteps = int(info["NumSteps"])
            self.nrejected = int(info["NumErrTestFails"])
            self.nfev = int(info["NumRhsEvals"])
        else:
            for i, t in enumerate(times):
                solver = self._ode("dop853", self._rhs, old_api=False, rtol=self.rtol, atol=self.atol,
                                   nsteps=self.max_steps)
                with warnings.catch_warnings():
                    # scipy warns on failure; the failure is reported below as a SolverError
                    warnings.simplefilter("ignore", UserWarning)
                    r = solver.solve(np.array([self.t if i == 0 else times[i - 1], t]), self.y if i == 0 else out[i - 1])
                if r.flag < 0 or len(r.values.t) < 2:
                    self._fail(r.flag, r.errors.t, r.message)
                out[i] = r.values.y[-1]
                # Hairer's DOP853 reports its accepted and rejected steps in IWORK(19), IWORK(20).
                iwork = solver._integrator.solver._integrator.iwork
                self.nsteps += int(iwork[18])
                self.nrejected += int(iwork[19])
            self.nfev = self._count[0]
        if not np.all(np.isfinite(out)):
            raise SolverError(f"{self.method}: the state became non-finite before tau={times[-1]:.6g}; "
                              f"tighten rtol/atol (now {self.rtol:g}/{self.atol:g}) or check the parameters")
        self.t = float(times[-1])
        self.y = out[-1].copy()
        return out

    def _fail(self, flag, t_err, message):
        t_txt = f"{float(np.atleast_1d(t_err)[0]):.6g}" if t_err is not None else f">{self.t:.6g}"
        if self.method == "cvode":
            advice = _CVODE_ADVICE.get(int(flag), "loosen rtol/atol or raise max_steps").format(
                max_steps=self.max_steps, rtol=self.rtol, atol=self.atol)
            detail = "; ".join(m.strip() for m in self._messages[-2:]) or str(message)
        else:
            advice = (f"raise max_steps (now {self.max_steps}) or loosen rtol/atol (now {self.rtol:g}/{self.atol:g}); "
                      f"if steps become tiny the problem may be stiff here: try method='cvode'")
            detail = str(message)
        raise SolverError(f"{self.method} failed at tau={t_txt} with flag {flag} ({detail}): {advice}")


# --------------------------------------------------------------------------- checkpoints
def _atomic_save(path: Path, **arrays) -> None:
    """Write an .npz so that an interruption never leaves a partial file at ``path``."""
    atomic_write(path, lambda fh: np.savez(fh, **arrays))


def _run_key(model: Model, settings: dict, t_eval: np.ndarray) -> str:
    from . import __version__
    blob = json.dumps({"model": model.name, "params": model.params.to_dict(), "settings": settings,
                       "t_eval": hashlib.sha256(t_eval.tobytes()).hexdigest(), "version": __version__},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


# --------------------------------------------------------------------------- the runner
def _check_positive(name, value, *, allow_zero=False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return v


def run_model(model: Model, *, transient: float | None = None, window: float | None = None,
              n_sub: int = DEFAULT_N_SUB, method: str = DEFAULT_METHOD, rtol: float = DEFAULT_RTOL,
              atol: float = DEFAULT_ATOL,
              initial="rest", t_eval=None, max_steps: int = DEFAULT_MAX_STEPS,
              progress: bool | Callable[[str], None] = False, checkpoint: str | os.PathLike | None = None) -> Run:
    """Integrate ``model`` through a transient and an averaging window; return the stationary rates.

    Parameters
    ----------
    model : Model
        From :func:`hmfreduced.full.model` or :func:`hmfreduced.reduced.model`.
    transient : float, optional
        Length in tau of the discarded transient; default :func:`default_transient`.
    window : float, optional
        Length in tau of the averaging window; default :func:`default_window` (n_sub x 32 periods).
    n_sub : int
        Number of sub-windows (>= 2) for the error estimate.
    method : {'dop853', 'cvode'}
        Default 'dop853' (cheaper and more accurate on the rates; bench/README.md).
    rtol, atol : float
        Solver tolerances, default 1e-10 and 1e-12 (scikits.odes 2.7 hands CVODE float32-rounded values).
    initial : 'rest', 'corotating' or array
        Initial condition (see the model's ``initial``).
    t_eval : array_like, optional
        Increasing times in [0, transient + window] at which to keep theta, theta'.
    max_steps : int
        Step limit per output interval.
    progress : bool or callable
        True prints one line per segment to stderr; a callable receives those lines.
    checkpoint : path, optional
        An .npz written atomically at every segment; rerunning with the same arguments resumes
        from it (results then agree with an uninterrupted run to solver tolerance).
    """
    params = model.params
    N = params.N
    transient = default_transient(params) if transient is None else _check_positive("transient", transient, allow_zero=True)
    if isinstance(n_sub, bool) or not isinstance(n_sub, (int, np.integer)) or n_sub < 2:
        raise ValueError(f"n_sub must be an integer >= 2, got {n_sub!r}")
    n_sub = int(n_sub)
    window = default_window(n_sub) if window is None else _check_positive("window", window)
    rtol = _check_positive("rtol", rtol)
    atol = _check_positive("atol", atol)
    if rtol >= 1:
        raise ValueError(f"rtol must be < 1, got {rtol}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    sub_len = window / n_sub
    if sub_len < _MIN_PERIODS_PER_SUB * TWO_PI:
        warnings.warn(f"sub-windows of {sub_len:.3g} tau hold fewer than {_MIN_PERIODS_PER_SUB} forcing periods; "
                      f"tapered averages of the oscillating power terms will be inaccurate (use a longer window "
                      f"or fewer sub-windows)", RuntimeWarning, stacklevel=3)
    y0 = model.initial(initial)
    t_end = transient + window
    t_eval = np.zeros(0) if t_eval is None else np.asarray(t_eval, dtype=float).ravel()
    if t_eval.size:
        if not np.all(np.isfinite(t_eval)) or np.any(np.diff(t_eval) <= 0) or t_eval[0] < 0 or t_eval[-1] > t_end:
            raise ValueError(f"t_eval must be strictly increasing, finite and within [0, {t_end:.6g}]")
        nbytes = t_eval.size * 2 * N * 8
        if nbytes > _MAX_TRAJECTORY_BYTES:
            raise ValueError(f"the requested trajectory ({t_eval.size} times x {2 * N} values = {nbytes / 2**30:.1f} GiB) "
                             f"is too large to keep in memory; ask for fewer t_eval points")
    init_desc = initial if isinstance(initial, str) else "array"
    settings = {"transient": transient, "window": window, "n_sub": n_sub, "method": method, "rtol": rtol,
                "atol": atol, "initial": init_desc, "max_steps": int(max_steps)}
    report = _progress_printer(progress)

    # Segments: ~10 for the transient (for progress and checkpoints), then one per sub-window.
    n_tr = 0 if transient == 0 else max(1, min(10, int(transient // (20 * TWO_PI))))
    seg_ends = [transient * (i + 1) / n_tr for i in range(n_tr)]
    boundaries = transient + sub_len * np.arange(n_sub + 1)
    boundaries[-1] = t_end
    seg_ends += list(boundaries[1:])
    n_state = model.n_state

    # ---- state of the run, possibly restored from a checkpoint
    seg_done = 0
    t_now = 0.0
    y_now = y0
    acc_at = [np.zeros(4 * N + 1)]
    theta_at = []
    samples_t, samples_y = [], []
    stats = {k: {"nsteps": 0, "nrejected": 0, "nfev": 0, "wall_time": 0.0} for k in ("transient", "window")}
    stats.update({"nsteps": 0, "nrejected": 0, "nfev": 0, "wall_time": 0.0})
    ckpt = Path(checkpoint) if checkpoint is not None else None
    key = _run_key(model, settings, t_eval) if ckpt is not None else None
    if ckpt is not None and ckpt.exists():
        with np.load(ckpt, allow_pickle=False) as z:
            if str(z["key"]) == key:
                seg_done = int(z["seg_done"])
                t_now = float(z["t"])
                y_now = z["y"]
                acc_at = list(z["acc_at"])
                theta_at = list(z["theta_at"])
                samples_t = list(z["samples_t"])
                samples_y = list(z["samples_y"])
                stats = json.loads(str(z["stats"]))
                report(f"{model.name}: resuming from checkpoint {ckpt} at tau={t_now:.6g}")
            else:
                report(f"{model.name}: checkpoint {ckpt} is for other arguments; starting afresh")

    if seg_done == 0 and t_eval.size and t_eval[0] == 0.0:
        samples_t.append(0.0)
        samples_y.append(np.concatenate([model.phases(y0), model.velocities(y0)]))
    driver = None
    phase = None
    for i in range(seg_done, len(seg_ends)):
        in_window = i >= n_tr
        if in_window and phase != "window":
            if len(y_now) == n_state:
                theta_at = [np.asarray(model.phases(y_now), dtype=float)]
                y_now = np.concatenate([y_now, np.zeros(4 * N + 1)])
            driver = _Driver(method, model.make_rhs(True, transient, sub_len, n_sub), t_now, y_now, rtol, atol, max_steps)
            phase = "window"
        elif not in_window and phase is None:
            driver = _Driver(method, model.make_rhs(False), t_now, y_now, rtol, atol, max_steps)
            phase = "transient"
        t_stop = seg_ends[i]
        inside = t_eval[(t_eval > t_now) & (t_eval < t_stop)]
        times = np.concatenate([inside, [t_stop]])
        n0, r0, f0, c0 = driver.nsteps, driver.nrejected, driver.nfev, time.perf_counter()
        ys = driver.advance(times)
        dt = time.perf_counter() - c0
        for key_ in (phase, None):
            d = stats if key_ is None else stats[key_]
            d["nsteps"] += driver.nsteps - n0
            d["nrejected"] += driver.nrejected - r0
            d["nfev"] += driver.nfev - f0
            d["wall_time"] += dt
        if t_eval.size:
            hit = np.isin(t_eval, times)
            for t_s in t_eval[hit]:
                j = int(np.flatnonzero(times == t_s)[0])
                samples_t.append(t_s)
                samples_y.append(np.concatenate([model.phases(ys[j, :n_state]), model.velocities(ys[j, :n_state])]))
        t_now, y_now = t_stop, ys[-1]
        if in_window:
            acc_at.append(y_now[n_state:].copy())
            theta_at.append(np.asarray(model.phases(y_now[:n_state]), dtype=float))
        report(f"{model.name}: tau {t_now:.6g}/{t_end:.6g} ({phase}, segment {i + 1}/{len(seg_ends)}, "
               f"{stats['wall_time']:.1f} s)")
        if ckpt is not None:
            _atomic_save(ckpt, key=np.array(key), seg_done=np.array(i + 1), t=np.array(t_now), y=y_now,
                         acc_at=np.array(acc_at), theta_at=np.array(theta_at),
                         samples_t=np.array(samples_t, dtype=float),
                         samples_y=np.array(samples_y, dtype=float).reshape(len(samples_y), 2 * N),
                         stats=np.array(json.dumps(stats)))

    sub, mean, err = subwindow_statistics(np.array(acc_at))
    names = ("w_Omega", "w_Gamma", "w_F", "frequency")
    parts = {nm: (mean[j * N:(j + 1) * N], err[j * N:(j + 1) * N], sub[:, j * N:(j + 1) * N]) for j, nm in enumerate(names)}
    samples_y = np.array(samples_y, dtype=float).reshape(len(samples_y), 2 * N)
    return Run(
        params=params, model=model.name,
        w_Omega=parts["w_Omega"][0], w_Gamma=parts["w_Gamma"][0], w_F=parts["w_F"][0],
        w_Omega_err=parts["w_Omega"][1], w_Gamma_err=parts["w_Gamma"][1], w_F_err=parts["w_F"][1],
        frequency=parts["frequency"][0], frequency_err=parts["frequency"][1],
        sub={nm: parts[nm][2] for nm in names},
        boundary_t=boundaries, boundary_theta=np.array(theta_at),
        t=np.array(samples_t, dtype=float), theta=samples_y[:, :N], dtheta=samples_y[:, N:],
        y_final=np.asarray(y_now[:n_state]).copy(), stats=stats, settings=settings,
    )


def _progress_printer(progress):
    if callable(progress):
        return progress
    if progress:
        return lambda line: print(line, file=sys.stderr, flush=True)
    return lambda line: None
