"""The package's one figure style, and the one way figures are written.

Every figure the package draws (:mod:`hmfreduced.plotting.figures`, :mod:`hmfreduced.plotting.maps`,
:mod:`hmfreduced.plotting.ringdown`, and any later module of
:mod:`hmfreduced.plotting`) is made by :func:`figure` and written by :func:`save_figure` / :func:`save_both`:

* **size**: the Physical Review E column widths, :data:`COLUMN_WIDTH` = 3.4 in and :data:`PAGE_WIDTH` = 7.0 in,
  laid out at that size (constrained layout, no tight bounding box on saving), so the file is the printed size;
* **files**: PNG at :data:`DPI` = 300 and vector PDF (TrueType fonts embedded), written atomically
  (:func:`hmfreduced._io.atomic_write`) without creation dates, so an unchanged figure regenerates byte for byte;
* **text**: ``figures.mplstyle`` beside this module (DejaVu Sans, DejaVu mathtext, 8 pt; 7 pt ticks and legends);
  quantities as mathtext (:data:`SYMBOLS`, :func:`axis_label`), percentages in one format (:func:`percent_axis`);
* **colour**: the Okabe-Ito palette for categories (:data:`OKABE_ITO`, :data:`RATE_COLORS`,
  :data:`REGIME_COLORS`), viridis or cividis for maps (:data:`MAP_CMAP`, :data:`ERROR_CMAP`): colour-blind safe;
* **no text over data**: legends go outside the axes (:func:`legend_below`, :func:`legend_right`), panel letters
  just outside the axes' corner (:func:`panel_letter`); a warning or a note goes into the figure's caption data
  (its JSON), never into the axes. ``tests/test_style.py`` renders every figure and checks all of this.
"""

from __future__ import annotations

import functools
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

from .._io import atomic_write  # noqa: E402

__all__ = ["STYLE", "COLUMN_WIDTH", "PAGE_WIDTH", "MAX_HEIGHT", "DPI", "OKABE_ITO", "RATE_COLORS", "REGIME_COLORS",
           "MAP_CMAP", "ERROR_CMAP", "SYMBOLS", "CELL_LABEL", "context", "styled", "figure", "axis_label", "percent_axis",
           "panel_letter", "legend_below", "legend_right", "save_figure", "save_both"]

STYLE = Path(__file__).with_name("figures.mplstyle")

#: Physical Review E's single-column and two-column (page) widths, in inches
COLUMN_WIDTH = 3.4
PAGE_WIDTH = 7.0
#: the tallest figure that fits a PRE page with its caption, in inches
MAX_HEIGHT = 9.0
#: resolution of the PNG files (the PDF files are vector)
DPI = 300

#: Okabe & Ito (2008), "Color universal design": distinguishable with every common colour-vision deficiency
OKABE_ITO = {"black": "#000000", "orange": "#E69F00", "sky blue": "#56B4E9", "bluish green": "#009E73",
             "yellow": "#F0E442", "blue": "#0072B2", "vermillion": "#D55E00", "reddish purple": "#CC79A7"}
#: the three terms of Eq. (7) (rate): exchange with the Omega-set, friction, force
RATE_COLORS = {"Omega": OKABE_ITO["blue"], "Gamma": OKABE_ITO["vermillion"], "F": OKABE_ITO["bluish green"]}
#: the regimes of :mod:`hmfreduced.regimes` ('' : a point not run)
REGIME_COLORS = {"1a": OKABE_ITO["bluish green"], "1b": OKABE_ITO["blue"], "2": OKABE_ITO["orange"],
                 "other": OKABE_ITO["reddish purple"], "failed": "#555555", "": "#ffffff"}
#: colour maps of continuous values (perceptually uniform, colour-blind safe)
MAP_CMAP = "viridis"
ERROR_CMAP = "cividis"

#: mathtext of the parameters (the axes of :mod:`hmfreduced.studies.axes`) and of the measured quantities; a
#: derivative's prime is U+2032, which DejaVu has (mathtext's ' takes Computer Modern's)
SYMBOLS = {"F": r"$F$", "K": r"$K$", "Kbar": r"$\bar K$", "gamma1": r"$\gamma_1$",
           "gamma_mean": r"$\langle\gamma\rangle$", "sigma_gamma": r"$\sigma_\gamma$", "N": r"$N$",
           "frequency_1": r"$\langle\theta_1′\rangle$", "frequency_omega": r"$\langle\theta_n′\rangle_{n\geq 2}$",
           "w1_Omega": r"$w_1^\Omega$", "w1_Gamma": r"$w_1^\Gamma$", "w1_F": r"$w_1^F$", "tau": r"$\tau$"}
#: the ``gid`` of a text that labels a cell of a map on purpose (the only text allowed over data)
CELL_LABEL = "cell-label"

_WIDTHS = {"column": COLUMN_WIDTH, "page": PAGE_WIDTH}


def context():
    """The style as a context manager: the rcParams of ``figures.mplstyle``.

    Returns
    -------
    contextlib.AbstractContextManager

    Examples
    --------
    >>> with context():
    ...     fig = figure("page", 3.0)
    """
    return plt.style.context(STYLE)


def styled(draw):
    """Decorator: run the drawing function ``draw`` in the style.

    Text sizes and colours are taken when the artists are made, so the whole drawing runs inside :func:`context`
    (the figure functions of :mod:`hmfreduced.plotting` are decorated with it).

    Parameters
    ----------
    draw : callable

    Returns
    -------
    callable
        ``draw`` run inside :func:`context`.
    """

    @functools.wraps(draw)
    def in_style(*args, **kwargs):
        with context():
            return draw(*args, **kwargs)
    return in_style


def figure(width: str = "column", height: float = 2.6, **kwargs):
    """A new figure in the style, at a PRE width, laid out by constrained layout.

    Parameters
    ----------
    width : {'column', 'page'}
        :data:`COLUMN_WIDTH` (3.4 in) or :data:`PAGE_WIDTH` (7.0 in).
    height : float
        In inches, at most :data:`MAX_HEIGHT`.
    **kwargs
        Passed to :func:`matplotlib.pyplot.figure`.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> fig = figure("column", 2.0)
    >>> [round(float(v), 2) for v in fig.get_size_inches()]
    [3.4, 2.0]
    """
    if width not in _WIDTHS:
        raise ValueError(f"width must be 'column' ({COLUMN_WIDTH} in) or 'page' ({PAGE_WIDTH} in), got {width!r}")
    if not 0 < height <= MAX_HEIGHT:
        raise ValueError(f"height must be in (0, {MAX_HEIGHT}] inches, got {height!r}")
    with context():
        return plt.figure(figsize=(_WIDTHS[width], height), layout="constrained", **kwargs)


def axis_label(name: str, unit: str = "") -> str:
    """The mathtext label of a parameter or quantity (:data:`SYMBOLS`; other names as given).

    Parameters
    ----------
    name : str
        An axis of :mod:`hmfreduced.studies.axes` or a key of :data:`SYMBOLS`.
    unit : str
        Appended in brackets when given.

    Returns
    -------
    str
    """
    label = SYMBOLS.get(name, name)
    return f"{label} [{unit}]" if unit else label


def _percent(value, _pos=None) -> str:
    # one format for every percentage axis: shortest digits of 100 x value ("25%", "0.2%", "−20%"), no
    # trailing zeros whatever the tick spacing
    text = f"{100 * value:.6g}"
    text = "0" if text in ("-0", "0") else text
    return text.replace("-", "\N{MINUS SIGN}") + "%"


def percent_axis(axis) -> None:
    """Label ``axis`` (``ax.yaxis`` / ``ax.xaxis``) of fractions as percentages in the one format (1 = 100 %).

    Parameters
    ----------
    axis : matplotlib.axis.Axis

    Examples
    --------
    >>> [_percent(v) for v in (0.25, 0.2, -0.2, 0.002, 0.0)]
    ['25%', '20%', '−20%', '0.2%', '0%']
    """
    axis.set_major_formatter(FuncFormatter(_percent))


def panel_letter(ax, letter: str) -> None:
    """The panel letter "(a)" just outside the upper-left corner of ``ax``, clear of the data.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    letter : str
    """
    ax.annotate(f"({letter})", xy=(0, 1), xycoords="axes fraction", xytext=(-3, 3), textcoords="offset points",
                ha="right", va="bottom", fontweight="bold")


def legend_below(fig, handles, ncol: int, **kwargs):
    """One figure legend under every axes (constrained layout makes room for it).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    handles : list of artists
    ncol : int
    **kwargs
        Passed to :meth:`matplotlib.figure.Figure.legend`.

    Returns
    -------
    matplotlib.legend.Legend
    """
    return fig.legend(handles=handles, loc="outside lower center", ncol=ncol, handlelength=1.6, columnspacing=1.2,
                      **kwargs)


def legend_right(fig, handles, **kwargs):
    """One figure legend right of every axes (constrained layout makes room for it).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    handles : list of artists
    **kwargs
        Passed to :meth:`matplotlib.figure.Figure.legend`.

    Returns
    -------
    matplotlib.legend.Legend
    """
    return fig.legend(handles=handles, loc="outside right upper", **kwargs)


def save_figure(fig, path, *, close: bool = True) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix: png, pdf, svg) atomically and reproducibly.

    Raster formats at :data:`DPI`, vector formats with their fonts embedded; no creation date or
    software version in the file, so an unchanged figure is the same bytes.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : path
    close : bool
        Close the figure afterwards.

    Returns
    -------
    Path
    """
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    meta = {"CreationDate": None} if fmt == "pdf" else ({"Software": None} if fmt == "png" else None)
    buf = io.BytesIO()
    with context():   # the file's settings (dpi, font embedding) are the style's whatever the caller's rcParams
        fig.savefig(buf, format=fmt, metadata=meta, dpi=DPI)
    if close:
        plt.close(fig)
    atomic_write(path, lambda fh: fh.write(buf.getvalue()))
    return path


def save_both(fig, base, *, close: bool = True) -> list[Path]:
    """Write ``base``.png (300 dpi) and ``base``.pdf (vector) with :func:`save_figure`.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    base : path
        The path without the extension: ".png" and ".pdf" are appended (a name such as "sweep_Kbar0.1" keeps its
        dot).
    close : bool
        Close the figure afterwards.

    Returns
    -------
    list of Path
        The PNG and the PDF.
    """
    base = Path(base)
    paths = [save_figure(fig, base.with_name(f"{base.name}.{ext}"), close=False) for ext in ("png", "pdf")]
    if close:
        plt.close(fig)
    return paths
