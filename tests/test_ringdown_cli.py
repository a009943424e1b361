"""`hmfreduced ringdown`: bad input exits 2 with one line (before any integration); --json is one object."""

import json

import pytest

from hmfreduced import cli


@pytest.mark.parametrize("argv,msg", [
    (["--duration", "5", "--delay", "10"], "outside the run"),
    (["--ramp", "-1"], "ramp must be finite and >= 0"),
    (["--duration", "20", "--ramp", "30"], "after the run's end"),
    (["--Kbar", "0.8"], "missing --F"),
    (["--duration", "-4"], "duration must be"),
])
def test_bad_input_exits_2_with_one_line(argv, msg, capsys):
    rc = cli.main(["ringdown", "--from-regime", "2", "--N", "12", *argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert msg in err and err.count("\n") == 1


def test_unknown_regime_is_a_usage_error(capsys):
    assert cli.main(["ringdown", "--from-regime", "3"]) == 2
    assert "--from-regime" in capsys.readouterr().err


def test_json_output(capsys):
    rc = cli.main(["ringdown", "--from-regime", "2", "--N", "12", "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    d = json.loads(out)
    assert d["regime"] == "2" and d["name"] == "fig4A at N=12"       # not the paper's panel at another N
    q = {r["quantity"]: r for r in d["rows"]}
    assert 0 < q["share dissipated in osc 1"]["full"] < 1
    assert d["ledger"]["full"]["max_abs_residual"] < 1e-8
