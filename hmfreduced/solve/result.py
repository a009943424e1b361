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
import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write, finite_tree, json_default
from .._version import __version__
from ..averaging import RATES, TERMS
from ..regimes import classify
from .methods import METHOD_TABLE

__all__ = ["Run", "State", "save_state", "load_state", "STATE_FORMAT", "PHASES_CONVENTION", "TAU_ATTRS",
           "labelled_coords", "labelled_attrs", "INVARIANT_TOLERANCE"]

TWO_PI = 2.0 * math.pi
# An invariant fails when it exceeds this many times its error bar. The bars are meant to bound the error, not to be
# one standard deviation of it: 1 is the honest threshold (measured: the invariants use < 0.4 of their bars in the
# runs of tests/test_invariants.py, dop853 up to rtol = 1e-2 and rk4 up to dt = 1.5).
INVARIANT_TOLERANCE = 1.0
STATE_FORMAT = "hmfreduced-state-1"
#: the phases' convention of every labelled output (the attribute 'phases')
PHASES_CONVENTION = ("unwrapped: theta_n, Theta and eps_n are continuous in tau, never reduced modulo 2 pi "
                     "(numpy.mod(theta, 2 * numpy.pi) reduces them)")
#: CF attributes of the time coordinate of every labelled output: tau = omega t is non-dimensional (UDUNITS "1")
TAU_ATTRS = {"long_name": "non-dimensional time tau = omega t", "units": "1"}
_TERM_NAMES = {"w_Omega": "stationary w_n^Omega: power from the Omega-set on oscillator n (Eq. (7) (rate))",
               "w_Gamma": "stationary w_n^Gamma: friction power on oscillator n (Eq. (7) (rate))",
               "w_F": "stationary w_n^F: power of the force (n = 1) or of oscillator 1 (n >= 2) on oscillator n "
                      "(Eq. (7) (rate))",
               "frequency": "mean frequency <theta_n'> over the averaging window"}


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

    def _headline(self) -> str:
        N = int(self.theta_final.shape[0])
        p = self.params
        made = (f"; made with Kbar={p['Kbar']:.4g}, F={p['F']:.4g}" if {"Kbar", "F"} <= set(p) else "")
        step = f", {self.method} step {self.h_last:.3g}" if self.method else ""
        return (f"{self.model} model at tau={self.t_end:.6g}, N={N}, {self.state.shape[0]} state values"
                f"{made}{step}; oscillator 1 speed {self.dtheta_final[0]:.6g}, "
                f"Omega-set mean speed {np.mean(self.dtheta_final[1:]):.6g}")

    def __repr__(self) -> str:
        return f"<State {self._headline()}>"

    def _repr_html_(self) -> str:
        return f"<p><b>State</b>: {html.escape(self._headline())}</p>"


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
    stability : Stability or None
        The state's Lyapunov exponents with error bars and a verdict, when asked for
        (:func:`hmfreduced.studies.stability.simulate`); None otherwise (the rest of the Run is then as without it).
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
    stability: object = None

    @property
    def y(self) -> np.ndarray:
        """The trajectory samples as scipy's ``solve_ivp`` returns them: shape (2N, n_t), rows theta_1..theta_N,
        theta_1'..theta_N', columns the times ``t``.

        Returns
        -------
        ndarray, shape (2N, n_t)
            ``theta`` and ``dtheta`` side by side, transposed.
        """
        return np.concatenate([self.theta, self.dtheta], axis=1).T

    #: a Run exists only for a run that reached its end (a failure raises SolverError): as solve_ivp's fields
    success = True
    status = 0
    message = "The solver successfully reached the end of the run."

    @property
    def y_final(self) -> np.ndarray:
        """The model's state at ``t_end`` (alias of ``state``; pass the Run itself to continue).

        Returns
        -------
        ndarray, shape (n_state,)
            ``state``.
        """
        return self.state

    @property
    def balance(self) -> np.ndarray:
        """w_Omega + w_Gamma + w_F per oscillator: zero in a stationary state (never imposed).

        Returns
        -------
        ndarray, shape (N,)
            The sum of the three rates of Eq. (7) (rate).
        """
        return self.w_Omega + self.w_Gamma + self.w_F

    @property
    def balance_err(self) -> np.ndarray:
        """Error estimate of :attr:`balance`: the sum of the three rates' error bars.

        Returns
        -------
        ndarray, shape (N,)
            w_Omega_err + w_Gamma_err + w_F_err.
        """
        return self.w_Omega_err + self.w_Gamma_err + self.w_F_err

    @property
    def invariants(self) -> dict:
        """The exact invariants against their error bars (module docstring).

        Returns
        -------
        dict
            'balance_excess': max over n of ``|w_n^Omega + w_n^Gamma + w_n^F|`` / (the sum of the three bars);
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
        if self.stability is not None:
            d["stability"] = self.stability.to_dict()
        return finite_tree(d)

    def to_xarray(self):
        """The trajectory samples and the stationary rates as an ``xarray.Dataset``, labelled after the CF conventions.

        Returns
        -------
        xarray.Dataset
            On the coordinates ``tau`` (the sample times, tau = omega t, units "1") and ``oscillator`` (1..N):
            theta, dtheta (tau, oscillator); R, Theta (tau) of Eq. (3) (Z) over the Omega-set; for a reduced model
            also eps (tau, oscillator), eps_n = theta_n - Theta for the Omega-set (NaN for oscillator 1); the rates
            of Eq. (7) (rate) w_Omega, w_Gamma, w_F and the frequency per oscillator, each linked to its error by
            ``ancillary_variables``. Phases are unwrapped (continuous in tau, never reduced modulo 2 pi; attribute
            ``phases``). Every variable has ``long_name`` and ``units`` (radians "rad" for phases, "1" otherwise:
            the model is non-dimensional); parameters, settings and the package version are attributes.
            Written compressed by :func:`hmfreduced._io.write_netcdf` (``simulate --trajectory``).
        """
        import xarray as xr

        tau = xr.DataArray(self.t, dims="tau", attrs=TAU_ATTRS)
        Z = np.exp(1j * self.theta[:, 1:]).mean(axis=1) if self.t.size else np.zeros(0, complex)
        Theta = np.unwrap(np.angle(Z)) if self.t.size else np.zeros(0)
        if self.t.size:
            Theta = Theta + TWO_PI * np.round((self.theta[:, 1:].mean(axis=1) - Theta).mean() / TWO_PI)
        data = {
            "theta": (("tau", "oscillator"), self.theta, {"long_name": "phase theta_n, unwrapped", "units": "rad"}),
            "dtheta": (("tau", "oscillator"), self.dtheta, {"long_name": "angular velocity theta_n' = d theta_n / d tau",
                                                            "units": "1"}),
            "R": (("tau",), np.abs(Z), {"long_name": "order parameter R of the Omega-set (Eq. (3) (Z))", "units": "1"}),
            "Theta": (("tau",), Theta, {"long_name": "mean phase Theta of the Omega-set (Eq. (3) (Z)), unwrapped",
                                        "units": "rad"}),
        }
        if self.model.startswith("reduced"):
            eps = np.full(self.theta.shape, np.nan)
            if self.t.size:
                eps[:, 1:] = self.theta[:, 1:] - self.theta[:, 1:].mean(axis=1, keepdims=True)
            data["eps"] = (("tau", "oscillator"), eps, {"long_name": "deviation eps_n = theta_n - Theta (Eq. (15) (mea))",
                                                        "units": "rad"})
        for name in TERMS:
            data[name] = (("oscillator",), getattr(self, name), {"long_name": _TERM_NAMES[name], "units": "1",
                                                                 "ancillary_variables": f"{name}_err"})
            data[name + "_err"] = (("oscillator",), getattr(self, name + "_err"),
                                   {"long_name": f"averaging error of {name} (taper leakage, sub-window scatter, drift; "
                                    "integration error excluded)", "units": "1"})
        ds = xr.Dataset(data, coords={"tau": tau, **labelled_coords(self.params)})
        ds.attrs.update(labelled_attrs(self.params, self.model,
                                       "hmfreduced trajectory (Sosa & Zanette, PRE 102, 2020, Eqs. (4)/(5) mot1/motn)"))
        ds.attrs.update({"settings": json.dumps(self.settings, default=json_default), "t_start": self.t_start,
                         "t_end": self.t_end})
        return ds

    def __repr__(self) -> str:
        return f"<Run {self._headline()}>"

    def _headline(self) -> str:
        p = self.params
        return (f"{self.model} model, N={p.N}, Kbar={p.Kbar:.4g}, F={p.F:.4g}, <gamma>={p.gamma_mean:.4g}, "
                f"regime {classify(self).regime}; tau {self.t_start:.6g} -> {self.t_end:.6g}; "
                f"{self.t.size} samples")

    def _rate_lines(self) -> list:
        """(name, value, error) of the rates shown by the reprs: oscillator 1's and the Omega-set's means."""
        out = [("frequency_1", self.frequency[0], self.frequency_err[0])]
        for r in RATES:
            out.append((f"w_1^{r[2:]}", getattr(self, r)[0], getattr(self, r + "_err")[0]))
        for r in RATES:
            out.append((f"mean w_n^{r[2:]}", float(np.mean(getattr(self, r)[1:])),
                        float(np.sqrt(np.mean(getattr(self, r + "_err")[1:] ** 2)))))
        return out

    def _repr_pretty_(self, p, cycle) -> None:
        p.text(repr(self) if cycle else self.summary())

    def _repr_html_(self) -> str:
        rows = "".join(f"<tr><td>{html.escape(n)}</td><td>{v:.8g}</td><td>± {e:.1e}</td></tr>"
                       for n, v, e in self._rate_lines())
        return (f"<p><b>Run</b>: {html.escape(self._headline())}</p><table><tr><th>rate</th><th>value</th>"
                f"<th>averaging error</th></tr>{rows}</table><p>{html.escape(_solver_line(self))}</p>")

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
        lines.append(_solver_line(self))
        if self.stability is not None:
            lines.append(self.stability.summary())
        return "\n".join(lines)


def labelled_coords(params) -> dict:
    """The ``oscillator`` coordinate (1..N) and the damping ``gamma`` on it, with their CF labels.

    Parameters
    ----------
    params : Params

    Returns
    -------
    dict
        {name: (dimension, values, attributes)}, for ``xarray.Dataset(coords=...)``.
    """
    return {"oscillator": ("oscillator", np.arange(1, params.N + 1),
                           {"long_name": "oscillator n (1: the forced one; 2..N: the Omega-set)", "units": "1"}),
            "gamma": ("oscillator", np.asarray(params.gamma), {"long_name": "damping gamma_n", "units": "1"})}


def labelled_attrs(params, model: str, title: str) -> dict:
    """The attributes of a labelled run: title, conventions, reference, model, parameters, phase convention, version.

    Parameters
    ----------
    params : Params
    model : str
    title : str

    Returns
    -------
    dict
    """
    p = params
    return {"title": title, "Conventions": "CF-1.10",
            "references": "R. I. Sosa and D. H. Zanette, Phys. Rev. E 102 (2020)", "model": model, "N": p.N, "K": p.K,
            "Kbar": p.Kbar, "k": p.k, "F": p.F, "gamma_1": p.gamma1, "gamma_mean": p.gamma_mean,
            "sigma_gamma": p.sigma_gamma, "phases": PHASES_CONVENTION, "hmfreduced_version": __version__}


def _solver_line(run: Run) -> str:
    s = run.stats
    return f"solver: {s['nsteps']} steps, {s['nfev']} rhs evaluations, {s['wall_time']:.2f} s"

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

    Parameters
    ----------
    source : Run or State
        The run whose end state (:meth:`Run.end_state`) is saved, or the state itself.
    path : str or path-like
        The file to write.

    Raises
    ------
    ValueError
        If ``source`` is neither a Run nor a State.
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
    """Read a state written by :func:`save_state`; ValueError (one line) if it is not one or is corrupt.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    State
        The saved end state (its params as a dict, empty if they cannot be parsed).

    Raises
    ------
    ValueError
        If the file does not exist, is not a state file, is truncated, fails its checksum or holds non-finite
        values.
    """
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


