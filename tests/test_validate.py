"""Three-way validation: the closed forms approach the reduced numerics in their stated limits."""
import csv
import io
import json

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced import harmonic
from hmfreduced.cases import CASES
from hmfreduced.studies.measure import measure_amplitudes
from hmfreduced.studies.validate import Row, render, validate

TWO_PI = 2 * np.pi
N = 20
Z = np.random.default_rng(2).standard_normal(N)
OPTS = dict(window=8 * 32 * TWO_PI)


def trunc(v, q, source="paper"):
    return v.row(q).truncation_err[source]


def test_regime_1b_truncation_error_falls_with_F():
    """(reg1) F >> Kbar, gamma_1: the truncation of (w1b1) shrinks as F grows (eta's swing ~ Kbar/F)."""
    err = {}
    for F in (10.0, 100.0):
        v = validate(h.Params.from_Kbar(N, 0.8, F, 0.2 + 0.01 * Z), "1b", **OPTS)
        assert not v.flagged
        err[F] = abs(trunc(v, "w_1^Omega"))
    assert err[100.0] < 0.6 * err[10.0]


def test_regime_2_truncation_error_falls_as_F_squared():
    """Regime 2 limit F << Kbar, gamma_1: the harmonic balance is an expansion in F (a_1, A ~ F)."""
    err = {}
    for F in (0.4, 0.1):
        g = 0.2 + 0.01 * Z
        g[0] = 10.0
        v = validate(h.Params.from_Kbar(N, 0.8, F, g), "2", **OPTS)
        assert not v.flagged
        err[F] = abs(trunc(v, "w_1^Omega"))
    assert err[0.1] < err[0.4] / 8            # (0.4/0.1)^2 = 16 for an O(F^2) truncation


def test_regime_1a_eta_error_falls_with_F():
    """(eta1a) eta = Gamma/F linearises the exact sin(eta) = Gamma/F: relative error (Gamma/F)^2 / 6."""
    err = {}
    for F in (20.0, 80.0):
        p = h.Params(N=N, K=float(N), F=F, gamma=0.05 + 0.003 * Z)
        v = validate(p, "1a", **OPTS)
        assert not v.flagged
        err[F] = abs(trunc(v, "eta"))
        G = p.Gamma / F
        assert err[F] == pytest.approx((np.arcsin(G) - G) / G, rel=0.05)
        assert abs(trunc(v, "eta", "derived")) < 1e-3 * err[F]      # the derived form is exact
    assert err[80.0] < err[20.0] / 10


def test_table_json_csv_and_flags():
    # regime 2 parameters, asked as 1b; gamma_1 = 1 (not 10) keeps 1b's necessary condition F + Kbar > gamma_1,
    # without which its closed forms are NaN (no entrained oscillator 1 can exist)
    p = h.Params.from_Kbar(N, 0.8, 0.5, np.r_[1.0, 0.2 + 0.01 * Z[1:]])
    v = validate(p, "1b", **OPTS)
    assert v.flagged and "reached regime '2'" in v.flagged[0]
    text = v.table()
    assert "!!!" in text and "w_1^Omega" in text
    d = json.loads(v.to_json())
    assert d["classification"]["full"]["regime"] == "2" and len(d["per_n"]["w_F_full"]) == N
    rows = list(csv.DictReader(io.StringIO(v.to_csv())))
    assert {r["quantity"] for r in rows} >= {"w_1^Omega", "w_n^Gamma max", "A", "nu", "|eps_n| max"}
    # one value and two errors per closed-form source, whatever harmonic.SOURCES holds
    assert v.sources == harmonic.SOURCES
    for s in (s.replace("-", "_") for s in harmonic.SOURCES):
        assert {s, f"truncation_err_{s}", f"total_err_{s}"} <= set(rows[0])
        assert len(d["per_n"][f"w_Omega_{s}"]) == N
    assert {"reduced_two_body", "reduced_second_order", "reduction_err_second_order"} <= set(rows[0])
    r = next(r for r in rows if r["quantity"] == "w_1^Omega")
    assert float(r["full"]) == pytest.approx(v.row("w_1^Omega").full, rel=1e-5)
    assert float(r["truncation_err_paper"]) == pytest.approx(
        (float(r["paper"]) - float(r["reduced_two_body"])) / abs(float(r["reduced_two_body"])), rel=1e-3)
    # the second-order closed form is measured against the second-order reduced model
    assert float(r["truncation_err_second_order"]) == pytest.approx(
        (float(r["second_order"]) - float(r["reduced_second_order"])) / abs(float(r["reduced_second_order"])),
        rel=1e-3)
    with pytest.raises(ValueError, match="regime"):
        validate(p, "3")


def test_amplitudes_measured_match_known_oscillation():
    """measure_amplitudes on the single forced oscillator: theta_1 = nu tau + A cos(...) with A known."""
    p = h.Params(N=3, K=0.0, F=0.05, gamma=np.array([1.0, 0.5, 0.5]))
    t = np.linspace(400, 400 + 6 * TWO_PI, 385)
    run = h.simulate(p, transient=300.0, window=4 * 12 * TWO_PI, n_sub=4, t_eval=t)
    # for K = 0 the Omega-set is at rest; oscillator 1's oscillation: amplitude F / sqrt(1 + gamma^2)
    m = measure_amplitudes(run, "2")
    assert m["a1"] == pytest.approx(0.05 / np.sqrt(2), rel=2e-3)


def test_cases_are_the_captions():
    assert CASES["fig2"].params().Kbar == pytest.approx(10.0)
    assert CASES["fig3B"].params().K == pytest.approx(3.0) and CASES["fig3B"].params().gamma1 == 1.6
    assert CASES["fig4C"].params().F == 0.5 and CASES["fig4C"].params().gamma1 == 10.0
    assert CASES["fig3A"].params().gamma_mean == pytest.approx(0.2, abs=0.01)


def _rows():
    """Rows with a missing value (no error bar) and a non-finite one, over three sources."""
    nan = float("nan")
    return [Row("w_1^Omega", -1.5e-3, 2e-11, {"two-body": -1.6e-3}, {"paper": -1.61e-3, "derived": -1.6e-3,
                                                                      "third": nan},
                {"two-body": 0.0667}, {"paper": 0.00625, "derived": 0.0, "third": nan},
                {"paper": 0.0733, "derived": 0.0667, "third": nan}, "relative"),
            Row("A", 7.9e-3, None, {"two-body": 7.93e-3}, {"paper": 7.93e-3, "derived": 7.93e-3, "third": 8e-3},
                {"two-body": 0.0038}, {"paper": 0.0, "derived": 0.0, "third": 0.0088},
                {"paper": 0.0038, "derived": 0.0038, "third": 0.0127}, "relative")]


def test_one_renderer_for_every_format():
    rows = _rows()
    text = render(rows, "json")
    assert "NaN" not in text
    d = json.loads(text)
    assert d[0]["closed"]["third"] is None and d[1]["full_err"] is None and d[1]["closed"]["third"] == 8e-3
    assert [Row.from_dict(x).quantity for x in d] == ["w_1^Omega", "A"]
    c = list(csv.reader(io.StringIO(render(rows, "csv"))))
    assert c[0] == ["quantity", "full", "full_err", "reduced_two_body", "paper", "derived", "third",
                    "reduction_err_two_body",
                    "truncation_err_paper", "truncation_err_derived", "truncation_err_third", "total_err_paper",
                    "total_err_derived", "total_err_third", "note"]
    assert c[1][6] == "" and c[2][2] == "" and float(c[2][6]) == 8e-3
    md = render(rows, "markdown").splitlines()
    assert md[0].count("|") == len(c[0]) and "third" in md[0]       # note stays out of the markdown table
    assert len(md) == 4 and "—" in md[2] and md[1].startswith("|---|---:")
    txt = render(rows, "text").splitlines()
    assert len(txt) == 3 and "—" in txt[1] and "truncation err third" in txt[0]
    with pytest.raises(ValueError, match="format"):
        render(rows, "xml")
