"""The record of one point of a sweep or an atlas, and the labelled datasets that hold many.

Every point records (:func:`point_record`) the numerical regime and the classifier's evidence
(:func:`hmfreduced.classify`), the mean frequencies, the rates of Eq. (7) (rate) with their error bars, the amplitudes
of the regime (:func:`hmfreduced.studies.measure.measure_amplitudes`) and the relative error of each closed form of
:mod:`hmfreduced.harmonic` (every source of ``harmonic.SOURCES``) of the regime reached. For the Omega-set a rate's
error is the RMS over n of the per-oscillator error relative to the RMS of the numerical rates (individual rates
cross zero at gamma_n = <gamma>), as in :mod:`hmfreduced.studies.validate`. :func:`empty_dataset`,
:func:`record_arrays`, :func:`fill` and :func:`save_dataset` put records into xarray Datasets (CF-style attributes).

Optionally (``run_with_record(..., stability=k)``, at the cost of the tangent vectors) a record also holds the state's
leading Lyapunov exponents with their error bars and the verdict of :mod:`hmfreduced.studies.stability`
(:data:`STABILITY`, :data:`PER_EXPONENT`); a Dataset holds them when made with ``n_exponents = k``.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from .. import harmonic
from .._io import atomic_dir, json_default, write_netcdf
from .._version import __version__
from ..averaging import KINDS
from ..model.contract import CONSTANT, Schedule
from ..params import Params
from ..regimes import CODES, NOT_RUN, classify
from ..solve.methods import SolverError
from ..solve.options import RunOptions
from . import stability as stability_
from .compare import rel, rms_rel
from .measure import FIT_N, fit_t_eval, measure_amplitudes

__all__ = ["SCALARS", "ERRORS", "PER_OSCILLATOR", "point_record", "failed_record", "run_with_record", "empty_dataset",
           "record_arrays", "fill", "dataset_attrs", "dataset_base", "save_dataset", "STABILITY", "PER_EXPONENT",
           "STABILITY_CODES", "stability_record", "check_stability"]

TWO_PI = 2.0 * math.pi
#: the measured quantities of a record with closed-form errors (the others of harmonic.MEASURED: per oscillator)
_RECORDED = ("A", "nu", "a1", "r", "eta", "Phi")

#: fields of :func:`point_record`: name -> (extra dimension or None, long name)
SCALARS = {
    "frequency_1": "mean frequency of oscillator 1, <theta_1'>",
    "frequency_omega": "mean frequency of the Omega-set, mean over n >= 2 of <theta_n'>",
    "frequency_omega_spread": "spread (max - min) of the Omega-set's mean frequencies",
    "slips_1": "phase slips of oscillator 1 behind the force over the window",
    "slips_Theta": "phase slips of the Omega-set's mean phase behind the force over the window",
    "R_min": "minimum order parameter R of the Omega-set at the sub-window boundaries (Eq. (3) (Z))",
    "R_mean": "mean order parameter R at the sub-window boundaries",
    "max_frequency_err": "largest error bar of the mean frequencies",
    "w1_Omega": "w_1^Omega, power from the Omega-set to oscillator 1 (Eq. (7) (rate))",
    "w1_Gamma": "w_1^Gamma, friction power of oscillator 1 (Eq. (7) (rate))",
    "w1_F": "w_1^F, power of the force on oscillator 1 (Eq. (7) (rate))",
    "w1_Omega_err": "averaging error of w_1^Omega", "w1_Gamma_err": "averaging error of w_1^Gamma",
    "w1_F_err": "averaging error of w_1^F",
    "wn_Omega_rms": "RMS over the Omega-set of w_n^Omega", "wn_Gamma_rms": "RMS over the Omega-set of w_n^Gamma",
    "wn_F_rms": "RMS over the Omega-set of w_n^F",
    "balance_max": "max over n of |w_n^Omega + w_n^Gamma + w_n^F| (0 in a stationary state)",
    "invariant_excess": "the larger of max_n |w_n^Omega + w_n^Gamma + w_n^F| and |sum_{n>=2} w_n^Omega|, each over "
                        "its error bar (solve.result.Run.invariants)",
    "invariants_ok": "1: the balance and the sum rule hold within the error bars; 0: they fail beyond them (the "
                     "point's rates are not to be trusted)",
    "A": "measured amplitude A of Theta (1b, 2)", "nu": "measured precession frequency nu (1b, 2)",
    "a1": "measured amplitude a_1 of theta_1 (2)", "r": "measured r = (A/a_1)^2 (2)",
    "eta": "measured mean of eta = tau - theta_1 (1a, 1b)",
    "Phi": "measured mean lag Phi of the Omega-set behind the force (1a)",
    "t_start": "start time of the run", "t_end": "end time of the run",
    "ramp_time": "length in tau of the quasi-static ramp into the point (0: none; studies.continuation)",
    "ramp_rate": "mean rate of the ramp into the point, |x_b - x_a| / ramp_time, in axis units per tau",
    "departure": "axis value where the ramp into the point saw the state leave its branch (nan: it did not)",
    "nsteps": "accepted integration steps", "wall_time": "wall time of the run in s (machine-dependent)",
}
#: closed-form errors (dimension ``source``): relative, or for wn_* the RMS over n of the per-n error over the RMS
ERRORS = {
    "err_w1_Omega": "w_1^Omega", "err_w1_Gamma": "w_1^Gamma", "err_w1_F": "w_1^F",
    "err_wn_Omega": "w_n^Omega (RMS_n of err_n / RMS_n)", "err_wn_Gamma": "w_n^Gamma (RMS_n of err_n / RMS_n)",
    "err_wn_F": "w_n^F (RMS_n of err_n / RMS_n)",
    "err_A": "A", "err_nu": "nu", "err_a1": "a_1", "err_r": "r", "err_eta": "eta", "err_Phi": "Phi",
}
PER_OSCILLATOR = {"w_Omega": "w_n^Omega, power from the Omega-set to oscillator n (Eq. (7) (rate))",
                  "w_Gamma": "w_n^Gamma, friction power of oscillator n", "w_F": "w_n^F, power of the force "
                  "(n = 1) or of oscillator 1 (n >= 2) on oscillator n", "frequency": "mean frequency <theta_n'>",
                  "gamma": "damping gamma_n"}
#: variable -> its averaging error (CF ancillary_variables)
ANCILLARY = {f"w1_{k}": f"w1_{k}_err" for k in KINDS}
#: stability fields of a record (with ``run_with_record(..., stability=k)``): name -> long name
STABILITY = {"lambda_max": "largest Lyapunov exponent of the state (1/tau)",
             "lambda_max_err": "error bar of the largest Lyapunov exponent",
             "n_zero": "Lyapunov exponents zero within their error bars (dimension of the torus)"}
#: per-exponent fields (dimension ``exponent``, largest first)
PER_EXPONENT = {"exponents": "leading Lyapunov exponents (1/tau)", "exponents_err": "their error bars"}
#: integer codes of the stability verdicts (CF flag values): the index in stability.VERDICTS, -1 not computed
STABILITY_CODES = {v: i for i, v in enumerate(stability_.VERDICTS)}


def _wrap(phase: float) -> float:
    """A phase lag reduced to [-pi, pi)."""
    return (phase + math.pi) % TWO_PI - math.pi


def failed_record(params: Params, reason: str) -> dict:
    """The record of a point whose run failed: regime 'failed', the reason, nothing else.

    Parameters
    ----------
    params : Params
        The point's parameters.
    reason : str
        Why the run failed.

    Returns
    -------
    dict
        {'regime': 'failed', 'reason': reason, 'N': N, 'gamma': the damping coefficients, ndarray shape (N,)}.
    """
    return {"regime": "failed", "reason": reason, "N": params.N, "gamma": np.asarray(params.gamma, float)}


def point_record(run) -> dict:
    """Everything one point of a sweep or atlas stores, from a full-model :class:`~hmfreduced.integrate.Run`.

    Keys: 'regime', 'reason' (str); the scalars of :data:`SCALARS`; the closed-form errors of
    :data:`ERRORS` as arrays over ``harmonic.SOURCES`` (nan where the regime reached has no such
    quantity, or for 'other'); the per-oscillator arrays of :data:`PER_OSCILLATOR` (shape (N,)); 'N'.
    The amplitudes need trajectory samples over the last periods (``t_eval=fit_t_eval(t_end)``). A run with
    ``run.stability`` adds :func:`stability_record`.

    Parameters
    ----------
    run : Run
        A full-model run.

    Returns
    -------
    dict
        The record described above.
    """
    p = run.params
    c = classify(run)
    rec = {"regime": c.regime, "reason": c.reason, "N": p.N,
           "frequency_1": c.frequency_1, "frequency_omega": c.frequency_omega_mean,
           "frequency_omega_spread": c.frequency_omega_spread, "slips_1": c.slips_1, "slips_Theta": c.slips_Theta,
           "R_min": c.R_min, "R_mean": c.R_mean, "max_frequency_err": c.max_frequency_err,
           "stationary": int(c.stationary)}
    for kind in KINDS:
        w, e = getattr(run, f"w_{kind}"), getattr(run, f"w_{kind}_err")
        rec[f"w1_{kind}"], rec[f"w1_{kind}_err"] = float(w[0]), float(e[0])
        rec[f"wn_{kind}_rms"] = float(np.sqrt(np.mean(w[1:] ** 2)))
        rec[f"w_{kind}"] = np.asarray(w, float).copy()
    rec["frequency"] = np.asarray(run.frequency, float).copy()
    rec["gamma"] = np.asarray(p.gamma, float).copy()
    rec["balance_max"] = float(np.max(np.abs(run.balance)))
    inv = run.invariants
    rec["invariant_excess"] = max(inv["balance_excess"], inv["sum_rule_excess"])
    rec["invariants_ok"] = float(inv["ok"])
    rec.update(t_start=float(run.t_start), t_end=float(run.t_end), nsteps=float(run.stats["nsteps"]),
               wall_time=float(run.stats["wall_time"]))
    for q in _RECORDED:
        rec[q] = math.nan
    errs = {k: np.full(len(harmonic.SOURCES), np.nan) for k in ERRORS}
    if c.regime in harmonic.REGIMES:
        names = {q: cf for q, cf in harmonic.MEASURED[c.regime].items() if q in _RECORDED}
        measured = measure_amplitudes(run, c.regime) if run.t.size >= 8 else {}
        for q in names:
            if q in measured:
                v = float(measured[q])
                # eta and Phi are phase lags: the unwrapped phases carry the 2 pi m of the slips of the transient
                rec[q] = _wrap(v) if q in ("eta", "Phi") else v
        for s, src in enumerate(harmonic.SOURCES):
            sol = harmonic.solve(p, c.regime, source=src)
            for kind in KINDS:
                a, b = np.asarray(getattr(sol, f"w_{kind}"), float), getattr(run, f"w_{kind}")
                errs[f"err_w1_{kind}"][s] = rel(float(a[0]), float(b[0]))
                errs[f"err_wn_{kind}"][s] = rms_rel(a[1:], b[1:])
            for q, cf in names.items():
                errs[f"err_{q}"][s] = rel(float(sol.quantities[cf]), rec[q])
    rec.update(errs)
    if run.stability is not None:
        rec.update(stability_record(run.stability))
    return rec


def stability_record(st) -> dict:
    """The fields of :data:`STABILITY` and :data:`PER_EXPONENT`, and 'stability' (the verdict), of a
    :class:`~hmfreduced.studies.stability.Stability`.

    Parameters
    ----------
    st : Stability
        The state's Lyapunov exponents.

    Returns
    -------
    dict
        'stability' (the verdict), 'lambda_max' and 'lambda_max_err' (the largest exponent and its error bar),
        'n_zero', and 'exponents', 'exponents_err' (ndarray, shape (k,)).
    """
    i = int(np.argmax(st.exponents))
    return {"stability": st.verdict, "lambda_max": float(st.exponents[i]), "lambda_max_err": float(st.exponents_err[i]),
            "n_zero": float(st.n_zero), "exponents": np.asarray(st.exponents, float).copy(),
            "exponents_err": np.asarray(st.exponents_err, float).copy()}


def check_stability(stability, N: int, opts: RunOptions):
    """The :class:`~hmfreduced.studies.stability.StabilityOptions` of ``stability`` checked against a run of N
    oscillators with ``opts`` (None for None): one-line ValueError for k > 2N, and for a run whose length the state
    decides (``error_target``), which cannot also measure Lyapunov exponents over a window fixed in advance.

    Parameters
    ----------
    stability : int, StabilityOptions or None
    N : int
        Number of oscillators of the run (the largest k is 2N).
    opts : RunOptions

    Returns
    -------
    StabilityOptions or None
    """
    if stability is None:
        return None
    if opts.error_target is not None:
        raise ValueError("a run whose length the state decides (error_target) cannot also measure Lyapunov "
                         "exponents: give one of them")
    st = stability_.StabilityOptions.build(stability)
    st.check(N, opts.method)
    return st


def run_with_record(params: Params, opts: RunOptions, *, schedule: Schedule = CONSTANT, samples=None, stability=None):
    """One full-model run with the samples the amplitude fits need, and its record.

    Parameters
    ----------
    params : Params
    opts : RunOptions
    schedule : Schedule, optional
        Parameters ramped into ``params`` during the transient (a quasi-static sweep's ramp).
    samples : array_like, optional
        Further sample times before the fits' (e.g. the ramp's stroboscopic samples); they are in the returned
        run's ``t``/``theta``/``dtheta``, the record's amplitudes use the fits' samples only.
    stability : int, StabilityOptions or None
        Also the state's leading Lyapunov exponents (k of them, or these options;
        :func:`hmfreduced.studies.stability.simulate`): the record gets :func:`stability_record`. None: a plain run.

    Returns
    -------
    run : Run or None
        None where the run failed (a failed point is recorded, not fatal).
    record : dict
        :func:`point_record`, or :func:`failed_record` with the reason.
    """
    T, W = opts.resolve(params)
    init = opts.initial
    t0 = opts.t0 if opts.t0 is not None else (float(init.t_end) if hasattr(init, "t_end") else 0.0)
    extra = np.zeros(0) if samples is None else np.asarray(samples, float)

    def sample_times(t_end):     # the extra samples, then the fits' over the run's last periods
        fit = fit_t_eval(t_end, t0)
        return np.concatenate([extra[extra < fit[0]], fit])

    try:
        check_stability(stability, params.N, opts)
        # a run that reads its length from the state ends when it is stationary: the fits' samples follow its end
        t_eval = sample_times if opts.error_target is not None else sample_times(t0 + T + W)
        run = stability_.simulate(params, opts, stability=stability, t_eval=t_eval, schedule=schedule)
    except (SolverError, ValueError, ArithmeticError) as exc:  # a failed point is recorded, not fatal
        return None, failed_record(params, f"{type(exc).__name__}: {exc}")
    k = max(0, run.t.size - FIT_N)      # the fits' samples are the last ones
    fitted = run if k == 0 else dataclasses.replace(run, t=run.t[k:], theta=run.theta[k:], dtheta=run.dtheta[k:])
    return run, point_record(fitted)


def dataset_attrs(base: Params, options: RunOptions) -> dict:
    """Parameters, settings and the package version, as Dataset attributes (JSON text for structures).

    The base's N damping coefficients are not an attribute (a list of N numbers is no readable attribute): they are
    the variable ``base_gamma`` of :func:`empty_dataset`; :func:`dataset_base` reads the two back.

    Parameters
    ----------
    base : Params
    options : RunOptions

    Returns
    -------
    dict
    """
    d = options.to_dict()
    d.pop("progress", None)
    d.pop("checkpoint", None)
    bp = {k: v for k, v in base.to_dict().items() if k != "gamma"}
    return {"hmfreduced_version": __version__, "base_params": json.dumps(bp, default=json_default),
            "run_options": json.dumps(d, default=json_default), "N": base.N, "K": base.K, "Kbar": base.Kbar,
            "F": base.F, "gamma1": base.gamma1, "gamma_mean": base.gamma_mean, "sigma_gamma": base.sigma_gamma,
            "sources": ",".join(harmonic.SOURCES), "MUCH_LESS": harmonic.MUCH_LESS, "LESS": harmonic.LESS,
            "SMALL": harmonic.SMALL,
            "Conventions": "CF-1.10", "references": "R. I. Sosa and D. H. Zanette, Phys. Rev. E 102 (2020)",
            "time": "tau = omega t (non-dimensional, Sect. II); every quantity is non-dimensional (units '1')"}


def dataset_base(ds) -> Params:
    """The base parameters of a sweep or atlas Dataset: the 'base_params' attribute, with the damping coefficients
    of the variable ``base_gamma`` (files written before it existed hold them in the attribute).

    Parameters
    ----------
    ds : xarray.Dataset

    Returns
    -------
    Params
    """
    d = json.loads(ds.attrs["base_params"])
    if "gamma" not in d:
        d["gamma"] = np.asarray(ds["base_gamma"].values, float)[: int(d["N"])].tolist()
    return Params.from_dict(d)


def empty_dataset(lead: dict, n_osc: int, base: Params | None = None, n_exponents: int = 0):
    """A Dataset of not-yet-run points on the leading dimensions ``lead`` ({name: coordinate values}).

    Parameters
    ----------
    lead : dict
        {dimension: coordinate values}, the leading dimensions of every point variable.
    n_osc : int
        Length of the ``oscillator`` dimension (the largest N of the points).
    base : Params, optional
        The base parameters: their damping coefficients become the variable ``base_gamma``.
    n_exponents : int
        With ``n_exponents`` > 0 it also holds the stability fields (:data:`STABILITY`, :data:`PER_EXPONENT` on an
        ``exponent`` dimension of that size, 'stability' and 'stability_code').

    Returns
    -------
    xarray.Dataset
        Every variable with CF-style ``long_name`` and ``units`` (non-dimensional: "1"; flags: ``flag_values``
        and ``flag_meanings``), w_1 rates linked to their errors by ``ancillary_variables``.
    """
    import xarray as xr

    SOURCES = harmonic.SOURCES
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
                       {"long_name": "stationary over the averaging window", "flag_values": np.array([-1, 0, 1], "i1"),
                        "flag_meanings": "not_run no yes"}),
        "order": (dims, np.full(shape, np.nan), {"long_name": "position of the point in its history", "units": "1"}),
        "n_oscillators": (dims, np.full(shape, -1, dtype="i4"), {"long_name": "number of oscillators N of the point",
                                                                "units": "1"}),
    }
    for k, ln in SCALARS.items():
        attrs = {"long_name": ln, "units": "s" if k == "wall_time" else "1"}
        if k in ANCILLARY:
            attrs["ancillary_variables"] = ANCILLARY[k]
        data[k] = (dims, np.full(shape, np.nan), attrs)
    for k, ln in ERRORS.items():
        data[k] = (dims + ("source",), np.full(shape + (len(SOURCES),), np.nan),
                   {"long_name": f"relative error of the closed form of {ln} of the regime reached", "units": "1"})
    for k, ln in PER_OSCILLATOR.items():
        data[k] = (dims + ("oscillator",), np.full(shape + (n_osc,), np.nan), {"long_name": ln, "units": "1"})
    if base is not None:
        g = np.full(n_osc, np.nan)
        g[:base.N] = base.gamma
        data["base_gamma"] = (("oscillator",), g, {"long_name": "damping gamma_n of the base parameters", "units": "1"})
    coords = {name: (name, np.asarray(v)) for name, v in lead.items()}
    if n_exponents:
        data.update(_stability_variables(dims, shape, n_exponents))
        coords["exponent"] = ("exponent", np.arange(1, n_exponents + 1), {"long_name": "Lyapunov exponent i, largest "
                                                                                     "first", "units": "1"})
    coords["source"] = ("source", np.array(SOURCES, dtype=object),
                        {"long_name": "closed-form source (harmonic.SOURCES): paper = the printed formulas"})
    coords["oscillator"] = ("oscillator", np.arange(1, n_osc + 1),
                            {"long_name": "oscillator n (1: the forced one; 2..N: the Omega-set)", "units": "1"})
    return xr.Dataset(data, coords=coords)


def _stability_variables(dims: tuple, shape: tuple, n_exponents: int) -> dict:
    flags = np.array([-1, *STABILITY_CODES.values()], "i1")
    data = {"stability": (dims, np.full(shape, "", dtype=object), {"long_name": "stability verdict ('' not computed)"}),
            "stability_code": (dims, np.full(shape, -1, dtype="i1"),
                               {"long_name": "stability verdict code", "flag_values": flags,
                                "flag_meanings": " ".join(["not_computed"] + [v.replace(" ", "_")
                                                                               for v in STABILITY_CODES])})}
    for k, ln in STABILITY.items():
        data[k] = (dims, np.full(shape, np.nan), {"long_name": ln, "units": "1"})
    for k, ln in PER_EXPONENT.items():
        data[k] = (dims + ("exponent",), np.full(shape + (n_exponents,), np.nan), {"long_name": ln, "units": "1"})
    return data


def _padded(rec: dict, names, n: int) -> dict:
    out = {}
    for k in names:
        a = np.full(n, np.nan)
        if k in rec:
            v = np.asarray(rec[k], float)
            a[:v.size] = v
        out[k] = a
    return out


def record_arrays(rec: dict, n_osc: int, n_exponents: int = 0) -> dict:
    """{variable: value} of one point, as stored (strings, codes, padded per-oscillator arrays; with
    ``n_exponents`` the stability fields).

    Parameters
    ----------
    rec : dict
        A point's record (:func:`point_record` or :func:`failed_record`).
    n_osc : int
        Length of the per-oscillator arrays (padded with nan).
    n_exponents : int
        Length of the per-exponent arrays (padded with nan); 0: no stability fields.

    Returns
    -------
    dict
        The stored variables by name: 'regime', 'reason', 'regime_code', 'stationary', 'order', 'n_oscillators',
        the scalars of :data:`SCALARS` (nan where missing), the errors of :data:`ERRORS` (ndarray over
        ``harmonic.SOURCES``), the arrays of :data:`PER_OSCILLATOR` (shape (n_osc,)); with ``n_exponents`` also
        'stability', 'stability_code', :data:`STABILITY` and :data:`PER_EXPONENT` (shape (n_exponents,)).
    """
    out = {"regime": rec["regime"], "reason": rec.get("reason", ""),
           "regime_code": CODES.get(rec["regime"], -1), "stationary": int(rec.get("stationary", -1)),
           "order": rec.get("order", math.nan), "n_oscillators": int(rec.get("N", -1))}
    for k in SCALARS:
        out[k] = float(rec.get(k, math.nan))
    for k in ERRORS:
        out[k] = np.asarray(rec.get(k, np.full(len(harmonic.SOURCES), np.nan)), float)
    out.update(_padded(rec, PER_OSCILLATOR, n_osc))
    if n_exponents:
        out["stability"] = rec.get("stability", "")
        out["stability_code"] = STABILITY_CODES.get(out["stability"], -1)
        out.update({k: float(rec.get(k, math.nan)) for k in STABILITY})
        out.update(_padded(rec, PER_EXPONENT, n_exponents))
    return out


def fill(ds, index: dict, rec: dict) -> None:
    """Write one point's record into ``ds`` at the integer position ``index`` ({dim: i}).

    Parameters
    ----------
    ds : xarray.Dataset
        The Dataset (with an 'oscillator' dimension, and an 'exponent' dimension for the stability fields).
    index : dict
        {dimension: integer position} of the point.
    rec : dict
        The point's record (stored by :func:`record_arrays`).

    Returns
    -------
    None
    """
    for k, v in record_arrays(rec, ds.sizes["oscillator"], ds.sizes.get("exponent", 0)).items():
        ds[k][index] = v


def save_dataset(ds, path) -> None:
    """Write ``ds`` atomically: a .zarr folder or a compressed netCDF-4 file (h5netcdf); strings become fixed-width.

    Parameters
    ----------
    ds : xarray.Dataset
    path : path
        Ending in .zarr for a zarr store (format 2, consolidated), anything else for netCDF-4.
    """
    out = ds.copy()
    for k in list(out.variables):
        if out[k].dtype.kind in "OT":       # object or numpy 2 StringDType (what open_zarr returns)
            v = out[k]
            fixed = np.array([str(x) for x in np.asarray(v.values).ravel()], dtype=str).reshape(v.shape)
            out[k] = v.copy(data=fixed) if k not in out.dims else (v.dims, fixed, v.attrs)
    if str(path).endswith(".zarr"):
        for k in list(out.variables):
            if out[k].dtype.kind == "U":
                out[k] = out[k].astype(object)
        atomic_dir(path, lambda target: out.to_zarr(target, mode="w-", consolidated=True, zarr_format=2))
        return
    write_netcdf(out, path)
