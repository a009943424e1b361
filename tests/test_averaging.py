import math

import numpy as np
import pytest
from scipy.integrate import quad

from hmfreduced.averaging import BUMP_NORM, subwindow_statistics, taper


def bump(x):
    return math.exp(-1.0 / (x * (1.0 - x))) if 0.0 < x < 1.0 else 0.0


def test_bump_norm():
    assert quad(bump, 0, 1, epsabs=1e-16, limit=200)[0] == pytest.approx(BUMP_NORM, rel=1e-12)


def test_taper_integrates_to_one_per_subwindow():
    tau0, L, n = 10.0, 7.0, 3
    for s in range(n):
        val = quad(lambda t: taper(t, tau0, L, n), tau0 + s * L, tau0 + (s + 1) * L, epsabs=1e-14, limit=200)[0]
        assert val == pytest.approx(1.0, rel=1e-10)
    assert taper(tau0 - 1.0, tau0, L, n) == 0.0 and taper(tau0 + n * L + 1.0, tau0, L, n) == 0.0


@pytest.mark.parametrize("periods, bound", [(10, 2e-4), (20, 1.5e-6), (32, 1e-8)])
def test_tapered_average_of_oscillation_is_tiny(periods, bound):
    """The averaging module's claim: a unit-amplitude oscillation averages to ~0 at these levels."""
    L = periods * 2 * np.pi
    t = np.linspace(0.0, L, 400 * periods + 1)
    g = np.array([taper(s, 0.0, L, 1) for s in t])
    dt = t[1] - t[0]
    assert g.sum() * dt == pytest.approx(1.0, rel=1e-12)   # trapezoid is spectral for the bump
    worst = 0.0
    for phase in np.linspace(0, np.pi, 7):
        for omega in (1.0, 0.97, 2.0):
            worst = max(worst, abs(np.sum(g * np.cos(omega * t + phase)) * dt))
    assert worst < bound


def test_subwindow_statistics_ratio_and_error():
    # boundary values of two quantities and the weight; weight of sub-window 2 is 2
    b = np.array([[0.0, 0.0, 0.0], [1.0, 3.0, 1.0], [3.0, 6.0, 3.0], [4.0, 10.0, 4.0]])
    sub, mean, err = subwindow_statistics(b)
    assert np.allclose(sub, [[1, 3], [1, 1.5], [1, 4]])
    assert np.allclose(mean, [1, 8.5 / 3])
    assert err[0] == 0.0 and err[1] == pytest.approx(max(np.std([3, 1.5, 4], ddof=1) / np.sqrt(3), 1.0))
