"""The bifurcation diagrams (hmfreduced.plotting.bifurcation) and their place in the main job
(hmfreduced.pipeline.bifurcation_figure): drawn from branches and sweep Datasets, one column each, in the package's
style; nothing drawn, and said so, when the branches are missing."""

from __future__ import annotations

import math
from dataclasses import replace

import matplotlib.image as mpimg
import numpy as np
import pytest

from hmfreduced import pipeline
from hmfreduced.cases import CASES
from hmfreduced.plotting import bifurcation
from hmfreduced.solve.options import RunOptions
from hmfreduced.studies.branches import branches
from hmfreduced.studies.record import save_dataset
from hmfreduced.studies.sweep import sweep


@pytest.fixture(scope="module")
def data():
    p = replace(CASES["fig3A"], N=6, Kbar=0.1).params()
    ds = branches(p, "F", 0.2, 1.15, harmonics=3, starts=(0.3, 0.5))
    opts = RunOptions(transient=200.0, window=4 * 12 * 2 * math.pi, n_sub=4)
    sw = sweep(p, "F", np.array([0.25, 1.1]), directions=("up", "down"), options=opts)
    return ds, sw


def test_diagram_draws_every_branch_and_special_point(data, tmp_path):
    ds, sw = data
    fig = bifurcation.plot_bifurcation([(ds, sw), (ds, None)], tmp_path / "bif")
    axes = np.array(fig.axes).reshape(len(bifurcation.ROWS), 2)
    n_special = ds.sizes["special"]
    # every special point is marked once per row where its quantity is defined (the lag only on locked branches)
    markers = [ln for ln in axes[1, 1].lines if ln.get_marker() in ("D", "X", "*")]
    assert n_special >= 2 and len(markers) == n_special
    dashed = [ln for ln in axes[1, 1].lines if ln.get_linestyle() == "--"]
    assert dashed, "the unstable parts are drawn dashed"
    # the sweep's points are on the first column only
    sweep_marks = [ln for ln in axes[0, 0].lines if ln.get_marker() in ("^", "v")]
    assert sweep_marks and not [ln for ln in axes[0, 1].lines if ln.get_marker() in ("^", "v")]
    png = mpimg.imread(tmp_path / "bif.png")
    assert (tmp_path / "bif.pdf").stat().st_size > 0
    width_in = png.shape[1] / 300
    assert 6.0 < width_in <= 7.2          # PRE's double column at 300 dpi (tight bounding box)


def test_pipeline_draws_from_committed_files_or_says_they_are_missing(data, tmp_path):
    ds, sw = data
    said = []
    assert pipeline.bifurcation_figure(tmp_path / "branches", tmp_path / "atlas", say=said.append) == []
    assert "missing" in said[-1] and "docs/branches/compute.py" in said[-1]
    bdir, adir = tmp_path / "branches", tmp_path / "atlas"
    bdir.mkdir()
    adir.mkdir()
    for name, _ in pipeline.BRANCH_DATA:
        save_dataset(ds, bdir / name)
    save_dataset(sw, adir / pipeline.SWEEP_DATA)       # one sweep present, the other missing: its column has none
    out = pipeline.bifurcation_figure(bdir, adir, say=said.append)
    assert [p.name for p in out] == ["bifurcation.png", "bifurcation.pdf"] and all(p.exists() for p in out)
