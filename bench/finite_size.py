"""Finite-size study: Fig. 3A's rates and the regime reached against N, with the closed forms.

Run from the repository root (about 5 min on 2 shared cores)::

    .venv/bin/python bench/finite_size.py            # -> docs/finite_size.json, docs/finite_size.{png,pdf}
    .venv/bin/python bench/finite_size.py --quick    # N <= 300 only (smoke run), -> bench/build/
    .venv/bin/python bench/finite_size.py --redraw   # only the figure, from docs/finite_size.json (seconds)

Two sweeps of the full model (default method and run options: DOP853 rtol 1e-10, transient
60/min(gamma), window 8 x 32 forcing periods):

A. Fig. 3A's case at N = 10 ... 3000: Kbar = 0.8, F = 100, gamma_n ~ Normal(0.2, 0.05) seed 1
   truncated to mean +- 3 std (at N <= 3000 the truncation changes no draw of N = 100; it keeps
   min(gamma), hence the transient, bounded at every N), gamma_1 = 0.22; from rest. Measured rates of
   oscillator 1 and the Omega-set's frequency nu, against the closed forms of regime 1b
   (``harmonic.solve(p, "1b")``, paper and derived).
B. Regime 1a against N at fixed Kbar = 10 (Fig. 2's caption), same damping law, from rest and from
   the co-rotating start: (reg1a) needs <gamma> < k = Kbar/(N-1), i.e. N < N_c = 1 + Kbar/<gamma>
   (= 51 here; = 5 at Fig. 3A's Kbar = 0.8, so regime 1a never exists in sweep A).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

import hmfreduced as h  # noqa: E402
from hmfreduced import harmonic  # noqa: E402
from hmfreduced._io import atomic_write, json_default  # noqa: E402
from hmfreduced.regimes import classify  # noqa: E402

N_A = (10, 30, 100, 300, 1000, 3000)
N_B = (10, 20, 30, 40, 50, 60, 80, 100, 300)
GAMMA_MEAN, GAMMA_STD, GAMMA1, SEED, TRUNCATE = 0.2, 0.05, 0.22, 1, 3.0


def params(N, Kbar, F=100.0):
    g = h.draw_gamma(N, GAMMA_MEAN, GAMMA_STD, seed=SEED, gamma1=GAMMA1, truncate=TRUNCATE)
    return h.Params.from_Kbar(N, Kbar, F, g)


def run_point(N, Kbar, initial):
    p = params(N, Kbar)
    c0 = time.perf_counter()
    r = h.simulate(p, initial=initial)
    cl = classify(r)
    row = {"N": N, "Kbar": Kbar, "k": p.k, "gamma_mean": p.gamma_mean, "initial": initial,
           "regime": cl.regime, "reason": cl.reason, "wall_s": time.perf_counter() - c0,
           "transient": r.settings["transient"], "window": r.settings["window"],
           "nu": float(np.mean(r.frequency[1:])), "frequency_1": float(r.frequency[0]), "R_mean": cl.R_mean}
    for x in ("Omega", "Gamma", "F"):
        row[f"w1_{x}"] = float(getattr(r, f"w_{x}")[0])
        row[f"w1_{x}_err"] = float(getattr(r, f"w_{x}_err")[0])
        row[f"sum_wn_{x}"] = float(np.sum(getattr(r, f"w_{x}")[1:]))
    for reg in ("1a", "1b"):
        for src in ("paper", "derived"):
            sol = harmonic.solve(p, reg, source=src)
            for x in ("Omega", "Gamma", "F"):
                row[f"cf_{reg}_{src}_w1_{x}"] = float(getattr(sol, f"w_{x}")[0])
            if reg == "1b":
                row[f"cf_1b_{src}_nu"] = float(sol.quantities.get("nu", math.nan))
    row["reg1a_holds"] = bool(p.gamma_mean < p.k)
    print(f"Kbar={Kbar:g} N={N:5d} {initial:10s}: regime {cl.regime:5s} w1_Omega={row['w1_Omega']:.4e} "
          f"(1b paper {row['cf_1b_paper_w1_Omega']:.4e}) nu={row['nu']:.5g} ({row['wall_s']:.1f} s)",
          file=sys.stderr, flush=True)
    return row


def figure(data, path):
    """The finite-size figure written as path.png (300 dpi) and path.pdf."""
    from hmfreduced.plotting import style

    return style.save_both(draw_figure(data), path.with_suffix(""))


def draw_figure(data):
    """The finite-size figure in the package's one style (hmfreduced.plotting.style), page width."""
    from hmfreduced.plotting import style

    with style.context():
        return _panels(data, style)


def _panels(data, style):
    A, B = data["A"], data["B"]
    N = np.array([r["N"] for r in A], float)
    c = style.OKABE_ITO
    fig = style.figure("page", 3.0)
    ax = fig.subplots(1, 3)
    a = ax[0]
    a.loglog(N, [-r["w1_Omega"] for r in A], "o", color=c["blue"], label=r"$-w_1^\Omega$ full model")
    a.loglog(N, [-r["cf_1b_paper_w1_Omega"] for r in A], "-", color=c["blue"], label="Eq. (37), paper")
    a.loglog(N, [-r["cf_1b_derived_w1_Omega"] for r in A], "--", color=c["blue"], label="derived")
    a.loglog(N, [r["w1_F"] for r in A], "s", color=c["vermillion"], label=r"$w_1^F$ full model")
    a.loglog(N, [r["cf_1b_paper_w1_F"] for r in A], "-", color=c["vermillion"], label="Eq. (37), paper")
    a.set_ylabel("rate")
    a.set_title(r"(a) Fig. 3A's case: $\bar K = 0.8$, $F = 100$")
    a = ax[1]
    a.loglog(N, [r["nu"] for r in A], "o", color=c["bluish green"], label=r"$\nu = \langle\theta_n′\rangle$ full model")
    a.loglog(N, [r["cf_1b_paper_nu"] for r in A], "-", color=c["bluish green"], label="Eq. (26), paper")
    a.loglog(N, [r["k"] for r in A], ":", color="k", label=r"$k = \bar K/(N-1)$")
    a.set_title(r"(b) precession frequency of the $\Omega$-set")
    a = ax[2]
    codes = {"1a": 3, "1b": 2, "2": 1, "other": 0}
    for init, mk, off, col in (("rest", "o", -0.08, c["blue"]), ("corotating", "^", 0.08, c["orange"])):
        rows = [r for r in B if r["initial"] == init]
        a.semilogx([r["N"] for r in rows], [codes[r["regime"]] + off for r in rows], mk, color=col,
                   label=f"from {init}")
    Nc = 1 + B[0]["Kbar"] / GAMMA_MEAN
    a.axvline(Nc, color="k", ls=":", label=r"$N_c = 1 + \bar K/\langle\gamma\rangle$")
    a.set_yticks(list(codes.values()), list(codes.keys()))
    a.set_ylim(-0.5, 3.5)
    a.set_title(rf"(c) regime at $\bar K = {B[0]['Kbar']:g}$, $F = 100$")
    for a in ax:
        a.set_xlabel(r"$N$")
        a.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=1 if a is not ax[0] else 2, fontsize=6.5)
    fig.suptitle(r"finite size: full model (DOP853, default options), $\gamma_n$ ~ Normal(0.2, 0.05) "
                 r"truncated at 3 std, $\gamma_1 = 0.22$")
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="N <= 300 only; writes into bench/build/")
    ap.add_argument("--redraw", action="store_true", help="only redraw the figure from docs/finite_size.json")
    a = ap.parse_args(argv)
    out_dir = HERE / "build" if a.quick else ROOT / "docs"
    if a.redraw:
        print("\n".join(map(str, figure(json.loads((out_dir / "finite_size.json").read_text()),
                                        out_dir / "finite_size.png"))))
        return 0
    NA = [n for n in N_A if n <= 300] if a.quick else N_A
    NB = [n for n in N_B if n <= 60] if a.quick else N_B
    t0 = time.perf_counter()
    data = {"A": [run_point(N, 0.8, "rest") for N in NA],
            "B": [run_point(N, 10.0, init) for N in NB for init in ("rest", "corotating")]}
    data["meta"] = {"command": "bench/finite_size.py" + (" --quick" if a.quick else ""),
                    "wall_s": time.perf_counter() - t0, "truncate": TRUNCATE, "seed": SEED,
                    "hmfreduced_version": h.__version__}
    atomic_write(out_dir / "finite_size.json",
                 lambda fh: fh.write(json.dumps(data, indent=1, default=json_default).encode()))
    figure(data, out_dir / "finite_size.png")
    print(f"wrote {out_dir / 'finite_size.json'} and {out_dir / 'finite_size.png'} (and .pdf) "
          f"({data['meta']['wall_s']:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
