"""Measurements on a run's trajectory: the amplitudes and frequencies of the regime it is in.

The closed forms predict the amplitudes of their ansatz -- A of Theta (Eqs. (24)/(25) (anz1)/(A1b), (32) (A2)), a_1
of theta_1 (Eq. (31)), the mean and the oscillation of eta = tau - theta_1 (Eq. (27) (etar1b)), the precession
frequency nu (Eqs. (26) (nu1b), (33) (nu2)), the deviations eps_n (Eqs. (22) (epsr1a), (28) (eps1b)); this measures
them on the last periods of a run by a least-squares fit of c0 + c1 tau + a cos(w tau) + b sin(w tau) (+ the second
harmonic) with w = 1 - nu, the frequency of the state in the frame of the force.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.full import order_parameter

__all__ = ["measure_amplitudes", "fit_t_eval", "FIT_PERIODS", "FIT_SAMPLES", "FIT_N"]

TWO_PI = 2 * math.pi
#: periods at the end of the window sampled for amplitude fits, and samples per period
FIT_PERIODS = 6
FIT_SAMPLES = 64
#: the number of samples of :func:`fit_t_eval`
FIT_N = FIT_PERIODS * FIT_SAMPLES + 1


def fit_t_eval(t_end: float, t_start: float = -np.inf) -> np.ndarray:
    """Trajectory sample times over the last FIT_PERIODS periods before ``t_end`` (for :func:`measure_amplitudes`).

    Parameters
    ----------
    t_end : float
        End of the run.
    t_start : float, optional
        Start of the run: a run shorter than FIT_PERIODS periods is sampled over all of it (the fit then spans
        fewer periods).

    Returns
    -------
    ndarray
        FIT_PERIODS x FIT_SAMPLES + 1 equally spaced times ending at t_end.
    """
    return np.linspace(max(t_end - FIT_PERIODS * TWO_PI, t_start), t_end, FIT_N)


def _fit_amplitudes(t, X, w):
    """Amplitude of the harmonic at angular frequency w in each column of X (shape (n_t, m)), fitted
    with mean, linear trend and second harmonic; returns amplitudes (m,) and means (m,)."""
    cols = np.column_stack([np.ones_like(t), t - t.mean(), np.cos(w * t), np.sin(w * t),
                            np.cos(2 * w * t), np.sin(2 * w * t)])
    coef, *_ = np.linalg.lstsq(cols, X, rcond=None)
    return np.hypot(coef[2], coef[3]), coef[0]


def _fit_amplitude(t, x, w):
    """:func:`_fit_amplitudes` for one series x(t): (amplitude, mean) as floats."""
    amp, mean = _fit_amplitudes(t, np.asarray(x)[:, None], w)
    return float(amp[0]), float(mean[0])


def measure_amplitudes(run, regime: str) -> dict:
    """Amplitudes and frequencies of ``regime`` measured on the run's trajectory samples (module docstring).

    Parameters
    ----------
    run : Run
        With trajectory samples over the last periods (``t_eval=fit_t_eval(t_end)``).
    regime : {'1a', '1b', '2'}

    Returns
    -------
    dict
        Where the regime defines them: 'nu' (mean frequency of the Omega-set), 'eta' (mean of tau - theta_1),
        'eta_amp', 'Phi' (1a: the Omega-set's lag), 'A' (amplitude of Theta), 'a1' (amplitude of theta_1), 'r'
        ((A/a_1)^2), 'eps' (per-oscillator amplitude (1b, 2) or value (1a) of eps_n, shape (N-1,)).
    """
    t, th = run.t, run.theta
    if t.size < 8:
        raise ValueError("the run holds no trajectory samples: pass t_eval over the last periods")
    nu = float(np.mean(run.frequency[1:]))
    w = 1.0 - nu
    R, Theta = order_parameter(th)
    Theta = np.unwrap(Theta)
    # keep Theta on the branch of the mean phase
    Theta += TWO_PI * np.round((th[:, 1:].mean(axis=1) - Theta).mean() / TWO_PI)
    eps = th[:, 1:] - Theta[:, None]
    eta_series = t - th[:, 0]
    out = {"nu": nu}
    if regime == "1a":
        out["eta"] = float(np.mean(eta_series))
        out["Phi"] = float(np.mean(t - Theta))
        out["eps"] = eps.mean(axis=0)
        return out
    A, _ = _fit_amplitude(t, Theta - nu * t, w)
    out["A"] = A
    amp, _ = _fit_amplitudes(t, eps, w)
    out["eps"] = amp
    if regime == "1b":
        a, m = _fit_amplitude(t, eta_series, w)
        out["eta"] = m
        out["eta_amp"] = a
    else:
        a1, _ = _fit_amplitude(t, th[:, 0] - nu * t, w)
        out["a1"] = a1
        out["r"] = (A / a1) ** 2 if a1 > 0 else float("nan")
    return out
