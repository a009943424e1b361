"""The integration methods: one adapter per method, and every per-method rule in it (the only importer of
scikits.odes).

Each adapter has one contract -- ``start(t0, y0, h0)``, ``advance(times, samples) -> (states, sampled states)``,
``nsteps``/``nrejected``/``nfev``, ``last_step``, ``advice(status)`` -- and carries its rules as class data: the
options it takes (``OPTIONS``) and their defaults (``DEFAULTS``), how a run's settings read (``describe``), the
tolerance its integration floor scales with (``floor_rtol``), and the work arrays it allocates
(``work_vectors``). :class:`~hmfreduced.solve.options.RunOptions` asks the table which options a method takes;
:func:`memory_estimate` asks it for memory; the runner knows nothing of the methods beyond the contract.

* ``"dop853"`` (default, rtol 1e-10, atol 1e-12): the Dormand-Prince 8(5,3) pair compiled together with the model's
  right-hand side (:mod:`hmfreduced.solve.steppers`), dense output for trajectory samples, the accumulators outside
  the error norm;
* ``"cvode"``: SUNDIALS CVODE through scikits.odes, Adams-Moulton with fixed-point iteration (the model is not stiff:
  BDF with a dense Jacobian is 7-11x slower at N = 100), maximum order ``cvode_max_order`` (default 5). The
  independent reference of the validation;
* ``"rk4"``: the paper's fixed-step classical Runge-Kutta (default dt = 2 pi/100), compiled, so its error against the
  adaptive methods can be seen (bench/README.md).
"""

from __future__ import annotations

import math
import threading

import numpy as np

from .. import _io, _numba_cache
from ..averaging import accumulator_size
from ..model.kernels import quadrature_weights
from ..model.sincos import LIMIT as SINCOS_LIMIT
from . import steppers
from ._compiled import STEPPERS

__all__ = ["METHOD_TABLE", "METHODS", "DEFAULT_METHOD", "SolverError", "memory_estimate", "check_memory",
           "BASELINE_BYTES", "INTERRUPT", "check_interrupt", "phase_extent", "PHASE_LIMIT_MARGIN"]

TWO_PI = 2.0 * math.pi
# Work per compiled chunk (state components x stages) before control returns to Python: ~0.1-0.5 s, so that
# progress is reported and Ctrl-C is honoured promptly at every size.
_CHUNK_WORK = 20_000_000
# Step limit per output interval: steps stay small (h ~ 0.03) when oscillator 1 rings at sqrt(F) for F ~ 100, and
# an output interval can be a whole sub-window (~200 tau).
DEFAULT_MAX_STEPS = 500_000
DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-12

#: Set by the runner's SIGINT handler (Ctrl-C): the adapters stop within a compiled chunk.
INTERRUPT = threading.Event()
#: A failure is blamed on the kernels' sin/cos range (``|x|`` <= model.sincos.LIMIT, NaN beyond) when a phase, or tau
#: minus a phase, is within this fraction of the limit: 1.3e4 rad, far more than the phases move between the state an
#: adapter last saw and the failing step (``|theta'|`` times an output interval: < 1e3 here), far less than the limit.
PHASE_LIMIT_MARGIN = 1e-3


class SolverError(RuntimeError):
    """The integrator could not reach an output time; the message says what to change."""


def check_interrupt() -> None:
    """KeyboardInterrupt if Ctrl-C was pressed since the last check (the flag of :data:`INTERRUPT`)."""
    if INTERRUPT.is_set():
        INTERRUPT.clear()
        raise KeyboardInterrupt


class _Method:
    """The adapter contract (module docstring). Subclasses set the rules and implement start/advance."""

    name = ""
    OPTIONS: tuple = ()
    DEFAULTS: dict = {}

    def __init__(self, model, phase, options, n_out: int):
        self.model, self.phase, self.options, self.n_out = model, phase, options, int(n_out)
        self.args = model.make_args(phase)
        self.nsteps = self.nrejected = self.nfev = 0

    @property
    def last_step(self) -> float:
        """The last step size (what a continuation goes on with); 0 if the method has none to give."""
        return 0.0

    def fail(self, t, what: str, advice: str, y=None):
        """SolverError with what happened and what to change; a state y near the sin/cos range gets that advice."""
        extent = phase_extent(self.model, t, y) if y is not None else 0.0
        if extent >= SINCOS_LIMIT * (1.0 - PHASE_LIMIT_MARGIN):
            advice = (f"the phases are unwrapped and reached |theta| or |tau - theta| = {extent:.4g}, the end of the "
                      f"kernels' sin/cos range (|x| <= {SINCOS_LIMIT:.3g}); start the run with tau and the phases "
                      f"reduced mod 2 pi (that changes no force), or split it")
        raise SolverError(f"{self.name} failed at tau={t:.6g} ({what}): {advice}")

    def check_finite(self, t, y):
        """SolverError if an output state is not finite: the extra states (a window's accumulators) are outside the
        error norm, so without this check they could turn to NaN rates silently."""
        if not np.all(np.isfinite(y)):
            where = "extra states" if np.all(np.isfinite(y[:self.model.n_state])) else "state"
            self.fail(t, f"non-finite {where}", "check the parameters and the initial state", y)

    @classmethod
    def describe(cls, settings: dict) -> str:
        """How a run's settings read in a summary line."""
        return f"{cls.name} rtol={settings['rtol']:g} atol={settings['atol']:g}"

    @classmethod
    def floor_rtol(cls, settings: dict) -> float:
        """The relative tolerance the rates' integration floor scales with (:mod:`hmfreduced.averaging`)."""
        return float(settings["rtol"])

    @classmethod
    def work_vectors(cls, n_dyn: int, n: int, dense: bool = False) -> float:
        """Float64 vectors of length ~1 the method allocates for n states, n_dyn of them dynamical (dense: with
        trajectory samples)."""
        raise NotImplementedError


class _Compiled(_Method):
    """Shared driver of the compiled loops (dop853, rk4): chunks, samples, Ctrl-C, statistics."""

    def start(self, t0, y0, h0=0.0):
        self.t = float(t0)
        self.y = np.array(y0, dtype=float)
        self.max_chunk = max(1, _CHUNK_WORK // (self.y.shape[0] * 16))
        self.work = self._work(self.y.shape[0], h0)
        self._loop = STEPPERS[(self.model.compiled, self.name)]

    def advance(self, times, samples=np.zeros(0)):
        """Integrate to each output time; samples (a subset of the way there) are filled on the fly.

        Returns the states at ``times`` (all components) and the first n_out components at ``samples``.
        """
        out = np.empty((len(times), self.y.shape[0]))
        s_out = np.empty((len(samples), self.n_out))
        samples = np.ascontiguousarray(samples, dtype=float)
        if samples.size:
            self._with_samples()
        i_s = 0
        stats = self.work.stats
        for i, t_stop in enumerate(times):
            limit = int(stats[0] + stats[1]) + self._step_limit()
            while True:
                check_interrupt()
                status, self.t, i_s = _numba_cache.call(self._loop, self.args, self.work, self.y, self.t, float(t_stop),
                                                        limit, samples, i_s, s_out)
                if status == 0:
                    break
                if status < 0:
                    self.fail(self.t, steppers.STATUS_TEXT[status], self.advice(status), self.y)
            self.check_finite(self.t, self.y)
            out[i] = self.y
        self.nsteps, self.nrejected, self.nfev = (int(v) for v in stats)
        return out, s_out


def phase_extent(model, t: float, y) -> float:
    """The largest ``|theta_n|`` or ``|t - theta_n|`` of a model's state y: what the kernels take sin and cos of (up to
    the differences of phases, which are smaller).

    Parameters
    ----------
    model : Model
        The model (its ``phases`` and ``n_state``).
    t : float
        The time.
    y : array_like
        The model's state (its first ``n_state`` entries are used).

    Returns
    -------
    float
        The largest of ``|theta_n|`` and ``|t - theta_n|``; 0.0 if a phase is not finite.
    """
    theta = np.asarray(model.phases(np.asarray(y, dtype=float)[:model.n_state]), dtype=float)
    if not np.all(np.isfinite(theta)):
        return 0.0
    return float(max(np.max(np.abs(theta)), np.max(np.abs(t - theta))))


def _quadrature(model, phase, n_extra: int) -> tuple[int, np.ndarray]:
    """(n_q, spec) of the extra states' quadrature for the compiled DOP853: the model's
    (:attr:`~hmfreduced.model.contract.Model.quadrature`) or one block of weight 1; (0, []) without extra states."""
    if n_extra == 0:
        return 0, np.zeros(0)
    q = model.quadrature(phase) if model.quadrature is not None else None
    if q is None:
        return n_extra, np.zeros(0)
    n_q, spec = q
    if n_extra % n_q or n_extra // n_q > 2:
        raise ValueError(f"{model.name}: {n_extra} extra states are not one or two quadrature blocks of {n_q}")
    return int(n_q), np.asarray(spec, dtype=float)


class _Dop853(_Compiled):
    name = "dop853"
    OPTIONS = ("rtol", "atol", "max_steps")
    DEFAULTS = {"rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL, "max_steps": DEFAULT_MAX_STEPS}

    def _work(self, n, h0):
        # stages of the dynamical states (and of any component sampled densely) only; the extra states are
        # quadratures of the integrands the kernel writes beside the stages of nonzero weight (steppers.dop853_chunk)
        m, o = self.model, self.options
        n_dyn = m.n_state if self.n_out <= m.n_state else n
        n_q, spec = _quadrature(m, self.phase, n - n_dyn)
        w = steppers.dop853_work(n_dyn, n_q, (n - n_dyn) // n_q if n_q else 0, spec, self.n_out, rtol=o.rtol,
                                 atol=o.atol, n_err=m.n_state if m.n_err is None else m.n_err,
                                 max_chunk=self.max_chunk, threaded=m.threaded, h0=h0)
        _numba_cache.call(m.kernel, self.t, self.y, w.Kw[0], self.args)
        if w.g.shape[0]:
            _numba_cache.call(quadrature_weights, self.t, w.spec, w.g, 0)
        w.stats[2] += 1
        return w

    def _step_limit(self):
        return self.options.max_steps

    def _with_samples(self):
        self.work = steppers.with_dense_output(self.work)

    @property
    def last_step(self) -> float:
        return float(self.work.h[0])

    def advice(self, status):
        o = self.options
        if status == -1:
            return f"raise max_steps (now {o.max_steps}) or loosen rtol/atol (now {o.rtol:g}/{o.atol:g})"
        if status == -2:
            return (f"the step size became too small: loosen rtol/atol (now {o.rtol:g}/{o.atol:g}); if the "
                    f"solution is smooth the problem may be stiff here: try method 'cvode'")
        return "the solution became non-finite: check the parameters, or tighten rtol/atol"

    @classmethod
    def work_vectors(cls, n_dyn, n, dense=False):
        # stages: 16 of the n_dyn dynamical values, and the integrands Q (half the n - n_dyn accumulators) beside the
        # 9 of nonzero weight; dense output (7 x n_dyn) only for samples; stage argument, ynew; the state y
        return (18 + 7 * dense) * n_dyn + 9 * (n - n_dyn) // 2 + n


class _Rk4(_Compiled):
    name = "rk4"
    OPTIONS = ("dt",)
    # The paper integrates with fixed-step RK4 at 100 steps per forcing period.
    DEFAULTS = {"dt": TWO_PI / 100}

    def _work(self, n, h0):
        return steppers.rk4_work(n, self.n_out, dt=self.options.dt, max_chunk=self.max_chunk)

    def _step_limit(self):
        return 2**62

    def _with_samples(self):
        pass

    def advice(self, status):
        return f"the solution became non-finite: use a smaller step dt (now {self.options.dt:g}) or an adaptive method"

    @classmethod
    def describe(cls, settings):
        return f"rk4 dt={settings['dt']:g}"

    @classmethod
    def floor_rtol(cls, settings):
        return 0.0      # no tolerance: the error bars exclude RK4's truncation error (compare with dop853)

    @classmethod
    def work_vectors(cls, n_dyn, n, dense=False):
        return 6 * n


_CVODE_ADVICE = {
    -1: "too many steps before the next output: raise max_steps (now {max_steps}) or shorten the output interval",
    -2: "too much accuracy requested: loosen rtol/atol (now {rtol:g}/{atol:g})",
    -3: "repeated error-test failures (step size too small): loosen rtol/atol, or the solution may be blowing up",
    -4: "repeated convergence failures of the fixed-point iteration: the problem may be stiff here; "
        "try method 'dop853' or smaller tolerances",
    -8: "the right-hand side failed (non-finite values?): check the parameters",
}


class _Cvode(_Method):
    name = "cvode"
    OPTIONS = ("rtol", "atol", "max_steps", "cvode_max_order")
    # Adams orders above 5 become stability-limited when some gamma_n is large: in regime 2 with gamma_1 = 10
    # (Fig. 4, N = 100) CVODE at rtol 1e-10 took 584729 steps (34 s) at SUNDIALS' default maximum order 12 and
    # 55499 steps (2 s) at order 5 (bench/cvode_order.py, bench/README.md).
    DEFAULTS = {"rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL, "max_steps": DEFAULT_MAX_STEPS, "cvode_max_order": 5}

    def start(self, t0, y0, h0=0.0):
        from scikits.odes import ode  # the package's only import of scikits.odes (see the module docstring)

        o = self.options
        self.t = float(t0)
        self._messages = []
        kernel, args = self.model.kernel, self.args

        def rhs(t, y, ydot):
            if INTERRUPT.is_set():
                return -1          # unrecoverable: CVODE returns at once, the driver raises KeyboardInterrupt
            kernel(t, y, ydot, args)
            return 0

        def err_handler(error_code, module, function, msg, user_data=None):
            self._messages.append(msg.decode() if isinstance(msg, bytes) else str(msg))

        _numba_cache.call(kernel, self.t, np.array(y0, dtype=float), np.empty(len(y0)), args)
        self._solver = ode("cvode", rhs, old_api=False, lmm_type="ADAMS", nonlinsolver="fixedpoint",
                           rtol=o.rtol, atol=o.atol, max_steps=o.max_steps, order=o.cvode_max_order,
                           err_handler=err_handler)
        self._solver.init_step(self.t, np.array(y0, dtype=float))
        self._last = np.array(y0, dtype=float)

    def advance(self, times, samples=np.zeros(0)):
        res = {}
        for t in np.union1d(times, samples):
            r = self._solver.step(float(t))
            check_interrupt()
            if r.flag < 0:
                t_err = r.errors.t if r.errors.t is not None else self.t
                detail = "; ".join(m.strip() for m in self._messages[-2:]) or str(r.message)
                self.fail(float(np.atleast_1d(t_err)[0]), f"flag {r.flag}: {detail}", self.advice(int(r.flag)),
                          self._last)
            res[float(t)] = np.array(r.values.y)
            self.t, self._last = float(t), res[float(t)]
            self.check_finite(self.t, self._last)
        out = np.array([res[float(t)] for t in times])
        s_out = np.array([res[float(t)][:self.n_out] for t in samples]).reshape(len(samples), self.n_out)
        info = self._solver.get_info()
        self.nsteps, self.nrejected, self.nfev = (int(info["NumSteps"]), int(info["NumErrTestFails"]),
                                                  int(info["NumRhsEvals"]))
        return out, s_out

    def advice(self, flag):
        o = self.options
        return _CVODE_ADVICE.get(flag, "loosen rtol/atol or raise max_steps").format(max_steps=o.max_steps, rtol=o.rtol,
                                                                                      atol=o.atol)

    @classmethod
    def work_vectors(cls, n_dyn, n, dense=False):
        # Nordsieck history (order + 1 vectors), ~12 SUNDIALS work vectors, scikits.odes' copies (order 5 assumed:
        # RunOptions' default)
        return (cls.DEFAULTS["cvode_max_order"] + 1 + 12) * n + 3 * n


#: method name -> adapter class (the runner knows nothing of the methods beyond the adapter contract)
METHOD_TABLE = {m.name: m for m in (_Dop853, _Cvode, _Rk4)}
METHODS = tuple(METHOD_TABLE)
DEFAULT_METHOD = "dop853"


# --------------------------------------------------------------------------- memory
# Resident memory of the interpreter, numpy, scipy and the compiled kernels before any array of the run: 143 MB
# after import, up to ~280 MB once the threaded kernels are compiled (bench/README.md).
BASELINE_BYTES = 300 * 2**20
_DOUBLE = 8


def memory_estimate(N: int, method: str = DEFAULT_METHOD, *, n_sub: int = 8, n_state: int | None = None,
                    n_t: int = 0) -> int:
    """Peak bytes of the arrays one run of N oscillators allocates (without :data:`BASELINE_BYTES`).

    The one memory estimate of the package (runs, the command line, the atlas's points).

    Parameters
    ----------
    N : int
        Oscillators.
    method : str
        A key of :data:`METHOD_TABLE`.
    n_sub : int
        Sub-windows of the averaging window.
    n_state : int, optional
        Dynamical states: 2N (full model, default) or 2N + 2 (reduced).
    n_t : int
        Trajectory samples asked for.

    Returns
    -------
    int
        The larger of the averaging window (state plus the 2 (4N + 1) accumulators, the method's work arrays, the
        boundary values of the n_sub sub-windows) and the final statistics over the sub-windows. Full model,
        n_sub = 8: ~1.5 KB per oscillator for 'dop853' and 'rk4', ~2.3 KB for 'cvode' (rough: SUNDIALS' own vectors
        are not traced). Checked against tracemalloc in tests/test_scale.py and the peak RSS in bench/size_bench.py.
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
    work = METHOD_TABLE[method].work_vectors(n_dyn, n, dense=n_t > 0)
    samples = 2 * N * n_t
    # model work arrays (<= 7N), damping N, state at a boundary + the previous one, boundary values
    common = 8 * N + 2 * n + (n_sub + 1) * (block + N) + samples
    loop = work + common
    # statistics: boundary values, their differences, the sub-window averages and numpy temporaries
    final = n + (n_sub + 1) * N + samples + (n_sub + 1) * block + 4 * n_sub * block + 8 * N
    return int(_DOUBLE * max(loop, final))


def check_memory(N: int, method: str = DEFAULT_METHOD, *, n_sub: int = 8, n_state: int | None = None, n_t: int = 0,
                 available: int | None = None) -> int:
    """The :func:`memory_estimate` of a run, refused if it does not fit.

    Parameters
    ----------
    N, method, n_sub, n_state, n_t
        As :func:`memory_estimate`.
    available : int, optional
        Bytes available (default: :func:`hmfreduced._io.available_memory`).

    Returns
    -------
    int
        The estimate; ValueError (one line, with the estimate) if it and :data:`BASELINE_BYTES` exceed the
        available memory.
    """
    need = memory_estimate(N, method, n_sub=n_sub, n_state=n_state, n_t=n_t)
    avail = _io.available_memory() if available is None else int(available)
    if avail is not None and need + BASELINE_BYTES > avail:
        raise ValueError(f"N={N} does not fit in memory: a {method} run needs about {need / 2**30:.2f} GiB of arrays "
                         f"({need / N:.0f} bytes per oscillator) plus ~{BASELINE_BYTES / 2**30:.1f} GiB for the "
                         f"interpreter, but {avail / 2**30:.2f} GiB are available; use a smaller N")
    return need
