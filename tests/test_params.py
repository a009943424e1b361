import math

import numpy as np
import pytest

from hmfreduced import Params, draw_gamma, nondimensionalize


def test_derived_quantities():
    g = np.array([0.3, 0.1, 0.2, 0.3])
    p = Params(N=4, K=2.0, F=5.0, gamma=g)
    assert p.Kbar == pytest.approx(1.5)
    assert p.k == pytest.approx(0.5)
    assert p.Kbar / p.k == pytest.approx(p.N - 1)
    assert p.gamma1 == 0.3
    assert p.gamma_mean == pytest.approx(0.2)          # over the Omega-set only
    assert p.Gamma == pytest.approx(0.9)
    assert p.sigma_gamma == pytest.approx(np.std([0.1, 0.2, 0.3]))


def test_from_Kbar_roundtrip_and_replace():
    g = draw_gamma(7, 0.2, 0.05, seed=1)
    p = Params.from_Kbar(7, 0.8, 100.0, g)
    assert p.Kbar == pytest.approx(0.8)
    assert p.K == pytest.approx(0.8 * 7 / 6)
    assert Params.from_dict(p.to_dict()) == p
    q = p.replace(Kbar=2.0)
    assert q.Kbar == pytest.approx(2.0) and q.F == p.F
    assert hash(p) == hash(Params.from_dict(p.to_dict()))


def test_gamma_is_read_only_copy():
    g = np.array([0.1, 0.2])
    p = Params(N=2, K=1.0, F=1.0, gamma=g)
    g[0] = 5.0
    assert p.gamma[0] == 0.1
    with pytest.raises(ValueError):
        p.gamma[0] = 1.0


@pytest.mark.parametrize("kwargs, word", [
    (dict(N=1, K=1.0, F=1.0, gamma=[0.1]), "N"),
    (dict(N=2.5, K=1.0, F=1.0, gamma=[0.1, 0.1]), "N"),
    (dict(N=2, K=float("nan"), F=1.0, gamma=[0.1, 0.1]), "K"),
    (dict(N=2, K=-1.0, F=1.0, gamma=[0.1, 0.1]), "K"),
    (dict(N=2, K=1.0, F=-0.1, gamma=[0.1, 0.1]), "F"),
    (dict(N=2, K=1.0, F=float("inf"), gamma=[0.1, 0.1]), "F"),
    (dict(N=3, K=1.0, F=1.0, gamma=[0.1, 0.1]), "length"),
    (dict(N=2, K=1.0, F=1.0, gamma=[[0.1, 0.1]]), "one-dimensional"),
    (dict(N=2, K=1.0, F=1.0, gamma=[0.1, 0.0]), "gamma"),
    (dict(N=2, K=1.0, F=1.0, gamma=[0.1, -0.2]), "gamma"),
    (dict(N=2, K=1.0, F=1.0, gamma=[0.1, float("nan")]), "gamma"),
    (dict(N=2, K="x", F=1.0, gamma=[0.1, 0.1]), "K"),
])
def test_bad_input_names_the_parameter(kwargs, word):
    with pytest.raises(ValueError, match=word):
        Params(**kwargs)


def test_draw_gamma_seeded_and_positive():
    a = draw_gamma(100, 0.2, 0.05, seed=7)
    b = draw_gamma(100, 0.2, 0.05, seed=7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, draw_gamma(100, 0.2, 0.05, seed=8))
    assert a.mean() == pytest.approx(0.2, abs=0.02)
    # 2% of Normal(0.2, 0.1) is negative: those are redrawn, the rest untouched
    c = draw_gamma(2000, 0.2, 0.1, seed=1)
    raw = np.random.default_rng(1).normal(0.2, 0.1, 2000)
    assert np.all(c > 0)
    assert np.array_equal(c[raw > 0], raw[raw > 0])
    with pytest.raises(ValueError, match="non-positive"):
        draw_gamma(1000, 0.2, 0.5, seed=1)      # ~34% negative: not a damping distribution
    d = draw_gamma(10, 0.2, 0.05, seed=7, gamma1=10.0)
    assert d[0] == 10.0 and np.array_equal(d[1:], draw_gamma(10, 0.2, 0.05, seed=7)[1:])
    with pytest.raises(ValueError, match="gamma1"):
        draw_gamma(10, 0.2, 0.05, gamma1=-1.0)


def test_nondimensionalize():
    d = nondimensionalize(omega=2.0, K=8.0, F=40.0, gamma=[0.4, 0.2])
    assert d["K"] == 2.0 and d["F"] == 10.0
    assert np.allclose(d["gamma"], [0.2, 0.1]) and d["rate_scale"] == 8.0
    with pytest.raises(ValueError, match="omega"):
        nondimensionalize(omega=0.0, K=1.0, F=1.0, gamma=[0.1, 0.1])
    assert math.isclose(nondimensionalize(1.0, 1.0, 1.0, [1.0, 1.0])["K"], 1.0)
