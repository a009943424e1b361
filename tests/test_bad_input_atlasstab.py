"""The bad-input battery of ``atlas --stability`` (house style: tests/test_bad_input.py).

The number of exponents out of 1..2N (2N at the grid's smallest N where N is an axis), a re-orthonormalisation
interval <= 0 or not finite, ``--exponents`` / ``--reorth-interval`` without ``--stability``, and ``--stability``
with ``--error-target`` (a run whose length the state decides has no window fixed in advance to measure exponents
over) are refused with exit status 2 and one line on stderr, before any work: no store is written.
"""

from __future__ import annotations

import pytest

from hmfreduced.studies import stability
from tests.test_bad_input import _check

# A tiny system: 3 oscillators (2N = 6) on a 2 x 2 grid
P = ["--N", "3", "--Kbar", "0.5", "--F", "1", "--seed", "1"]
AX = ["--x", "F=1:2:2", "--y", "Kbar=0.1:1:2"]

BAD = [
    (AX, ["--stability", "--exponents", "0"], "--exponents must be >= 1"),
    (AX, ["--stability", "--exponents", "-2"], "--exponents must be >= 1"),
    (AX, ["--stability", "--exponents", "7"], "--exponents must be <= 2N = 6"),
    (AX, ["--stability", "--exponents", "2.5"], "invalid int"),
    (AX, ["--stability", "--exponents", "x"], "invalid int"),
    (AX, ["--stability", "--reorth-interval", "0"], "--reorth-interval must be > 0"),
    (AX, ["--stability", "--reorth-interval", "-1"], "--reorth-interval must be > 0"),
    (AX, ["--stability", "--reorth-interval", "nan"], "--reorth-interval must be finite"),
    (AX, ["--stability", "--reorth-interval", "inf"], "--reorth-interval must be finite"),
    (AX, ["--exponents", "2"], "--exponents is an option of --stability"),
    (AX, ["--reorth-interval", "3"], "--reorth-interval is an option of --stability"),
    (AX, ["--exact-exponents", "never"], "--exact-exponents is an option of --stability"),
    (AX, ["--stability", "--exact-exponents", "sometimes"], "invalid choice"),
    (AX, ["--stability", "--error-target", "1e-3"], "--error-target"),
    # an N axis: k <= 2N holds at its smallest N (3 here), not only at the base's N = 5
    (["--x", "F=1:2:2", "--y", "N=3:5:2"], ["--N", "5", "--stability", "--exponents", "8"],
     "--exponents must be <= 2N = 6"),
]


@pytest.mark.parametrize("axes, extra, word", BAD, ids=[" ".join(b[1]) for b in BAD])
def test_bad_atlas_stability_options(axes, extra, word, capsys, tmp_path, monkeypatch):
    def fail(*a, **k):
        raise AssertionError("a stability run started")
    monkeypatch.setattr(stability, "simulate", fail)        # refused before any run
    _check(["atlas", *P, *axes, "--out", tmp_path / "a.zarr", "--workers", "1", *extra], 2, capsys, word)
    assert not (tmp_path / "a.zarr").exists()
