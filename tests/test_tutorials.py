"""The tutorials run as written: every notebook of docs/tutorials/ executed with nbclient, one test each.

The notebooks are MyST markdown kept as text (jupytext's MyST format; myst-nb renders them in the site). Each is
read as the documentation build reads it, executed in a fresh kernel in a temporary folder, and must finish
without an error and without anything on stderr (a warning a reader would see is a defect of the tutorial). The
executed notebook is stored in the jupyter-cache the build reads (docs/_ext/notebooks.py), so that ``make docs``
after the tests renders these outputs instead of executing the notebooks a second time.
"""

from __future__ import annotations

import asyncio
import math
import sys
import time
from pathlib import Path

import jupytext
import numpy as np
import pytest
from jupyter_cache import get_cache
from jupyter_cache.base import CacheBundleIn
from myst_nb.core.read import read_myst_markdown_notebook
from nbclient import NotebookClient

import hmfreduced as h
from hmfreduced.studies.atlas import atlas
from hmfreduced.studies.store import STATUS_DONE

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_ext"))
from notebooks import CACHE, CELL_TIMEOUT, tutorial_paths  # noqa: E402


def _read(path: Path):
    """The notebook as the documentation build reads it (myst-nb: what its cache matches against)."""
    return read_myst_markdown_notebook(path.read_text(encoding="utf-8"), add_source_map=True, path=path)


def _code(nb) -> list[str]:
    return [cell.source.strip() for cell in nb.cells if cell.cell_type == "code"]


def _stderr(nb) -> list[str]:
    return [out.get("text", "") for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs
            if out.output_type == "stream" and out.name == "stderr"]


def test_there_are_tutorials():
    names = {p.stem for p in tutorial_paths()}
    assert {"fig3", "continuation", "atlas", "ringdown", "reduced", "branches", "stability", "design"} <= names, names


@pytest.mark.parametrize("path", tutorial_paths(), ids=lambda p: p.stem)
def test_tutorial_runs(path: Path, tmp_path: Path):
    nb = _read(path)
    # jupytext opens the same text as the same notebook (what a reader who runs it cell by cell gets)
    assert _code(jupytext.read(path)) == _code(nb)
    assert nb.metadata["kernelspec"]["name"] == "python3"
    # no timing in the cells' metadata: jupyter-cache hashes it, and the build would then find no match
    client = NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3", record_timing=False,
                            resources={"metadata": {"path": str(tmp_path)}})
    start = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - start
    assert _stderr(nb) == [], f"{path.name} printed to stderr"
    cache = get_cache(str(CACHE))
    cache.cache_notebook_bundle(CacheBundleIn(nb, str(path), data={"execution_seconds": elapsed}),
                                check_validity=False, overwrite=True)
    print(f"{path.name}: executed in {elapsed:.1f} s")


# ------------------------------------------------------------------------- what the notebooks need of the package
def test_atlas_stores_points_inside_a_running_event_loop(tmp_path: Path):
    """A Jupyter kernel executes cells in a thread whose asyncio loop is running; the atlas's store writes
    through zarr's asynchronous API and must not call asyncio.run there (the atlas tutorial failed so)."""
    base = h.Params.from_Kbar(4, 0.5, 10.0, h.draw_gamma(4, 0.2, 0.05, seed=1, gamma1=0.22))

    async def in_a_kernel():
        return atlas(base, ("F", [1.0, 10.0]), ("Kbar", [0.5]), out=tmp_path / "a.zarr", client="serial",
                     starts=("rest",), options=h.RunOptions(transient=60.0, window=4 * 12 * 2 * math.pi, n_sub=4))

    ds = asyncio.run(in_a_kernel())
    assert np.all(ds["status"].values == STATUS_DONE)
    assert np.all(np.isfinite(ds["w1_Omega"].values))
