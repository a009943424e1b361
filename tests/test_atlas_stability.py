"""Stability in the atlas (``atlas(..., stability=k)``, ``hmfreduced atlas --stability``): every point's Lyapunov
exponents, their error bars and the verdict in the store.

Checked against independent paths: a point start's exponents are those of :func:`hmfreduced.studies.stability.simulate`
run directly from that start, an up start's those of ``hmfreduced sweep --stability`` along the same line (both
bit for bit: the same compiled runs, in one process); in regime 1a they reproduce the exact exponents of
:func:`~hmfreduced.studies.stability.floquet_1a` within their error bars. A resumed stability atlas is the
uninterrupted one; a store of other stability arguments is refused; a store without stability is unchanged.
The fast cases use CVODE at N = 4 with short windows, as tests/test_atlas.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import hmfreduced as h
from hmfreduced.cli import main
from hmfreduced.studies import stability
from hmfreduced.studies.atlas import STATUS_DONE, atlas, open_atlas
from hmfreduced.studies.axes import point_params
from hmfreduced.studies.stability import StabilityOptions, floquet_1a
from hmfreduced.studies.sweep import sweep
from tests.test_atlas import OPTS, X, Y, assert_bitwise_equal, base
from tests.test_sweep_stability import _locked_base

LOCKED_X = ("F", [20.0, 24.0])
LOCKED_Y = ("K", [8.0, 9.0])
K_EXP = 4
# the fast cases' transient is 50 tau: the tangent vectors align over 40 of it (no warning of a short alignment)
FAST_STABILITY = StabilityOptions(k=2, align=40.0)


@pytest.fixture(scope="module")
def locked(tmp_path_factory):
    """Regime 1a at N = 8 (tests/test_sweep_stability.py's case) on a 2 x 2 grid, from the co-rotating start and up
    the F sweeps, with the default run options (an alignment of one window: the exponents' documented coverage)."""
    out = tmp_path_factory.mktemp("locked") / "atlas.zarr"
    ds = atlas(_locked_base(), LOCKED_X, LOCKED_Y, out=out, starts=("corotating", "up"),
               options=h.RunOptions(), client="serial", stability=K_EXP)
    return out, ds


def test_a_point_start_has_the_exponents_of_a_direct_stability_run(locked):
    _, ds = locked
    assert ds.sizes["exponent"] == K_EXP and ds["exponents"].dims == ("K", "F", "start", "exponent")
    p = point_params(_locked_base(), F=24.0, K=9.0)
    direct = stability.simulate(p, h.RunOptions(initial="corotating"), stability=K_EXP).stability
    pt = ds.sel(F=24.0, K=9.0, start="corotating")
    assert pt["exponents"].values.tobytes() == direct.exponents.tobytes()
    assert pt["exponents_err"].values.tobytes() == direct.exponents_err.tobytes()
    assert str(pt["stability"].values) == direct.verdict


def test_an_up_start_has_the_exponents_of_the_sweep_command_along_its_line(locked):
    _, ds = locked
    sw = sweep(_locked_base(), "F", LOCKED_X[1], directions=("up",), fixed={"K": 9.0},
               options=h.RunOptions(initial="rest"), precision=None, stability=K_EXP)
    up = ds.sel(K=9.0, start="up")
    assert up["exponents"].values.tobytes() == sw["exponents"].isel(direction=0).values.tobytes()
    assert [str(v) for v in up["stability"].values] == [str(v) for v in sw["stability"].isel(direction=0).values]


def test_locked_points_are_stable_with_the_exact_1a_exponents_within_their_error_bars(locked):
    _, ds = locked
    for K in LOCKED_Y[1]:
        for F in LOCKED_X[1]:
            exact = floquet_1a(point_params(_locked_base(), F=F, K=K)).exponents[:K_EXP]
            for s in ("corotating", "up"):
                pt = ds.sel(F=F, K=K, start=s)
                assert str(pt["regime"].values) == "1a", (F, K, s)
                est, err = pt["exponents"].values, pt["exponents_err"].values
                assert np.all(np.abs(est - exact) <= err), (F, K, s, est, err, exact)
                assert str(pt["stability"].values) == "stable point"
                assert int(pt["stability_code"].values) == 0
                assert float(pt["lambda_max"].values) == float(est.max()) < 0


def test_a_resumed_stability_atlas_is_the_uninterrupted_one(tmp_path):
    ref = atlas(base(), X, Y, out=tmp_path / "ref.zarr", starts=("rest", "up"), options=OPTS, client="serial",
                stability=FAST_STABILITY)
    assert np.all(ref["status"].values == STATUS_DONE)
    assert np.all(np.isin([str(v) for v in ref["stability"].values.ravel()], stability.VERDICTS))
    out, seen = tmp_path / "r.zarr", []

    def stop_after_two(line):
        seen.append(line)
        if sum(s.startswith("stored") for s in seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atlas(base(), X, Y, out=out, starts=("rest", "up"), options=OPTS, client="serial", stability=FAST_STABILITY,
              on_event=stop_after_two)
    assert 0 < int((open_atlas(out)["status"].values == STATUS_DONE).sum()) < 8
    ds = atlas(base(), X, Y, out=out, starts=("rest", "up"), options=OPTS, client="serial", stability=FAST_STABILITY)
    assert_bitwise_equal(ds, ref)
    # other stability arguments (or none) are other arguments: refused, the store untouched
    for other in (None, 1, StabilityOptions(k=2, align=40.0, interval=10.0)):
        with pytest.raises(ValueError, match="holds another atlas"):
            atlas(base(), X, Y, out=out, starts=("rest", "up"), options=OPTS, client="serial", stability=other)
    assert_bitwise_equal(xr.open_zarr(out, chunks=None).load(), ref)


def test_a_store_without_stability_opens_and_draws_as_before(tmp_path):
    from hmfreduced.plotting.maps import plot_regime_map  # matplotlib only here

    ds = atlas(base(), X, Y, out=tmp_path / "plain.zarr", starts=("rest",), options=OPTS, client="serial")
    assert "exponent" not in ds.dims and not {"exponents", "stability", "lambda_max"} & set(ds.variables)
    assert "stability" not in open_atlas(tmp_path / "plain.zarr").attrs["atlas_spec"]
    plot_regime_map(ds, tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 0
    with pytest.raises(ValueError, match="holds another atlas"):      # adding stability is another atlas
        atlas(base(), X, Y, out=tmp_path / "plain.zarr", starts=("rest",), options=OPTS, client="serial",
              stability=FAST_STABILITY)


def test_the_command_stores_the_exponents_of_refined_points_and_netcdf_carries_them(tmp_path, capsys):
    out, nc = tmp_path / "a.zarr", tmp_path / "a.nc"
    argv = ["atlas", "--N", "4", "--Kbar", "0.1", "--F", "1", "--seed", "1", "--gamma1", "0.22", "--method", "cvode",
            "--transient", "50", "--window", str(OPTS.window), "--n-sub", "4", "--x", "F=0.4:30:2",
            "--y", "Kbar=0.1:1:2", "--starts", "rest", "--depth", "1", "--workers", "1", "--out", str(out),
            "--stability", "--exponents", "2"]
    assert main([*argv, "--netcdf", str(nc)]) == 0
    capsys.readouterr()
    with xr.open_dataset(nc) as ds:
        assert ds.sizes["exponent"] == 2
        ran = np.asarray(ds["status"].values[..., 0]) == STATUS_DONE
        assert (np.asarray(ds["level"].values)[ran] == 1).any()       # the refinement ran points
        verdicts = np.asarray([str(v) for v in ds["stability"].values[..., 0][ran]])
        assert np.all(np.isin(verdicts, stability.VERDICTS)), verdicts
        assert np.all(np.isfinite(ds["exponents"].values[..., 0, :][ran]))
        assert np.all(np.asarray(ds["stability_code"].values[..., 0])[~ran] == -1)
    # the same command resumes (nothing to do); other --exponents, or no --stability, are other arguments
    assert main(argv) == 0
    capsys.readouterr()
    for changed in ([*argv[:-1], "1"], argv[:-3]):
        assert main(changed) == 2
        err = capsys.readouterr().err
        assert "holds another atlas" in err and err.count("\n") == 1, err
