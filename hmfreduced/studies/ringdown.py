"""Ring-down: the force switched off, the energy left to dissipate -- full, reduced and closed forms.

The paper's conclusion names the follow-up: the ensemble's dynamics once the excitation is turned off.
A ring-down run continues a stationary :class:`~hmfreduced.integrate.Run` (same parameters, the force's
phase continuous) with the force amplitude F(tau) of :func:`hmfreduced.kernels.force_amplitude`: F
until tau_off, then 0 (abruptly, or over a C-infinity ramp).

**Energy.** The full model, Eqs. (mot1)/(motn), derives from

    E = sum_n theta_n'^2/2 + k sum_{i<j} (1 - cos(theta_i - theta_j))
      = sum_n theta_n'^2/2 + Kbar (1 - R cos(theta_1 - Theta)) + (N - 1) Kbar (1 - R^2)/2,

with R exp(i Theta) of Eq. (Z): the pair energy of oscillator 1 with the Omega-set plus the
Omega-set's internal energy, O(N) (derivations/ringdown.py, step "energy"). Then exactly
dE/dtau = sum_n P_n^Gamma + P_1^F with P_n^Gamma = -gamma_n theta_n'^2, P_1^F = F(tau) sin(tau -
theta_1) theta_1'. The reduced model (m1a)/(mna)/(mea) conserves, without friction and force,

    E_red = theta_1'^2/2 + (N-1) Theta'^2/2 + Kbar (1 - cos(theta_1 - Theta)) + sum_n (eps_n'^2 + Kbar eps_n^2)/2,

and its per-oscillator terms (n >= 2: Theta'^2/2 + eps_n'^2/2 is oscillator n's kinetic energy) are
P_n^Omega = -Kbar eps_n eps_n', P_n^F = k sin(theta_1 - Theta) Theta' and
P_n^Gamma = -<gamma> Theta'^2 - gamma_n eps_n'^2 - (gamma_n - <gamma>) Theta' eps_n'; they sum to
dE_red/dtau exactly. (The full model's -gamma_n theta_n'^2 on the reconstructed phases differs by
Theta' sum_n (gamma_n - <gamma>) eps_n', the correlation the decorrelation hypothesis drops.)

**Ledger.** The cumulative work W_n^X(tau) = int_{t0}^{tau} P_n^X of each named term on each oscillator
is integrated as 3N extra states beside the dynamics (no dense storage is needed; samples are kept
only where asked). E(tau) - E(t0) = sum_n W_n^Gamma + W_1^F closes to solver tolerance
(tests/test_ringdown.py), in the stationary state and during ring-down.

**Time-resolved rates** (:func:`tapered_rates`): the C-infinity bump of :mod:`hmfreduced.averaging`
over a sliding window of length L, applied to the cumulative works by parts,
<P>_g(c) = -int g'(s - c) W(s) ds / int g. L defaults to four periods of the slowest local
oscillation (the forcing period 2 pi, the relative mode 2 pi/sqrt(K - gamma_phi^2/4) and the
deviations 2 pi/sqrt(Kbar - gamma_n^2/4), whichever is longest): the bump leaks 2.7e-3 of an
oscillation with four periods in the window (2.8e-2 with three, 0.68 with one).

**Amplitude and frequency** of the relative phase phi = theta_1 - <theta> (:func:`libration`): turning
points (scipy.signal.find_peaks on phi and -phi, refined by a parabola through the three samples),
amplitude a = half the distance between consecutive extrema, frequency pi / (their time difference).
This is the definition the backbone omega(a) of the pendulum uses (a turning-point amplitude, a
period), so the comparison needs no model of the waveform; the analytic signal (Hilbert transform)
would report the fundamental's amplitude, which differs from the turning point by the pendulum's
harmonics (O(a^2)). For the deviations eps_n, linear and narrow-band, :func:`analytic_envelope` uses
scipy.signal.hilbert (amplitude and frequency at every sample).

The closed forms are those of derivations/ringdown.py (hmfreduced/_generated/ringdown.py);
:func:`closed_forms` evaluates them for a switch-off state and :func:`ringdown` compares the three.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from dataclasses import replace as _replace

import numpy as np

from .._generated import ringdown as g
from ..averaging import BUMP_NORM
from ..cases import regime_case
from ..model import ledger
from ..model.contract import Phase, Schedule
from ..model.ledger import energy, reduced_energy
from ..model.reduced import to_reduced_state
from ..params import Params
from ..regimes import CLOSED_FORM_REGIMES as REGIMES
from ..regimes import classify
from ..solve.integrate import Segment, run_segments
from ..solve.options import RunOptions
from ..solve.result import PHASES_CONVENTION, TAU_ATTRS, Run, State, labelled_attrs, labelled_coords
from ..solve.simulate import simulate, simulate_reduced
from .compare import Comparison, Row, rel

TWO_PI = 2.0 * math.pi
# Sliding-window length in periods of the slowest local oscillation (see the module docstring).
RATE_WINDOW_PERIODS = 4
# Samples per period of the fastest oscillation (the relative mode at sqrt(K), the deviations at
# sqrt(Kbar), the force at 1): enough for the turning-point parabola (error ~ (2 pi/n)^4/... < 1e-6 at 64).
SAMPLES_PER_PERIOD = 64
# Default ring-down length: the slowest linear two-body mode decays by exp(-RINGDOWN_DECAYS) in amplitude.
RINGDOWN_DECAYS = 10.0
# Largest amplitude at which the elliptic closed forms are evaluated: at a = pi, m = 1 makes them
# 0 * inf; at pi (1 - 1e-7) the libration action is within 1e-12 of its limit 16 sqrt(K).
_A_TOP = math.pi * (1 - 1e-7)
# Backbone comparisons use librations of amplitude below this: nearer the separatrix the half-period
# measurement averages omega over a steep omega(a) (3e-3 bias at a = 2.8 for gamma/sqrt(K) = 0.01).
BACKBONE_A_MAX = 2.5


# ------------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class RingDown:
    """A run through the switch-off with the energy ledger. Arrays of shape (n_t, N): oscillator index last.

    Attributes
    ----------
    model : {'full', 'reduced'}
    params : Params
    tau_off, ramp : float
        The force is F until tau_off and 0 from tau_off + ramp on.
    t0, t_end : float
        Start (the stationary run's end) and end of the ring-down run.
    t : ndarray, shape (n_t,)
        Sample times, t[0] = t0.
    theta, dtheta : ndarray, shape (n_t, N)
        Phases and velocities (the reduced model's reconstructed theta_n = Theta + eps_n - <eps>).
    E, E1, E_Omega, V : ndarray, shape (n_t,)
        The model's energy (full: E of the module docstring; reduced: E_red), the kinetic energies of
        oscillator 1 and of the Omega-set, and the potential energy.
    W : dict of str -> ndarray, shape (n_t, N)
        Cumulative work since t0 of the named terms 'Omega', 'Gamma', 'F' on each oscillator.
    phi, phidot : ndarray, shape (n_t,)
        Relative phase theta_1 - Theta (Theta = <theta>, the Omega-set's mean phase) and its rate.
    Xdot : ndarray, shape (n_t,)
        Velocity of the centre of mass, (theta_1' + (N-1) Theta')/N.
    eps : ndarray, shape (n_t, N-1)
        Deviations theta_n - Theta of the Omega-set.
    stats : dict
        Solver work (nsteps, nrejected, nfev per segment, summed) and the method.
    """

    model: str
    params: Params
    tau_off: float
    ramp: float
    t0: float
    t_end: float
    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    E: np.ndarray
    E1: np.ndarray
    E_Omega: np.ndarray
    V: np.ndarray
    W: dict
    phi: np.ndarray
    phidot: np.ndarray
    Xdot: np.ndarray
    eps: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def ledger_residual(self) -> np.ndarray:
        """E(tau) - E(t0) - (sum_n W_n^Gamma + W_1^F): zero up to the integration error.

        Returns
        -------
        ndarray, shape (n_t,)
        """
        return self.E - self.E[0] - (self.W["Gamma"].sum(axis=1) + self.W["F"][:, 0])

    @property
    def dissipated(self) -> dict:
        """Energy dissipated by friction since t0: 'osc1', 'Omega' (summed over n >= 2), shape (n_t,).

        Returns
        -------
        dict of str -> ndarray, shape (n_t,)
            -W_1^Gamma and -sum_{n>=2} W_n^Gamma.
        """
        return {"osc1": -self.W["Gamma"][:, 0], "Omega": -self.W["Gamma"][:, 1:].sum(axis=1)}

    def at_switch(self) -> int:
        """Index of the first sample at or after tau_off.

        Returns
        -------
        int
        """
        return int(np.searchsorted(self.t, self.tau_off))

    def _headline(self) -> str:
        p = self.params
        off = f"force off at tau={self.tau_off:.6g}" + (f" over {self.ramp:g}" if self.ramp else "") \
            if math.isfinite(self.tau_off) else "force never off"
        return (f"{self.model} model, N={p.N}, Kbar={p.Kbar:.4g}, F={p.F:.4g}, <gamma>={p.gamma_mean:.4g}: {off}; "
                f"tau {self.t0:.6g} -> {self.t_end:.6g}, {self.t.size} samples; E {self.E[0]:.4g} -> {self.E[-1]:.3g}; "
                f"ledger residual {np.max(np.abs(self.ledger_residual)):.1e}")

    def __repr__(self) -> str:
        return f"<RingDown {self._headline()}>"

    def _repr_html_(self) -> str:
        import html

        d = self.dissipated
        total = d["osc1"][-1] + d["Omega"][-1]
        share = f"{d['osc1'][-1] / total:.3g}" if total > 0 else "—"
        return (f"<p><b>RingDown</b>: {html.escape(self._headline())}</p><table>"
                f"<tr><td>dissipated in oscillator 1</td><td>{d['osc1'][-1]:.6g}</td></tr>"
                f"<tr><td>dissipated in the Omega-set</td><td>{d['Omega'][-1]:.6g}</td></tr>"
                f"<tr><td>share of oscillator 1</td><td>{share}</td></tr></table>")

    def to_xarray(self):
        """The ring-down run as an ``xarray.Dataset``, labelled after the CF conventions.

        Returns
        -------
        xarray.Dataset
            On ``tau`` (tau = omega t, units "1") and ``oscillator`` (1..N): theta, dtheta, the cumulative works
            W_Omega, W_Gamma, W_F per oscillator, the deviations eps (NaN for oscillator 1); E, E1, E_Omega, V, phi,
            phidot, Xdot and the ledger residual E - E(t0) - (sum_n W_n^Gamma + W_1^F), linked to E by
            ``ancillary_variables``. Phases unwrapped; parameters, tau_off, ramp and the solver's work as attributes.
        """
        import xarray as xr

        eps = np.full(self.theta.shape, np.nan)
        eps[:, 1:] = self.eps
        energy = ("energy E = sum_n theta_n'^2/2 + Kbar (1 - R cos(theta_1 - Theta)) + (N-1) Kbar (1 - R^2)/2 of the "
                  "full model" if self.model == "full" else "energy E_red of the reduced model (m1a)/(mna)/(mea)")
        to = ("tau", "oscillator")
        data = {"theta": (to, self.theta, {"long_name": "phase theta_n, unwrapped", "units": "rad"}),
                "dtheta": (to, self.dtheta, {"long_name": "angular velocity theta_n' = d theta_n / d tau", "units": "1"}),
                "eps": (to, eps, {"long_name": "deviation eps_n = theta_n - Theta of the Omega-set", "units": "rad"}),
                "E": (("tau",), self.E, {"long_name": energy, "units": "1", "ancillary_variables": "ledger_residual"}),
                "E1": (("tau",), self.E1, {"long_name": "kinetic energy of oscillator 1", "units": "1"}),
                "E_Omega": (("tau",), self.E_Omega, {"long_name": "kinetic energy of the Omega-set", "units": "1"}),
                "V": (("tau",), self.V, {"long_name": "potential energy", "units": "1"}),
                "phi": (("tau",), self.phi, {"long_name": "relative phase phi = theta_1 - Theta, unwrapped",
                                            "units": "rad"}),
                "phidot": (("tau",), self.phidot, {"long_name": "relative velocity phi'", "units": "1"}),
                "Xdot": (("tau",), self.Xdot, {"long_name": "centre-of-mass velocity (theta_1' + (N-1) Theta')/N",
                                              "units": "1"}),
                "ledger_residual": (("tau",), self.ledger_residual,
                                    {"long_name": "E - E(t0) - (sum_n W_n^Gamma + W_1^F): zero up to the integration "
                                     "error", "units": "1"})}
        for kind, what in (("Omega", "the coupling (Omega-set)"), ("Gamma", "friction"),
                           ("F", "the force (n = 1) or oscillator 1 (n >= 2)")):
            data[f"W_{kind}"] = (to, self.W[kind], {"long_name": f"cumulative work of {what} on oscillator n since t0",
                                                    "units": "1"})
        ds = xr.Dataset(data, coords={"tau": ("tau", self.t, TAU_ATTRS), **labelled_coords(self.params)})
        ds.attrs.update(labelled_attrs(self.params, self.model,
                                       f"hmfreduced ring-down ({self.model} model): the force switched off"))
        ds.attrs.update({"tau_off": self.tau_off, "ramp": self.ramp, "t0": self.t0, "t_end": self.t_end,
                         "stats": json.dumps(self.stats)})
        return ds


def _check_rd(params, model: str, start) -> None:
    if not isinstance(params, Params):
        raise ValueError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    if model not in ("full", "reduced"):
        raise ValueError(f"model must be 'full' or 'reduced', got {model!r}")
    if not isinstance(start, (Run, State)):
        raise ValueError(f"start must be a Run or State to continue, got {type(start).__name__}")
    if start.theta_final.shape != (params.N,):
        raise ValueError(f"cannot continue a state of N={start.theta_final.shape[0]} with N={params.N}")


def _span(params: Params, t0: float, tau_off, ramp: float, duration, dt_sample) -> tuple:
    """(tau_off, ramp, t_end, dt_sample) checked, the defaults filled in (see :func:`ringdown_run`)."""
    tau_off = t0 if tau_off is None else tau_off
    sched = Schedule(params, tau_off, ramp)            # checks tau_off (a number or inf) and ramp (>= 0)
    tau_off, ramp = sched.t_a, sched.T
    if duration is None:
        off_end = (tau_off + ramp - t0) if math.isfinite(tau_off) else 0.0
        duration = max(off_end, 0.0) + RINGDOWN_DECAYS / _slowest_rate(params)
    duration = float(duration)
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be finite and > 0, got {duration!r}")
    t_end = t0 + duration
    if math.isfinite(tau_off):
        if not t0 <= tau_off <= t_end:
            raise ValueError(f"tau_off={tau_off:g} lies outside the run [{t0:g}, {t_end:g}]")
        if tau_off + ramp > t_end:
            raise ValueError(f"the ramp ({ramp:g}) ends at tau={tau_off + ramp:g}, after the run's end {t_end:g}")
    if dt_sample is None:
        dt_sample = TWO_PI / max(1.0, math.sqrt(float(params.Kbar + params.k))) / SAMPLES_PER_PERIOD
    dt_sample = float(dt_sample)
    if not math.isfinite(dt_sample) or dt_sample <= 0:
        raise ValueError(f"dt_sample must be finite and > 0, got {dt_sample!r}")
    return tau_off, ramp, t_end, dt_sample


def _start_state(start, model: str, N: int) -> np.ndarray:
    """The model's dynamical state at the start (a full-model start mapped to the reduced state if needed)."""
    full_y = np.concatenate([start.theta_final, start.dtheta_final])
    if model == "full":
        return np.array(start.state, dtype=float) if np.shape(start.state) == (2 * N,) else full_y
    red_like = start.model.startswith("reduced") and np.shape(start.state) == (2 * N + 2,)
    return np.array(start.state, dtype=float) if red_like else to_reduced_state(full_y, N)


def ringdown_run(params: Params, start, *, model: str = "full", tau_off: float | None = None, ramp: float = 0.0,
                 duration: float | None = None, options: RunOptions | None = None, dt_sample: float | None = None,
                 **overrides) -> RingDown:
    """Continue ``start`` (a stationary Run or State of ``params``) through the switch-off of the force.

    Parameters
    ----------
    params : Params
    start : Run or State
        Where to start: at ``start.t_end`` from its state (a full-model start is mapped to the reduced state by
        :func:`hmfreduced.model.reduced.to_reduced_state` when ``model='reduced'``).
    model : {'full', 'reduced'}
        The full model Eqs. (4)/(5) (mot1)/(motn) or the reduced two-body model Eqs. (13)-(15) (m1a)/(mna)/(mea).
    tau_off : float, optional
        Switch-off time, in [t0, t0 + duration]; default t0 (switch off at once). inf: never (the stationary
        ledger).
    ramp : float
        0: abrupt; > 0: the force falls smoothly over [tau_off, tau_off + ramp], which must end within the run.
    duration : float, optional
        Length of the run after t0; default: RINGDOWN_DECAYS over the slowest linear two-body decay rate, after
        tau_off + ramp.
    options : RunOptions, optional
        Method ('dop853', 'cvode', 'rk4'), its options, ``progress`` and ``checkpoint`` are used (the run goes
        through the one segment runner: Ctrl-C and checkpoints as for every run); ``overrides`` replace fields.
    dt_sample : float, optional
        Spacing of the samples; default SAMPLES_PER_PERIOD per period of the fastest oscillation.

    Returns
    -------
    RingDown
    """
    _check_rd(params, model, start)
    opts = RunOptions.build(options, **overrides)
    N = params.N
    t0 = float(start.t_end)
    tau_off, ramp, t_end, dt_sample = _span(params, t0, tau_off, ramp, duration, dt_sample)
    m = ledger.model(params.replace(F=0.0), model, schedule=Schedule(params, tau_off, ramp))
    plan = _ringdown_plan(t0, tau_off, ramp, t_end)
    n_samples = int(math.floor((t_end - t0) / dt_sample + 1e-9))
    t_s = np.union1d(t0 + dt_sample * np.arange(1, n_samples + 1), np.array([s.t_end for s in plan]))
    y0 = np.concatenate([_start_state(start, model, N), np.zeros(3 * N)])
    pr = run_segments(m, plan, t0, y0, opts, t_eval=t_s, n_out=y0.shape[0])
    Y = np.concatenate([y0[None, :], pr.samples[:pr.n_samples]])
    stats = {k: int(pr.stats[k]) for k in ("nsteps", "nrejected", "nfev")} | {"method": opts.method,
                                                                             "segments": len(plan)}
    return _ringdown_result(m, model, params, tau_off, ramp, t0, t_end, np.concatenate([[t0], pr.times]), Y, stats)


def _ringdown_plan(t0: float, tau_off: float, ramp: float, t_end: float) -> list:
    """Segments with the force on up to tau_off, on the ramp, then off: each right-hand side smooth on its segment,
    so the adaptive methods never step across the switch (an abrupt switch: the segment before it holds the force
    up to and at tau_off, the next starts without it)."""
    if not math.isfinite(tau_off):
        return [Segment(t_end, Phase(hold="start"), label="force on")]
    plan = [Segment(tau_off, Phase(hold="start"), label="force on")] if tau_off > t0 else []
    if ramp > 0:
        plan.append(Segment(tau_off + ramp, Phase(), label="ramp"))
    if tau_off + ramp < t_end:
        plan.append(Segment(t_end, Phase(hold="end"), label="force off"))
    return plan


def _ringdown_result(m, model, params, tau_off, ramp, t0, t_end, t, Y, stats) -> RingDown:
    N = params.N
    n_dyn = m.n_state
    theta = np.asarray(m.phases(Y[:, :n_dyn]))
    dtheta = np.asarray(m.velocities(Y[:, :n_dyn]))
    en = energy(theta, dtheta, float(params.Kbar)) if model == "full" else reduced_energy(Y[:, :n_dyn], N,
                                                                                         float(params.Kbar))
    acc = Y[:, n_dyn:]
    W = {kind: acc[:, j * N:(j + 1) * N] for j, kind in enumerate(ledger.LEDGER_KINDS)}
    if model == "full":
        Th, V = theta[:, 1:].mean(axis=1), dtheta[:, 1:].mean(axis=1)
        eps = theta[:, 1:] - Th[:, None]
    else:
        Th, V = Y[:, 1], Y[:, N + 2]
        eps = Y[:, 2:N + 1]
    return RingDown(model=model, params=params, tau_off=tau_off, ramp=ramp, t0=t0, t_end=t_end, t=t, theta=theta,
                    dtheta=dtheta, E=en["E"], E1=en["E1"], E_Omega=en["E_Omega"], V=en["V"], W=W,
                    phi=theta[:, 0] - Th, phidot=dtheta[:, 0] - V, Xdot=(dtheta[:, 0] + (N - 1) * V) / N, eps=eps,
                    stats=stats)


def _two_body(params: Params) -> tuple:
    p = params
    return int(p.N), float(p.Kbar), float(p.k), float(p.gamma[0]), float(p.gamma_mean)


def _slowest_rate(params: Params) -> float:
    """Smallest decay rate among the linear two-body modes (the characteristic cubic's roots)."""
    N, Kb, k, g1, gm = _two_body(params)
    roots = np.roots(g.char_poly_coeffs(N, Kb, k, g1, gm))
    return float(np.min(-roots.real))


# --------------------------------------------------------------------------------- analysis
def default_rate_window(params: Params) -> float:
    """RATE_WINDOW_PERIODS periods of the slowest local oscillation (force, relative mode, deviations).

    Parameters
    ----------
    params : Params
        The model; the relative mode counts when it is underdamped, a deviation when Kbar > gamma_n^2/4.

    Returns
    -------
    float
        The window length L of :func:`tapered_rates`, in units of tau.
    """
    N, Kb, k, g1, gm = _two_body(params)
    periods = [TWO_PI]
    w_rel = g.relative_frequency(N, Kb, k, g1, gm) if g.K_rel(Kb, k) > g.gamma_phi(N, g1, gm) ** 2 / 4 else 0.0
    if w_rel > 0:
        periods.append(TWO_PI / w_rel)
    gn = np.asarray(params.gamma[1:])
    under = gn[Kb > gn**2 / 4]
    if under.size:
        periods.append(TWO_PI / float(np.min(g.deviation_frequency(Kb, under))))
    return RATE_WINDOW_PERIODS * max(periods)


def tapered_rates(rd: RingDown, window: float | None = None, step: float | None = None) -> dict:
    """Sliding tapered averages of every named power, per oscillator and per group, against time.

    <P>_g(c) = -int g'(s - c) W(s) ds / int g(s - c) ds over [c - L/2, c + L/2], with the bump g of
    :mod:`hmfreduced.averaging` and the sampled cumulative works W (module docstring).

    Parameters
    ----------
    rd : RingDown
        The run (its cumulative works ``W``).
    window : float, optional
        The window length L (default :func:`default_rate_window`); it must hold at least 16 samples and fit in
        the run (else ValueError).
    step : float, optional
        The spacing of the window centres (default L/8, rounded to whole samples).

    Returns
    -------
    dict
        'tau' (window centres, shape (n_c,)), 'window' (L, rounded to whole samples), and for X in Omega,
        Gamma, F: 'w_X' (n_c, N), 'w_X_osc1' and 'w_X_Omega' (group sums, (n_c,)).
    """
    L = default_rate_window(rd.params) if window is None else float(window)
    t = rd.t
    dt = float(np.median(np.diff(t)))
    m = int(round(L / dt))
    if m < 16 or m >= t.size:
        raise ValueError(f"rate window {L:g} must hold at least 16 samples and fit in the run ({t[-1] - t[0]:g})")
    x = (np.arange(m + 1) / m)[1:-1]
    gw = np.exp(-1.0 / (x * (1.0 - x))) / BUMP_NORM
    dg = gw * (1.0 - 2.0 * x) / (x * (1.0 - x)) ** 2 / (m * dt)     # d g / d s
    stride = max(1, int(round((step if step is not None else L / 8) / dt)))
    starts = np.arange(0, t.size - m, stride)
    out = {"tau": t[starts] + m * dt / 2, "window": m * dt}
    norm = gw.sum()
    for X in ("Omega", "Gamma", "F"):
        W = rd.W[X]
        r = np.empty((starts.size, W.shape[1]))
        for i, s0 in enumerate(starts):
            r[i] = -(dg[:, None] * W[s0 + 1:s0 + m]).sum(axis=0) / norm
        out[f"w_{X}"] = r
        out[f"w_{X}_osc1"] = r[:, 0]
        out[f"w_{X}_Omega"] = r[:, 1:].sum(axis=1)
    return out


def _turning_points(t, x):
    """Times and values of the extrema of a sampled oscillation (parabolic refinement)."""
    from scipy.signal import find_peaks

    idx = np.sort(np.concatenate([find_peaks(x)[0], find_peaks(-x)[0]]))
    idx = idx[(idx > 0) & (idx < x.size - 1)]
    if idx.size == 0:
        return np.zeros(0), np.zeros(0)
    y0, y1, y2 = x[idx - 1], x[idx], x[idx + 1]
    den = y0 - 2 * y1 + y2
    off = np.where(den != 0, 0.5 * (y0 - y2) / np.where(den != 0, den, 1.0), 0.0)
    dt = t[1] - t[0]
    return t[idx] + off * dt, y1 - 0.25 * (y0 - y2) * off


def libration(rd: RingDown, after: float | None = None) -> dict:
    """Amplitude and frequency of the relative phase phi from its turning points (module docstring).

    Parameters
    ----------
    rd : RingDown
        The run (its relative phase ``phi``).
    after : float, optional
        Only samples at or after this time are used (default tau_off + ramp).

    Returns
    -------
    dict of str -> ndarray
        'tau' (mid-times of consecutive opposite extrema), 'a' (their geometric-mean magnitude, the envelope
        at the mid-time), 'omega' (pi over their separation), 'backbone' (the closed form omega(a) at the
        measured a) and 'backbone_damped' (its damped version, NaN for an overdamped relative mode); all
        empty when there are fewer than two turning points of librations.
    """
    t0 = rd.tau_off + rd.ramp if after is None else after
    sel = rd.t >= t0
    t, ph = rd.t[sel], rd.phi[sel]
    empty = {"tau": np.zeros(0), "a": np.zeros(0), "omega": np.zeros(0), "backbone": np.zeros(0),
             "backbone_damped": np.zeros(0)}
    if t.size < 3:
        return empty
    ph = ph - TWO_PI * np.round(ph[-1] / TWO_PI)     # the final libration centre
    tp, xp = _turning_points(t, ph)
    tp, xp = tp[np.abs(xp) < np.pi], xp[np.abs(xp) < np.pi]    # turning points of librations only
    if tp.size < 2:
        return empty
    alt = (np.sign(xp[1:]) != np.sign(xp[:-1]))
    tm = 0.5 * (tp[1:] + tp[:-1])[alt]
    # geometric mean of consecutive |extrema|: the envelope at the mid-time for exponential decay (the
    # arithmetic mean is biased by cosh(decay per half period) - 1, 7% in Fig. 3A's ring-down)
    a = np.sqrt(np.abs(xp[1:] * xp[:-1]))[alt]
    om = np.pi / np.diff(tp)[alt]
    N, Kb, k, g1, gm = _two_body(rd.params)
    aa = np.minimum(a, _A_TOP)
    under = g.K_rel(Kb, k) > g.gamma_phi(N, g1, gm) ** 2 / 4
    damped = g.backbone_frequency_damped(N, Kb, k, g1, gm, aa) if under else np.full(a.shape, np.nan)
    return {"tau": tm, "a": a, "omega": om, "backbone": g.backbone_frequency(Kb, k, aa), "backbone_damped": damped}


def analytic_envelope(t, x, trim: float = 0.1) -> dict:
    """Amplitude and instantaneous frequency of a narrow-band signal x(t) from scipy.signal.hilbert.

    x must oscillate about zero (subtract a slowly varying offset first). The record is zero-padded to
    twice its length (the FFT-based transform otherwise wraps the decayed end onto the start: 2.2%
    amplitude error at 10% from the ends of a ring-down record, 0.6% with the padding); the first and
    last ``trim`` of the record are dropped.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times.
    x : array_like, shape (n,)
        The signal.
    trim : float
        The fraction of the record dropped at each end.

    Returns
    -------
    dict of str -> ndarray
        'tau' (the kept times), 'amplitude' (``|z|`` of the analytic signal z) and 'frequency' (the
        derivative of its unwrapped phase).
    """
    from scipy.signal import hilbert

    x = np.asarray(x, dtype=float)
    n = x.size
    z = hilbert(np.concatenate([x, np.zeros(n)]))[:n]
    i0, i1 = int(trim * n), int((1 - trim) * n)
    ph = np.unwrap(np.angle(z))
    freq = np.gradient(ph, t)
    return {"tau": t[i0:i1], "amplitude": np.abs(z)[i0:i1], "frequency": freq[i0:i1]}


def capture_time(rd: RingDown) -> float:
    """Last time the relative energy phi'^2/2 + K(1 - cos phi) is at or above the separatrix value 2K.

    NaN if it never was after tau_off (a libration from the start).

    Parameters
    ----------
    rd : RingDown
        The run (samples from tau_off + ramp on).

    Returns
    -------
    float
        The time (linearly interpolated between samples) on the run's time axis; NaN as above.
    """
    N, Kb, k, g1, gm = _two_body(rd.params)
    Kr = g.K_rel(Kb, k)
    sel = rd.t >= rd.tau_off + rd.ramp
    t, e = rd.t[sel], rd.phidot[sel] ** 2 / 2 + Kr * (1 - np.cos(rd.phi[sel])) - 2 * Kr
    above = np.flatnonzero(e >= 0)
    if above.size == 0:
        return float("nan")
    i = above[-1]
    if i + 1 >= t.size:
        return float(t[-1])
    return float(t[i] + (t[i + 1] - t[i]) * e[i] / (e[i] - e[i + 1]))


# ------------------------------------------------------------------------------ closed forms
def _linear_integrals(N, Kb, k, g1, gm, Xd0, phi0, phid0):
    """int_0^inf of X'^2, X' phi', phi'^2 for the linearised two-body system (Lyapunov equation)."""
    from scipy.linalg import solve_continuous_lyapunov

    Kr = g.K_rel(Kb, k)
    gb, gp, cX, d = g.gamma_bar(N, g1, gm), g.gamma_phi(N, g1, gm), g.c_X(N, g1, gm), g.d_X(g1, gm)
    # z = (X', phi, phi'): X'' = -gb X' - cX phi', phi'' = -K phi - gp phi' - d X'
    A = np.array([[-gb, 0.0, -cX], [0.0, 0.0, 1.0], [-d, -Kr, -gp]])
    z0 = np.array([Xd0, phi0, phid0])
    P = solve_continuous_lyapunov(A, -np.outer(z0, z0))
    return P[0, 0], P[0, 2], P[2, 2]


def closed_forms(params: Params, Xd0: float, phi0: float, phid0: float, E_dev=0.0) -> dict:
    """The ring-down's closed forms for a switch-off state (X', phi, phi') of the two-body problem.

    Parameters
    ----------
    params : Params
        The model (N, Kbar, k, gamma_1, <gamma>).
    Xd0 : float
        The centre of mass's velocity X' at the switch-off.
    phi0, phid0 : float
        The relative phase phi (wrapped to (-pi, pi]) and its rate.
    E_dev : float or ndarray, shape (N-1,)
        The energy in the Omega-set's deviations at the switch-off (dissipated in the Omega-set), in total or
        per oscillator.

    Returns
    -------
    dict
        'rotating' (bool), 'E_R', 'E_phi', 'E_dev', 'E_dev_n', 'E0' (their total), 'L1' (energy dissipated in
        oscillator 1), 'L_Omega', 'share1' (L1 over the total), 'rigid_rate' (O(d^2)), 'roots' (linear
        two-body roots), 'tau_c' (capture time after the switch-off, NaN for a libration), 'J0' (the rotation's
        action, NaN for a libration), 'a0' (libration amplitude at the start of the libration), 'tau_lib' (when
        the libration starts), 'J_lib0' (its action then).
    """
    N, Kb, k, g1, gm = _two_body(params)
    Kr = g.K_rel(Kb, k)
    mu = g.reduced_mass(N)
    E_dev_n = np.atleast_1d(np.asarray(E_dev, dtype=float))
    E_dev = float(E_dev_n.sum())
    phi0 = float(np.angle(np.exp(1j * phi0)))
    E_R = N * Xd0**2 / 2
    eps0 = phid0**2 / 2 + Kr * (1 - math.cos(phi0))
    E_phi = mu * eps0
    sR, sP = g.share_rigid_osc1(N, g1, gm), g.share_relative_osc1(N, g1, gm)
    out = {"E_R": E_R, "E_phi": E_phi, "E_dev": E_dev, "E_dev_n": E_dev_n, "rigid_rate": g.rigid_rate(N, Kb, k, g1, gm),
           "roots": np.roots(g.char_poly_coeffs(N, Kb, k, g1, gm))}
    if eps0 > 2 * Kr:
        from scipy.optimize import brentq

        J0 = g.rotation_action(Kb, k, eps0)
        Js = g.separatrix_action(Kb, k)
        def f(tt):
            return g.rotation_action_tau(N, g1, gm, tt, J0, Xd0) - Js
        hi = 1.0
        while f(hi) > 0 and hi < 1e8:
            hi *= 2
        tau_c = brentq(f, 0.0, hi, xtol=1e-12)
        u0 = J0 / TWO_PI
        C = g.cross_integral_rotation(N, g1, gm, Xd0, u0, tau_c)
        L1 = sR * E_R + sP * E_phi + 2 * mu * g1 * C
        out.update(rotating=True, tau_c=tau_c, J0=J0, tau_lib=tau_c, J_lib0=2 * Js, a0=math.pi)
    else:
        IXX, IXP, IPP = _linear_integrals(N, Kb, k, g1, gm, Xd0, phi0, phid0)
        d, gb, gp = g.d_X(g1, gm), g.gamma_bar(N, g1, gm), g.gamma_phi(N, g1, gm)
        # exact energy balance of the two-body problem fixes int phi'^2 with the nonlinear E_phi
        IPP = (E_R + E_phi - N * gb * IXX - 2 * mu * d * IXP) / (mu * gp)
        L1 = g1 * (IXX + 2 * mu * IXP + mu**2 * IPP)
        # the averaged flow starts from the damped envelope (derivations: "slow-flow initial condition")
        under = Kr > g.gamma_phi(N, g1, gm) ** 2 / 4
        eps_eff = float(g.slow_flow_initial_energy(N, Kb, k, g1, gm, phi0, phid0)) if under else eps0
        a0 = 2 * math.asin(min(1.0, math.sqrt(max(eps_eff, 0.0) / (2 * Kr))))
        out.update(rotating=False, tau_c=float("nan"), J0=float("nan"), tau_lib=0.0,
                   J_lib0=float(g.libration_action(Kb, k, a0)) if a0 > 0 else 0.0, a0=a0)
    total = E_R + E_phi + E_dev
    out.update(L1=L1, L_Omega=total - L1, share1=L1 / total if total > 0 else float("nan"), E0=total)
    return out


def amplitude_closed(params: Params, cf: dict, tau) -> np.ndarray:
    """Slow-flow libration amplitude at times tau after the switch-off: J(a) = J_lib0 exp(-gamma_phi (tau - tau_lib)).

    Parameters
    ----------
    params : Params
        The model.
    cf : dict
        The closed forms of :func:`closed_forms` ('tau_lib', 'J_lib0').
    tau : float or array_like
        Times after the switch-off.

    Returns
    -------
    ndarray
        The amplitude a at each time (at least 1-d), NaN before the libration starts or without one; capped just
        below pi.
    """
    from scipy.optimize import brentq

    N, Kb, k, g1, gm = _two_body(params)
    gp = g.gamma_phi(N, g1, gm)
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    out = np.full(tau.shape, np.nan)
    # J(a) is evaluated below the top: at a = pi the closed form is 0 * inf (J -> 16 sqrt(K) continuously)
    a_top = _A_TOP
    J_top = float(g.libration_action(Kb, k, a_top))
    for i, tt in enumerate(tau):
        if tt < cf["tau_lib"] or cf["J_lib0"] <= 0:
            continue
        J = cf["J_lib0"] * math.exp(-gp * (tt - cf["tau_lib"]))
        if J >= J_top:
            out[i] = a_top
            continue
        out[i] = brentq(lambda a, J=J: g.libration_action(Kb, k, a) - J, 1e-12, a_top, xtol=1e-14)
    return out


def _state_at(rd: RingDown, i: int) -> tuple[float, float, float, float]:
    """(X', phi, phi', E_dev) of the sample i."""
    eps = rd.eps[i]
    if rd.model == "full":
        deps = rd.dtheta[i, 1:] - rd.dtheta[i, 1:].mean()
        # internal energy of the Omega-set: kinetic of the deviations + (N-1) Kbar (1 - R^2)/2
        C, S = np.cos(rd.theta[i, 1:]).mean(), np.sin(rd.theta[i, 1:]).mean()
        # per oscillator: its deviation's kinetic energy plus its share of the internal energy,
        # (N-1) Kbar (1 - R^2)/2 = sum_n Kbar (1 - R cos(theta_n - Theta_Z))/2 (Z's phase Theta_Z)
        Th_Z = math.atan2(S, C)
        R = math.hypot(C, S)
        E_dev = 0.5 * deps**2 + float(rd.params.Kbar) * (1 - R * np.cos(rd.theta[i, 1:] - Th_Z)) / 2
    else:
        # reduced model: (eps'^2 + Kbar eps^2)/2 per oscillator, from the reconstruction
        deps = rd.dtheta[i, 1:] - rd.dtheta[i, 1:].mean()
        E_dev = 0.5 * (deps**2 + float(rd.params.Kbar) * eps**2)
    return float(rd.Xdot[i]), float(rd.phi[i]), float(rd.phidot[i]), E_dev


# ------------------------------------------------------------------------- three-way comparison
# The stationary start: the default transient, then a short window (4 sub-windows of 12 periods) whose
# boundaries the classifier reads; only the end state is used.
_START_N_SUB = 4
_START_WINDOW = _START_N_SUB * 12 * TWO_PI


#: the ring-down's closed forms, fed with the switch-off state of each model (two columns of its comparison)
CLOSED_ON_REDUCED = "closed (reduced state)"
CLOSED_ON_FULL = "closed (full state)"


@dataclass(repr=False)       # the short repr of Comparison, not every field
class RingdownComparison(Comparison):
    """Full vs reduced vs closed forms for one ring-down: a :class:`~hmfreduced.studies.compare.Comparison`.

    Each row's ``reduced`` holds the reduced model's value ('two-body'); ``closed`` the closed forms fed with the
    reduced model's switch-off state (:data:`CLOSED_ON_REDUCED`) and with the full model's (:data:`CLOSED_ON_FULL`).
    Errors: reduction = reduced vs full; truncation = closed forms (reduced state) vs reduced; total = closed forms
    (full state) vs full; relative, or absolute where the row's note says 'abs'.
    """

    tau_off: float = math.nan
    ramp: float = 0.0
    closed: dict = None

    title = "ring-down"
    footer = ("  errors: reduction = reduced vs full, truncation = closed form (reduced state) vs reduced, total = closed "
              "form (full state) vs full (relative; rows marked 'abs' are absolute)")

    def header(self) -> list:
        """The lines above the table: the case, the switch-off and both models' stationary regimes.

        Returns
        -------
        list of str
        """
        return [f"{self.name}: ring-down from regime {self.regime} -- {self.params!r}",
                f"  force off at tau={self.tau_off:.6g} (ramp {self.ramp:g}); stationary regime: full "
                f"{self.classification['full']}, reduced {self.classification['reduced']}"]

    def to_xarray(self):
        """The error budget's rows and both ring-down runs in one ``xarray.Dataset``.

        Returns
        -------
        xarray.Dataset
            The rows of :meth:`Comparison.to_xarray` (dimension ``quantity``) and the runs' data of
            :meth:`RingDown.to_xarray` on a ``model`` dimension ('full', 'reduced'); what ``hmfreduced ringdown
            --out FILE.nc`` writes.
        """
        import xarray as xr

        rows = super().to_xarray()
        names = list(self.runs)
        runs = xr.concat([self.runs[m].to_xarray() for m in names], dim="model", join="outer",
                         combine_attrs="drop_conflicts", coords="minimal", compat="override")
        runs = runs.assign_coords(model=("model", np.array(names, dtype=object),
                                         {"long_name": "the model of the run: full (mot1)/(motn) or reduced (m1a)/(mna)/(mea)"}))
        ds = xr.merge([rows, runs], combine_attrs="override")
        ds.attrs.update({"title": f"hmfreduced ring-down from regime {self.regime}: {self.name}", "tau_off": self.tau_off,
                         "ramp": self.ramp, "phases": PHASES_CONVENTION})
        return ds

    def extra(self) -> dict:
        """Fields of the JSON besides the common ones: the switch-off, the closed forms and each run's ledger.

        Returns
        -------
        dict
            'tau_off', 'ramp', 'closed', and 'ledger' (per model: the largest ``|ledger_residual|`` and E(t0)).
        """
        return {"tau_off": self.tau_off, "ramp": self.ramp, "closed": self.closed,
                "ledger": {m: {"max_abs_residual": float(np.max(np.abs(r.ledger_residual))), "E0": float(r.E[0])}
                           for m, r in self.runs.items()}}


def _row(q, full, red, c_red, c_full, note="", absolute=False) -> Row:
    err = (lambda a, b: float(a - b) if (a is not None and b is not None) else math.nan) if absolute else rel
    return Row(q, full, None, {"two-body": red}, {CLOSED_ON_REDUCED: c_red, CLOSED_ON_FULL: c_full},
               {"two-body": err(red, full)}, {CLOSED_ON_REDUCED: err(c_red, red)}, {CLOSED_ON_FULL: err(c_full, full)},
               note)


def _measure(rd: RingDown, cf: dict) -> dict:
    """The ring-down's measured quantities (after tau_off + ramp), as :func:`closed_forms` predicts them."""
    i0 = int(np.searchsorted(rd.t, rd.tau_off + rd.ramp))
    t = rd.t[i0:] - rd.t[i0]
    E = rd.E[i0:]
    L1 = float(-(rd.W["Gamma"][-1, 0] - rd.W["Gamma"][i0, 0]))
    LO = float(-(rd.W["Gamma"][-1, 1:].sum() - rd.W["Gamma"][i0, 1:].sum()))
    out = {"E0": float(E[0]), "E_end_fraction": float(E[-1] / E[0]), "share1": L1 / (L1 + LO), "L1": L1}
    # late energy decay rate: fit of log E over the last third
    j = t >= t[-1] * 2 / 3
    out["E_late_rate"] = float(-np.polyfit(t[j], np.log(E[j]), 1)[0])
    out["t_late_mid"] = float(t[-1] * 5 / 6)
    # rigid rotation: log |X'| over the first 2/gamma_bar (where the rigid mode dominates X')
    N, Kb, k, g1, gm = _two_body(rd.params)
    gb = g.gamma_bar(N, g1, gm)
    X = np.abs(rd.Xdot[i0:])
    j = (t <= 2.0 / gb) & (X > 0)
    out["rigid_rate"] = float(-np.polyfit(t[j], np.log(X[j]), 1)[0]) if j.sum() > 8 else float("nan")
    lib = libration(rd, after=rd.t[i0] + (cf["tau_lib"] if cf["rotating"] else 0.0))
    # away from the separatrix: a half period there averages omega over a steep omega(a) (tests/test_ringdown.py)
    big = (lib["a"] > 0.05) & (lib["a"] < BACKBONE_A_MAX)
    out["backbone_dev"] = float(np.max(np.abs(lib["omega"][big] / lib["backbone"][big] - 1))) if big.any() \
        else float("nan")
    out["backbone_damped_dev"] = (float(np.max(np.abs(lib["omega"][big] / lib["backbone_damped"][big] - 1)))
                                  if big.any() else float("nan"))
    out["lib"] = lib
    out["tau_c"] = capture_time(rd) - rd.t[i0] if cf["rotating"] else float("nan")
    return out


def _late_rate_closed(params: Params, cf: dict) -> float:
    """The slowest energy decay: twice the slowest two-body root, or the least-damped deviation's gamma_n.

    The deviations are excited after the switch-off too (the relative mode drives them through
    -(gamma_n - <gamma>) Theta' near resonance), so their late energies are not those at tau_off; the
    measured rate, a fit over a mixture of the least-damped modes, lies above this bound.
    """
    r = 2 * float(np.min(-np.real(cf["roots"])))
    return min(r, float(np.min(np.asarray(params.gamma[1:]))))


def _check_ringdown(params, regime, name, delay, ramp, duration):
    """(params, name, delay, ramp, duration) checked; the regime's paper panel when params is None."""
    if regime not in REGIMES:
        raise ValueError(f"regime must be one of {', '.join(REGIMES)}, got {regime!r}")
    if params is None:
        case = regime_case(regime)
        params, name = case.params(), name or case.name
    if not isinstance(params, Params):
        raise ValueError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    delay, ramp = float(delay), float(ramp)
    if not math.isfinite(delay) or delay < 0:
        raise ValueError(f"delay must be finite and >= 0, got {delay!r}")
    if not math.isfinite(ramp) or ramp < 0:
        raise ValueError(f"ramp must be finite and >= 0, got {ramp!r}")
    if duration is not None:
        duration = float(duration)
        if not math.isfinite(duration) or duration <= 0:
            raise ValueError(f"duration must be finite and > 0, got {duration!r}")
        if delay > duration:
            raise ValueError(f"the switch-off (delay {delay:g}) lies outside the run (duration {duration:g})")
        if delay + ramp > duration:
            raise ValueError(f"the ramp ({ramp:g}) ends at delay + ramp = {delay + ramp:g}, after the run's end "
                             f"(duration {duration:g})")
    return params, name or "custom", delay, ramp, duration


def ringdown(params: Params | None = None, regime: str = "1b", *, name: str | None = None, ramp: float = 0.0,
             delay: float = 0.0, duration: float | None = None, options: RunOptions | None = None,
             start_options: RunOptions | None = None, progress=False, **overrides) -> RingdownComparison:
    """Ring-down from a stationary state of ``regime``: full vs reduced vs closed forms.

    Parameters
    ----------
    params : Params, optional
        Default: the paper's panel of the regime (:func:`hmfreduced.cases.regime_case`).
    regime : {'1a', '1b', '2'}
        The stationary regime the ring-down starts from (checked with :func:`hmfreduced.classify`; a mismatch is
        listed in ``flagged``).
    ramp, delay : float
        The force is switched off ``delay`` after the stationary run's end, over ``ramp`` (0: abruptly).
    duration : float, optional
        Ring-down length after the stationary end (default: see :func:`ringdown_run`).
    options : RunOptions, optional
        Integration of the ring-down (method, tolerances); ``overrides`` replace single fields.
    start_options : RunOptions, optional
        The stationary runs (default: the default transient, then 4 sub-windows of 12 periods).

    Returns
    -------
    RingdownComparison
    """
    params, name, delay, ramp, duration = _check_ringdown(params, regime, name, delay, ramp, duration)
    opts = RunOptions.build(options, **overrides)
    sopts = start_options or RunOptions(window=_START_WINDOW, n_sub=_START_N_SUB, method=opts.method,
                                        rtol=opts.rtol, atol=opts.atol, progress=progress)
    starts = {"full": simulate(params, sopts), "reduced": simulate_reduced(params, "two-body", sopts)}
    cls = {m: classify(run).regime for m, run in starts.items()}
    flagged = [f"the stationary {m} model is in regime {r!r}, not {regime!r}" for m, r in cls.items() if r != regime]
    tau_off = starts["full"].t_end + delay
    if duration is None:
        duration = delay + ramp + RINGDOWN_DECAYS / _slowest_rate(params)
    runs = {m: ringdown_run(params, run, model=m, tau_off=tau_off, ramp=ramp, duration=duration, options=opts)
            for m, run in starts.items()}
    closed, meas = {}, {}
    for m, rd in runs.items():
        closed[m] = closed_forms(params, *_state_at(rd, int(np.searchsorted(rd.t, tau_off + ramp))))
        meas[m] = _measure(rd, closed[m])
    rows = _rows(params, closed, meas, tau_off + ramp)
    summary = {m: {kk: (v if not isinstance(v, np.ndarray) else v.tolist()) for kk, v in c.items()
                   if kk not in ("E_dev_n", "roots")} | {"roots": [[float(r.real), float(r.imag)] for r in c["roots"]]}
               for m, c in closed.items()}
    return RingdownComparison(name=name, regime=regime, params=params, tau_off=tau_off, ramp=ramp, rows=rows,
                              classification=cls, closed=summary, flagged=flagged, runs=runs)


def _rows(params: Params, closed: dict, meas: dict, t_off_end: float) -> list:
    """The ring-down's error budget: energies, where they go, decay rates, the backbone, the slow flow."""
    cr, cfu = closed["reduced"], closed["full"]
    mf, mr = meas["full"], meas["reduced"]
    rows = [
        _row("E at switch-off", mf["E0"], mr["E0"], cr["E0"], cfu["E0"], "closed: E_R + E_phi + E_dev of the state"),
        _row("E_end / E0", mf["E_end_fraction"], mr["E_end_fraction"], None, None, "left at the end (abs)",
             absolute=True),
        _row("share dissipated in osc 1", mf["share1"], mr["share1"], cr["share1"], cfu["share1"],
             "L_1 / (L_1 + L_Omega); closed: infinite horizon"),
        _row("late E decay rate (closed: bound)", mf["E_late_rate"], mr["E_late_rate"], _late_rate_closed(params, cr),
             _late_rate_closed(params, cfu), "fit of log E, last third; closed: slowest mode (a lower bound)"),
    ]
    N, Kb, k, g1, gm = _two_body(params)
    if abs(g.d_X(g1, gm)) < 0.3 * math.sqrt(g.K_rel(Kb, k)) and cfu["E_R"] > cfu["E_phi"]:
        rows.append(_row("rigid decay rate", mf["rigid_rate"], mr["rigid_rate"], cr["rigid_rate"], cfu["rigid_rate"],
                         "log|X'| over 2/gamma_bar; closed: O(d^2)"))
    if cr["rotating"] or cfu["rotating"]:
        rows.append(_row("capture time", mf["tau_c"], mr["tau_c"], cr["tau_c"], cfu["tau_c"],
                         "after the switch-off; relative energy below 2K for good"))
    rows.append(_row("max |omega/backbone - 1|", mf["backbone_dev"], mr["backbone_dev"], 0.0, 0.0,
                     f"librations with 0.05 < a < {BACKBONE_A_MAX:g} (abs)", absolute=True))
    rows.append(_row("max |omega/damped backbone - 1|", mf["backbone_damped_dev"], mr["backbone_damped_dev"], 0.0,
                     0.0, "backbone x sqrt(1 - gamma_phi^2/4K) (abs)", absolute=True))
    amp = _amplitude_row(params, closed, meas, t_off_end)
    return rows + ([amp] if amp is not None else [])


def _amplitude_row(params: Params, closed: dict, meas: dict, t_off_end: float):
    """The slow flow's libration amplitude one damping time 1/gamma_phi into the libration, measured and closed."""
    N, Kb, k, g1, gm = _two_body(params)
    gp = g.gamma_phi(N, g1, gm)
    a_1 = {}
    for m in ("full", "reduced"):
        lib = meas[m]["lib"]
        a_1[m] = math.nan
        if lib["tau"].size:
            t_lib = closed[m]["tau_lib"] + 1.0 / gp
            rel_t = lib["tau"] - t_off_end
            if rel_t[0] <= t_lib <= rel_t[-1]:
                a_1[m] = float(np.interp(t_lib, rel_t, lib["a"]))
    if not (math.isfinite(a_1["full"]) or math.isfinite(a_1["reduced"])):
        return None
    cr, cfu = closed["reduced"], closed["full"]
    a_cr = float(amplitude_closed(params, cr, cr["tau_lib"] + 1.0 / gp)[0])
    a_cf = float(amplitude_closed(params, cfu, cfu["tau_lib"] + 1.0 / gp)[0])
    return _row("amplitude at tau_lib + 1/gamma_phi", a_1["full"], a_1["reduced"], a_cr, a_cf,
                "turning points vs slow flow J = J0 exp(-gamma_phi tau)")


# --------------------------------------------------------------------------- the figure's data
# The capture case: Fig. 3A's force with Kbar = 0.1, so that oscillator 1, turning at the forcing speed ~1,
# starts above the separatrix speed 2 sqrt(K) = 0.64 of the relative motion; dampings 20x weaker than
# Fig. 3A's (<gamma> = 0.01, sigma = 0.0025, gamma_1 = 0.011), so that gamma_phi/sqrt(K) = 0.03 is small
# (the slow flow's hypothesis) while (reg1b) <gamma> >> k = 0.001 still holds.
CAPTURE_KBAR = 0.1
CAPTURE_GAMMA = dict(gamma_mean=0.01, gamma_std=0.0025, gamma1=0.011)
MAX_POINTS = 800  # samples per curve written to the figure data (decimated)


def figure_cases(quick: bool = False) -> list:
    """The ring-down figure's cases: (regime, Case) from each regime's stationary state, and a capture case.

    Parameters
    ----------
    quick : bool
        Use N = 20 in every case (a quick build).

    Returns
    -------
    list of tuple
        (regime, :class:`~hmfreduced.cases.Case`) for regimes 1a, 1b, 2 and the capture case (regime 1b).
    """
    out = []
    for reg in ("1a", "1b", "2"):
        c = regime_case(reg)
        out.append((reg, _replace(c, N=20) if quick else c))
    c = _replace(regime_case("1b"), name="capture", Kbar=CAPTURE_KBAR, **CAPTURE_GAMMA,
                caption=f"Fig. 3A's force, Kbar={CAPTURE_KBAR}, <gamma>=0.01, sigma=0.0025, gamma_1=0.011: "
                        "a rotating start under weak damping")
    out.append(("1b", _replace(c, N=20) if quick else c))
    return out


def _decimate(*arrays):
    n = len(arrays[0])
    step = max(1, n // MAX_POINTS)
    return [np.asarray(a)[::step] for a in arrays]


def _linear_energy(params: Params, cf: dict, t: np.ndarray) -> np.ndarray:
    """Energy of the linearised two-body problem from the switch-off state (matrix exponential)."""
    from scipy.linalg import expm

    N, Kb, k, g1, gm = int(params.N), float(params.Kbar), float(params.k), float(params.gamma[0]), \
        float(params.gamma_mean)
    Kr = g.K_rel(Kb, k)
    mu = g.reduced_mass(N)
    A = np.array([[-g.gamma_bar(N, g1, gm), 0, -g.c_X(N, g1, gm)], [0, 0, 1],
                  [-g.d_X(g1, gm), -Kr, -g.gamma_phi(N, g1, gm)]])
    z0 = np.array([cf["Xd0"], cf["phi0"], cf["phid0"]])
    dt = t[1] - t[0]
    step = expm(A * dt)
    z = np.empty((t.size, 3))
    z[0] = expm(A * t[0]) @ z0
    for i in range(1, t.size):
        z[i] = step @ z[i - 1]
    return N * z[:, 0] ** 2 / 2 + mu * (z[:, 2] ** 2 / 2 + Kr * z[:, 1] ** 2 / 2) + _dev_energy(params, cf, t)


def _dev_energy(params: Params, cf: dict, t: np.ndarray) -> np.ndarray:
    """The deviations' energy at the switch-off, each decaying at its own gamma_n ((mea) at F = 0)."""
    gn = np.asarray(params.gamma[1:])
    return (np.asarray(cf["E_dev_n"])[None, :] * np.exp(-gn[None, :] * t[:, None])).sum(axis=1)


def figure_data(regime: str, case) -> dict:
    """Every number the ring-down figure draws for one case (full, reduced, closed forms), JSON-ready.

    Parameters
    ----------
    regime : {"1a", "1b", "2"}
        The stationary regime the ring-down starts from.
    case : Case
        The case (its parameters, name and caption).

    Returns
    -------
    dict
        'name', 'regime', 'caption', 'table', 'comparison', per model ('full', 'reduced') the decimated
        energies, the libration and the capture time, and 'closed': the closed forms' energy, amplitude and
        backbone from the full model's switch-off state.
    """
    params = case.params()
    c = ringdown(params, regime, name=case.name)
    out = {"name": case.name, "regime": regime, "caption": case.caption, "table": c.table(), "comparison": c.to_dict()}
    for m, rd in c.runs.items():
        i0 = int(np.searchsorted(rd.t, rd.tau_off + rd.ramp))
        t = rd.t[i0:] - rd.t[i0]
        t_d, E, E1, EO = _decimate(t, rd.E[i0:], rd.E1[i0:], rd.E_Omega[i0:])
        lib = libration(rd, after=rd.t[i0])
        out[m] = {"tau": t_d, "E": E, "E1": E1, "E_Omega": EO, "lib_tau": lib["tau"] - rd.t[i0], "lib_a": lib["a"],
                  "lib_omega": lib["omega"], "capture_time": capture_time(rd) - rd.t[i0]}
    # closed forms from the full model's switch-off state
    rd = c.runs["full"]
    i0 = int(np.searchsorted(rd.t, rd.tau_off + rd.ramp))
    Xd0, phi0, phid0, E_dev = _state_at(rd, i0)
    cf = closed_forms(params, Xd0, phi0, phid0, E_dev)
    cf.update(Xd0=Xd0, phi0=float(np.angle(np.exp(1j * phi0))), phid0=phid0)
    t = np.linspace(0, rd.t[-1] - rd.t[i0], 600)
    N, Kb, k, g1, gm = int(params.N), float(params.Kbar), float(params.k), float(params.gamma[0]), \
        float(params.gamma_mean)
    Kr = g.K_rel(Kb, k)
    a_c = amplitude_closed(params, cf, t)
    under = Kr > g.gamma_phi(N, g1, gm) ** 2 / 4
    if cf["rotating"]:
        # before capture: the rigid decay plus the rotation (slow flow, fast-rotation energy J^2/(8 pi^2));
        # after: the libration of amplitude a(tau) in the full eye
        J = g.rotation_action_tau(N, g1, gm, t, cf["J0"], Xd0)
        E_rot = g.reduced_mass(N) * (J / (2 * np.pi)) ** 2 / 2 + g.reduced_mass(N) * Kr
        E_lib = g.reduced_mass(N) * 2 * Kr * np.sin(np.nan_to_num(a_c) / 2) ** 2
        E_c = (N * Xd0**2 / 2 * np.exp(-2 * cf["rigid_rate"] * t) + np.where(t < cf["tau_c"], E_rot, E_lib)
               + _dev_energy(params, cf, t))
        E_c_kind = "slow flow (rotation, then libration)"
    elif not (Kr > g.gamma_phi(N, g1, gm) ** 2 / 4) or cf["a0"] < 0.7:
        E_c = _linear_energy(params, cf, t)
        E_c_kind = "linearised two-body problem"
    else:
        E_c = (N * Xd0**2 / 2 * np.exp(-2 * cf["rigid_rate"] * t)
               + g.reduced_mass(N) * 2 * Kr * np.sin(np.nan_to_num(a_c) / 2) ** 2 + _dev_energy(params, cf, t))
        E_c_kind = "rigid decay + slow-flow libration"
    a_grid = np.linspace(1e-3, math.pi * (1 - 1e-6), 400)
    if not under:
        a_c = np.full(t.shape, np.nan)      # overdamped relative mode: no libration to follow
    out["closed"] = {"tau": t, "E": E_c, "E_kind": E_c_kind, "a": a_c, "a_grid": a_grid,
                     "backbone": g.backbone_frequency(Kb, k, a_grid),
                     "backbone_damped": g.backbone_frequency_damped(N, Kb, k, g1, gm, a_grid) if under
                     else np.full(a_grid.shape, np.nan),
                     "tau_c": cf["tau_c"], "share1": cf["share1"], "rotating": cf["rotating"]}
    return out
