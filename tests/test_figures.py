"""The figure pipeline in quick mode: every script runs, every output exists with its series."""
import json

import numpy as np
import pytest

from hmfreduced import pipeline

EXPECTED = {
    "fig1": ["1a", "1b", "2"],
    "fig2": ["gamma_n", "w_Omega_analytic", "w_Omega_full", "w_Omega_reduced", "w_Gamma_full", "w_F_reduced"],
}


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("figs")
    mp = pytest.MonkeyPatch()
    mp.setenv("HMFREDUCED_CACHE", str(root / "cache"))
    lines = []
    out = pipeline.run_all(quick=True, outdir=root / "out", check_derivations=False, progress=lines.append)
    yield root, out, lines
    mp.undo()


def test_every_figure_written(quick_run):
    root, out, lines = quick_run
    for stem in ("fig1", "fig2", "fig3", "fig4"):
        for ext in ("png", "pdf", "json"):
            f = root / "out" / f"{stem}.{ext}"
            assert f.exists() and f.stat().st_size > 0, f
    for stem in ("fig2", "fig3_A", "fig3_B", "fig3_C", "fig4_A", "fig4_B", "fig4_C"):
        assert (root / "out" / f"{stem}.csv").exists()
    assert (root / "out" / "validation-quick.md").exists()
    assert any("[panel 7/7]" in line for line in lines) and "done:" in lines[-1]


def test_series_content(quick_run):
    root, _, _ = quick_run
    d1 = json.loads((root / "out" / "fig1.json").read_text())
    assert set(d1) == set(EXPECTED["fig1"])
    for regime, s in d1.items():
        th = np.asarray(s["phase_minus_tau"])
        assert th.shape == (len(s["t"]), 6)                        # oscillator 1 + five of the Omega-set
    d2 = json.loads((root / "out" / "fig2.json").read_text())
    for key in EXPECTED["fig2"]:
        assert len(d2["series"][key]) == pipeline._QUICK["N"] - 1
    assert np.all(np.diff(d2["series"]["gamma_n"]) >= 0)
    d3 = json.loads((root / "out" / "fig3.json").read_text())
    assert set(d3) == {"fig3A", "fig3B", "fig3C"}
    for name, v in d3.items():
        # normalised rates u = 2 w / A^2 balance per oscillator like the rates themselves
        s = v["series"]
        bal = np.asarray(s["w_Omega_full"]) + np.asarray(s["w_Gamma_full"]) + np.asarray(s["w_F_full"])
        assert np.max(np.abs(bal)) < 1e-4 * np.max(np.abs(s["w_Gamma_full"]))


def test_fig2_substitution_is_honest(quick_run):
    root, _, _ = quick_run
    d2 = json.loads((root / "out" / "fig2.json").read_text())
    p = d2["panel"]
    assert p["caption"]["classification"]["full"]["regime"] == "1b"       # what the caption's numbers give
    assert p["substituted"] and p["shown"]["classification"]["full"]["regime"] == "1a"
    md = (root / "out" / "validation-quick.md").read_text()
    assert "Substituted" in md and "reaches **1b**" in md


def test_cache_reused_and_atomic(quick_run, monkeypatch):
    root, _, _ = quick_run
    monkeypatch.setenv("HMFREDUCED_CACHE", str(root / "cache"))
    lines = []
    pipeline.panel("fig3A", quick=True, progress=lines.append)
    assert lines and all("cached" in line for line in lines)
    assert not list((root / "cache").glob("*.tmp"))
    # a corrupt entry is recomputed, not trusted
    entry = next((root / "cache").glob("fig3A-*.json"))
    entry.write_text("{not json")
    lines.clear()
    pipeline.panel("fig3A", quick=True, progress=lines.append)
    assert "recomputing" in lines[0] and json.loads(entry.read_text())["regime"] == "1b"
