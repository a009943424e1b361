"""Quasi-static continuation (studies/continuation.py, studies/sweep.py): ramps, events, located switching points.

The test system is oscillator 1's entrainment at weak coupling (Kbar = 0.1, N = 20, the damping of Fig. 3A's draw):
a locked state exists above a fold F ~ gamma_1 (sin(eta) = gamma_1 / F of Eq. (9) (motphi) plus the Omega-set's
load), a running one up to F ~ 1.1, and both coexist in between (hysteresis).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.model.contract import Schedule
from hmfreduced.studies import continuation as cont
from hmfreduced.studies.axes import point_params
from hmfreduced.studies.sweep import hysteresis, report, same_state, sweep

TWO_PI = 2 * np.pi
OPTS = h.RunOptions(transient=300.0, window=4 * 16 * TWO_PI, n_sub=4)
F_RANGE = (0.1, 2.0)


def base(N=20):
    return h.Params.from_Kbar(N, 0.1, 1.0, h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22))


def switches(ds):
    return json.loads(ds.attrs["switching_points"])


@pytest.fixture(scope="module")
def coarse():
    return sweep(base(), "F", np.geomspace(*F_RANGE, 6), options=OPTS)


@pytest.fixture(scope="module")
def coarse_slow():
    return sweep(base(), "F", np.geomspace(*F_RANGE, 6), options=OPTS, ramp_factor=2.0)


@pytest.fixture(scope="module")
def fine():
    return sweep(base(), "F", np.geomspace(*F_RANGE, 48), options=OPTS)


# --------------------------------------------------------------------------- the ramp rule
def _slowest_decay(kappa, gamma):
    """The slowest decay rate of x'' + gamma x' + kappa x = 0 from the eigenvalues of its companion matrix."""
    return float(min(-np.linalg.eigvals(np.array([[0.0, 1.0], [-kappa, -gamma]])).real))


def test_relaxation_rate_is_the_slowest_mode():
    """Against the eigenvalues of each mode's companion matrix (the modes named in the module docstring)."""
    p = h.Params.from_Kbar(4, 0.5, 2.0, np.array([0.3, 0.1, 0.2, 0.9]))
    # no record: the deviations (stiffness Kbar) are the only restored modes; gamma_n = 0.9 is overdamped
    want = min([_slowest_decay(0.5, g) for g in (0.1, 0.2, 0.9)] + [0.3, p.gamma_mean])
    assert cont.relaxation_rate(p) == pytest.approx(want, rel=1e-12)
    q = h.Params.from_Kbar(4, 0.1, 0.25, np.array([0.2, 0.3, 0.3, 0.3]))
    # a locked oscillator 1 near its fold: sin(eta) = w_1^F / F = 0.24 / 0.25, stiffness F cos(eta) = 0.07
    rec = {"frequency_1": 1.0, "frequency_omega": 0.001, "R_mean": 1.0, "w1_F": 0.24}
    kappa = 0.25 * math.sqrt(1 - (0.24 / 0.25) ** 2)
    assert cont.relaxation_rate(q, rec) == pytest.approx(_slowest_decay(kappa, 0.2), rel=1e-12)
    assert cont.relaxation_rate(q, rec) < cont.relaxation_rate(q)     # critical slowing down near the fold


def test_ramp_time_rule():
    p = base()
    lam = cont.relaxation_rate(p)
    big = cont.ramp_time(p, None, 1.0, 1.5, OPTS)
    assert big == pytest.approx(2 * (0.5 / 1.5) / cont.RAMP_STEP / lam)
    assert cont.ramp_time(p, None, 1.0, 1.5, OPTS, factor=2.0) == pytest.approx(2 * big)
    assert cont.ramp_time(p, None, 1.0, 1.0001, OPTS) == pytest.approx(cont.RAMP_MIN_RELAXATIONS / lam)
    # a slowly relaxing state is capped at RAMP_MAX_TRANSIENTS transients, a transient counted as at least 50 periods
    slow = h.Params.from_Kbar(3, 0.1, 1.0, np.array([0.2, 0.005, 0.2]))
    assert cont.ramp_time(slow, None, 1.0, 1.5, OPTS) == pytest.approx(cont.RAMP_MAX_TRANSIENTS * 50 * TWO_PI)
    assert cont.ramp_time(slow, None, 1.0, 1.5, OPTS.replace(transient=1e3)) == pytest.approx(2e3)


# --------------------------------------------------------------------------- events
def _samples(n_periods, theta1, omega_set):
    t = TWO_PI * np.arange(n_periods + 1)
    return t, np.column_stack([theta1(t), *[f(t) for f in omega_set]])


def test_departure_of_synthetic_states():
    """Locked -> running is found within a window plus the persistence after it happened; a single slip and a
    drifting precession are not events; a splitting Omega-set is."""
    nu, t_star = 0.003, 100 * TWO_PI
    ref = cont.Signature(1.0, nu, 1.0)
    omega = [lambda t: nu * t, lambda t: nu * t + 0.01]
    t, th = _samples(200, lambda t: np.where(t < t_star, t, t_star + nu * (t - t_star)), omega)
    when, how = cont.departure(ref, th, t)
    assert t_star < when <= t_star + (cont.SIGNATURE_PERIODS + 1) * TWO_PI and how == "oscillator 1 slips against the force"
    t, th = _samples(200, lambda t: t - TWO_PI * np.clip((t - t_star) / TWO_PI, 0, 1), omega)
    assert cont.departure(ref, th, t) is None                        # one slip, then locked again
    t, th = _samples(200, lambda t: t, [lambda t: nu * t + 0.02 * (t / 1000) ** 2] * 2)
    assert cont.departure(ref, th, t) is None                        # the branch's own slow drift
    split = [lambda t: nu * t + np.where(t < t_star, 0, 0.3 * (t - t_star)), lambda t: nu * t - np.where(t < t_star,
                                                                                                       0, 0.3 * (t - t_star))]
    t, th = _samples(200, lambda t: t, split)
    when, how = cont.departure(ref, th, t)
    assert how == "R collapses" and t_star < when <= t_star + (cont.SIGNATURE_PERIODS + 1) * TWO_PI


def test_a_ramp_keeps_a_shallow_state_that_a_jump_knocks_off():
    """The issue's premise: from the locked state at F = 1, a jump to F = 0.235 (6 % above the fold) makes
    oscillator 1 slip for good, while the rule's ramp to the same F keeps it locked."""
    p_a, p_b = point_params(base(), F=1.0), point_params(base(), F=0.235)
    locked = h.simulate(p_a, OPTS, initial="corotating")
    assert abs(locked.frequency[0] - 1) < 1e-6
    jumped = h.simulate(p_b, OPTS, initial=locked)
    T = cont.ramp_time(p_a, {"frequency_1": 1.0, "frequency_omega": locked.frequency[1:].mean(), "R_mean": 1.0,
                             "w1_F": locked.w_F[0]}, 1.0, 0.235, OPTS)
    ramped = h.simulate(p_b, OPTS, initial=locked, transient=T + OPTS.transient, schedule=Schedule(p_a, locked.t_end, T))
    assert jumped.frequency[0] < 0.1 and abs(ramped.frequency[0] - 1) < 1e-6


# --------------------------------------------------------------------------- located switching points
def test_sweep_locates_the_loop_edges(coarse):
    sw = switches(coarse)
    assert [s["direction"] for s in sw] == ["up", "down"], report(coarse)
    for s in sw:
        assert s["located"] and s["confirmed"] and s["precision"] <= cont.DEFAULT_PRECISION
        lo, hi = sorted(s["bracket"])
        assert lo <= s["at"] <= hi and min(s["between"]) <= lo and hi <= max(s["between"])
    up, down = sw
    assert up["how"] == "oscillator 1 locks to the force" and down["how"] == "oscillator 1 slips against the force"
    # the ramp's event lags the fold (slow passage): it brackets it from beyond
    assert down["detected"] < down["at"] and up["detected"] > up["at"]
    hy = hysteresis(coarse)
    (loop,) = hy["loops"]
    assert loop["located"] and (loop["from"], loop["to"]) == (down["at"], up["at"])
    assert set(loop["regimes"]["up"]) == {"2"} and set(loop["regimes"]["down"]) == {"1b"}
    # the lower edge is the locking condition sin(eta) = gamma_1/F, raised by the Omega-set's load
    assert base().gamma1 < loop["from"] < 1.02 * base().gamma1


def test_located_edge_covers_the_truth(coarse):
    """Independently of the event detector and the bisection: a state ramped slowly (four times the rule's time)
    to twice the precision above the located lower edge stays locked over a long window, and one just below it
    slips (regimes.classify on the full window)."""
    down = switches(coarse)[1]
    at, d = down["at"], 2 * down["precision"] * down["at"]
    p_top = point_params(base(), F=0.4)
    locked = h.simulate(p_top, OPTS, initial="corotating")
    long = OPTS.replace(window=8 * 32 * TWO_PI, n_sub=8)
    out = {}
    for F in (at + d, at - d):
        p = point_params(base(), F=F)
        T = 4 * cont.ramp_time(p_top, None, 0.4, F, OPTS)
        run = h.simulate(p, long, initial=locked, transient=T + 3 * OPTS.transient, schedule=Schedule(p_top,
                                                                                                   locked.t_end, T))
        out[F] = h.classify(run).regime
    assert out == {at + d: "1b", at - d: "2"}


def test_halving_the_ramp_rate_moves_nothing_located(coarse, coarse_slow):
    assert np.allclose(coarse_slow["ramp_time"].values[:, 1:], 2 * coarse["ramp_time"].values[:, 1:], equal_nan=True)
    assert coarse["branch"].values.tolist() == coarse_slow["branch"].values.tolist()
    assert coarse["regime"].values.tolist() == coarse_slow["regime"].values.tolist()
    a, b = switches(coarse), switches(coarse_slow)
    assert len(a) == len(b) == 2
    for s, t in zip(a, b):
        assert abs(s["at"] - t["at"]) <= s["precision"] * s["at"] + t["precision"] * t["at"]
    # while the raw events on the ramps move by far more than that: the agreement is the bisection's
    assert abs(a[0]["detected"] - b[0]["detected"]) > 10 * a[0]["precision"] * a[0]["at"]


def _locked_kind(ds, d, branch):
    """'locked' or 'running' for every point of a branch (one kind per branch, or the test fails)."""
    sub = ds.sel(direction=d)
    f1 = sub["frequency_1"].values[(sub["branch"].values == branch["branch"])]
    kinds = {"locked" if abs(f - 1) < 1e-6 else "running" for f in f1}
    assert len(kinds) == 1, (d, branch, f1)
    return kinds.pop()


def test_grid_independence(coarse, fine):
    """6 and 48 points find the same branches and the same switching points within their precision."""
    hc, hf = hysteresis(coarse), hysteresis(fine)
    for d in ("up", "down"):
        # a branch is a state: oscillator 1 locked (frequency 1) or running, whatever the labels along it
        kinds = [[_locked_kind(ds, d, b) for b in hy["branches"][d]] for ds, hy in ((coarse, hc), (fine, hf))]
        assert kinds[0] == kinds[1], kinds
    assert len(hc["loops"]) == len(hf["loops"]) == 1
    a, b = switches(coarse), switches(fine)
    assert [(s["direction"], s["how"]) for s in a] == [(s["direction"], s["how"]) for s in b]
    for s, t in zip(a, b):
        assert abs(s["at"] - t["at"]) <= s["precision"] * s["at"] + t["precision"] * t["at"], (s, t)
    # the states agree where the grids meet: F = 0.1 and F = 2 are on both
    for d in ("up", "down"):
        for i, j in ((0, 0), (-1, -1)):
            assert same_state(coarse.sel(direction=d).isel(F=i), fine.sel(direction=d).isel(F=j))


def test_same_state_by_state_not_by_label(coarse):
    """Identical states with different labels are the same branch; different states with the same label are not."""
    up = coarse.sel(direction="up").isel(F=2)            # running (regime 2) at F = 0.33
    down = coarse.sel(direction="down").isel(F=2)        # locked (1b) at the same F
    rec_up = {k: float(up[k]) for k in ("frequency_1", "frequency_omega", "max_frequency_err", "w1_Omega",
                                          "w1_Omega_err", "w1_Gamma", "w1_Gamma_err", "w1_F", "w1_F_err")}
    assert same_state(rec_up | {"regime": "2"}, rec_up | {"regime": "other"})
    rec_down = {k: float(down[k]) for k in rec_up}
    assert not same_state(rec_up | {"regime": "other"}, rec_down | {"regime": "other"})
    shifted = dict(rec_up, regime="2", w1_Omega=rec_up["w1_Omega"] + 10 * (rec_up["w1_Omega_err"] + 1e-6 *
                                                                            abs(rec_up["w1_Omega"])))
    assert not same_state(rec_up | {"regime": "2"}, shifted)


@pytest.mark.slow
def test_grid_independence_N100():
    """At N = 100 (Fig. 3A's damping, the docs sweep): 6 and 48 points give the same branches and edges, and both
    edges agree within their precision with the harmonic-balance folds of the branches study (the locked state's at
    F = 0.2215777, the running state's at F = 1.0962)."""
    b = base(100)
    opts = h.RunOptions()
    ds6 = sweep(b, "F", np.geomspace(*F_RANGE, 6), options=opts)
    ds48 = sweep(b, "F", np.geomspace(*F_RANGE, 48), options=opts)
    a, c = switches(ds6), switches(ds48)
    assert [s["direction"] for s in a] == [s["direction"] for s in c] == ["up", "down"]
    for s, t in zip(a, c):
        assert abs(s["at"] - t["at"]) <= s["precision"] * s["at"] + t["precision"] * t["at"], (s, t)
    for s in a + c:
        want = 1.0962 if s["direction"] == "up" else 0.2215777
        assert abs(s["at"] - want) <= s["precision"] * s["at"] + (5e-5 if s["direction"] == "up" else 5e-8), s


def test_atlas_coexistence_marks_survive_a_grid_refinement(tmp_path, coarse):
    """The atlas's up/down starts are the same quasi-static sweeps: on 5 and on 10 points of F, the states coexist
    exactly at the values inside the sweep's located loop."""
    from hmfreduced.studies.atlas import atlas

    loop = hysteresis(coarse)["loops"][0]
    for n in (5, 10):
        F = np.geomspace(*F_RANGE, n)
        ds = atlas(base(), ("F", F), ("Kbar", [0.1]), out=tmp_path / f"a{n}.zarr", starts=("up", "down"),
                   options=OPTS, client="serial")
        inside = (F > loop["from"]) & (F < loop["to"])
        assert inside.sum() >= 2
        assert (ds["coexist"].values[0] == 1).tolist() == inside.tolist(), (n, ds["regime"].values[0].tolist())
        ramp = ds["ramp_time"].sel(start=["up", "down"]).values[0]        # (F, start); each sweep starts unramped
        assert np.all(ramp[1:, 0] > 0) and np.all(ramp[:-1, 1] > 0) and ramp[0, 0] == 0


def test_a_switch_made_by_a_too_fast_ramp_is_not_reported_as_located():
    """--ramp-time 0.001 jumps F from 1 to 0.235 and knocks the locked state off (the test above); bisection with
    slow probes then finds the state staying everywhere, the event's value included: the switching point is flagged
    as not bracketed instead of being reported as an edge."""
    ds = sweep(base(), "F", [0.235, 1.0], directions=("down",), options=OPTS.replace(initial="corotating"),
               ramp_time=1e-3)
    (sw,) = switches(ds)
    assert sw["how"] == "oscillator 1 slips against the force"
    assert sw["confirmed"] and not sw["bracketed"] and not sw["located"]
    assert "not bracketed" in report(ds)
