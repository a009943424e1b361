"""The results of a run: :class:`Run` (rates, error bars, samples, the end state) and :class:`State` (a point to
continue from), and the state files that carry a State between sessions.

A :class:`Run` reads like scipy's ``OdeResult`` where that makes sense (``t``, ``y`` of shape (n, n_t), ``success``,
``status``, ``message``; a failed run raises :class:`~hmfreduced.solve.methods.SolverError` instead of returning)
and carries what a continuation needs (``t_end``, ``state``, the last step size): ``simulate(p, initial=run)``.

Every Run checks two exact invariants of the dynamics against its own error bars (:attr:`Run.invariants`): the
per-oscillator balance w_n^Omega + w_n^Gamma + w_n^F = 0 of a stationary state (the tapered average of the
derivative of theta_n'^2/2, Eqs. (4)/(5) (mot1)/(motn) and (7) (rate)), within the sum of the three bars, and the
sum rule sum_{n>=2} w_n^Omega = 0 (the coupling within the Omega-set exchanges energy, never creates it), within the
sum of the Omega-set's bars of w_n^Omega. A run whose invariants fail beyond their bars is flagged
(``invariants["ok"]`` False). What the bars cover is the averaging error and the integration floor of
:mod:`hmfreduced.averaging`; a fixed-step discretisation error of ``rk4`` that is common to the three rates is not
seen by either invariant.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write, finite_tree, json_default
from .._version import __version__
from ..averaging import RATES, TERMS
from .methods import METHOD_TABLE

__all__ = ["Run", "State", "save_state", "load_state", "STATE_FORMAT", "INVARIANT_TOLERANCE"]

TWO_PI = 2.0 * math.pi
# An invariant fails when it exceeds this many times its error bar. The bars are meant to bound the error, not to be
# one standard deviation of it: 1 is the honest threshold (measured: the invariants use < 0.4 of their bars in the
# runs of tests/test_invariants.py, dop853 up to rtol = 1e-2 and rk4 up to dt = 1.5).
INVARIANT_TOLERANCE = 1.0
STATE_FORMAT = "hmfreduced-state-1"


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
    def y(self) -> np.ndarray:
        """The trajectory samples as scipy's ``solve_ivp`` returns them: shape (2N, n_t), rows theta_1..theta_N,
        theta_1'..theta_N', columns the times ``t``."""
        return np.concatenate([self.theta, self.dtheta], axis=1).T

    #: a Run exists only for a run that reached its end (a failure raises SolverError): as solve_ivp's fields
    success = True
    status = 0
    message = "The solver successfully reached the end of the run."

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

    @property
    def invariants(self) -> dict:
        """The exact invariants against their error bars (module docstring).

        Returns
        -------
        dict
            'balance_excess': max over n of |w_n^Omega + w_n^Gamma + w_n^F| / (the sum of the three bars);
            'sum_rule': sum_{n>=2} w_n^Omega, 'sum_rule_err': the sum of its bars, 'sum_rule_excess': their ratio;
            'ok': both excesses <= :data:`INVARIANT_TOLERANCE` (a value beyond a zero bar is an infinite excess).
        """
        total = float(np.sum(self.w_Omega[1:]))
        total_err = float(np.sum(self.w_Omega_err[1:]))
        balance = float(np.max(_excess(np.abs(self.balance), self.balance_err)))
        rule = float(_excess(np.abs(total), total_err))
        ok = bool(balance <= INVARIANT_TOLERANCE and rule <= INVARIANT_TOLERANCE)
        return {"balance_excess": balance, "sum_rule": total, "sum_rule_err": total_err, "sum_rule_excess": rule,
                "ok": ok}

    def end_state(self) -> State:
        """The :class:`State` at ``t_end`` (what :func:`save_state` writes).

        Returns
        -------
        State
        """
        return State(self.t_end, self.model, self.state.copy(), self.theta_final.copy(), self.dtheta_final.copy(),
                     self.params.to_dict(), self.settings.get("method", ""), float(self.stats.get("h_last", 0.0)))

    def to_dict(self) -> dict:
        """JSON-safe dictionary (lists of N floats for per-oscillator quantities; NaN -> None).

        Returns
        -------
        dict
            Model, parameters, settings, times, the rates and their bars, frequencies, balance, :attr:`invariants`
            and the solver statistics.
        """
        d = {
            "model": self.model,
            "params": self.params.to_dict(),
            "settings": self.settings,
            "t_start": self.t_start, "t_end": self.t_end,
            "w_Omega": self.w_Omega, "w_Gamma": self.w_Gamma, "w_F": self.w_F,
            "w_Omega_err": self.w_Omega_err, "w_Gamma_err": self.w_Gamma_err, "w_F_err": self.w_F_err,
            "frequency": self.frequency, "frequency_err": self.frequency_err,
            "balance": self.balance,
            "invariants": self.invariants,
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
        for name in TERMS:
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
        """A short readable summary: oscillator 1, Omega-set statistics, balance, invariants, solver cost.

        Returns
        -------
        str
        """
        p, st = self.params, self.settings
        w = (self.w_Omega, self.w_Gamma, self.w_F)
        e = (self.w_Omega_err, self.w_Gamma_err, self.w_F_err)
        solver = METHOD_TABLE[st["method"]].describe(st)
        lines = [
            f"{self.model} model, {p!r}",
            f"tau: {self.t_start:.6g} -> {self.t_end:.6g} (transient {st['transient']:.6g}, window "
            f"{st['window']:.6g} in {st['n_sub']} sub-windows); {solver}",
            f"oscillator 1: frequency {self.frequency[0]:.8g} +- {self.frequency_err[0]:.1e}",
        ]
        for name, v, err in zip((f"w_1^{r[2:]}" for r in RATES), w, e):
            lines.append(f"  {name:10s} = {v[0]: .8e} +- {err[0]:.1e}")
        lines.append(f"Omega-set (n=2..{p.N}): frequency mean {self.frequency[1:].mean():.8g}, "
                     f"range [{self.frequency[1:].min():.6g}, {self.frequency[1:].max():.6g}]")
        for name, v in zip((f"w_n^{r[2:]}" for r in RATES), w):
            lines.append(f"  {name:10s}: mean {v[1:].mean(): .6e}, min {v[1:].min(): .6e}, max {v[1:].max(): .6e}")
        inv = self.invariants
        lines.append(f"balance |w^Omega + w^Gamma + w^F|: max {np.max(np.abs(self.balance)):.2e} "
                     f"(stationary state: 0 within errors)")
        lines.append(f"invariants / their error bars: balance {inv['balance_excess']:.2g}, sum rule "
                     f"sum_n>=2 w_n^Omega {inv['sum_rule_excess']:.2g} ("
                     + ("hold)" if inv["ok"] else "FAIL beyond the error bars: the rates are not to be trusted)"))
        s = self.stats
        lines.append(f"solver: {s['nsteps']} steps, {s['nfev']} rhs evaluations, {s['wall_time']:.2f} s")
        return "\n".join(lines)


def _excess(value, bar):
    """value / bar, 0 where both are 0 and inf where only the bar is (elementwise)."""
    value, bar = np.asarray(value, float), np.asarray(bar, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(bar > 0, value / np.where(bar > 0, bar, 1.0), np.where(value > 0, np.inf, 0.0))
    return np.where(np.isnan(value) | np.isnan(bar), np.inf, out)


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


