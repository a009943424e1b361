"""The damping-design figure: a designed profile, and its rates from the closed forms and the full model.

Drawn from a record of :mod:`hmfreduced.studies.design` (``Verification.to_dict()``: the full model's rates drawn
too; ``Design.to_dict()``: the closed forms only), as committed in docs/design/study.json. Left: gamma_n against n
(the set S marked, the best uniform damping as a line); right: w_n^Omega, w_n^Gamma, w_n^F of Eq. (7) (rate)
against gamma_n -- the closed forms of one oscillator in the designed Omega-set (lines), the closed forms at the
design (open circles) and the full model, Eqs. (4)/(5) (dots).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from .style import STYLE, save_figure  # noqa: E402

__all__ = ["draw_design", "design_title"]

# Okabe & Ito's colour-blind-safe palette: the three terms of Eq. (7), the set S, the rest of the Omega-set
RATE_COLORS = {"Omega": "#0072B2", "Gamma": "#D55E00", "F": "#009E73"}
SET_COLOR, REST_COLOR = "#E69F00", "#555555"
SYMBOLS = {"Omega": r"$w_n^\Omega$", "Gamma": r"$w_n^\Gamma$", "F": r"$w_n^F$"}
# PRE's two-column width (inches) and the height of the two panels with their legends below
WIDTH, HEIGHT = 7.0, 3.0


def design_title(d: dict) -> str:
    """What the design optimises, in words: "max dissipate of S = {2, 3, 4}, regime 1b".

    Parameters
    ----------
    d : dict
        A design record (``Design.to_dict()``): its 'sense', 'objective', 'S', 'regime' and 'source'.

    Returns
    -------
    str
        The sense and objective, the set S (its first six members), the regime and the source.
    """
    S = d["S"]
    what = f"{d['sense']} {d['objective']}"
    if S:
        what += " of S = {" + ", ".join(map(str, S[:6])) + (", ..." if len(S) > 6 else "") + "}"
    return f"{what}, regime {d['regime']} ({d['source']})"


def _profile(ax, d: dict, gamma: np.ndarray, in_S: np.ndarray) -> None:
    n = np.arange(1, gamma.size + 1)
    rest = ~in_S
    rest[0] = False
    ax.plot(n[rest], gamma[rest], "o", color=REST_COLOR, ms=2.5, label=r"rest of the $\Omega$-set")
    ax.plot(n[in_S], gamma[in_S], "o", color=SET_COLOR, ms=4, label="set $S$")
    ub = d["baselines"].get("uniform", {})
    if ub.get("gamma") is not None:
        ax.axhline(ub["gamma"][1], color="0.3", ls=":", lw=0.9, label="best uniform")
    ax.set_xlabel("oscillator $n$")
    ax.set_ylabel(r"$\gamma_n$")
    ax.set_yscale("log")


def _rates(ax, record: dict, d: dict, gamma: np.ndarray, in_S: np.ndarray) -> None:
    full = record.get("rates") if "design" in record else None
    cv = d["curves"]
    for k, col in RATE_COLORS.items():
        ax.plot(cv["gamma"], cv[f"w_{k}"], "-", color=col, lw=0.9, label=SYMBOLS[k])
        closed = np.asarray(d["rates"][f"w_{k}"], dtype=float)
        ax.plot(gamma[1:], closed[1:], "o", mfc="none", mec=col, ms=4)
        if full is not None:
            ax.plot(gamma[1:], np.asarray(full[f"w_{k}"], dtype=float)[1:], ".", color=col, ms=3)
        ax.plot(gamma[in_S], closed[in_S], "o", mfc="none", mec=SET_COLOR, ms=7, mew=0.8)
    ax.axhline(0.0, color="0.6", lw=0.5, zorder=0)
    ax.set_xscale("log")
    ax.set_xlabel(r"$\gamma_n$")
    ax.set_ylabel("rate")


def _title(record: dict, d: dict, gamma: np.ndarray) -> str:
    """The title over both panels (two panel titles of this length overlap at the figure's width)."""
    # two lines: the problem, then the numbers (one line of both is wider than the page)
    title = rf"{design_title(d)}" + "\n" + rf"$\gamma_1$ = {gamma[0]:.3g}; predicted {d['predicted']:.4g}"
    if "design" in record:
        title += f", full model {record['full']:.4g} ({record['error']:+.2%}"
        refined = record.get("error_refined")
        title += ")" if refined is None else f"; harmonic balance {refined:+.1e})"
    return title


def draw_design(record: dict, path=None):
    """Draw a design record; write ``path`` (.png at the style's resolution) and a .pdf beside it.

    Parameters
    ----------
    record : dict
        ``Verification.to_dict()`` (full-model points drawn) or ``Design.to_dict()`` (closed forms only).
    path : str or Path, optional
        Where to save; without it the figure is returned open.

    Returns
    -------
    matplotlib.figure.Figure or list of Path
        The figure, or the files written.
    """
    d = record.get("design", record)
    gamma = np.asarray(d["gamma"], dtype=float)
    in_S = np.zeros(gamma.size, dtype=bool)
    in_S[np.asarray(d["S"], dtype=int) - 1] = True
    with plt.style.context(STYLE):
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(WIDTH, HEIGHT), layout="constrained")
        _profile(ax1, d, gamma, in_S)
        _rates(ax2, record, d, gamma, in_S)
        fig.suptitle(_title(record, d, gamma))
        ax1.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)
        extra = [Line2D([], [], ls="none", marker="o", mfc="none", mec="0.3", label="closed form at the design"),
                 Line2D([], [], ls="none", marker="o", mfc="none", mec=SET_COLOR, ms=7, label="set $S$")]
        if "design" in record:
            extra.append(Line2D([], [], ls="none", marker=".", color="0.3", label="full model"))
        h, lab = ax2.get_legend_handles_labels()
        ax2.legend(h + extra, lab + [e.get_label() for e in extra], loc="upper center", bbox_to_anchor=(0.5, -0.2),
                   ncol=3)
        if path is None:
            return fig
        path = Path(path)
        return [save_figure(fig, path.with_suffix(".png"), close=False), save_figure(fig, path.with_suffix(".pdf"))]
