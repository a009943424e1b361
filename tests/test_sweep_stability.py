"""Stability along a sweep (hmfreduced.studies.sweep.point_stability, ``sweep --stability``): each visited point's
Lyapunov exponents, checked against the exact exponents of the locked state (regime 1a), and the command's bad
input (one line, exit 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

import hmfreduced as h
from hmfreduced.cli import main
from hmfreduced.studies import stability
from hmfreduced.studies.axes import point_params
from hmfreduced.studies.stability import floquet_1a
from hmfreduced.studies.sweep import sweep

TWO_PI = 2 * math.pi


def _locked_base():
    """Regime 1a at N = 8 (tests/test_stability.py's case): <gamma>/k = 0.1, Gamma/F <= 0.04."""
    return h.Params(N=8, K=8.0, F=20.0, gamma=h.draw_gamma(8, 0.1, 0.02, seed=4))


@pytest.fixture(scope="module")
def locked_sweep():
    base = _locked_base()
    ds = sweep(base, "F", np.array([20.0, 24.0]), directions=("up",), options=h.RunOptions(initial="corotating"),
               precision=None, stability=4)
    return base, ds


def test_each_point_of_a_locked_sweep_has_the_exact_exponents_within_its_error_bars(locked_sweep):
    base, ds = locked_sweep
    assert ds.sizes["exponent"] == 4
    for i, F in enumerate(ds["F"].values):
        pt = ds.isel(direction=0, F=i)
        assert str(pt["regime"].values) == "1a"
        exact = floquet_1a(point_params(base, F=float(F))).exponents[:4]
        est, err = pt["exponents"].values, pt["exponents_err"].values
        assert np.all(np.abs(est - exact) <= err), (F, est, err, exact)
        assert str(pt["stability"].values) == "stable point"
        assert float(pt["lambda_max"].values) == pytest.approx(float(est.max()))


def test_without_stability_a_sweep_has_no_exponents(locked_sweep):
    base, _ = locked_sweep
    ds = sweep(base, "F", np.array([20.0]), directions=("up",), options=h.RunOptions(initial="corotating"),
               precision=None)
    assert "exponent" not in ds.dims and "exponents" not in ds


def test_bad_stability_options_are_refused_before_any_work():
    with pytest.raises(ValueError, match="2N"):
        sweep(_locked_base(), "F", np.array([20.0]), stability=17)


P = ["--N", "3", "--Kbar", "0.5", "--seed", "1", "--transient", "0", "--window", str(24 * TWO_PI), "--n-sub", "2",
     "--param", "F=1:2:2", "--precision", "0.05"]


@pytest.mark.parametrize("extra, word", [
    (["--exponents", "2"], "--stability"),
    (["--reorth-interval", "3"], "--stability"),
    (["--stability", "--exponents", "0"], "--exponents"),
    (["--stability", "--exponents", "7"], "--exponents"),
    (["--stability", "--reorth-interval", "-1"], "--reorth-interval"),
    (["--stability", "--exponents", "x"], "--exponents"),
    (["--exact-exponents", "never"], "--stability"),
    (["--stability", "--exact-exponents", "yes"], "--exact-exponents"),
])
def test_sweep_stability_bad_input(extra, word, capsys):
    assert main(["sweep", *P, *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0] and "Traceback" not in err[0], err


def test_sweep_stability_on_the_command_line_writes_the_exponents(tmp_path, capsys):
    out = tmp_path / "s.nc"
    assert main(["sweep", *P, "--directions", "up", "--stability", "--exponents", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    with xr.open_dataset(out) as ds:
        assert ds.sizes["exponent"] == 2
        verdicts = np.asarray([str(v) for v in ds["stability"].values.ravel()])
        exps = ds["exponents"].values.reshape(verdicts.size, 2)
        computed = np.isin(verdicts, stability.VERDICTS)
        assert computed.any() and np.all(computed | np.char.startswith(verdicts, "not computed")), verdicts
        assert np.all(np.isfinite(exps[computed]))
