"""Error of the numerical harmonic balance against the full model, as a function of the harmonics H.

At points of the (F, Kbar) plane that are not the paper's panels (hmfreduced.validate.CASES), and in the
regime-2 region F/Kbar ~ 0.1-0.16, gamma_1 ~ 1-5 where the closed forms are 0.6-1.5 % off (issue 21):

* full: ``hmfreduced.simulate`` (default method and tolerances), N = 100, damping drawn as in Fig. 3A;
* HB: ``hmfreduced.harmonic.balance.solve`` for H = 1..6 on the first-order (two-body) and the second-order reduction,
  rates from the period averages of Eq. (7) (rate) on the reconstructed phases;
* closed forms: ``harmonic.solve`` (sources paper, second-order) for reference.

Errors: oscillator 1, |w_1^X(HB) - w_1^X(full)| / |w_1^X(full)| for X = Omega, Gamma, F (the goal: <= 0.3 %);
the Omega-set, RMS_n |w_n^X(HB) - w_n^X(full)| / RMS_n |w_n^X(full)| (the goal: <= 1 %). The goal applies where
the full model reaches the regime and its small-amplitude conditions (a_1, A, |Theta_0|, eta_amp) are <= 0.3.

Writes bench/results-hb-accuracy.json and bench/results-hb-accuracy.md and prints the table.
``--quick``: N = 8, two points, H <= 2 (a check that the script runs, not a measurement).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import hmfreduced as h  # noqa: E402
from hmfreduced import harmonic  # noqa: E402
from hmfreduced.harmonic import balance as hb  # noqa: E402

# (name, regime, Kbar, F, gamma_1): none is a paper panel (fig3A-C: F = 100; fig4A-C: F = 0.5, gamma_1 = 10)
POINTS = [
    ("1b-K0.5-F50", "1b", 0.5, 50.0, 0.22),
    ("1b-K1.5-F30", "1b", 1.5, 30.0, 0.22),
    ("1b-K0.3-F10", "1b", 0.3, 10.0, 0.5),
    ("2-K3-F0.3-g2", "2", 3.0, 0.3, 2.0),
    ("2-K2-F0.3-g3", "2", 2.0, 0.3, 3.0),
    ("2-K5-F0.6-g5", "2", 5.0, 0.6, 5.0),
    ("2-K1-F0.16-g1", "2", 1.0, 0.16, 1.0),
    ("2-K2.5-F0.4-g1.5", "2", 2.5, 0.4, 1.5),
]
SMALL_MAX = 0.3     # the bound on the small-amplitude conditions
GOAL_1, GOAL_N = 3e-3, 1e-2
KINDS = ("Omega", "Gamma", "F")


def errors(w, full):
    e1 = {k: float(abs(w[i][0] - full[i][0]) / abs(full[i][0])) for i, k in enumerate(KINDS)}
    en = {}
    for i, k in enumerate(KINDS):
        ref = np.sqrt(np.mean(full[i][1:] ** 2))
        en[k] = float(np.sqrt(np.mean((w[i][1:] - full[i][1:]) ** 2)) / ref)
    return e1, en


def small(sol):
    q = sol.quantities()
    keys = {"1b": ("A", "eta_amp"), "2": ("a1", "A", "Theta0")}.get(sol.regime, ())
    return {k: abs(float(q[k])) for k in keys}


def run(points, N, Hs):
    rows = []
    for name, regime, Kbar, F, g1 in points:
        g = h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=g1)
        p = h.Params.from_Kbar(N, Kbar, F, g)
        t0 = time.perf_counter()
        r = h.simulate(p)
        t_full = time.perf_counter() - t0
        reached = h.classify(r).regime
        full = (np.asarray(r.w_Omega), np.asarray(r.w_Gamma), np.asarray(r.w_F))
        err_full = float(max(abs(np.asarray(r.w_Omega_err)[0] / full[0][0]), abs(np.asarray(r.w_F_err)[0] / full[2][0])))
        row = {"point": name, "regime": regime, "reached": reached, "N": N, "Kbar": Kbar, "F": F, "gamma1": g1,
               "full_seconds": t_full, "full_rel_err_bar_w1": err_full, "hb": {}, "closed": {}}
        for src in ("paper", "second-order"):
            cf = harmonic.solve(p, regime, source=src)
            e1, en = errors((cf.w_Omega, cf.w_Gamma, cf.w_F), full)
            row["closed"][src] = {"osc1": e1, "omega_set": en}
        for form in hb.FORMS:
            for H in Hs:
                t0 = time.perf_counter()
                sol = hb.solve(p, regime, H, form=form)
                t_hb = time.perf_counter() - t0
                if sol.reason is not None:
                    row["hb"][f"{form}/H{H}"] = {"reason": sol.reason}
                    continue
                e1, en = errors(sol.rates(), full)
                row["hb"][f"{form}/H{H}"] = {"osc1": e1, "omega_set": en, "seconds": t_hb, "small": small(sol)}
        best = row["hb"].get(f"second-order/H{Hs[-1]}", {})
        cond = best.get("small", {})
        row["conditions_hold"] = bool(reached == regime and cond and max(cond.values()) <= SMALL_MAX)
        row["goal_met"] = bool(best and "osc1" in best and max(best["osc1"].values()) <= GOAL_1
                               and max(best["omega_set"].values()) <= GOAL_N)
        rows.append(row)
        print(f"{name}: full {t_full:.1f} s, reached {reached}", flush=True)
    return rows


def table(rows, Hs) -> str:
    out = ["| point | reached | small-amp. max | source | " + " | ".join(f"H={H}" for H in Hs) + " |",
           "|---|---|---|---|" + "---|" * len(Hs)]
    for r in rows:
        sm = r["hb"].get(f"second-order/H{Hs[-1]}", {}).get("small", {})
        smx = f"{max(sm.values()):.3g}" if sm else "-"
        for form in hb.FORMS:
            cells = []
            for H in Hs:
                e = r["hb"][f"{form}/H{H}"]
                if "osc1" not in e:
                    cells.append("n/a")
                    continue
                cells.append(f"{100 * max(e['osc1'].values()):.3g} / {100 * max(e['omega_set'].values()):.3g}")
            out.append(f"| {r['point']} | {r['reached']} | {smx} | HB {form} | " + " | ".join(cells) + " |")
        for src, e in r["closed"].items():
            c = f"{100 * max(e['osc1'].values()):.3g} / {100 * max(e['omega_set'].values()):.3g}"
            out.append(f"| {r['point']} | | | closed form {src} | {c} |" + " |" * (len(Hs) - 1))
    out.append("")
    out.append("Cells: max over w^Omega, w^Gamma, w^F of oscillator 1's relative error (%) / of the Omega-set's "
               "RMS error relative to the RMS of its rates (%). Goal: 0.3 / 1.")
    out.append("")
    out.append("| point | goal met (second-order, largest H) | full-model error bar of w_1 (rel.) | "
               "w_1^Omega error (%), second-order largest H |")
    out.append("|---|---|---|---|")
    for r in rows:
        e = r["hb"].get(f"second-order/H{Hs[-1]}", {})
        w1o = f"{100 * e['osc1']['Omega']:.3g}" if "osc1" in e else "n/a"
        out.append(f"| {r['point']} | {'yes' if r['goal_met'] else 'NO'}{'' if r['conditions_hold'] else ' (conditions fail)'}"
                   f" | {r['full_rel_err_bar_w1']:.1e} | {w1o} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 8, two points, H <= 2: a run check")
    args = ap.parse_args(argv)
    if args.quick:
        rows, Hs = run(POINTS[:1] + POINTS[3:4], 8, [1, 2]), [1, 2]
        print(table(rows, Hs))
        return 0
    Hs = [1, 2, 3, 4, 5, 6]
    rows = run(POINTS, 100, Hs)
    text = table(rows, Hs)
    print(text)
    (HERE / "results-hb-accuracy.json").write_text(json.dumps(rows, indent=1))
    (HERE / "results-hb-accuracy.md").write_text("# Harmonic balance against the full model (bench/hb_accuracy.py)\n\n"
                                                 + text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
