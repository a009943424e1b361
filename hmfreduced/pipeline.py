"""The figure pipeline behind ``hmfreduced figures``: panels, their cache, the validation summary.

A *panel* is the data one figure panel shows, computed through the public API: for Figs. 2-4 a
:func:`hmfreduced.validate.validate` of the caption's parameters (full, reduced and closed-form rates
per oscillator), with the last forcing periods of the full model's trajectory (Fig. 1 draws those of
the panels fig2, fig3A and fig4A). Each panel's regime is decided by the classifier: when a
caption's parameters do not reach the regime the figure is said to show, the panel is drawn at
documented substitute parameters that do (``SUBSTITUTES``), and the evidence about the caption's
parameters is kept in the panel and in the validation summary.

Panels are computed in parallel worker processes (``workers``, default 2) and cached as JSON in
``$HMFREDUCED_CACHE`` (default ``.cache/panels/`` under the current folder), keyed by the panel's
parameters and settings and by a hash of the package's source. Each entry carries the SHA-256 of its
data: an entry that does not parse or whose checksum does not match (a truncated file, ``{}``, a
changed digit) is recomputed, with a :class:`CacheWarning` naming the file. Entries are written
atomically, so an interrupted run leaves only whole entries and a rerun computes only what is missing.

Output: full runs write ``figures/`` and ``docs/validation.md`` under the current folder (or
``outdir``); quick runs (small N, short windows: for tests) write ``figures/quick/`` and mark every
file as quick, and refuse to replace the files of a full run.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import hashlib
import json
import math
import multiprocessing
import os
import signal
import sys
import time
import warnings
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from . import derive
from ._io import atomic_write_text, finite_tree, json_default, progress_bar
from .cases import CASES, SUBSTITUTES, Case
from .model.full import order_parameter
from .plotting import bifurcation, maps, style
from .plotting import design as design_plot
from .plotting import figures as plotting
from .plotting import ringdown as ringdown_plot
from .regimes import classify
from .solve.simulate import simulate
from .studies import ringdown as rdm
from .studies.validate import COLUMNS_DOC, render, validate

__all__ = ["PANELS", "SUBSTITUTES", "CacheWarning", "panel", "panels", "code_version", "cache_dir", "bifurcation_figure",
           "output_paths", "write_validation_summary", "run_all", "script_main", "design_figures"]

TWO_PI = 2 * math.pi
PANELS = ("fig2", "fig3A", "fig3B", "fig3C", "fig4A", "fig4B", "fig4C")
DEFAULT_WORKERS = 2
# trajectory kept per panel for Fig. 1: the last periods of the validation's samples, five Omega-set
# oscillators spread over the damping range
_TRAJECTORY_PERIODS = 3
_TRAJECTORY_OMEGA = 5
_CACHE_FORMAT = 1

# Quick mode (for the tests): smaller N and short windows; same structure, low cost. N stays large
# enough that k = Kbar/(N-1) keeps every caption in the regime it reaches at N = 100 (Fig. 2's caption
# must still fail (reg1a): k = 10/59 = 0.17 < <gamma>).
_QUICK = dict(N=60, transient_factor=20.0, window=8 * 12 * TWO_PI)


class CacheWarning(UserWarning):
    """A panel cache entry was unreadable or failed its checksum and is recomputed."""


def cache_dir() -> Path:
    """The folder of the panel cache: ``$HMFREDUCED_CACHE``, else ``.cache/panels`` in the current folder.

    Returns
    -------
    Path
    """
    return Path(os.environ.get("HMFREDUCED_CACHE", Path.cwd() / ".cache" / "panels"))


def code_version() -> str:
    """Hash of the package's Python sources: any code change invalidates cached panels.

    Returns
    -------
    str
        The first 16 hexadecimal digits of the SHA-256 of every ``.py`` file's relative path and content.
    """
    h = hashlib.sha256()
    pkg = Path(__file__).resolve().parent
    for f in sorted(pkg.rglob("*.py")):
        h.update(f.relative_to(pkg).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


# --------------------------------------------------------------------------- cache
def _checksum(data) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()).hexdigest()


def _entry_path(kind: str, spec: dict, version: str) -> Path:
    key = hashlib.sha256(json.dumps({"kind": kind, "spec": spec, "code": version}, sort_keys=True,
                                    default=json_default).encode()).hexdigest()[:24]
    return cache_dir() / f"{kind}-{key}.json"


def _load(path: Path):
    """The data of a cache entry, or None if absent; a corrupt entry warns (naming the file) and gives None."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except OSError as exc:
        reason = f"unreadable ({exc.strerror})"
    else:
        try:
            entry = json.loads(text)
        except ValueError:
            reason = "not valid JSON (truncated?)"
        else:
            if not isinstance(entry, dict) or entry.get("format") != _CACHE_FORMAT or not isinstance(
                    entry.get("data"), dict) or not isinstance(entry.get("sha256"), str):
                reason = "not a panel cache entry"
            elif _checksum(entry["data"]) != entry["sha256"]:
                reason = "checksum mismatch (the data were changed)"
            else:
                return entry["data"]
    warnings.warn(f"corrupt panel cache entry {path}: {reason}; recomputing it", CacheWarning, stacklevel=3)
    return None


def _store(path: Path, data: dict) -> None:
    atomic_write_text(path, json.dumps({"format": _CACHE_FORMAT, "sha256": _checksum(data), "data": data},
                                       allow_nan=False))


# --------------------------------------------------------------------------- computing one panel
def _case_for(case: Case, quick: bool) -> Case:
    return replace(case, N=_QUICK["N"]) if quick else case


def _run_options(params, quick: bool) -> dict:
    if not quick:
        return {}
    return {"transient": max(50 * TWO_PI, _QUICK["transient_factor"] / float(np.min(params.gamma))),
            "window": _QUICK["window"]}


def _trajectory(run, params) -> dict:
    """The last periods of the full model's samples: oscillator 1, five Omega-set oscillators, Theta."""
    t, th = np.asarray(run.t), np.asarray(run.theta)
    keep = t >= t[-1] - _TRAJECTORY_PERIODS * TWO_PI - 1e-9
    order = np.argsort(params.gamma[1:], kind="stable") + 1
    pick = [0] + [int(i) for i in order[np.linspace(0, len(order) - 1, _TRAJECTORY_OMEGA).round().astype(int)]]
    _, Theta = order_parameter(th[keep])
    Theta = np.unwrap(Theta)
    # Theta on the branch of the Omega-set's mean phase
    Theta += TWO_PI * np.round((th[keep][:, 1:].mean(axis=1) - Theta).mean() / TWO_PI)
    return {"t": t[keep], "theta": th[keep][:, pick], "Theta": Theta, "indices": pick, "gamma": params.gamma[pick]}


def _classify_only(c: Case, params, quick: bool) -> dict:
    """The evidence about a caption whose panel is drawn at substitute parameters: the full model's regime."""
    run = simulate(params, **_run_options(params, quick))
    cls = classify(run).to_dict()
    flagged = [] if cls["regime"] == c.regime else [
        f"the full model reached regime {cls['regime']!r}, not the requested {c.regime!r} ({cls['reason']})"]
    return {"name": c.name, "regime": c.regime, "params": params.to_dict(), "classification": {"full": cls},
            "flagged": flagged}


def _compute(case: Case, quick: bool, mode: str = "validate") -> dict:
    """One validation (or, ``mode="classify"``, the full model's regime only) as JSON-ready data: a pure
    function of its arguments, run in worker processes."""
    c = _case_for(case, quick)
    params = c.params()
    if mode == "classify":
        d = _classify_only(c, params, quick)
        d["caption"] = c.caption
        return json.loads(json.dumps(finite_tree(d), default=json_default, allow_nan=False))
    v = validate(params, c.regime, name=c.name, **_run_options(params, quick))
    d = v.to_dict()
    d["caption"] = c.caption
    d["trajectory"] = finite_tree(_trajectory(v.runs["full"], params))
    # through JSON once, so fresh and cached data are the same objects (lists, floats, None)
    return json.loads(json.dumps(d, default=json_default, allow_nan=False))


def _job(kind: str, case: Case, quick: bool, mode: str, version: str) -> tuple:
    spec = {"case": asdict(case), "quick": quick, "mode": mode}
    return case, mode, _entry_path(kind if mode == "validate" else f"{kind}-{mode}", spec, version)


def _jobs(names, quick: bool) -> dict:
    """kind -> (case, mode, cache path) of every computation the panels ``names`` need. A caption with a
    documented substitute is first only classified (its panel is drawn at the substitute, computed
    alongside); it is validated in full only if it reaches its regime after all."""
    version = code_version()
    jobs = {}
    for name in names:
        if name not in CASES:
            raise ValueError(f"unknown panel {name!r}; known: {', '.join(PANELS)}")
        if name in SUBSTITUTES:
            jobs[name] = _job(name, CASES[name], quick, "classify", version)
            jobs[f"{name}-substitute"] = _job(f"{name}-substitute", SUBSTITUTES[name][0], quick, "validate", version)
        else:
            jobs[name] = _job(name, CASES[name], quick, "validate", version)
    return jobs


def _assemble(name: str, results: dict, quick: bool) -> dict:
    case = CASES[name]
    caption = results[name]
    reached = caption["classification"]["full"]["regime"]
    out = {"name": name, "regime": case.regime, "quick": quick, "case": asdict(case), "shown_case": asdict(case),
           "caption": caption, "shown": caption, "substituted": None}
    if reached != case.regime:
        if name not in SUBSTITUTES:
            out["substituted"] = (f"the caption's parameters reach regime {reached}, not {case.regime}, and no "
                                  f"substitute is documented: the panel shows the caption's parameters, flagged")
            return out
        sub, reason = SUBSTITUTES[name]
        out.update(shown=results[f"{name}-substitute"], shown_case=asdict(sub), substituted=reason)
    return out


# --------------------------------------------------------------------------- worker processes
def _worker_init(parent: int) -> None:
    # Ctrl-C is the parent's to handle (it ends the workers); a worker must not outlive its parent
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:             # the parent died before the death signal was armed
        os._exit(1)


def _end_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Stop a pool at once: cancel what has not started and terminate the workers."""
    procs = list((getattr(pool, "_processes", None) or {}).values())    # no public API before Python 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


class _Workers:
    """``workers`` spawned processes, started on first use; on any exception (Ctrl-C included) they are
    terminated at once. With ``workers <= 1`` tasks run in this process, when submitted."""

    def __init__(self, workers: int):
        self.workers = int(workers)
        self.pool = None

    def submit(self, fn, *args) -> cf.Future:
        if self.workers <= 1:
            fut = cf.Future()
            try:
                fut.set_result(fn(*args))
            except Exception as exc:
                fut.set_exception(exc)
            return fut
        if self.pool is None:
            self.pool = cf.ProcessPoolExecutor(max_workers=self.workers,
                                               mp_context=multiprocessing.get_context("spawn"),
                                               initializer=_worker_init, initargs=(os.getpid(),))
        return self.pool.submit(fn, *args)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if self.pool is not None:
            if exc_type is None:
                self.pool.shutdown(wait=True)
            else:
                _end_workers(self.pool)
        return False


def _compute_all(todo: dict, quick: bool, workers: _Workers, say) -> dict:
    """Compute the jobs ``todo`` (kind -> (case, mode, path)), storing each in the cache as it completes."""
    out = {}
    t0 = time.perf_counter()
    futures = {workers.submit(_compute, case, quick, mode): (kind, path) for kind, (case, mode, path) in todo.items()}
    bar = _bar(len(futures), "panels", "panel")
    try:
        for i, fut in enumerate(cf.as_completed(futures), 1):
            kind, path = futures[fut]
            out[kind] = fut.result()
            _store(path, out[kind])
            if bar is not None:
                bar.update(1)
            say(f"  [{i}/{len(futures)}] {kind}: computed ({time.perf_counter() - t0:.1f} s)")
    finally:
        if bar is not None:
            bar.close()
    return out


def _bar(total: int, desc: str, unit: str):
    """The package's progress bar with an ETA (:func:`hmfreduced._io.progress_bar`: a notebook widget, a terminal
    bar, nothing on a file or pipe, where the one-line logs remain)."""
    return progress_bar(total, desc=desc, unit=unit, leave=False)


def panels(names=PANELS, *, quick: bool = False, workers=DEFAULT_WORKERS, progress=print) -> dict:
    """Data of the panels ``names`` (in :data:`PANELS`), read from the cache or computed in parallel
    in ``workers`` processes.

    Each value is a dict with 'shown' (the validation drawn: per-oscillator rates full / reduced /
    each closed form, the error-budget rows, the trajectory), 'caption' (the validation at the
    caption's parameters), 'case' and 'shown_case' (their parameters), 'substituted' (None, or the
    reason the caption's parameters were replaced) and 'quick'.

    Parameters
    ----------
    names : sequence of str
        Panel names, keys of :data:`PANELS` (default: all).
    quick : bool
        The low-cost version (small N, short windows), cached separately.
    workers : int or worker pool
        The number of worker processes for the panels not cached (or a pool of the main job).
    progress : callable
        Receives one line of progress at a time.

    Returns
    -------
    dict
        Panel name -> its data, as above.
    """
    jobs = _jobs(names, quick)
    results = _fetch(jobs, quick, workers, progress)
    # a caption that was only classified but reaches its regime after all is validated in full
    version = code_version()
    again = {name: _job(name, CASES[name], quick, "validate", version) for name in names
             if jobs[name][1] == "classify" and results[name]["classification"]["full"]["regime"] == CASES[name].regime}
    results.update(_fetch(again, quick, workers, progress))
    return {name: _assemble(name, results, quick) for name in names}


def _fetch(jobs: dict, quick: bool, workers, progress) -> dict:
    results, todo = {}, {}
    for kind, (case, mode, path) in jobs.items():
        data = _load(path)
        if data is None:
            todo[kind] = (case, mode, path)
        else:
            results[kind] = data
            progress(f"  {kind}: cached ({path.name})")
    if todo:
        if isinstance(workers, _Workers):
            results.update(_compute_all(todo, quick, workers, progress))
        else:
            with _Workers(min(workers, len(todo))) as pool:
                results.update(_compute_all(todo, quick, pool, progress))
    return results


def panel(name: str, *, quick: bool = False, progress=print) -> dict:
    """Data of one panel of Figs. 2-4 (see :func:`panels`), computed in this process if not cached.

    Parameters
    ----------
    name : str
        The panel, a key of :data:`PANELS`.
    quick : bool
        The low-cost version.
    progress : callable
        Receives one line of progress at a time.

    Returns
    -------
    dict
        The panel's data (see :func:`panels`).
    """
    return panels((name,), quick=quick, workers=1, progress=progress)[name]


# --------------------------------------------------------------------------- summary
def write_validation_summary(panel_data: dict, path: Path, *, quick: bool) -> None:
    """Markdown page with the error budget of every panel (and the caption evidence).

    Parameters
    ----------
    panel_data : dict
        Panel name -> its data (:func:`panels`).
    path : Path
        The page written (atomically).
    quick : bool
        Mark the page as quick mode (not the paper's numbers).
    """
    lines = ["# Validation: full vs reduced vs closed forms, per paper panel", "",
             "Generated by `hmfreduced figures`" + (" --quick (QUICK MODE, small N: not the paper's numbers)"
                                                     if quick else "") + ". " + COLUMNS_DOC, ""]
    for name, p in panel_data.items():
        shown, cap = p["shown"], p["caption"]
        lines += [f"## {name} (regime {p['regime']})", "",
                  f"Caption: {cap['caption']}. Full model at the caption's parameters reaches "
                  f"**{cap['classification']['full']['regime']}** ({cap['classification']['full']['reason']})."]
        if p["substituted"]:
            lines += ["", f"**Substituted:** {p['substituted']}. Shown: {shown['caption']}; reaches "
                          f"**{shown['classification']['full']['regime']}**."]
        lines += [f"\n> warning: {msg}" for msg in shown.get("flagged", [])]
        lines += ["", render(shown["rows"], "markdown")]
        conds = shown.get("conditions", {})
        if conds:
            lines += ["", "A-priori conditions: " + "; ".join(
                f"{k}: {'—' if v.get('ratio') is None else format(v['ratio'], '.3g')} "
                f"({'holds' if v.get('holds') else 'fails'})" for k, v in conds.items())]
        lines.append("")
    atomic_write_text(path, "\n".join(lines))


# --------------------------------------------------------------------------- the main job
def output_paths(*, quick: bool, outdir=None, root=None) -> tuple[Path, Path]:
    """(folder of the figures, path of the validation summary) of a run.

    Full runs: ``root/figures`` and ``root/docs/validation.md`` (``root``: the current folder), or
    ``outdir`` and ``outdir/validation.md``. Quick runs: ``root/figures/quick`` (or ``outdir``) and
    ``validation-quick.md`` there.

    Parameters
    ----------
    quick : bool
        A quick run.
    outdir : path, optional
        The folder of the figures (and of the summary).
    root : path, optional
        The folder the default paths are in (default: the current folder).

    Returns
    -------
    tuple of Path
        (folder of the figures, path of the validation summary).
    """
    root = Path.cwd() if root is None else Path(root)
    if outdir is not None:
        figdir = Path(outdir)
        return figdir, figdir / ("validation-quick.md" if quick else "validation.md")
    if quick:
        figdir = root / "figures" / "quick"
        return figdir, figdir / "validation-quick.md"
    return root / "figures", root / "docs" / "validation.md"


def _inputs_digest(stem: str, data: dict) -> str:
    """What figure ``stem`` is drawn from: its panels' data and the package's code."""
    return _checksum({"panels": [data[n] for n in plotting.NEEDS[stem]], "code": code_version()})


def _figure_current(stem: str, figdir: Path, digest: str) -> bool:
    """True if every file of ``stem`` exists and its JSON records the same inputs (no redraw needed)."""
    try:
        recorded = json.loads((figdir / f"{stem}.json").read_text()).get("inputs")
    except (OSError, ValueError, AttributeError):
        return False
    return recorded == digest and all((figdir / name).is_file() for name in plotting.outputs(stem))


def _draw(stem: str, data: dict, figdir: Path, digest: str) -> list:
    """Draw one figure (a task for the worker processes)."""

    return plotting.draw(stem, data, figdir, inputs=digest)


def _refuse_to_replace_full(figdir: Path) -> None:
    """Quick output never replaces the figures of a full run."""
    for stem in ("fig1", "fig2", "fig3", "fig4"):
        p = figdir / f"{stem}.json"
        if not p.exists():
            continue
        try:
            quick = json.loads(p.read_text()).get("quick")
        except (ValueError, AttributeError, OSError):
            quick = None
        if quick is not True:
            raise ValueError(f"{figdir} holds the figures of a full run ({p.name}); quick output would replace "
                             "them: choose another --outdir")


def _check_derivations(say) -> None:

    try:
        root = derive.find_derivations()
    except derive.DerivationsNotFound:
        say("derivations/ not found (installed package): the generated closed forms are used as shipped")
        return
    if derive.is_current(root):
        say("derivations: unchanged since the last check (stamp matches); not re-derived")
        return
    say("checking that the derivations are current (regenerating with SymPy) ...")
    if derive.run(check=True) != 0:
        raise ValueError("hmfreduced/_generated differs from a fresh derivation: run `hmfreduced derive` first")


def run_all(*, quick: bool = False, outdir=None, check_derivations: bool = True, progress=None,
            workers: int = DEFAULT_WORKERS, figures=None) -> dict:
    """The main job: check derivations, compute (or load) every panel, draw every figure, summarise.

    Parameters
    ----------
    quick : bool
        The low-cost version (it never replaces the figures of a full run: ValueError).
    outdir : path, optional
        Where to write (default :func:`output_paths`).
    check_derivations : bool
        Check first that the generated closed forms equal a fresh derivation.
    progress : callable, optional
        Receives one line of progress at a time (default: printed to stderr).
    workers : int
        Worker processes for the panels and the drawing.
    figures : sequence of str, optional
        Only these figures (keys of ``plotting.FIGURES``), without the summary and the studies beyond the
        panels (default: everything).

    Returns
    -------
    dict
        {"files": [paths written, as str], "wall_time": seconds}.
    """

    say = progress or (lambda line: print(line, file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    figdir, summary = output_paths(quick=quick, outdir=outdir)
    if quick:
        _refuse_to_replace_full(figdir)
    stems = tuple(plotting.FIGURES) if figures is None else tuple(figures)
    names = PANELS if figures is None else tuple(dict.fromkeys(n for s in stems for n in plotting.NEEDS[s]))
    if check_derivations:
        _check_derivations(say)
    with _Workers(workers) as pool, warnings.catch_warnings():
        warnings.simplefilter("always", CacheWarning)
        shown = warnings.showwarning
        warnings.showwarning = lambda msg, cat, *a, **k: (say(f"warning: {msg}") if issubclass(cat, CacheWarning)
                                                          else shown(msg, cat, *a, **k))
        try:
            say(f"panels ({len(names)}; {workers} worker processes for those not cached):")
            data = panels(names, quick=quick, workers=pool, progress=say)
        finally:
            warnings.showwarning = shown
        files, draws = {}, {}
        for stem in stems:
            digest = _inputs_digest(stem, data)
            if _figure_current(stem, figdir, digest):
                say(f"  {stem}: current (drawn from the same data and code)")
                files[stem] = [figdir / name for name in plotting.outputs(stem)]
            else:
                needed = {n: data[n] for n in plotting.NEEDS[stem]}
                draws[pool.submit(_draw, stem, needed, figdir, digest)] = stem
        for fut in cf.as_completed(draws):
            files[draws[fut]] = fut.result()
            say(f"  {draws[fut]}: drawn")
        written = [f for stem in stems for f in files[stem]]
    if figures is None:
        write_validation_summary(data, summary, quick=quick)
        written.append(summary)
        if not quick:
            # the studies beyond the paper's panels: drawn from their committed data (recomputed only
            # when it is missing: the ring-down takes ~10 min, the atlas ~30 min on 2 cores), and not
            # redrawn when their data and drawing code are those they were drawn from
            written += _unless_current(figdir / "ringdown.json", [figdir / "ringdown.png", figdir / "ringdown.pdf"],
                                       lambda: ringdown_figure(figdir, recompute=False, say=say), say)
            adir = summary.parent / "atlas"
            for data, prefix in ATLASES:
                written += _unless_current(adir / data, [adir / f"{prefix}{stem}.{ext}" for stem in ATLAS_MAPS
                                                         for ext in ("png", "pdf")],
                                           lambda data=data, prefix=prefix: atlas_maps(adir, data, prefix, say=say), say)
            written += _unless_current(adir / SWEEP_DATA, [adir / f"{HYSTERESIS}.{ext}" for ext in ("png", "pdf")],
                                       lambda: hysteresis_figure(adir, say=say), say)
            bdir = summary.parent / "branches"
            written += _unless_current(bdir / BRANCH_DATA[0][0], [bdir / f"{BIFURCATION}.png", bdir / f"{BIFURCATION}.pdf"],
                                       lambda: bifurcation_figure(bdir, adir, say=say), say,
                                       extra=[*_bifurcation_inputs(bdir, adir)[1:], Path(bifurcation.__file__)])
            ddir = summary.parent / "design"
            written += _unless_current(ddir / DESIGN_DATA, [ddir / f"{n}.{x}" for n in DESIGN_FIGURES for x in ("png",
                                                                                                            "pdf")],
                                       lambda: design_figures(ddir, say=say), say, extra=[Path(design_plot.__file__)])
    wall = time.perf_counter() - t0
    say(f"done: {len(written)} files in {wall:.1f} s")
    return {"files": [str(p) for p in written], "wall_time": wall}


def script_main(stem: str, argv=None) -> int:
    """Entry of the scripts ``figures/figN.py``: draw one figure (``--quick``, ``--outdir DIR``).

    Parameters
    ----------
    stem : str
        The figure, e.g. "fig2".
    argv : list of str, optional
        The command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0, or 2 on a ValueError (printed on one line); the files written are printed.
    """
    ap = argparse.ArgumentParser(prog=f"{stem}.py", description=f"Draw {stem} (data computed or read from the cache).")
    ap.add_argument("--quick", action="store_true", help="low-cost version (small N, short windows)")
    ap.add_argument("--outdir", type=Path, help="where to write (default: figures/, or figures/quick/ with --quick)")
    args = ap.parse_args(argv)
    try:
        out = run_all(quick=args.quick, outdir=args.outdir, check_derivations=False, figures=(stem,))
    except ValueError as exc:
        print(f"{stem}: error: {exc}", file=sys.stderr)
        return 2
    print("\n".join(out["files"]))
    return 0


# --------------------------------------------------------------------------- studies beyond the panels
def _to_stderr(line: str) -> None:
    """The default progress sink of the figure functions: one line on stderr."""
    print(line, file=sys.stderr, flush=True)


def ringdown_figure(outdir, *, quick: bool = False, recompute: bool = True, verbose: bool = False,
                    say=None) -> list:
    """The ring-down figure (issue: the force switched off): figures/ringdown.{png,pdf,json}.

    ``recompute=False`` redraws from ``ringdown.json`` when it exists and is intact (the main job);
    otherwise the data are computed (:func:`hmfreduced.studies.ringdown.figure_data`, ~10 min at N = 100).
    """
    say = say or _to_stderr
    outdir = Path(outdir)
    base = outdir / "ringdown"
    data_file = base.with_suffix(".json")
    data = None
    if not recompute and data_file.exists():
        try:
            data = [ringdown_plot.ringdown_arrays(d) for d in json.loads(data_file.read_text())]
            say(f"  ringdown: drawn from {data_file}")
        except (json.JSONDecodeError, TypeError, KeyError, ValueError) as exc:
            warnings.warn(f"ring-down figure data {data_file} is unreadable ({exc}); recomputing", CacheWarning)
            data = None
    if data is None:
        say("  ringdown: computing the ring-down runs (full, reduced, closed forms) ...")
        data = [rdm.figure_data(reg, case) for reg, case in rdm.figure_cases(quick)]
        atomic_write_text(data_file, json.dumps(finite_tree(data), allow_nan=False) + "\n")
        if verbose:
            for d in data:
                print(d["table"])
        data = [ringdown_plot.ringdown_arrays(json.loads(json.dumps(finite_tree(d)))) for d in data]
    return [*ringdown_plot.draw_ringdown(data, base), data_file]


ATLAS_DATA = "atlas_N100.nc"
#: the atlases of docs/atlas (docs/findings.md Sect. 9): (data, prefix of their maps' files): the (F, Kbar) plane on the
#: 10 x 8 grid, the same plane refined to depth 3, and the (F, gamma_1) plane
ATLASES = ((ATLAS_DATA, ""), ("atlas_N100_fine.nc", "fine_"), ("atlas_gamma1_F_N100.nc", "gamma1_F_"))
SWEEP_DATA = "sweep_F_Kbar0.1_N100.nc"
#: the maps drawn of each atlas and the hysteresis figure, each as .png (300 dpi) and .pdf
ATLAS_MAPS = ("regime_map", "validity_map")
HYSTERESIS = "hysteresis_F_Kbar0.1_N100"


def atlas_maps(atlas_dir, data: str = ATLAS_DATA, prefix: str = "", *, say=None) -> list:
    """The regime map and the validity map of one atlas, from docs/atlas's committed data.

    The data are recomputed by the commands in docs/findings.md Sect. 9 (``hmfreduced atlas``); when they are missing,
    this says so and draws nothing (an atlas takes 5-60 min on 2 cores).

    Parameters
    ----------
    atlas_dir : path
        The folder of the data and of the figures.
    data : str
        The atlas's netCDF file in it (one of :data:`ATLASES`).
    prefix : str
        Prefix of the figures' file names (``{prefix}regime_map.png`` ...).
    say : callable, optional
        Progress lines.

    Returns
    -------
    list of Path
        The files written.
    """
    say = say or _to_stderr
    atlas_dir = Path(atlas_dir)
    ds = _committed(atlas_dir / data, "atlas", say)
    if ds is None:
        return []
    out = []
    for fn, stem in ((maps.plot_regime_map, ATLAS_MAPS[0]), (maps.plot_validity_map, ATLAS_MAPS[1])):
        out += style.save_both(fn(ds), atlas_dir / f"{prefix}{stem}")
    say(f"  atlas: regime and validity maps drawn from {atlas_dir / data}")
    return out


def _committed(path: Path, command: str, say):
    """The Dataset of a committed netCDF file, loaded; None (and a line saying how to compute it) when missing."""
    import xarray as xr

    if not path.exists():
        say(f"  atlas: {path} is missing; compute it with the `hmfreduced {command}` command of docs/findings.md")
        return None
    with xr.open_dataset(path) as ds:
        return ds.load()


def hysteresis_figure(atlas_dir, *, say=None) -> list:
    """The hysteresis figure of the weak-coupling sweep, from docs/atlas's committed data.

    Parameters
    ----------
    atlas_dir : path
        The folder of :data:`SWEEP_DATA` and of the figure.
    say : callable, optional
        Progress lines.

    Returns
    -------
    list of Path
        The files written (none when the data are missing: the ``hmfreduced sweep`` command of docs/findings.md).
    """
    say = say or _to_stderr
    sw = Path(atlas_dir) / SWEEP_DATA
    ds = _committed(sw, "sweep", say)
    if ds is None:
        return []
    out = style.save_both(maps.plot_hysteresis(ds), Path(atlas_dir) / HYSTERESIS)
    say(f"  atlas: hysteresis figure drawn from {sw}")
    return out


#: the bifurcation diagrams' data (docs/branches, computed by docs/branches/compute.py): (branches, sweep) per column;
#: the weak-coupling sweep is the atlas's
BRANCH_DATA = (("branches_F_Kbar0.1_N100.nc", ("atlas", SWEEP_DATA)),
               ("branches_F_Kbar37.3_N100.nc", ("branches", "sweep_F_Kbar37.3_N100.nc")))
BIFURCATION = "bifurcation"


def _bifurcation_inputs(branch_dir: Path, atlas_dir: Path) -> list:
    folders = {"atlas": Path(atlas_dir), "branches": Path(branch_dir)}
    return [p for b, (where, sw) in BRANCH_DATA for p in (Path(branch_dir) / b, folders[where] / sw)]


def bifurcation_figure(branch_dir, atlas_dir, *, say=None) -> list:
    """The bifurcation diagrams (docs/branches/bifurcation.{png,pdf}) from the committed branches and sweeps.

    The data are recomputed by docs/branches/compute.py; a missing branches file is said and nothing drawn, a missing
    sweep leaves its column without the full model's points.

    Parameters
    ----------
    branch_dir : path
        The folder of the branches files (and of the strong-coupling sweep); the figure is written there.
    atlas_dir : path
        The folder of the atlas's weak-coupling sweep.
    say : callable, optional
        Progress lines (default: printed to stderr).

    Returns
    -------
    list of Path
        The .png and .pdf written, or [] when a branches file is missing.
    """
    import xarray as xr

    say = say or _to_stderr
    files = _bifurcation_inputs(branch_dir, atlas_dir)
    if not all(f.exists() for f in files[::2]):
        say(f"  branches: {', '.join(str(f) for f in files[::2] if not f.exists())} missing; compute with "
            f"docs/branches/compute.py")
        return []
    diagrams = []
    for b, sw in zip(files[::2], files[1::2]):
        with xr.open_dataset(b) as ds:
            ds = ds.load()
        sweep_ds = None
        if sw.exists():
            with xr.open_dataset(sw) as d:
                sweep_ds = d.load()
        diagrams.append((ds, sweep_ds))
    out = Path(branch_dir) / BIFURCATION
    bifurcation.plot_bifurcation(diagrams, out)
    say(f"  branches: bifurcation diagrams drawn from {', '.join(str(f) for f in files if f.exists())}")
    return [out.with_suffix(".png"), out.with_suffix(".pdf")]
DESIGN_DATA = "study.json"
#: the damping-design study's records the main job draws (docs/findings.md (Sect. 14) shows them)
DESIGN_FIGURES = ("fig3A-dissipate-max", "Kbar0.5-dissipate-max", "fig3A-pattern-max", "fig4A-dissipate-max")


def design_figures(design_dir, *, say=None) -> list:
    """The damping-design figures (a designed profile, its predicted and full-model rates), from docs/design's
    committed study; recomputed by ``python bench/design_study.py`` (~30 min on 2 cores), never here.

    Parameters
    ----------
    design_dir : path
        The folder holding ``study.json``; the figures are written beside it.
    say : callable, optional
        Progress lines.

    Returns
    -------
    list of Path
    """
    say = say or _to_stderr
    data = Path(design_dir) / DESIGN_DATA
    if not data.exists():
        say(f"  design: {data} is missing; compute it with `python bench/design_study.py`")
        return []
    records = json.loads(data.read_text())["records"]
    out = []
    for name in DESIGN_FIGURES:
        out += design_plot.draw_design(records[name], Path(design_dir) / f"{name}.png")
    say(f"  design: {len(DESIGN_FIGURES)} figures drawn from {data}")
    return out


def _unless_current(data: Path, outputs: list, draw, say, extra=()) -> list:
    """Run ``draw()`` unless every output exists and a digest of the data files and of the drawing
    code equals the one recorded when they were drawn (``<first output>.digest``)."""

    h = hashlib.sha256()
    for f in [data, *extra, Path(plotting.__file__), Path(maps.__file__), Path(ringdown_plot.__file__),
              Path(style.__file__), style.STYLE]:
        try:
            h.update(Path(f).read_bytes())
        except OSError:
            h.update(b"missing")
    digest = h.hexdigest()
    stamp = Path(outputs[0]).with_suffix(".digest")
    try:
        if all(Path(o).exists() for o in outputs) and stamp.read_text().strip() == digest:
            say(f"  {Path(outputs[0]).stem}: current (drawn from the same data and code)")
            return [Path(o) for o in outputs]
    except OSError:
        pass
    out = draw()
    if data.exists():
        atomic_write_text(stamp, digest + "\n")
    return out
