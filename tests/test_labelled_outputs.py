"""Labelled outputs: every variable of every file the package writes carries CF-style units and long names.

Files: the trajectory (Run.to_xarray, ``simulate --trajectory``), sweeps (``sweep --out``), the atlas, the ring-down
(RingDown.to_xarray, ``ringdown --out``), comparisons (Validation.to_xarray / to_pandas / CSV). Checked: a long name
on every variable and coordinate, units on every number that is not a flag (UDUNITS: "1", "rad", "s"; tau in "1"
with a long name saying omega t), flags with their values and meanings, error variables linked by
``ancillary_variables`` to variables that exist, the phases said unwrapped (and unwrapped), compressed netCDF that
reads back exactly, short attributes (no list of N numbers), and the energies and tables against independent sums.
"""

from __future__ import annotations

import csv
import io
import json
import math

import h5py
import numpy as np
import pytest
import xarray as xr

import hmfreduced as h
from hmfreduced._io import netcdf_bytes, write_netcdf
from hmfreduced.cli import main
from hmfreduced.studies.atlas import atlas
from hmfreduced.studies.axes import parse_axis
from hmfreduced.studies.compare import num
from hmfreduced.studies.record import dataset_base
from hmfreduced.studies.ringdown import ringdown_run
from hmfreduced.studies.validate import validate

TWO_PI = 2 * math.pi
UNITS = {"1", "rad", "s"}
# an attribute longer than this is no readable attribute (a list of N numbers was ~2300 characters at N = 100)
MAX_ATTR_CHARS = 400
P = ["--N", "3", "--Kbar", "0.5", "--F", "2", "--seed", "1"]
R = ["--transient", "0", "--window", str(24 * TWO_PI), "--n-sub", "2"]


def _params(N=5):
    return h.Params.from_Kbar(N, 0.8, 100.0, h.draw_gamma(N, 0.2, 0.05, seed=1))


@pytest.fixture(scope="module")
def run():
    p = _params()
    T, W = 40 * TWO_PI, 4 * 12 * TWO_PI
    return h.simulate(p, transient=T, window=W, n_sub=4, t_eval=np.linspace(T, T + W, 2001))


def check_labels(ds) -> None:
    """The CF checks every labelled Dataset passes."""
    for name, v in ds.variables.items():
        assert v.attrs.get("long_name"), f"{name}: no long_name"
        if "flag_values" in v.attrs:
            assert len(v.attrs["flag_values"]) == len(v.attrs["flag_meanings"].split()), name
            assert "units" not in v.attrs, f"{name}: a flag has no units"
        elif v.dtype.kind in "fiu":
            assert v.attrs.get("units") in UNITS, f"{name}: units {v.attrs.get('units')!r}"
        for anc in v.attrs.get("ancillary_variables", "").split():
            assert anc in ds.variables, f"{name}: ancillary {anc} missing"
    assert ds.attrs["Conventions"].startswith("CF-")
    if "tau" in ds.coords:
        assert ds["tau"].attrs["units"] == "1" and "omega t" in ds["tau"].attrs["long_name"]
    for k, v in ds.attrs.items():
        record = _json_record(v)
        if record is not None:
            # a structured record the package reads back (a sweep's switching points, its hysteresis summary) may
            # be long, but holds no per-oscillator list: those belong in variables
            assert _longest_number_list(record) <= MAX_LIST, f"attribute {k}: a list of numbers in a record"
        else:
            assert len(str(v)) <= MAX_ATTR_CHARS, f"attribute {k}: {len(str(v))} characters"


# the longest list of numbers a structured attribute may hold (a bracket, an interval: a few numbers)
MAX_LIST = 8


def _json_record(value):
    """The value as a JSON object or list of objects, or None if it is not one."""
    try:
        parsed = json.loads(value) if isinstance(value, str) else None
    except ValueError:
        return None
    if isinstance(parsed, dict) or (isinstance(parsed, list) and parsed and all(isinstance(x, dict) for x in parsed)):
        return parsed
    return None


def _longest_number_list(obj) -> int:
    if isinstance(obj, dict):
        return max((_longest_number_list(v) for v in obj.values()), default=0)
    if isinstance(obj, list):
        own = len(obj) if obj and all(isinstance(x, (int, float)) for x in obj) else 0
        return max([own] + [_longest_number_list(x) for x in obj])
    return 0


# --------------------------------------------------------------------------- trajectories
def test_trajectory_is_labelled_and_unwrapped(run):
    ds = run.to_xarray()
    check_labels(ds)
    for k in ("w_Omega", "w_Gamma", "w_F", "frequency"):
        assert ds[k].attrs["ancillary_variables"] == f"{k}_err"
    assert "unwrapped" in ds.attrs["phases"] and "unwrapped" in ds["theta"].attrs["long_name"]
    th = ds["theta"].values
    # regime 1b: oscillator 1 turns with the force, its phase grows by the window's 4 x 12 periods, continuously
    assert np.ptp(th[:, 0]) > 40 * TWO_PI and np.max(np.abs(np.diff(th, axis=0))) < math.pi
    assert np.max(np.abs(np.diff(ds["Theta"].values))) < math.pi


def test_trajectory_netcdf_is_compressed_and_exact(run, tmp_path):
    ds = run.to_xarray()
    path = tmp_path / "t.nc"
    write_netcdf(ds, path)
    with h5py.File(path) as f:
        for name in ("theta", "dtheta", "R", "Theta", "w_Omega"):
            assert f[name].compression == "gzip" and f[name].shuffle, name
    assert path.stat().st_size < len(bytes(ds.to_netcdf(engine="h5netcdf")))
    with xr.open_dataset(path) as back:
        back = back.load()
    for name in ds.variables:
        assert np.array_equal(back[name].values, ds[name].values, equal_nan=True), name
        assert back[name].attrs == ds[name].attrs, name


def test_simulate_trajectory_file(tmp_path, capsys):
    path = tmp_path / "t.nc"
    assert main(["simulate", *P, *R, "--trajectory", str(path), "--every", "0.5", "--quiet"]) == 0
    capsys.readouterr()
    with xr.open_dataset(path) as ds:
        check_labels(ds.load())
    with h5py.File(path) as f:
        assert f["theta"].compression == "gzip"


# --------------------------------------------------------------------------- sweeps and atlases
def test_sweep_file_is_labelled_with_its_base(tmp_path, capsys):
    path = tmp_path / "s.nc"
    assert main(["sweep", *P, *R, "--param", "F=1:2:2", "--out", str(path)]) == 0
    capsys.readouterr()
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    check_labels(ds)
    for k in ("w1_Omega", "w1_Gamma", "w1_F"):
        assert ds[k].attrs["ancillary_variables"] == f"{k}_err"
    base = dataset_base(ds)
    assert base == h.Params.from_Kbar(3, 0.5, 2.0, h.draw_gamma(3, 0.2, 0.05, seed=1))
    assert "gamma" not in json.loads(ds.attrs["base_params"])
    with h5py.File(path) as f:
        assert f["w_Omega"].compression == "gzip"


def test_atlas_is_labelled(tmp_path):
    base = h.Params.from_Kbar(3, 0.5, 2.0, h.draw_gamma(3, 0.2, 0.05, seed=1))
    ds = atlas(base, parse_axis("F=1:2:2"), parse_axis("Kbar=0.5:1:2"), out=tmp_path / "a.zarr", starts=("rest",),
               options=h.RunOptions(transient=0.0, window=24 * TWO_PI, n_sub=2), client="serial")
    check_labels(ds)
    assert dataset_base(ds) == base
    assert "base" not in json.loads(ds.attrs["atlas_spec"])


def test_committed_files_still_give_their_base():
    """Files written before the base damping became a variable hold it in the attribute: still read."""
    with xr.open_dataset("docs/atlas/sweep_F_Kbar0.1_N100.nc") as ds:
        base = dataset_base(ds)
    assert base.N == 100 and base.Kbar == pytest.approx(0.1) and base.gamma.shape == (100,)


# --------------------------------------------------------------------------- ring-down
def test_ringdown_dataset_energy_and_ledger(run):
    p = run.params
    rd = ringdown_run(p, run, duration=30.0)
    ds = rd.to_xarray()
    check_labels(ds)
    assert ds["E"].attrs["ancillary_variables"] == "ledger_residual"
    th, dth = ds["theta"].values, ds["dtheta"].values
    # the energy of the module docstring from the phases alone: kinetic + pair energy of oscillator 1 with the
    # Omega-set + the Omega-set's internal energy
    Z = np.exp(1j * th[:, 1:]).mean(axis=1)
    Rz, Th = np.abs(Z), np.angle(Z)
    E = (0.5 * (dth ** 2).sum(axis=1) + p.Kbar * (1 - Rz * np.cos(th[:, 0] - Th))
         + (p.N - 1) * p.Kbar * (1 - Rz ** 2) / 2)
    assert np.allclose(ds["E"].values, E, rtol=1e-12, atol=1e-12 * E.max())
    resid = ds["E"].values - ds["E"].values[0] - (ds["W_Gamma"].values.sum(axis=1) + ds["W_F"].values[:, 0])
    assert np.allclose(ds["ledger_residual"].values, resid, rtol=0, atol=1e-14 * E.max())
    assert np.all(np.isnan(ds["eps"].values[:, 0])) and np.allclose(ds["eps"].values[:, 1:], rd.eps)
    back = xr.open_dataset(io.BytesIO(netcdf_bytes(ds)), engine="h5netcdf").load()
    assert np.array_equal(back["W_Omega"].values, ds["W_Omega"].values)


# --------------------------------------------------------------------------- comparisons
@pytest.fixture(scope="module")
def validation():
    p = _params()
    return validate(p, "1b", transient=40 * TWO_PI, window=8 * 12 * TWO_PI)


def test_validation_csv_is_numeric_in_full_precision(validation):
    rows = list(csv.DictReader(io.StringIO(validation.to_csv())))
    assert [r["quantity"] for r in rows] == [r.quantity for r in validation.rows]
    for got, row in zip(rows, validation.rows):
        d = row.to_dict()
        assert got["full"] == ("" if d["full"] is None else repr(d["full"]))
        if d["full"] is not None:
            assert float(got["full"]) == d["full"]                      # round trip: every digit
        for src, v in d["total_err"].items():
            cell = got[f"total_err_{src.replace('-', '_')}"]
            assert (cell == "") if v is None else float(cell) == v


def test_validation_to_pandas_and_to_xarray(validation):
    df = validation.to_pandas()
    assert list(df.index) == [r.quantity for r in validation.rows]
    assert all(df[c].dtype == np.float64 for c in df.columns if c != "note")
    for q, row in zip(df.index, validation.rows):
        assert (df.loc[q, "full"] == row.full) if num(row.full) is not None else np.isnan(df.loc[q, "full"])
    ds = validation.to_xarray()
    check_labels(ds)
    assert ds.sizes["quantity"] == len(validation.rows) and ds["full"].attrs["ancillary_variables"] == "full_err"
    assert np.array_equal(ds["full"].values, df["full"].values, equal_nan=True)
    assert ds.attrs["regime"] == "1b"
