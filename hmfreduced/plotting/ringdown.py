"""The ring-down figure: energies, libration amplitude and backbone, full vs reduced vs closed forms.

Drawn from the figure data of :func:`hmfreduced.studies.ringdown.figure_data` (as committed in figures/ringdown.json),
in the package's style (:mod:`.style`): page width, one column per case; the top row the energy E and the kinetic
energies of oscillator 1 and of the Omega-set (log scale), the middle row the libration amplitude a of
phi = theta_1 - Theta against time with the slow flow J = J0 exp(-gamma_phi tau), the bottom row the libration
frequency against a with the backbone pi sqrt(K)/(2 K(sin^2(a/2))) and its damped form. Symbols: the full model;
thin lines: the reduced model; dashed: the closed forms. A case whose relative mode is overdamped has no
libration: its two lower panels are replaced by a note (no empty axes). Square roots are written with the
character √ or a power 1/2, not mathtext's square-root command, whose radical is a STIX glyph (the style's fonts are DejaVu).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from . import style  # noqa: E402

__all__ = ["ringdown_arrays", "draw_ringdown", "ringdown_figure"]

#: colours of the quantities drawn (the model is told by the line style: symbols, thin line, dashed)
COLORS = {"E": style.OKABE_ITO["black"], "E1": style.OKABE_ITO["blue"], "E_Omega": style.OKABE_ITO["orange"],
          "phi": style.OKABE_ITO["reddish purple"]}
# every DECIMATE-th energy sample of the full model is drawn as a symbol (the curve has ~800)
_DECIMATE = 8
# the energy axis spans this many decades below the largest energy: the late decay stays readable
_DECADES = 9
# energies are drawn on a log axis: zero (a model that has no such energy left) is drawn at the floor
_FLOOR = 1e-300


def ringdown_arrays(d):
    """Lists from the JSON (None for NaN) back to float arrays, recursively.

    Parameters
    ----------
    d : dict, list or scalar
        One case of figures/ringdown.json.

    Returns
    -------
    The same structure with the numeric lists as ``numpy.ndarray`` (the comparison left as it is).
    """
    if isinstance(d, dict):
        return {k: (ringdown_arrays(v) if k != "comparison" else v) for k, v in d.items()}
    if isinstance(d, list) and d and all(isinstance(x, (int, float)) or x is None for x in d):
        return np.asarray(d, dtype=float)
    return d


def _energies(ax, d) -> None:
    f, r, c = d["full"], d["reduced"], d["closed"]
    for key in ("E", "E1", "E_Omega"):
        ax.semilogy(f["tau"][::_DECIMATE], np.maximum(f[key][::_DECIMATE], _FLOOR), "o", ms=2.0, color=COLORS[key])
        ax.semilogy(r["tau"], np.maximum(r[key], _FLOOR), "-", lw=0.7, color=COLORS[key])
    ax.semilogy(c["tau"], c["E"], "--", color="k", lw=1.1)
    if c["rotating"] and np.isfinite(c["tau_c"]):
        ax.axvline(c["tau_c"], color="0.5", ls=":", lw=1.0)
    top = max(np.max(f["E"]), np.max(r["E"]))
    ax.set_ylim(top * 10.0 ** -_DECADES, top * 3)


def _libration(a1, a2, d) -> None:
    f, r, c = d["full"], d["reduced"], d["closed"]
    a1.semilogy(f["lib_tau"], f["lib_a"], "o", ms=2.0, color=COLORS["phi"])
    a1.semilogy(r["lib_tau"], r["lib_a"], "-", lw=0.8, color=COLORS["phi"])
    ok = np.isfinite(c["a"])
    if ok.any():
        a1.semilogy(c["tau"][ok], c["a"][ok], "--", color="k", lw=1.1)
    a2.plot(f["lib_a"], f["lib_omega"], "o", ms=2.0, color=COLORS["phi"])
    a2.plot(r["lib_a"], r["lib_omega"], "-", lw=0.8, color=COLORS["phi"])
    a2.plot(c["a_grid"], c["backbone"], "--", color="k", lw=1.1)
    a2.plot(c["a_grid"], c["backbone_damped"], ":", color="k", lw=1.1)
    a2.set_xlim(0, math.pi)


def _overdamped_note(ax, d) -> None:
    """The note that replaces the lower panels of a case without libration (an axes without axis: no data)."""
    roots = np.array([complex(*r) for r in d["comparison"]["closed"]["full"]["roots"]])
    slow = roots[np.argmax(roots.real)]
    ax.axis("off")
    ax.text(0.5, 0.5, "no libration:\nthe relative mode is\noverdamped, "
            + r"$\gamma_\phi > 2$√$K$" + f"\n(slowest linear decay\nrate {-slow.real:.3g})",
            ha="center", va="center", transform=ax.transAxes)


def _legend(fig) -> None:
    handles = [Line2D([], [], color=COLORS["E"], lw=1.1, label=r"$E$"),
               Line2D([], [], color=COLORS["E1"], lw=1.1, label=r"kinetic energy of oscillator 1"),
               Line2D([], [], color=COLORS["E_Omega"], lw=1.1, label=r"kinetic energy of the $\Omega$-set"),
               Line2D([], [], color=COLORS["phi"], lw=1.1, label=r"$\phi = \theta_1 - \Theta$: amplitude, frequency"),
               Line2D([], [], color="0.3", marker="o", ms=2.5, ls="none", label="full model"),
               Line2D([], [], color="0.3", lw=0.7, label="reduced model"),
               Line2D([], [], color="k", ls="--", lw=1.1, label="closed form (backbone, slow flow)"),
               Line2D([], [], color="k", ls=":", lw=1.1, label=r"damped backbone $\times(1 - \gamma_\phi^2/4K)^{1/2}$"),
               Line2D([], [], color="0.5", ls=":", lw=1.0, label="capture (closed form)")]
    style.legend_below(fig, handles, 3)


@style.styled
def ringdown_figure(data: list):
    """The ring-down figure (one column per case of :func:`hmfreduced.studies.ringdown.figure_cases`).

    Parameters
    ----------
    data : list of dict
        The cases of figures/ringdown.json, through :func:`ringdown_arrays`.

    Returns
    -------
    matplotlib.figure.Figure
        Page width (7.0 in).
    """
    n = len(data)
    fig = style.figure("page", 6.6)
    gs = fig.add_gridspec(3, n)
    for j, d in enumerate(data):
        a0 = fig.add_subplot(gs[0, j])
        _energies(a0, d)
        a0.set_title(f"{d['name']} (regime {d['regime']})")
        a0.set_xlabel(r"$\tau - \tau_\mathrm{off}$")
        style.panel_letter(a0, "abcdefgh"[j])
        if j == 0:
            a0.set_ylabel("energy")
        if len(d["full"]["lib_a"]) == 0:
            _overdamped_note(fig.add_subplot(gs[1:, j]), d)
            continue
        a1, a2 = fig.add_subplot(gs[1, j]), fig.add_subplot(gs[2, j])
        _libration(a1, a2, d)
        a1.set_xlabel(r"$\tau - \tau_\mathrm{off}$")
        a2.set_xlabel(r"amplitude $a$ of $\phi$")
        if j == 0:
            a1.set_ylabel(r"libration amplitude $a$")
            a2.set_ylabel(r"frequency $\omega$")
    _legend(fig)
    return fig


def draw_ringdown(data: list, out_base: Path) -> list[Path]:
    """Draw :func:`ringdown_figure` to ``out_base``.png (300 dpi) and .pdf.

    Parameters
    ----------
    data : list of dict
        As for :func:`ringdown_figure`.
    out_base : Path
        The files' path without suffix.

    Returns
    -------
    list of Path
    """
    return style.save_both(ringdown_figure(data), Path(out_base))
