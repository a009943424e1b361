"""The atlas store scales: a 100 x 100 atlas of four starts is a few thousand files (at most one per point), and
each variable still opens with ``xr.open_zarr``."""

import os

import numpy as np
import pytest
import xarray as xr

import hmfreduced as h
from hmfreduced.studies import store
from hmfreduced.studies.record import run_with_record

N_GRID = 100
STARTS = ("rest", "corotating", "up", "down")


@pytest.mark.slow     # ~16 s: writes every chunk of a 100 x 100 store
def test_a_100_by_100_atlas_is_a_few_thousand_files(tmp_path):
    base = h.Params.from_Kbar(4, 0.8, 1.0, h.draw_gamma(4, 0.2, 0.05, seed=1, gamma1=0.22))
    x, y = ("F", np.geomspace(0.1, 300, N_GRID)), ("Kbar", np.geomspace(0.1, 100, N_GRID))
    opts = h.RunOptions(method="cvode", transient=50.0, window=4 * 12 * 2 * np.pi, n_sub=4)
    sp = store.spec(base, x, y, STARTS, "F", "rest", opts)
    out = tmp_path / "a.zarr"
    store.create(out, store.template(base, x, y, STARTS, sp, store.key(sp), opts), "Kbar", "F")
    _, rec = run_with_record(h.Params.from_Kbar(4, 0.8, 100.0, base.gamma), opts)
    w = store.Writer(out)
    # the worst case of a full atlas: every chunk of every variable written (one point in each 16 x 16 block, and
    # the corner cell, which ends the last, partial blocks); it made 2,497 files, 0.06 per point
    cells = sorted({(min(j, N_GRID - 1), min(i, N_GRID - 1)) for j in range(0, N_GRID + 15, 16)
                    for i in range(0, N_GRID + 15, 16)})
    for j, i in cells:
        w.write(j, i, 0, rec)
    n_files = sum(len(f) for _, _, f in os.walk(out))
    n_points = N_GRID * N_GRID * len(STARTS)
    assert n_files <= 5000 and n_files / n_points <= 1.0, n_files
    ds = xr.open_zarr(out)
    assert ds["w1_Omega"].shape == (N_GRID, N_GRID, len(STARTS))
    j, i = cells[-1]
    assert float(ds["w1_Omega"].values[j, i, 0]) == rec["w1_Omega"]
    assert int(ds["status"].values[j, i, 0]) == store.STATUS_DONE
    assert int(np.sum(ds["status"].values == store.STATUS_DONE)) == len(cells)
