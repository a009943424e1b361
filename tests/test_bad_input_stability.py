"""The bad-input battery of ``simulate --stability`` and of the stability API, table-driven (house style:
tests/test_bad_input.py): bad input exits with status 2 and one line on stderr, before any work and with nothing on
stdout; the Python API raises a one-line ValueError.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.cli import main
from hmfreduced.studies import stability

# A tiny valid system: 3 oscillators (2N = 6), no transient, 2 sub-windows of 12 forcing periods.
P = ["--N", "3", "--Kbar", "0.5", "--F", "2", "--seed", "1"]
R = ["--transient", "0", "--window", str(24 * 2 * math.pi), "--n-sub", "2"]
RS = ["--window", str(24 * 2 * math.pi), "--n-sub", "2"]       # the default transient: long enough to align

# (extra arguments of `simulate`, a word the one-line message must hold)
BAD = [
    (["--stability", "--exponents", "0"], "--exponents must be >= 1"),
    (["--stability", "--exponents", "-3"], "--exponents must be >= 1"),
    (["--stability", "--exponents", "7"], "--exponents must be <= 2N = 6"),
    (["--stability", "--exponents", "1000000"], "--exponents must be <= 2N = 6"),
    (["--stability", "--exponents", "2.5"], "invalid int"),
    (["--stability", "--exponents", "x"], "invalid int"),
    (["--stability", "--exponents", ""], "invalid int"),
    (["--stability", "--reorth-interval", "0"], "--reorth-interval must be > 0"),
    (["--stability", "--reorth-interval", "-1"], "--reorth-interval must be > 0"),
    (["--stability", "--reorth-interval", "-0"], "--reorth-interval must be > 0"),
    (["--stability", "--reorth-interval", "nan"], "--reorth-interval must be finite"),
    (["--stability", "--reorth-interval", "inf"], "--reorth-interval must be finite"),
    (["--stability", "--reorth-interval=-inf"], "--reorth-interval must be finite"),
    (["--stability", "--reorth-interval", "x"], "invalid float"),
    (["--exponents", "2"], "--exponents is an option of --stability"),
    (["--reorth-interval", "1"], "--reorth-interval is an option of --stability"),
    (["--exact-exponents", "never"], "--exact-exponents is an option of --stability"),
    (["--stability", "--exact-exponents", "always"], "invalid choice"),
    (["--stability", "--exact-exponents", ""], "invalid choice"),
    (["--stability", "--exact-exponents"], "expected one argument"),
]


def _check(argv, code, capsys, word=None):
    got = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert got == code, f"{argv}: exit {got}, expected {code}; stderr: {err!r}"
    assert "Traceback" not in err and "Traceback" not in out
    if code == 2:
        assert len(lines) == 1, f"{argv}: expected one line on stderr, got {lines}"
        assert out == "", f"{argv}: bad input printed results: {out[:200]!r}"
    if word is not None:
        assert word in err, f"{argv}: {word!r} not in {err!r}"
    return out, err


@pytest.mark.parametrize("extra, word", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_stability_options(extra, word, capsys, tmp_path):
    _check(["simulate", *P, *R, *extra, "--save-state", tmp_path / "s.npz"], 2, capsys, word)
    assert not (tmp_path / "s.npz").exists()                # refused before any work


def test_the_checks_come_before_the_run(capsys, monkeypatch):
    """A refused option costs no integration: the stability run is never entered."""
    def fail(*a, **k):
        raise AssertionError("the run started")
    monkeypatch.setattr(stability, "simulate", fail)
    _check(["simulate", *P, *R, "--stability", "--exponents", "99"], 2, capsys, "--exponents")


def test_memory_of_the_tangent_vectors_is_checked_first(capsys):
    """k tangent vectors multiply the state: a run that fits without them may not fit with them."""
    argv = ["simulate", "--N", "3000000", "--Kbar", "0.5", "--F", "2", *R, "--stability", "--exponents", "6000000"]
    _check(argv, 2, capsys, "memory")


def test_good_stability_options_are_accepted(capsys):
    """The battery's refusals are not blanket ones: the same flags with good values run (exit 0), also repeated."""
    out, err = _check(["simulate", *P, *RS, "--stability", "--stability", "--exponents", "2", "--reorth-interval", "3",
                       "--json"], 0, capsys)
    d = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    st = d["stability"]
    assert st["k"] == 2 and len(st["exponents"]) == 2 and st["interval"] == 3.0
    assert st["verdict"] in stability.VERDICTS and err == ""
    out, err = _check(["simulate", *P, *RS, "--stability", "--exact-exponents", "never", "--exponents", "1",
                       "--json"], 0, capsys)
    assert json.loads(out)["stability"]["method"] == "lyapunov"
    out, err = _check(["simulate", *P, *R, "--stability", "--exponents", "6"], 0, capsys)
    assert "lambda_6" in out and "stability:" in out
    assert err.count("\n") == 1 and "warning: the tangent vectors align over only 0 tau" in err


API_BAD = [
    ("k=0", lambda: stability.StabilityOptions(k=0)),
    ("k=-1", lambda: stability.StabilityOptions(k=-1)),
    ("k=1.5", lambda: stability.StabilityOptions(k=1.5)),
    ("k=True", lambda: stability.StabilityOptions(k=True)),
    ("k='4'", lambda: stability.StabilityOptions(k="4")),
    ("k=None", lambda: stability.StabilityOptions(k=None)),
    ("interval=0", lambda: stability.StabilityOptions(interval=0.0)),
    ("interval=-1", lambda: stability.StabilityOptions(interval=-1.0)),
    ("interval=nan", lambda: stability.StabilityOptions(interval=math.nan)),
    ("interval=inf", lambda: stability.StabilityOptions(interval=math.inf)),
    ("interval=1j", lambda: stability.StabilityOptions(interval=1j)),
    ("align=-1", lambda: stability.StabilityOptions(align=-1.0)),
    ("align=inf", lambda: stability.StabilityOptions(align=math.inf)),
    ("seed=-1", lambda: stability.StabilityOptions(seed=-1)),
    ("tangent_rtol=1e-20", lambda: stability.StabilityOptions(tangent_rtol=1e-20)),
    ("tangent_rtol=1", lambda: stability.StabilityOptions(tangent_rtol=1.0)),
    ("error_norm", lambda: stability.StabilityOptions(error_norm="tangents")),
    ("exact", lambda: stability.StabilityOptions(exact="always")),
    ("exact=None", lambda: stability.StabilityOptions(exact=None)),
    ("k > 2N", lambda: h.simulate(h.Params(N=2, K=1.0, F=1.0, gamma=[0.2, 0.2]), stability=5)),
    ("stability='4'", lambda: h.simulate(h.Params(N=2, K=1.0, F=1.0, gamma=[0.2, 0.2]), stability="4")),
    ("state norm + rk4", lambda: h.simulate(h.Params(N=2, K=1.0, F=1.0, gamma=[0.2, 0.2]), method="rk4",
                                            stability=stability.StabilityOptions(k=1, error_norm="state"))),
    ("params", lambda: h.simulate("params", stability=2)),
    ("verdict shapes", lambda: stability.verdict([0.1, 0.2], [0.1])),
    ("verdict negative error", lambda: stability.verdict([0.1], [-0.1])),
    ("verdict nan", lambda: stability.verdict([np.nan], [0.1])),
    ("jacobian shape", lambda: stability.jacobian(0.0, np.zeros(3), h.Params(N=2, K=1.0, F=1.0, gamma=[0.2, 0.2]))),
    ("floquet params", lambda: stability.floquet_1a("params")),
    ("floquet N", lambda: stability.floquet_1a(h.Params(N=2000, K=2000.0, F=1.0, gamma=np.full(2000, 0.1)))),
]


@pytest.mark.parametrize("name, call", API_BAD, ids=[c[0] for c in API_BAD])
def test_api_bad_input_is_one_line_valueerror(name, call):
    with pytest.raises(ValueError) as info:
        call()
    msg = str(info.value)
    assert msg and "\n" not in msg
