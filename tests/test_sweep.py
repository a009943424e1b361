import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.cli import main
from hmfreduced.sweep import parse_axis, point_params, regime_map

TWO_PI = 2 * np.pi
OPTS = dict(transient=150.0, window=4 * 16 * TWO_PI, n_sub=4)


def test_point_params():
    base = h.Params.from_Kbar(5, 1.0, 2.0, np.array([0.3, 0.1, 0.2, 0.3, 0.4]))
    p = point_params(base, F=7.0, Kbar=3.0, gamma1=0.9, gamma_mean=0.5)
    assert p.F == 7.0 and p.Kbar == pytest.approx(3.0) and p.gamma1 == 0.9
    assert p.gamma_mean == pytest.approx(0.5) and np.allclose(p.gamma[1:] / p.gamma[1:].mean(),
                                                             base.gamma[1:] / base.gamma[1:].mean())
    with pytest.raises(ValueError, match="axis"):
        point_params(base, N=3)
    assert parse_axis("F=1:100:3:log")[1] == pytest.approx([1, 10, 100])
    with pytest.raises(ValueError, match="NAME=lo:hi:n"):
        parse_axis("F=1:2")


def test_regime_map_finds_1b_and_2_and_resumes(tmp_path):
    """Strong force entrains oscillator 1 (1b at weak coupling), weak force does not (2)."""
    g = h.draw_gamma(6, 0.2, 0.05, seed=1, gamma1=0.3)
    base = h.Params.from_Kbar(6, 0.8, 1.0, g)
    out = tmp_path / "map.npz"
    m = regime_map(base, ("F", [0.1, 30.0]), ("Kbar", [0.8]), out=out, run_options=OPTS, processes=2, progress=False)
    assert [("1a", "1b", "2", "other")[c] for c in m.code[0]] == ["2", "1b"]
    lines = []
    m2 = regime_map(base, ("F", [0.1, 30.0]), ("Kbar", [0.8]), out=out, run_options=OPTS, progress=lines.append)
    assert "0 of 2 points" in lines[0] and np.array_equal(m2.code, m.code)


def test_map_cli(tmp_path, capsys):
    assert main(["map", "--N", "4", "--Kbar", "0.8", "--F", "1", "--x", "F=0.1:30:2:log", "--y", "Kbar=0.8:0.8:1",
                 "--out", str(tmp_path / "m.npz"), "--transient", "150", "--window", str(4 * 16 * TWO_PI),
                 "--n-sub", "4"]) == 0
    out = capsys.readouterr().out
    assert "counts:" in out and (tmp_path / "m.npz").exists()
