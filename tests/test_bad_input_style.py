"""The command line speaks the user's options only: bad-input messages, the new options, warnings as one line.

House style of tests/test_bad_input.py: table-driven through ``hmfreduced.cli.main(argv)`` on tiny systems; bad
input exits 2 with one line on stderr and nothing on stdout, a solver failure exits 3 with one line saying which
option to change. Every message here is also checked for what it must not hold: Python names of the options
(``n_sub``), numpy's and CVODE's internals (``usecols``, ``float64``, ``mxstep``, ``tout``), zero-based indices
(``gamma[1]``), "or None", "known:".
"""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import hmfreduced as h
from hmfreduced.cli import main
from hmfreduced.cli.ringdown import _panel
from hmfreduced.studies.atlas import atlas
from hmfreduced.studies.axes import parse_axis

P = ["--N", "3", "--Kbar", "0.5", "--F", "2", "--seed", "1"]
R = ["--transient", "0", "--window", str(24 * 2 * math.pi), "--n-sub", "2"]
AX = ["--x", "F=1:2:2", "--y", "Kbar=0.5:1:2"]
# what a message on the command line never holds
FORBIDDEN = re.compile(r"known:|or None|usecols|float64|mxstep|\btout\b|\(flag -?\d|\bn_sub\b|\bmax_steps\b|gamma\[\d"
                       r"|format version|memory-mapped|No data left|Traceback|methods? '|^(N|K|Kbar|F|ramp) must")


def _files(tmp: Path) -> dict:
    (tmp / "ragged.txt").write_text("0.2 0.2\n0.2\n")
    (tmp / "words.txt").write_text("0.2\nfast\n0.2\n")
    (tmp / "garbage.npy").write_bytes(b"\x93NUMPY garbage that is no header")
    (tmp / "empty.npy").write_bytes(b"")
    np.save(tmp / "object.npy", np.array([0.2, None, "x"], dtype=object), allow_pickle=True)
    np.save(tmp / "neg.npy", np.array([0.2, -0.1, 0.2]))
    (tmp / "dir").mkdir()
    return {p.name: str(p) for p in tmp.iterdir()}


# (argv, exit status, what the one line must say)
CASES = [
    # parameters: the flags, not the Python names
    (["simulate", "--N", "3", "--K", "nan", "--F", "1"], 2, "--K must be finite"),
    (["simulate", "--N", "3", "--Kbar", "-1", "--F", "1"], 2, "--Kbar must be >= 0"),
    (["simulate", "--N", "3", "--K", "1", "--F", "-2"], 2, "--F must be >= 0"),
    (["simulate", "--N", "3", "--K", "1", "--F", "1", "--seed", "-1"], 2, "--seed must be a non-negative integer, got"),
    (["simulate", "--N", "3", "--K", "1", "--F", "1", "--gamma-file", "FILE:neg.npy"], 2,
     "oscillator 2 has gamma = -0.1"),
    (["simulate", "--case", "fig9"], 2, "unknown case 'fig9'; choose from fig2"),
    (["simulate", *P, "--transient", "0", "--window", "3", "--n-sub", "2"], 2, "(--window 3 / --n-sub 2)"),
    (["map", *P, "--transient", "0", "--window", "3", "--n-sub", "2", *AX, "--out", "OUT/m.npz"], 2,
     "(--window 3 / --n-sub 2)"),
    (["simulate", *P, *R, "--method", "rk4", "--rtol", "1e-8"], 2, "--rtol applies to --method dop853 or cvode only"),
    (["simulate", *P, *R, "--initial", ""], 2, "--initial is empty"),
    # files: plain reasons, rows counted from 1
    (["simulate", "--N", "3", "--K", "1", "--F", "1", "--gamma-file", "FILE:ragged.txt"], 2,
     "data row 2 holds 1 value(s), the rows before it 2"),
    (["simulate", "--N", "3", "--K", "1", "--F", "1", "--gamma-file", "FILE:words.txt"], 2,
     "'fast' (data row 2, column 1) is not a number"),
    (["simulate", "--N", "3", "--K", "1", "--F", "1", "--gamma-file", "FILE:garbage.npy"], 2, "not a valid .npy file"),
    (["simulate", "--N", "3", "--K", "1", "--F", "1", "--gamma-file", "FILE:empty.npy"], 2, "empty or truncated"),
    (["simulate", "--N", "3", "--K", "1", "--F", "1", "--gamma-file", "FILE:object.npy"], 2, "Python objects"),
    # solver failures: the option to change, not CVODE's own message
    (["simulate", *P, *R, "--method", "cvode", "--max-steps", "1"], 3, "raise --max-steps (now 1)"),
    # sweeps and the atlas
    (["sweep", *P, *R, "--param", "Q=1:2:2"], 2, "choose from F, K, Kbar, gamma1, gamma_mean"),
    (["sweep", *P, *R, "--param", "F=0:2:2:log"], 2, "a log axis needs positive bounds"),
    (["atlas", *P, *R, *AX, "--out", "OUT/a.zarr", "--starts", "rest,foo"], 2, "--starts must be distinct names"),
    (["atlas", *P, *R, *AX, "--out", "OUT/a.zarr", "--starts", "given"], 2, "--starts given needs --initial FILE"),
    (["figures", "--outdir", "/proc/hmf-no-such"], 2, "--outdir /proc/hmf-no-such: the figure"),
    # ringdown: its new --out, its options
    (["ringdown", "--from-regime", "2", "--N", "12", "--out", "OUT"], 2, "--out"),
    (["ringdown", "--from-regime", "2", "--N", "12", "--out", "FILE:dir"], 2, "is a directory"),
    (["ringdown", "--from-regime", "2", "--N", "12", "--out", "/proc/version"], 2, "cannot be written"),
    (["ringdown", "--from-regime", "2", "--N", "12", "--out", "FILE:ragged.txt/x.nc"], 2, "not a directory"),
    (["ringdown", "--from-regime", "2", "--N", "1"], 2, "--N must be >= 2"),
    (["ringdown", "--from-regime", "2", "--N", "12", "--ramp", "nan"], 2, "--ramp must be finite"),
    (["ringdown", "--from-regime", "2", "--case", "fig9"], 2, "choose from"),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return _files(tmp_path_factory.mktemp("inputs"))


def _resolve(argv, files, tmp_path):
    out = []
    for a in argv:
        if a.startswith("FILE:"):
            name, _, rest = a[5:].partition("/")
            a = files[name] + (f"/{rest}" if rest else "")
        out.append(a.replace("OUT", str(tmp_path)))
    return out


@pytest.mark.parametrize("argv, code, word", CASES, ids=[f"{i}-{c[0][0]}" for i, c in enumerate(CASES)])
def test_messages_speak_the_options(argv, code, word, files, tmp_path, capsys):
    got = main(_resolve(argv, files, tmp_path))
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert got == code, f"{argv}: exit {got}, expected {code}; stderr: {err!r}"
    assert len(lines) == 1, f"{argv}: expected one line, got {lines}"
    assert word in lines[0], f"{argv}: {word!r} not in {lines[0]!r}"
    assert not FORBIDDEN.search(lines[0].split(": ", 2)[-1]), f"{argv}: internals in {lines[0]!r}"
    if code == 2:
        assert out == "" and not any(p.suffix in (".nc", ".zarr") for p in tmp_path.iterdir())


def test_the_bad_input_battery_speaks_the_options(files, tmp_path, capsys):
    """Every message of tests/test_bad_input.py's tables is free of internals too (one case per message form)."""
    import test_bad_input as battery

    (tmp_path / "inputs").mkdir()
    bfiles = battery._files(tmp_path / "inputs")
    seen = set()
    for cmd, argv, code, word in battery.CASES:
        argv = battery._resolve(argv, bfiles, tmp_path)
        main(argv)
        err = capsys.readouterr().err.strip()
        form = re.sub(r"[-\d.e]+|'[^']*'|/\S+", "#", err)
        if form in seen:
            continue
        seen.add(form)
        assert not FORBIDDEN.search(err.split(": ", 2)[-1]), f"{argv}: internals in {err!r}"
    assert len(seen) > 50


def test_ringdown_names_the_case_honestly():
    """The paper's panel of a regime is named as such only at its own N (at another N it has another k = K/N and
    another damping draw: not the paper's panel)."""
    assert _panel("1b", None)[1] == "fig3A" and _panel("1b", 100)[1] == "fig3A"
    assert _panel("1b", 20)[1] == "fig3A at N=20" and _panel("2", 12)[1] == "fig4A at N=12"
    assert _panel("1a", None)[1] == "fig2*"
    p, _ = _panel("1b", 20)
    assert p.N == 20 and p.Kbar == pytest.approx(0.8)


def test_ringdown_out_writes_both_runs_and_the_table(tmp_path, capsys):
    out = tmp_path / "rd.nc"
    assert main(["ringdown", "--from-regime", "2", "--N", "12", "--json", "--out", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["name"] == "fig4A at N=12"
    with xr.open_dataset(out) as ds:
        ds = ds.load()
    assert [str(m) for m in ds["model"].values] == ["full", "reduced"] and ds.sizes["oscillator"] == 12
    rows = {r["quantity"]: r for r in d["rows"]}
    # the file's energy at the switch-off is the table's (the force goes off at the first sample: --delay 0)
    assert float(ds["E"].sel(model="full")[0]) == pytest.approx(rows["E at switch-off"]["full"], rel=1e-12)
    assert float(ds["full"].sel(quantity="E at switch-off")) == pytest.approx(rows["E at switch-off"]["full"],
                                                                               rel=1e-15)


def test_atlas_warnings_are_one_line_each(capsys, tmp_path):
    """The atlas's tasks run in worker processes, which print a warning with its Python source line, once per task:
    the warnings travel with the results and the command prints each once, as one line."""
    rc = main(["atlas", *P, "--transient", "0", "--window", "25", "--n-sub", "2", *AX, "--starts", "rest,up,down",
               "--out", str(tmp_path / "a.zarr"), "--workers", "2"])
    err = capsys.readouterr().err
    assert rc == 0
    lines = err.strip().splitlines()
    assert lines and all(line.startswith("hmfreduced atlas: warning: ") for line in lines), lines
    assert len(lines) == len(set(lines)) == 1 and "fewer than 12 forcing periods" in lines[0]
    assert "record.py" not in err and "simulate(" not in err


def test_atlas_api_warns_each_task_warning_once(tmp_path):
    """Through the Python API the tasks' warnings reach the caller's filters: under Python's default filter, once."""
    base = h.Params.from_Kbar(3, 0.5, 2.0, h.draw_gamma(3, 0.2, 0.05, seed=1))
    opts = h.RunOptions(transient=0.0, window=25.0, n_sub=2)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("default")
        atlas(base, parse_axis("F=1:2:2"), parse_axis("Kbar=0.5:1:2"), out=tmp_path / "a.zarr", starts=("rest",),
              options=opts, client="serial")
    periods = [w for w in rec if "fewer than 12 forcing periods" in str(w.message)]
    assert len(periods) == 1 and periods[0].category is RuntimeWarning
