"""Damping-design study (issue 25): designs for every objective, each checked by the full model.

Run from the repository root (~30 min on 2 shared, loaded cores)::

    .venv/bin/python bench/design_study.py            # -> docs/design/study.json (the figures: hmfreduced figures)
    .venv/bin/python bench/design_study.py --quick    # two designs at N = 30 (smoke run), -> bench/build/

Every design is made on the closed forms (``hmfreduced.studies.design.design``, second-order source unless said, 8
starts, the exchange search, 1000 random draws) and then run through the full model (``verify``: default run
options, DOP853 at rtol 1e-10, transient 60/min(gamma), window 8 x 32 periods, from rest), together with its two
baselines under the same constraints (the best uniform damping, the best of the 1000 draws). Problems (N = 100, the
paper's panels; S = {2, 3, 4} unless said; <gamma> fixed at 0.2, bounds [0.02, 1], gamma_1 fixed; a fixed
sigma_gamma and a free gamma_1 once each):

* Fig. 3A (regime 1b, Kbar = 0.8, F = 100, gamma_1 = 0.22): every objective and sense; the dissipation also with
  the paper's closed forms (source "paper") and with S = {2..11};
* Kbar = 0.5, otherwise Fig. 3A (1b): the impedance match |Kbar - 1| = 0.5 away from <gamma> (paper gain 1.45);
* Fig. 4A (regime 2, F = 0.5, gamma_1 = 10): every objective;
* Fig. 2 at Kbar = 50 (regime 1a, the substitute of docs/findings.md Sect. 1, co-rotating start): the linear
  program's designs.

Then, at N = 10 (Kbar = 0.3, <gamma> = 0.3, F = 100), a derivative-free optimum of the full model itself
(``full_model_optimum``, COBYQA, 120 runs, from the uniform damping) against the closed-form design; and the doubts
of docs/findings.md Sect. 14.5: Fig. 4A's "receive-F min" design re-run at rtol 1e-12 with a 4x window and
through both reduced models, and the error of S's w_n^F against S's damping (the rest uniform at the mean) in
regime 2, full model against the second-order closed forms and the second-order reduced model, and that error at
F = 0.5, 0.25, 0.1 (``--only doubts_F``).
Every design's prediction is also refined by harmonic balance of the same second-order reduction (``Design.refined``,
``Verification.error_refined``; the doubts' rows carry it as ``refined``). Each record is ``Verification.to_dict()``
(what ``hmfreduced.plotting.design.draw_design`` draws), with the structure of the designed profile (distinct damping
levels of the rest of the Omega-set and their counts).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

import hmfreduced as h  # noqa: E402
from hmfreduced import harmonic  # noqa: E402
from hmfreduced._io import atomic_write_text, json_default  # noqa: E402
from hmfreduced.cases import case_params  # noqa: E402
from hmfreduced.studies import design as dz  # noqa: E402
from hmfreduced.studies.design.objectives import objective_value  # noqa: E402
from hmfreduced.studies.design.optimise import LEVEL_TOL  # noqa: E402
from hmfreduced.studies.design.problem import build  # noqa: E402
from hmfreduced.studies.design.refined import refine  # noqa: E402
from hmfreduced.studies.design.scan import two_level_scan  # noqa: E402

S3 = (2, 3, 4)
# the study's starts (more than the default 4, which reach the same optima in these problems)
STUDY_STARTS = 8
# designs whose optimum is checked by the two-level scan (objectives of S on the second-order forms, mean fixed)
SCANNED = ("fig3A-dissipate-max", "fig3A-dissipate-min", "fig3A-receive-F-max", "Kbar0.5-dissipate-max",
           "fig4A-dissipate-max")
MEAN, BOUNDS = 0.2, (0.02, 1.0)
# S's damping in the scan of the closed forms' error (the rest uniform at the mean; 0.02 is the receive-F min design
# itself, whose rest is uniform)
SET_DAMPINGS = (0.05, 0.1, 0.2)
# forces of the regime-2 scan of the closed forms' error (Fig. 4A's 0.5 and two below it)
FORCES = (0.5, 0.25, 0.1)
# the refined run of a doubtful verification: tolerances and window
REFINED = {"rtol": 1e-12, "atol": 1e-14, "window": 4 * 8 * 32 * 2 * np.pi}


def fig2_substitute(N=100):
    return h.Params.from_Kbar(N, 50.0, 100.0, h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22))


def problems(quick: bool):
    """(name, params, regime, objective, S, sense, design options, run options) of every design of the study."""
    if quick:
        p = h.Params.from_Kbar(30, 0.5, 100.0, h.draw_gamma(30, 0.2, 0.05, seed=1, gamma1=0.22))
        return [("quick-1b", p, "1b", "dissipate", S3, "max", {}, {}),
                ("quick-pattern", p, "1b", "pattern", S3, "max", {}, {})]
    A, F4 = case_params("fig3A"), case_params("fig4A")
    K5 = A.replace(Kbar=0.5)
    out = []
    for tag, p, regime, table in (("fig3A", A, "1b", (("dissipate", ("max", "min")), ("share", ("max",)),
                                                      ("receive-F", ("max", "min")), ("receive-Omega", ("max", "min")),
                                                      ("absorb", ("max", "min")), ("pattern", ("max",)))),
                                  ("fig4A", F4, "2", (("dissipate", ("max", "min")), ("share", ("max",)),
                                                      ("receive-F", ("max", "min")), ("receive-Omega", ("max",)),
                                                      ("absorb", ("max",)), ("pattern", ("max",))))):
        for obj, senses in table:
            out += [(f"{tag}-{obj}-{s}", p, regime, obj, () if obj == "absorb" else S3, s, {}, {}) for s in senses]
    out.append(("fig3A-dissipate-max-paper", A, "1b", "dissipate", S3, "max", {"source": "paper"}, {}))
    out.append(("fig3A-dissipate-max-S10", A, "1b", "dissipate", tuple(range(2, 12)), "max", {}, {}))
    out.append(("fig3A-dissipate-max-sigma0.05", A, "1b", "dissipate", S3, "max", {"sigma": 0.05}, {}))
    out.append(("Kbar0.5-dissipate-max", K5, "1b", "dissipate", S3, "max", {}, {}))
    out.append(("Kbar0.5-dissipate-max-paper", K5, "1b", "dissipate", S3, "max", {"source": "paper"}, {}))
    out.append(("fig4A-share-max-gamma1-free", F4, "2", "share", S3, "max",
                {"gamma1": "free", "gamma1_bounds": (1.0, 20.0)}, {}))
    P2 = fig2_substitute()
    for obj in ("dissipate", "share", "receive-F", "receive-Omega", "pattern"):
        out.append((f"fig2K50-{obj}-max", P2, "1a", obj, S3, "max", {}, {"initial": "corotating"}))
    return out


def structure(gamma: np.ndarray, S) -> dict:
    """Distinct levels of the rest of the Omega-set and their counts, and the set's values."""
    rest = np.sort(np.delete(gamma[1:], np.asarray(S, dtype=int) - 2) if S else gamma[1:])
    levels, counts = [], []
    for x in rest:
        if levels and x - levels[-1] <= LEVEL_TOL * (BOUNDS[1] - BOUNDS[0]):
            counts[-1] += 1
        else:
            levels.append(float(x))
            counts.append(1)
    return {"S_gamma": [float(gamma[n - 1]) for n in S], "rest_levels": levels, "rest_counts": counts}


def scanned(d) -> dict:
    c = d.constraints
    p = build(d.params, d.regime, d.objective, d.S, sense=d.sense, bounds=c["bounds"], mean=c["mean"],
              source=d.source)
    out = two_level_scan(p)
    sgn = 1.0 if d.sense == "max" else -1.0
    out["design_minus_scan"] = sgn * (d.predicted - out["value"]) if out["value"] is not None else None
    return out


def one_design(name, p, regime, obj, S, sense, kw, run_kw) -> dict:
    """A design of the study, its verification with the baselines, its structure (and two-level scan)."""
    t0 = time.perf_counter()
    try:
        d = dz.design(p, regime, obj, S, sense=sense, mean=MEAN, bounds=BOUNDS, starts=STUDY_STARTS, **kw)
    except (ValueError, dz.DesignError) as exc:
        print(f"{name}: {exc}", flush=True)
        return {"failed": str(exc)}
    t1 = time.perf_counter()
    v = dz.verify(d, **run_kw)
    rec = v.to_dict()
    rec["structure"] = structure(d.gamma, d.S)
    if name in SCANNED:
        rec["two_level_scan"] = scanned(d)
    rec["wall_s"] = {"design": t1 - t0, "verify": time.perf_counter() - t1}
    b = v.baselines
    print(f"{name}: predicted {d.predicted:.6g}, full {v.full:.6g} ({v.error:+.3%}; rates' scale "
          f"{v.error_rms:+.2%}; harmonic balance {v.error_refined:+.2e}), regime {v.regime}; "
          f"uniform {b.get('uniform', {}).get('full', float('nan')):.6g}, "
          f"random {b.get('random', {}).get('full', float('nan')):.6g}; beats {v.beats('uniform')}/"
          f"{v.beats('random')}; rest levels {rec['structure']['rest_counts']} "
          f"({t1 - t0:.1f} s + {time.perf_counter() - t1:.1f} s)", flush=True)
    return rec


def designs(quick: bool, only, records: dict, save) -> dict:
    """Every problem's record (those in ``records`` already kept: a stopped study resumes), saved after each."""
    for name, *problem in problems(quick):
        if (only and name not in only) or name in records:
            continue
        records[name] = one_design(name, *problem)
        save()
    return records


def full_model_optima() -> dict:
    p = h.Params.from_Kbar(10, 0.3, 100.0, h.draw_gamma(10, 0.3, 0.075, seed=1, gamma1=0.22))
    out = {}
    for obj in ("dissipate", "receive-F"):
        d = dz.design(p, "1b", obj, (2,), mean=0.3, bounds=BOUNDS, starts=STUDY_STARTS)
        t0 = time.perf_counter()
        o = dz.full_model_optimum(d, maxfev=120)
        out[obj] = {"design": d.to_dict(), "predicted": d.predicted, "optimum": o.to_dict(),
                    "wall_s": time.perf_counter() - t0}
        print(f"N = 10 {obj}: closed-form design {d.predicted:.6g} (full {o.design_full:.6g}); full-model optimum "
              f"{o.full:.6g} after {o.nfev} runs (gap {o.gap:+.3%}), regime {o.regime}", flush=True)
    return out


def _set_rates(params, regime, run, S=S3) -> dict:
    """S's receive-F in a run (full or reduced), on the second-order closed forms and on the same reduction by
    harmonic balance (``refined``), and the rest's w_n^F error."""
    sol = harmonic.solve(params, regime, source="second-order")
    hb = refine(params, regime, "receive-F", S)
    f, fe = objective_value("receive-F", S, run.w_Omega, run.w_Gamma, run.w_F,
                            errors=(run.w_Omega_err, run.w_Gamma_err, run.w_F_err))
    c, _ = objective_value("receive-F", S, sol.w_Omega, sol.w_Gamma, sol.w_F)
    rest = np.setdiff1d(np.arange(1, params.N), np.asarray(S) - 1)
    rms = float(np.sqrt(np.mean(run.w_F[1:] ** 2)))
    return {"value": f, "error_bar": fe, "closed": c, "closed_minus_value": (c - f) / abs(f),
            "refined": hb["predicted"], "refined_H": hb["H"], "refined_minus_value": (hb["predicted"] - f) / abs(f),
            "rest_w_F_rms_error": float(np.sqrt(np.mean((sol.w_F[rest] - run.w_F[rest]) ** 2))) / rms}


def doubts() -> dict:
    """Fig. 4A's receive-F min: its verification refined and decomposed; S's w_n^F error against S's damping."""
    F4 = case_params("fig4A")
    d = dz.design(F4, "2", "receive-F", S3, sense="min", mean=MEAN, bounds=BOUNDS, starts=STUDY_STARTS)
    runs = {"full": lambda: h.simulate(d.params),
            "reduced second-order": lambda: h.simulate_reduced(d.params, "second-order"),
            "reduced two-body": lambda: h.simulate_reduced(d.params, "two-body"),
            "full refined": lambda: h.simulate(d.params, **REFINED)}
    out = {"fig4A-receive-F-min": {"gamma": d.gamma}}
    for k, run in runs.items():
        out["fig4A-receive-F-min"][k] = _set_rates(d.params, "2", run())
        print(f"4A receive-F min, {k}: {out['fig4A-receive-F-min'][k]}", flush=True)
    for name, regime in (("fig4A", "2"),):  # regime 2, where the doubt is
        P = case_params(name)
        rows = []
        for gs in SET_DAMPINGS:
            q = _set_damping(P, gs)
            rows.append({"gamma_S": gs, "full": _set_rates(q, regime, h.simulate(q)),
                         "reduced second-order": _set_rates(q, regime, h.simulate_reduced(q, "second-order"))})
            print(f"{name} gamma_S = {gs}: {rows[-1]}", flush=True)
        out[f"{name}-set-damping-scan"] = rows
    return out


def _set_damping(P, gs):
    """P with S at gs and the rest of the Omega-set uniform at the mean's remainder."""
    g = np.full(P.N, (MEAN * (P.N - 1) - len(S3) * gs) / (P.N - 1 - len(S3)))
    g[0], g[np.asarray(S3) - 1] = P.gamma1, gs
    return P.replace(gamma=g)


def doubts_force() -> dict:
    """The closed forms' error of S's w_n^F in regime 2 against the force (Fig. 4A, F/Kbar = 0.625, violates the
    condition F << Kbar of Eq. (29)), at S's damping 0.02 (the receive-F min design) and 0.2: full model only."""
    P = case_params("fig4A")
    rows = []
    for F in FORCES:
        for gs in (BOUNDS[0], MEAN):  # the receive-F min design (S at the lower bound), the uniform damping
            q = _set_damping(P.replace(F=F), gs)
            rows.append({"F": F, "gamma_S": gs, "full": _set_rates(q, "2", h.simulate(q))})
            print(f"fig4A F = {F}, gamma_S = {gs}: {rows[-1]}", flush=True)
    return {"fig4A-force-scan": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--outdir", type=Path, default=None)
    ap.add_argument("--only", nargs="+", default=None,
                    help="record names, 'optimum' (the N = 10 full-model optima) or 'doubts': only these")
    a = ap.parse_args(argv)
    outdir = a.outdir or (HERE / "build" if a.quick else ROOT / "docs" / "design")
    outdir.mkdir(parents=True, exist_ok=True)
    path = outdir / "study.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data.setdefault("records", {})
    data["command"] = "python bench/design_study.py" + (" --quick" if a.quick else "")

    def save():
        atomic_write_text(path, json.dumps(data, default=json_default, allow_nan=False) + "\n")

    designs(a.quick, a.only, data["records"], save)
    for key, run in (("full_model_optimum", full_model_optima), ("doubts", doubts), ("doubts_F", doubts_force)):
        if not a.quick and key not in data and (a.only is None or key.split("_")[-1] in a.only
                                                or key in a.only):
            data[key] = run()
            save()
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
