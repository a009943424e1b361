"""The data of the bifurcation diagrams (docs/branches/*.nc, edges.json), through the public API.

    .venv/bin/python docs/branches/compute.py            # ~5 min of CPU at N = 100 (the sweep most of it)

At N = 100 with Fig. 3A's damping (``cases.CASES['fig3A']``: <gamma> = 0.196, sigma_gamma = 0.043, gamma_1 = 0.22):

* the weak-coupling loop, Kbar = 0.1, F in [0.15, 1.2]: branches of regimes 1b (locked) and 2 (running) of the
  first-order reduced model, Eqs. (13)-(15), H = 5 (``branches_F_Kbar0.1_N100.nc``); its full-model sweep is the
  atlas's, ``docs/atlas/sweep_F_Kbar0.1_N100.nc`` (computed by the command of docs/findings.md section 9);
* strong coupling, Kbar = 37.3, F in [10, 300]: branches of 1a, 1b and 2, H = 16 (the orbits there are far from
  sinusoidal: at H = 5 harmonic 5 still carries 1-20 % of the first) (``branches_F_Kbar37.3_N100.nc``), and the full
  model's sweep up and down over 13 log-spaced F (``sweep_F_Kbar37.3_N100.nc``, :func:`hmfreduced.studies.sweep.sweep`,
  default run options);
* ``edges.json``: every branch's folds and stability changes (both reduced models at Kbar = 0.1, the first-order one at
  Kbar = 37.3), the locking conditions, and the sweeps' switching points: the table of docs/findings.md, Sect. 12.

``--skip-sweep`` keeps the committed sweep (the branches take ~1 min).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import xarray as xr

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from hmfreduced.cases import CASES  # noqa: E402
from hmfreduced.studies.branches import branches, loop_edges  # noqa: E402
from hmfreduced.studies.record import save_dataset  # noqa: E402
from hmfreduced.studies.sweep import hysteresis, sweep  # noqa: E402

WEAK = {"Kbar": 0.1, "lo": 0.15, "hi": 1.2, "regimes": ("1b", "2"), "harmonics": 5, "starts": None}
STRONG = {"Kbar": 37.3, "lo": 10.0, "hi": 300.0, "regimes": ("1a", "1b", "2"), "harmonics": 16,
          "starts": (12.0, 25.0, 60.0, 150.0)}
STRONG_SWEEP_F = np.geomspace(10.0, 300.0, 13)
ATLAS_SWEEP = HERE.parent / "atlas" / "sweep_F_Kbar0.1_N100.nc"


def base(Kbar: float):
    return replace(CASES["fig3A"], Kbar=Kbar).params()


def run_branches(spec: dict, form: str = "two-body"):
    return branches(base(spec["Kbar"]), "F", spec["lo"], spec["hi"], regimes=spec["regimes"],
                    harmonics=spec["harmonics"], form=form, starts=spec["starts"])


def special_points(ds) -> list:
    return [{"kind": str(k), "regime": str(ds.regime.values[b]), "F": float(v), "precision": float(pr)}
            for k, b, v, pr in zip(ds.special_kind.values, ds.special_branch.values, ds.special_F.values,
                                   ds.special_precision.values)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-sweep", action="store_true", help="keep the committed strong-coupling sweep")
    args = ap.parse_args(argv)
    edges = {}
    for name, spec in (("Kbar0.1", WEAK), ("Kbar37.3", STRONG)):
        ds = run_branches(spec)
        save_dataset(ds, HERE / f"branches_F_{name}_N100.nc")
        p = base(spec["Kbar"])
        edges[name] = {"Kbar": spec["Kbar"], "harmonics": spec["harmonics"], "summary": ds.attrs["summary"],
                       "two-body": special_points(ds), "loop_edges": loop_edges(ds),
                       "locking": {"gamma1": p.gamma1, "Gamma": p.Gamma}}
        print(f"{name}: {ds.attrs['summary']}", flush=True)
    second = run_branches(WEAK, "second-order")
    edges["Kbar0.1"]["second-order"] = special_points(second)
    print(f"Kbar0.1 second-order: {second.attrs['summary']}", flush=True)
    sweep_file = HERE / "sweep_F_Kbar37.3_N100.nc"
    if not args.skip_sweep:
        sw = sweep(base(STRONG["Kbar"]), "F", STRONG_SWEEP_F, directions=("up", "down"))
        save_dataset(sw, sweep_file)
    for name, f in (("Kbar0.1", ATLAS_SWEEP), ("Kbar37.3", sweep_file)):
        if f.exists():
            with xr.open_dataset(f) as sw:
                edges[name]["sweep"] = {"file": str(f.relative_to(HERE.parents[1])), **hysteresis(sw.load())}
    (HERE / "edges.json").write_text(json.dumps(edges, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
