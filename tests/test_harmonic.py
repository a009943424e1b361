"""hmfreduced.harmonic: the closed forms of the three regimes as a small public API."""

import json

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced import harmonic as H


def _params(regime, N=40, seed=2):
    if regime == "1a":  # <gamma> < k, F >> Kbar, gamma_1
        g = h.draw_gamma(N, 0.05, 0.005, seed=seed, gamma1=0.06)
        return h.Params(N=N, K=1.0 * N, F=1000.0, gamma=g)
    if regime == "1b":
        g = h.draw_gamma(N, 0.2, 0.02, seed=seed, gamma1=0.22)
        return h.Params.from_Kbar(N, 0.8, 100.0, g)
    g = h.draw_gamma(N, 0.2, 0.02, seed=seed, gamma1=10.0)
    return h.Params.from_Kbar(N, 0.8, 0.05, g)


@pytest.mark.parametrize("regime", H.REGIMES)
@pytest.mark.parametrize("source", H.SOURCES)
def test_shapes_and_balance(regime, source):
    p = _params(regime)
    s = H.solve(p, regime, source=source)
    assert s.regime == regime and s.source == source
    for w in (s.w_Omega, s.w_Gamma, s.w_F):
        assert w.shape == (p.N,) and np.all(np.isfinite(w))
        assert not w.flags.writeable
    assert np.all(s.w_Gamma < 0)  # friction always dissipates
    # every printed and derived set of rates is balanced per oscillator (the derived ones exactly)
    np.testing.assert_allclose(s.w, 0, atol=1e-12 * max(1.0, float(np.max(np.abs(s.w_F)))))
    for name, v in s.quantities.items():
        assert np.ndim(v) in (0, 1)
        if np.ndim(v) == 1:
            assert np.shape(v) == (p.N - 1,) and not v.flags.writeable
    assert str(s).startswith("HarmonicSolution(regime " + regime)


def test_regime_functions_and_attributes():
    p = _params("1b")
    s = H.regime_1b(p)
    assert s.A == pytest.approx(p.k / np.sqrt(1 + p.gamma_mean**2))  # (A1b), computed here
    assert s.nu == pytest.approx(p.k**2 / (2 * (1 + p.gamma_mean**2)))  # (nu1b)
    assert s.eta_mean == pytest.approx(p.gamma1 / p.F)  # (etar1b)
    amp = s.A * np.abs(p.gamma_omega - p.gamma_mean) / np.sqrt((p.Kbar - 1) ** 2 + p.gamma_omega**2)
    np.testing.assert_allclose(s.eps_amp, amp, rtol=1e-12)  # (eps1b), per oscillator n = 2..N
    assert H.regime_1a(_params("1a")).regime == "1a" and H.regime_2(_params("2")).regime == "2"
    with pytest.raises(AttributeError, match="no quantity 'a1'"):
        s.a1


def test_regimes_and_rate_names():
    """The closed forms cover the classified regimes but "other"; the rates are spelled as the runs spell them."""
    from hmfreduced.regimes import REGIMES
    assert H.REGIMES == tuple(r for r in REGIMES if r != "other") == ("1a", "1b", "2")
    s = H.regime_2(_params("2"))
    assert [f"w_{kind}" for kind in H.RATE_KINDS] == ["w_Omega", "w_Gamma", "w_F"]
    assert all(isinstance(getattr(s, f"w_{kind}"), np.ndarray) for kind in H.RATE_KINDS)


def test_bad_regime_and_source():
    p = _params("1b")
    with pytest.raises(ValueError, match=r"unknown regime '3'; expected one of '1a', '1b', '2'"):
        H.solve(p, "3")
    with pytest.raises(ValueError, match="unknown regime"):
        H.conditions(p, "1c")
    with pytest.raises(ValueError, match="unknown source 'exact'"):
        H.solve(p, "1b", source="exact")


def test_paper_and_derived_differ_where_the_report_says():
    p = _params("1a")
    sp_, sd = H.regime_1a(p), H.regime_1a(p, source="derived")
    # (epsr1a) 1/K against the derived 1/(Kbar + k c): O((1 - c)/N) relative
    rel = np.max(np.abs(sd.eps - sp_.eps) / np.abs(sp_.eps))
    c = np.sqrt(1 - (p.gamma_mean / p.k) ** 2)
    assert rel == pytest.approx((1 - c) / (p.N - 1 + c), rel=1e-6)
    assert sd.eta == pytest.approx(np.arcsin(p.Gamma / p.F)) and sp_.eta == pytest.approx(p.Gamma / p.F)
    # 1b: w_1^Gamma gains -gamma_1 <eta'^2>, w_1^F the opposite
    p = _params("1b")
    a, b = H.regime_1b(p), H.regime_1b(p, source="derived")
    B2 = p.Kbar**2 / ((p.F - 1) ** 2 + p.gamma1**2)
    assert b.w_Gamma[0] - a.w_Gamma[0] == pytest.approx(-p.gamma1 * B2 / 2)
    np.testing.assert_allclose(a.w_Omega[1:], b.w_Omega[1:], rtol=1e-12)
    assert "Psi is not printed" in " ".join(a.notes) and not b.notes


def test_paper_w1_F_in_1b_exceeds_the_printed_eta_mean():
    """(w1b1) w_1^F = gamma_1 + (N-1)<gamma>A^2/2 needs the O(A^2) mean of eta, not gamma_1/F of (etar1b)."""
    p = _params("1b")
    a, b = H.regime_1b(p), H.regime_1b(p, source="derived")
    assert p.F * a.eta_mean == pytest.approx(p.gamma1)
    assert p.F * b.eta_mean == pytest.approx(a.w_F[0])


def test_conditions_are_measures():
    for regime in H.REGIMES:
        c = H.conditions(_params(regime), regime)
        assert {"sigma_gamma/<gamma>", "k/Kbar"} <= set(c)
        for name, d in c.items():
            assert set(d) == {"ratio", "holds", "meaning", "threshold"}
            assert isinstance(d["ratio"], float) and isinstance(d["holds"], bool) and d["meaning"]
    c = H.conditions(_params("1a"), "1a")
    assert c["<gamma>/k"]["holds"] and c["Kbar/F"]["holds"]
    c = H.conditions(_params("2"), "2")
    assert c["F/gamma1"]["holds"] and c["|Theta0|"]["ratio"] > 0


def test_fig2_caption_fails_reg1a():
    """Fig. 2: Kbar = 10, N = 100, <gamma> = 0.2 gives k = 0.101 < <gamma>: no locked state."""
    g = h.draw_gamma(100, 0.2, 0.05, seed=0, gamma1=0.22)
    p = h.Params.from_Kbar(100, 10.0, 100.0, g)
    c = H.conditions(p, "1a")
    assert c["<gamma>/k"]["ratio"] == pytest.approx(p.gamma_mean / 0.10101010101, rel=1e-9)
    assert not c["<gamma>/k"]["holds"]
    s = H.regime_1a(p)
    # (w1a) does not involve Phi, but no locked state exists: its rates are NaN, with the reason (issue 21)
    assert np.isnan(s.Phi) and np.all(np.isnan(s.w_F)) and f"<gamma>/k = {p.gamma_mean / p.k:.4g}" in s.reason
    d = H.summary(p, "1a", source="derived")
    assert d["quantities"]["Phi"] is None  # nan -> None in JSON
    assert d["w_F"][0] is None and "no locked state" in d["reason"]
    json.dumps(d, allow_nan=False)


@pytest.mark.parametrize("regime", H.REGIMES)
def test_summary_is_json_ready(regime):
    p = _params(regime)
    d = H.summary(p, regime)
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    for key in ("w_Omega", "w_Gamma", "w_F", "balance"):
        assert len(back[key]) == p.N and all(isinstance(x, float) for x in back[key])
    assert back["regime"] == regime and back["params"]["N"] == p.N
    assert set(back["conditions"]) == set(H.conditions(p, regime))


def test_fig3_1b_case_signs():
    """(w1b) cases A/B/C: the sign of u_n^Omega for gamma_n > <gamma> is that of Kbar - 1."""
    for Kbar, gm in ((0.8, 0.2), (2.97, 2.0), (1.188, 0.2)):
        g = h.draw_gamma(100, gm, gm / 4, seed=1, gamma1=gm)
        p = h.Params.from_Kbar(100, Kbar, 100.0, g)
        s = H.regime_1b(p)
        up = s.w_Omega[1:][p.gamma_omega > gm]
        assert np.all(np.sign(up) == np.sign(Kbar - 1))
