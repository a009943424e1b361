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

The rate is the mean of the sub-window averages. Its error estimate is their standard error,
``std(ddof=1)/sqrt(n_sub)``, or, if larger, the difference between the means of the window's
second and first halves: a residual transient makes consecutive sub-windows drift together, which
the standard error of independent samples underestimates. For a stationary (periodic) state both
measure the residual averaging error. The estimate does not include the integration error, which
the tolerance studies measure.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["BUMP_NORM", "DEFAULT_PERIODS_PER_SUB", "DEFAULT_N_SUB", "taper", "subwindow_statistics",
           "mean_and_error"]

# int_0^1 exp(-1/(x(1-x))) dx, computed once with scipy.integrate.quad (abs. error < 1e-15);
# tests/test_averaging.py recomputes it.
BUMP_NORM = 0.007029858406609657

# 32 forcing periods per sub-window puts the truncation error of a sub-window average below
# ~5e-9 of the integrand's oscillation amplitude (tests/test_averaging.py).
DEFAULT_PERIODS_PER_SUB = 32
# Eight sub-windows: enough for a spread, short enough for each to hold 32 periods in ~1600 tau.
DEFAULT_N_SUB = 8


@numba.njit(cache=True)
def taper(tau, tau0, sub_len, n_sub):
    """Normalised bump weight g(tau) of the sub-window that contains tau.

    The window [tau0, tau0 + n_sub*sub_len) is cut into n_sub sub-windows of length sub_len; on
    each, g integrates to 1. Outside the window g = 0.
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
        max(standard error std(ddof=1)/sqrt(n_sub), |mean(second half) - mean(first half)|);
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
    """Mean of sub-window averages ``sub`` (shape (n_sub, m)) and its error estimate.

    err = max(standard error std(ddof=1)/sqrt(n_sub), |mean(second half) - mean(first half)|);
    NaN if n_sub < 2.
    """
    n_sub = sub.shape[0]
    mean = sub.mean(axis=0)
    if n_sub < 2:
        return mean, np.full(mean.shape, np.nan)
    half = n_sub // 2
    drift = np.abs(sub[n_sub - half:].mean(axis=0) - sub[:half].mean(axis=0))
    return mean, np.maximum(sub.std(axis=0, ddof=1) / math.sqrt(n_sub), drift)
