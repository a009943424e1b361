"""The figure pipeline in quick mode: every figure and script, the cache's checksums, where quick output
goes, the derivation stamp, atomic figure files, interruption and worker clean-up."""
import csv
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import matplotlib.figure
import numpy as np
import pytest

from hmfreduced import derive, pipeline
from hmfreduced.plotting import figures as plotting

ROOT = Path(__file__).resolve().parents[1]
STEMS = ("fig1", "fig2", "fig3", "fig4")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("figs")
    mp = pytest.MonkeyPatch()
    mp.setenv("HMFREDUCED_CACHE", str(root / "cache"))
    lines = []
    out = pipeline.run_all(quick=True, outdir=root / "out", check_derivations=False, progress=lines.append)
    yield root, out, lines
    mp.undo()


def test_every_figure_written_and_marked_quick(quick_run):
    root, out, lines = quick_run
    for stem in STEMS:
        for ext in ("png", "pdf", "json"):
            f = root / "out" / f"{stem}.{ext}"
            assert f.exists() and f.stat().st_size > 0, f
        assert json.loads((root / "out" / f"{stem}.json").read_text())["quick"] is True
    for stem in ("fig2", "fig3_A", "fig3_B", "fig3_C", "fig4_A", "fig4_B", "fig4_C"):
        assert (root / "out" / f"{stem}.csv").exists()
    md = (root / "out" / "validation-quick.md").read_text()
    assert "QUICK MODE" in md
    assert any("[8/8]" in line for line in lines) and "done:" in lines[-1]
    assert any("fig2: computed" in line for line in lines)
    assert not list((root / "out").glob("*.tmp")) and not list((root / "cache").glob("*.tmp"))


def test_csv_columns_name_what_they_hold(quick_run):
    root, _, _ = quick_run
    head2 = next(csv.reader((root / "out" / "fig2.csv").read_text().splitlines()))
    head3 = next(csv.reader((root / "out" / "fig3_A.csv").read_text().splitlines()))
    assert head2[0] == "gamma_n" and "w_Omega_full" in head2 and "w_F_paper" in head2 and "w_F_second_order" in head2
    assert not any(h.startswith("w_Omega_") for h in head3)                 # u_n = 2 w_n / A^2, named u_*
    assert {"u_Omega_full", "u_Gamma_reduced", "u_F_paper", "u_F_full_err", "resid_Omega_paper"} <= set(head3)
    d3 = json.loads((root / "out" / "fig3.json").read_text())
    s = d3["fig3A"]["series"]
    A = d3["fig3A"]["A"]
    w_full = np.asarray(d3["fig3A"]["panel"]["shown"]["per_n"]["w_Omega_full"])[1:]
    order = np.argsort(d3["fig3A"]["panel"]["shown"]["per_n"]["gamma"][1:], kind="stable")
    assert np.allclose(s["u_Omega_full"], 2 * w_full[order] / A ** 2, rtol=1e-12)
    # the residual strip: full minus the paper's closed form, relative to the RMS of the full values
    w_paper = np.asarray(d3["fig3A"]["panel"]["shown"]["per_n"]["w_Omega_paper"])[1:][order]
    rms = np.sqrt(np.mean(w_full ** 2))
    assert np.allclose(s["resid_Omega_paper"], (w_full[order] - w_paper) / rms, rtol=1e-10, atol=1e-14)


def test_series_content(quick_run):
    root, _, _ = quick_run
    d1 = json.loads((root / "out" / "fig1.json").read_text())
    assert set(d1) == {"quick", "inputs", "1a", "1b", "2"}
    for regime, s in d1.items():
        if regime in ("quick", "inputs"):
            continue
        assert np.asarray(s["theta_minus_tau0"]).shape == (len(s["tau"]), 6)   # oscillator 1 + five of the set
        assert np.asarray(s["eps"]).shape == (len(s["tau"]), 5)
        assert s["reached"] == regime
    # the mean field's oscillation is the closed form's A within the quick run's accuracy (a few %)
    for regime in ("1b", "2"):
        half_swing = np.ptp(d1[regime]["Theta_detrended"]) / 2
        assert half_swing == pytest.approx(d1[regime]["A"]["paper"], rel=0.2)
    assert np.ptp(d1["1a"]["Theta_detrended"]) < 1e-6                          # locked: no oscillation
    d2 = json.loads((root / "out" / "fig2.json").read_text())
    for key in ("gamma_n", "w_Omega_paper", "w_Omega_full", "w_Omega_reduced", "w_Gamma_full", "w_F_reduced"):
        assert len(d2["series"][key]) == pipeline._QUICK["N"] - 1
    assert np.all(np.diff(d2["series"]["gamma_n"]) >= 0)
    d3 = json.loads((root / "out" / "fig3.json").read_text())
    assert set(d3) == {"quick", "inputs", "fig3A", "fig3B", "fig3C"}
    for name in ("fig3A", "fig3B", "fig3C"):
        # normalised rates u = 2 w / A^2 balance per oscillator like the rates themselves
        s = d3[name]["series"]
        bal = np.asarray(s["u_Omega_full"]) + np.asarray(s["u_Gamma_full"]) + np.asarray(s["u_F_full"])
        assert np.max(np.abs(bal)) < 1e-4 * np.max(np.abs(s["u_Gamma_full"]))


def test_fig2_substitution_is_honest(quick_run):
    root, _, _ = quick_run
    p = json.loads((root / "out" / "fig2.json").read_text())["panel"]
    assert p["caption"]["classification"]["full"]["regime"] == "1b"       # what the caption's numbers give
    assert p["substituted"] and p["shown"]["classification"]["full"]["regime"] == "1a"
    md = (root / "out" / "validation-quick.md").read_text()
    assert "Substituted" in md and "reaches **1b**" in md


@pytest.mark.parametrize("stem", STEMS)
def test_scripts_run_in_quick_mode(quick_run, stem, tmp_path):
    """The thin scripts in figures/ draw from the (here: already filled) cache into --outdir."""
    root, _, _ = quick_run
    env = dict(os.environ, HMFREDUCED_CACHE=str(root / "cache"),
               PYTHONPATH=os.pathsep.join([str(ROOT)] + os.environ.get("PYTHONPATH", "").split(os.pathsep)))
    r = subprocess.run([sys.executable, str(ROOT / "figures" / f"{stem}.py"), "--quick", "--outdir", str(tmp_path)],
                       env=env, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "computed" not in r.stderr                                         # everything came from the cache
    assert (tmp_path / f"{stem}.png").stat().st_size > 0
    assert (tmp_path / f"{stem}.json").read_bytes() == (root / "out" / f"{stem}.json").read_bytes()


def test_redrawn_figures_are_byte_identical(quick_run, tmp_path, monkeypatch):
    root, _, _ = quick_run
    monkeypatch.setenv("HMFREDUCED_CACHE", str(root / "cache"))
    lines = []
    out = pipeline.run_all(quick=True, outdir=tmp_path, check_derivations=False, progress=lines.append)
    assert not any("computed" in line for line in lines)
    for f in map(Path, out["files"]):
        assert f.read_bytes() == (root / "out" / f.name).read_bytes(), f.name
    # a rerun finds every figure current: nothing is redrawn, every file stays as it is
    stamps = {f: os.stat(f).st_mtime_ns for f in out["files"] if not f.endswith(".md")}
    lines.clear()
    again = pipeline.run_all(quick=True, outdir=tmp_path, check_derivations=False, progress=lines.append)
    assert sum("current" in line for line in lines) == len(STEMS)
    assert not any(line.endswith(": drawn") for line in lines)
    assert again["files"] == out["files"] and all(os.stat(f).st_mtime_ns == t for f, t in stamps.items())


# --------------------------------------------------------------------------- cache entries
def _corruptions(text: str) -> dict:
    entry = json.loads(text)
    full = entry["data"]["rows"][0]["full"]
    digits = repr(full)
    i = next(i for i, ch in enumerate(digits) if ch in "123456789")
    changed = digits[:i] + str(int(digits[i]) % 9 + 1) + digits[i + 1:]
    assert digits in text and changed != digits
    return {"empty object": "{}", "null": "null", "truncated": text[: len(text) // 2],
            "changed digit": text.replace(digits, changed, 1), "empty file": ""}


def test_corrupt_cache_entries_are_detected(quick_run, tmp_path, monkeypatch):
    root, _, _ = quick_run
    entry = next((root / "cache").glob("fig3A-*.json"))
    text = entry.read_text()
    assert pipeline._load(entry) is not None
    for what, bad in _corruptions(text).items():
        p = tmp_path / entry.name
        p.write_text(bad)
        with pytest.warns(pipeline.CacheWarning, match=p.name):
            assert pipeline._load(p) is None, what


def test_corrupt_cache_entry_is_recomputed(quick_run, monkeypatch):
    root, _, _ = quick_run
    monkeypatch.setenv("HMFREDUCED_CACHE", str(root / "cache"))
    entry = next((root / "cache").glob("fig3A-*.json"))
    good = entry.read_text()
    entry.write_text(_corruptions(good)["changed digit"])
    lines = []
    with pytest.warns(pipeline.CacheWarning, match=entry.name):
        p = pipeline.panel("fig3A", quick=True, progress=lines.append)
    assert any("computed" in line for line in lines)
    assert entry.read_text() == good                     # recomputed, identical to the first computation
    assert p["shown"]["rows"][0]["full"] == json.loads(good)["data"]["rows"][0]["full"]
    lines.clear()
    pipeline.panel("fig3A", quick=True, progress=lines.append)
    assert lines and all("cached" in line for line in lines)


# --------------------------------------------------------------------------- where output goes
def test_quick_output_never_replaces_full_results(tmp_path):
    fig, summary = pipeline.output_paths(quick=True, root=tmp_path)
    assert fig == tmp_path / "figures" / "quick" and summary.parent == fig
    fig, summary = pipeline.output_paths(quick=False, root=tmp_path)
    assert fig == tmp_path / "figures" and summary == tmp_path / "docs" / "validation.md"
    fig, summary = pipeline.output_paths(quick=False, outdir=tmp_path / "x", root=tmp_path)
    assert summary == tmp_path / "x" / "validation.md"            # --outdir never rewrites docs/
    full = tmp_path / "full"
    full.mkdir()
    (full / "fig2.json").write_text(json.dumps({"quick": False}))
    before = sorted(p.name for p in full.iterdir())
    with pytest.raises(ValueError, match="full run"):
        pipeline.run_all(quick=True, outdir=full, check_derivations=False, progress=lambda _: None)
    assert sorted(p.name for p in full.iterdir()) == before


def test_figure_files_are_written_atomically(tmp_path, monkeypatch):
    """A failing write (a full disk) leaves the previous file, not a truncated one."""
    import errno

    (tmp_path / "f.png").write_bytes(b"previous")

    def full_disk(self, fh, **kw):
        fh.write(b"\x89PNG partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full_disk)
    fig = matplotlib.figure.Figure()
    with pytest.raises(OSError, match="space"):
        plotting.save(fig, tmp_path, "f", {})
    assert (tmp_path / "f.png").read_bytes() == b"previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]


# --------------------------------------------------------------------------- derivation stamp
def _tree(tmp_path):
    for rel in ("derivations", "hmfreduced/_generated"):
        (tmp_path / rel).mkdir(parents=True)
    (tmp_path / "derivations" / "a.py").write_text("x = 1\n")
    (tmp_path / "derivations" / "REPORT.md").write_text("report\n")
    (tmp_path / "hmfreduced" / "_generated" / "m.py").write_text("y = 2\n")
    return tmp_path


def test_stamp_tracks_derivations_generated_files_and_sympy(tmp_path, monkeypatch):
    root = _tree(tmp_path)
    assert not derive.is_current(root)                           # no stamp yet
    derive._write_stamp(root)
    assert derive.is_current(root)
    (root / "derivations" / "a.py").write_text("x = 2\n")
    assert not derive.is_current(root)                           # a derivation changed
    derive._write_stamp(root)
    (root / "hmfreduced" / "_generated" / "m.py").write_text("y = 3\n")
    assert not derive.is_current(root)                           # a generated file edited by hand
    derive._write_stamp(root)
    (root / "derivations" / "REPORT.md").write_text("edited\n")
    assert not derive.is_current(root)
    derive._write_stamp(root)
    monkeypatch.setattr(derive.importlib.metadata, "version", lambda name: "0.0-other")
    assert not derive.is_current(root)                           # another SymPy
    (root / derive.STAMP).write_text("{not json")
    assert not derive.is_current(root)


def test_main_job_skips_the_derivation_check_only_when_the_stamp_matches(tmp_path, monkeypatch):
    root = _tree(tmp_path)
    calls = []
    monkeypatch.setattr(derive, "find_derivations", lambda: root)
    monkeypatch.setattr(derive, "run", lambda check=False, outdir=None: calls.append(check) or 0)
    derive._write_stamp(root)
    lines = []
    pipeline._check_derivations(lines.append)
    assert calls == [] and "stamp matches" in lines[-1]
    (root / "derivations" / "a.py").write_text("x = 3\n")
    pipeline._check_derivations(lines.append)
    assert calls == [True]


def test_committed_stamp_is_current():
    """The stamp in the repository matches derivations/ and _generated/ (else run `hmfreduced derive`);
    that the generated files equal a fresh regeneration is test_derivations' full check."""
    assert derive.is_current(ROOT)


# --------------------------------------------------------------------------- interruption
def _tagged(tag: str) -> list:
    """Pids of live processes whose environment carries ``tag``."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if tag.encode() in (d / "environ").read_bytes():
                    stat = (d / "stat").read_text()
                    if stat.split(")")[-1].split()[0] != "Z":
                        out.append(int(d.name))
            except OSError:
                pass
    return out


def _start_job(tmp_path):
    tag = f"HMFREDUCED_TEST_TAG={uuid.uuid4().hex}"
    env = dict(os.environ, HMFREDUCED_CACHE=str(tmp_path / "cache"), HMFREDUCED_TEST_TAG=tag.split("=")[1])
    proc = subprocess.Popen([sys.executable, "-m", "hmfreduced", "figures", "--quick", "--no-check", "--outdir",
                             str(tmp_path / "out")], env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    for line in proc.stderr:                          # wait until the workers are computing
        if line.startswith("panels"):
            break
    time.sleep(2.0)
    assert len(_tagged(tag)) >= 3, "expected the main process and two workers"
    return proc, tag


def _gone(tag, timeout=10.0) -> bool:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if not _tagged(tag):
            return True
        time.sleep(0.2)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_stops_promptly_and_ends_the_workers(tmp_path):
    proc, tag = _start_job(tmp_path)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)                # as a terminal's Ctrl-C: the whole process group
    proc.wait(timeout=15)
    proc.stderr.close()
    assert time.monotonic() - t0 < 10 and proc.returncode != 0
    assert _gone(tag, 5.0)
    assert not list((tmp_path / "cache").glob("*.tmp"))
    for entry in (tmp_path / "cache").glob("*.json"):    # whatever was stored is whole
        assert pipeline._load(entry) is not None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_end_with_a_killed_parent(tmp_path):
    proc, tag = _start_job(tmp_path)
    proc.kill()                                       # SIGKILL: no clean-up code runs in the parent
    proc.wait(timeout=5)
    proc.stderr.close()
    assert _gone(tag, 10.0)


def test_every_committed_atlas_is_drawn_with_its_prefix_and_a_missing_one_is_named(tmp_path):
    import shutil
    lines = []
    for data, prefix in pipeline.ATLASES:
        src = ROOT / "docs" / "atlas" / data
        assert src.exists(), f"{data} is listed in pipeline.ATLASES but not committed in docs/atlas"
    shutil.copy(ROOT / "docs" / "atlas" / pipeline.ATLAS_DATA, tmp_path / pipeline.ATLAS_DATA)
    out = pipeline.atlas_maps(tmp_path, pipeline.ATLAS_DATA, "x_", say=lines.append)
    assert sorted(p.name for p in out) == sorted(f"x_{m}.{e}" for m in pipeline.ATLAS_MAPS for e in ("png", "pdf"))
    assert all(p.stat().st_size > 10_000 for p in out)
    assert pipeline.atlas_maps(tmp_path, "absent.nc", "y_", say=lines.append) == []
    assert "absent.nc is missing" in lines[-1] and "hmfreduced atlas" in lines[-1]
    assert pipeline.hysteresis_figure(tmp_path, say=lines.append) == [] and "hmfreduced sweep" in lines[-1]
