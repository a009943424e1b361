"""Stationary time averages of the power terms, with error estimates.

The rates of Eq. (rate), w_n^X = < P_n^X(tau) >_tau, are averages of integrands that oscillate at
the forcing frequency with amplitudes (~Kbar, ~F) far above some of the rates themselves
(w_1^Omega ~ 1e-3 in regime 1b). A plain average over a window of length T errs by
~amplitude/T from the incomplete last period. We therefore use a smooth weighted ("tapered")
average

    <P>_g = int g(tau) P(tau) dtau,     int g dtau = 1,

with the C-infinity bump g(x) ~ exp(-1/(x(1-x))) on each sub-window, which vanishes with all its
derivatives at both ends. For a periodic or quasi-periodic integrand the error then falls faster
than any power of the window length (weighted Birkhoff averages; Das & Yorke, Nonlinearity 31,
2018): for an oscillation at frequency 0.97-2, ~1e-4 of its amplitude for a sub-window of 10
forcing periods, ~8e-7 for 20, ~5e-9 for 32 (see ``tests/test_averaging.py``).

The weighted integrals are integrated as extra ODE states next to the dynamics
(``d acc / dtau = g(tau) P(tau)``), so they are as accurate as the solver tolerance and no dense
trajectory is ever stored. The window is cut into ``n_sub`` consecutive sub-windows, each with its
own bump. The weight's own integral is accumulated too and each sub-window average is the ratio
int g P / int g, so that the integrator's quadrature error on the weight cancels (with the bare
normalisation, CVODE at rtol 1e-8 biases every average by ~2.5e-7 relative).

Error bars. Sub-window averages scatter (a residual transient, a non-periodic state), which their
standard error measures, but every sub-window also *leaks* the same fraction of the oscillating
integrands through its finite bump, a systematic error that is identical in every sub-window and so
invisible to their spread (on Fig. 3A's case at 32 periods per sub-window the leakage is 6e-6 of
w_1^Omega while the spread is 1.6e-8). We therefore accumulate a second taper, one bump over the
whole window, whose leakage is far smaller (it is as long as all the sub-windows together; the
leakage falls faster than any power of the length). The reported rate is the whole-window average;
its error is

    max(``|whole - mean of sub-windows|``, standard error of the sub-windows, drift between halves)

The first term bounds the sub-window leakage (and so, conservatively, the whole window's); the second
the scatter; the third a residual transient, which makes consecutive sub-windows drift together.
For the adaptive methods an integration floor INTEGRATION_FLOOR x rtol x (``|w^Omega_n| + |w^Gamma_n| +
|w^F_n|``) is added: the power terms are integrated to ~rtol of the powers they are made of, which
nearly cancel in a stationary state. Measured against tighter references, the integration error of
a rate was 0.14 (Fig. 3A, N = 100, rtol 1e-10) to 1.2 (N = 20, rtol 1e-12) times rtol x that
magnitude; the floor takes 4 (tests/test_error_bars.py: at 64 periods per sub-window the averaging
error is below this floor). rk4 has no tolerance, so its error bars exclude its truncation error (compare
with an adaptive method; bench/README.md).

Measured on Fig. 3A's case (N = 100, regime 1b; w_1^Omega = -5.922753e-4), relative error of the
sub-window mean against an independent reference, by forcing periods per sub-window: 13 % at 10,
2.9 % at 12, 0.46 % at 16, 1.4e-4 at 24, 1.1e-5 at 32, below 1e-8 at 64. The whole-window average
is far better at each length; the warning below 12 periods (``options.MIN_PERIODS_PER_SUB``) marks
where even the error bars become a large fraction of the smallest rates.

Accumulator layout (defined here; the integrands come from :func:`hmfreduced.model.kernels.full_rhs_block`, the
tapers' weights from :func:`hmfreduced.model.kernels.quadrature_weights`): after the
model's dynamical states, two blocks of 4N + 1 values, first with the sub-window taper, then with
the whole-window taper; each block holds int g P^Omega_n, int g P^Gamma_n, int g P^F_n,
int g theta_n' (n = 1..N, in that order) and int g.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["BUMP_NORM", "DEFAULT_PERIODS_PER_SUB", "DEFAULT_N_SUB", "KINDS", "RATES", "TERMS", "accumulator_size",
           "taper", "subwindow_statistics", "mean_and_error", "window_statistics"]

#: Integration error of a rate, in units of rtol x the magnitude of the powers it balances (measured
#: 0.14-1.2; see the module docstring).
INTEGRATION_FLOOR = 4.0

#: The named force terms of Eq. (7) (rate), w_n = w_n^Omega + w_n^Gamma + w_n^F: coupling to the Omega-set,
#: friction, and the drive (oscillator 1) or the coupling to oscillator 1 (n >= 2). The one list of them.
KINDS = ("Omega", "Gamma", "F")
#: The rates' names in code, JSON, CSV and tables.
RATES = tuple(f"w_{kind}" for kind in KINDS)
#: The averaged quantities of one accumulator block, in layout order (each of N values).
TERMS = RATES + ("frequency",)
#: Sub-windows of the averaging window (for the error estimate) and forcing periods in each, by default.
DEFAULT_N_SUB = 8
DEFAULT_PERIODS_PER_SUB = 32


def accumulator_size(N: int) -> int:
    """Number of accumulator states for N oscillators: two tapers x (4N + 1).

    Parameters
    ----------
    N : int

    Returns
    -------
    int
    """
    return 2 * (len(TERMS) * N + 1)

# int_0^1 exp(-1/(x(1-x))) dx, computed once with scipy.integrate.quad (abs. error < 1e-15);
# tests/test_averaging.py recomputes it.
BUMP_NORM = 0.007029858406609657

@numba.njit(cache=True)
def taper(tau, tau0, sub_len, n_sub):
    """Normalised bump weight g(tau) of the sub-window that contains tau.

    The window [tau0, tau0 + n_sub*sub_len) is cut into n_sub sub-windows of length sub_len; on
    each, g integrates to 1. Outside the window g = 0.

    Parameters
    ----------
    tau : float
    tau0 : float
        Start of the window.
    sub_len : float
        Length of a sub-window.
    n_sub : int
        Number of sub-windows.

    Returns
    -------
    float
    """
    x = (tau - tau0) / sub_len
    if x <= 0.0 or x >= n_sub:
        return 0.0
    x = x - math.floor(x)
    if x <= 0.0 or x >= 1.0:
        return 0.0
    return math.exp(-1.0 / (x * (1.0 - x))) / (BUMP_NORM * sub_len)


def subwindow_statistics(boundary_values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sub-window averages, their mean and standard error.

    Parameters
    ----------
    boundary_values : ndarray, shape (n_sub + 1, m + 1)
        The accumulated weighted integrals at the n_sub + 1 sub-window boundaries; the last column
        is the accumulated weight itself, int g dtau.

    Returns
    -------
    sub : ndarray, shape (n_sub, m)
        Average over each sub-window (difference of consecutive boundary values).
    mean : ndarray, shape (m,)
        Mean of the sub-window averages (the reported value).
    err : ndarray, shape (m,)
        max(standard error std(ddof=1)/sqrt(n_sub), ``|mean(second half) - mean(first half)|``);
        NaN if n_sub < 2.
    """
    b = np.asarray(boundary_values, dtype=float)
    d = np.diff(b, axis=0)
    if np.any(d[:, -1] <= 0):
        raise ValueError("a sub-window accumulated no weight")
    sub = d[:, :-1] / d[:, -1:]
    mean, err = mean_and_error(sub)
    return sub, mean, err


def mean_and_error(sub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean of sub-window averages and its error estimate.

    Parameters
    ----------
    sub : ndarray, shape (n_sub, m)

    Returns
    -------
    mean : ndarray, shape (m,)
    err : ndarray, shape (m,)
        max(standard error std(ddof=1)/sqrt(n_sub), ``|mean(second half) - mean(first half)|``); NaN if n_sub < 2.
    """
    n_sub = sub.shape[0]
    mean = sub.mean(axis=0)
    if n_sub < 2:
        return mean, np.full(mean.shape, np.nan)
    half = n_sub // 2
    drift = np.abs(sub[n_sub - half:].mean(axis=0) - sub[:half].mean(axis=0))
    return mean, np.maximum(sub.std(axis=0, ddof=1) / math.sqrt(n_sub), drift)


def window_statistics(boundary_values: np.ndarray, final_whole: np.ndarray, rtol: float = 0.0,
                      power_scale: np.ndarray | None = None) -> dict:
    """Rates and honest error bars from the accumulators (see the module docstring).

    Parameters
    ----------
    boundary_values : ndarray, shape (n_sub + 1, m + 1)
        The sub-window-taper block at the n_sub + 1 sub-window boundaries (last column: int g).
    final_whole : ndarray, shape (m + 1,)
        The whole-window-taper block at the end of the window (its start value is 0).
    rtol, power_scale : float, ndarray (m,)
        Integration floor rtol x power_scale added to the error (0: none).

    Returns
    -------
    dict with 'value' (m,) the whole-window averages, 'err' (m,) their error estimate, 'sub'
    (n_sub, m) the sub-window averages, 'sub_mean' (m,), 'leakage' (m,) = ``|value - sub_mean|``,
    'spread' (m,) = the standard-error/drift estimate of the sub-window mean.
    """
    sub, sub_mean, spread = subwindow_statistics(boundary_values)
    w = np.asarray(final_whole, dtype=float)
    if not w[-1] > 0:
        raise ValueError("the averaging window accumulated no weight")
    value = w[:-1] / w[-1]
    leakage = np.abs(value - sub_mean)
    err = np.maximum(leakage, spread)
    if rtol and power_scale is not None:
        err = err + INTEGRATION_FLOOR * rtol * np.asarray(power_scale, dtype=float)
    return {"value": value, "err": err, "sub": sub, "sub_mean": sub_mean, "leakage": leakage, "spread": spread}
