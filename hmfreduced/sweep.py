"""Adiabatic sweeps along one parameter (continuation, hysteresis) and the record of one point.

A sweep is **one continuous history** (natural-parameter continuation): the first direction starts
from ``options.initial`` at the first value, and every later point's run starts at the previous
run's end time from its final state (``initial=previous_run``), so the force F sin(tau - theta_1) of
Eqs. (mot1)/(motn) keeps its phase across points; the second direction starts from where the first
ended. With ``directions=("up", "down")`` the parameter goes up from the lowest value and then comes
back down over the same values. A stationary state that exists on both sides of a switching point is
followed as long as it is stable, so the two directions can reach different regimes at the same
parameters: a hysteresis loop (e.g. oscillator 1's entrainment, the single-pendulum bistability of
Eq. (motphi) between locking and running, seen at weak coupling near F ~ gamma_1).

Every point records (:func:`point_record`) the numerical regime and the classifier's evidence
(:func:`hmfreduced.classify`), the mean frequencies, the rates of Eq. (rate) with their error bars,
the amplitudes of the regime (:func:`hmfreduced.validate.measure_amplitudes`) and the relative error
of each closed form of :mod:`hmfreduced.harmonic` (every source of ``harmonic.SOURCES``) of the
regime reached. For the Omega-set a rate's error is the RMS over n of the per-oscillator error
relative to the RMS of the numerical rates (individual rates cross zero at gamma_n = <gamma>), as in
:mod:`hmfreduced.validate`.

Axes (:data:`AXES`), applied in this order by :func:`point_params`:

* ``N``: the number of oscillators, Kbar kept; the Omega-set damping resampled at N-1 evenly spaced
  quantiles of the base's Omega-set damping and rescaled to its <gamma> and sigma_gamma (gamma_1
  kept). A sweep cannot continue a state across N.
* ``K`` or ``Kbar``: the coupling;
* ``F``: the force amplitude;
* ``gamma1``: oscillator 1's damping;
* ``gamma_mean``: the Omega-set's damping rescaled to this mean (its relative dispersion kept);
* ``sigma_gamma``: the Omega-set's deviations from <gamma> rescaled to this standard deviation.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

from .options import RunOptions
from .params import Params
from .regimes import REGIMES

__all__ = ["AXES", "DIRECTIONS", "point_params", "parse_axis", "check_axes", "point_record", "sweep",
           "sweep_history", "hysteresis", "report", "save_dataset", "RegimeMap", "regime_map"]

AXES = ("F", "K", "Kbar", "gamma1", "gamma_mean", "sigma_gamma", "N")
DIRECTIONS = ("up", "down")
_ORDER = ("N", "K", "Kbar", "F", "gamma1", "gamma_mean", "sigma_gamma")
TWO_PI = 2.0 * math.pi
# Amplitude fits use the last periods of the window (as hmfreduced.validate does).
FIT_PERIODS = 6
FIT_SAMPLES = 64
#: regime codes of ``regime_code`` (CF flags): the classifier's regimes, then failed and not run
REGIME_CODES = {r: i for i, r in enumerate(REGIMES)} | {"failed": -1}
NOT_RUN = -2


# --------------------------------------------------------------------------- axes
def _resample_gamma(base: Params, N: int) -> np.ndarray:
    if N == base.N:
        return base.gamma.copy()
    om = np.sort(base.gamma_omega)
    new = np.quantile(om, (np.arange(N - 1) + 0.5) / (N - 1))
    if new.size > 1 and new.std() > 0:
        new = base.gamma_mean + (new - new.mean()) * (base.sigma_gamma / new.std())
    else:
        new = np.full(N - 1, base.gamma_mean)
    return np.concatenate([[base.gamma1], new])


def point_params(base: Params, **values) -> Params:
    """``base`` with the axis values applied (see the module docstring for their meaning)."""
    for name in values:
        if name not in AXES:
            raise ValueError(f"unknown axis {name!r}; choose from {', '.join(AXES)}")
    if "K" in values and "Kbar" in values:
        raise ValueError("give K or Kbar as an axis, not both")
    p = base
    for name in _ORDER:
        if name not in values:
            continue
        v = values[name]
        if name == "N":
            if float(v) != int(v) or int(v) < 2:
                raise ValueError(f"axis N needs integers >= 2, got {v!r}")
            N = int(v)
            p = Params.from_Kbar(N, p.Kbar, p.F, _resample_gamma(p, N))
        elif name in ("K", "Kbar", "F"):
            p = p.replace(**{name: float(v)})
        elif name == "gamma1":
            g = p.gamma.copy()
            g[0] = float(v)
            p = p.replace(gamma=g)
        elif name == "gamma_mean":
            g = p.gamma.copy()
            g[1:] *= float(v) / g[1:].mean()
            p = p.replace(gamma=g)
        else:
            g = p.gamma.copy()
            s = float(np.std(g[1:]))
            if s == 0 and float(v) != 0:
                raise ValueError("axis sigma_gamma needs a base with dispersed Omega-set damping (sigma_gamma > 0)")
            m = g[1:].mean()
            g[1:] = m + (g[1:] - m) * (float(v) / s if s > 0 else 0.0)
            if np.any(g[1:] <= 0):
                raise ValueError(f"sigma_gamma = {float(v):g} makes some Omega-set damping non-positive "
                                 f"(<gamma> = {m:g}); use a smaller dispersion")
            p = p.replace(gamma=g)
    return p


def parse_axis(text: str) -> tuple[str, np.ndarray]:
    """'NAME=lo:hi:n[:log]' -> (NAME, n values from lo to hi, evenly or log-spaced); ValueError (one line)."""
    try:
        name, rng = text.split("=", 1)
        parts = rng.split(":")
        if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
            raise ValueError
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        raise ValueError(f"axis must look like NAME=lo:hi:n or NAME=lo:hi:n:log, got {text!r}") from None
    log = len(parts) == 4
    name = name.strip()
    if name not in AXES:
        raise ValueError(f"unknown axis {name!r} in {text!r}; choose from {', '.join(AXES)}")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"axis {text!r}: bounds must be finite")
    if n < 1:
        raise ValueError(f"axis {text!r}: need n >= 1 points")
    if log and (lo <= 0 or hi <= 0):
        raise ValueError(f"axis {text!r}: a log axis needs positive bounds")
    if hi < lo or (n > 1 and hi == lo):
        raise ValueError(f"axis {text!r}: empty range (need lo < hi for n > 1, lo <= hi always)")
    values = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
    if name == "N":
        values = np.round(values)
        if np.any(values < 2) or np.unique(values).size != values.size:
            raise ValueError(f"axis {text!r}: N values must be distinct integers >= 2, got {values.astype(int).tolist()}")
    return name, values


def check_axes(base: Params, axes) -> None:
    """ValueError (one line) unless every (name, values) axis is distinct and its extreme values give valid parameters."""
    names = [a[0] for a in axes]
    for name in names:
        if name not in AXES:
            raise ValueError(f"unknown axis {name!r}; choose from {', '.join(AXES)}")
    if len(set(names)) != len(names):
        raise ValueError(f"the same axis twice: {names}")
    if {"K", "Kbar"} <= set(names):
        raise ValueError("give K or Kbar as an axis, not both")
    for name, values in axes:
        values = np.asarray(values, dtype=float)
        if values.ndim != 1 or values.size < 1 or not np.all(np.isfinite(values)):
            raise ValueError(f"axis {name}: need a non-empty one-dimensional array of finite values")
    corners = [dict(zip(names, c)) for c in _corners([np.asarray(v, float) for _, v in axes])]
    for c in corners:
        try:
            point_params(base, **c)
        except ValueError as exc:
            raise ValueError(f"axis values {', '.join(f'{k}={v:g}' for k, v in c.items())}: {exc}") from None


def _corners(arrays):
    if not arrays:
        return [()]
    return [(v,) + rest for v in (arrays[0].min(), arrays[0].max()) for rest in _corners(arrays[1:])]


# --------------------------------------------------------------------------- one point
#: fields of :func:`point_record`: name -> (extra dimension or None, long name)
SCALARS = {
    "frequency_1": "mean frequency of oscillator 1, <theta_1'>",
    "frequency_omega": "mean frequency of the Omega-set, mean over n >= 2 of <theta_n'>",
    "frequency_omega_spread": "spread (max - min) of the Omega-set's mean frequencies",
    "slips_1": "phase slips of oscillator 1 behind the force over the window",
    "slips_Theta": "phase slips of the Omega-set's mean phase behind the force over the window",
    "R_min": "minimum order parameter R of the Omega-set at the sub-window boundaries (Eq. Z)",
    "R_mean": "mean order parameter R at the sub-window boundaries",
    "max_frequency_err": "largest error bar of the mean frequencies",
    "w1_Omega": "w_1^Omega, power from the Omega-set to oscillator 1 (Eq. rate)",
    "w1_Gamma": "w_1^Gamma, friction power of oscillator 1",
    "w1_F": "w_1^F, power of the force on oscillator 1",
    "w1_Omega_err": "averaging error of w_1^Omega", "w1_Gamma_err": "averaging error of w_1^Gamma",
    "w1_F_err": "averaging error of w_1^F",
    "wn_Omega_rms": "RMS over the Omega-set of w_n^Omega", "wn_Gamma_rms": "RMS over the Omega-set of w_n^Gamma",
    "wn_F_rms": "RMS over the Omega-set of w_n^F",
    "balance_max": "max over n of |w_n^Omega + w_n^Gamma + w_n^F| (0 in a stationary state)",
    "A": "measured amplitude A of Theta (1b, 2)", "nu": "measured precession frequency nu (1b, 2)",
    "a1": "measured amplitude a_1 of theta_1 (2)", "r": "measured r = (A/a_1)^2 (2)",
    "eta": "measured mean of eta = tau - theta_1 (1a, 1b)",
    "Phi": "measured mean lag Phi of the Omega-set behind the force (1a)",
    "t_start": "start time of the run", "t_end": "end time of the run",
    "nsteps": "accepted integration steps", "wall_time": "wall time of the run in s (machine-dependent)",
}
#: closed-form errors (dimension ``source``): relative, or for wn_* the RMS over n of the per-n error over the RMS
ERRORS = {
    "err_w1_Omega": "w_1^Omega", "err_w1_Gamma": "w_1^Gamma", "err_w1_F": "w_1^F",
    "err_wn_Omega": "w_n^Omega (RMS_n of err_n / RMS_n)", "err_wn_Gamma": "w_n^Gamma (RMS_n of err_n / RMS_n)",
    "err_wn_F": "w_n^F (RMS_n of err_n / RMS_n)",
    "err_A": "A", "err_nu": "nu", "err_a1": "a_1", "err_r": "r", "err_eta": "eta", "err_Phi": "Phi",
}
PER_OSCILLATOR = {"w_Omega": "w_n^Omega", "w_Gamma": "w_n^Gamma", "w_F": "w_n^F",
                  "frequency": "mean frequency <theta_n'>", "gamma": "damping gamma_n"}
# measured quantity -> closed-form quantity of harmonic.solve, per regime
_CLOSED_FORM_NAMES = {
    "1a": {"eta": "eta", "Phi": "Phi"},
    "1b": {"A": "A", "nu": "nu", "eta": "eta_mean"},
    "2": {"A": "A", "nu": "nu", "a1": "a1", "r": "r"},
}


def fit_t_eval(t_end: float) -> np.ndarray:
    """Trajectory sample times over the last FIT_PERIODS periods before ``t_end`` (for the amplitude fits)."""
    return np.linspace(t_end - FIT_PERIODS * TWO_PI, t_end, FIT_PERIODS * FIT_SAMPLES + 1)


def _rel(a: float, b: float) -> float:
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return math.nan
    return (a - b) / abs(b)


def _wrap(phase: float) -> float:
    """A phase lag reduced to [-pi, pi)."""
    return (phase + math.pi) % TWO_PI - math.pi


def _rms_rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = float(np.sqrt(np.mean(b ** 2)))
    if scale == 0 or not np.all(np.isfinite(a)):
        return math.nan
    return float(np.sqrt(np.mean(((a - b) / scale) ** 2)))


def failed_record(params: Params, reason: str) -> dict:
    """The record of a point whose run failed: regime 'failed', the reason, nothing else."""
    return {"regime": "failed", "reason": reason, "N": params.N, "gamma": np.asarray(params.gamma, float)}


def point_record(run) -> dict:
    """Everything one point of a sweep or atlas stores, from a full-model :class:`~hmfreduced.integrate.Run`.

    Keys: 'regime', 'reason' (str); the scalars of :data:`SCALARS`; the closed-form errors of
    :data:`ERRORS` as arrays over ``harmonic.SOURCES`` (nan where the regime reached has no such
    quantity, or for 'other'); the per-oscillator arrays of :data:`PER_OSCILLATOR` (shape (N,)); 'N'.
    The amplitudes need trajectory samples over the last periods (``t_eval=fit_t_eval(t_end)``).
    """
    from . import harmonic
    from .regimes import classify
    from .validate import measure_amplitudes

    p = run.params
    c = classify(run)
    rec = {"regime": c.regime, "reason": c.reason, "N": p.N,
           "frequency_1": c.frequency_1, "frequency_omega": c.frequency_omega_mean,
           "frequency_omega_spread": c.frequency_omega_spread, "slips_1": c.slips_1, "slips_Theta": c.slips_Theta,
           "R_min": c.R_min, "R_mean": c.R_mean, "max_frequency_err": c.max_frequency_err,
           "stationary": int(c.stationary)}
    for kind in ("Omega", "Gamma", "F"):
        w, e = getattr(run, f"w_{kind}"), getattr(run, f"w_{kind}_err")
        rec[f"w1_{kind}"], rec[f"w1_{kind}_err"] = float(w[0]), float(e[0])
        rec[f"wn_{kind}_rms"] = float(np.sqrt(np.mean(w[1:] ** 2)))
        rec[f"w_{kind}"] = np.asarray(w, float).copy()
    rec["frequency"] = np.asarray(run.frequency, float).copy()
    rec["gamma"] = np.asarray(p.gamma, float).copy()
    rec["balance_max"] = float(np.max(np.abs(run.balance)))
    rec.update(t_start=float(run.t_start), t_end=float(run.t_end), nsteps=float(run.stats["nsteps"]),
               wall_time=float(run.stats["wall_time"]))
    for q in ("A", "nu", "a1", "r", "eta", "Phi"):
        rec[q] = math.nan
    errs = {k: np.full(len(harmonic.SOURCES), np.nan) for k in ERRORS}
    if c.regime in harmonic.REGIMES:
        names = _CLOSED_FORM_NAMES[c.regime]
        measured = measure_amplitudes(run, c.regime) if run.t.size >= 8 else {}
        for q in names:
            if q in measured:
                v = float(measured[q])
                # eta and Phi are phase lags: the unwrapped phases carry the 2 pi m of the slips of the transient
                rec[q] = _wrap(v) if q in ("eta", "Phi") else v
        for s, src in enumerate(harmonic.SOURCES):
            sol = harmonic.solve(p, c.regime, source=src)
            for kind in ("Omega", "Gamma", "F"):
                a, b = np.asarray(getattr(sol, f"w_{kind}"), float), getattr(run, f"w_{kind}")
                errs[f"err_w1_{kind}"][s] = _rel(float(a[0]), float(b[0]))
                errs[f"err_wn_{kind}"][s] = _rms_rel(a[1:], b[1:])
            for q, cf in names.items():
                errs[f"err_{q}"][s] = _rel(float(sol.quantities[cf]), rec[q])
    rec.update(errs)
    return rec


def _run_with_record(params: Params, opts: RunOptions):
    """(run or None, record): one full-model run with the samples the amplitude fits need."""
    from .full import simulate
    from .integrate import SolverError

    T, W = opts.resolve(params)
    init = opts.initial
    t0 = opts.t0 if opts.t0 is not None else (float(init.t_end) if hasattr(init, "t_end") else 0.0)
    try:
        run = simulate(params, opts, t_eval=fit_t_eval(t0 + T + W))
    except (SolverError, ValueError, ArithmeticError) as exc:  # a failed point is recorded, not fatal
        return None, failed_record(params, f"{type(exc).__name__}: {exc}")
    return run, point_record(run)


# --------------------------------------------------------------------------- the sweep
def sweep_history(base: Params, axis: str, values, *, directions=DIRECTIONS, options: RunOptions | None = None,
                  fixed: dict | None = None, progress=None) -> dict:
    """Run one continuous history along ``axis``: {direction: [record per value, in ascending order]}.

    ``values`` are ascending; "up" visits them in that order, "down" in reverse, each direction
    continuing from where the previous one ended (the first from ``options.initial``). ``fixed``
    holds the other axes' values. A failed point is recorded and the history continues from the
    last successful run. ``progress(direction, value, record)`` is called after every point.
    """
    opts = RunOptions.build(options, progress=False, checkpoint=None)
    values = np.asarray(values, dtype=float)
    if axis not in AXES:
        raise ValueError(f"unknown axis {axis!r}; choose from {', '.join(AXES)}")
    if axis == "N":
        raise ValueError("a sweep along N cannot continue a state from one N to another")
    if values.ndim != 1 or values.size < 1 or np.any(np.diff(values) <= 0):
        raise ValueError("sweep values must be a non-empty increasing sequence")
    dirs = tuple(directions)
    if not dirs or any(d not in DIRECTIONS for d in dirs):
        raise ValueError(f"directions must be a non-empty sequence of {', '.join(DIRECTIONS)}, got {directions!r}")
    fixed = dict(fixed or {})
    out, prev = {}, opts.initial
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=len(dirs) * len(values), desc=f"sweep {axis}", unit="point", file=sys.stderr, leave=False)
    for d in dirs:
        order = range(values.size) if d == "up" else range(values.size - 1, -1, -1)
        recs = [None] * values.size
        for i in order:
            p = point_params(base, **fixed, **{axis: values[i]})
            run, rec = _run_with_record(p, opts.replace(initial=prev))
            rec["order"] = float(len(out) * values.size + (i if d == "up" else values.size - 1 - i))
            recs[i] = rec
            if run is not None:
                prev = run
            if bar is not None:
                bar.update(1)
            if progress is not None:
                progress(d, float(values[i]), rec)
        out[d] = recs
    if bar is not None:
        bar.close()
    return out


def sweep(base: Params, axis: str, values, *, directions=DIRECTIONS, options: RunOptions | None = None,
          fixed: dict | None = None, progress=None):
    """An adiabatic sweep as an ``xarray.Dataset`` with dimensions (``direction``, ``axis``) (+ ``oscillator``, ``source``).

    See :func:`sweep_history` for the history; :func:`hysteresis` for the branches, switching points
    and loops (also in ``Dataset.attrs['hysteresis']`` as JSON).
    """
    import json

    values = np.asarray(values, dtype=float)
    opts = RunOptions.build(options)
    hist = sweep_history(base, axis, values, directions=directions, options=opts, fixed=fixed, progress=progress)
    dirs = list(hist)
    ds = empty_dataset({"direction": np.array(dirs, dtype=object), axis: values},
                       max(r.get("N", base.N) for recs in hist.values() for r in recs))
    ds[axis].attrs.update(_axis_attrs(axis))
    for di, d in enumerate(dirs):
        for i, rec in enumerate(hist[d]):
            fill(ds, {"direction": di, axis: i}, rec)
    ds.attrs.update(dataset_attrs(base, opts) | {
        "title": f"hmfreduced adiabatic sweep along {axis} (Sosa & Zanette, PRE 102, 2020, Eqs. mot1/motn)",
        "sweep_axis": axis, "directions": ",".join(dirs), "fixed": json.dumps(dict(fixed or {})),
        "history": "one continuous history: each point continues the previous point's run (initial=Run), "
                   "the first direction from the initial condition, the next from where the previous ended"})
    ds.attrs["hysteresis"] = json.dumps(hysteresis(ds))
    return ds


def _axis_attrs(axis: str) -> dict:
    names = {"F": "force amplitude F", "K": "coupling K", "Kbar": "coupling Kbar = (N-1) K / N",
             "gamma1": "damping gamma_1 of oscillator 1", "gamma_mean": "mean damping <gamma> of the Omega-set",
             "sigma_gamma": "standard deviation sigma_gamma of the Omega-set damping", "N": "number of oscillators N"}
    return {"long_name": names[axis], "units": "1"}


def dataset_attrs(base: Params, options: RunOptions) -> dict:
    """Parameters, settings and the package version, as Dataset attributes (JSON text for structures)."""
    import json

    from . import __version__
    from ._io import json_default
    from .harmonic import LESS, MUCH_LESS, SMALL, SOURCES

    d = options.to_dict()
    d.pop("progress", None)
    d.pop("checkpoint", None)
    return {"hmfreduced_version": __version__, "base_params": json.dumps(base.to_dict(), default=json_default),
            "run_options": json.dumps(d, default=json_default), "N": base.N, "K": base.K, "Kbar": base.Kbar,
            "F": base.F, "gamma1": base.gamma1, "gamma_mean": base.gamma_mean, "sigma_gamma": base.sigma_gamma,
            "sources": ",".join(SOURCES), "MUCH_LESS": MUCH_LESS, "LESS": LESS, "SMALL": SMALL,
            "Conventions": "CF-1.10", "references": "R. I. Sosa and D. H. Zanette, Phys. Rev. E 102 (2020)"}


# --------------------------------------------------------------------------- datasets
def empty_dataset(lead: dict, n_osc: int):
    """A Dataset of not-yet-run points on the leading dimensions ``lead`` ({name: coordinate values})."""
    import xarray as xr

    from .harmonic import SOURCES

    dims = tuple(lead)
    shape = tuple(len(v) for v in lead.values())
    data = {
        "regime": (dims, np.full(shape, "", dtype=object), {"long_name": "regime reached (1a, 1b, 2, other, failed; "
                                                            "'' not run)"}),
        "regime_code": (dims, np.full(shape, NOT_RUN, dtype="i1"),
                        {"long_name": "regime code", "flag_values": np.array([NOT_RUN, -1, 0, 1, 2, 3], "i1"),
                         "flag_meanings": "not_run failed regime_1a regime_1b regime_2 other"}),
        "reason": (dims, np.full(shape, "", dtype=object),
                   {"long_name": "the classifier's reason, or why the run failed"}),
        "stationary": (dims, np.full(shape, -1, dtype="i1"),
                       {"long_name": "stationary over the window (1), not (0), not run (-1)"}),
        "order": (dims, np.full(shape, np.nan), {"long_name": "position of the point in its history"}),
        "n_oscillators": (dims, np.full(shape, -1, dtype="i4"), {"long_name": "number of oscillators N of the point"}),
    }
    for k, ln in SCALARS.items():
        data[k] = (dims, np.full(shape, np.nan), {"long_name": ln, "units": "s" if k == "wall_time" else "1"})
    for k, ln in ERRORS.items():
        data[k] = (dims + ("source",), np.full(shape + (len(SOURCES),), np.nan),
                   {"long_name": f"relative error of the closed form of {ln} of the regime reached"})
    for k, ln in PER_OSCILLATOR.items():
        data[k] = (dims + ("oscillator",), np.full(shape + (n_osc,), np.nan), {"long_name": ln, "units": "1"})
    coords = {name: (name, np.asarray(v)) for name, v in lead.items()}
    coords["source"] = ("source", np.array(SOURCES, dtype=object), {"long_name": "closed-form source (harmonic.SOURCES)"})
    coords["oscillator"] = ("oscillator", np.arange(1, n_osc + 1), {"long_name": "oscillator n (1: the forced one)"})
    return xr.Dataset(data, coords=coords)


def record_arrays(rec: dict, n_osc: int) -> dict:
    """{variable: value} of one point, as stored (strings, codes, padded per-oscillator arrays)."""
    out = {"regime": rec["regime"], "reason": rec.get("reason", ""),
           "regime_code": REGIME_CODES.get(rec["regime"], -1), "stationary": int(rec.get("stationary", -1)),
           "order": rec.get("order", math.nan), "n_oscillators": int(rec.get("N", -1))}
    for k in SCALARS:
        out[k] = float(rec.get(k, math.nan))
    from .harmonic import SOURCES
    for k in ERRORS:
        out[k] = np.asarray(rec.get(k, np.full(len(SOURCES), np.nan)), float)
    for k in PER_OSCILLATOR:
        a = np.full(n_osc, np.nan)
        if k in rec:
            v = np.asarray(rec[k], float)
            a[:v.size] = v
        out[k] = a
    return out


def fill(ds, index: dict, rec: dict) -> None:
    """Write one point's record into ``ds`` at the integer position ``index`` ({dim: i})."""
    for k, v in record_arrays(rec, ds.sizes["oscillator"]).items():
        ds[k][index] = v


def save_dataset(ds, path) -> None:
    """Write ``ds`` atomically: a .zarr folder or a netCDF-4 file (h5netcdf); strings become fixed-width."""
    import shutil
    import tempfile

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = ds.copy()
    for k in list(out.variables):
        if out[k].dtype.kind in "OT":       # object or numpy 2 StringDType (what open_zarr returns)
            v = out[k]
            fixed = np.array([str(x) for x in np.asarray(v.values).ravel()], dtype=str).reshape(v.shape)
            out[k] = v.copy(data=fixed) if k not in out.dims else (v.dims, fixed, v.attrs)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp"))
    try:
        target = tmp / path.name
        if path.suffix == ".zarr":
            for k in list(out.variables):
                if out[k].dtype.kind == "U":
                    out[k] = out[k].astype(object)
            out.to_zarr(target, mode="w-", consolidated=True, zarr_format=2)
        else:
            enc = {k: {"compression": "gzip", "compression_opts": 4} for k, v in out.data_vars.items()
                   if v.dtype.kind in "fiu" and v.ndim}
            out.to_netcdf(target, engine="h5netcdf", encoding=enc)
        if path.exists():
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()
        os.replace(target, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# --------------------------------------------------------------------------- hysteresis
def _runs(labels):
    """[(label, first index, last index)] of the runs of equal consecutive labels."""
    out = []
    for i, lab in enumerate(labels):
        if out and out[-1][0] == lab:
            out[-1][2] = i
        else:
            out.append([lab, i, i])
    return [tuple(r) for r in out]


def hysteresis(ds) -> dict:
    """Branches, switching points and hysteresis loops of a sweep Dataset.

    * ``branches``: per direction, [{regime, from, to}] (parameter ranges of constant regime);
    * ``switches``: per direction, [{from_regime, to_regime, between: [a, b]}] in the order visited;
    * ``loops``: [{from, to, regimes: {direction: [regimes over the range]}}]: the ranges of consecutive
      values where the directions reach different regimes (points where either failed are skipped).
    """
    axis = ds.attrs.get("sweep_axis") or [d for d in ds["regime"].dims if d != "direction"][0]
    x = np.asarray(ds[axis].values, dtype=float)
    dirs = [str(d) for d in ds["direction"].values]
    reg = {d: [str(v) for v in ds["regime"].sel(direction=d).values] for d in dirs}
    out = {"axis": axis, "branches": {}, "switches": {}, "loops": []}
    for d in dirs:
        out["branches"][d] = [{"regime": lab, "from": float(x[a]), "to": float(x[b])} for lab, a, b in _runs(reg[d])]
        seq = list(range(x.size)) if d == "up" else list(range(x.size - 1, -1, -1))
        sw = []
        for i, j in zip(seq[:-1], seq[1:]):
            if reg[d][i] != reg[d][j]:
                sw.append({"from_regime": reg[d][i], "to_regime": reg[d][j], "between": [float(x[i]), float(x[j])]})
        out["switches"][d] = sw
    if len(dirs) >= 2:
        a, b = dirs[0], dirs[1]
        differ = [reg[a][i] != reg[b][i] and "failed" not in (reg[a][i], reg[b][i]) for i in range(x.size)]
        for flag, i, j in _runs(differ):
            if flag:
                out["loops"].append({"from": float(x[i]), "to": float(x[j]),
                                     "regimes": {d: reg[d][i:j + 1] for d in (a, b)}})
    return out


def report(ds) -> str:
    """Readable report of a sweep: per direction the regimes and frequencies; branches, switches, loops."""
    h = hysteresis(ds)
    axis = h["axis"]
    lines = []
    for d in ds["direction"].values:
        d = str(d)
        sub = ds.sel(direction=d)
        lines.append(f"{d}:")
        lines.append(f"  {axis:>10s}  regime  {'freq_1':>10s}  {'freq_Omega':>10s}  {'w_1^Omega':>11s}  "
                     f"{'err w1O paper':>13s}")
        idx = range(ds.sizes[axis]) if d == "up" else range(ds.sizes[axis] - 1, -1, -1)
        for i in idx:
            s = sub.isel({axis: i})
            e = float(s["err_w1_Omega"].sel(source="paper"))
            lines.append(f"  {float(s[axis]):10.4g}  {str(s['regime'].values):>6s}  {float(s['frequency_1']):10.6f}  "
                         f"{float(s['frequency_omega']):10.6f}  {float(s['w1_Omega']):11.4e}  "
                         f"{'—' if not math.isfinite(e) else format(e, '13.2e')}")
        br = ", ".join(f"{b['regime']} [{b['from']:.4g}, {b['to']:.4g}]" for b in h["branches"][d])
        lines.append(f"  branches: {br}")
        sw = "; ".join(f"{s['from_regime']} -> {s['to_regime']} between {s['between'][0]:.4g} and {s['between'][1]:.4g}"
                       for s in h["switches"][d]) or "none"
        lines.append(f"  switching points: {sw}")
    if h["loops"]:
        for lp in h["loops"]:
            regs = "; ".join(f"{d}: {'/'.join(sorted(set(r)))}" for d, r in lp["regimes"].items())
            lines.append(f"hysteresis loop: {axis} in [{lp['from']:.4g}, {lp['to']:.4g}] ({regs})")
    else:
        lines.append("hysteresis loops: none (the directions reach the same regime at every value)")
    return "\n".join(lines)


# --------------------------------------------------------------------------- regime map (old interface)
class RegimeMap:
    """Regimes on the grid ``x`` (columns) by ``y`` (rows); ``code`` indexes :data:`REGIMES` (-1: failed)."""

    def __init__(self, ds, x_name, y_name, start):
        self.dataset = ds
        sel = ds.sel(start=start)
        self.x_name, self.y_name = x_name, y_name
        self.x, self.y = np.asarray(ds[x_name].values), np.asarray(ds[y_name].values)
        self.code = np.asarray(sel["regime_code"].transpose(y_name, x_name).values, dtype=int)
        self.frequency_1 = np.asarray(sel["frequency_1"].transpose(y_name, x_name).values)
        self.frequency_omega = np.asarray(sel["frequency_omega"].transpose(y_name, x_name).values)
        self.w1_Omega = np.asarray(sel["w1_Omega"].transpose(y_name, x_name).values)

    def counts(self) -> dict:
        return {r: int(np.sum(self.code == i)) for i, r in enumerate(REGIMES)} | {"failed": int(np.sum(self.code < 0))}


def regime_map(base: Params, x, y, *, out, run_options: dict | None = None, processes: int | None = None,
               progress=True, client=None) -> RegimeMap:
    """The regime reached from ``run_options['initial']`` on a grid of two parameters (a one-start atlas).

    A thin wrapper over :func:`hmfreduced.atlas.atlas`: the store is ``out`` with the suffix .zarr
    (resumable), and ``out`` (.npz) receives the regime codes for older readers.
    """
    from ._io import atomic_write
    from .atlas import atlas

    run_options = dict(run_options or {})
    initial = run_options.pop("initial", "rest")
    opts = RunOptions(**run_options)
    start = initial if isinstance(initial, str) else "given"
    out = Path(out)
    store = out.with_suffix(".zarr")
    say = (lambda s: None) if not callable(progress) else progress
    ds = atlas(base, x, y, starts=(start,), initial="rest" if isinstance(initial, str) else initial, options=opts,
               out=store, workers=processes, client=client, on_event=say)
    m = RegimeMap(ds, x[0], y[0], start)
    atomic_write(out, lambda fh: np.savez(fh, x_name=np.array(m.x_name), x=m.x, y_name=np.array(m.y_name), y=m.y,
                                          code=m.code, regimes=np.array(REGIMES), frequency_1=m.frequency_1,
                                          frequency_omega=m.frequency_omega, w1_Omega=m.w1_Omega))
    return m

