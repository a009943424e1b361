"""The run length read from the state (RunOptions(error_target=...), solve.integrate's module docstring).

An early-stopped run must give the rates of a long run within their error bars: at the paper's panel of each
regime (1a, 1b, 2) and near the locked state's fold at Kbar = 0.1 (the lower edge of the hysteresis loop of
docs/findings.md, where the relaxation is slow). The long run is the fixed run with four times the default
transient: independent of the stopping rule.
"""

import dataclasses

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.cases import regime_case
from hmfreduced.solve.integrate import ADAPTIVE_SLOW_DRIFT, _stationary
from hmfreduced.solve.options import default_transient

TARGET = 1e-3
RATES = ("w_Omega", "w_Gamma", "w_F")
N = 10


def _assert_agree(short, long):
    for name in RATES:
        a, b = getattr(short, name), getattr(long, name)
        ea, eb = getattr(short, name + "_err"), getattr(long, name + "_err")
        assert np.all(np.abs(a - b) <= ea + eb), (name, a - b, ea + eb)
    assert np.all(np.abs(short.frequency - long.frequency) <= short.frequency_err + long.frequency_err)


def _long(p, initial="rest"):
    return h.simulate(p, h.RunOptions(transient=4 * default_transient(p), initial=initial))


@pytest.mark.parametrize("regime", ["1a", "1b", "2"])
def test_early_stop_agrees_with_a_long_run(regime):
    p = dataclasses.replace(regime_case(regime), N=N).params()
    short = h.simulate(p, h.RunOptions(error_target=TARGET))
    long = _long(p)
    assert h.classify(short).regime == h.classify(long).regime == regime
    assert short.settings["stationary"]
    # it did stop early: shorter than the fixed run's transient + window
    fixed_T, fixed_W = h.RunOptions().resolve(p)
    assert short.settings["transient"] + short.settings["window"] < fixed_T + fixed_W
    _assert_agree(short, long)
    # the error bars meet the target on oscillator 1's rates
    for name in RATES:
        assert getattr(short, name + "_err")[0] <= TARGET * abs(getattr(short, name)[0])


def test_near_the_locked_fold():
    """The locked state of oscillator 1 just above its fold (F = 0.2217 at N = 100) relaxes slowly: the early
    stop must not come before it settles (frequency 1, rates of a long run)."""
    g = h.draw_gamma(20, 0.2, 0.05, seed=1, gamma1=0.22)
    state = None
    for F in (1.5, 0.6, 0.3, 0.24, 0.228):      # down the locked branch, a short run per step
        state = h.simulate(h.Params.from_Kbar(20, 0.1, F, g), h.RunOptions(
            transient=400.0, window=4 * 12 * 2 * np.pi, n_sub=4, initial=state if state is not None else "rest"))
    assert abs(state.frequency[0] - 1.0) < 1e-6, "not on the locked branch"
    p = h.Params.from_Kbar(20, 0.1, 0.2235, g)
    short = h.simulate(p, h.RunOptions(error_target=TARGET, initial=state))
    long = _long(p, initial=state)
    assert abs(long.frequency[0] - 1.0) < 1e-6
    _assert_agree(short, long)


def test_stationarity_criterion():
    """An exponential relaxation is stationary once its extrapolated rest is within the target; a steady drift
    is not, unless it is below ADAPTIVE_SLOW_DRIFT of the target per block."""
    tol = np.array([1.0])
    ok, rest = _stationary(np.array([0.5]), np.array([0.6]), tol)        # q = 0.83: rest 2.5 > tol
    assert not ok and rest[0] == pytest.approx(0.5 * (0.5 / 0.6) / (1 - 0.5 / 0.6))
    assert _stationary(np.array([0.1]), np.array([0.5]), tol)[0]           # q = 0.2: rest 0.025
    assert not _stationary(np.array([0.5]), np.array([0.5]), tol)[0]       # steady drift
    assert _stationary(np.array([0.9 * ADAPTIVE_SLOW_DRIFT]), np.array([0.9 * ADAPTIVE_SLOW_DRIFT]), tol)[0]
    assert not _stationary(np.array([1.5]), np.array([3.0]), tol)[0]       # larger than the target


@pytest.mark.parametrize("kw, match", [
    ({"error_target": 0.0}, "error_target"),
    ({"error_target": 0.5}, r"error_target must be in \(0, 0.1\)"),
    ({"error_target": 1e-3, "window": 100.0}, "drop window"),
    ({"error_target": 1e-3, "checkpoint": "/tmp/x.npz"}, "drop checkpoint"),
])
def test_bad_error_target(kw, match):
    with pytest.raises(ValueError, match=match):
        h.RunOptions(**kw)
