"""Extreme input through the atlas path (house style: tests/test_bad_input.py): one error, one line.

``map``/``atlas`` refuse every parameter set ``simulate`` refuses, with the same one-line message and exit status 2
before any work (issue 27: an extreme damping mean ended in "internal error", an OverflowError at
--gamma-mean 1e300 --gamma-std 0 and a ZeroDivisionError at 1e-300); a run ``simulate`` gives up on (exit 3) is a
point stored as failed, and ``map`` says so in one warning line instead of exiting 0 in silence. The Python API
raises a one-line ValueError where the command line exits 2.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced import harmonic
from hmfreduced.cli import main
from hmfreduced.studies.axes import check_axes
from tests.test_bad_input import _check

P = ["--N", "3"]
# short runs: these cases fail at once or run a few hundred tau
R = ["--window", str(24 * 2 * math.pi), "--n-sub", "2", "--quiet"]
AX = ["--x", "gamma1=0.15:0.25:2", "--y", "Kbar=0.5:1:2"]
AX_F = ["--x", "F=0.1:0.2:2", "--y", "Kbar=0.5:1:2"]

# (parameters and run options, the map's axes): the outside battery's extremes of issue 27 and their neighbours
EXTREMES = [
    (["--K", "1", "--F", "0.1", "--gamma-mean", "1e300", "--gamma-std", "0"], AX),
    (["--K", "1", "--F", "0.1", "--gamma-mean", "1e-300", "--gamma-std", "0"], AX),
    (["--K", "1", "--F", "0.1", "--gamma-mean", "1e-320", "--gamma-std", "0"], AX),
    (["--K", "1", "--F", "1e300"], AX),
    (["--K", "1", "--F", "0.1", "--gamma1", "1e-300"], AX_F),
    (["--K", "1", "--F", "0.1", "--transient", "1e300"], AX),
    (["--K", "1", "--F", "0.1", "--transient", "1e12"], AX),
    (["--K", "1", "--F", "0.1", "--t0", "1e300"], AX),
    (["--K", "1", "--F", "0.1", "--max-steps", "2"], AX),
]


def _message(err: str) -> str:
    """The one line without its 'hmfreduced CMD: ' prefix."""
    return re.sub(r"^hmfreduced \w+: ", "", err.strip())


@pytest.mark.parametrize("params, axes", EXTREMES, ids=[" ".join(e[0][4:]) for e in EXTREMES])
def test_map_refuses_what_simulate_refuses(params, axes, tmp_path, capsys):
    """simulate's exit 2 is map's exit 2 with the same line; simulate's exit 3 is map's failed points, told in one
    warning line; never an internal error, a traceback or a second line."""
    code = main(["simulate", *P, *params, *R])
    s_err = capsys.readouterr().err
    assert code in (2, 3), f"simulate {params}: exit {code}"
    out = tmp_path / "m.zarr"
    if code == 2:
        _, m_err = _check(["map", *P, *params, *R, *axes, "--out", out, "--processes", "1"], 2, capsys)
        assert _message(m_err) == _message(s_err)
        assert not out.exists()                     # refused before any work
        return
    _, m_err = _check(["map", *P, *params, *R, *axes, "--out", out, "--processes", "1"], 0, capsys)
    lines = m_err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hmfreduced map: warning: 4 of 4 points failed"), lines
    assert "SolverError" in lines[0]


def test_map_refuses_a_corner_simulate_would_refuse(tmp_path, capsys):
    """An axis reaching a damping whose default transient float64 cannot carry is refused, the corner named."""
    _, err = _check(["map", *P, "--K", "1", "--F", "0.1", *R, "--x", "gamma_mean=1e-300:1:2:log", "--y",
                     "Kbar=0.5:1:2", "--out", tmp_path / "m.zarr", "--processes", "1"], 2, capsys, "gamma_mean=1e-300")
    assert "--transient" in err and not (tmp_path / "m.zarr").exists()


EXTREME_GAMMA = [1e300, 1e-300, 1e-320]


@pytest.mark.parametrize("g", EXTREME_GAMMA)
@pytest.mark.parametrize("regime", harmonic.REGIMES)
def test_conditions_at_extreme_damping(g, regime):
    """The a-priori conditions are measures, never an exception: at a damping beyond float64's range a ratio
    overflows to inf or nan and the condition does not hold."""
    p = h.Params(N=4, K=1.0, F=0.1, gamma=np.full(4, g))
    for c in harmonic.conditions(p, regime).values():
        assert isinstance(c["holds"], bool)
        assert c["holds"] == (math.isfinite(c["ratio"]) and c["ratio"] <= c["threshold"])


API_BAD = [
    (dict(transient=1e300), "shorter transient"),
    (dict(transient=1e12), "shorter transient"),
    (dict(t0=1e300), "smaller t0"),
    (dict(t0=-1e300), "smaller t0"),
    (dict(window=1e300), "shorter transient"),
]


@pytest.mark.parametrize("kw, word", API_BAD, ids=[str(b[0]) for b in API_BAD])
def test_resolve_refuses_runs_float64_cannot_carry(kw, word):
    p = h.Params(N=3, K=1.0, F=0.1, gamma=[0.2, 0.2, 0.2])
    with pytest.raises(ValueError, match=word) as exc:
        h.RunOptions(**kw).resolve(p)
    assert "\n" not in str(exc.value)
    with pytest.raises(ValueError, match=word):
        h.simulate(p, **kw)


def test_resolve_keeps_long_runs_float64_carries():
    """The limit refuses only what cannot be carried out: a run to tau = 1e9 (a forcing period still spans ~3e7
    units in the last place) resolves."""
    p = h.Params(N=3, K=1.0, F=0.1, gamma=[0.2, 0.2, 0.2])
    assert h.RunOptions(transient=1e9).resolve(p)[0] == 1e9
    tiny = h.Params(N=3, K=1.0, F=0.1, gamma=[1e-300, 0.2, 0.2])
    with pytest.raises(ValueError, match="default 60/min"):
        h.RunOptions().resolve(tiny)


def test_check_axes_with_options():
    base = h.Params(N=3, K=1.0, F=0.1, gamma=[0.2, 0.21, 0.19])
    axes = [("gamma_mean", np.array([1e-300, 1.0])), ("F", np.array([0.1, 0.2]))]
    check_axes(base, axes)                           # valid parameters at every corner
    with pytest.raises(ValueError, match="gamma_mean=1e-300"):
        check_axes(base, axes, h.RunOptions())      # but no run simulate would start
    check_axes(base, axes, h.RunOptions(transient=100.0))


def test_warnings_of_the_points_are_one_line_each_from_the_command(tmp_path, capsys):
    """A warning raised inside the points' runs (sub-windows under 12 forcing periods) reaches stderr once, in the
    documented one-line form, not as each worker's Python warning with its source line."""
    _, err = _check(["map", *P, "--K", "1", "--F", "0.1", "--transient", "50", "--window", "200", "--n-sub", "4",
                     "--quiet", *AX, "--out", tmp_path / "m.zarr", "--processes", "2"], 0, capsys)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hmfreduced map: warning: sub-windows of 50 tau"), lines
