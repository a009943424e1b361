"""The bad-input battery of the quasi-static sweep's options (house style: tests/test_bad_input.py).

``sweep --ramp-time``, ``--precision`` and an axis that cannot ramp are refused with exit status 2 and one line on
stderr, before any work; the Python API raises a one-line ValueError; ``--param F=...`` alone sets F.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.studies import continuation
from hmfreduced.studies.sweep import sweep, sweep_history
from tests.test_bad_input import _check

P = ["--N", "3", "--Kbar", "0.5", "--seed", "1"]
R = ["--transient", "0", "--window", str(24 * 2 * math.pi), "--n-sub", "2"]
AX = ["--param", "F=1:2:2"]


BAD = [
    (["--ramp-time", "0"], "--ramp-time"), (["--ramp-time", "-5"], "--ramp-time"),
    (["--ramp-time", "nan"], "--ramp-time"), (["--ramp-time", "inf"], "--ramp-time"),
    (["--ramp-time", "-inf"], "--ramp-time"), (["--ramp-time", "x"], "--ramp-time"),
    (["--precision", "0"], "--precision"), (["--precision", "0.1"], "--precision"),
    (["--precision", "0.5"], "--precision"), (["--precision", "-1e-3"], "--precision"),
    (["--precision", "nan"], "--precision"), (["--precision", "inf"], "--precision"),
    (["--precision", "x"], "--precision"),
]


@pytest.mark.parametrize("extra, word", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_sweep_options(extra, word, capsys):
    _check(["sweep", *P, "--F", "1", *R, *AX, *extra], 2, capsys, word)


@pytest.mark.parametrize("axis", ["N=3:5:2", "N=3:4:2:log"])
def test_axis_that_cannot_ramp(axis, capsys):
    _check(["sweep", *P, "--F", "1", *R, "--param", axis], 2, capsys, "cannot ramp")


def test_param_alone_sets_the_swept_parameter(capsys):
    """--param F=... without --F runs (and so does --param Kbar=... without --K/--Kbar); an F still missing for a
    Kbar sweep is refused."""
    out, _ = _check(["sweep", "--N", "3", "--Kbar", "0.5", "--seed", "1", *R, "--param", "F=1:2:2", "--json",
                     "--precision", "0.05"], 0, capsys)
    assert json.loads(out)["axis"] == "F"
    out, _ = _check(["sweep", "--N", "3", "--F", "2", "--seed", "1", *R, "--param", "Kbar=0.5:1:2", "--json",
                     "--ramp-time", "20"], 0, capsys)
    assert json.loads(out)["axis"] == "Kbar"
    _check(["sweep", "--N", "3", "--seed", "1", *R, "--param", "Kbar=0.5:1:2"], 2, capsys, "--F")


BASE = h.Params.from_Kbar(3, 0.5, 1.0, [0.2, 0.21, 0.19])
OPTS = h.RunOptions(transient=0.0, window=24 * 2 * math.pi, n_sub=2)
API_BAD = [
    ("ramp_time 0", lambda: sweep(BASE, "F", [1.0, 2.0], options=OPTS, ramp_time=0.0)),
    ("ramp_time nan", lambda: sweep(BASE, "F", [1.0, 2.0], options=OPTS, ramp_time=float("nan"))),
    ("ramp_time inf", lambda: sweep_history(BASE, "F", [1.0, 2.0], options=OPTS, ramp_time=math.inf)),
    ("ramp_factor -1", lambda: sweep(BASE, "F", [1.0, 2.0], options=OPTS, ramp_factor=-1.0)),
    ("precision 0", lambda: sweep(BASE, "F", [1.0, 2.0], options=OPTS, precision=0.0)),
    ("precision 0.1", lambda: sweep(BASE, "F", [1.0, 2.0], options=OPTS, precision=0.1)),
    ("precision nan", lambda: sweep(BASE, "F", [1.0, 2.0], options=OPTS, precision=float("nan"))),
    ("axis N", lambda: sweep(BASE, "N", [3, 4], options=OPTS)),
    ("values nan", lambda: sweep(BASE, "F", [1.0, float("nan")], options=OPTS)),
    ("locate axis N", lambda: continuation.locate(BASE, "N", {}, (3, None, {}), 4, OPTS)),
    ("check_precision 1", lambda: continuation.check_precision(1.0)),
]


@pytest.mark.parametrize("name, call", API_BAD, ids=[c[0] for c in API_BAD])
def test_api_bad_input_is_one_line_valueerror(name, call):
    with pytest.raises(ValueError) as info:
        call()
    msg = str(info.value)
    assert msg and "\n" not in msg


def test_bad_input_is_refused_before_any_work(monkeypatch, capsys):
    """The checks run before the first point: a run that would be started fails the test."""
    import hmfreduced.studies.sweep as sw

    monkeypatch.setattr(sw, "run_with_record", lambda *a, **k: pytest.fail("a point ran before the refusal"))
    with pytest.raises(ValueError):
        sweep(BASE, "F", np.array([1.0, 2.0]), options=OPTS, precision=0.2)
    _check(["sweep", *P, "--F", "1", *R, *AX, "--ramp-time", "-1"], 2, capsys)
