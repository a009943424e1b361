"""Quasi-static continuation: smooth parameter ramps, the state leaving its branch as an event, switching points located.

Between two values x_a, x_b of a sweep axis the parameters of Eqs. (4)/(5) (mot1)/(motn) move along the C-infinity
step s(tau) of :func:`hmfreduced.model.kernels.ramp_fraction` (:class:`hmfreduced.model.contract.Schedule`), so the
state is never kicked: p(tau) = (1 - s) p(x_a) + s p(x_b) for every axis of :data:`hmfreduced.studies.axes.RAMPABLE`
(F, K or Kbar, gamma_1, <gamma>, sigma_gamma: each enters the equations linearly, so x(tau) = x_a + s (x_b - x_a)).

**Ramp time** (:func:`ramp_time`): the ramp is quasi-static when the parameter changes little during one relaxation
time of the current state, 1/lambda, with lambda its slowest linear relaxation rate (:func:`relaxation_rate`): the
slowest decay of a damped mode x'' + gamma x' + kappa x = 0 over the state's modes -- every Omega-set deviation of
Eq. (15) (mea), stiffness Kbar R; a locked oscillator 1, stiffness F cos(eta) (Eq. (18) (m1r1), sin(eta) = w_1^F/F);
a locked Omega-set, stiffness k cos(Phi) (Eq. (19) (mnr1), sin(Phi) = <gamma>/k); a phase that precesses has no
restoring force and its velocity relaxes at its damping. The ramp lasts at least :data:`RAMP_MIN_RELAXATIONS`
relaxation times and moves the parameter by at most :data:`RAMP_STEP` of its size per relaxation time (the
C-infinity step's steepest slope is 2 (x_b - x_a)/T), up to :data:`RAMP_MAX_TRANSIENTS` point transients.

**Leaving a branch** (:func:`departure`): on trajectory samples taken once per forcing period (the stroboscopic
map of the force's phase, on which a period-1 state's oscillations cancel), the mean frequencies of oscillator 1 and
of the Omega-set's mean phase over :data:`SIGNATURE_PERIODS` periods, and the order parameter R of Eq. (3) (Z), are
compared with the branch's (the stationary record of the state the ramp started from). Oscillator 1 slipping against
the force or locking to it changes its frequency by ~1 - nu; the Omega-set locking or unlocking changes its
frequency likewise; a splitting Omega-set drops R. A change beyond :data:`FREQ_JUMP` or :data:`R_JUMP` that lasts
:data:`PERSIST_WINDOWS` windows is the event; the parameter value at the end of its first window is where the state
had left its branch on this ramp.

**Locating a switching point** (:func:`locate`): a ramp passes a fold late (the slow passage delays the jump), so
the event brackets the switching point between the last value where the state was stationary on its branch and the
event's value. Bisection on that bracket: from a state on the branch at ``lo``, a slow ramp to the midpoint and a
hold of one point transient; the state leaves (the midpoint becomes ``hi``) or stays (it becomes ``lo``, and its end
state the next start). It stops when the half-width is at most ``precision`` relative; the located value is the
bracket's centre and its precision the half-width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import check_number
from ..model import full
from ..model.contract import WINDOW_OFF, Schedule
from ..params import Params
from ..solve.integrate import Segment, run_segments, start_state
from ..solve.options import MIN_TRANSIENT, RunOptions
from ..solve.result import State
from .axes import RAMPABLE, point_params

__all__ = ["relaxation_rate", "ramp_time", "check_ramp_time", "check_precision", "Signature", "record_signature",
           "strobe_times", "sample_signatures", "departure", "changed", "locate", "DEFAULT_PRECISION",
           "RAMP_STEP", "RAMP_MIN_RELAXATIONS", "RAMP_MAX_TRANSIENTS", "FREQ_JUMP", "R_JUMP", "SIGNATURE_PERIODS",
           "PERSIST_WINDOWS", "MAX_PRECISION", "CONFIRM_HOLDS", "MAX_HOLD_DOUBLINGS"]

TWO_PI = 2.0 * math.pi
# Quasi-static: the parameter moves by at most 5 % of its size per relaxation time of the state (the slow passage
# near a fold then lags by a few % of a grid step, which the bisection removes; halving the rate moves nothing
# located, tests/test_continuation.py).
RAMP_STEP = 0.05
# Even a tiny step (a bisection probe) ramps over 5 relaxation times: exp(-5) of the kick a switch would give.
RAMP_MIN_RELAXATIONS = 5.0
# A state near a fold relaxes ever more slowly (lambda -> 0 at the fold); the ramp is capped at two point
# transients (60/min(gamma) each), which the bisection's holds then complement.
RAMP_MAX_TRANSIENTS = 2.0
# Frequencies of the branches met here differ by O(1) (oscillator 1 locked at 1 or running at nu ~ 1e-3; the
# Omega-set in 1a at 1 or precessing at nu << 1; a mixed state at 0.8): a change of 0.1 in a window is a jump,
# while the precession frequency of a branch drifts by far less between neighbouring points.
FREQ_JUMP = 0.1
# R of a coherent Omega-set is ~1 (1 - O(sigma_gamma^2/Kbar^2)); a split set drops it by O(1).
R_JUMP = 0.2
# Windows of 8 forcing periods: a locked oscillator 1 slips 0 times, a running one ~8 (frequency change ~1 >> 0.1),
# and an intermittent state is averaged over a few slips.
SIGNATURE_PERIODS = 8
# A departure must last two window lengths (16 sliding windows, 23 periods): a slip shifts the 8 windows that hold
# it, so isolated slips are not events, while a state that has left stays away.
PERSIST_WINDOWS = 2 * SIGNATURE_PERIODS
# Bisection probes integrate in chunks of 32 periods and stop at a confirmed departure.
_PROBE_CHUNK = 32 * TWO_PI
DEFAULT_PRECISION = 1e-3
#: precisions at or above this are refused: a bracket of 20 % locates nothing a grid does not
MAX_PRECISION = 0.1
# Safety net of the bisection: 60 halvings take any bracket below double precision.
_MAX_BISECTIONS = 60
#: the state kept at the bracket's last value must stay for this many more holds (a slow passage is ~1/sqrt of the
#: distance to the fold: twice the hold resolves a quarter of the distance)
CONFIRM_HOLDS = 2.0
#: a failed confirmation doubles the hold and redoes the bisection, at most this many times
MAX_HOLD_DOUBLINGS = 3


# --------------------------------------------------------------------------- checks
def check_ramp_time(value) -> float:
    """A ramp time > 0 and finite (ValueError, one line).

    Parameters
    ----------
    value : float
        The ramp time (tau).

    Returns
    -------
    float
        ``value`` as a float.
    """
    return check_number("ramp time", value, positive=True)


def check_precision(value) -> float:
    """A relative precision in (0, :data:`MAX_PRECISION`) (ValueError, one line).

    Parameters
    ----------
    value : float
        The relative precision.

    Returns
    -------
    float
        ``value`` as a float.
    """
    v = check_number("precision", value, positive=True)
    if v >= MAX_PRECISION:
        raise ValueError(f"precision must be in (0, {MAX_PRECISION:g}) (relative to the parameter), got {v:g}")
    return v


# --------------------------------------------------------------------------- the ramp rule
def _mode_rate(stiffness: float | None, damping: float) -> float:
    """Slowest decay rate of x'' + damping x' + stiffness x = 0; stiffness None: a free phase, whose velocity
    relaxes at ``damping``."""
    if stiffness is None:
        return damping
    stiffness = max(0.0, stiffness)
    disc = damping * damping / 4.0 - stiffness
    return damping / 2.0 - math.sqrt(disc) if disc > 0 else damping / 2.0


def _finite(rec: dict, key: str, default: float) -> float:
    v = rec.get(key, math.nan) if rec else math.nan
    return float(v) if v is not None and math.isfinite(float(v)) else default


def relaxation_rate(params: Params, record: dict | None = None) -> float:
    """The slowest linear relaxation rate lambda of the state ``record`` at ``params`` (module docstring).

    Parameters
    ----------
    params : Params
        The parameters of the state.
    record : dict, optional
        Its :func:`hmfreduced.studies.record.point_record` (frequencies, R, w_1^F); without one, every phase is
        taken as precessing and R = 1.

    Returns
    -------
    float
        lambda > 0: the minimum over the Omega-set deviations (Eq. (15) (mea), stiffness Kbar R), oscillator 1
        (locked: stiffness F cos(eta) with sin(eta) = w_1^F / F, Eq. (18) (m1r1)) and the Omega-set's mean phase
        (locked: stiffness k cos(Phi), sin(Phi) = <gamma>/k, Eq. (19) (mnr1)).

    Examples
    --------
    >>> import hmfreduced as h
    >>> p = h.Params.from_Kbar(3, 1.0, 2.0, [0.2, 0.1, 0.3])
    >>> round(relaxation_rate(p), 3)          # the least damped deviation: gamma = 0.1, underdamped -> 0.05
    0.05
    """
    g = np.asarray(params.gamma, float)
    R = _finite(record, "R_mean", 1.0)
    rates = [min(_mode_rate(params.Kbar * R, float(gn)) for gn in g[1:])]
    f1 = _finite(record, "frequency_1", 0.0)
    fo = _finite(record, "frequency_omega", 0.0)
    kappa1 = None
    if abs(f1 - 1.0) < FREQ_JUMP and params.F > 0:
        sin_eta = min(1.0, abs(_finite(record, "w1_F", params.gamma1)) / params.F)
        kappa1 = params.F * math.sqrt(1.0 - sin_eta * sin_eta)
    rates.append(_mode_rate(kappa1, float(g[0])))
    kappa_o = None
    if abs(fo - 1.0) < FREQ_JUMP and params.k > 0:
        sin_phi = min(1.0, params.gamma_mean / params.k)
        kappa_o = params.k * math.sqrt(1.0 - sin_phi * sin_phi)
    rates.append(_mode_rate(kappa_o, params.gamma_mean))
    lam = min(rates)
    # a state exactly at a fold has lambda = 0: the cap of ramp_time applies; never divide by zero
    return max(lam, np.finfo(float).tiny)


def ramp_time(params: Params, record: dict | None, x_from: float, x_to: float, options: RunOptions, *,
              factor: float = 1.0) -> float:
    """The rule's ramp time from x_from to x_to for the state ``record`` at ``params`` (module docstring).

    Parameters
    ----------
    params : Params
        The parameters at x_from (where the state is).
    record : dict or None
        The state's record (:func:`relaxation_rate`).
    x_from, x_to : float
        The axis values.
    options : RunOptions
        The point's run options (the cap is :data:`RAMP_MAX_TRANSIENTS` of its transient).
    factor : float
        Multiplies the time (2: half the ramp rate, a check of quasi-staticity).

    Returns
    -------
    float
        ``T = factor x max(RAMP_MIN_RELAXATIONS, 2 |x_to - x_from| / (RAMP_STEP max(|x_from|, |x_to|))) / lambda``,
        at most factor x RAMP_MAX_TRANSIENTS transients (a transient counted as at least the default's floor of 50
        forcing periods, so that the cap is finite and positive even for a zero transient).
    """
    lam = relaxation_rate(params, record)
    scale = max(abs(x_from), abs(x_to))
    step = abs(x_to - x_from) / scale if scale > 0 else 0.0
    T = max(RAMP_MIN_RELAXATIONS, 2.0 * step / RAMP_STEP) / lam
    cap = RAMP_MAX_TRANSIENTS * max(options.resolve(params)[0], MIN_TRANSIENT)
    return factor * min(T, cap)


# --------------------------------------------------------------------------- signatures and departures
@dataclass(frozen=True)
class Signature:
    """What identifies a branch coarsely: mean frequencies of oscillator 1 and of the Omega-set's mean phase, R."""

    frequency_1: float
    frequency_omega: float
    R: float

    def differs(self, other: Signature) -> str | None:
        """How ``other`` left this branch ('oscillator 1 locks to the force', ...), or None if it did not.

        Parameters
        ----------
        other : Signature
            The signature of a later state.

        Returns
        -------
        str or None
            How it differs, checked in order: oscillator 1's frequency (beyond :data:`FREQ_JUMP`; locking to or slipping
            against the force, or a jump), the Omega-set's frequency (beyond :data:`FREQ_JUMP`), R (beyond
            :data:`R_JUMP`: collapses or recovers); None if by none of them.
        """
        d1 = other.frequency_1 - self.frequency_1
        if abs(d1) > FREQ_JUMP:
            if abs(other.frequency_1 - 1.0) < FREQ_JUMP:
                return "oscillator 1 locks to the force"
            if abs(self.frequency_1 - 1.0) < FREQ_JUMP:
                return "oscillator 1 slips against the force"
            return f"oscillator 1's frequency jumps by {d1:+.2g}"
        do = other.frequency_omega - self.frequency_omega
        if abs(do) > FREQ_JUMP:
            return f"the Omega-set's frequency jumps by {do:+.2g}"
        dR = other.R - self.R
        if abs(dR) > R_JUMP:
            return "R collapses" if dR < 0 else "R recovers"
        return None


def record_signature(rec: dict) -> Signature | None:
    """The :class:`Signature` of a point's stationary record (None for a failed point).

    Parameters
    ----------
    rec : dict
        A point's record (:func:`hmfreduced.studies.record.point_record`).

    Returns
    -------
    Signature or None
        Its 'frequency_1', 'frequency_omega' and 'R_min'; None if its regime is missing, 'failed' or empty.
    """
    if rec.get("regime") in (None, "failed", ""):
        return None
    return Signature(float(rec["frequency_1"]), float(rec["frequency_omega"]), float(rec["R_min"]))


def changed(rec_a: dict, rec_b: dict) -> str | None:
    """How the state of record ``rec_b`` differs coarsely from that of ``rec_a`` (None: the same branch, or either
    failed).

    Parameters
    ----------
    rec_a, rec_b : dict
        Two points' records.

    Returns
    -------
    str or None
        :meth:`Signature.differs` of their signatures (:func:`record_signature`).
    """
    a, b = record_signature(rec_a), record_signature(rec_b)
    return None if a is None or b is None else a.differs(b)


def strobe_times(t0: float, t1: float) -> np.ndarray:
    """Sample times t0 + 2 pi j in [t0, t1]: one per forcing period, at the force's phase of t0.

    Parameters
    ----------
    t0, t1 : float
        The interval (tau).

    Returns
    -------
    ndarray
        t0 + 2 pi j for j = 0, 1, ... while within [t0, t1].
    """
    n = int(math.floor((t1 - t0) / TWO_PI * (1 + 1e-12)))
    return t0 + TWO_PI * np.arange(n + 1)


def sample_signatures(theta: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, list]:
    """The :class:`Signature` of every window of SIGNATURE_PERIODS samples (sliding by one).

    Parameters
    ----------
    theta : ndarray, shape (n_t, N)
        Unwrapped phases at the stroboscopic times ``t``.
    t : ndarray, shape (n_t,)

    Returns
    -------
    t_end : ndarray
        End time of every window.
    signatures : list of Signature
    """
    M = SIGNATURE_PERIODS
    if t.size <= M:
        return np.zeros(0), []
    th1 = theta[:, 0]
    Th = theta[:, 1:].mean(axis=1)
    R = np.abs(np.exp(1j * theta[:, 1:]).mean(axis=1))
    dt = t[M:] - t[:-M]
    f1 = (th1[M:] - th1[:-M]) / dt
    fo = (Th[M:] - Th[:-M]) / dt
    Rw = np.minimum.reduce([R[i:i + t.size - M] for i in range(M + 1)])
    return t[M:], [Signature(float(a), float(b), float(c)) for a, b, c in zip(f1, fo, Rw)]


def departure(reference: Signature, theta: np.ndarray, t: np.ndarray) -> tuple[float, str] | None:
    """When the sampled state left the branch of ``reference``: (time, how), or None.

    The first window whose signature differs from the reference and is followed by PERSIST_WINDOWS - 1 more that
    differ; the time is that window's end (the state had left by then).

    Parameters
    ----------
    reference : Signature
        The branch's signature.
    theta : ndarray, shape (n_t, N)
        Unwrapped phases at the stroboscopic times ``t``.
    t : ndarray, shape (n_t,)
        The stroboscopic times.

    Returns
    -------
    (float, str) or None
        The end time of the first differing window and how it differs (:meth:`Signature.differs`); None if the state
        did not leave the branch (or the samples hold too few windows).
    """
    ends, sigs = sample_signatures(theta, t)
    run = 0
    for j, s in enumerate(sigs):
        how = reference.differs(s)
        run = run + 1 if how else 0
        if run == PERSIST_WINDOWS:
            first = j - PERSIST_WINDOWS + 1
            return float(ends[first]), reference.differs(sigs[first])
    return None


# --------------------------------------------------------------------------- locating
def _probe(p_from: Params, p_to: Params, start: State, T: float, hold: float, reference: Signature,
           options: RunOptions):
    """Ramp from p_from to p_to over T from ``start``, then hold; (left the branch, end State or None, tau run)."""
    t0 = float(start.t_end)
    t_end = t0 + T + hold
    model = full.model(p_to, schedule=Schedule(p_from, t0, T))
    _, y = start_state(model, options.replace(initial=start, t0=t0))
    N = p_to.N
    times = strobe_times(t0, t_end)
    theta = [np.asarray(start.theta_final, float)]
    h = float(getattr(start, "h_last", 0.0))
    t = t0
    k = 0
    while t < t_end:
        k += 1
        # chunks end half a period off the samples, so that no sample sits on the boundary of two runner calls
        b = min(t_end, t0 + k * _PROBE_CHUNK + 0.5 * TWO_PI)
        ends = sorted({b, *model.schedule.cuts(t, b)})
        inside = times[(times > t) & (times <= b)]
        pr = run_segments(model, [Segment(e, WINDOW_OFF, label="probe") for e in ends], t, y, options,
                          t_eval=inside, n_out=N, h0=h)
        theta.extend(pr.samples[:pr.n_samples])
        t, y, h = b, pr.y, float(pr.stats.get("h_last", h))
        done = times[:len(theta)]
        if departure(reference, np.array(theta), done) is not None:
            return True, None, t - t0
    state = State(t_end, model.name, np.array(y[:model.n_state]), np.asarray(model.phases(y), float).copy(),
                  np.asarray(model.velocities(y), float).copy(), p_to.to_dict(), options.method, h)
    return False, state, t_end - t0


def _bisect(base, axis, fixed, on, hi, reference, options, precision, ramp_factor, hold):
    """Bisection of [on value, hi] with probes holding ``hold``: (lo, hi, state at lo, probes, tau)."""
    lo, state, rec = on
    p_rec = point_params(base, **fixed, **{axis: lo})
    probes, tau = 0, 0.0
    while abs(hi - lo) > 2.0 * precision * abs(0.5 * (lo + hi)) and probes < _MAX_BISECTIONS:
        mid = 0.5 * (lo + hi)
        p_lo, p_mid = point_params(base, **fixed, **{axis: lo}), point_params(base, **fixed, **{axis: mid})
        T = ramp_time(p_rec, rec, lo, mid, options, factor=ramp_factor)
        left, end, spent = _probe(p_lo, p_mid, state, T, hold, reference, options)
        probes, tau = probes + 1, tau + spent
        if left:
            hi = mid
        else:
            lo, state = mid, end
    return lo, hi, state, probes, tau


def locate(base: Params, axis: str, fixed: dict, on: tuple, off: float, options: RunOptions, *,
           precision: float = DEFAULT_PRECISION, ramp_factor: float = 1.0, hold: float | None = None) -> dict:
    """Locate where the state leaves its branch along ``axis``, by bisection between ``on`` and ``off``.

    A state just beyond a fold leaves it only after a slow passage (longer the closer it is), so a probe that held
    too briefly would call "stays" what leaves later. The state kept at the final ``lo`` is therefore held for
    :data:`CONFIRM_HOLDS` more holds; if it leaves, ``lo`` was beyond the switching point: the bisection is redone
    below it with a doubled hold (at most :data:`MAX_HOLD_DOUBLINGS` times).

    Parameters
    ----------
    base : Params
    axis : str
        One of :data:`hmfreduced.studies.axes.RAMPABLE`.
    fixed : dict
        The other axes' values.
    on : (float, State, dict)
        A value where the state is stationary on its branch, that state and its record.
    off : float
        A value where it is known to have left (the event's value on a ramp; on either side of ``on``).
    options : RunOptions
        The run options (method, tolerances; the transient sets the hold).
    precision : float
        Target half-width of the bracket relative to the located value, in (0, MAX_PRECISION).
    ramp_factor : float
        Multiplies the probes' ramp times (:func:`ramp_time`).
    hold : float, optional
        How long a probe holds the midpoint after its ramp (default: the point transient).

    Returns
    -------
    dict
        'at' (the located value), 'precision' (``half-width / |at|``), 'bracket' [last value kept, first value left],
        'probes' (their number), 'tau' (time integrated), 'hold' (the probes' hold), 'confirmed' (the state at the
        bracket's first end stayed for CONFIRM_HOLDS more holds), 'bracketed' (the bracket's second end is off the
        branch: a probe left there; False when even a slow ramp to ``off`` keeps the state on its branch).
    """
    if axis not in RAMPABLE:
        raise ValueError(f"axis {axis} cannot ramp (choose from {', '.join(RAMPABLE)})")
    precision = check_precision(precision)
    x_on, _, rec = on
    reference = record_signature(rec)
    if reference is None:
        raise ValueError("locate needs the stationary record of the state on its branch")
    x_on, hi = float(x_on), float(off)
    hold = options.resolve(point_params(base, **fixed, **{axis: x_on}))[0] if hold is None else \
        check_number("hold", hold, positive=True)
    probes, tau = 0, 0.0
    for doubling in range(MAX_HOLD_DOUBLINGS + 1):
        lo, hi, state, n, spent = _bisect(base, axis, fixed, (x_on, on[1], rec), hi, reference, options, precision,
                                          ramp_factor, hold)
        p_lo = point_params(base, **fixed, **{axis: lo})
        left, kept, extra = _probe(p_lo, p_lo, state, 0.0, CONFIRM_HOLDS * hold, reference, options)
        probes, tau = probes + n + 1, tau + spent + extra
        if not left or lo == x_on or doubling == MAX_HOLD_DOUBLINGS:
            break
        hi, hold = lo, 2.0 * hold
    bracketed = True
    if hi == float(off) and not left:
        # no probe left the branch: check that the event's value itself is off it when reached slowly (a grid ramp
        # too fast would have knocked the state off before its switching point)
        p_hi, p_on = point_params(base, **fixed, **{axis: hi}), point_params(base, **fixed, **{axis: x_on})
        bracketed, _, extra = _probe(p_lo, p_hi, kept, ramp_time(p_on, rec, lo, hi, options, factor=ramp_factor),
                                     hold, reference, options)
        probes, tau = probes + 1, tau + extra
    at = 0.5 * (lo + hi)
    return {"at": at, "precision": abs(hi - lo) / 2.0 / abs(at) if at else math.inf, "bracket": [lo, hi],
            "probes": probes, "tau": tau, "hold": hold, "confirmed": not left, "bracketed": bool(bracketed)}
