"""One figure style for every figure the package draws (hmfreduced.plotting.style), checked on the rendered figures.

Every figure -- Figs. 1-4 from quick panels, the ring-down figure from its committed data, the regime and validity
maps and the hysteresis figure from the committed atlas and sweep, the bifurcation diagrams from the committed
branches and sweeps, a damping design from the committed study, the finite-size figure of bench/finite_size.py
from its committed data -- is rendered and checked for what the style
promises: a PRE width (3.4 or 7.0 in) at its printed size, a 300 dpi PNG and a vector PDF with only DejaVu fonts
embedded, text sizes between 5.5 and 9 pt, colour-blind-safe colours, and no text (titles, labels, legends, panel
letters, notes) over an axes' data area, none outside the figure and none over another. A log axis is drawn
logarithmic at any number of points.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
import re
from pathlib import Path

import matplotlib
import matplotlib.colors as mcolors
import numpy as np
import pytest
import xarray as xr
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Text
from PIL import Image

import hmfreduced as h
from hmfreduced import pipeline
from hmfreduced.cli import main
from hmfreduced.plotting import bifurcation, maps, style
from hmfreduced.plotting import design as design_plot
from hmfreduced.plotting import figures as plotting
from hmfreduced.plotting import ringdown as ringdown_plot
from hmfreduced.studies.atlas import atlas
from hmfreduced.studies.axes import parse_axis
from hmfreduced.studies.sweep import sweep

ROOT = Path(__file__).resolve().parents[1]
WIDTHS = (style.COLUMN_WIDTH, style.PAGE_WIDTH)
# the smallest and largest text sizes at the printed size, in points (the style: 8 pt, 7 pt ticks and legends;
# 6 pt legend entries of Fig. 1's deviations; 5.5 pt labels of the validity map's cells)
MIN_PT, MAX_PT = 5.5, 9.0
# text boxes may touch an axes' frame or each other by this many pixels at 300 dpi (anti-aliasing, rounding)
TOUCH_PX = 1.5
TINY = ["--N", "3", "--Kbar", "0.5", "--F", "2", "--seed", "1", "--transient", "0", "--window",
        str(24 * 2 * math.pi), "--n-sub", "2"]


@pytest.fixture(scope="module")
def quick_panels(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("HMFREDUCED_CACHE", str(tmp_path_factory.mktemp("cache")))
    try:
        yield pipeline.panels(quick=True, workers=2, progress=lambda line: None)
    finally:
        mp.undo()


def _atlas_ds():
    with xr.open_dataset(ROOT / "docs" / "atlas" / pipeline.ATLAS_DATA) as ds:
        return ds.load()


def _sweep_ds():
    with xr.open_dataset(ROOT / "docs" / "atlas" / pipeline.SWEEP_DATA) as ds:
        return ds.load()


def _finite_size():
    spec = importlib.util.spec_from_file_location("finite_size", ROOT / "bench" / "finite_size.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.draw_figure(json.loads((ROOT / "docs" / "finite_size.json").read_text()))


def _bifurcation():
    """The bifurcation diagrams from the committed branches and sweeps (as the main job draws them)."""
    files = pipeline._bifurcation_inputs(ROOT / "docs" / "branches", ROOT / "docs" / "atlas")
    diagrams = []
    for b, sw in zip(files[::2], files[1::2]):
        with xr.open_dataset(b) as ds, xr.open_dataset(sw) as s:
            diagrams.append((ds.load(), s.load()))
    return bifurcation.plot_bifurcation(diagrams)


def _design():
    """A damping design (the main job's first design figure) from the committed study."""
    records = json.loads((ROOT / "docs" / "design" / pipeline.DESIGN_DATA).read_text())["records"]
    return design_plot.draw_design(records[pipeline.DESIGN_FIGURES[0]])


def _ringdown_data():
    return [ringdown_plot.ringdown_arrays(d) for d in json.loads((ROOT / "figures" / "ringdown.json").read_text())]


# every figure: name -> drawing function of the quick panels (None where the figure needs none)
FIGURES = {
    "fig1": lambda p: plotting.figure_1(p)[0],
    "fig2": lambda p: plotting.figure_rates(p["fig2"])[0],
    "fig3": lambda p: plotting.figure_normalised(p, plotting.NEEDS["fig3"])[0],
    "fig4": lambda p: plotting.figure_normalised(p, plotting.NEEDS["fig4"])[0],
    "ringdown": lambda p: ringdown_plot.ringdown_figure(_ringdown_data()),
    "regime_map": lambda p: maps.plot_regime_map(_atlas_ds()),
    "validity_map": lambda p: maps.plot_validity_map(_atlas_ds()),
    "hysteresis": lambda p: maps.plot_hysteresis(_sweep_ds()),
    "bifurcation": lambda p: _bifurcation(),
    "design": lambda p: _design(),
    "finite_size": lambda p: _finite_size(),          # drawn by bench/finite_size.py in the package's style
}
NEEDS_PANELS = ("fig1", "fig2", "fig3", "fig4")


@pytest.fixture(scope="module", params=list(FIGURES))
def drawn(request, tmp_path_factory):
    """(name, figure, png path, pdf path) of one figure, rendered and written as the package writes it (once per
    figure: the tests of this module are grouped by it)."""
    panels = request.getfixturevalue("quick_panels") if request.param in NEEDS_PANELS else None
    fig = FIGURES[request.param](panels)
    png, pdf = style.save_both(fig, tmp_path_factory.mktemp("figures") / request.param, close=False)
    fig.canvas.draw()       # after saving (at 300 dpi): the boxes below are those of this draw
    yield request.param, fig, png, pdf
    matplotlib.pyplot.close(fig)


def _tick_label_ids(fig) -> set:
    ids = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                ids.update((id(tick.label1), id(tick.label2)))
    return ids


def _texts(fig):
    """The visible, non-empty texts of the figure other than tick labels and map cell labels, with their boxes."""
    renderer = fig.canvas.get_renderer()
    ticks = _tick_label_ids(fig)
    out = []
    for t in fig.findobj(Text):
        if id(t) in ticks or not t.get_visible() or not t.get_text().strip() or t.get_gid() == style.CELL_LABEL:
            continue
        if t.axes is not None and not t.axes.get_visible():
            continue
        out.append((t, t.get_window_extent(renderer)))
    return out


def _data_areas(fig):
    """The window boxes of every axes that shows data (axes switched off hold notes, not data)."""
    return [ax.get_window_extent() for ax in fig.axes if ax.get_visible() and ax.axison]


def _overlap(a, b) -> float:
    """Overlap of two boxes in pixels along the less overlapping direction (<= 0: apart)."""
    return min(min(a.x1, b.x1) - max(a.x0, b.x0), min(a.y1, b.y1) - max(a.y0, b.y0))


def test_size_resolution_and_vector_pdf(drawn):
    name, fig, png, pdf = drawn
    w, hgt = fig.get_size_inches()
    assert any(math.isclose(w, v) for v in WIDTHS), f"{name}: width {w} in is no PRE width"
    assert 0 < hgt <= style.MAX_HEIGHT
    with Image.open(png) as im:
        assert im.size == (round(w * style.DPI), round(hgt * style.DPI)), name        # the printed size, no tight box
        assert all(abs(d - style.DPI) < 0.5 for d in im.info["dpi"])
    data = pdf.read_bytes()
    box = [float(v) for v in re.search(rb"/MediaBox \[\s*([\d. ]+)\]", data).group(1).split()]
    assert math.isclose(box[2] - box[0], w * 72, rel_tol=1e-6) and math.isclose(box[3] - box[1], hgt * 72, rel_tol=1e-6)
    assert b"/Subtype /Image" not in data, f"{name}: the PDF holds a raster image"
    fonts = set(re.findall(rb"/BaseFont /(?:[A-Z]{6}\+)?([\w-]+)", data))
    assert fonts and all(f.startswith(b"DejaVuSans") for f in fonts), f"{name}: fonts {fonts}"


def test_text_sizes_and_family(drawn):
    name, fig, _, _ = drawn
    for t in fig.findobj(Text):
        if t.get_visible() and t.get_text().strip():
            assert MIN_PT <= t.get_fontsize() <= MAX_PT, f"{name}: {t.get_text()!r} at {t.get_fontsize()} pt"
            assert t.get_fontfamily() == ["sans-serif"] and matplotlib.rcParams["font.sans-serif"][0] == "DejaVu Sans"
    assert not re.search(r"[a-z]_[A-Za-z{]|\^|<gamma>|Kbar", " ".join(t.get_text() for t, _ in _texts(fig)
                                                                        if "$" not in t.get_text())), name


def test_no_text_over_data_outside_the_figure_or_over_text(drawn):
    name, fig, _, _ = drawn
    areas = _data_areas(fig)
    texts = _texts(fig)
    legends = [lg for lg in fig.findobj(Legend) if lg.get_visible()]
    frame = fig.bbox
    for t, box in texts:
        for area in areas:
            assert _overlap(box, area) <= TOUCH_PX, f"{name}: {t.get_text()!r} over the data"
        assert box.x0 >= frame.x0 - TOUCH_PX and box.x1 <= frame.x1 + TOUCH_PX, f"{name}: {t.get_text()!r} cut off"
        assert box.y0 >= frame.y0 - TOUCH_PX and box.y1 <= frame.y1 + TOUCH_PX, f"{name}: {t.get_text()!r} cut off"
    for lg in legends:
        for area in areas:
            assert _overlap(lg.get_window_extent(), area) <= TOUCH_PX, f"{name}: a legend over the data"
    for (t1, b1), (t2, b2) in itertools.combinations(texts, 2):
        assert _overlap(b1, b2) <= TOUCH_PX, f"{name}: {t1.get_text()!r} over {t2.get_text()!r}"


def _is_grey(rgba) -> bool:
    r, g, b = rgba[:3]
    return math.isclose(r, g, abs_tol=1e-6) and math.isclose(g, b, abs_tol=1e-6)


@pytest.mark.parametrize("name", ["fig2", "fig3", "fig4", "ringdown", "hysteresis"])
def test_categories_in_the_okabe_ito_colours(name, quick_panels):
    fig = FIGURES[name](quick_panels if name in NEEDS_PANELS else None)
    palette = [mcolors.to_rgba(c) for c in style.OKABE_ITO.values()]
    for line in fig.findobj(Line2D):
        c = mcolors.to_rgba(line.get_color())
        assert _is_grey(c) or any(np.allclose(c, p) for p in palette), f"{name}: colour {line.get_color()}"
    matplotlib.pyplot.close(fig)


def test_maps_use_colour_blind_safe_maps():
    ds = _atlas_ds()
    fig = maps.plot_validity_map(ds)
    meshes = [m for ax in fig.axes for m in ax.collections if isinstance(m, matplotlib.collections.QuadMesh)]
    assert meshes and all(m.get_cmap().name.startswith(style.ERROR_CMAP) for m in meshes)
    fig = maps.plot_regime_map(ds)
    faces = {mcolors.to_hex(p.get_facecolor()) for p in fig.axes[0].patches if p.get_facecolor()[3] > 0}
    assert faces <= {mcolors.to_hex(c) for c in style.REGIME_COLORS.values()}
    matplotlib.pyplot.close("all")


def test_percent_strips_share_one_format(quick_panels):
    """The residual strips of Figs. 3/4 label every tick alike ("25%", "20%"; never "20.0%")."""
    fig = FIGURES["fig3"](quick_panels)
    fig.canvas.draw()
    labels = [t.get_text() for ax in fig.axes for t in ax.get_yticklabels() if "%" in t.get_text()]
    assert labels and all(re.fullmatch(r"−?\d+(\.\d*[1-9])?%", s) for s in labels), labels
    matplotlib.pyplot.close(fig)


def test_notes_go_to_the_caption_data(quick_panels):
    """Fig. 2's substitution of the caption's parameters is said in the figure's data, not inside its axes."""
    fig, data = plotting.figure_rates(quick_panels["fig2"])
    assert quick_panels["fig2"]["substituted"] and any("reach regime 1b" in n for n in data["notes"])
    inside = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert not inside
    matplotlib.pyplot.close(fig)


# --------------------------------------------------------------------------- log axes at any number of points
def test_two_point_log_atlas_is_drawn_logarithmic(tmp_path):
    """A log axis given as NAME=lo:hi:2:log is stored as log-spaced and drawn so (it was drawn linear, down to
    Kbar = -2: two values alone do not tell their spacing)."""
    base = h.Params.from_Kbar(3, 1.0, 2.0, h.draw_gamma(3, 0.2, 0.05, seed=1))
    opts = h.RunOptions(transient=0.0, window=24 * 2 * math.pi, n_sub=2)
    ds = atlas(base, parse_axis("F=1:100:2:log"), parse_axis("Kbar=0.1:10:2:log"), out=tmp_path / "a.zarr",
               starts=("rest",), options=opts, client="serial")
    assert ds.attrs["x_log"] == 1 and ds.attrs["y_log"] == 1
    assert ds["F"].attrs["spacing"] == "log" and ds["Kbar"].attrs["spacing"] == "log"
    fig = maps.plot_regime_map(ds)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    # the cell edges halve the log distances: 1 and 100 -> [0.1, 1000]; 0.1 and 10 -> [0.01, 100]
    assert ax.get_xlim() == pytest.approx((0.1, 1000.0)) and ax.get_ylim() == pytest.approx((0.01, 100.0))
    lin = atlas(base, parse_axis("F=1:100:2"), parse_axis("Kbar=0.1:10:2"), out=tmp_path / "b.zarr",
                starts=("rest",), options=opts, client="serial")
    assert lin.attrs["x_log"] == 0 and lin["F"].attrs["spacing"] == "linear"
    assert maps.plot_regime_map(lin).axes[0].get_xscale() == "linear"
    matplotlib.pyplot.close("all")


def test_two_point_log_sweep_is_drawn_logarithmic(tmp_path, capsys):
    out, png = tmp_path / "s.nc", tmp_path / "s.png"
    assert main(["sweep", *TINY, "--param", "F=1:4:2:log", "--out", str(out), "--figure", str(png)]) == 0
    capsys.readouterr()
    with xr.open_dataset(out) as ds:
        ds = ds.load()
    assert ds["F"].attrs["spacing"] == "log"
    assert maps.plot_hysteresis(ds).axes[-1].get_xscale() == "log"
    with Image.open(png) as im:
        assert im.size[0] == round(style.COLUMN_WIDTH * style.DPI)
    base = h.Params.from_Kbar(3, 0.5, 2.0, h.draw_gamma(3, 0.2, 0.05, seed=1))
    opts = h.RunOptions(transient=0.0, window=24 * 2 * math.pi, n_sub=2)
    lin = sweep(base, "F", [1.0, 4.0], options=opts, directions=("up",))
    assert lin["F"].attrs["spacing"] == "linear"
    matplotlib.pyplot.close("all")


def test_no_empty_axes(drawn):
    """Every axes that shows its frame shows data (the ring-down's regime-2 column had two empty axes)."""
    name, fig, _, _ = drawn
    for ax in fig.axes:
        if ax.axison and ax.get_visible() and ax.get_label() != "<colorbar>":
            assert ax.lines or ax.collections or ax.patches or ax.images, f"{name}: an empty axes"


def test_small_values_get_an_exponent(drawn):
    """Tick labels never spell out leading zeros ("-0.00005" on the hysteresis figure): an offset exponent instead."""
    name, fig, _, _ = drawn
    for ax in fig.axes:
        for t in ax.get_xticklabels() + ax.get_yticklabels():
            assert not re.search(r"0\.000", t.get_text()), f"{name}: tick {t.get_text()!r}"
