"""The damping design (hmfreduced.studies.design): gradients, weighted profiles, closed-form optima, the optimiser
against an independent scan, regime 1a's linear program, the feasible sampler, baselines and bad input; slow: the
full model's verdict on designs, and a derivative-free optimum of the full model itself at N = 10.

References are independent of the code under test: central finite differences of the objective (for the
chain-rule gradients), the damping vector expanded from a profile (for the weighted means), hmfreduced.harmonic
(the regime modules, generated separately) for the closed forms, the SymPy closed-form optima of
derivations/design.py, a brute-force scan of two-level profiles (every count, Nelder-Mead on the values),
hand-derived vertices of the 1a linear program, and the full model (Eqs. (4)/(5)).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced import harmonic, pipeline
from hmfreduced._generated import design as G
from hmfreduced._io import json_default
from hmfreduced.cases import case_params
from hmfreduced.plotting.design import draw_design
from hmfreduced.studies import design as dz
from hmfreduced.studies.design.baselines import draws
from hmfreduced.studies.design.constraints import bounds, condition_rows, conditions_ok, row_counts
from hmfreduced.studies.design.optimise import compress
from hmfreduced.studies.design.problem import build
from hmfreduced.studies.design.scan import two_level_scan

# Central differences with step H * gamma_m: truncation ~ H^2 ~ 1e-10 and round-off ~ 1e-16/H ~ 1e-11 relative;
# a wrong chain-rule term (one through the means is O(1/N) ~ 1e-1 here) errs by far more than FD_TOL.
H = 1e-5
FD_TOL = 1e-6
# A profile and the damping vector it stands for are the same numbers, summed in another order: round-off only.
SAME = 1e-12


def params(N, Kbar, mu, *, F=100.0, g1=0.22, std=0.05, seed=1):
    return h.Params.from_Kbar(N, Kbar, F, h.draw_gamma(N, mu, std, seed=seed, gamma1=g1))


def spread(N, Kbar, *, F=100.0, g1=0.22, lo=0.05, hi=0.5, seed=3):
    """Params with an Omega-set spread over [lo, hi] (shuffled): sigma/<gamma> ~ 0.6."""
    g = np.random.default_rng(seed).permutation(np.geomspace(lo, hi, N - 1))
    return h.Params.from_Kbar(N, Kbar, F, np.concatenate([[g1], g]))


def problem(p, regime, objective, S, **kw):
    kw.setdefault("bounds", (0.02, 1.0))
    return build(p, regime, objective, S, **kw)


def fd_gradient(f, g):
    out = np.empty(g.size)
    for m in range(g.size):
        step = H * g[m]
        gp, gm = g.copy(), g.copy()
        gp[m] += step
        gm[m] -= step
        out[m] = (f(gp) - f(gm)) / (2 * step)
    return out


def regime_point(regime):
    return (100.0, 0.22) if regime == "1b" else (0.5, 10.0)


# ------------------------------------------------------------------------------------- gradients
GRADIENT_CASES = [(regime, source, objective) for regime in ("1b", "2") for source in ("second-order", "paper")
                  for objective in ("dissipate", "share", "receive-F", "receive-Omega", "absorb")]


@pytest.mark.parametrize("regime, source, objective", GRADIENT_CASES)
def test_objective_gradient_matches_finite_differences(regime, source, objective):
    # a non-uniform Omega-set (sigma/<gamma> = 0.5) and gamma_1 free: every chain-rule term is exercised
    F, g1 = regime_point(regime)
    p = spread(12, 0.8, F=F, g1=g1)
    S = () if objective == "absorb" else (2, 5)
    prob = problem(p, regime, objective, S, gamma1="free", gamma1_bounds=(0.01, 50.0), source=source)
    z = prob.point(p.gamma)                      # (gamma_1, the dampings, their weights 1)
    grad = prob.objective_num(z).grad
    fd = fd_gradient(prob.value, z)
    assert np.max(np.abs(grad - fd)) <= FD_TOL * np.max(np.abs(fd)), (grad, fd)
    # on a mixture of levels with real weights (the optimiser's relaxed profiles): values and weights alike
    q, y = compress(prob, prob.x_of(z), 3, relaxed=True)
    zq = q.gamma(y)
    zq[1 + q.J:] *= np.random.default_rng(2).uniform(0.7, 1.3, q.J)
    grad = q.objective_num(zq).grad
    fd = fd_gradient(q.value, zq)
    assert np.max(np.abs(grad - fd)) <= FD_TOL * np.max(np.abs(fd)), (grad, fd)


@pytest.mark.parametrize("regime", ["1b", "2"])
def test_condition_and_pattern_jacobians_match_finite_differences(regime):
    F, g1 = regime_point(regime)
    p = spread(10, 0.8, F=F, g1=g1, seed=4)
    prob = problem(p, regime, "pattern", (2, 3), gamma1="free", gamma1_bounds=(0.01, 50.0), conditions="all")
    g = prob.point(p.gamma)
    v, J = condition_rows(prob, g)
    assert v.size == sum(row_counts(prob).values()) and v.size > p.N - 1       # max|eps_n|: a row per oscillator
    # a row is 1 - measure/threshold: where the measure is tiny the difference quotient loses digits to the
    # round-off of the 1, eps |row| / (H gamma_m), which bounds the reference's own error
    roundoff = 4 * np.finfo(float).eps / (2 * H * g)
    for i in range(v.size):
        fd = fd_gradient(lambda x, i=i: condition_rows(prob, x, jac=False)[i], g)
        tol = FD_TOL * np.max(np.abs(fd)) + roundoff * max(1.0, abs(v[i]))
        assert np.all(np.abs(J[i] - fd) <= tol), (prob.imposed, i, J[i], fd)
    _, r = prob.evaluate(g)
    JO = r["wn_Omega"].jac()
    for n in range(p.N - 1):
        fd = fd_gradient(lambda x, n=n: prob.evaluate(x)[1]["wn_Omega"].v[n], g)
        assert np.max(np.abs(JO[n] - fd)) <= FD_TOL * np.max(np.abs(fd))


@pytest.mark.parametrize("regime, objective", [("1b", "dissipate"), ("1b", "share"), ("2", "receive-F"),
                                               ("2", "absorb"), ("1a", "receive-Omega")])
def test_a_profile_is_the_damping_vector_it_stands_for(regime, objective):
    # levels with counts: the objective, the conditions and the gradient per level equal those of the expanded
    # vector (a level's derivative is the sum of its oscillators' derivatives)
    F, g1 = (100.0, 0.22) if regime != "2" else (0.5, 10.0)
    p = spread(30, 50.0 if regime == "1a" else 0.8, F=F, g1=g1)
    S = () if objective == "absorb" else (2, 7, 9)
    full = problem(p, regime, objective, S, mean=0.2, conditions="all" if regime != "1a" else "default")
    q, y = compress(full, full.x_of(full.point(p.gamma)), 3)
    zq = q.gamma(y)
    zf = full.point(q.expand(zq))
    assert q.J == 3 + (3 if S else 0) and zf.size == 2 * p.N - 1
    assert float(q.value(zq)) == pytest.approx(float(full.value(zf)), rel=SAME)
    assert zf[1:p.N].mean() == pytest.approx(p.gamma[1:].mean(), rel=SAME)     # quantile means keep the mean
    cq, cf = condition_rows(q, zq, jac=False), condition_rows(full, zf, jac=False)
    assert np.min(cq) == pytest.approx(np.min(cf), rel=SAME)
    grad_q, grad_f = q.objective_num(zq).grad, full.objective_num(zf).grad
    per_level = [grad_f[1 + idx].sum() for idx in q.layout.members]
    assert np.allclose(grad_q[1:1 + q.J], per_level, rtol=SAME, atol=SAME * np.max(np.abs(grad_f)))


@pytest.mark.parametrize("regime, source", [("1b", "second-order"), ("1b", "paper"), ("2", "second-order"),
                                            ("2", "paper")])
def test_design_rates_are_those_of_hmfreduced_harmonic(regime, source):
    F, g1 = regime_point(regime)
    p = params(40, 0.8, 0.2, F=F, g1=g1)
    d = dz.design(p, regime, "dissipate", (2, 3), mean=0.2, bounds=(0.05, 0.6), source=source, starts=2, draws=20)
    sol = harmonic.solve(d.params, regime, source=source)
    for key in ("w_Omega", "w_Gamma", "w_F"):
        ref = getattr(sol, key)
        assert np.max(np.abs(d.rates[key] - ref)) <= 1e-12 * np.max(np.abs(ref)), key
    v, _ = dz.objective_value("dissipate", d.S, sol.w_Omega, sol.w_Gamma, sol.w_F)
    assert v == pytest.approx(d.predicted, rel=1e-12)


def test_eps_amplitude_is_finite_at_a_uniform_damping():
    # the radicand of eps_n's amplitude is a sum of squares, (gamma_n - gamma_R)^2 + gamma_I^2 (derivations/
    # second_order.as_squares); expanded, it rounded to -1e-17 at about one uniform damping in six (nan)
    for name, regime in (("fig3A", "1b"), ("fig4A", "2")):
        p = case_params(name)
        for u in np.geomspace(0.02, 1.0, 60):
            q = p.replace(gamma=np.concatenate([[p.gamma1], np.full(p.N - 1, u)]))
            amp = harmonic.solve(q, regime, source="second-order").eps_amp
            assert np.all(np.isfinite(amp)) and np.all(amp <= 1e-12), (name, u, amp[:2])
            assert harmonic.conditions(q, regime, source="second-order")["max|eps_n|"]["holds"]


# ------------------------------------------------------------------------------ closed-form optima
def test_impedance_match_and_its_gain():
    # Eq. (38) (w1b) at fixed <gamma>: -w_n^Gamma peaks at gamma_n = |Kbar - 1|; gain ((Kbar-1)^2 + <gamma>^2) /
    # (2 |Kbar-1| <gamma>) over the uniform damping
    p = params(30, 0.5, 0.2)
    for S in ((2,), (2, 3, 4)):
        d = dz.design(p, "1b", "dissipate", S, mean=0.2, bounds=(0.02, 1.0), source="paper", starts=4, draws=200)
        for n in S:
            assert d.gamma[n - 1] == pytest.approx(G.optimum_1b_dissipate(p.Kbar), rel=1e-6)
        assert d.gain("uniform") == pytest.approx(G.gain_1b_dissipate(p.Kbar, 0.2), rel=1e-9)
    assert G.gain_1b_dissipate(0.5, 0.2) == pytest.approx(1.45)
    assert G.gain_1b_dissipate(0.8, 0.2) == pytest.approx(1.0)        # Fig. 3A: <gamma> is the match already


def test_second_order_match_moves_by_order_one_over_N():
    # the second-order rate has the same gamma_n-dependence at fixed moments; gamma_2 moves the moments by O(1/N)
    for N in (20, 60):
        p = params(N, 0.5, 0.2)
        d = dz.design(p, "1b", "dissipate", (2,), mean=0.2, bounds=(0.02, 1.0), starts=4)
        assert abs(d.gamma[1] / abs(p.Kbar - 1) - 1) < 1.0 / (N - 1)


@pytest.mark.parametrize("Kbar, mu, objective, sense, fn", [
    (0.8, 0.2, "receive-F", "max", G.stationary_1b_receive_F),            # case A: a maximum
    (2.97, 2.0, "receive-F", "max", G.stationary_1b_receive_F),           # case B (1 < Kbar < 1 + <gamma>^2)
    (0.8, 0.2, "receive-Omega", "min", G.stationary_1b_receive_Omega),    # case A: the largest donation
    (1.188, 0.2, "receive-Omega", "max", G.stationary_1b_receive_Omega),  # case C: a maximum
])
def test_stationary_points_of_the_received_powers(Kbar, mu, objective, sense, fn):
    p = params(30, Kbar, mu, g1=1.6 if mu > 1 else 0.22)
    bounds = (0.1 * mu, 5.0 * mu)
    d = dz.design(p, "1b", objective, (2,), sense=sense, mean=mu, bounds=bounds, source="paper", starts=4, draws=200)
    star = fn(p.Kbar, mu)
    assert bounds[0] < star < bounds[1]
    assert d.gamma[1] == pytest.approx(star, rel=1e-6)


def test_regime_2_local_maximum_and_the_drift_term():
    # (w2): -w_n^Gamma = c gamma_n/((Kbar-1)^2 + gamma_n^2) + nu^2 gamma_n has a local maximum while c >= 8 nu^2 a^2
    p = params(30, 0.5, 0.2, F=0.05, g1=10.0)
    star = G.optimum_2_dissipate(30, p.Kbar, p.k, p.F, 10.0, 0.2)
    assert np.isfinite(star) and star > abs(p.Kbar - 1)              # the drift term pushes it up
    grid = np.linspace(0.02, 1.0, 2001)
    wG = harmonic.closed_form("2", "wn_Gamma", source="paper")
    P = -wG(N=30, Kbar=p.Kbar, k=p.k, F=p.F, gamma1=10.0, gamma_mean=0.2, gamma_n=grid)
    assert abs(grid[np.argmax(P)] - star) < grid[1] - grid[0]       # the maximum over the box is the local one
    d = dz.design(p, "2", "dissipate", (2,), mean=0.2, bounds=(0.02, 1.0), source="paper", starts=4, draws=200)
    assert d.gamma[1] == pytest.approx(star, rel=1e-6)
    # at Fig. 4A's F = 0.5 the drift term wins: no local maximum, the set goes to its upper bound
    p4 = params(30, 0.8, 0.2, F=0.5, g1=10.0)
    with np.errstate(invalid="ignore"):
        assert np.isnan(G.optimum_2_dissipate(30, p4.Kbar, p4.k, p4.F, 10.0, 0.2))
    d4 = dz.design(p4, "2", "dissipate", (2,), mean=0.2, bounds=(0.02, 1.0), source="paper", starts=4, draws=200)
    assert d4.gamma[1] == pytest.approx(1.0, rel=1e-9)


# ------------------------------------------------------------------- the optimiser against a brute-force scan
@pytest.mark.parametrize("Kbar, sense", [(0.8, "max"), (0.5, "max"), (0.8, "min")])
def test_design_reaches_the_best_two_level_profile(Kbar, sense):
    # the profiles of the exchange search against every count of a two-level rest: the design is at least as
    # good (it may have more levels), and no better by more than the scan's own resolution when it has two
    p = params(20, Kbar, 0.2)
    d = dz.design(p, "1b", "dissipate", (2, 3, 4), sense=sense, mean=0.2, bounds=(0.02, 1.0), draws=300)
    prob = problem(p, "1b", "dissipate", (2, 3, 4), sense=sense, mean=0.2)
    scan = two_level_scan(prob)["value"]
    assert not prob.better(scan, d.predicted) or abs(scan - d.predicted) <= 1e-9 * abs(scan), (scan, d.predicted)
    # the whole-vector polish finds nothing to add: the profile is a local optimum of the N - 1 variables too
    assert abs(d.optimizer["polish_gain"]) <= 1e-9


def test_the_starts_agree_and_trust_constr_agrees():
    p = params(8, 0.5, 0.3)
    a = dz.design(p, "1b", "dissipate", (2,), mean=0.3, bounds=(0.02, 1.0), starts=4, draws=200)
    for b in ("uniform", "random"):
        assert a.predicted >= a.baselines[b]["predicted"]
    b = dz.design(p, "1b", "dissipate", (2,), mean=0.3, bounds=(0.02, 1.0), starts=4, draws=200, method="trust-constr")
    assert b.predicted == pytest.approx(a.predicted, rel=1e-6)
    assert a.gamma[1:].mean() == pytest.approx(0.3, rel=1e-12)


# ---------------------------------------------------------------------------- regime 1a: the LP
def _fig2_at_Kbar50(N=100):
    return h.Params.from_Kbar(N, 50.0, 100.0, h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22))


def test_regime_1a_vertices():
    p = _fig2_at_Kbar50()
    m = p.N - 1
    # dissipation in S = sum of its dampings (w1a): S at the upper bound, the others pay the mean
    d = dz.design(p, "1a", "dissipate", (2, 3, 4), mean=0.2, bounds=(0.02, 1.0))
    assert np.allclose(d.gamma[1:4], 1.0) and d.predicted == pytest.approx(3.0, rel=1e-12)
    assert d.gamma[1:].mean() == pytest.approx(0.2, rel=1e-12)
    d = dz.design(p, "1a", "dissipate", (2, 3, 4), mean=0.2, bounds=(0.02, 0.25))
    assert d.predicted == pytest.approx(0.75, rel=1e-12)
    # the share: sum_S gamma_n / Gamma with Gamma fixed by the mean and gamma_1
    d = dz.design(p, "1a", "share", (2, 3, 4), mean=0.2, bounds=(0.02, 1.0))
    assert d.predicted == pytest.approx(3.0 / (0.22 + m * 0.2), rel=1e-12)
    # the sign pattern: donors at the lower bound, receivers share the rest of the mean; the margin is the
    # receivers' excess |S| (<gamma> - lo)/(M - |S|), times (1 - 1/N)
    d = dz.design(p, "1a", "pattern", (2, 3, 4), mean=0.2, bounds=(0.02, 1.0))
    assert d.predicted == pytest.approx((1 - 1 / p.N) * 3 * (0.2 - 0.02) / (m - 3), rel=1e-9)
    # a free gamma_1 with a fixed sum: the share is linear-fractional (Dinkelbach)
    d = dz.design(p, "1a", "share", (2,), total=20.0, bounds=(0.02, 1.0), gamma1="free", gamma1_bounds=(0.1, 5.0))
    assert d.predicted == pytest.approx(1.0 / 20.0, rel=1e-12)
    assert "Dinkelbach" in d.optimizer["method"]


def test_regime_1a_constant_objective_is_refused():
    p = _fig2_at_Kbar50()
    with pytest.raises(ValueError, match="constant in regime 1a"):
        dz.design(p, "1a", "absorb", (), mean=0.2, bounds=(0.02, 1.0))     # w_1^F = Gamma, fixed
    with pytest.raises(ValueError, match="cannot exist"):
        dz.design(p, "1a", "dissipate", (2,), mean=0.9, bounds=(0.02, 1.0))   # <gamma> > k = 0.505


def test_paper_absorb_is_constant_at_fixed_mean_but_second_order_is_not():
    # (w1b1): w_1^F = A^2 (N-1) <gamma>/2 + gamma_1 depends on the damping only through <gamma>
    p = params(30, 0.8, 0.2)
    with pytest.raises(ValueError, match="constant in regime 1b"):
        dz.design(p, "1b", "absorb", (), mean=0.2, bounds=(0.02, 1.0), source="paper", starts=2, draws=20)
    dz.design(p, "1b", "absorb", (), mean=0.2, bounds=(0.02, 1.0), starts=2, draws=20)


# --------------------------------------------------------------------------- sampler, baselines, constraints
@pytest.mark.parametrize("kw", [{"mean": 0.3}, {"total": 20.0, "gamma1": "free", "gamma1_bounds": (0.05, 5.0)},
                                {"mean": 0.3, "sigma": 0.2}, {"sigma": 0.1}, {}])
def test_random_draws_meet_the_constraints(kw):
    p = params(40, 0.8, 0.3)
    prob = problem(p, "1b", "dissipate", (2,), **kw)
    X = draws(prob, np.random.default_rng(0), 300)
    assert X.shape[0] >= 250                                   # only draws that cannot meet sigma are dropped
    lo, hi = bounds(prob)
    assert np.all(X >= lo) and np.all(X <= hi)
    G_ = prob.gamma(X)[:, :p.N]
    if "mean" in kw:
        assert np.allclose(G_[:, 1:].mean(axis=1), kw["mean"], rtol=0, atol=1e-12)
    if "total" in kw:
        assert np.allclose(G_.sum(axis=1), kw["total"], rtol=0, atol=1e-10)
    if "sigma" in kw:
        assert np.allclose(G_[:, 1:].std(axis=1), kw["sigma"], rtol=0, atol=1e-7 * (hi[-1] - lo[-1]))


def test_batch_evaluation_equals_one_by_one():
    # the baselines evaluate all draws at once (profiles on a batch axis): the same numbers as one at a time
    for regime in ("1b", "2"):
        F, g1 = regime_point(regime)
        prob = problem(params(20, 0.8, 0.2, F=F, g1=g1), regime, "share", (2, 3), gamma1="free",
                       gamma1_bounds=(0.05, 20.0))
        Z = prob.gamma(draws(prob, np.random.default_rng(1), 40))
        batch, ok = prob.value(Z), conditions_ok(prob, Z)
        assert np.allclose(batch, [float(prob.value(z)) for z in Z], rtol=SAME, atol=0)
        assert list(ok) == [bool(conditions_ok(prob, z)) for z in Z]


def test_sigma_constraint_and_the_uniform_baseline():
    p = params(20, 0.5, 0.3)
    d = dz.design(p, "1b", "dissipate", (2, 3), mean=0.3, sigma=0.1, bounds=(0.02, 1.0), starts=3, draws=100)
    assert d.gamma[1:].std() == pytest.approx(0.1, rel=1e-6)
    assert "reason" in d.baselines["uniform"]
    assert d.predicted >= d.baselines["random"]["predicted"]


def test_pattern_holds_on_the_closed_forms():
    p = params(20, 0.8, 0.2)
    d = dz.design(p, "1b", "pattern", (2, 3), mean=0.2, bounds=(0.02, 1.0), starts=3, draws=100)
    w = d.rates["w_Omega"][1:]
    s = np.where(np.isin(np.arange(2, p.N + 1), d.S), -1.0, 1.0)
    assert d.predicted > 0 and np.min(s * w) == pytest.approx(d.predicted, rel=1e-12)
    assert d.predicted > d.baselines["random"]["predicted"]


def test_objective_value_errors_propagate():
    w = np.array([-1.0, 0.5, 0.2, 0.3]), np.array([-0.2, -0.1, -0.3, -0.2]), np.array([1.2, -0.4, 0.1, -0.1])
    e = tuple(np.full(4, 1e-3) for _ in range(3))
    v, err = dz.objective_value("dissipate", (2, 3), *w, errors=e)
    assert v == pytest.approx(0.4) and err == pytest.approx(2e-3)
    v, err = dz.objective_value("share", (2, 3), *w, errors=e)
    assert v == pytest.approx(0.4 / 1.2) and err == pytest.approx(v * (2e-3 / 0.4 + 1e-3 / 1.2))
    v, _ = dz.objective_value("pattern", (2,), *w)
    assert v == pytest.approx(min(-0.5, 0.2, 0.3))
    assert dz.objective_value("receive-F", (3, 4), *w)[0] == pytest.approx(0.0)
    assert dz.objective_value("absorb", (), *w, errors=e) == (pytest.approx(1.2), pytest.approx(1e-3))


# ------------------------------------------------------------------------------------ bad input
BAD = [
    (dict(objective="bogus"), "unknown objective"),
    (dict(regime="other"), "unknown regime"),
    (dict(S=()), "non-empty set"),
    (dict(S=(1,)), "oscillator 1 is driven"),
    (dict(S=(99,)), "out of range"),
    (dict(S=(2, 2)), "more than once"),
    (dict(S=(2.0,)), "integers"),
    (dict(S="x"), "integers"),
    (dict(objective="absorb", S=(2,)), "takes no set"),
    (dict(objective="pattern", S=tuple(range(2, 9))), "receiver"),
    (dict(objective="pattern", sense="min"), "not defined"),
    (dict(sense="up"), "sense"),
    (dict(bounds=None), "bounds"),
    (dict(bounds=(1.0, 0.02)), "lo < hi"),
    (dict(bounds=(0.0, 1.0)), "> 0"),
    (dict(bounds=(0.02, float("inf"))), "finite"),
    (dict(bounds=0.5), "pair"),
    (dict(mean=2.0), "cannot reach the mean"),
    (dict(mean=-1.0), "> 0"),
    (dict(mean=0.2, total=2.0), "not both"),
    (dict(total=100.0), "cannot reach the sum"),
    (dict(sigma=0.6), "largest spread"),
    (dict(sigma=-0.1), ">= 0"),
    (dict(gamma1="loose"), "gamma1"),
    (dict(gamma1_bounds=(0.1, 1.0)), "gamma1='free'"),
    (dict(gamma1="free", gamma1_bounds=(20.0, 50.0)), "contradictory"),
    (dict(conditions="some"), "conditions"),
    (dict(source="derived"), "unknown source"),
    (dict(method="BFGS"), "unknown method"),
    (dict(starts=0), "starts"),
    (dict(draws=-1), "draws"),
    (dict(params="fig3A"), "Params"),
]


@pytest.mark.parametrize("change, word", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_input_is_one_line_value_error(change, word):
    base = dict(params=params(8, 0.8, 0.2), regime="1b", objective="dissipate", S=(2,), bounds=(0.02, 1.0),
                starts=1, draws=10)
    base.update(change)
    with pytest.raises(ValueError) as exc:
        dz.design(base.pop("params"), base.pop("regime"), base.pop("objective"), base.pop("S"), **base)
    msg = str(exc.value)
    assert "\n" not in msg and word in msg, msg


def test_regime_1a_rejects_sigma():
    with pytest.raises(ValueError, match="linear program"):
        dz.design(_fig2_at_Kbar50(), "1a", "dissipate", (2,), mean=0.2, sigma=0.01, bounds=(0.02, 1.0))


def test_infeasible_conditions_are_an_optimiser_failure():
    # k/<gamma> <= 0.1 (reg1b) needs <gamma> >= 10 k = 5, out of the bounds: no feasible point at all
    p = params(6, 2.5, 0.2)
    with pytest.raises(dz.DesignError, match="no feasible start"):
        dz.design(p, "1b", "dissipate", (2,), bounds=(0.02, 1.0), starts=2, draws=50)


def test_draw_design(tmp_path):
    p = params(12, 0.5, 0.3)
    d = dz.design(p, "1b", "dissipate", (2, 3), mean=0.3, bounds=(0.02, 1.0), starts=2, draws=50)
    files = draw_design(d.to_dict(), tmp_path / "design.png")
    assert [f.name for f in files] == ["design.png", "design.pdf"]
    assert all(f.stat().st_size > 10_000 for f in files)
    again = draw_design(d.to_dict(), tmp_path / "again.png")
    assert again[0].read_bytes() == files[0].read_bytes()          # reproducible byte for byte


def test_the_main_job_draws_the_study_and_only_when_it_changed(tmp_path):
    # the main job's figures of the committed study: none (and a hint) without the data, one .png and .pdf per
    # record named in pipeline.DESIGN_FIGURES with it; redrawn only when the data change (the digest)
    lines = []
    assert pipeline.design_figures(tmp_path, say=lines.append) == []
    assert "study.json is missing" in lines[0]
    p = params(12, 0.5, 0.3)
    rec = dz.design(p, "1b", "dissipate", (2, 3), mean=0.3, bounds=(0.02, 1.0), starts=2, draws=50).to_dict()
    data = tmp_path / pipeline.DESIGN_DATA
    data.write_text(json.dumps({"records": {n: rec for n in pipeline.DESIGN_FIGURES}}, default=json_default))
    outs = [tmp_path / f"{n}.{x}" for n in pipeline.DESIGN_FIGURES for x in ("png", "pdf")]

    drawn = []

    def draw():
        drawn.append(pipeline.design_figures(tmp_path, say=lines.append))
        return drawn[-1]

    def run():
        return pipeline._unless_current(data, outs, draw, lines.append)

    assert sorted(run()) == sorted(outs) and len(drawn) == 1
    assert all(o.stat().st_size > 10_000 for o in outs)
    assert sorted(run()) == sorted(outs) and len(drawn) == 1        # current: not drawn again
    rec["gamma"][1] *= 1.0 + 1e-9
    data.write_text(json.dumps({"records": {n: rec for n in pipeline.DESIGN_FIGURES}}, default=json_default))
    assert sorted(run()) == sorted(outs) and len(drawn) == 2


# ----------------------------------------------------------------------------- full model (slow)
@pytest.mark.slow
@pytest.mark.parametrize("name, regime, objective, S", [
    ("fig3A", "1b", "dissipate", (2, 3, 4)),
    ("fig3A", "1b", "receive-F", (2, 3, 4)),
    ("fig4A", "2", "dissipate", (2, 3, 4)),
    ("fig4A", "2", "share", (2, 3, 4)),
])
def test_full_model_reaches_the_prediction_and_beats_the_baselines(name, regime, objective, S):
    d = dz.design(case_params(name), regime, objective, S, mean=0.2, bounds=(0.02, 1.0))
    v = dz.verify(d)
    assert v.regime == regime, v.reason
    assert abs(v.error) <= dz.GOAL, v.error
    # the full model's error bars cover the distance to the prediction only up to the closed forms' error: the
    # check is against the goal, and that the design wins in the full model beyond both error bars
    assert v.beats("uniform") and v.beats("random"), v.baselines


@pytest.mark.slow
def test_regime_1a_design_in_the_full_model():
    d = dz.design(_fig2_at_Kbar50(), "1a", "dissipate", (2, 3, 4), mean=0.2, bounds=(0.02, 1.0))
    v = dz.verify(d, initial="corotating")
    assert v.regime == "1a", v.reason
    assert abs(v.error) <= 1e-9                                  # w_n^Gamma = -gamma_n is exact in the locked state


@pytest.mark.slow
def test_derivative_free_full_model_optimum_confirms_the_design():
    # N = 10, impedance match at |Kbar - 1| = 0.7 away from <gamma> = 0.3: COBYQA on the full model alone, from
    # the uniform damping, reaches the closed-form design's objective within the 1 % goal
    p = params(10, 0.3, 0.3, std=0.075)
    d = dz.design(p, "1b", "dissipate", (2,), mean=0.3, bounds=(0.02, 1.0))
    o = dz.full_model_optimum(d, maxfev=120)
    assert o.regime == "1b"
    assert o.gap <= dz.GOAL, (o.full, o.design_full)
    assert abs(d.gamma[1] - o.gamma[1]) <= 0.05 * d.gamma[1]


# ----------------------------------------------------------------------------- refined prediction (harmonic balance)
def test_refined_prediction_removes_the_closed_forms_truncation_in_regime_2():
    # Fig. 4A's regime (Kbar = 0.8, F = 0.5, gamma_1 = 10) violates F << Kbar of Eq. (29); the design that starves
    # S of oscillator 1's power puts S at the lower bound, where the one-harmonic closed forms miss by ~1 %. The
    # refined value is the same second-order reduction solved by harmonic balance to convergence: it must equal the
    # reduction integrated in time (an independent code path) and the full model far better than the closed forms.
    p = h.Params.from_Kbar(12, 0.8, 0.5, h.draw_gamma(12, 0.2, 0.05, seed=1, gamma1=10.0))
    d = dz.design(p, "2", "receive-F", (2, 3), sense="min", mean=0.2, bounds=(0.02, 1.0), draws=200)
    r = d.refined
    assert r["converged"] and r["change"] <= 1e-10 and 2 <= r["H"] <= 8, r
    red = h.simulate_reduced(d.params, "second-order")
    reduced, reduced_err = dz.objective_value("receive-F", (2, 3), red.w_Omega, red.w_Gamma, red.w_F,
                                              errors=(red.w_Omega_err, red.w_Gamma_err, red.w_F_err))
    assert abs(r["predicted"] - reduced) <= 1e-9 * abs(reduced) + 3 * reduced_err
    v = dz.verify(d, baselines=False)
    assert v.regime == "2", v.reason
    assert abs(v.error) > 5e-3                  # the closed forms' truncation (F/Kbar = 0.625)
    assert abs(v.error_refined) < 1e-4          # what is left: the O(sigma_gamma^3) reduction, ~2e-5 here
    assert v.within_goal and d.best_prediction == r["predicted"]
    assert "harmonic balance, H = " in str(d) and "refined" in str(v)


def test_refined_prediction_is_recorded_closer_to_the_full_model_and_can_be_turned_off():
    p = params(12, 0.8, 0.2)
    d = dz.design(p, "1b", "dissipate", (2,), mean=0.2, bounds=(0.02, 1.0), draws=50, refine=False)
    assert d.refined is None and d.best_prediction == d.predicted
    d = dz.design(p, "1b", "dissipate", (2,), mean=0.2, bounds=(0.02, 1.0), draws=50)
    rec = d.to_dict()
    assert rec["refined"]["converged"] and len(rec["refined"]["rates"]["w_F"]) == 12
    # regime 1b at N = 12 with the dispersion the design leaves (sigma/<gamma> = 0.56): the closed forms miss the full
    # model by ~5e-3, the harmonic balance of the same reduction by ~6e-4 (measured; N = 100: 7e-5 and 9e-6)
    v = dz.verify(d, baselines=False)
    assert v.regime == "1b" and abs(v.error_refined) < 0.3 * abs(v.error), (v.error, v.error_refined)
