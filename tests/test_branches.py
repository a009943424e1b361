"""Pseudo-arclength continuation of the harmonic balance (hmfreduced.studies.branches), checked against direct
solutions, refinement and the full model."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.cases import CASES
from hmfreduced.harmonic import balance, floquet
from hmfreduced.studies import branches as B
from hmfreduced.studies.axes import point_params


def _weak(N=8):
    return replace(CASES["fig3A"], N=N, Kbar=0.1).params()


@pytest.mark.parametrize("form", balance.FORMS)
def test_branch_through_a_point_is_the_direct_solution(form):
    p = _weak()
    br = B.continue_branch(p, "1b", "F", 0.4, 0.6, start=0.5, harmonics=3, form=form)
    assert br.lam[0] == 0.4 and br.lam[-1] == 0.6 and "reached F = 0.6" in br.stops[1]
    direct = balance.solve(p.replace(F=0.6), "1b", 3, form=form)
    assert np.max(np.abs(br.sols[-1].x - direct.x)) < 1e-9


@pytest.mark.parametrize("param,lo,hi", [("gamma_mean", 0.15, 0.25), ("Kbar", 0.08, 0.12), ("sigma_gamma", 0.02, 0.06)])
def test_other_parameters_follow_the_axes(param, lo, hi):
    """A continuation in any axis reaches, at its end, the direct solution at the axis's parameters
    (:func:`hmfreduced.studies.axes.point_params` gives the axis its meaning)."""
    p = _weak().replace(F=0.5)
    br = B.continue_branch(p, "1b", param, lo, hi, harmonics=3, stability=False)
    assert br.lam[-1] == pytest.approx(hi)
    direct = balance.solve(point_params(p, **{param: hi}), "1b", 3)
    assert np.max(np.abs(br.sols[-1].x - direct.x)) < 1e-9


def test_fold_does_not_move_when_the_step_is_refined():
    """Halving and quartering the continuation step moves the locked branch's fold by less than the sum of the
    precisions it states."""
    p = _weak()
    res = [B.branches(p, "F", 0.2, 0.3, regimes=("1b",), harmonics=5, ds_max=0.1 / n, stability=False)
           for n in (10, 20, 40)]
    f = [float(r.special_F.values[0]) for r in res]
    pr = [float(r.special_precision.values[0]) for r in res]
    assert all(r.special_kind.values.tolist() == ["fold"] for r in res)
    assert abs(f[0] - f[1]) <= pr[0] + pr[1] and abs(f[1] - f[2]) <= pr[1] + pr[2]
    assert max(pr) < 1e-8


def test_weak_coupling_loop():
    """Kbar = 0.1 (Fig. 3A's damping, N = 8): the locked branch (1b) folds just above the locking condition F =
    gamma_1 (the Omega-set's load and the coupling's modulation raise it); the running one (2) loses stability by
    period doubling (a multiplier through -1) and regains it before its own fold; every special point is where its
    indicator changes sign."""
    p = _weak()
    a = B.branches(p, "F", 0.15, 1.2, harmonics=5)
    assert "fold" in a.attrs["summary"] and "period doubling" in a.attrs["summary"]
    assert "summary:" in repr(a) and a.attrs["summary"][:30] in repr(a)
    edges = B.loop_edges(a)
    lock = edges["1b"][0]["folds"][0]
    assert p.gamma1 < lock < 0.261                 # the coarse sweep's lower edge lies above it
    kinds = a.special_kind.values
    running = a.regime.values[a.special_branch.values] == "2"
    pd = np.sort(a.special_F.values[(kinds == "period-doubling") & running])
    fold2 = a.special_F.values[(kinds == "fold") & running]
    assert pd.size == 2 and fold2.size == 1 and pd[1] < fold2[0]
    for F, want in ((0.5 * (lock + pd[0]), "stable"), (0.5 * (pd[0] + pd[1]), "unstable"),
                    (0.5 * (pd[1] + fold2[0]), "stable")):
        st = floquet.stability(balance.solve(p.replace(F=F), "2", 5))
        assert st.verdict == want, (F, st.verdict)
    for F in pd:                                   # at a period doubling the deciding multiplier is -1
        st = floquet.stability(balance.solve(p.replace(F=F), "2", 5))
        assert abs(st.deciding + 1) < 1e-6


def test_dataset_holds_what_the_summary_says(tmp_path):
    from hmfreduced.studies.record import save_dataset

    p = _weak()
    ds = B.branches(p, "F", 0.4, 0.6, regimes=("1b",), harmonics=3)
    assert ds.attrs["summary"].startswith("1 branch, 1 stable")
    v = ds.valid.values[0]
    assert ds.F.values[0][v].min() == 0.4 and ds.F.values[0][v].max() == pytest.approx(0.6)
    w = ds.w1_F.values[0][v]
    direct = balance.solve(p.replace(F=0.6), "1b", 3).rates()
    assert w[-1] == pytest.approx(direct[2][0], rel=1e-9)
    assert ds.wn_Omega.values[0][v][-1] == pytest.approx(direct[0][1:], rel=1e-7, abs=1e-12)
    assert ds.unknowns.sizes["unknown"] == 2 * 7 + 1 and str(ds.unknown.values[-1]) == "Omega"
    save_dataset(ds, tmp_path / "b.nc")
    import xarray as xr

    with xr.open_dataset(tmp_path / "b.nc", engine="h5netcdf") as back:
        assert back.attrs["summary"] == ds.attrs["summary"] and back.sizes == ds.sizes


def test_bad_continuation_input():
    p = _weak()
    for args, msg in ((("X", 0, 1), "unknown continuation parameter"), (("F", 1, 0.5), "lo < hi"),
                      (("F", -1, 1), "> 0"), (("N", 2, 5), "unknown continuation parameter")):
        with pytest.raises(ValueError, match=msg):
            B.branches(p, *args)
    with pytest.raises(ValueError, match="start F = 2 is outside"):
        B.continue_branch(p, "1b", "F", 0.4, 0.6, start=2.0)
    with pytest.raises(h.SolverError, match="no steady state of regime 1b"):
        B.branches(p.replace(gamma=np.r_[3.0, p.gamma[1:]]), "F", 0.1, 1.0, regimes=("1b",))


@pytest.mark.slow
def test_weak_coupling_loop_at_N100():
    """The same at N = 100: the folds at F = 0.22158 and 1.0962, the running state period-doubling at 0.7024 and
    regaining stability at 0.9784, for both reduced models (their difference is O(sigma_gamma^2))."""
    for form in balance.FORMS:
        ds = B.branches(_weak(100), "F", 0.15, 1.2, harmonics=5, form=form)
        kind, F = ds.special_kind.values, ds.special_F.values
        folds, pd = np.sort(F[kind == "fold"]), np.sort(F[kind == "period-doubling"])
        assert folds.size == 2 and pd.size == 2, ds.attrs["summary"]
        assert folds == pytest.approx([0.22158, 1.0962], abs=2e-3) and pd == pytest.approx([0.7024, 0.9784], abs=5e-3)


def _full_start(s):
    """The full model's state at tau = 0 on an HB orbit: theta_1 = -eta, theta_n = -psi + eps_n - <eps>."""
    _, q, v = s.samples(phi=np.array([0.0]))
    e, de = q[2:, 0] - q[2:, 0].mean(), v[2:, 0] - v[2:, 0].mean()
    return np.concatenate([[-q[0, 0]], -q[1, 0] + e, [1 - v[0, 0]], 1 - v[1, 0] + de])


@pytest.mark.slow
def test_weak_coupling_edges_against_the_full_model():
    """N = 100, Kbar = 0.1: the full model started on the locked orbit stays locked just above the 1b fold and
    unlocks below it; started on the running orbit just below the running branch's fold it runs, and locks just
    past it; where the period-1 running orbit is stable again (F = 1.0, past the second period doubling) the full
    model's w_1^F equals the harmonic balance's."""
    p = _weak(100)
    ds = B.branches(p, "F", 0.15, 1.2, harmonics=5)
    kind, F, br = ds.special_kind.values, ds.special_F.values, ds.special_branch.values
    lock = F[(kind == "fold") & (ds.regime.values[br] == "1b")][0]
    run_fold = F[(kind == "fold") & (ds.regime.values[br] == "2")][0]
    on = balance.solve(p.replace(F=lock + 1e-3), "1b", 5)
    assert h.classify(h.simulate(p.replace(F=lock + 1e-3), initial=_full_start(on))).regime == "1b"
    assert h.classify(h.simulate(p.replace(F=lock - 7e-3), initial=_full_start(on))).regime == "2"
    s = balance.solve(p.replace(F=1.0), "2", 5)
    assert floquet.stability(s).verdict == "stable"
    r = h.simulate(p.replace(F=1.0), initial=_full_start(s))
    assert h.classify(r).regime == "2" and r.w_F[0] == pytest.approx(s.rates()[2][0], rel=1e-3)
    below = balance.solve(p.replace(F=run_fold - 4e-3), "2", 5)
    assert h.classify(h.simulate(p.replace(F=run_fold - 4e-3), initial=_full_start(below))).regime == "2"
    assert h.classify(h.simulate(p.replace(F=run_fold + 4e-3), initial=_full_start(below))).regime == "1b"
