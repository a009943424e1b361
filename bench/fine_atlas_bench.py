"""The docs atlas's cost, whole commands side by side: another checkout's atlas against this one's (issue 24's goals).

Run from the repository root (each job is a whole ``hmfreduced atlas`` command on the docs atlas's plane and damping,
docs/findings.md Sect. 9; ~5-60 min per job on 2 cores)::

    .venv/bin/python bench/fine_atlas_bench.py --reference-tree /path/to/old/checkout --jobs ref,level0 --repeat 2
    .venv/bin/python bench/fine_atlas_bench.py --reference-tree DIR --jobs ref,depth3 --starts rest,corotating
    .venv/bin/python bench/fine_atlas_bench.py --quick     # N = 20, a 3 x 3 grid: checks that it runs

Jobs: ``ref`` the reference tree's atlas at its defaults (the fixed run length, 10 x 8 grid); ``level0`` this tree's
atlas on the same grid with the run length from the state (``--error-target``, default 1e-3); ``depth3`` the same
with ``--depth 3`` (boundaries 8x finer); ``level0-tol`` level0 with the integration tolerance matched to the error
target (``--rtol 1e-7 --atol 1e-9``, :data:`LOOSE_RTOL`, instead of the defaults 1e-10, 1e-12). Jobs run one after
the other, interleaved over the repetitions, so that the load of the shared machine falls on all of them; each is
timed in CPU seconds of the command and its worker processes (``resource.getrusage(RUSAGE_CHILDREN)``), and in wall
seconds. Reported per job: CPU and wall time, the point-starts computed and points per CPU-hour, and, for every job
against ``ref``, the largest deviation of oscillator 1's rates at their common point-starts in regime 1a/1b/2
(relative, and over the two runs' error bars).
Output: a markdown table on stdout, JSON with ``--out``; the stores are kept in ``--workdir`` (removed before each run).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
#: the level0-tol job's rtol: four orders below the error target 1e-3 (its atol two orders below that)
LOOSE_RTOL = 1e-7
STATUS_NOT_RUN = 0      # hmfreduced.studies.store.STATUS_NOT_RUN (not imported: the reference tree's stores are read too)
PLANE = ["--N", "100", "--Kbar", "0.8", "--F", "100", "--gamma-mean", "0.2", "--gamma-std", "0.05", "--seed", "1",
         "--gamma1", "0.22", "--x", "F=0.1:300:10:log", "--y", "Kbar=0.1:100:8:log"]
QUICK = ["--N", "20", "--Kbar", "0.8", "--F", "100", "--gamma-mean", "0.2", "--gamma-std", "0.05", "--seed", "1",
         "--gamma1", "0.22", "--x", "F=0.3:30:3:log", "--y", "Kbar=0.3:30:3:log", "--transient", "100"]
RATES = ("w1_Omega", "w1_Gamma", "w1_F")


def command(job: str, plane: list, starts: str | None, target: float, store: Path) -> list:
    """The argv of one job."""
    argv = [sys.executable, "-m", "hmfreduced", "atlas", *plane, "--out", str(store), "--quiet"]
    if starts:
        argv += ["--starts", starts]
    if job != "ref":
        argv += ["--error-target", str(target)]
    if job == "depth3":
        argv += ["--depth", "3"]
    if job == "level0-tol":
        argv += ["--rtol", str(LOOSE_RTOL), "--atol", str(LOOSE_RTOL * 1e-2)]
    return argv


def run_job(argv: list, tree: Path, store: Path) -> dict:
    """Run one command from ``tree``; its CPU (with its workers) and wall seconds."""
    if store.exists():
        shutil.rmtree(store)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)}, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"cpu_s": cpu, "wall_s": wall}


def load(store: Path) -> xr.Dataset:
    return xr.open_zarr(store).load()


def points(ds: xr.Dataset) -> int:
    """Point-starts computed (a refined store has points never needed: status 0, not run)."""
    return int(np.sum(np.asarray(ds["status"].values) != STATUS_NOT_RUN))


def deviation(ds: xr.Dataset, ref: xr.Dataset) -> dict:
    """Oscillator 1's rates at the common point-starts in 1a/1b/2 (same regime in both): largest deviations."""
    axes = [d for d in ref["regime"].dims if d != "start"]
    ds = ds.sel({d: ref[d].values for d in axes}, method="nearest")     # a refined grid holds the coarse one
    for d in axes:
        if not np.allclose(ds[d].values, ref[d].values, rtol=1e-9):
            raise SystemExit(f"the two atlases' {d} axes differ")
    r1, r2 = np.asarray(ds["regime"].values, dtype=object), np.asarray(ref["regime"].values, dtype=object)
    same = (r1 == r2) & np.isin(r1, ["1a", "1b", "2"])
    out = {"common": int(same.sum()), "regime_differs": int(np.sum((r1 != r2) & (r2 != "") & (r1 != "")))}
    for k in RATES:
        a, b = ds[k].values[same], ref[k].values[same]
        bars = ds[k + "_err"].values[same] + ref[k + "_err"].values[same]
        out[k] = {"max_rel": float(np.max(np.abs(a - b) / np.abs(b))) if a.size else None,
                  "max_over_bars": float(np.max(np.abs(a - b) / np.maximum(bars, 1e-300))) if a.size else None}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference-tree", type=Path, required=True, help="the other implementation's source tree")
    ap.add_argument("--jobs", default="ref,level0",
                    help="comma-separated of ref, level0, level0-tol, depth3 (default ref,level0)")
    ap.add_argument("--starts", default=None, help="the atlas's --starts (default: its own default)")
    ap.add_argument("--target", type=float, default=1e-3, help="--error-target of this tree's jobs")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--workdir", type=Path, default=ROOT / "bench" / "build" / "fine_atlas")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    jobs = a.jobs.split(",")
    plane = QUICK if a.quick else PLANE
    a.workdir.mkdir(parents=True, exist_ok=True)
    results = {j: [] for j in jobs}
    stores = {}       # each job's store of its last round, loaded once
    for rep in range(a.repeat):
        for j in jobs:
            tree = a.reference_tree.resolve() if j == "ref" else ROOT
            store = a.workdir / f"{j}.zarr"
            r = run_job(command(j, plane, a.starts, a.target, store), tree, store)
            stores[j] = load(store)
            r["points"] = points(stores[j])
            results[j].append(r)
            print(f"round {rep + 1} {j}: {r['cpu_s']:.1f} CPU s, {r['wall_s']:.1f} s, {r['points']} point-starts",
                  flush=True)
    ref = stores.get("ref")
    rows = []
    for j in jobs:
        cpu = float(np.median([r["cpu_s"] for r in results[j]]))
        n = results[j][-1]["points"]
        row = {"job": j, "cpu_s": cpu, "wall_s": float(np.median([r["wall_s"] for r in results[j]])), "points": n,
               "points_per_cpu_hour": 3600 * n / cpu, "runs": results[j]}
        if ref is not None and j != "ref":
            row["vs_ref"] = deviation(stores[j], ref)
        rows.append(row)
    base = next((r for r in rows if r["job"] == "ref"), None)
    print("\n| job | CPU s (median) | wall s | point-starts | points per CPU-hour | vs ref | max rel. dev. w_1 | "
          "max dev. / error bars |\n|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        ratio = r["points_per_cpu_hour"] / base["points_per_cpu_hour"] if base else float("nan")
        dv = r.get("vs_ref")
        rel = max(dv[k]["max_rel"] or 0 for k in RATES) if dv else float("nan")
        bars = max(dv[k]["max_over_bars"] or 0 for k in RATES) if dv else float("nan")
        print(f"| {r['job']} | {r['cpu_s']:.1f} | {r['wall_s']:.1f} | {r['points']} | {r['points_per_cpu_hour']:.0f} | "
              f"{ratio:.2f}x | {rel:.2g} | {bars:.2g} |")
    if a.out:
        a.out.write_text(json.dumps({"jobs": rows, "argv": sys.argv[1:]}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
