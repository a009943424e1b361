"""``hmfreduced branches`` and ``hmfreduced analytic --harmonics`` through hmfreduced.cli.main, table-driven (the
house style of tests/test_bad_input.py): bad input exits 2, no steady state or a branch that stops for a failure
exits 3, each with one line on stderr (the reason, and for a branch the last parameter reached)."""

from __future__ import annotations

import json

import pytest

from hmfreduced.cli import main

P = ["--N", "6", "--Kbar", "0.1", "--F", "0.5", "--gamma1", "0.22", "--seed", "1"]

BAD = [
    (["branches", *P, "--param", "X=0.1:1"], 2, "unknown parameter"),
    (["branches", *P, "--param", "N=2:5"], 2, "unknown parameter"),
    (["branches", *P, "--param", "F=1:0.1"], 2, "lo < hi"),
    (["branches", *P, "--param", "F=nan:1"], 2, "lo < hi"),
    (["branches", *P, "--param", "F0.1:1"], 2, "NAME=lo:hi"),
    (["branches", *P, "--param", "F=a:1"], 2, "numbers"),
    (["branches", *P, "--param", "F=-1:1"], 2, "> 0"),
    (["branches", *P, "--param", "sigma_gamma=-0.1:0.1"], 2, ">= 0"),
    (["branches", *P, "--param", "F=0.2:0.6", "--harmonics", "0"], 2, ">= 1"),
    (["branches", *P, "--param", "F=0.2:0.6", "--harmonics", "-3"], 2, ">= 1"),
    (["branches", *P, "--param", "F=0.2:0.6", "--harmonics", "1000"], 2, "more than"),
    (["branches", *P, "--param", "F=0.2:0.6", "--harmonics", "2.5"], 2, "invalid int value"),
    (["branches", "--N", "3000000", "--Kbar", "0.1", "--F", "0.5", "--param", "F=0.2:0.6", "--form", "second-order",
      "--harmonics", "64"], 2, "too large to fit"),
    (["branches", *P, "--param", "F=0.2:0.6", "--starts", "0.9"], 2, "--starts must lie"),
    (["branches", *P, "--param", "F=0.2:0.6", "--starts", "a,b"], 2, "comma-separated numbers"),
    (["branches", *P, "--param", "F=0.2:0.6", "--max-points", "1"], 2, "--max-points must be >= 2"),
    (["branches", *P, "--param", "F=0.2:0.6", "--regime", "3"], 2, "invalid choice"),
    (["branches", *P, "--param", "F=0.2:0.6", "--form", "linearised"], 2, "invalid choice"),
    (["branches", *P, "--param", "F=0.2:0.6", "--out", "/"], 2, "is a directory"),
    # no start has a steady state: oscillator 1 cannot be entrained (gamma_1 > F + Kbar everywhere)
    (["branches", *P[:-4], "--gamma1", "3", "--param", "F=0.1:1", "--regime", "1b"], 3, "no steady state of regime 1b"),
    # with H = 3 the running branch's harmonic 3 reaches 1 % of the first near F = 0.67: it stops there, and the line
    # names the reason and the last parameter reached
    (["branches", *P, "--param", "F=0.3:2.5", "--regime", "2", "--starts", "0.5", "--harmonics", "3"], 3,
     "left the ansatz of regime 2 beyond F = 0.66"),
    (["analytic", "--case", "fig3A", "--harmonics", "0"], 2, ">= 1"),
    # strong coupling (Kbar = 37.3, F = 20): no precessing locked orbit near the closed form's, Newton gives up
    (["analytic", "--N", "100", "--Kbar", "37.3", "--F", "20", "--gamma1", "0.22", "--seed", "1", "--regime", "1b",
      "--harmonics", "3"], 3, "Newton did not converge"),
    (["analytic", "--case", "fig3A", "--harmonics", "65"], 2, "more than"),
]


@pytest.mark.parametrize("argv,code,text", BAD, ids=[" ".join(a[0:1] + a[-4:]) for a, _, _ in BAD])
def test_bad_input(argv, code, text, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == code and len(lines) == 1 and text in lines[0], (rc, err)
    if code == 2:
        assert out == ""


def test_branches_writes_netcdf_and_json(tmp_path, capsys):
    import xarray as xr

    out = tmp_path / "b.nc"
    assert main(["branches", *P, "--regime", "1b", "--param", "F=0.4:0.6", "--harmonics", "3", "--out", str(out),
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["summary"].startswith("1 branch, 1 stable") and d["branches"][0]["range"] == [0.4, 0.6]
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert ds.attrs["summary"] == d["summary"] and ds.sizes["branch"] == 1 and bool(ds.stable.values[0, 0])


def test_analytic_harmonics(capsys):
    assert main(["analytic", "--case", "fig3A", "--harmonics", "3", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["harmonics"] == 3 and d["reason"] is None and d["stability"]["verdict"] == "stable"
    # w_1^Gamma = -gamma_1 <theta_1'^2> with theta_1' = 1 - eta', eta librating by ~Kbar/F: -gamma_1 (1 + O(1e-4))
    assert d["w_Gamma"][0] == pytest.approx(-0.22, rel=1e-4)
    assert main(["analytic", "--case", "fig3A", "--harmonics", "3"]) == 0
    assert "stability: stable" in capsys.readouterr().out
    # a necessary condition fails: no solution, said on stdout, exit 0 (nothing went wrong with the numerics)
    assert main(["analytic", *P[:-4], "--gamma1", "3", "--regime", "1b", "--harmonics", "3"]) == 0
    assert "no solution: oscillator 1 cannot be entrained" in capsys.readouterr().out
