"""Compiled kernels shared by every model: the named force terms, their powers and the accumulators.

The force on oscillator n of Eqs. (mot1)/(motn) is the sum of three named terms, whose powers are the
three contributions of Eq. (rate), w_n = w_n^Omega + w_n^Gamma + w_n^F:

* ``Omega``: coupling to the Omega-set, Kbar R sin(Theta - theta_n), with
  R exp(i Theta) = (1/(N-1)) sum_{n>=2} exp(i theta_n)                                     (Z);
* ``Gamma``: friction, -gamma_n theta_n';
* ``F``: the drive F sin(tau - theta_1) on oscillator 1; for n >= 2 the coupling to oscillator 1,
  k sin(theta_1 - theta_n), through which the drive reaches the Omega-set.

:func:`force_terms` evaluates them in O(N) (the mean field expanded with the angle-difference
identity: one sin and one cos per oscillator). The full model's right-hand side, the reduced models'
power integrands (on the reconstructed phases) and :func:`accumulate` all call it, so the rates come
from the same code that drives the dynamics. The accumulator layout is :mod:`hmfreduced.averaging`'s.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .averaging import taper

__all__ = ["force_terms", "accumulate", "force_amplitude", "check_switch"]


@numba.njit(cache=True)
def force_terms(tau, theta, p, gamma, Kbar, k, F, fO, fG, fF, sn, cn):
    """Fill fO, fG, fF (shape (N,)) with the three force terms; sn, cn are work arrays of shape (N,).

    theta, p : phases and velocities, shape (N,), index 0 = oscillator 1.
    """
    N = theta.shape[0]
    C = 0.0
    S = 0.0
    for n in range(N):
        sn[n] = np.sin(theta[n])
        cn[n] = np.cos(theta[n])
    for n in range(1, N):
        C += cn[n]
        S += sn[n]
    C /= N - 1
    S /= N - 1
    # Kbar R sin(Theta - theta_n) = Kbar (R sin Theta cos theta_n - R cos Theta sin theta_n)
    for n in range(N):
        fO[n] = Kbar * (S * cn[n] - C * sn[n])
        fG[n] = -gamma[n] * p[n]
    fF[0] = F * np.sin(tau - theta[0])
    s1 = sn[0]
    c1 = cn[0]
    for n in range(1, N):
        fF[n] = k * (s1 * cn[n] - c1 * sn[n])


@numba.njit(cache=True)
def accumulate(tau, p, fO, fG, fF, ydot, offset, tau0, sub_len, n_sub):
    """Accumulator derivatives at ydot[offset:], in the layout of :mod:`hmfreduced.averaging`.

    Two blocks of 4N + 1: g P^Omega, g P^Gamma, g P^F, g theta' (each (N,)) and g itself, first with
    the sub-window taper g_s (n_sub bumps of length sub_len from tau0), then with the whole-window
    taper g_w (one bump over [tau0, tau0 + n_sub sub_len]).
    """
    N = p.shape[0]
    B = 4 * N + 1
    gs = taper(tau, tau0, sub_len, n_sub)
    gw = taper(tau, tau0, sub_len * n_sub, 1)
    for n in range(N):
        pO = fO[n] * p[n]
        pG = fG[n] * p[n]
        pF = fF[n] * p[n]
        ydot[offset + n] = gs * pO
        ydot[offset + N + n] = gs * pG
        ydot[offset + 2 * N + n] = gs * pF
        ydot[offset + 3 * N + n] = gs * p[n]
        ydot[offset + B + n] = gw * pO
        ydot[offset + B + N + n] = gw * pG
        ydot[offset + B + 2 * N + n] = gw * pF
        ydot[offset + B + 3 * N + n] = gw * p[n]
    ydot[offset + 4 * N] = gs
    ydot[offset + B + 4 * N] = gw


# ------------------------------------------------------------------ switched force (ring-down)
@numba.njit(cache=True)
def force_amplitude(tau, F, tau_off, ramp):
    """The force amplitude F(tau): F before tau_off, 0 from tau_off + ramp on.

    ramp = 0 switches abruptly (F(tau_off) = 0); ramp > 0 lowers F over [tau_off, tau_off + ramp]
    along the C-infinity step S(x) = e^{-1/(1-x)} / (e^{-1/x} + e^{-1/(1-x)}), x = (tau - tau_off)/ramp,
    so that an adaptive solver sees a smooth right-hand side. tau_off = inf: a constant force.
    """
    if tau < tau_off:
        return F
    if ramp <= 0.0 or tau >= tau_off + ramp:
        return 0.0
    x = (tau - tau_off) / ramp
    if x <= 0.0:
        return F
    a = math.exp(-1.0 / x)
    b = math.exp(-1.0 / (1.0 - x))
    return F * b / (a + b)


def check_switch(tau_off, ramp) -> tuple[float, float]:
    """(tau_off, ramp) as floats, or ValueError with one line (tau_off may be inf: never switched)."""
    try:
        t_off, r = float(tau_off), float(ramp)
    except (TypeError, ValueError):
        raise ValueError(f"tau_off and ramp must be real numbers, got {tau_off!r}, {ramp!r}") from None
    if math.isnan(t_off) or t_off == -math.inf:
        raise ValueError(f"tau_off must be a real number or inf, got {tau_off!r}")
    if not math.isfinite(r) or r < 0:
        raise ValueError(f"ramp must be finite and >= 0, got {ramp!r}")
    return t_off, r
