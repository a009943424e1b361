"""The bad-input battery of the atlas's refinement and run-length options (house style: tests/test_bad_input.py).

``atlas --depth`` (negative, or a fine grid over the budget: the message says how many points it would take),
``--refine`` naming an unknown criterion, ``--error-target`` out of (0, 0.1) or with a fixed ``--window``, and
``--ramp-time`` are refused with exit status 2 and one line on stderr, before any work.
"""

from __future__ import annotations

import pytest

from tests.test_bad_input import _check

P = ["--N", "3", "--Kbar", "0.5", "--F", "1", "--seed", "1"]
AX = ["--x", "F=1:2:10", "--y", "Kbar=0.1:1:8"]

BAD = [
    (["--depth", "-1"], "--depth must be an integer >= 0"),
    (["--depth", "7"], "4136964 points"),
    (["--depth", "x"], "--depth"),
    (["--refine", "regime,rate"], "unknown --refine criterion rate"),
    (["--refine", ""], "--refine criterion"),
    (["--error-target", "0"], "--error-target"),
    (["--error-target", "0.5"], "--error-target must be in (0, 0.1)"),
    (["--error-target", "nan"], "--error-target"),
    (["--error-target", "1e-3", "--window", "300"], "drop --window"),
    (["--ramp-time", "0"], "--ramp-time"),
    (["--ramp-time", "-inf"], "--ramp-time"),
]


@pytest.mark.parametrize("extra, word", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_atlas_options(extra, word, capsys, tmp_path):
    _check(["atlas", *P, *AX, "--out", tmp_path / "a.zarr", *extra], 2, capsys, word)
    assert not (tmp_path / "a.zarr").exists()


# an N axis whose largest value cannot fit: refused with the estimate before any array of that size is made (a
# property test once drew N ~ 3e9, and the resampling of the damping then took 24 GB and the machine's memory)
BAD_N = [
    (["--x", "F=1:2:2", "--y", "N=2:3e9:2"], "needs about"),
    (["--x", "N=10:1e12:3:log", "--y", "F=1:2:2"], "axis value N=1000000000000"),
]


@pytest.mark.parametrize("axes, word", BAD_N, ids=[" ".join(b[0]) for b in BAD_N])
def test_an_N_axis_that_cannot_fit_is_refused_in_one_line(axes, word, capsys, tmp_path):
    _check(["atlas", *P, *axes, "--out", tmp_path / "a.zarr"], 2, capsys, word)
    assert not (tmp_path / "a.zarr").exists()
