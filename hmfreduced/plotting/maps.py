"""Maps of an atlas and the hysteresis of a sweep: regime map, validity map, hysteresis figure.

Drawn from the labelled data (:func:`hmfreduced.studies.atlas.atlas`, :func:`hmfreduced.studies.sweep.sweep`), never
recomputed here; the analytic boundaries are the contours ratio = threshold of :func:`hmfreduced.harmonic.conditions`.
"""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.lines as mlines  # noqa: E402
import matplotlib.patches as mpatches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .. import harmonic  # noqa: E402
from ..params import Params  # noqa: E402
from ..studies.axes import is_log, point_params  # noqa: E402
from ..studies.refine import filled  # noqa: E402
from ..studies.store import STATUS_FAILED, STATUS_NOT_RUN  # noqa: E402
from ..studies.sweep import hysteresis  # noqa: E402
from .style import save_figure  # noqa: E402

__all__ = ["plot_regime_map", "plot_validity_map", "plot_hysteresis", "REGIME_COLORS", "BOUNDARY_LINES"]

REGIME_COLORS = {"1a": "#1b9e77", "1b": "#7570b3", "2": "#d95f02", "other": "#e7298a", "failed": "#444444",
                 "": "#ffffff"}
# the analytic boundaries drawn: (regime, condition, line style, label)
BOUNDARY_LINES = (
    ("1a", "<gamma>/k", "-", "(reg1a) <gamma> = k"),
    ("1a", "Gamma/F", "--", "F = Gamma"),
    ("1b", "Kbar/F", ":", "(reg1) F = 10 Kbar"),
    ("1b", "gamma1/F", "-.", "(reg1) F = 10 gamma_1"),
    ("1b", "k/<gamma>", (0, (5, 1, 1, 1)), "(reg1b) k = <gamma>/10"),
    ("2", "F/Kbar", (0, (3, 1, 1, 1, 1, 1)), "regime 2: F = Kbar/10"),
    ("2", "F/gamma1", (0, (3, 3)), "regime 2: F = gamma_1/10"),
)


def _edges(v, log):
    v = np.asarray(v, float)
    if v.size == 1:
        return np.array([v[0] / 1.5, v[0] * 1.5]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    if log:
        lv = np.log(v)
        m = (lv[1:] + lv[:-1]) / 2
        return np.exp(np.concatenate([[2 * lv[0] - m[0]], m, [2 * lv[-1] - m[-1]]]))
    m = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - m[0]], m, [2 * v[-1] - m[-1]]])


def _boundary_curves(ax, ds, n_fine: int = 48):
    """Draw the analytic boundaries: contours ratio = threshold of harmonic.conditions on a fine grid."""
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = bool(ds.attrs["x_log"]), bool(ds.attrs["y_log"])
    base = Params.from_dict(json.loads(ds.attrs["base_params"]))
    xv, yv = np.asarray(ds[xn].values, float), np.asarray(ds[yn].values, float)
    fx = np.geomspace(xv[0], xv[-1], n_fine) if xl else np.linspace(xv[0], xv[-1], n_fine)
    fy = np.geomspace(yv[0], yv[-1], n_fine) if yl else np.linspace(yv[0], yv[-1], n_fine)
    if "N" in (xn, yn):
        return []
    want = {(r, c) for r, c, _, _ in BOUNDARY_LINES}
    Z = {k: np.full((fy.size, fx.size), np.nan) for k in want}
    for j, yy in enumerate(fy):
        for i, xx in enumerate(fx):
            p = point_params(base, **{xn: xx, yn: yy})
            for reg in {r for r, _ in want}:
                cs = harmonic.conditions(p, reg)
                for (r, c) in want:
                    if r == reg and c in cs:
                        Z[(r, c)][j, i] = cs[c]["ratio"] / cs[c]["threshold"]
    handles = []
    for r, c, ls, label in BOUNDARY_LINES:
        z = Z[(r, c)]
        if not np.all(np.isfinite(z)) or np.nanmin(z) >= 1 or np.nanmax(z) <= 1:
            continue  # constant or not crossing the plane
        ax.contour(fx, fy, np.log(z), levels=[0.0], colors="k", linestyles=[ls], linewidths=1.2)
        handles.append(mlines.Line2D([], [], color="k", linestyle=ls, label=label))
    return handles


def _setup_axes(ax, ds):
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    if ds.attrs["x_log"]:
        ax.set_xscale("log")
    if ds.attrs["y_log"]:
        ax.set_yscale("log")
    ax.set_xlabel(xn)
    ax.set_ylabel(yn)


def plot_regime_map(ds, path=None, *, boundaries: bool = True):
    """Regime map: each cell split into one strip per start (left to right in the order of ``start``),
    coloured by the regime reached; hatched where the starts reach different regimes; the analytic
    boundaries of :data:`BOUNDARY_LINES` as lines. Returns the figure (saved to ``path`` if given). A refined atlas
    is drawn on its finest grid, the points never run with the nearest point's values (:func:`studies.refine.filled`).

    Parameters
    ----------
    ds : xarray.Dataset
        An atlas.
    path : path, optional
    boundaries : bool
        Draw the analytic boundaries.

    Returns
    -------
    matplotlib.figure.Figure
    """

    ds = filled(ds)
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = bool(ds.attrs["x_log"]), bool(ds.attrs["y_log"])
    xe, ye = _edges(ds[xn].values, xl), _edges(ds[yn].values, yl)
    starts = [str(s) for s in ds["start"].values]
    reg = np.asarray(ds["regime"].values, dtype=object)
    st = np.asarray(ds["status"].values)
    fig, ax = plt.subplots(figsize=(8.5, 6.0))
    ns = len(starts)
    for j in range(ye.size - 1):
        for i in range(xe.size - 1):
            x0, x1 = xe[i], xe[i + 1]
            for s in range(ns):
                if xl:
                    a = np.exp(np.log(x0) + (np.log(x1) - np.log(x0)) * s / ns)
                    b = np.exp(np.log(x0) + (np.log(x1) - np.log(x0)) * (s + 1) / ns)
                else:
                    a, b = x0 + (x1 - x0) * s / ns, x0 + (x1 - x0) * (s + 1) / ns
                r = str(reg[j, i, s]) if st[j, i, s] != STATUS_NOT_RUN else ""
                ax.add_patch(mpatches.Rectangle((a, ye[j]), b - a, ye[j + 1] - ye[j], facecolor=REGIME_COLORS.get(r, "w"),
                                                edgecolor="none"))
            if int(ds["coexist"].values[j, i]) == 1:
                ax.add_patch(mpatches.Rectangle((x0, ye[j]), x1 - x0, ye[j + 1] - ye[j], facecolor="none",
                                                edgecolor="k", hatch="///", linewidth=0.8))
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    _setup_axes(ax, ds)
    handles = [mpatches.Patch(color=REGIME_COLORS[r], label=f"regime {r}" if r != "other" else "other (mixed / "
                              "not stationary)") for r in ("1a", "1b", "2", "other")]
    if np.any(st == STATUS_FAILED):
        handles.append(mpatches.Patch(color=REGIME_COLORS["failed"], label="failed"))
    handles.append(mpatches.Patch(facecolor="none", edgecolor="k", hatch="///", label="states coexist"))
    if boundaries:
        handles += _boundary_curves(ax, ds)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    p = json.loads(ds.attrs["base_params"])
    ax.set_title(f"Numerical regime, N = {p['N']}, <gamma> = {p['gamma_mean']:.3g}, gamma_1 = {p['gamma_1']:.3g}\n"
                 f"strips per cell, left to right: {', '.join(starts)}", fontsize=9)
    fig.tight_layout()
    if path is not None:
        _save_fig(fig, path)
    return fig


def _omega_set_error(ds, source):
    e = [np.abs(np.asarray(ds[f"err_wn_{k}"].sel(source=source).values)) for k in ("Omega", "Gamma", "F")]
    return np.max(np.stack(e), axis=0)


def plot_validity_map(ds, path=None, *, start: str = "rest"):
    """Validity map: the closed forms' error for w_1^Omega and the Omega-set rates (max over w_n^Omega,
    w_n^Gamma, w_n^F of the RMS error) of the regime reached from ``start``, per source (rows),
    in filled bands bounded at 0.1 %, 1 %, 10 % and 100 %; the regime reached is written in each cell (of the given
    grid, for a refined atlas: drawn on its finest grid as :func:`plot_regime_map` is).

    Parameters
    ----------
    ds : xarray.Dataset
        An atlas.
    path : path, optional
    start : str
        The start whose regime and errors are drawn.

    Returns
    -------
    matplotlib.figure.Figure
    """

    level = np.asarray(ds["level"].values) if "level" in ds else None
    ds = filled(ds)
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = bool(ds.attrs["x_log"]), bool(ds.attrs["y_log"])
    xv, yv = np.asarray(ds[xn].values, float), np.asarray(ds[yn].values, float)
    xe, ye = _edges(xv, xl), _edges(yv, yl)
    sources = [str(s) for s in ds["source"].values]
    sel = ds.sel(start=start)
    bounds = [-6, -3, -2, -1, 0, 3]
    cmap = mcolors.ListedColormap(["#1a9850", "#91cf60", "#fee08b", "#fc8d59", "#d73027"])
    norm = mcolors.BoundaryNorm(bounds, cmap.N)
    fig, axes = plt.subplots(len(sources), 2, figsize=(11, 4.2 * len(sources)), squeeze=False)
    reg = np.asarray(sel["regime"].values, dtype=object)
    for r, src in enumerate(sources):
        for c, (title, err) in enumerate((("w_1^Omega", np.abs(np.asarray(sel["err_w1_Omega"].sel(source=src).values))),
                                          ("Omega-set rates (max of the RMS errors of w_n^Omega, w_n^Gamma, w_n^F)",
                                           _omega_set_error(sel, src)))):
            ax = axes[r, c]
            le = np.log10(np.clip(err, 1e-6, 1e3))
            m = ax.pcolormesh(xe, ye, np.ma.masked_invalid(le), cmap=cmap, norm=norm)
            ax.set_facecolor("#cccccc")
            for j, i in zip(*np.nonzero(np.ones(reg.shape, bool) if level is None else level == 0)):
                ax.text(xv[i], yv[j], str(reg[j, i]), ha="center", va="center", fontsize=6)
            _setup_axes(ax, ds)
            ax.set_title(f"{src} closed forms:\n{title}", fontsize=8)
            cb = fig.colorbar(m, ax=ax, ticks=bounds)
            cb.ax.set_yticklabels(["1e-6", "0.1 %", "1 %", "10 %", "100 %", ">"])
    fig.suptitle(f"|relative error| of the closed forms of the regime reached from {start} "
                 f"(grey: 'other', no closed form)", fontsize=9)
    fig.tight_layout()
    if path is not None:
        _save_fig(fig, path)
    return fig


def plot_hysteresis(ds, path=None):
    """Hysteresis of a sweep Dataset: Omega-set frequency, oscillator 1's frequency and w_1^Omega against
    the swept parameter, up and down, with the hysteresis loops shaded between their located edges and the located
    switching points marked (dotted).

    Parameters
    ----------
    ds : xarray.Dataset
        :func:`hmfreduced.studies.sweep.sweep`'s Dataset.
    path : path, optional

    Returns
    -------
    matplotlib.figure.Figure
    """

    axis = ds.attrs["sweep_axis"]
    x = np.asarray(ds[axis].values, float)
    h = hysteresis(ds)
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 8.0), sharex=True)
    style = {"up": dict(marker="^", color="#d95f02", linestyle="-"), "down": dict(marker="v", color="#7570b3",
                                                                                  linestyle="--")}
    for d in ds["direction"].values:
        d = str(d)
        s = ds.sel(direction=d)
        for ax, var, lab in zip(axes, ("frequency_omega", "frequency_1", "w1_Omega"),
                                ("Omega-set frequency", "oscillator 1's frequency", "w_1^Omega")):
            ax.plot(x, np.asarray(s[var].values), label=d, markersize=4, **style.get(d, {}))
            ax.set_ylabel(lab)
    located = [sw["at"] for d in h["switches"].values() for sw in d]
    for ax in axes:
        for lp in h["loops"]:      # bounded by the located switching points (studies.sweep.hysteresis)
            ax.axvspan(lp["from"], lp["to"], color="0.85", zorder=0)
        for at in located:
            ax.axvline(at, color="0.4", linestyle=":", linewidth=0.8, zorder=1)
    if is_log(x):
        axes[-1].set_xscale("log")
    axes[-1].set_xlabel(axis)
    axes[0].legend(title="sweep direction", fontsize=8)
    p = json.loads(ds.attrs["base_params"])
    fixed = json.loads(ds.attrs.get("fixed", "{}"))
    fx = ", ".join(f"{k} = {v:.3g}" for k, v in fixed.items()) or f"Kbar = {p['Kbar']:.3g}"
    axes[0].set_title(f"Quasi-static sweep along {axis}: N = {p['N']}, {fx}, gamma_1 = {p['gamma_1']:.3g}, "
                      f"<gamma> = {p['gamma_mean']:.3g}\n(grey: hysteresis, up and down in different states; dotted: located "
                      f"switching points)",
                      fontsize=9)
    fig.tight_layout()
    if path is not None:
        _save_fig(fig, path)
    return fig


def _save_fig(fig, path):
    save_figure(fig, path, dpi=150)
