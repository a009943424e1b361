"""The figure pipeline behind ``hmfreduced figures``: panels, their cache, the validation summary.

A *panel* is the data one figure panel shows, computed through the public API: for Figs. 2-4 a
:func:`hmfreduced.validate.validate` of the caption's parameters (full, reduced and analytic rates
per oscillator); for Fig. 1 phase trajectories of the three regimes. Each panel's regime is decided
by the classifier: when a caption's parameters do not reach the regime the figure is said to show,
the panel is drawn at documented substitute parameters that do (``SUBSTITUTES``), and the evidence
about the caption's parameters is kept in the panel and in the validation summary.

Panels are cached as JSON under ``.cache/panels/``, keyed by the panel's parameters and settings and
by a hash of the package's source (the code version); a cache entry is written atomically, so an
interrupted run never leaves a corrupt one and a rerun recomputes only what is missing.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ._io import atomic_write_text, json_default
from .validate import CASES, Case, validate

__all__ = ["PANELS", "SUBSTITUTES", "panel", "fig1_data", "code_version", "repo_root", "cache_dir",
           "write_validation_summary", "run_all"]

TWO_PI = 2 * math.pi
PANELS = ("fig2", "fig3A", "fig3B", "fig3C", "fig4A", "fig4B", "fig4C")

# Fig. 2's caption (Kbar = 10, N = 100, <gamma> = 0.2) cannot give regime 1a: locking the Omega-set
# needs <gamma> < k = Kbar/(N-1) = 0.101 (Eq. reg1a; the Omega-set's friction at unit speed must be
# supplied by its coupling k to oscillator 1). The classifier finds regime 1b there. The substitute
# keeps every other caption parameter and raises the coupling to Kbar = 50 (k = 0.505 > <gamma>).
SUBSTITUTES = {
    "fig2": (Case("fig2*", "1a", "as Fig. 2 but Kbar=50 (k=0.505 > <gamma>): the caption's Kbar=10 gives "
                  "k=0.101 < <gamma>=0.2, which violates (reg1a)", Kbar=50.0),
             "the caption's parameters reach regime 1b, not 1a: (reg1a) needs <gamma> < k = Kbar/(N-1)"),
}

# Quick mode (for the tests): smaller N and short windows; same structure, low cost. N stays large
# enough that k = Kbar/(N-1) keeps every caption in the regime it reaches at N = 100 (Fig. 2's caption
# must still fail (reg1a): k = 10/59 = 0.17 < <gamma>).
_QUICK = dict(N=60, transient_factor=20.0, window=8 * 12 * TWO_PI)


def repo_root() -> Path:
    return Path(__file__).resolve().parents[1]


def cache_dir() -> Path:
    return Path(os.environ.get("HMFREDUCED_CACHE", repo_root() / ".cache" / "panels"))


def code_version() -> str:
    """Hash of the package's Python sources: any code change invalidates cached panels."""
    h = hashlib.sha256()
    pkg = Path(__file__).resolve().parent
    for f in sorted(pkg.rglob("*.py")):
        h.update(f.relative_to(pkg).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _cached(kind: str, spec: dict, compute, *, progress) -> dict:
    key = hashlib.sha256(json.dumps({"kind": kind, "spec": spec, "code": code_version()}, sort_keys=True,
                                    default=float).encode()).hexdigest()[:24]
    path = cache_dir() / f"{kind}-{key}.json"
    if path.exists():
        try:
            data = json.loads(path.read_text())
            progress(f"  {kind}: cached ({path.name})")
            return data
        except json.JSONDecodeError:
            progress(f"  {kind}: unreadable cache entry {path.name}; recomputing")
    t0 = time.perf_counter()
    data = compute()
    # no timings in the data: a regenerated figure's data must be identical when the physics is
    atomic_write_text(path, json.dumps(data, default=json_default))
    progress(f"  {kind}: computed in {time.perf_counter() - t0:.1f} s")
    return data


def _case_for(case: Case, quick: bool) -> Case:
    return replace(case, N=_QUICK["N"]) if quick else case


def _run_options(params, quick: bool) -> dict:
    if not quick:
        return {}
    return {"transient": max(50 * TWO_PI, _QUICK["transient_factor"] / float(np.min(params.gamma))),
            "window": _QUICK["window"]}


def _validation_data(case: Case, quick: bool) -> dict:
    c = _case_for(case, quick)
    params = c.params()
    v = validate(params, c.regime, name=c.name, **_run_options(params, quick))
    d = v.to_dict()
    d["caption"] = c.caption
    return d


def panel(name: str, *, quick: bool = False, progress=print) -> dict:
    """Data of one panel of Figs. 2-4 (``name`` in :data:`PANELS`), computed or read from the cache.

    Returns a dict with 'shown' (the validation drawn: per-oscillator rates full / reduced /
    analytic and the error-budget rows), 'caption' (the validation at the caption's parameters)
    and 'substituted' (None, or the reason the caption's parameters were replaced).
    """
    if name not in CASES:
        raise ValueError(f"unknown panel {name!r}; known: {', '.join(PANELS)}")
    case = CASES[name]
    spec = {"case": case.__dict__, "quick": quick}
    caption = _cached(f"{name}", spec, lambda: _validation_data(case, quick), progress=progress)
    reached = caption["classification"]["full"]["regime"]
    out = {"name": name, "regime": case.regime, "caption": caption, "shown": caption, "substituted": None}
    if reached != case.regime:
        if name not in SUBSTITUTES:
            out["substituted"] = (f"the caption's parameters reach regime {reached}, not {case.regime}, and no "
                                  f"substitute is documented: the panel shows the caption's parameters, flagged")
            return out
        sub, reason = SUBSTITUTES[name]
        spec_s = {"case": sub.__dict__, "quick": quick}
        out["shown"] = _cached(f"{name}-substitute", spec_s, lambda: _validation_data(sub, quick), progress=progress)
        out["substituted"] = reason
    return out


def fig1_data(*, quick: bool = False, progress=print, periods: float = 3.0) -> dict:
    """Phase trajectories for Fig. 1: one simulation per regime, the last ``periods`` forcing periods.

    Regimes are drawn from the shown panels of Figs. 2, 3A and 4A; returns, per regime, 't' and
    'theta' (oscillator 1 and five Omega-set oscillators spread over the damping range), the
    classifier's verdict and the oscillator indices.
    """
    from .full import simulate
    from .regimes import classify

    sources = {"1a": SUBSTITUTES["fig2"][0], "1b": CASES["fig3A"], "2": CASES["fig4A"]}
    out = {}
    for regime, case in sources.items():
        c = _case_for(case, quick)

        def compute(c=c):
            params = c.params()
            opts = _run_options(params, quick)
            from .integrate import default_transient, default_window
            T0 = opts.get("transient", default_transient(params))
            W = opts.get("window", default_window())
            t = np.linspace(T0 + W - periods * TWO_PI, T0 + W, int(periods * 100) + 1)
            run = simulate(params, t_eval=t, **opts)
            order = np.argsort(params.gamma[1:]) + 1
            pick = [0] + list(order[np.linspace(0, len(order) - 1, 5).round().astype(int)])
            return {"t": run.t, "theta": run.theta[:, pick], "indices": pick, "gamma": params.gamma[pick],
                    "regime_reached": classify(run).to_dict(), "case": c.name, "caption": c.caption}

        out[regime] = _cached(f"fig1-{regime}", {"case": c.__dict__, "quick": quick, "periods": periods}, compute,
                              progress=progress)
    return out


# --------------------------------------------------------------------------- summary
def _fmt(v, spec):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return format(v, spec)


def write_validation_summary(panels: dict, path: Path, *, quick: bool) -> None:
    """Markdown page with the error budget of every panel (and the caption evidence)."""
    lines = ["# Validation: full vs reduced vs analytic, per paper panel", "",
             "Generated by `hmfreduced figures`" + (" --quick (small N: not the paper's numbers)" if quick else "")
             + ". Columns: full numerics (CVODE rtol 1e-10, with its averaging error), reduced numerics "
               "(Eqs. m1a/mna/mea), the closed forms as printed in the paper and as derived consistently "
               "(`derivations/REPORT.md`); *reduction error* = (reduced - full)/|full|, *HB error* = "
               "(closed form - reduced)/|reduced|, *total error* = (closed form - full)/|full|. Omega-set rows: max and RMS over n of the per-oscillator error "
               "relative to the RMS of the values. The *sum rule* row gives sum_n w_n^Omega (exactly 0 in the "
               "dynamics) and the HB error left once the closed form's Omega-set mean is removed.", ""]
    for name, p in panels.items():
        shown = p["shown"]
        lines.append(f"## {name} (regime {p['regime']})")
        lines.append("")
        lines.append(f"Caption: {p['caption']['caption']}. Full model at the caption's parameters reaches "
                     f"**{p['caption']['classification']['full']['regime']}** "
                     f"({p['caption']['classification']['full']['reason']}).")
        if p["substituted"]:
            lines.append("")
            lines.append(f"**Substituted:** {p['substituted']}. Shown: {shown['caption']}; reaches "
                         f"**{shown['classification']['full']['regime']}**.")
        for msg in shown.get("flagged", []):
            lines.append(f"\n> warning: {msg}")
        lines += ["", "| quantity | full | ± | reduced | paper | derived | reduction err | HB err paper | "
                  "HB err derived | total err paper | total err derived |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in shown["rows"]:
            lines.append(f"| {r['quantity']} | {_fmt(r['full'], '.5e')} | {_fmt(r['full_err'], '.1e')} | "
                         f"{_fmt(r['reduced'], '.5e')} | {_fmt(r['analytic'], '.5e')} | {_fmt(r['derived'], '.5e')} | "
                         f"{_fmt(r['reduction_err'], '.2e')} | {_fmt(r['hb_err'], '.2e')} | "
                         f"{_fmt(r['hb_err_derived'], '.2e')} | {_fmt(r['total_err'], '.2e')} | "
                         f"{_fmt(r['total_err_derived'], '.2e')} |")
        conds = shown.get("conditions", {})
        if conds:
            lines += ["", "A-priori conditions: " + "; ".join(
                f"{k}: {_fmt(v.get('ratio'), '.3g')} ({'holds' if v.get('holds') else 'fails'})"
                for k, v in conds.items())]
        lines.append("")
    atomic_write_text(path, "\n".join(lines) + "\n")


def _load_figure_script(path: Path):
    import importlib.util

    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run_all(*, quick: bool = False, outdir: Path | None = None, check_derivations: bool = True,
            progress=None) -> dict:
    """The main job: check derivations, compute (or load) every panel, draw every figure, summarise."""
    say = progress or (lambda line: print(line, file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    root = repo_root()
    figdir = root / "figures"
    if not figdir.is_dir():
        raise ValueError(f"figure scripts not found in {figdir} (run from a clone of the repository)")
    outdir = Path(outdir) if outdir is not None else figdir
    if check_derivations:
        from .derive import run as derive_run
        say("checking that the derivations are current ...")
        if derive_run(check=True) != 0:
            raise ValueError("hmfreduced/_generated differs from a fresh derivation: run `hmfreduced derive` first")
    panels = {}
    for i, name in enumerate(PANELS, 1):
        say(f"[panel {i}/{len(PANELS)}] {name}")
        panels[name] = panel(name, quick=quick, progress=say)
    say("[fig1] trajectories")
    f1 = fig1_data(quick=quick, progress=say)
    written = []
    for script in sorted(figdir.glob("fig*.py")):
        say(f"drawing {script.name}")
        mod = _load_figure_script(script)
        written += mod.draw(panels=panels, fig1=f1, outdir=outdir)
    summary = (outdir if quick else root / "docs") / ("validation-quick.md" if quick else "validation.md")
    write_validation_summary(panels, summary, quick=quick)
    written.append(summary)
    wall = time.perf_counter() - t0
    say(f"done: {len(written)} files in {wall:.1f} s")
    return {"files": [str(p) for p in written], "wall_time": wall}
