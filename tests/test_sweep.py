import json

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced import harmonic
from hmfreduced.cli import main
from hmfreduced.model.contract import Schedule
from hmfreduced.studies.atlas import atlas
from hmfreduced.studies.axes import check_axes, parse_axis, point_params
from hmfreduced.studies.measure import fit_t_eval
from hmfreduced.studies.record import save_dataset
from hmfreduced.studies.sweep import hysteresis, report, sweep

TWO_PI = 2 * np.pi
OPTS = h.RunOptions(transient=150.0, window=4 * 16 * TWO_PI, n_sub=4)
RUN_ARGS = ["--transient", "150", "--window", str(4 * 16 * TWO_PI), "--n-sub", "4"]


def weak_coupling_base(N=6):
    """Kbar = 0.1 (k = 0.02 << <gamma>): oscillator 1 is nearly a single forced pendulum, Eq. (motsingle)."""
    return h.Params.from_Kbar(N, 0.1, 1.0, h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22))


def test_point_params():
    base = h.Params.from_Kbar(5, 1.0, 2.0, np.array([0.3, 0.1, 0.2, 0.3, 0.4]))
    p = point_params(base, F=7.0, Kbar=3.0, gamma1=0.9, gamma_mean=0.5)
    assert p.F == 7.0 and p.Kbar == pytest.approx(3.0) and p.gamma1 == 0.9
    assert p.gamma_mean == pytest.approx(0.5) and np.allclose(p.gamma[1:] / p.gamma[1:].mean(),
                                                             base.gamma[1:] / base.gamma[1:].mean())
    q = point_params(base, sigma_gamma=0.01)
    assert q.sigma_gamma == pytest.approx(0.01) and q.gamma_mean == pytest.approx(base.gamma_mean)
    r = point_params(base, N=9)
    assert r.N == 9 and r.Kbar == pytest.approx(base.Kbar) and r.gamma1 == base.gamma1
    assert r.gamma_mean == pytest.approx(base.gamma_mean) and r.sigma_gamma == pytest.approx(base.sigma_gamma)
    assert point_params(base, N=5) == base
    with pytest.raises(ValueError, match="unknown axis"):
        point_params(base, M=3)
    with pytest.raises(ValueError, match="non-positive"):
        point_params(base, sigma_gamma=1.0)


@pytest.mark.parametrize("text, match", [
    ("F=1:2", "NAME=lo:hi:n"), ("X=1:2:3", "unknown axis"), ("F=1:2:0", "n >= 1"), ("F=0:2:3:log", "positive"),
    ("F=-1:2:3:log", "positive"), ("F=2:1:3", "empty range"), ("F=1:1:3", "empty range"), ("N=2:3:5", "distinct"),
    ("F=1:2:3:lin", "NAME=lo:hi:n"), ("F=1:inf:3", "finite"),
])
def test_parse_axis_refuses(text, match):
    with pytest.raises(ValueError, match=match):
        parse_axis(text)


def test_parse_axis_and_check_axes():
    assert parse_axis("F=1:100:3:log")[1] == pytest.approx([1, 10, 100])
    assert parse_axis("N=10:40:4")[1].tolist() == [10, 20, 30, 40]
    base = weak_coupling_base()
    with pytest.raises(ValueError, match="same axis twice"):
        check_axes(base, [parse_axis("F=1:2:2"), parse_axis("F=3:4:2")])
    with pytest.raises(ValueError, match="K or Kbar"):
        check_axes(base, [parse_axis("K=1:2:2"), parse_axis("Kbar=3:4:2")])
    with pytest.raises(ValueError, match="gamma1=0"):
        check_axes(base, [parse_axis("gamma1=0:1:2")])


def test_sweep_is_one_continuous_history():
    """Every point starts where the previous one ended (the force's phase continues) and first ramps the parameter
    smoothly from the previous value; down starts where up ended (no ramp: the same value)."""
    ds = sweep(weak_coupling_base(), "F", [0.3, 3.0], options=OPTS)
    up, down = ds.sel(direction="up"), ds.sel(direction="down")
    assert float(up["t_start"][0]) == 0.0
    assert float(up["t_start"][1]) == float(up["t_end"][0])
    assert float(down["t_start"][1]) == float(up["t_end"][1])       # down begins at the top value
    assert float(down["t_start"][0]) == float(down["t_end"][1])
    assert ds["order"].sel(direction="down").values.tolist() == [3.0, 2.0]
    T = float(up["ramp_time"][1])
    assert float(up["ramp_time"][0]) == 0.0 and float(down["ramp_time"][1]) == 0.0 and T > 0
    assert float(up["ramp_rate"][1]) == pytest.approx(2.7 / T)
    # the ramp ends before the point's own transient and window: ramp + transient + window
    assert float(up["t_end"][1]) - float(up["t_start"][1]) == pytest.approx(T + OPTS.transient + OPTS.window)
    # a continued point is a ramped continuation: simulate(initial=previous run, schedule=the ramp), bitwise
    p_a, p_b = point_params(weak_coupling_base(), F=0.3), point_params(weak_coupling_base(), F=3.0)
    prev = h.simulate(p_a, OPTS, t_eval=fit_t_eval(float(up["t_end"][0])))
    again = h.simulate(p_b, OPTS, initial=prev, transient=T + OPTS.transient, schedule=Schedule(p_a, prev.t_end, T),
                       t_eval=fit_t_eval(float(up["t_end"][1])))
    assert float(up["w1_Omega"][1]) == float(again.w_Omega[0])


def test_sweep_finds_hysteresis_of_oscillator_1_entrainment():
    """At weak coupling oscillator 1 is nearly a forced damped pendulum (motphi): a locked state needs
    F > gamma_1 (time average of (mot1) with theta_1' = 1, the coupling only adding load), and the
    running state of an isolated pendulum survives up to F ~ (pi/4)^2 = 0.62 (Melnikov, small damping,
    torque gamma_1 = damping gamma_1). In between both exist: going up stays running (regime 2 or a
    mixed state), coming down stays locked (1b)."""
    base = weak_coupling_base()
    F = np.geomspace(0.1, 1.0, 6)
    ds = sweep(base, "F", F, options=OPTS)
    hy = hysteresis(ds)
    assert hy["loops"], report(ds)
    for lp in hy["loops"]:
        assert set(lp["regimes"]["down"]) == {"1b"}
        assert set(lp["regimes"]["up"]) <= {"2", "other"}
        assert base.gamma1 <= lp["from"] and lp["to"] < 1.0
    up1 = ds["frequency_1"].sel(direction="up").values
    down1 = ds["frequency_1"].sel(direction="down").values
    inside = (F >= hy["loops"][0]["from"]) & (F <= hy["loops"][0]["to"])
    assert np.all(np.abs(down1[inside] - 1) < 1e-6) and np.all(up1[inside] < 0.5)
    # both ends agree: far below, nothing locks; far above, everything follows oscillator 1 locked
    assert ds["regime"].values[:, 0].tolist() == ["2", "2"] and ds["regime"].values[:, -1].tolist() == ["1b", "1b"]
    assert any(s["from_regime"] == "1b" and s["to_regime"] == "2" for s in hy["switches"]["down"])
    # closed-form errors are those of the regime reached, per source
    assert ds.sizes["source"] == len(harmonic.SOURCES)
    i = int(np.flatnonzero(inside)[0])
    rec = ds.sel(direction="down").isel(F=i)
    sol = harmonic.solve(point_params(base, F=F[i]), "1b", source="paper")
    assert float(rec["err_w1_Omega"].sel(source="paper")) == pytest.approx(
        (sol.w_Omega[0] - float(rec["w1_Omega"])) / abs(float(rec["w1_Omega"])), rel=1e-12)
    assert np.isnan(float(rec["a1"]))          # a_1 belongs to regime 2 only


def test_sweep_refuses_bad_input():
    base = weak_coupling_base()
    with pytest.raises(ValueError, match="along N"):
        sweep(base, "N", [4, 5])
    with pytest.raises(ValueError, match="increasing"):
        sweep(base, "F", [2.0, 1.0])
    with pytest.raises(ValueError, match="directions"):
        sweep(base, "F", [1.0], directions=("sideways",))


def test_sweep_cli(tmp_path, capsys):
    out = tmp_path / "s.nc"
    assert main(["sweep", "--N", "6", "--Kbar", "0.1", "--F", "1", "--seed", "1", "--gamma1", "0.22",
                 "--param", "F=0.3:3:2:log", *RUN_ARGS, "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["branches"]) == {"up", "down"} and d["axis"] == "F"
    import xarray as xr
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert ds["regime"].dims == ("direction", "F") and ds.attrs["hmfreduced_version"] == h.__version__
    save_dataset(ds, tmp_path / "s.zarr")
    assert (tmp_path / "s.zarr").is_dir()


@pytest.mark.parametrize("extra, match", [
    (["--param", "G=1:2:2"], "unknown axis"), (["--param", "F=0:1:2:log"], "positive"),
    (["--param", "F=1:2:0"], "n >= 1"), (["--param", "F=1:2:2", "--directions", "up,up"], "directions"),
])
def test_sweep_cli_bad_input(capsys, extra, match):
    assert main(["sweep", "--N", "4", "--Kbar", "0.1", "--F", "1", *extra]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1


def test_regime_map_finds_1b_and_2_and_resumes(tmp_path):
    """Strong force entrains oscillator 1 (1b at weak coupling), weak force does not (2): the one-start atlas
    (what `hmfreduced map` runs)."""
    g = h.draw_gamma(6, 0.2, 0.05, seed=1, gamma1=0.3)
    base = h.Params.from_Kbar(6, 0.8, 1.0, g)
    out = tmp_path / "map.zarr"
    opts = h.RunOptions(transient=150.0, window=4 * 16 * TWO_PI, n_sub=4)
    m = atlas(base, ("F", [0.1, 30.0]), ("Kbar", [0.8]), out=out, starts=("rest",), options=opts, client="serial")
    code = m["regime_code"].sel(start="rest").values
    assert [("1a", "1b", "2", "other")[c] for c in code[0]] == ["2", "1b"]
    lines = []
    m2 = atlas(base, ("F", [0.1, 30.0]), ("Kbar", [0.8]), out=out, starts=("rest",), options=opts,
               on_event=lines.append, client="serial")
    assert "0 of 2 points" in lines[0] and np.array_equal(m2["regime_code"].values, m["regime_code"].values)
