"""Numerical harmonic balance and its stability (hmfreduced.harmonic.balance, .floquet, ._bordered).

References independent of the code under test: the exact locked state of (m1a)/(mna) (closed forms of source
"derived"), direct integration (scipy's solve_ivp of hmfreduced.model.reduced's plain right-hand sides, and
simulate_reduced), a DOP853 monodromy of the variational equations along the same orbit, the dense eigenproblem, the
closed forms' limits as their small parameter goes to 0, and refinement in H.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hmfreduced as h
from hmfreduced import harmonic
from hmfreduced.cases import CASES
from hmfreduced.harmonic import balance, floquet
from hmfreduced.harmonic._bordered import Bordered, pencil_solve
from hmfreduced.model import reduced


def _p(N=8, Kbar=0.8, F=100.0, gamma1=0.22, seed=1):
    return h.Params.from_Kbar(N, Kbar, F, h.draw_gamma(N, 0.2, 0.05, seed=seed, gamma1=gamma1))


def _p1a(N=20):
    return h.Params(N=N, K=N * 1.0, F=200.0, gamma=h.draw_gamma(N, 0.05, 0.005, seed=3))


def _weak(N=8, F=0.5):
    return replace(CASES["fig3A"], N=N, Kbar=0.1, F=F).params()


# ------------------------------------------------------------------------------ the model's plain functions
def test_second_order_rhs_is_the_compiled_kernel_and_its_jacobian_the_derivative():
    p = _p(N=7, F=1.3, gamma1=0.3)
    rng = np.random.default_rng(0)
    Y = 0.3 * rng.normal(size=(2 * p.N + 2, 4))
    args = (p.Kbar, p.k, p.F, p.gamma1, p.gamma_omega)
    F = reduced.second_order_rhs(0.7, Y, *args)
    for i in range(Y.shape[1]):
        assert np.array_equal(F[:, i], reduced.rhs(0.7, Y[:, i], p, "second-order"))
    J = reduced.second_order_jac(0.7, Y[:, 0], *args).dense()
    d = 1e-6
    fd = np.column_stack([(reduced.second_order_rhs(0.7, Y[:, 0] + d * e, *args)
                           - reduced.second_order_rhs(0.7, Y[:, 0] - d * e, *args)) / (2 * d) for e in np.eye(Y.shape[0])])
    assert np.max(np.abs(J - fd)) < 1e-8
    Jv = reduced.second_order_jac(0.7, Y, *args).dense()
    assert np.array_equal(Jv[..., 2], reduced.second_order_jac(0.7, Y[:, 2], *args).dense())


def test_bordered_solve_equals_dense_and_its_batches():
    rng = np.random.default_rng(1)
    c, m, nh = 5, 6, 3

    def rnd(*s):
        return rng.normal(size=s) + 1j * rng.normal(size=s)
    A = Bordered(rnd(c, c) + 3 * np.eye(c), rnd(c, m, nh), rnd(m, nh, c), rnd(m, nh, nh) + 4 * np.eye(nh),
                 0.3 * rnd(m, nh, nh))
    D, b = A.dense(), rnd(A.n)
    assert np.max(np.abs(D @ A.solve(b) - b)) < 1e-12 and np.max(np.abs(A.matvec(b) - D @ b)) < 1e-12
    E = A.extend(rnd(c), rnd(m, nh), rnd(c), rnd(m, nh), 1.5)
    b = rnd(E.n)
    assert np.max(np.abs(E.dense() @ E.solve(b) - b)) < 1e-11
    M1 = Bordered(rnd(c, c), rnd(c, m, nh), rnd(m, nh, c), rnd(m, nh, nh), rnd(m, nh, nh))
    s = np.array([0.1 + 0.2j, -0.5, 1.0j])
    B = rnd(3, A.n, 2)
    X = pencil_solve(A, M1, s, B)
    for j in range(3):
        Q = A.dense() + s[j] * M1.dense() + s[j] ** 2 * np.eye(A.n)
        assert np.max(np.abs(Q @ X[j] - B[j])) < 1e-10


def test_structured_newton_step_equals_dense():
    """The second-order Jacobian's block elimination solves the systems LAPACK solves, away from a solution too."""
    p = _p(N=12, Kbar=0.8, F=20.0)
    s = balance.solve(p, "1b", 3, form="second-order")
    prob = s.problem()
    x = s.x + 1e-3 * np.random.default_rng(0).normal(size=s.x.size)
    G, J = prob.residual(x)
    assert np.max(np.abs(J.solve(G) - np.linalg.solve(J.dense(), G))) < 1e-10 * np.max(np.abs(np.linalg.solve(J.dense(), G)))
    d = 1e-7 * np.random.default_rng(2).normal(size=x.size)
    fd = prob.residual(x + d, jacobian=False) - prob.residual(x - d, jacobian=False)
    assert np.max(np.abs(J.matvec(2 * d) - fd)) < 1e-9 * np.max(np.abs(fd))


# ------------------------------------------------------------------------------ exact cases
@pytest.mark.parametrize("H", [1, 3])
@pytest.mark.parametrize("form", balance.FORMS)
def test_1a_is_the_exact_locked_state(H, form):
    """1a: the fixed point is the derived closed form (sin eta = Gamma/F, sin(psi - eta) = <gamma>/k); in the
    second-order form sin eta = Gamma/F still holds exactly (the sum of the equations), Phi moves by O(sigma^2)
    (R = 1 - m2/2 < 1), and every harmonic vanishes."""
    p = _p1a()
    s = balance.solve(p, "1a", H, form=form)
    cf = harmonic.solve(p, "1a", source="derived")
    assert s.reason is None and abs(s.quantities()["eta"] - cf.eta) < 1e-12
    assert abs(s.quantities()["Phi"] - cf.Phi) < (1e-12 if form == "two-body" else 1e-7)
    assert np.max(np.abs(s.U[:, 1:])) < 1e-13
    if form == "two-body":
        # (mea) at the fixed point: Kbar eps_n = -(gamma_n - <gamma>), every harmonic zero
        assert np.max(np.abs(s.eps[:, 0] + (p.gamma_omega - p.gamma_mean) / p.Kbar)) < 1e-14
        assert np.max(np.abs(s.eps[:, 1:])) == 0.0
    # w_1^F = F sin(eta) theta_1' = Gamma exactly (theta_1' = 1)
    assert s.rates()[2][0] == pytest.approx(p.Gamma, rel=1e-12)


def test_deviations_are_the_exact_response_to_theta():
    """Each harmonic of eps_n is the exact response of (mea) to the orbit's Theta' (direct integration)."""
    p = _p(N=6, Kbar=0.8, F=20.0)
    s = balance.solve(p, "1b", 4)

    def theta_dot(tau):
        _, _, v = s.samples(phi=np.atleast_1d(s.Omega * tau))
        return 1.0 - v[1, 0]

    m = p.N - 1
    T = 60 / min(p.gamma_omega)          # transients decay as exp(-gamma_n tau / 2): e^-30
    sol = solve_ivp(lambda t, y: reduced.deviation_rhs(t, y, theta_dot, p.Kbar, p.gamma_omega, p.gamma_mean),
                    (0, T), np.zeros(2 * m), method="DOP853", rtol=1e-12, atol=1e-14)
    _, q, _ = s.samples(phi=np.atleast_1d(s.Omega * T))
    assert np.max(np.abs(sol.y[:m, -1] - q[2:, 0])) < 1e-7 * np.max(balance.amplitude(s.eps))


def test_h1_approaches_the_closed_forms_at_their_order():
    """Where the closed forms expand in a small amplitude, the H = 1 solution approaches them at O(amp^2)."""
    g = h.draw_gamma(10, 0.2, 0.05, seed=1)
    d = []
    for F in (0.2, 0.1, 0.05):                        # regime 2 (F -> 0): a_1 ~ F, relative differences ~ a_1^2
        p = h.Params.from_Kbar(10, 0.8, F, np.r_[10.0, g[1:]])
        q, c = balance.solve(p, "2", 1).quantities(), harmonic.solve(p, "2", source="derived").quantities
        d.append([abs(q[k] / c[k] - 1) for k in ("a1", "A", "nu", "Theta0")])
    ratios = np.array(d[:-1]) / np.array(d[1:])
    assert np.all((ratios > 3.6) & (ratios < 4.4))           # halving F divides them by 4
    d = []
    for Kbar in (0.4, 0.2, 0.1):                      # regime 1b (Kbar -> 0): A ~ k, eta_amp ~ Kbar
        p = h.Params.from_Kbar(10, Kbar, 100.0, g)
        q, c = balance.solve(p, "1b", 1).quantities(), harmonic.solve(p, "1b", source="derived").quantities
        d.append([abs(q[k] / c[k] - 1) for k in ("A", "eta_amp")])
    ratios = np.array(d[:-1]) / np.array(d[1:])
    assert np.all((ratios > 3.5) & (ratios < 4.5))


@pytest.mark.parametrize("form", balance.FORMS)
def test_harmonics_converge(form):
    """Refining H changes the rates geometrically less: H = 4 and H = 8 agree to 1e-10 where H = 1 does not."""
    p = _p(N=8, Kbar=2.5, F=0.4, gamma1=1.5)
    w = {H: np.concatenate(balance.solve(p, "2", H, form=form).rates()) for H in (1, 4, 8)}
    scale = np.max(np.abs(w[8]))
    assert np.max(np.abs(w[4] - w[8])) < 1e-10 * scale < np.max(np.abs(w[1] - w[8]))


@pytest.mark.parametrize("form", balance.FORMS)
def test_rates_match_the_reduced_model_integrated(form):
    """HB rates = the rates simulate_reduced measures on the same reduced model, within its error bars."""
    p = _p(N=6, Kbar=0.8, F=20.0)
    s = balance.solve(p, "1b", 4, form=form)
    run = h.simulate_reduced(p, form)
    for mine, theirs, err in zip(s.rates(), (run.w_Omega, run.w_Gamma, run.w_F),
                                 (run.w_Omega_err, run.w_Gamma_err, run.w_F_err)):
        assert np.all(np.abs(mine - theirs) <= 5 * np.asarray(err) + 1e-9 * np.max(np.abs(theirs)))


def test_harmonic_solve_with_harmonics_is_the_balance():
    p = CASES["fig3A"].params()
    sol = harmonic.solve(p, "1b", harmonics=3)
    hb = balance.solve(p, "1b", 3)
    assert sol.hb is not None and np.array_equal(sol.w_F, hb.rates()[2]) and sol.A == pytest.approx(hb.quantities()["A"])
    assert "harmonic balance of the two-body reduced model" in sol.notes[0]
    second = harmonic.solve(p, "1b", source="second-order", harmonics=3)
    assert second.hb.form == "second-order"


# ------------------------------------------------------------------------------ no solution
def test_no_locked_state_gives_nan_and_the_reason():
    """1a at <gamma>/k = 4.8: the closed forms and the HB return NaN rates and say why (issue 21: the closed form gave
    w_1^F = 4.04 there against the simulated 0.22)."""
    N = 100
    g = h.draw_gamma(N, 0.2, 0.05, seed=0, gamma1=0.22)
    p = h.Params(N=N, K=N * np.mean(g[1:]) / 4.8, F=100.0, gamma=g)
    for sol in (harmonic.solve(p, "1a"), harmonic.solve(p, "1a", harmonics=3)):
        assert np.all(np.isnan(sol.w_F)) and np.all(np.isnan(sol.w_Omega))
        assert "<gamma>/k = 4.8" in sol.reason
    d = harmonic.summary(p, "1a", harmonics=2)
    assert d["w_F"][0] is None and "no locked state" in d["reason"]


def test_entrainment_and_following_conditions():
    """1b needs F + Kbar >= gamma_1 (mean of (m1a)); a regime-2 solution needs nu <gamma>/k <= 1 (mean of (mna))."""
    p = _p(N=8, Kbar=0.1, F=0.5, gamma1=3.0)
    s = harmonic.solve(p, "1b")
    assert np.all(np.isnan(s.w_F)) and "F + Kbar >= gamma_1" in s.reason
    assert balance.solve(p, "1b", 3).reason == s.reason
    assert harmonic.follow_reason(p, 1.0) is not None and harmonic.follow_reason(p, 1e-6) is None


def test_bad_harmonics_are_refused():
    p = _p()
    for H, msg in ((0, ">= 1"), (1.5, "integer"), (True, "integer"), (balance.MAX_HARMONICS + 1, "more than")):
        with pytest.raises(ValueError, match=msg):
            balance.solve(p, "1b", H)
    big = h.Params.from_Kbar(2_000_000, 0.8, 100.0, np.full(2_000_000, 0.2))
    with pytest.raises(ValueError, match="too large to fit"):
        balance.solve(big, "1b", 64, form="second-order")


# ------------------------------------------------------------------------------ stability
def _co_rotating_rhs(p):
    args = reduced.two_body_args(p)

    def f(tau, y):
        lab = reduced.two_body_rhs(tau, np.array([tau - y[0], tau - y[1], 1 - y[2], 1 - y[3]]), *args)
        return np.array([y[2], y[3], -lab[2], -lab[3]])
    return f


def _distance_to_orbit(s, y):
    _, q, v = s.samples(phi=2 * np.pi * np.arange(20000) / 20000, deviations=False)
    emb = np.vstack([np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), np.sin(q[1]), v[0], v[1]])
    e = np.array([np.cos(y[0]), np.sin(y[0]), np.cos(y[1]), np.sin(y[1]), y[2], y[3]])
    return float(np.min(np.linalg.norm(emb - e[:, None], axis=0)))


@pytest.mark.parametrize("regime,F,verdict", [("1b", 0.5, "stable"), ("2", 0.5, "stable"), ("2", 0.8, "unstable")])
def test_stability_against_direct_integration(regime, F, verdict):
    """A stable orbit attracts a perturbed start; an unstable one (period doubling, F = 0.8) repels it."""
    p = _weak(F=F)
    s = balance.solve(p, regime, 8)
    st = floquet.stability(s, slow_flow=True)
    assert st.verdict == verdict
    _, q, v = s.samples(phi=np.array([0.3]), deviations=False)
    y0 = np.array([q[0, 0] + 1e-2, q[1, 0], v[0, 0], v[1, 0] - 1e-2])
    y = solve_ivp(_co_rotating_rhs(p), (0, 30 * s.period), y0, method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
    d = _distance_to_orbit(s, y)
    assert (d < 1e-3) if verdict == "stable" else (d > 0.05)
    if (regime, F) == ("2", 0.5):
        # the slow flow (amplitudes' second derivatives dropped, HarmonicBalance.jl's criterion) calls this attracting
        # orbit unstable: it is reported beside the Floquet verdict, never in its place
        assert st.slow_flow_verdict == "unstable"


@pytest.mark.parametrize("form,regime,F,H", [("two-body", "2", 0.8, 3), ("two-body", "2", 0.8, 5), ("two-body", "1b", 0.5, 3),
                                             ("second-order", "2", 0.8, 3), ("second-order", "1b", 0.5, 3)])
def test_hill_equals_the_monodromy_along_the_same_orbit(form, regime, F, H):
    """Every Floquet multiplier of Hill's method (with its physical exponents sorted out, one per family, the
    period-doubling pair at the strip's edge included) is the monodromy's (DOP853 over one period with the models'
    dense Jacobians: no Fourier algebra), to 1e-6."""
    p = _weak(N=6, F=F)
    s = balance.solve(p, regime, H, form=form)
    mono = np.linalg.eigvals(floquet.monodromy(s))
    if form == "two-body":            # the deviations do not act back: their exact multipliers join the 4 x 4 ones
        g = p.gamma_omega.astype(complex)
        lam = np.concatenate([(-g + np.sqrt(g * g - 4 * p.Kbar)) / 2, (-g - np.sqrt(g * g - 4 * p.Kbar)) / 2])
        mono = np.concatenate([mono, np.exp(lam * s.period)])
    st = floquet.stability(s)
    if form == "second-order":
        assert st.method == "dense"
    assert st.multipliers.size == mono.size
    assert max(np.min(np.abs(st.multipliers - z)) for z in mono) < 1e-6
    assert max(np.min(np.abs(mono - z)) for z in st.multipliers) < 1e-6


@pytest.mark.parametrize("Kbar,F,regime,gamma1", [(0.1, 0.8, "2", 0.22), (0.1, 0.5, "1b", 0.22), (2.5, 0.4, "2", 1.5)])
def test_structured_stability_equals_dense(Kbar, F, regime, gamma1):
    """N = 30, second-order: the refined exponents are the dense problem's to 1e-8, the block estimates within their
    bars, the verdict and the deciding multiplier the same."""
    p = replace(CASES["fig3A"], N=30, Kbar=Kbar, F=F, gamma1=gamma1).params()
    s = balance.solve(p, regime, 3, form="second-order")
    a, b = floquet.stability(s, method="structured"), floquet.stability(s, method="dense")
    assert a.method == "structured" and a.verdict == b.verdict
    assert abs(a.deciding - b.deciding) < 1e-8 or abs(a.deciding - np.conj(b.deciding)) < 1e-8
    for z, exact, bar in zip(a.exponents, a.exact, a.errors):
        err = np.min(np.abs(b.exponents - z))
        assert err < (1e-8 if exact else bar), (z, exact, bar, err)


def test_fixed_point_exponents_are_exact():
    """1a: the exponents are the constant Jacobian's eigenvalues: in the two-body form with the deviations' exact
    lambda^2 + gamma_n lambda + Kbar = 0; in the second-order form those of the model's dense Jacobian."""
    p = _p1a()
    st = floquet.stability(balance.solve(p, "1a", 2), slow_flow=True)
    g = p.gamma_omega[0]
    assert np.min(np.abs(st.exponents - (-g + np.sqrt(complex(g * g - 4 * p.Kbar))) / 2)) < 1e-12
    assert st.verdict == "stable" and st.slow_flow_verdict == "stable"
    assert abs(st.deciding) == pytest.approx(math.exp(2 * np.pi * max(st.exponents.real)), rel=1e-12)
    s2 = balance.solve(p, "1a", 2, form="second-order")
    q = np.concatenate([[-s2.U[0, 0], -s2.U[1, 0]], s2.eps[:, 0]])
    y = np.concatenate([q, [1.0, 1.0], np.zeros(p.N - 1)])
    lam = np.linalg.eigvals(reduced.second_order_jac(0.0, y, *balance.Problem(p, "1a", 2).args, p.gamma_omega).dense())
    st2 = floquet.stability(s2)
    assert max(np.min(np.abs(st2.exponents - z)) for z in lam) < 1e-10


def test_stability_of_no_solution_is_undefined():
    N = 100
    g = h.draw_gamma(N, 0.2, 0.05, seed=0, gamma1=0.22)
    p = h.Params(N=N, K=N * np.mean(g[1:]) / 4.8, F=100.0, gamma=g)
    st = floquet.stability(balance.solve(p, "1a", 3))
    assert st.verdict == "undefined" and np.isnan(st.deciding)
