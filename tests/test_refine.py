"""Adaptive refinement of the atlas (studies.refine): the refined atlas against a uniform one on its fine grid, a
resumed refined atlas against an uninterrupted one, and the coexistence summary's branch test.

Runs as tests/test_atlas.py's: CVODE at N = 4, short windows (the refinement does not depend on the method).
"""

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.studies import refine, store
from hmfreduced.studies.atlas import atlas, map_table
from tests.test_atlas import OPTS, assert_bitwise_equal, base, cluster  # noqa: F401,F811 -- the cluster fixture

X = ("F", [0.1, 1.0, 30.0])
Y = ("Kbar", [0.1, 1.0])
DEPTH = 2
# the closed forms' errors at N = 4 and short windows cross the contours nearly everywhere: refine by state
BY = ("regime", "branch")


@pytest.fixture(scope="module")
def refined(tmp_path_factory):
    out = tmp_path_factory.mktemp("refined") / "r.zarr"
    return out, atlas(base(), X, Y, out=out, starts=("rest",), options=OPTS, client="serial", depth=DEPTH,
                      refine_by=BY)


def test_fine_axis():
    v = refine.fine_axis([0.1, 0.4, 1.6], 2)
    assert v.size == 9 and v[0] == 0.1 and v[4] == 0.4 and v[8] == 1.6
    assert np.allclose(np.diff(np.log(v)), np.log(2.0) / 2)          # log axis: geometric steps
    w = refine.fine_axis([0.0, 1.0], 3)
    assert np.allclose(w, np.linspace(0, 1, 9))


def test_refined_equals_the_uniform_fine_grid(refined, tmp_path):
    """Where a point ran, it equals the uniform fine atlas's point bit for bit (a point from rest depends on its
    parameters only); where none ran, the map's value (the nearest point's) is the uniform atlas's regime."""
    _, ds = refined
    fx, fy = refine.fine_axis(X[1], DEPTH), refine.fine_axis(Y[1], DEPTH)
    uni = atlas(base(), (X[0], fx), (Y[0], fy), out=tmp_path / "u.zarr", starts=("rest",), options=OPTS,
                client="serial")
    level = ds["level"].values
    assert level.max() == DEPTH and (level == 0).sum() == 6
    ran = level >= 0
    a, b = ds.sel(start="rest"), uni.sel(start="rest")
    for k in ("w1_Omega", "w1_Gamma", "frequency_1", "err_w1_Omega"):
        assert np.asarray(a[k].values)[ran].tobytes() == np.asarray(b[k].values)[ran].tobytes(), k
    assert [str(r) for r in a["regime"].values[ran]] == [str(r) for r in b["regime"].values[ran]]
    filled = refine.filled(ds).sel(start="rest")
    assert (filled["regime"].values == b["regime"].values).all()
    # the refinement did not run everything: the cells whose corners agree were left
    assert ran.sum() < ran.size
    assert "refined:" in map_table(ds)


@pytest.mark.slow        # ~25 s (make test-slow); the stability atlas's resume test stays in the default run
def test_resumed_refined_atlas_equals_an_uninterrupted_one(tmp_path):
    """Interrupted inside level 1 (points and an up sweep along the refined F values), then resumed."""
    kw = dict(starts=("rest", "up"), options=OPTS, client="serial", depth=1, refine_by=BY)
    whole = atlas(base(), X, Y, out=tmp_path / "w.zarr", **kw)
    assert (whole["level"].values == 1).any()
    out = tmp_path / "i.zarr"
    seen = []

    def stop_in_level_1(line):
        seen.append(line)
        after = [s for s in seen[next((k for k, s in enumerate(seen) if "level 1" in s), len(seen)):]]
        if sum(s.startswith("stored") for s in after) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atlas(base(), X, Y, out=out, **kw, on_event=stop_in_level_1)
    st = store.open_atlas(out)["status"].values
    assert 0 < (st == store.STATUS_DONE).sum() < st.size
    ds = atlas(base(), X, Y, out=out, **kw)
    assert_bitwise_equal(ds.drop_attrs(), whole.drop_attrs())


def test_coexistence_tells_branches_of_one_regime_apart():
    """A locked and a running oscillator 1 in one regime label are different states, and so are two states whose
    w_1^Omega differ beyond their error bars (the sweeps' test of one state); agreement within them is one state."""
    shape = (1, 1, 2)
    fields = {k: np.zeros(shape) for k in store.SIGNATURE_FIELDS}
    fields.update(regime=np.full(shape, "2", dtype=object), frequency_omega=np.full(shape, 1e-3),
                  frequency_1=np.array([[[1.0, 4e-3]]]), max_frequency_err=np.full(shape, 1e-7),
                  w1_Omega=np.full(shape, -1e-3), w1_Omega_err=np.full(shape, 1e-8))
    status = np.full(shape, store.STATUS_DONE, "i1")
    assert store.summarize(fields, status)[0][0, 0] == 1
    fields["frequency_1"] = np.full(shape, 4e-3)
    assert store.summarize(fields, status)[0][0, 0] == 0
    fields["w1_Omega"] = np.array([[[-1e-3, -1.001e-3]]])
    assert store.summarize(fields, status)[0][0, 0] == 1


def test_check_refinement():
    assert refine.check_refinement(3, ("regime",), 10, 8, 4) == (3, ("regime",))
    with pytest.raises(ValueError, match="depth must be an integer >= 0"):
        refine.check_refinement(-1, refine.CRITERIA, 10, 8, 4)
    # (10 - 1) 2^7 + 1 = 1153 by (8 - 1) 2^7 + 1 = 897
    with pytest.raises(ValueError, match=r"depth 7 makes a fine grid of 897 x 1153 = 1034241 cells \(up to 4136964 "):
        refine.check_refinement(7, refine.CRITERIA, 10, 8, 4)
    with pytest.raises(ValueError, match="unknown refinement criterion rate"):
        refine.check_refinement(1, ("regime", "rate"), 10, 8, 4)
    assert h.RunOptions(error_target=1e-3).error_target == 1e-3


def test_refined_atlas_on_a_users_client_equals_serial(refined, cluster, tmp_path):  # noqa: F811
    """The levels after the first are submitted to the same user's client (a distributed.Client is honoured)."""
    _, client = cluster
    ds = atlas(base(), X, Y, out=tmp_path / "d.zarr", starts=("rest",), options=OPTS, client=client, depth=DEPTH,
               refine_by=BY)
    assert_bitwise_equal(ds, refined[1])


@pytest.mark.slow        # ~16 s (make test-slow)
def test_cli_refined_atlas_with_the_run_length_from_the_state(tmp_path, capsys):
    """``hmfreduced atlas --depth 1 --error-target ...``: the store holds the levels, the figures are drawn from
    the refined points, the table shows the given grid and says how many points refined it."""
    from hmfreduced.cli import main

    out = tmp_path / "c.zarr"
    argv = ["atlas", "--N", "4", "--Kbar", "0.1", "--F", "1", "--gamma-mean", "0.2", "--gamma-std", "0.05",
            "--seed", "1", "--gamma1", "0.22", "--method", "cvode", "--x", "F=0.1:30:3:log", "--y", "Kbar=0.1:1:2:log",
            "--starts", "rest", "--depth", "1", "--refine", "regime,branch", "--error-target", "1e-3",
            "--workers", "1", "--out", str(out), "--figures", str(tmp_path / "fig")]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "refined:" in text
    ds = store.open_atlas(out)
    assert ds.sizes["F"] == 5 and ds.sizes["Kbar"] == 3 and int(ds["level"].max()) == 1
    assert "error_target" in ds.attrs["atlas_spec"] and '"depth": 1' in ds.attrs["atlas_spec"]
    assert (tmp_path / "fig" / "regime_map.png").stat().st_size > 0
    assert (tmp_path / "fig" / "validity_map.png").stat().st_size > 0
