"""Driver: run every derivation, write hmfreduced/_generated/*.py and derivations/REPORT.md.

    python3 -m derivations.generate            # (re)write the checked-in files
    python3 -m derivations.generate --check    # regenerate into a temporary folder, diff, exit 1 if different
    python3 -m derivations.generate --outdir D # write the tree under D instead of the repository

Run from the repository root (the folder holding ``derivations/`` and ``hmfreduced/``). The output is
deterministic: no timestamps, and every collection is written in a fixed order.
"""

from __future__ import annotations

import argparse
import difflib
import functools
import sys
import tempfile
from pathlib import Path

import sympy as sp

from . import design, paper, reduction, regime1, regime1a, regime1b, regime2, ringdown, second_order
from . import harmonic_balance as hb
from .codegen import Quantity, module_source
from .core import STATUS_IDENTICAL, Comparison
from .identities import all_identities
from .rates import RATE_NAMES
from .report import report_source
from .symbols import BASE, A, Gamma, K, a1, cosPhi, nu, r, rbar

ROOT = Path(__file__).resolve().parent.parent
GENERATED = Path("hmfreduced") / "_generated"
REPORT = Path("derivations") / "REPORT.md"


@functools.cache
def derive_all() -> dict:
    """All derivations, in dependency order (cached: the tests reuse one run)."""
    red = reduction.derive()
    reg1 = regime1.derive(red)
    d1a = regime1a.derive(red, reg1)
    d1b = regime1b.derive(red, reg1)
    d2 = regime2.derive(red)
    d2o = second_order.derive(red, reg1, d1b, d2)
    out = {"reduction": red, "regime1": reg1, "regime1a": d1a, "regime1b": d1b, "regime2": d2,
           "second_order": d2o}
    out["ringdown"] = ringdown.derive()  # (d) ring-down at F = 0; its module prints scipy's elliptic integrals
    out["design"] = design.derive()  # (e) damping design: the closed-form optima (its gradients: _generated_files)
    return out


@functools.cache
def identities() -> tuple:
    """The exact identities checked on every regime's rates (cached)."""
    return tuple(all_identities(derive_all()))


# ------------------------------------------------------------------------------ status summaries
def _status(comparisons: list[Comparison], quantity: str, variant: str, label: str | None = None) -> str:
    for c in comparisons:
        if c.quantity == quantity and c.variant == variant and (label is None or c.label == label):
            if c.status == STATUS_IDENTICAL:
                return f"{c.status} ({c.label})"
            if c.size:
                size = c.size
            elif c.display is not None:
                size = f"derived - paper = {sp.sstr(sp.factor(c.display))}"
            elif c.leading is not None and c.leading_order is not None:
                size = f"leading difference {sp.sstr(c.leading)} * eps^{c.leading_order}, eps = {c.param_meaning}"
            else:
                size = "see derivations/REPORT.md"
            return f"{c.status} ({c.label}); {size}"
    raise KeyError((quantity, variant, label))


RATE_DOC = {
    "w1_Omega": "w_1^Omega = Kbar <R sin(Theta - theta_1) theta_1'>, power from the Omega-set to oscillator 1",
    "w1_Gamma": "w_1^Gamma = -gamma_1 <theta_1'^2>, power dissipated by friction in oscillator 1",
    "w1_F": "w_1^F = F <sin(tau - theta_1) theta_1'>, power of the external force on oscillator 1",
    "wn_Omega": "w_n^Omega = Kbar <R sin(Theta - theta_n) theta_n'>, power from the Omega-set to oscillator n >= 2",
    "wn_Gamma": "w_n^Gamma = -gamma_n <theta_n'^2>, power dissipated by friction in oscillator n >= 2",
    "wn_F": "w_n^F = k <sin(theta_1 - theta_n) theta_n'>, power from oscillator 1 to oscillator n >= 2",
}


def _rate_quantities(label1, label_n, paper_rates, derived_rates, comps, chain_p, chain_d, derived_variant,
                     regime):
    out = []
    for name in RATE_NAMES:
        lab = label1 if name.startswith("w1") else label_n
        out.append(Quantity(f"paper_{name}", paper_rates[name], f"{RATE_DOC[name]}; regime {regime}, Eq. ({lab}) "
                            "as printed.", chain=chain_p))
        out.append(Quantity(f"derived_{name}", derived_rates[name], f"{RATE_DOC[name]}; regime {regime}, derived "
                            f"(cf. Eq. {lab}).", status=_status(comps, name, derived_variant, lab), chain=chain_d))
    return out


def quantities_1a(D_all: dict) -> tuple[list[Quantity], dict]:
    D = D_all["regime1a"]
    comps, res = D.comparisons, D.results
    # Gamma, c = cos(theta_1 - Theta) and K are computed once at the top of each function that uses them
    chain = [(Gamma, BASE[Gamma]), (cosPhi, res["c"]), (K, BASE[K])]
    q = [
        Quantity("paper_Phi", sp.asin(paper.sin_Phi_1a), "Phi, lag of Theta behind the force: sin Phi = <gamma>/k "
                 "(Sect. III-A, after Eq. reg1a); nan when <gamma> > k (no locked state).", chain=chain),
        Quantity("derived_Phi", res["Phi_exact"], "Phi = arcsin(<gamma>/k) + eta, exact locked state "
                 "of (m1a)/(mna): sin(theta_1 - Theta) = <gamma>/k, sin(eta) = Gamma/F.",
                 status=_status(comps, "Phi", "exact"), chain=chain),
        Quantity("paper_eta", paper.eta1a_Gamma, "eta = Gamma/F, Eq. (eta1a).", chain=chain),
        Quantity("derived_eta", res["eta_exact"], "eta = arcsin(Gamma/F): the sum of all N equations "
                 "of the full model in the locked state.", status=_status(comps, "eta", "exact"), chain=chain),
        Quantity("paper_eps", paper.epsr1a, "eps_n = -(gamma_n - <gamma>)/K, Eq. (epsr1a).", chain=chain),
        Quantity("derived_eps", res["eps_derived"],
                 "eps_n = -(gamma_n - <gamma>)/(Kbar + k c), c = cos(theta_1 - Theta): (mea) with the k-coupling "
                 "kept.", status=_status(comps, "eps_n", "derived (k-coupling kept)"), chain=chain),
    ]
    pr = {**paper.w1a1, **paper.w1a}
    q += _rate_quantities("w1a1", "w1a", pr, res["rates_derived"], comps, chain, chain, "derived (k-coupling kept)",
                          "1a")
    status = {x.name.replace("derived_", ""): x.status for x in q if x.name.startswith("derived_")}
    return q, status


def quantities_1b(D_all: dict) -> tuple[list[Quantity], dict]:
    D, S = D_all["regime1b"], D_all["second_order"]
    comps, res = D.comparisons, D.results
    chain_p = [(A, paper.A1b), (nu, paper.nu1b_A)]
    q = [
        Quantity("paper_A", paper.A1b, "A, amplitude of the Omega-set oscillation, Eq. (A1b)."),
        Quantity("derived_A", res["A"], "A from the harmonic balance of (mnr1) with (anz1).",
                 status=_status(comps, "A", "paper hypotheses")),
        Quantity("paper_nu", paper.nu1b, "nu, precession frequency of the Omega-set, Eq. (nu1b)."),
        Quantity("derived_nu", res["nu"], "nu from the mean of (mnr1) at O(k^2).",
                 status=_status(comps, "nu", "paper hypotheses")),
        Quantity("derived_Psi", res["Psi"], "Psi, phase of the Omega-set oscillation A cos((1-nu) tau - Psi) "
                 "(not printed in the paper)."),
        Quantity("paper_eta_mean", paper.etar1b_mean, "mean of eta(tau), Eq. (etar1b)."),
        Quantity("derived_eta_mean", res["eta_mean"], "mean of eta from (m1r1) with its forcing to O(A^2).",
                 status=_status(comps, "eta mean", "derived")),
        Quantity("paper_eta_amp", paper.etar1b_amp, "amplitude of the oscillation of eta, Eq. (etar1b)."),
        Quantity("derived_eta_amp", sp.sqrt(res["eta_amp2"]), "amplitude of eta's oscillation from (m1r1).",
                 status=_status(comps, "eta amplitude^2", "paper hypotheses")),
        Quantity("derived_psi1", res["psi1"], "phase psi_1 of eta's oscillation cos(tau - psi_1) (not printed)."),
        Quantity("paper_eps_amp", sp.Abs(paper.eps1b_amp), "|amplitude| of eps_n(tau), Eq. (eps1b).",
                 chain=chain_p),
        Quantity("derived_eps_amp", res["eps_amp"], "|amplitude| of eps_n from (mea).",
                 status=_status(comps, "eps_n amplitude^2", "paper hypotheses")),
        Quantity("paper_eps_mean", paper.eps1b_mean, "constant part of eps_n: none in Eq. (eps1b)."),
        Quantity("derived_eps_mean", res["eps_mean"], "constant part of eps_n: -(gamma_n - <gamma>) nu/Kbar - k E_c/(2 "
                 "Kbar) ((mea) with the k-coupling kept, at O(A^2)).",
                 status=_status(comps, "eps_n mean", "derived (k-coupling kept)")),
    ]
    pr = {**paper.w1b1, **paper.w1b}
    dr = {n: sp.factor(res["rates_derived"][n]) for n in RATE_NAMES}
    q += _rate_quantities("w1b1", "w1b", pr, dr, comps, chain_p, [], "derived", "1b")
    status = {x.name.replace("derived_", ""): x.status for x in q if x.name.startswith("derived_") and x.status}
    return q + second_order_quantities(S, "1b"), status


def quantities_2(D_all: dict) -> tuple[list[Quantity], dict]:
    D, S = D_all["regime2"], D_all["second_order"]
    comps, res = D.comparisons, D.results
    chain_p = [(Gamma, BASE[Gamma]), (r, paper.r_def), (rbar, 1 - r), (a1, paper.a1_2),
               (A, paper.A2), (nu, paper.nu2)]
    chain_d = [(A, sp.sqrt(sp.factor(res["A_sq"]))), (nu, sp.factor(res["nu"]))]
    q = [
        Quantity("paper_r", paper.r_def, "r, Eq. (r)."),
        Quantity("derived_r", res["r"], "r = A^2/a_1^2 from (mna) at O(F).",
                 status=_status(comps, "r", "paper hypotheses")),
        Quantity("paper_a1", a1, "a_1, amplitude of oscillator 1 (line above Eq. A2).", chain=chain_p),
        Quantity("derived_a1", sp.sqrt(sp.factor(res["a1_sq"])), "a_1 from the harmonic balance of (m1a)/(mna).",
                 status=_status(comps, "a_1^2", "paper hypotheses")),
        Quantity("paper_A", A, "A, amplitude of the Omega-set, Eq. (A2).", chain=chain_p),
        Quantity("derived_A", A, "A from the harmonic balance of (m1a)/(mna).",
                 status=_status(comps, "A^2", "paper hypotheses"), chain=chain_d),
        Quantity("paper_nu", nu, "nu, precession frequency, Eq. (nu2).", chain=chain_p),
        Quantity("derived_nu", nu, "nu from the means of (m1a)/(mna) at O(F^2).",
                 status=_status(comps, "nu", "paper hypotheses"), chain=chain_d),
        Quantity("derived_Theta0", res["Theta0_of_nu"], "Theta_0 = -<gamma> nu/k, the phase offset of the "
                 "ansatz (not given in the paper), from the mean of (mna).", chain=chain_d),
        Quantity("paper_eps_amp", sp.Abs(paper.eps2_amp), "|amplitude| of eps_n: the form of Eq. (eps1b) "
                 "with A from Eq. (A2).", chain=chain_p),
        Quantity("derived_eps_amp", res["eps_amp_k"], "|amplitude| of eps_n "
                 "with the k-coupling kept (stiffness K = Kbar + k).",
                 status=_status(comps, "eps_n amplitude^2", "derived"), chain=chain_d),
        Quantity("paper_eps_mean", paper.eps2_mean, "constant part of eps_n: none in the form of Eq. (eps1b)."),
        Quantity("derived_eps_mean", res["eps_mean_k"], "constant part of eps_n, "
                 "-(gamma_n - <gamma>) nu/(Kbar + k) (k-coupling kept).", chain=chain_d),
    ]
    pr = {**paper.w21, **paper.w2}
    dr = {n: sp.factor(res["rates_derived"][n]) for n in RATE_NAMES}
    q += _rate_quantities("w21", "w2", pr, dr, comps, chain_p, chain_d, "derived", "2")
    status = {x.name.replace("derived_", ""): x.status for x in q if x.name.startswith("derived_") and x.status}
    return q + second_order_quantities(S, "2"), status


SO_DOC = {
    "consistent": "consistent first-order form (Theta as derived; deviations with the common-mode force C that keeps "
                  "sum_n eps_n = 0, so sum_n w_n^Omega = 0 exactly)",
    "second_order": "second-order form (C in the equation of Theta: effective damping gamma_R + i gamma_I = "
                    "<chi gamma>/<chi>; consistent deviations; w_1^Omega = (N-1) <w_n^Gamma>)",
}


def second_order_quantities(S, regime: str) -> list[Quantity]:
    """``consistent_*`` and ``second_order_*`` functions of a regime module (derivations/second_order.py)."""
    eff = S.results[f"eff_{regime}"]
    chain_eff = [(sym, eff[sym]) for sym in (second_order.M0, second_order.M1, second_order.gamma_R,
                                             second_order.gamma_I)]
    out = []
    for variant, prefix in (("consistent", "consistent"), ("second-order", "second_order")):
        res = S.results[f"{regime}_{variant}"]
        sol, dev, rates = res["sol"], res["dev"], res["rates"]
        doc = SO_DOC[prefix]
        chain = list(chain_eff)
        if regime == "2":
            chain += [(A, sp.sqrt(sp.factor(sol["A_sq_of_F"]))), (nu, sp.factor(sol[nu]))]
        if variant == "second-order" and regime == "1b":
            out += [Quantity(f"{prefix}_A", sp.sqrt(sp.factor(sol["A2"])), f"A, {doc}.", chain=chain),
                    Quantity(f"{prefix}_nu", sp.factor(sol[nu]), f"nu, {doc}.", chain=chain),
                    Quantity(f"{prefix}_eta_mean", sp.factor(res["eta_mean"]), f"mean of eta, {doc}.", chain=chain)]
        elif variant == "second-order":
            a12 = sp.factor(sol["a1_sq"])
            out += [Quantity(f"{prefix}_A", A, f"A, {doc}.", chain=chain),
                    Quantity(f"{prefix}_nu", nu, f"nu, {doc}.", chain=chain),
                    Quantity(f"{prefix}_a1", sp.sqrt(a12), f"a_1, {doc}.", chain=chain),
                    Quantity(f"{prefix}_r", sp.factor(sp.cancel(A**2 / a12)), f"r = A^2/a_1^2, {doc}.", chain=chain),
                    Quantity(f"{prefix}_Theta0", res["Theta0_of_nu"], f"Theta_0 = -<gamma> nu/k, {doc}.",
                             chain=chain)]
        out += [Quantity(f"{prefix}_eps_amp", res["eps_amp"], f"|amplitude| of eps_n, {doc}.", chain=chain),
                Quantity(f"{prefix}_eps_mean", sp.factor(dev[hb.e0]), f"constant part of eps_n, {doc}.",
                         chain=chain)]
        for name in RATE_NAMES:
            e = rates[name]
            e = e if e.has(second_order.OmegaMean) else sp.factor(e)
            out.append(Quantity(f"{prefix}_{name}", e, f"{RATE_DOC[name]}; regime {regime}, {doc}.", chain=chain))
    return out


MODULES = {
    "regime1a": ("Regime 1a (locked ensemble): closed forms of Sect. III-A and Eqs. (w1a1), (w1a).", quantities_1a,
                 "Functions ``paper_*`` evaluate the printed formulas; ``derived_*`` the SymPy derivation\n"
                 "(exact locked state of the reduced problem, deviations with the k-coupling kept)."),
    "regime1b": ("Regime 1b (oscillator 1 entrained): Eqs. (A1b), (nu1b), (etar1b), (eps1b), (w1b1), (w1b).",
                 quantities_1b, "Functions ``paper_*`` evaluate the printed formulas; ``derived_*`` the harmonic\n"
                 "balance of (mnr1)/(m1r1)/(mea) at O(A^2), plus -gamma_1 <eta'^2> in w_1^Gamma."),
    "regime2": ("Regime 2 (weak forcing): Eqs. (A2), (nu2), (r), (w21), (w2).", quantities_2,
                "Functions ``paper_*`` evaluate the printed formulas; ``derived_*`` the harmonic balance of\n"
                "(m1a)/(mna) at O(F^2) (nu^2 terms included), deviations with the k-coupling kept."),
}


def generated_files() -> dict[Path, str]:
    """Path (relative to the repository root) -> content, for every generated file."""
    return dict(_generated_files())


@functools.cache
def _generated_files() -> tuple:
    D = derive_all()
    files: dict[Path, str] = {}
    init = ['"""Generated closed forms of the three regimes; written by ``python3 -m derivations.generate``.',
            "", "Do not edit: regenerate instead (``--check`` verifies the checked-in files).", '"""', "",
            "from . import " + ", ".join(sorted(MODULES)), "",
            "__all__ = [" + ", ".join(f'"{m}"' for m in sorted(MODULES)) + "]", ""]
    files[GENERATED / "__init__.py"] = "\n".join(init)
    by_module = {}
    for mod, (title, fn, doc) in MODULES.items():
        by_module[mod], status = fn(D)
        files[GENERATED / f"{mod}.py"] = module_source(title, mod, doc, by_module[mod], status)
    files.update(ringdown.generated_files(D["ringdown"]))
    # the design's gradients differentiate the regime modules' quantities (derivations/design.py)
    files.update(design.generated_files(D["design"], {"1b": by_module["regime1b"], "2": by_module["regime2"]}))
    files[REPORT] = report_source(D, list(identities()))
    return tuple(files.items())


def write(outdir: Path, files: dict[Path, str] | None = None) -> list[Path]:
    written = []
    for rel, text in (files or generated_files()).items():
        p = outdir / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
        written.append(p)
    return written


def check(target: Path) -> tuple[int, str]:
    """Regenerate into a temporary folder and diff against ``target``; (exit code, unified diff)."""
    files = generated_files()
    with tempfile.TemporaryDirectory() as tmp:
        write(Path(tmp), files)
        diffs = []
        for rel in files:
            new = (Path(tmp) / rel).read_text(encoding="utf-8").splitlines(keepends=True)
            old_p = target / rel
            old = old_p.read_text(encoding="utf-8").splitlines(keepends=True) if old_p.exists() else []
            if new != old:
                diffs.append("".join(difflib.unified_diff(old, new, f"checked-in/{rel}", f"regenerated/{rel}")))
    return (1 if diffs else 0), "".join(diffs)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m derivations.generate", description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="compare a fresh regeneration with the files; exit 1 on a "
                    "difference, printing a unified diff")
    ap.add_argument("--outdir", type=Path, default=None, help="root of the tree to write or check (default: the "
                    "repository)")
    args = ap.parse_args(argv)
    target = args.outdir or ROOT
    if args.check:
        rc, diff = check(target)
        if rc:
            sys.stdout.write(diff)
            print("derivations: generated files are out of date; run `python3 -m derivations.generate`",
                  file=sys.stderr)
        else:
            print("derivations: generated files are up to date", file=sys.stderr)
        return rc
    for p in write(target):
        print(f"wrote {p}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
