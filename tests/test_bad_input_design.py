"""``hmfreduced design`` through ``hmfreduced.cli.main(argv)``, table-driven as tests/test_bad_input.py.

Bad input exits 2 with one line on stderr and nothing on stdout, before any work (no file written); an optimiser
that finds nothing feasible exits 3 with one line; a design written with --out is read back by --gamma-file.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hmfreduced.cli import main

# a small valid problem: N = 8, regime 1b, few starts and draws so that a good case takes a second
P = ["--N", "8", "--Kbar", "0.5", "--F", "100", "--seed", "1", "--gamma1", "0.22", "--regime", "1b"]
Q = ["--starts", "2", "--draws", "50"]
GOOD = ["design", *P, *Q, "--objective", "dissipate", "--set", "2", "--mean", "0.3", "--bounds", "0.02:1"]


def _check(argv, code, capsys, word=None):
    got = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert got == code, f"{argv}: exit {got}, expected {code}; stderr: {err!r}"
    assert "Traceback" not in err and "Traceback" not in out
    if code in (2, 3):
        assert len(lines) == 1, f"{argv}: expected one line on stderr, got {lines}"
        if code == 2:
            assert out == "", f"{argv}: bad input printed results: {out[:200]!r}"
    if word is not None:
        assert word in err, f"{argv}: {word!r} not in {err!r}"
    return out, err


def _with(**changes):
    """GOOD with options replaced (None drops an option and its value)."""
    argv = list(GOOD)
    for flag, value in changes.items():
        flag = "--" + flag.replace("_", "-")
        if flag in argv:
            i = argv.index(flag)
            del argv[i:i + 2]
        if value is not None:
            argv += [flag, value]
    return argv


BAD = [
    (_with(set=""), 2, "empty item"),
    (_with(set="1"), 2, "oscillator 1"),
    (_with(set="9"), 2, "out of range"),
    (_with(set="2,2"), 2, "more than once"),
    (_with(set="2,x"), 2, "not an oscillator number"),
    (_with(set="5-3"), 2, "is empty"),
    (_with(set=None), 2, "non-empty set"),
    (_with(bounds="1:0.02"), 2, "lo < hi"),
    (_with(bounds="0:1"), 2, "> 0"),
    (_with(bounds="0.02"), 2, "lo:hi"),
    (_with(bounds="a:b"), 2, "numbers"),
    (_with(bounds="0.02:inf"), 2, "finite"),
    (_with(bounds=None), 2, "--bounds"),
    (_with(mean="5"), 2, "cannot reach the mean"),
    (_with(mean="-1"), 2, "> 0"),
    (_with(total="3"), 2, "not allowed with argument --mean"),
    (_with(mean=None, total="100"), 2, "cannot reach the sum"),
    (_with(sigma="0.6"), 2, "largest spread"),
    (_with(sigma="nan"), 2, "finite"),
    (_with(objective="absorb"), 2, "takes no set"),
    (_with(objective="bogus"), 2, "invalid choice"),
    (_with(objective="pattern", set="2-8"), 2, "receiver"),
    (_with(objective="pattern", sense="min"), 2, "not defined"),
    (_with(regime="3"), 2, "invalid choice"),
    (_with(regime=None), 2, "--regime"),
    (_with(source="derived"), 2, "invalid choice"),
    (_with(optimizer="BFGS"), 2, "invalid choice"),
    (_with(conditions="some"), 2, "invalid choice"),
    (_with(gamma1_bounds="0.1:1"), 2, "--gamma1-free"),
    (_with(gamma1_free=None) + ["--gamma1-free", "--gamma1-bounds", "50:60"], 2, "contradictory"),
    (_with(starts="0"), 2, "starts"),
    (_with(draws="-1"), 2, "draws"),
    (_with(design_seed="-1"), 2, "seed"),
    (_with(verify_baselines=None) + ["--verify-baselines"], 2, "--verify"),
    (_with(rtol="0"), 2, "--rtol"),
    (_with(out="/proc/hmf/d.json"), 2, "cannot be written"),
    (_with(out="OUT"), 2, "directory"),
    (["design", "--case", "fig2", *Q, "--Kbar", "50", "--objective", "dissipate", "--set", "2", "--bounds", "0.02:1"],
     2, "--case fig2 sets the parameters"),
    (["design", "--case", "fig9", *Q, "--objective", "dissipate", "--set", "2", "--bounds", "0.02:1"], 2,
     "unknown case"),
    (["design", "--N", "100", "--Kbar", "50", "--F", "100", "--regime", "1a", *Q, "--objective", "absorb", "--mean",
      "0.2", "--bounds", "0.02:1"], 2, "constant in regime 1a"),
    (["design", "--N", "100", "--Kbar", "50", "--F", "100", "--regime", "1a", *Q, "--objective", "dissipate",
      "--set", "2", "--mean", "0.2", "--sigma", "0.01", "--bounds", "0.02:1"], 2, "linear program"),
    (["design", "--N", "100", "--Kbar", "50", "--F", "100", "--regime", "1a", *Q, "--objective", "dissipate",
      "--set", "2", "--mean", "0.9", "--bounds", "0.02:1"], 2, "cannot exist"),
    (["design", "--N", "8", "--Kbar", "0", "--F", "1", "--regime", "2", *Q, "--objective", "dissipate", "--set", "2",
      "--bounds", "0.02:1"], 2, "not defined"),
    (["design", "--N", "2", "--Kbar", "0.5", "--F", "100", "--regime", "1b", *Q, "--objective", "absorb",
      "--bounds", "0.02:1"], 2, "N >= 3"),
    # k/<gamma> <= 0.1 of (reg1b) needs <gamma> >= 10 k = 5 with --bounds 0.02:1: nothing feasible -> exit 3
    (["design", "--N", "6", "--Kbar", "2.5", "--F", "100", "--regime", "1b", *Q, "--objective", "dissipate",
      "--set", "2", "--bounds", "0.02:1"], 3, "optimiser failure"),
]


@pytest.mark.parametrize("argv, code, word", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_input(argv, code, word, tmp_path, capsys):
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    _check(argv, code, capsys, word)
    assert [p.name for p in tmp_path.iterdir()] == []          # nothing written


@pytest.mark.parametrize("suffix", [".json", ".txt", ".npy"])
def test_out_is_read_back_by_gamma_file(suffix, tmp_path, capsys):
    out_file = tmp_path / f"design{suffix}"
    out, _ = _check([*GOOD, "--json", "--out", out_file], 0, capsys)
    rec = json.loads(out)
    gamma = np.array(rec["gamma"])
    assert gamma.shape == (8,) and gamma[0] == 0.22 and gamma[1:].mean() == pytest.approx(0.3, rel=1e-12)
    if suffix == ".json":
        assert json.loads(out_file.read_text())["gamma"] == rec["gamma"]
    out, _ = _check(["analytic", "--N", "8", "--Kbar", "0.5", "--F", "100", "--gamma-file", out_file, "--regime", "1b",
                     "--json"], 0, capsys)
    assert np.array_equal(np.array(json.loads(out)["params"]["gamma"]), gamma)      # bit for bit


def test_text_report_and_bad_records(tmp_path, capsys):
    out, _ = _check(GOOD, 0, capsys)
    assert "design: max dissipate of S = [2]" in out and "baseline uniform" in out
    bad = tmp_path / "bad.json"
    for text, word in (('{"gamma": "fast"}', "list of numbers"), ("{not json", "as JSON"),
                       ('{"gamma": [0.2, true, 0.2]}', "list of numbers"), ("[0.2, 0.2]", "need N=8")):
        bad.write_text(text)
        _check(["simulate", "--N", "8", "--Kbar", "0.5", "--F", "100", "--gamma-file", bad], 2, capsys, word)


@pytest.mark.slow
def test_verify_through_the_command(capsys):
    out, _ = _check([*GOOD, "--verify", "--verify-baselines", "--json", "--transient", "300", "--window", "1608.5"], 0,
                    capsys)
    rec = json.loads(out)
    assert rec["regime"] == "1b" and abs(rec["error"]) <= 0.01
    assert set(rec["baselines"]) == {"uniform", "random"}
