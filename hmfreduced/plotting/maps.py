"""Maps of an atlas and the hysteresis of a sweep: regime map, validity map, hysteresis figure.

Drawn from the labelled data (:func:`hmfreduced.studies.atlas.atlas`, :func:`hmfreduced.studies.sweep.sweep`), never
recomputed here, in the package's style (:mod:`.style`); the analytic boundaries are the contours ratio = threshold of
:func:`hmfreduced.harmonic.conditions`: Eqs. (17) (reg1), (20) (reg1a), (23) (reg1b) and the limit (29) of regime 2.
An axis is drawn logarithmic when the data say it is log-spaced (:func:`hmfreduced.studies.axes.axis_is_log`: the
axis specification's ``:log``, at any number of points).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.lines as mlines  # noqa: E402
import matplotlib.patches as mpatches  # noqa: E402
import numpy as np  # noqa: E402

from .. import harmonic  # noqa: E402
from ..studies.axes import axis_is_log, point_params  # noqa: E402
from ..studies.record import dataset_base  # noqa: E402
from ..studies.refine import filled  # noqa: E402
from ..studies.store import STATUS_FAILED, STATUS_NOT_RUN  # noqa: E402
from ..studies.sweep import hysteresis  # noqa: E402
from . import style  # noqa: E402

__all__ = ["plot_regime_map", "plot_validity_map", "plot_hysteresis", "REGIME_COLORS", "BOUNDARY_LINES",
           "ERROR_BOUNDS"]

REGIME_COLORS = style.REGIME_COLORS
# the analytic boundaries drawn: (regime, condition of harmonic.conditions, line style, label)
BOUNDARY_LINES = (
    ("1a", "<gamma>/k", "-", r"Eq. (20): $\langle\gamma\rangle = k$"),
    ("1a", "Gamma/F", "--", r"$F = \Gamma$"),
    ("1b", "Kbar/F", ":", r"Eq. (17): $F = 10\,\bar K$"),
    ("1b", "gamma1/F", "-.", r"Eq. (17): $F = 10\,\gamma_1$"),
    ("1b", "k/<gamma>", (0, (5, 1, 1, 1)), r"Eq. (23): $k = \langle\gamma\rangle/10$"),
    ("2", "F/Kbar", (0, (3, 1, 1, 1, 1, 1)), r"Eq. (29): $F = \bar K/10$"),
    ("2", "F/gamma1", (0, (3, 3)), r"Eq. (29): $F = \gamma_1/10$"),
)
#: the bands of the validity map: log10 of ``|relative error|`` (errors below 1e-6 are drawn in the lowest band)
ERROR_BOUNDS = (-6, -3, -2, -1, 0)
# a cell label is written in white on the darkest bands of the colour map (the two lowest), else in black
_DARK_BANDS = 2
# the analytic boundaries are contoured on a grid of this many points per axis
_FINE = 48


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


def _logs(ds) -> tuple[bool, bool]:
    return axis_is_log(ds, ds.attrs["x_axis"]), axis_is_log(ds, ds.attrs["y_axis"])


def _boundary_curves(ax, ds):
    """Draw the analytic boundaries: contours ratio = threshold of harmonic.conditions on a fine grid."""
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = _logs(ds)
    base = dataset_base(ds)
    xv, yv = np.asarray(ds[xn].values, float), np.asarray(ds[yn].values, float)
    fx = np.geomspace(xv[0], xv[-1], _FINE) if xl else np.linspace(xv[0], xv[-1], _FINE)
    fy = np.geomspace(yv[0], yv[-1], _FINE) if yl else np.linspace(yv[0], yv[-1], _FINE)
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
        ax.contour(fx, fy, np.log(z), levels=[0.0], colors="k", linestyles=[ls], linewidths=1.0)
        handles.append(mlines.Line2D([], [], color="k", linestyle=ls, lw=1.0, label=label))
    return handles


def _setup_axes(ax, ds, *, xlabel: bool = True, ylabel: bool = True):
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = _logs(ds)
    if xl:
        ax.set_xscale("log")
    if yl:
        ax.set_yscale("log")
    if xlabel:
        ax.set_xlabel(style.axis_label(xn))
    if ylabel:
        ax.set_ylabel(style.axis_label(yn))


def _params_title(ds) -> str:
    """The base parameters that are not axes of the map (an axis's base value is not what the map shows)."""
    p = dataset_base(ds)
    axes = {ds.attrs["x_axis"], ds.attrs["y_axis"]}
    if "K" in axes:
        axes.add("Kbar")
    parts = [("N", rf"$N = {p.N}$"), ("Kbar", rf"$\bar K = {p.Kbar:.3g}$"), ("F", rf"$F = {p.F:.3g}$"),
             ("gamma_mean", rf"$\langle\gamma\rangle = {p.gamma_mean:.3g}$"),
             ("sigma_gamma", rf"$\sigma_\gamma = {p.sigma_gamma:.2g}$"), ("gamma1", rf"$\gamma_1 = {p.gamma1:.3g}$")]
    return ", ".join(text for name, text in parts if name not in axes)


def _strip(x0, x1, s, ns, log):
    """The s-th of ns equal strips of the cell [x0, x1] (equal on the drawn scale)."""
    if log:
        lo, hi = np.log(x0), np.log(x1)
        return np.exp(lo + (hi - lo) * s / ns), np.exp(lo + (hi - lo) * (s + 1) / ns)
    return x0 + (x1 - x0) * s / ns, x0 + (x1 - x0) * (s + 1) / ns


def _regime_cells(ax, ds, xe, ye, xl) -> None:
    reg = np.asarray(ds["regime"].values, dtype=object)
    st = np.asarray(ds["status"].values)
    ns = ds.sizes["start"]
    for j in range(ye.size - 1):
        for i in range(xe.size - 1):
            for s in range(ns):
                a, b = _strip(xe[i], xe[i + 1], s, ns, xl)
                r = str(reg[j, i, s]) if st[j, i, s] != STATUS_NOT_RUN else ""
                ax.add_patch(mpatches.Rectangle((a, ye[j]), b - a, ye[j + 1] - ye[j], facecolor=REGIME_COLORS.get(r, "w"),
                                                edgecolor="none"))
            if int(ds["coexist"].values[j, i]) == 1:
                ax.add_patch(mpatches.Rectangle((xe[i], ye[j]), xe[i + 1] - xe[i], ye[j + 1] - ye[j], facecolor="none",
                                                edgecolor="k", hatch="///", linewidth=0.6))


@style.styled
def plot_regime_map(ds, path=None, *, boundaries: bool = True):
    """Regime map: each cell split into one strip per start, coloured by the regime reached.

    Parameters
    ----------
    ds : xarray.Dataset
        An atlas (:func:`hmfreduced.studies.atlas.atlas`).
    path : path, optional
        Where to save the figure (format from the suffix; :func:`.style.save_figure`); it is then closed.
    boundaries : bool
        Draw the analytic boundaries of :data:`BOUNDARY_LINES`.

    Returns
    -------
    matplotlib.figure.Figure
        Page width; strips left to right in the order of ``start``, hatched where the starts reach different
        regimes; the legend right of the map. A refined atlas is drawn on its finest grid, the points never run with
        the nearest point's values (:func:`hmfreduced.studies.refine.filled`).
    """
    ds = filled(ds)
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = _logs(ds)
    xe, ye = _edges(ds[xn].values, xl), _edges(ds[yn].values, yl)
    starts = [str(s) for s in ds["start"].values]
    fig = style.figure("page", 4.4)
    ax = fig.add_subplot()
    _regime_cells(ax, ds, xe, ye, xl)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    _setup_axes(ax, ds)
    handles = [mpatches.Patch(color=REGIME_COLORS[r], label=f"regime {r}" if r != "other" else "other (mixed or "
                              "not stationary)") for r in ("1a", "1b", "2", "other")]
    if np.any(np.asarray(ds["status"].values) == STATUS_FAILED):
        handles.append(mpatches.Patch(color=REGIME_COLORS["failed"], label="failed"))
    handles.append(mpatches.Patch(facecolor="none", edgecolor="k", hatch="///", label="states coexist"))
    if boundaries:
        handles += _boundary_curves(ax, ds)
    style.legend_right(fig, handles)
    ax.set_title(f"regime reached: {_params_title(ds)}\nstrips of a cell, left to right: {', '.join(starts)}")
    if path is not None:
        style.save_figure(fig, path)
    return fig


def _omega_set_error(ds, source):
    e = [np.abs(np.asarray(ds[f"err_wn_{k}"].sel(source=source).values)) for k in ("Omega", "Gamma", "F")]
    return np.max(np.stack(e), axis=0)


def _error_panel(ax, ds, xe, ye, err, reg, norm, cmap, level=None):
    """One validity panel: the error bands, hatched where no closed form applies, the regime in each cell (of the
    given grid: ``level`` 0 of a refined atlas)."""
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xv, yv = np.asarray(ds[xn].values, float), np.asarray(ds[yn].values, float)
    le = np.log10(np.clip(err, 10.0 ** ERROR_BOUNDS[0], None))
    ax.add_patch(mpatches.Rectangle((xe[0], ye[0]), xe[-1] - xe[0], ye[-1] - ye[0], facecolor="white",
                                    edgecolor="0.6", hatch="xxx", linewidth=0, zorder=0))
    m = ax.pcolormesh(xe, ye, np.ma.masked_invalid(le), cmap=cmap, norm=norm, zorder=1)
    band = np.digitize(le, ERROR_BOUNDS)
    for j, i in zip(*np.nonzero(np.ones(reg.shape, bool) if level is None else level == 0)):
        dark = np.isfinite(le[j, i]) and band[j, i] <= _DARK_BANDS
        ax.text(xv[i], yv[j], str(reg[j, i]), ha="center", va="center", fontsize=5.5,
                color="white" if dark else "black", gid=style.CELL_LABEL, zorder=2)
    return m


@style.styled
def plot_validity_map(ds, path=None, *, start: str = "rest"):
    """Validity map: the closed forms' ``|relative error|`` in the regime reached from ``start``, per source (rows).

    Parameters
    ----------
    ds : xarray.Dataset
        An atlas (:func:`hmfreduced.studies.atlas.atlas`).
    path : path, optional
        Where to save the figure (format from the suffix); it is then closed.
    start : str
        The start whose regime and errors are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        Page width; columns: w_1^Omega, and the Omega-set rates (max over w_n^Omega, w_n^Gamma, w_n^F of the RMS
        error); bands bounded at 1e-6, 1e-3, 1e-2, 0.1 and 1 (:data:`ERROR_BOUNDS`) in cividis; the regime reached
        written in each cell (of the given grid, for a refined atlas drawn on its finest grid as
        :func:`plot_regime_map` is); hatched: no closed form ('other').
    """
    level = np.asarray(ds["level"].values) if "level" in ds else None
    ds = filled(ds)
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    xl, yl = _logs(ds)
    xe, ye = _edges(ds[xn].values, xl), _edges(ds[yn].values, yl)
    sources = [str(s) for s in ds["source"].values]
    sel = ds.sel(start=start)
    cmap = matplotlib.colormaps[style.ERROR_CMAP].resampled(len(ERROR_BOUNDS))
    norm = mcolors.BoundaryNorm(ERROR_BOUNDS, len(ERROR_BOUNDS), extend="max")
    fig = style.figure("page", min(style.MAX_HEIGHT, 0.6 + 2.5 * len(sources)))
    axes = fig.subplots(len(sources), 2, squeeze=False, sharex=True, sharey=True)
    reg = np.asarray(sel["regime"].values, dtype=object)
    titles = (r"$w_1^\Omega$", r"$\Omega$-set rates")
    for r, src in enumerate(sources):
        errs = (np.abs(np.asarray(sel["err_w1_Omega"].sel(source=src).values)), _omega_set_error(sel, src))
        for c, (title, err) in enumerate(zip(titles, errs)):
            ax = axes[r, c]
            m = _error_panel(ax, ds, xe, ye, err, reg, norm, cmap, level)
            _setup_axes(ax, ds, xlabel=r == len(sources) - 1, ylabel=c == 0)
            ax.set_title(f"{src} closed forms: {title}")
    cb = fig.colorbar(m, ax=axes, ticks=ERROR_BOUNDS, extend="max", label="|relative error|")
    cb.ax.set_yticklabels([rf"$10^{{{b}}}$" if b else "1" for b in ERROR_BOUNDS])
    fig.suptitle(f"closed forms against the full model, regime reached from {start}: {_params_title(ds)}\n"
                 r"$\Omega$-set rates: the largest of the RMS errors of $w_n^\Omega$, $w_n^\Gamma$, $w_n^F$; "
                 "cells: the regime reached; hatched: 'other', no closed form")
    if path is not None:
        style.save_figure(fig, path)
    return fig



SWEEP_STYLE = {"up": dict(marker="^", color=style.OKABE_ITO["vermillion"], linestyle="-"),
               "down": dict(marker="v", color=style.OKABE_ITO["blue"], linestyle="--")}
SWEEP_ROWS = ("frequency_omega", "frequency_1", "w1_Omega")


@style.styled
def plot_hysteresis(ds, path=None):
    """Hysteresis of a sweep: the Omega-set's and oscillator 1's mean frequencies and w_1^Omega, up and down.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep (:func:`hmfreduced.studies.sweep.sweep`).
    path : path, optional
        Where to save the figure (format from the suffix); it is then closed.

    Returns
    -------
    matplotlib.figure.Figure
        Column width; the hysteresis loops (where the directions reach different regimes) shaded between their
        located edges, the located switching points dotted; the legend below.
    """
    axis = ds.attrs["sweep_axis"]
    x = np.asarray(ds[axis].values, float)
    h = hysteresis(ds)
    fig = style.figure("column", 4.8)
    axes = fig.subplots(len(SWEEP_ROWS), 1, sharex=True)
    for d in ds["direction"].values:
        s = ds.sel(direction=str(d))
        for ax, var in zip(axes, SWEEP_ROWS):
            ax.plot(x, np.asarray(s[var].values), ms=3.0, **SWEEP_STYLE.get(str(d), {}))
    located = [sw["at"] for d in h["switches"].values() for sw in d]
    for ax, var in zip(axes, SWEEP_ROWS):
        ax.set_ylabel(style.axis_label(var))
        for lp in h["loops"]:      # bounded by the located switching points (studies.sweep.hysteresis)
            ax.axvspan(lp["from"], lp["to"], color="0.88", zorder=0, lw=0)
        for at in located:
            ax.axvline(at, color="0.4", linestyle=":", linewidth=0.8, zorder=1)
    if axis_is_log(ds, axis):
        axes[-1].set_xscale("log")
    axes[-1].set_xlabel(style.axis_label(axis))
    handles = [mlines.Line2D([], [], ms=3.0, label=f"sweep {d}", **SWEEP_STYLE[d]) for d in SWEEP_STYLE
               if d in [str(v) for v in ds["direction"].values]]
    handles.append(mpatches.Patch(color="0.88", label="hysteresis (up, down differ)"))
    if located:
        handles.append(mlines.Line2D([], [], color="0.4", linestyle=":", linewidth=0.8, label="located switching point"))
    style.legend_below(fig, handles, 2)
    fixed = json.loads(ds.attrs.get("fixed", "{}"))
    p = dataset_base(ds)
    at = ", ".join(f"{style.axis_label(k)} = {v:.3g}" for k, v in fixed.items()) or rf"$\bar K = {p.Kbar:.3g}$"
    axes[0].set_title(f"quasi-static sweep along {style.axis_label(axis)}: $N = {p.N}$, {at},\n"
                      rf"$\gamma_1 = {p.gamma1:.3g}$, $\langle\gamma\rangle = {p.gamma_mean:.3g}$")
    if path is not None:
        style.save_figure(fig, Path(path))
    return fig
