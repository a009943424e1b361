"""The ring-down closed forms (derivations/ringdown.py -> hmfreduced/_generated/ringdown.py) against numerics.

Each closed form is checked against an independent integration (scipy.integrate.solve_ivp, DOP853)
of the F = 0 equations written out here, not with the package's kernels: the two-body problem
(m1a)/(mna), the pendulum phi'' = -K sin phi (- gamma phi'), the deviation equation (mea). Tolerances
are stated by the order the closed form keeps (an O(d^2) truncation is tested against a bound
~ d^4, a weak-damping result against ~ gamma/sqrt(K)).
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hmfreduced._generated import ringdown as g

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

RTOL, ATOL = 1e-11, 1e-13


def two_body(N, Kbar, gamma1, gmean):
    """(m1a)/(mna) at F = 0, state [theta_1, Theta, theta_1', Theta']."""
    k = Kbar / (N - 1)

    def f(t, y):
        th1, Th, v1, V = y
        return [v1, V, Kbar * np.sin(Th - th1) - gamma1 * v1, -gmean * V + k * np.sin(th1 - Th)]
    return f, k


# ----------------------------------------------------------------------------------- (a) linear
@pytest.mark.parametrize("N,Kbar,gamma1,gmean", [(100, 10.0, 0.22, 0.2), (100, 0.8, 10.0, 0.2), (20, 3.0, 1.6, 2.0)])
def test_characteristic_polynomial_gives_the_jacobian_spectrum(N, Kbar, gamma1, gmean):
    k = Kbar / (N - 1)
    # Jacobian of (m1a)/(mna) at phi = 0, written by hand (state theta_1, Theta, theta_1', Theta')
    Jm = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-Kbar, Kbar, -gamma1, 0], [k, -k, 0, -gmean]])
    ev = np.sort_complex(np.linalg.eigvals(Jm))
    roots = np.roots(g.char_poly_coeffs(N, Kbar, k, gamma1, gmean))
    ev = ev[np.abs(ev) > 1e-9]  # the phase-shift zero mode
    assert np.allclose(np.sort_complex(roots), ev, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("dg", [0.02, 0.1, 0.3])
def test_rigid_rate_and_relative_mode_to_second_order_in_d(dg):
    N, Kbar, gmean = 100, 10.0, 0.2
    gamma1 = gmean + dg
    k = Kbar / (N - 1)
    roots = np.roots(g.char_poly_coeffs(N, Kbar, k, gamma1, gmean))
    rigid = roots[np.abs(roots.imag) < 1e-12].real
    assert rigid.size == 1
    exact = -rigid[0]
    # rigid_rate keeps O(d^2): the remainder is O(d^4) relative to gamma_bar
    gb = g.gamma_bar(N, gamma1, gmean)
    assert abs(g.rigid_rate(N, Kbar, k, gamma1, gmean) - exact) < 10 * dg**4 * gb / Kbar**2 + 1e-14
    assert abs(gb - exact) > abs(g.rigid_rate(N, Kbar, k, gamma1, gmean) - exact)
    # relative pair: frequency and decay at d -> 0, error O(d^2 / N)
    pair = roots[roots.imag > 0][0]
    assert abs(pair.imag - g.relative_frequency(N, Kbar, k, gamma1, gmean)) < 10 * dg**2 / N
    assert abs(-pair.real - g.relative_decay(N, gamma1, gmean)) < 10 * dg**2 / N


def test_rigid_rotation_decays_at_gamma_bar_in_the_two_body_integration():
    N, Kbar, gamma1, gmean = 100, 10.0, 0.22, 0.2
    f, k = two_body(N, Kbar, gamma1, gmean)
    t = np.linspace(0, 20, 201)
    sol = solve_ivp(f, (0, 20), [0.0, 0.0, 1.0, 1.0], method="DOP853", rtol=RTOL, atol=ATOL, t_eval=t)
    X = (sol.y[2] + (N - 1) * sol.y[3]) / N
    rate = -np.polyfit(t[50:], np.log(X[50:]), 1)[0]
    # measured against the O(d^2) closed form; the O(d^0) gamma_bar differs by ~4e-8 here
    assert rate == pytest.approx(g.rigid_rate(N, Kbar, k, gamma1, gmean), rel=1e-6)


def test_deviation_mode_frequency_and_decay():
    Kbar, gn = 10.0, 0.35
    sol = solve_ivp(lambda t, y: [y[1], -Kbar * y[0] - gn * y[1]], (0, 40), [1.0, 0.0], method="DOP853",
                    rtol=RTOL, atol=ATOL, dense_output=True)
    t = np.linspace(0, 40, 400001)
    x = sol.sol(t)[0]
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tc = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    w = 2 * np.pi / np.mean(np.diff(tc))
    assert w == pytest.approx(g.deviation_frequency(Kbar, gn), rel=1e-6)
    # envelope: the values at successive upward crossings' quarter periods decay at gamma_n/2
    peaks = sol.sol(tc + np.pi / (2 * w))[0]
    rate = -np.polyfit(tc, np.log(np.abs(peaks)), 1)[0]
    assert rate == pytest.approx(g.deviation_decay(gn), rel=1e-6)


# --------------------------------------------------------------------------------- (b) backbone
def _period(Kr, a0, gamma=0.0, t_max=None):
    """Times of the successive maxima of phi (phi' crosses zero downwards) of phi'' = -K sin phi - gamma phi'."""
    ev = lambda t, y: y[1]
    ev.direction = -1
    T0 = 2 * np.pi / np.sqrt(Kr)
    sol = solve_ivp(lambda t, y: [y[1], -Kr * np.sin(y[0]) - gamma * y[1]], (0, t_max or 40 * T0), [a0, 0.0],
                    method="DOP853", rtol=RTOL, atol=ATOL, events=ev)
    return sol.t_events[0], sol.y_events[0][:, 0]


@pytest.mark.parametrize("a0", [0.3, 1.0, 2.0, 3.0])
def test_backbone_frequency_is_the_pendulum_period(a0):
    Kbar, k = 0.8, 0.8 / 99
    Kr = g.K_rel(Kbar, k)
    t, _ = _period(Kr, a0)
    T = np.mean(np.diff(t))
    # near the separatrix dT/da ~ 1/(pi - a): the solver's amplitude error is amplified there
    assert 2 * np.pi / T == pytest.approx(g.backbone_frequency(Kbar, k, a0), rel=1e-10 / (np.pi - a0) ** 2)


def test_backbone_series_error_is_sixth_order():
    Kbar, k = 10.0, 10.0 / 99
    for a0 in (0.1, 0.2, 0.4):
        exact = g.backbone_frequency(Kbar, k, a0)
        err = abs(g.backbone_frequency_series(Kbar, k, a0) - exact) / exact
        # next term of the series is O(a^8); it is below 1e-4 a^8 for these a
        assert err < 1e-4 * a0**8 + 1e-15
        # the textbook 1 - a^2/16 misses a^4/3072
        assert abs(np.sqrt(Kbar + k) * (1 - a0**2 / 16) - exact) / exact == pytest.approx(a0**4 / 3072, rel=0.05)


def test_libration_action_is_the_phase_space_area():
    Kbar, k = 0.8, 0.8 / 99
    Kr = Kbar + k
    for a0 in (0.5, 2.0, 3.1):
        ph = np.linspace(-a0, a0, 200001)
        v = np.sqrt(np.maximum(2 * Kr * (np.cos(ph) - np.cos(a0)), 0))
        area = 2 * np.trapezoid(v, ph)
        assert area == pytest.approx(g.libration_action(Kbar, k, a0), rel=1e-6)
    # at a = pi the form is 0 * inf; its limit is the eye, twice the rotation's separatrix action
    assert g.libration_action(Kbar, k, np.pi * (1 - 1e-6)) == pytest.approx(2 * g.separatrix_action(Kbar, k),
                                                                          rel=1e-9)


# ------------------------------------------------------------------------------- (b) slow flow
def test_slow_flow_action_decays_exponentially_under_weak_damping():
    Kr, gamma = 1.0, 0.01
    t, amp = _period(Kr, 2.5, gamma, t_max=300)
    # J(a) at each maximum against J0 exp(-gamma tau): averaging error O(gamma/sqrt(K))
    Kbar = Kr * 99 / 100
    k = Kr - Kbar
    Jn = g.libration_action(Kbar, k, amp)
    J0 = g.libration_action(Kbar, k, 2.5)
    rel = Jn / (J0 * np.exp(-gamma * t)) - 1
    assert np.max(np.abs(rel)) < 2 * gamma / np.sqrt(Kr)
    # the linear law a ~ exp(-gamma t/2) is visibly wrong at this amplitude (the backbone matters)
    lin = amp / (2.5 * np.exp(-gamma * t / 2)) - 1
    assert np.max(np.abs(lin)) > 10 * np.max(np.abs(rel))


def test_amplitude_slow_flow_to_third_order():
    N, gamma1, gmean = 100, 0.02, 0.02
    gphi = g.gamma_phi(N, gamma1, gmean)
    Kr = 1.0
    a0 = 0.6
    t, amp = _period(Kr, a0, gphi, t_max=200)
    pred = g.amplitude_slow_flow(N, gamma1, gmean, t, a0)
    # O(a^5) truncation and O(gamma/sqrt(K)) averaging error
    assert np.max(np.abs(pred / amp - 1)) < 0.6 * a0**4 / 100 + 2 * gphi / np.sqrt(Kr)
    assert np.max(np.abs(pred / amp - 1)) < np.max(np.abs(a0 * np.exp(-gphi * t / 2) / amp - 1))


# --------------------------------------------------------------------------------- (c) capture
def _capture_run(N, Kbar, gamma1, gmean, u0):
    f, k = two_body(N, Kbar, gamma1, gmean)
    Kr = Kbar + k

    def below(t, y):  # relative energy crosses the separatrix value 2K downwards
        dphi = y[2] - y[3]
        return dphi**2 / 2 + Kr * (1 - np.cos(y[0] - y[1])) - 2 * Kr
    below.terminal, below.direction = True, -1
    sol = solve_ivp(f, (0, 5000), [0.0, 0.0, u0, 0.0], method="DOP853", rtol=RTOL, atol=ATOL, events=below)
    return sol.t_events[0][0], k


@pytest.mark.parametrize("gamma1,gmean", [(0.004, 0.004), (0.006, 0.004)])
def test_capture_time_of_a_rotating_start(gamma1, gmean):
    from scipy.optimize import brentq

    N, Kbar, u0 = 100, 0.1, 1.5
    tc_num, k = _capture_run(N, Kbar, gamma1, gmean, u0)
    Kr = Kbar + k
    eps0 = u0**2 / 2
    J0 = g.rotation_action(Kbar, k, eps0)
    Xd0 = u0 / N
    Js = g.separatrix_action(Kbar, k)
    tc = brentq(lambda t: g.rotation_action_tau(N, gamma1, gmean, t, J0, Xd0) - Js, 0, 1e4)
    gphi = g.gamma_phi(N, gamma1, gmean)
    # the slow flow errs by about one final (slow) revolution near the separatrix: O(1/sqrt(K)) in time
    # (log-divergent period), i.e. O(gamma/sqrt(K)) relative to tau_c ~ 1/gamma
    T_lin = 2 * np.pi / np.sqrt(Kr)
    assert abs(tc - tc_num) < 2 * T_lin
    if gamma1 == gmean:
        assert g.capture_time_d0(N, Kbar, k, gamma1, gmean, J0) == pytest.approx(tc, rel=1e-12)
        # the fast-rotation form uses J0 ~ 2 pi u0
        assert abs(g.capture_time_fast(N, Kbar, k, gamma1, gmean, u0) - tc) < (Kr / eps0) / gphi
    assert u0 > 2 * np.sqrt(Kr)


# ---------------------------------------------------------------------------------- (d) shares
def _dissipated(N, Kbar, gamma1, gmean, y0, T):
    f, k = two_body(N, Kbar, gamma1, gmean)

    def aug(t, y):
        return f(t, y[:4]) + [gamma1 * y[2] ** 2, (N - 1) * gmean * y[3] ** 2]
    sol = solve_ivp(aug, (0, T), list(y0) + [0.0, 0.0], method="DOP853", rtol=RTOL, atol=1e-12)
    return sol.y[4, -1], sol.y[5, -1], k


def test_energy_lost_in_oscillator_one_linear_start():
    """A locked (1a-like) start: all velocities 1, phi0 = 0.05; the energy dissipated in oscillator 1."""
    N, Kbar, gamma1, gmean = 100, 50.0, 0.2, 0.2
    phi0 = 0.05
    L1, LO, k = _dissipated(N, Kbar, gamma1, gmean, [phi0 * (N - 1) / N, -phi0 / N, 1.0, 1.0], 400)
    Kr = Kbar + k
    mu = (N - 1) / N
    ER, Ephi = N / 2, mu * Kr * (1 - np.cos(phi0))
    c = g.cross_integral_linear(N, Kbar, k, gamma1, gmean, 1.0, phi0, 0.0)
    pred = (g.share_rigid_osc1(N, gamma1, gmean) * ER + g.share_relative_osc1(N, gamma1, gmean) * Ephi
            + 2 * mu * gamma1 * c)
    # d = 0 here: the prediction is exact for the linearised problem; the nonlinearity is O(phi0^2) of E_phi
    assert L1 == pytest.approx(pred, abs=phi0**2 * Ephi)
    # without the cross term the prediction is off by far more
    assert abs(L1 - pred + 2 * mu * gamma1 * c) > 20 * abs(L1 - pred)
    assert L1 + LO == pytest.approx(ER + Ephi, rel=1e-8)


def test_energy_lost_in_oscillator_one_rotating_start():
    N, Kbar, gamma1, gmean, u0 = 100, 0.1, 0.004, 0.004, 1.5
    L1, LO, k = _dissipated(N, Kbar, gamma1, gmean, [0.0, 0.0, u0, 0.0], 6000)
    Kr = Kbar + k
    mu = (N - 1) / N
    Xd0 = u0 / N
    ER, Ephi = N * Xd0**2 / 2, mu * u0**2 / 2
    J0 = g.rotation_action(Kbar, k, u0**2 / 2)
    tc = g.capture_time_d0(N, Kbar, k, gamma1, gmean, J0)
    c = g.cross_integral_rotation(N, gamma1, gmean, Xd0, u0, tc)
    pred = (g.share_rigid_osc1(N, gamma1, gmean) * ER + g.share_relative_osc1(N, gamma1, gmean) * Ephi
            + 2 * mu * gamma1 * c)
    assert L1 + LO == pytest.approx(ER + Ephi, rel=1e-6)
    # the slow flow's phi' ~ J/(2 pi) and the neglected post-capture part: a few per cent of the cross term
    assert L1 == pytest.approx(pred, abs=0.05 * 2 * mu * gamma1 * c + Kr / (u0**2 / 2) * Ephi * 0.02)
