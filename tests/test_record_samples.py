"""A point's record fits its amplitudes (A, nu, eta ... of studies.measure) over the run's own last periods: a run
shorter than the fit's span is sampled over all of it, and a run whose length the state decides (error_target) is
sampled before its own end, not the fixed run's."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.cases import CASES
from hmfreduced.studies.record import run_with_record


def test_a_run_shorter_than_the_fit_is_sampled_over_all_of_it():
    p = h.Params.from_Kbar(3, 0.5, 2.0, h.draw_gamma(3, 0.2, 0.05, seed=1))
    with pytest.warns(RuntimeWarning, match="fewer than 12 forcing periods"):
        run, rec = run_with_record(p, h.RunOptions(transient=0.0, window=25.0, n_sub=2))
    assert run is not None and rec["regime"] != "failed", rec.get("reason")
    assert run.t[0] >= 0.0 and run.t[-1] == pytest.approx(run.t_end)


def test_a_run_that_stops_when_stationary_fits_before_its_own_end():
    p = replace(CASES["fig3A"], N=20).params()
    short, rec_s = run_with_record(p, h.RunOptions(error_target=1e-3))
    fixed, rec_f = run_with_record(p, h.RunOptions())
    assert short.t_end < 0.5 * fixed.t_end                    # it did stop early
    assert short.t[-1] == pytest.approx(short.t_end)
    assert rec_s["regime"] == rec_f["regime"] == "1b"
    for k in ("A", "nu", "eta"):
        assert np.isfinite(rec_s[k]) and rec_s[k] == pytest.approx(rec_f[k], rel=1e-4), k
