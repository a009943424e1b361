"""Error bars that cover the truth: the reported averaging error of each rate against an independent
reference, over sub-window lengths from 10 to 64 forcing periods (Fig. 3A's damping law, regime 1b).

The reference is a bump-weighted trapezoid average over 300 forcing periods of the power terms
recomputed from dense trajectory samples (independent of the accumulators). The runs use rtol 1e-12; the
reference uses rtol 1e-13, and its own error is taken as its change from rtol 1e-12 (it is the limit
at 64 periods per sub-window, where the averaging error is ~1e-11 relative).
"""
import warnings

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.averaging import taper

TWO_PI = 2 * np.pi
TIGHT = dict(rtol=1e-12, atol=1e-14)


def _powers(p, t, th, v):
    """P_n^Omega, P_n^Gamma, P_n^F from samples (tau, oscillator), Eqs. (mot1)/(motn)."""
    Z = np.exp(1j * th[:, 1:]).mean(axis=1)
    S, C = Z.imag[:, None], Z.real[:, None]
    fO = p.Kbar * (S * np.cos(th) - C * np.sin(th))
    fF = p.k * np.sin(th[:, :1] - th)
    fF[:, 0] = p.F * np.sin(t - th[:, 0])
    return {"w_Omega": fO * v, "w_Gamma": -p.gamma * v * v, "w_F": fF * v}


@pytest.fixture(scope="module")
def stationary():
    N = 20
    g = h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22)
    p = h.Params.from_Kbar(N, 0.8, 100.0, g)
    base = h.simulate(p, transient=1500.0 - 2 * 12 * TWO_PI, window=2 * 12 * TWO_PI, n_sub=2, **TIGHT)
    assert h.classify(base).regime == "1b"
    P = 300
    t = base.t_end + np.linspace(0.0, P * TWO_PI, P * 64 + 1)
    g_w = np.array([taper(s, t[0], t[-1] - t[0], 1) for s in t])
    refs = []
    for rtol in (1e-13, 1e-12):
        r = h.simulate(p, initial=base, transient=0.0, window=P * TWO_PI, n_sub=2, t_eval=t, rtol=rtol,
                       atol=rtol * 1e-2)
        refs.append({k: (g_w[:, None] * P_).sum(axis=0) / g_w.sum()
                     for k, P_ in _powers(p, t, r.theta, r.dtheta).items()})
    # the reference's own error (dense-output interpolation of the unwrapped phases dominates it):
    # bounded by its change from rtol 1e-12 to 1e-13
    ref_err = {k: np.abs(refs[0][k] - refs[1][k]) for k in refs[0]}
    return p, base, refs[0], ref_err


@pytest.mark.parametrize("periods", [10, 16, 32, 64])
def test_reported_error_covers_true_error(stationary, periods):
    p, base, ref, ref_err = stationary
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # 10 periods: the short-sub-window warning
        run = h.simulate(p, initial=base, transient=0.0, window=4 * periods * TWO_PI, n_sub=4, **TIGHT)
    for k in ("w_Omega", "w_Gamma", "w_F"):
        true = np.abs(getattr(run, k) - ref[k])
        reported = getattr(run, k + "_err") + ref_err[k]
        # oscillator 1 individually; the Omega-set per oscillator, on the scale of its rates
        assert true[0] <= reported[0], (k, periods, true[0], reported[0])
        scale = np.sqrt(np.mean(ref[k][1:] ** 2))
        assert np.all(true[1:] <= reported[1:] + 1e-9 * scale), (k, periods, np.max(true[1:] - reported[1:]))


def test_sub_window_spread_alone_misses_the_leakage(stationary):
    """The reason for the whole-window taper: at 16 periods the sub-window scatter is far below the
    leakage, which the mean of the sub-windows carries in full."""
    p, base, ref, _ = stationary
    run = h.simulate(p, initial=base, transient=0.0, window=4 * 16 * TWO_PI, n_sub=4, **TIGHT)
    sub = run.sub["w_Omega"][:, 0]
    spread = sub.std(ddof=1) / 2
    assert abs(sub.mean() - ref["w_Omega"][0]) > 3 * spread
    assert abs(run.w_Omega[0] - ref["w_Omega"][0]) < abs(sub.mean() - ref["w_Omega"][0]) / 10
