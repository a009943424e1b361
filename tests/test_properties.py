"""Property-based tests (hypothesis) of the public API and the option parsers (issue 27 item 2).

Random parameters, axis specifications, gamma files, state files and RunOptions either work or fail with the
documented exception and a one-line message: ValueError in the Python API; exit 2 (bad input) or 3 (solver failure)
with one line on stderr on the command line; never a traceback, an "internal error", a hang or a NaN in a result that
claims success. The budgets (max_examples, deadline) are measured on a 2-core machine shared with other jobs: the
file runs in ~1 min of the default suite.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hmfreduced as h
from hmfreduced.cli import main
from hmfreduced.studies.axes import check_axes, parse_axis

# the API's constructors and parsers are microseconds: many examples; the command-line runs integrate (short runs
# below, ~0.1-1 s each): few, with a deadline that a hang or a runaway integration would exceed
FAST = settings(max_examples=300, deadline=1000, suppress_health_check=[HealthCheck.function_scoped_fixture])
RUNS = settings(max_examples=25, deadline=20000, suppress_health_check=[HealthCheck.function_scoped_fixture])
# a short run: a transient of 10 periods, a window of 2 x 12 periods, a step limit that ends a stiff case at once
SHORT = ["--transient", str(10 * 2 * math.pi), "--window", str(24 * 2 * math.pi), "--n-sub", "2",
         "--max-steps", "20000", "--quiet"]

# numbers a user might type: ordinary values, edges, extremes, non-finite
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(
    [0.0, -0.0, 1e-300, 1e300, -1.0, 1.0, 0.1, 5e-324, 1.7976931348623157e308, math.nan, math.inf, -math.inf]))
positive = st.floats(min_value=1e-3, max_value=1e3)


def one_line(msg: str) -> bool:
    return bool(msg) and "\n" not in msg.strip()


def cli(argv, capsys):
    """(exit status, stdout, stderr) of ``main``, with the command line's contract checked."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err + out and "internal error" not in err, err
    assert code in (0, 2, 3), (argv, code, err)
    if code:
        assert len(err.strip().splitlines()) == 1, (argv, err)
    return code, out, err


@FAST
@given(N=st.one_of(st.integers(-3, 50), st.sampled_from([2.5, "3", None, True])), K=numbers, F=numbers,
       gamma=st.lists(numbers, min_size=0, max_size=6))
def test_params_valid_or_one_line_value_error(N, K, F, gamma):
    try:
        p = h.Params(N=N, K=K, F=F, gamma=gamma)
    except ValueError as exc:
        assert one_line(str(exc))
        return
    assert p.N >= 2 and np.all(np.isfinite(p.gamma)) and np.all(p.gamma > 0)
    assert math.isfinite(p.K) and math.isfinite(p.F) and p.K >= 0 and p.F >= 0


option_values = st.one_of(st.none(), numbers, st.integers(-5, 10**13))


@FAST
@given(transient=option_values, window=option_values, n_sub=st.one_of(st.integers(-2, 40), numbers),
       method=st.sampled_from(["dop853", "cvode", "rk4", "euler", ""]), rtol=option_values, atol=option_values,
       dt=option_values, t0=option_values, max_steps=option_values, cvode_max_order=option_values)
def test_run_options_valid_or_one_line_value_error(**kw):
    kw = {k: v for k, v in kw.items() if v is not None}
    p = h.Params(N=3, K=1.0, F=0.1, gamma=[0.2, 0.2, 0.2])
    try:
        o = h.RunOptions(**kw)
        T, W = o.resolve(p)
    except ValueError as exc:
        assert one_line(str(exc))
        return
    assert math.isfinite(T) and T >= 0 and math.isfinite(W) and W > 0


axis_text = st.one_of(
    st.text(max_size=30),
    st.builds(lambda n, lo, hi, k, log: f"{n}={lo}:{hi}:{k}" + (":log" if log else ""),
              st.sampled_from(["F", "K", "Kbar", "gamma1", "gamma_mean", "sigma_gamma", "N", "G", ""]),
              numbers, numbers, st.integers(-2, 6), st.booleans()))


@FAST
@given(x=axis_text, y=axis_text)
def test_axes_parse_and_check_or_one_line_value_error(x, y):
    base = h.Params.from_Kbar(4, 0.5, 1.0, h.draw_gamma(4, 0.2, 0.05, seed=1))
    try:
        axes = [parse_axis(x), parse_axis(y)]
        check_axes(base, axes, h.RunOptions(transient=10.0))
    except ValueError as exc:
        assert one_line(str(exc))
        return
    for _, values in axes:
        assert values.size >= 1 and np.all(np.isfinite(values))


gamma_file_text = st.one_of(
    st.text(max_size=80),
    st.lists(numbers, min_size=0, max_size=6).map(lambda v: "\n".join(repr(x) for x in v)),
    st.lists(positive, min_size=3, max_size=3).map(lambda v: " ".join(str(x) for x in v)))


@RUNS
@given(text=gamma_file_text)
def test_gamma_files(text, tmp_path, capsys):
    f = tmp_path / "gamma.txt"
    f.write_text(text)
    code, out, _ = cli(["analytic", "--N", "3", "--K", "1", "--F", "2", "--gamma-file", f, "--regime", "1b",
                        "--json"], capsys)
    assert code in (0, 2)
    if code == 0:
        d = json.loads(out)
        assert len(d["params"]["gamma"]) == 3 and all(g > 0 for g in d["params"]["gamma"])


@RUNS
@given(blob=st.binary(max_size=300), npz=st.booleans())
def test_state_files(blob, npz, tmp_path, capsys):
    """A state or initial-state file of random bytes is refused in one line (exit 2), never run."""
    f = tmp_path / ("state.npz" if npz else "init.txt")
    f.write_bytes(blob)
    code, _, _ = cli(["simulate", "--N", "3", "--K", "1", "--F", "2", *SHORT, "--initial", f], capsys)
    if code == 0:               # only a text file can hold 2N = 6 valid numbers by chance
        assert not npz


@RUNS
@given(N=st.integers(2, 6), K=st.one_of(positive, st.sampled_from([0.0, 1e-300, 1e6])),
       F=st.one_of(positive, st.sampled_from([0.0, 1e-300, 1e6])), g=st.one_of(positive, st.just(1e-300)),
       std=st.floats(0.0, 0.5), method=st.sampled_from(["dop853", "rk4", "cvode"]))
def test_simulate_runs_or_fails_in_one_line(N, K, F, g, std, method, capsys):
    """A run that succeeds reports finite rates and error bars; one that cannot says why in one line."""
    argv = ["simulate", "--N", N, "--K", K, "--F", F, "--gamma-mean", g, "--gamma-std", std, "--method", method,
            *SHORT, "--json"]
    if method == "rk4":
        argv.remove("--max-steps")
        argv.remove("20000")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # main() prints its own warnings; the contract is on errors
        code, out, err = cli(argv, capsys)
    if code == 0:
        d = json.loads(out)
        for k in ("w_Omega", "w_Gamma", "w_F", "w_Omega_err", "w_Gamma_err", "w_F_err", "frequency"):
            assert all(v is not None and math.isfinite(v) for v in d[k]), (k, d[k])
        assert d["invariants"]["ok"] or "warning: the invariants fail" in err


def test_the_budget_is_bounded():
    """The settings are the ones measured; a larger budget belongs in the slow suite."""
    assert FAST.max_examples * FAST.deadline.total_seconds() <= 300
    assert RUNS.max_examples <= 25


@pytest.mark.slow
@settings(max_examples=300, deadline=60000)
@given(N=st.integers(2, 12), K=numbers, F=numbers, g=numbers, std=numbers)
def test_simulate_extremes_slow(N, K, F, g, std):
    """The wide version: any numbers at all as parameters, through the CLI (hundreds of runs)."""
    import contextlib
    import io

    e = io.StringIO()
    with contextlib.redirect_stderr(e), contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main([str(a) for a in ["simulate", "--N", N, "--K", K, "--F", F, "--gamma-mean", g, "--gamma-std",
                                      std, *SHORT]])
    assert code in (0, 2, 3) and "Traceback" not in e.getvalue() and "internal error" not in e.getvalue()
    if code:
        assert len(e.getvalue().strip().splitlines()) == 1
