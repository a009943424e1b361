"""The invariants checked on every run (issue 27 item 3): the balance w_n^Omega + w_n^Gamma + w_n^F = 0 and the sum rule
sum_{n>=2} w_n^Omega = 0 against their error bars, flagged in the Run, its JSON, the stores and the commands' warnings.

What is measured here, honestly: dop853 keeps both invariants well inside their bars even at rtol = 1e-2 (the bars
carry an integration floor that grows with rtol), and so does rk4 up to dt = 1.5. A too-coarse rk4 step (dt = 2.8,
2.2 steps per forcing period) breaks the balance beyond its bar: that is the run this file provokes. Not caught: at
rk4 dt = 1 w_1^Omega is off by 23 % (-0.0345 +- 0.0014 against -0.02796) while both invariants hold; the invariants
test the energy bookkeeping, not the accuracy of a trajectory.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.cli import main
from hmfreduced.solve.result import INVARIANT_TOLERANCE
from hmfreduced.studies.record import point_record, record_arrays

P = h.Params.from_Kbar(10, 0.8, 1.0, h.draw_gamma(10, 0.2, 0.05, seed=1, gamma1=0.22))
RUN = dict(transient=300.0, window=8 * 12 * 2 * math.pi)
# 2.2 steps per forcing period: far beyond the paper's 2 pi/100; the balance fails beyond its bar (measured 3x)
COARSE_DT = 2.8


@pytest.fixture(scope="module")
def coarse():
    return h.simulate(P, method="rk4", dt=COARSE_DT, **RUN)


@pytest.mark.parametrize("kw", [dict(), dict(rtol=1e-4, atol=1e-6), dict(rtol=1e-2, atol=1e-2),
                                dict(method="rk4"), dict(method="rk4", dt=1.5)], ids=str)
def test_invariants_hold_within_the_bars(kw):
    inv = h.simulate(P, **RUN, **kw).invariants
    assert inv["ok"], inv
    assert inv["balance_excess"] <= INVARIANT_TOLERANCE and inv["sum_rule_excess"] <= INVARIANT_TOLERANCE


def test_a_too_coarse_step_is_flagged(coarse):
    inv = coarse.invariants
    assert not inv["ok"] and inv["balance_excess"] > INVARIANT_TOLERANCE
    d = coarse.to_dict()
    assert d["invariants"]["ok"] is False
    assert "FAIL beyond the error bars" in coarse.summary()


def test_the_sum_rule_bar_is_the_sum_of_the_omega_set_bars():
    """A sum-rule violation alone (the balance kept: w_Gamma moved with w_Omega) is flagged when it exceeds the
    sum of the per-oscillator bars of n >= 2, not at one bar."""
    run = h.simulate(P, **RUN)
    bar = float(np.sum(run.w_Omega_err[1:]))
    for factor, ok in ((0.5, True), (2.0, False)):
        shift = np.zeros(P.N)
        shift[1:] = factor * bar / (P.N - 1)
        moved = dataclasses.replace(run, w_Omega=run.w_Omega + shift, w_Gamma=run.w_Gamma - shift)
        assert moved.invariants["ok"] is ok, (factor, moved.invariants)
        assert moved.invariants["sum_rule_excess"] == pytest.approx(factor, rel=1e-3)


def test_nan_rates_never_claim_success():
    run = h.simulate(P, **RUN)
    w = run.w_F.copy()
    w[3] = np.nan
    assert not dataclasses.replace(run, w_F=w).invariants["ok"]


def test_the_point_record_carries_the_flag(coarse):
    rec = record_arrays(point_record(coarse), P.N)
    assert rec["invariants_ok"] == 0.0 and rec["invariant_excess"] > INVARIANT_TOLERANCE
    good = record_arrays(point_record(h.simulate(P, **RUN)), P.N)
    assert good["invariants_ok"] == 1.0 and good["invariant_excess"] <= INVARIANT_TOLERANCE


def test_simulate_warns_in_one_line(capsys):
    argv = ["simulate", "--N", "10", "--Kbar", "0.8", "--F", "1", "--seed", "1", "--gamma1", "0.22", "--transient",
            "300", "--window", str(RUN["window"]), "--method", "rk4", "--json"]
    assert main([*argv, "--dt", str(COARSE_DT)]) == 0
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hmfreduced simulate: warning: the invariants fail"), lines
    assert json.loads(out)["invariants"]["ok"] is False
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert err == "" and json.loads(out)["invariants"]["ok"] is True


def test_sweep_store_and_warning(capsys, tmp_path):
    """The sweep's Dataset holds the flag per point and the command says how many are flagged, in one line."""
    import xarray as xr

    out = tmp_path / "s.nc"
    argv = ["sweep", "--N", "10", "--Kbar", "0.8", "--seed", "1", "--gamma1", "0.22", "--transient", "300",
            "--window", str(RUN["window"]), "--method", "rk4", "--dt", str(COARSE_DT), "--param", "F=1:1.1:2",
            "--directions", "up", "--ramp-time", "100", "--out", str(out)]
    assert main(argv) == 0
    _, err = capsys.readouterr()
    ds = xr.open_dataset(out)
    flagged = int((ds["invariants_ok"].values == 0).sum())
    assert flagged >= 1
    lines = [ln for ln in err.strip().splitlines() if "invariants" in ln]
    assert lines == [f"hmfreduced sweep: warning: {flagged} of {ds['invariants_ok'].size} points have invariants "
                     f"that fail beyond their error bars (variable 'invariants_ok' = 0): their rates are not to be "
                     f"trusted"], err
