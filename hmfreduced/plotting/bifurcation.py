"""Bifurcation diagrams: the reduced models' continued steady states with the full model's sweep on top.

Drawn from the labelled data, never recomputed here: the branches of :func:`hmfreduced.studies.branches.branches`
(harmonic balance of Eqs. (13)-(15) (m1a)/(mna)/(mea), pseudo-arclength continuation, Floquet stability) and the
sweeps of :func:`hmfreduced.studies.sweep.sweep` (the full model, Eqs. (4)/(5) (mot1)/(motn), each point continuing
the previous one). One column per diagram; rows: oscillator 1's mean frequency <theta_1'> (1 when it is locked to
the force, the common precession nu when it runs), the power of the force w_1^F (Eq. (7) rate), and the mean lag
eta = tau - theta_1 of the locked states (1a, 1b: stable node and saddle meet at their fold). Branches: stable solid,
unstable dashed, one colour per regime (Okabe-Ito); folds, period doublings and torus points marked; the sweep's
points up (filled) and down (open), coloured by the regime the full model reached.
"""

from __future__ import annotations

import json
import math

import matplotlib.lines as mlines
import numpy as np

from .style import REGIME_COLORS, axis_label, figure, legend_below, save_both, styled

__all__ = ["plot_bifurcation", "SPECIAL_MARKERS", "ROWS"]

#: markers of the special points: fold, period doubling, torus (Neimark-Sacker), Hopf, branch point
SPECIAL_MARKERS = {"fold": ("D", "fold"), "period-doubling": ("X", "period doubling"), "torus": ("*", "torus"),
                   "hopf": ("P", "Hopf"), "branch point": ("s", "branch point")}
#: the rows: (branch variable, sweep variable, axis label, log scale)
ROWS = (("frequency", "frequency_1", axis_label("frequency_1"), True),
        ("w1_F", "w1_F", axis_label("w1_F"), True),
        ("eta_mean", "eta", r"$\eta = \tau - \theta_1$ (locked)", False))
#: height of one row of axes (in); with the legend the figure fits a PRE page
_ROW_HEIGHT = 1.9


def _branch_rows(ds) -> dict:
    """{row variable: array (branch, point)} from a branches Dataset: the frequency is 1 on locked branches, nu on
    running ones; the lag only on locked branches (1a, 1b)."""
    regimes = ds.regime.values.astype(str)
    nu = ds.nu.values
    freq = np.where((regimes == "2")[:, None], nu, 1.0)
    eta = np.where(np.isin(regimes, ("1a", "1b"))[:, None], ds.eta_mean.values, np.nan)
    return {"frequency": np.where(ds.valid.values, freq, np.nan), "w1_F": ds.w1_F.values, "eta_mean": eta}


def _segments(x, y, stable):
    """Runs of equal stability along a branch: [(x, y, stable)], neighbouring runs sharing their end point."""
    out, start = [], 0
    for i in range(1, len(x) + 1):
        if i == len(x) or stable[i] != stable[start]:
            end = min(i + 1, len(x))
            out.append((x[start:end], y[start:end], bool(stable[start])))
            start = i
    return out


def _draw_branches(axes, ds):
    param = ds.attrs["parameter"]
    rows = _branch_rows(ds)
    valid = ds.valid.values
    for i in range(ds.sizes["branch"]):
        v = valid[i]
        x = ds[param].values[i][v]
        st = ds.stable.values[i][v]
        col = REGIME_COLORS.get(str(ds.regime.values[i]), REGIME_COLORS["other"])
        for ax, (var, _, _, _) in zip(axes, ROWS):
            y = rows[var][i][v]
            for xs, ys, s in _segments(x, y, st):
                ax.plot(xs, ys, color=col, linestyle="-" if s else "--", linewidth=1.2 if s else 0.9, zorder=2)
    for k, b, j, lam in zip(ds.special_kind.values, ds.special_branch.values, ds.special_point.values,
                            ds[f"special_{param}"].values):
        marker = SPECIAL_MARKERS.get(str(k), ("o", str(k)))[0]
        x = ds[param].values[b]
        j1 = min(int(j) + 1, int(ds.valid.values[b].sum()) - 1)
        f = 0.5 if x[j1] == x[j] else float(np.clip((lam - x[j]) / (x[j1] - x[j]), 0.0, 1.0))
        for ax, (var, _, _, _) in zip(axes, ROWS):
            y = rows[var][b]
            yv = y[j] + f * (y[j1] - y[j])
            if np.isfinite(yv):
                ax.plot([lam], [yv], marker=marker, color="k", markersize=5, linestyle="none", zorder=4,
                        markerfacecolor="white" if k == "fold" else "k")


def _wrap(eta):
    """The lag into (-pi, pi]: a run's eta carries the 2 pi m of its transient's phase slips."""
    return np.angle(np.exp(1j * np.asarray(eta, dtype=float)))


def _draw_sweep(axes, sw):
    axis = sw.attrs.get("sweep_axis", "F")
    x = np.asarray(sw[axis].values, dtype=float)
    for d in sw["direction"].values:
        s = sw.sel(direction=d)
        reg = np.asarray(s["regime"].values).astype(str)
        for ax, (_, var, _, _) in zip(axes, ROWS):
            y = np.asarray(s[var].values, dtype=float)
            if var == "eta":
                y = np.where(np.isin(reg, ("1a", "1b")), _wrap(y), np.nan)
            for r in np.unique(reg):
                m = reg == r
                col = REGIME_COLORS.get(r, REGIME_COLORS["other"])
                ax.plot(x[m], y[m], linestyle="none", marker="^" if str(d) == "up" else "v", markersize=4,
                        color=col, markerfacecolor=col if str(d) == "up" else "white", markeredgewidth=0.8, zorder=3)
    hyst = json.loads(sw.attrs.get("hysteresis", "{}")) if "hysteresis" in sw.attrs else {}
    for sws in hyst.get("switches", {}).values():
        for w in sws:
            at = w.get("at")
            if at is not None:
                for ax in axes:
                    ax.axvline(at, color="0.6", linewidth=0.6, zorder=1)
            else:
                a, b = w["between"]
                for ax in axes:
                    ax.axvspan(min(a, b), max(a, b), color="0.92", zorder=0, linewidth=0)


def _title(ds) -> str:
    p = json.loads(ds.attrs["params"])
    return r"$\bar K$" + f" = {p['Kbar']:.3g}, N = {p['N']} ({ds.attrs['form']}, H = {ds.attrs['harmonics']})"


@styled
def plot_bifurcation(diagrams, path=None):
    """Bifurcation diagrams, one column per (branches Dataset, sweep Dataset or None).

    Parameters
    ----------
    diagrams : sequence of (xarray.Dataset, xarray.Dataset or None)
        The branches (:func:`hmfreduced.studies.branches.branches`) and the full model's sweep along the same
        parameter (:func:`hmfreduced.studies.sweep.sweep`), if any.
    path : path, optional
        Where to write: ``path`` with the suffixes .png (300 dpi) and .pdf (see
        :func:`hmfreduced.plotting.style.save_both`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(diagrams)
    fig = figure("page", _ROW_HEIGHT * len(ROWS) + 0.9)
    axes = fig.subplots(len(ROWS), n, squeeze=False, sharex="col")
    for j, (ds, sw) in enumerate(diagrams):
        col = axes[:, j]
        _draw_branches(col, ds)
        if sw is not None:
            _draw_sweep(col, sw)
        param = ds.attrs["parameter"]
        lam = ds[param].values[ds.valid.values]
        lo, hi = float(np.nanmin(lam)), float(np.nanmax(lam))
        for ax, (_, _, label, log) in zip(col, ROWS):
            if log:
                ax.set_yscale("log")
            if j == 0:
                ax.set_ylabel(label)
        if hi / lo > 20:
            col[-1].set_xscale("log")
        col[-1].set_xlabel(axis_label(param))
        col[0].set_title(f"({chr(ord('a') + j)}) {_title(ds)}", loc="left")
        col[-1].set_ylim(-math.pi, math.pi)
    legend_below(fig, _legend(), ncol=5)
    if path is not None:
        save_both(fig, path, close=False)
    return fig


def _legend():
    h = [mlines.Line2D([], [], color=c, label=f"regime {r}") for r, c in REGIME_COLORS.items() if r in ("1a", "1b", "2")]
    h += [mlines.Line2D([], [], color="k", label="stable"), mlines.Line2D([], [], color="k", ls="--", label="unstable")]
    h += [mlines.Line2D([], [], color="k", marker=m, ls="none", label=lab, markerfacecolor="white" if k == "fold" else "k")
          for k, (m, lab) in SPECIAL_MARKERS.items() if k in ("fold", "period-doubling", "torus")]
    h += [mlines.Line2D([], [], color="0.3", marker="^", ls="none", label="sweep up"),
          mlines.Line2D([], [], color="0.3", marker="v", ls="none", markerfacecolor="white", label="sweep down")]
    return h
