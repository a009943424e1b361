"""Drawing code of every figure, in one style (``figures.mplstyle`` beside this module).

No physics here: each function draws the panel data that :mod:`hmfreduced.pipeline` computes
(plain dicts, as cached in JSON) and returns the figure with the series it shows, so every number
on a figure is in the files written beside it. Figures:

* Fig. 1 -- phases in the three regimes (the paper's schematic Fig. 1, drawn from simulations): the
  phases against tau, the mean-field phase Theta with its mean motion removed (amplitude A, Eqs. (A1b)
  and (A2)), and the deviations eps_n = theta_n - Theta of five Omega-set oscillators (their spread);
* Fig. 2 -- regime 1a rates w_n^Omega, w_n^Gamma, w_n^F against gamma_n, Eqs. (w1a);
* Figs. 3, 4 -- regimes 1b and 2, normalised rates u_n = 2 w_n / A^2, Eqs. (w1b) and (w2), cases A-C.

Every rate panel has a residual strip under it: (full - closed form) per oscillator relative to the
RMS over the Omega-set of the full values, the measure the validation tables use.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from .._io import atomic_write, finite_tree, json_default  # noqa: E402
from ..studies.compare import tag  # noqa: E402
from . import style  # noqa: E402
from .style import STYLE  # noqa: E402

__all__ = ["STYLE", "FIGURES", "NEEDS", "draw", "outputs", "figure_1", "figure_rates", "figure_normalised", "save"]

TWO_PI = 2 * math.pi
# the closed form drawn as lines and used for the residuals: the paper's printed formulas, as in its figures
LINE_SOURCE = "paper"
RATES = (("w_Omega", r"\Omega", style.RATE_COLORS["Omega"], "o"), ("w_Gamma", r"\Gamma", style.RATE_COLORS["Gamma"], "s"),
         ("w_F", "F", style.RATE_COLORS["F"], "^"))
REGIME_NAMES = {"1a": "regime 1a", "1b": "regime 1b", "2": "regime 2"}
# the panels each figure draws (Fig. 1 takes its three regimes from the panels of Figs. 2, 3A, 4A)
NEEDS = {"fig1": ("fig2", "fig3A", "fig4A"), "fig2": ("fig2",), "fig3": ("fig3A", "fig3B", "fig3C"),
         "fig4": ("fig4A", "fig4B", "fig4C")}
_LETTERS = "abcdefghi"
# the highest value of viridis used for the Omega-set's lines: its last tenth is too pale on white
_VIRIDIS_TOP = 0.85


def _quick_title(panels) -> str:
    """The first line of a quick figure's title (outside the axes): quick output is never the paper's."""
    quick = [p for p in panels if p.get("quick")]
    if not quick:
        return ""
    return f"QUICK MODE (N = {quick[0]['shown']['params']['N']}): not the paper's numbers"


def _suptitle(fig, panels, title: str = "") -> None:
    text = "\n".join(t for t in (_quick_title(panels), title) if t)
    if text:
        fig.suptitle(text)


def _params_label(case: dict, params: dict) -> str:
    """The caption's parameters as mathtext: K or K-bar as the caption quotes it, <gamma>."""
    return ", ".join([rf"$\bar K = {params['Kbar']:g}$" if case.get("Kbar") is not None else rf"$K = {params['K']:g}$",
                      rf"$\langle\gamma\rangle = {params['gamma_mean']:.2g}$"])


def _run_label(params: dict) -> str:
    """The rest of a caption's parameters as mathtext: F, gamma_1, N."""
    return rf"$F = {params['F']:g}$, $\gamma_1 = {params['gamma_1']:g}$, $N = {params['N']}$"


# --------------------------------------------------------------------------- Fig. 1
def _fig1_series(p: dict, regime: str) -> dict:
    """What Fig. 1 draws for one regime: phases against tau, Theta detrended, the deviations eps_n."""
    shown = p["shown"]
    tr = shown["trajectory"]
    t = np.asarray(tr["t"])
    th = np.asarray(tr["theta"])                 # oscillator 1, then five Omega-set oscillators
    Theta = np.asarray(tr["Theta"])
    s = t - t[0]
    # phases against tau (the schematic): each on the 2 pi branch nearest the force at the start
    ph = th - t[0]
    ph -= TWO_PI * np.round(ph[0] / TWO_PI)
    # the mean field's phase with its mean motion removed: oscillation of amplitude A
    dTheta = Theta - np.polyval(np.polyfit(s, Theta, 1), s)
    eps = th[:, 1:] - Theta[:, None]
    eps -= TWO_PI * np.round(eps.mean(axis=0) / TWO_PI)
    A = {src: shown_row(shown, "A")["closed"].get(src) if regime != "1a" else 0.0 for src in shown["sources"]}
    reached = shown["classification"]["full"]["regime"]
    notes = [] if regime != "1a" else ["(d): the Omega-set is locked to the force, A = 0"]
    if reached != regime:
        notes.append(f"the full model reached regime {reached}, not {regime}")
    return {"case": p["shown_case"]["name"], "reached": reached, "tau": t, "theta_minus_tau0": ph,
            "Theta_detrended": dTheta, "eps": eps, "indices": tr["indices"], "gamma": np.asarray(tr["gamma"]), "A": A,
            "notes": notes}


def _fig1_column(fig, gs, j: int, regime: str, p: dict, d: dict) -> list:
    """The three panels of one regime (column j); returns them, top to bottom."""
    s = d["tau"] - d["tau"][0]
    ph, eps, g = d["theta_minus_tau0"], d["eps"], d["gamma"]
    colors = plt.cm.viridis(np.linspace(0.0, _VIRIDIS_TOP, eps.shape[1]))
    column = []
    ax = fig.add_subplot(gs[0, j])
    column.append(ax)
    ax.plot(s, ph[:, 0], "k-", lw=2.0, label="oscillator 1")
    ax.plot(s, s, "--", color="0.45", lw=1.0, label="force")
    for k in range(1, ph.shape[1]):
        ax.plot(s, ph[:, k], color=colors[k - 1], lw=0.8, label=r"$\Omega$-set" if k == 1 else None)
    ax.set_title(f"{REGIME_NAMES[regime]}\n{_params_label(p['shown_case'], p['shown']['params'])}"
                 + ("" if d["reached"] == regime else f" (reached {d['reached']})"))
    style.panel_letter(ax, _LETTERS[j])
    if j == 0:
        ax.set_ylabel(r"$\theta_n - \tau_0$")

    ax = fig.add_subplot(gs[1, j], sharex=column[0])
    column.append(ax)
    ax.plot(s, d["Theta_detrended"], "k-", lw=1.0, label=r"mean-field phase $\Theta$")
    a = d["A"].get(LINE_SOURCE)
    if a:
        for sign in (1, -1):
            ax.axhline(sign * a, color=style.OKABE_ITO["orange"], ls=":", lw=1.2,
                       label=r"$\pm A$ (closed form, paper)" if sign > 0 else None)
    else:
        ax.set_ylim(-1e-3, 1e-3)
    style.panel_letter(ax, _LETTERS[3 + j])
    if j == 0:
        ax.set_ylabel(r"$\Theta - \langle\Theta′\rangle\tau$")

    ax = fig.add_subplot(gs[2, j], sharex=column[0])
    column.append(ax)
    for k in range(eps.shape[1]):
        ax.plot(s, eps[:, k], color=colors[k], lw=0.9, label=rf"$\gamma_n = {g[k + 1]:.3f}$")
    ax.set_xlabel(r"$\tau - \tau_0$")
    style.panel_letter(ax, _LETTERS[6 + j])
    if j == 0:
        ax.set_ylabel(r"$\epsilon_n = \theta_n - \Theta$")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=2, fontsize=6, handlelength=1.2,
              columnspacing=0.8)
    for ax in column[:2]:
        ax.tick_params(labelbottom=False)
    return column


@style.styled
def figure_1(panels: dict):
    """Fig. 1 from the trajectories of the panels fig2 (shown: regime 1a), fig3A (1b) and fig4A (2).

    Parameters
    ----------
    panels : dict
        :func:`hmfreduced.pipeline.panels` data with the keys 'fig2', 'fig3A', 'fig4A'.

    Returns
    -------
    fig : matplotlib.figure.Figure
        Page width (7.0 in): columns regimes 1a, 1b, 2; rows the phases against tau, the mean field's
        oscillation (amplitude A, Eqs. (25) (A1b) and (32) (A2)) and five deviations eps_n.
    series : dict
        Per regime, every number drawn, and 'notes' (the caption's remarks).
    """
    sources = {"1a": panels["fig2"], "1b": panels["fig3A"], "2": panels["fig4A"]}
    fig = style.figure("page", 6.4)
    gs = fig.add_gridspec(3, 3, height_ratios=[1.3, 1, 1])
    series, columns = {}, []
    for j, (regime, p) in enumerate(sources.items()):
        series[regime] = _fig1_series(p, regime)
        columns.append(_fig1_column(fig, gs, j, regime, p, series[regime]))
    h, lab = columns[0][0].get_legend_handles_labels()
    h2, lab2 = columns[1][1].get_legend_handles_labels()        # row 2 of regime 1b: Theta and +-A
    style.legend_below(fig, h + h2, 5)
    _suptitle(fig, sources.values())
    return fig, series


def shown_row(shown: dict, quantity: str) -> dict:
    """The error-budget row of ``quantity`` in a panel's validation data (KeyError if there is none)."""
    for r in shown["rows"]:
        if r["quantity"] == quantity:
            return r
    raise KeyError(f"no row {quantity!r} in panel {shown.get('name')!r}")


# --------------------------------------------------------------------------- rate panels
def _rate_series(shown: dict, scale: float, symbol: str) -> dict:
    """Every number a rate panel draws: the rates over the Omega-set sorted by gamma_n, scaled, and the residuals."""
    per = shown["per_n"]
    g = np.asarray(per["gamma"], dtype=float)[1:]
    order = np.argsort(g, kind="stable")
    series = {"gamma_n": g[order]}

    def omega_set(key):
        return np.asarray(per[key], dtype=float)[1:][order]
    for key, *_ in RATES:
        name = key.replace("w_", f"{symbol}_")
        full = omega_set(f"{key}_full")
        series[f"{name}_full"] = full / scale
        series[f"{name}_full_err"] = omega_set(f"{key}_full_err") / scale
        series[f"{name}_reduced"] = omega_set(f"{key}_reduced_two_body") / scale
        for src in map(tag, shown["sources"]):
            series[f"{name}_{src}"] = omega_set(f"{key}_{src}") / scale
        rms = float(np.sqrt(np.mean(full ** 2)))
        line = omega_set(f"{key}_{LINE_SOURCE}")
        series[f"resid_{key[2:]}_{LINE_SOURCE}"] = (full - line) / rms if rms > 0 else np.full_like(full, np.nan)
    return series


def _rates_axes(fig, cell, shown: dict, *, scale: float, ylabel: str, symbol: str, labels: bool = True):
    """A rate panel with its residual strip in ``cell`` (a GridSpec cell); returns (ax, strip, series)."""
    sub = cell.subgridspec(2, 1, height_ratios=[3, 1], hspace=0.0)
    ax = fig.add_subplot(sub[0])
    strip = fig.add_subplot(sub[1], sharex=ax)
    series = _rate_series(shown, scale, symbol)
    g = series["gamma_n"]
    for key, sym, color, marker in RATES:
        name = key.replace("w_", f"{symbol}_")
        ax.plot(g, series[f"{name}_{LINE_SOURCE}"], "-", color=color, lw=1.1)
        ax.plot(g, series[f"{name}_full"], marker, color=color, ms=3.0, ls="none")
        ax.plot(g, series[f"{name}_reduced"], marker, color=color, ms=5.0, mfc="none", mew=0.6, ls="none")
        strip.plot(g, series[f"resid_{key[2:]}_{LINE_SOURCE}"], marker, color=color, ms=2.4, ls="none")
    ax.axhline(0, color="0.75", lw=0.6, zorder=0)
    strip.axhline(0, color="0.75", lw=0.6, zorder=0)
    if labels:
        ax.set_ylabel(ylabel)
        strip.set_ylabel("full − paper\n[% of rms]", fontsize=6.5)
    style.percent_axis(strip.yaxis)
    strip.set_xlabel(r"$\gamma_n$")
    ax.tick_params(labelbottom=False)
    lim = np.nanmax(np.abs(np.concatenate([series[f"resid_{k[2:]}_{LINE_SOURCE}"] for k, *_ in RATES])))
    if np.isfinite(lim) and lim > 0:
        strip.set_ylim(-1.25 * lim, 1.25 * lim)
    return ax, strip, series


def _rate_legend(fig, symbol: str, ncol: int) -> None:
    """One legend for the figure, under every panel (off the data)."""
    handles = [Line2D([], [], color=color, marker=marker, ms=3.5, lw=1.1, label=rf"${symbol}_n^{{{sym}}}$")
               for key, sym, color, marker in RATES]
    handles += [Line2D([], [], color="0.3", lw=1.1, label="closed form (paper)"),
                Line2D([], [], color="0.3", marker="o", ls="none", ms=3.0, label="full model"),
                Line2D([], [], color="0.3", marker="o", ls="none", ms=5.0, mfc="none", mew=0.6,
                       label="reduced model (first order)")]
    style.legend_below(fig, handles, ncol)


def _substitution_note(p: dict) -> str:
    cap = p["caption"]
    reached = cap["classification"]["full"]["regime"]
    return (f"The caption's parameters (Kbar = {cap['params']['Kbar']:g}, <gamma> = {cap['params']['gamma_mean']:.2g}) "
            f"reach regime {reached}, not {p['regime']}: (reg1a) needs <gamma> < k = Kbar/(N-1); drawn at "
            f"Kbar = {p['shown']['params']['Kbar']:g}, <gamma> = {p['shown']['params']['gamma_mean']:.2g}.")


@style.styled
def figure_rates(panel: dict):
    """Fig. 2: the rates of regime 1a against gamma_n (Eqs. (36) (w1a)), with the residual strip.

    Parameters
    ----------
    panel : dict
        The panel 'fig2' of :func:`hmfreduced.pipeline.panels`.

    Returns
    -------
    fig : matplotlib.figure.Figure
        Column width (3.4 in).
    data : dict
        'panel', 'series' (every number drawn) and 'notes' (the caption's remarks: a substitution of the
        caption's parameters is said there, not in the axes).
    """
    shown = panel["shown"]
    fig = style.figure("column", 3.9)
    gs = fig.add_gridspec(1, 1)
    ax, strip, series = _rates_axes(fig, gs[0], shown, scale=1.0, ylabel=r"$w_n$", symbol="w")
    ax.set_title(f"{REGIME_NAMES[panel['regime']]}: {_params_label(panel['shown_case'], shown['params'])}\n"
                 f"{_run_label(shown['params'])}")
    _rate_legend(fig, "w", 2)
    _suptitle(fig, [panel])
    notes = [_substitution_note(panel)] if panel["substituted"] else []
    return fig, {"panel": panel, "series": series, "notes": notes}


@style.styled
def figure_normalised(panels: dict, names: tuple):
    """Figs. 3, 4: u_n = 2 w_n / A^2 (A from the paper's closed form) against gamma_n, one panel per case.

    Parameters
    ----------
    panels : dict
        :func:`hmfreduced.pipeline.panels` data with the keys ``names``.
    names : tuple of str
        The cases A, B, C of the figure ('fig3A', ... or 'fig4A', ...).

    Returns
    -------
    fig : matplotlib.figure.Figure
        Page width (7.0 in), the cases side by side: Eqs. (38) (w1b) or (40) (w2) with Eq. (25) (A1b) or (32) (A2).
    data : dict
        Per case: 'panel', 'series', 'A', 'A_source' and 'notes'.
    """
    fig = style.figure("page", 3.5)
    gs = fig.add_gridspec(1, len(names))
    data = {}
    for i, name in enumerate(names):
        p = panels[name]
        shown = p["shown"]
        A = shown_row(shown, "A")["closed"][LINE_SOURCE]
        ax, strip, series = _rates_axes(fig, gs[i], shown, scale=A * A / 2, ylabel=r"$u_n = 2w_n/A^2$", symbol="u",
                                        labels=i == 0)
        reached = shown["classification"]["full"]["regime"]
        title = f"({_LETTERS[i]}) case {name[-1]}: {_params_label(p['shown_case'], shown['params'])}"
        notes = []
        if reached != p["regime"]:
            title += f"\n(full model: regime {reached})"
            notes.append(f"the full model reached regime {reached}, not {p['regime']}")
        ax.set_title(title, loc="left")
        data[name] = {"panel": p, "series": series, "A": A, "A_source": LINE_SOURCE, "notes": notes}
    _rate_legend(fig, "u", 6)
    first = panels[names[0]]
    _suptitle(fig, [panels[n] for n in names], f"{REGIME_NAMES[first['regime']]}, $F = {first['shown']['params']['F']:g}$, "
              f"$N = {first['shown']['params']['N']}$")
    return fig, data


# --------------------------------------------------------------------------- output
def _csv_text(columns: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = list(columns)
    w.writerow(names)
    for r in zip(*[np.asarray(columns[n], dtype=float).ravel() for n in names]):
        w.writerow(["" if not math.isfinite(v) else f"{v:.10g}" for v in r])
    return buf.getvalue()


def save(fig, outdir, stem: str, data: dict, tables: dict | None = None, *, quick: bool = False,
         inputs: str | None = None) -> list[Path]:
    """Write ``stem``.png/.pdf, the data as ``stem``.json (with "quick": whether it is quick-mode
    output, and "inputs": a digest of what it was drawn from) and each table as ``name``.csv, every
    file atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    outdir : path
        The folder written to.
    stem : str
        The figure's file name without suffix.
    data : dict
        The figure's data (made JSON-ready with non-finite numbers as None).
    tables : dict, optional
        Table name -> columns (name -> array), each written as a CSV file.
    quick : bool
        Recorded in the JSON: quick-mode output.
    inputs : str, optional
        Recorded in the JSON: the digest of the figure's inputs.

    Returns
    -------
    list of Path
        The PNG, PDF, JSON and CSV files written.
    """
    outdir = Path(outdir)
    paths = []
    paths += style.save_both(fig, outdir / stem)
    text = json.dumps(finite_tree({"quick": quick, "inputs": inputs, **data}), default=json_default, indent=1,
                      allow_nan=False)
    p = outdir / f"{stem}.json"
    atomic_write(p, lambda fh: fh.write(text.encode()))
    paths.append(p)
    for name, columns in (tables or {}).items():
        p = outdir / f"{name}.csv"
        text_csv = _csv_text(columns)
        atomic_write(p, lambda fh, t=text_csv: fh.write(t.encode()))
        paths.append(p)
    return paths


def _draw_fig1(panels, outdir, **kw):
    fig, series = figure_1(panels)
    return save(fig, outdir, "fig1", series, **kw)


def _draw_fig2(panels, outdir, **kw):
    fig, data = figure_rates(panels["fig2"])
    return save(fig, outdir, "fig2", data, {"fig2": data["series"]}, **kw)


def _draw_normalised(stem):
    def draw_it(panels, outdir, **kw):
        fig, data = figure_normalised(panels, NEEDS[stem])
        return save(fig, outdir, stem, data, {f"{stem}_{n[-1]}": d["series"] for n, d in data.items()}, **kw)
    return draw_it


FIGURES = {"fig1": _draw_fig1, "fig2": _draw_fig2, "fig3": _draw_normalised("fig3"), "fig4": _draw_normalised("fig4")}


def outputs(stem: str) -> list[str]:
    """Names of the files :func:`draw` writes for ``stem``.

    Parameters
    ----------
    stem : str
        The figure, "fig1" .. "fig4".

    Returns
    -------
    list of str
        The file names (PNG, PDF, JSON and the CSV tables).
    """
    tables = {"fig2": ["fig2"], "fig3": [f"fig3_{c}" for c in "ABC"], "fig4": [f"fig4_{c}" for c in "ABC"]}
    return [f"{stem}.{ext}" for ext in ("png", "pdf", "json")] + [f"{t}.csv" for t in tables.get(stem, [])]


def draw(stem: str, panels: dict, outdir, *, inputs: str | None = None) -> list[Path]:
    """Draw figure ``stem`` ("fig1" .. "fig4") from ``panels`` (:func:`hmfreduced.pipeline.panels` data)
    into ``outdir``; returns the files written (PNG, PDF, JSON and CSV tables). ``inputs`` is recorded
    in the JSON (the pipeline's digest of the data and code, to skip redrawing a current figure).

    Parameters
    ----------
    stem : str
        The figure, a key of :data:`FIGURES` (else ValueError).
    panels : dict
        Panel name -> data, holding at least the panels of ``NEEDS[stem]``.
    outdir : path
        The folder written to.
    inputs : str, optional
        The digest recorded in the JSON.

    Returns
    -------
    list of Path
        The files written.
    """
    if stem not in FIGURES:
        raise ValueError(f"unknown figure {stem!r}; known: {', '.join(FIGURES)}")
    quick = any(panels[n].get("quick") for n in NEEDS[stem])
    return FIGURES[stem](panels, outdir, quick=quick, inputs=inputs)
