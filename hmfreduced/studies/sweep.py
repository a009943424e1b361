"""Quasi-static sweeps along one parameter (continuation, hysteresis), with located switching points.

A sweep is **one continuous history** (natural-parameter continuation): the first direction starts from
``options.initial`` at the first value, and every later point's run starts at the previous run's end time from its
final state (``initial=previous_run``), so the force F sin(tau - theta_1) of Eqs. (4)/(5) (mot1)/(motn) keeps its
phase across points; the second direction starts from where the first ended. With ``directions=("up", "down")`` the
parameter goes up from the lowest value and then comes back down over the same values.

Between two values the parameter is **ramped**, never jumped (:mod:`hmfreduced.studies.continuation`): a smooth
C-infinity ramp over a time set by the slowest relaxation rate of the current state (``ramp_time`` overrides), then
the point's transient and averaging window as for any point. A jump would kick the state, and a stable state in a
shallow basin would be knocked off its branch; the ramp follows a stationary state as long as it exists. The two
directions can then reach different states at the same parameters: a hysteresis loop (e.g. oscillator 1's
entrainment, the single-pendulum bistability of Eq. (9) (motphi) between locking and running, seen at weak coupling
near F ~ gamma_1).

**Switching points** are events: where the state leaves its branch during a ramp (oscillator 1 slipping against the
force or locking to it, the Omega-set's frequency jumping, R collapsing), refined by bisection to ``precision``
relative in the parameter (:func:`hmfreduced.studies.continuation.locate`). **Branches are states, not labels**: a
direction's branch changes only at a switching point, and the two directions are on different branches at a value
when their frequencies, locking or rates differ beyond their error bars (:func:`same_state`). The loop edges are the
located switching points.

Every point is recorded by :func:`hmfreduced.studies.record.point_record` (plus the ramp into it); the axes are those
of :mod:`hmfreduced.studies.axes`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from .._checks import check_number
from .._io import progress_bar
from ..model.contract import Schedule
from ..model.kernels import ramp_fraction
from ..params import Params
from ..regimes import FREQ_TOL
from ..solve.methods import SolverError
from ..solve.options import RunOptions
from ..solve.result import State
from . import continuation as cont
from . import stability as stability_
from .axes import AXES, RAMPABLE, axis_attrs, point_params
from .record import dataset_attrs, empty_dataset, fill, run_with_record, stability_record

__all__ = ["DIRECTIONS", "Point", "sweep", "sweep_history", "history", "switching_points", "same_state", "hysteresis", "report"]

DIRECTIONS = ("up", "down")
# Two states are the same when their rates differ by less than their error bars plus this relative amount (the
# integration error at the default rtol 1e-10 is far below it; a different branch differs by O(1) here).
RATE_RTOL = 1e-6
_RATES = ("w1_Omega", "w1_Gamma", "w1_F")


@dataclass
class Point:
    """One visited point of a history: where it is, what was run, the ramp into it."""

    direction: str
    index: int
    value: float
    record: dict
    state: State | None = None
    departure: float = math.nan
    how: str | None = None


# --------------------------------------------------------------------------- the history
def _check_history_args(axis, values, directions, ramp_time, ramp_factor):
    values = np.asarray(values, dtype=float)
    if axis not in AXES:
        raise ValueError(f"unknown axis {axis!r}; choose from {', '.join(AXES)}")
    if axis not in RAMPABLE:
        raise ValueError(f"a sweep along {axis} cannot continue a state from one {axis} to another (axes that can "
                         f"ramp: {', '.join(RAMPABLE)})")
    if values.ndim != 1 or values.size < 1 or not np.all(np.isfinite(values)) or np.any(np.diff(values) <= 0):
        raise ValueError("sweep values must be a non-empty increasing sequence of finite numbers")
    dirs = tuple(directions)
    if not dirs or any(d not in DIRECTIONS for d in dirs):
        raise ValueError(f"directions must be a non-empty sequence of {', '.join(DIRECTIONS)}, got {directions!r}")
    if ramp_time is not None:
        cont.check_ramp_time(ramp_time)
    check_number("ramp factor", ramp_factor, positive=True)
    return values, dirs


def _ramped_point(base, axis, fixed, prev: Point, prev_run, value, opts, ramp_time, ramp_factor):
    """Ramp from the previous point to ``value``, then its transient and window: (run, record, departure, how)."""
    p_from = point_params(base, **fixed, **{axis: prev.value})
    p = point_params(base, **fixed, **{axis: value})
    T = ramp_time if ramp_time is not None else cont.ramp_time(p_from, prev.record, prev.value, value, opts,
                                                                factor=ramp_factor)
    T_tr, _ = opts.resolve(p)
    t_a = float(prev_run.t_end)
    strobe = cont.strobe_times(t_a, t_a + T + T_tr)
    run, rec = run_with_record(p, opts.replace(initial=prev_run, transient=T + T_tr),
                               schedule=Schedule(p_from, t_a, T), samples=strobe)
    rec.update(ramp_time=T, ramp_rate=abs(value - prev.value) / T)
    if run is None:
        return None, rec, math.nan, None
    k = int(np.searchsorted(run.t, strobe[-1], side="right"))
    found = cont.departure(cont.record_signature(prev.record), run.theta[:k], run.t[:k])
    if found is None:
        return run, rec, math.nan, None
    t_dep, how = found
    x = prev.value + float(ramp_fraction(t_dep, t_a, T)) * (value - prev.value)
    rec["departure"] = x
    return run, rec, x, how


def history(base: Params, axis: str, values, dirs, opts: RunOptions, fixed: dict, progress=None, ramp_time=None,
            ramp_factor: float = 1.0) -> list:
    """Every visited point of a quasi-static history in visiting order, ramping between consecutive ones.

    Parameters
    ----------
    base, axis, fixed, progress, ramp_time, ramp_factor
        As :func:`sweep_history` (checked there).
    values : ndarray
        Increasing values.
    dirs : tuple of {'up', 'down'}
    opts : RunOptions

    Returns
    -------
    list of Point
        Direction, index and value, the record, the end State (None if the point failed), and where the ramp
        into the point saw the state leave its branch (``departure``, nan if it did not).
    """
    visits = [(d, i) for d in dirs for i in (range(values.size) if d == "up" else range(values.size - 1, -1, -1))]
    bar = progress_bar(len(visits), desc=f"sweep {axis}", unit="point", leave=False)
    points, prev, prev_run = [], None, opts.initial
    try:
        for n, (d, i) in enumerate(visits):
            x = float(values[i])
            if prev is None or prev.value == x:
                run, rec = run_with_record(point_params(base, **fixed, **{axis: x}), opts.replace(initial=prev_run))
                rec.update(ramp_time=0.0, ramp_rate=0.0)
                dep, how = math.nan, None
            else:
                run, rec, dep, how = _ramped_point(base, axis, fixed, prev, prev_run, x, opts, ramp_time, ramp_factor)
            rec.setdefault("departure", math.nan)
            rec["order"] = float(n)
            pt = Point(d, i, x, rec, run.end_state() if run is not None else None, dep, how)
            points.append(pt)
            if run is not None:
                prev, prev_run = pt, run
            bar.update(1)
            if progress is not None:
                progress(d, x, rec)
    finally:
        bar.close()
    return points


def sweep_history(base: Params, axis: str, values, *, directions=DIRECTIONS, options: RunOptions | None = None,
                  fixed: dict | None = None, progress=None, ramp_time: float | None = None,
                  ramp_factor: float = 1.0, stability=None) -> dict:
    """Run one continuous quasi-static history along ``axis``: {direction: [record per value, in ascending order]}.

    Parameters
    ----------
    base : Params
    axis : str
        One of :data:`hmfreduced.studies.axes.RAMPABLE`.
    values : array_like
        Ascending values; "up" visits them in that order, "down" in reverse, each direction continuing from where
        the previous one ended (the first from ``options.initial``).
    directions : sequence of {'up', 'down'}
    options : RunOptions, optional
    fixed : dict, optional
        The other axes' values.
    progress : callable, optional
        ``progress(direction, value, record)`` after every point.
    ramp_time : float, optional
        The ramp time between points (default: :func:`hmfreduced.studies.continuation.ramp_time`'s rule).
    ramp_factor : float
        Multiplies the rule's ramp times (2: half the ramp rate).
    stability : int, StabilityOptions or None
        Also each point's leading Lyapunov exponents (:func:`point_stability`, as :func:`sweep`): the records get
        :func:`hmfreduced.studies.record.stability_record`. None: none.

    Returns
    -------
    dict
        {direction: [record]}; a record also holds 'ramp_time', 'ramp_rate' and 'departure' (where the ramp into
        the point saw the state leave its branch; nan if it did not). A failed point is recorded and the history
        continues from the last successful run.
    """
    opts = RunOptions.build(options, progress=False, checkpoint=None)
    values, dirs = _check_history_args(axis, values, directions, ramp_time, ramp_factor)
    fixed = dict(fixed or {})
    points = history(base, axis, values, dirs, opts, fixed, progress, ramp_time, ramp_factor)
    if stability is not None:
        point_stability(base, axis, points, opts, stability, fixed=fixed)
    return _by_direction(points, dirs, values.size)


def _by_direction(points, dirs, n) -> dict:
    out = {d: [None] * n for d in dirs}
    for pt in points:
        out[pt.direction][pt.index] = pt.record
    return out


# --------------------------------------------------------------------------- switching points
def switching_points(base: Params, axis: str, points, options: RunOptions, *, fixed: dict | None = None,
                     precision: float | None = cont.DEFAULT_PRECISION, ramp_factor: float = 1.0) -> list:
    """The switching points of a history: where a direction's state leaves its branch, located by bisection.

    Parameters
    ----------
    base, axis, options, fixed
        As :func:`sweep_history`.
    points : list
        The visited points, in order (what the sweep ran).
    precision : float or None
        Relative precision to locate each switching point to (None: not refined; the bracket's centre is given
        with its half-width as precision).
    ramp_factor : float
        Multiplies the probes' ramp times.

    Returns
    -------
    list of dict
        In visiting order: 'direction', 'from_regime', 'to_regime', 'how', 'between' [value before, value after],
        'detected' (the ramp's event value, or None), 'at' (located value), 'precision' (relative half-width),
        'bracket', 'located' (refined, confirmed and bracketed: :func:`hmfreduced.studies.continuation.locate`),
        'probes', 'tau' (and locate's 'hold', 'confirmed', 'bracketed').
    """
    fixed = dict(fixed or {})
    out = []
    last = None
    for pt in points:
        if pt.state is None:
            continue
        how = cont.changed(last.record, pt.record) if last is not None else None
        if how is not None:
            off = pt.departure if math.isfinite(pt.departure) else pt.value
            sw = {"direction": pt.direction, "from_regime": last.record["regime"], "to_regime": pt.record["regime"],
                  "how": how, "between": [last.value, pt.value],
                  "detected": pt.departure if math.isfinite(pt.departure) else None}
            if precision is not None:
                loc = cont.locate(base, axis, fixed, (last.value, last.state, last.record), off, options,
                                  precision=precision, ramp_factor=ramp_factor)
                sw.update(loc, located=bool(loc["confirmed"] and loc["bracketed"]))
            else:
                at = 0.5 * (last.value + off)
                sw.update(at=at, precision=abs(off - last.value) / 2 / abs(at) if at else math.inf,
                          bracket=[last.value, off], located=False, probes=0, tau=0.0)
            out.append(sw)
        last = pt
    return out


def _branch_index(points, switches) -> dict:
    """{(direction, index): branch number}: the count of switching points met so far along the history."""
    out, b, k = {}, 0, 0
    last = None
    for pt in points:
        if pt.state is not None and last is not None and k < len(switches) and \
                switches[k]["between"] == [last.value, pt.value] and switches[k]["direction"] == pt.direction:
            b, k = b + 1, k + 1
        out[(pt.direction, pt.index)] = b if pt.state is not None else -1
        if pt.state is not None:
            last = pt
    return out


# --------------------------------------------------------------------------- the sweep
def sweep(base: Params, axis: str, values, *, directions=DIRECTIONS, options: RunOptions | None = None,
          fixed: dict | None = None, progress=None, ramp_time: float | None = None, ramp_factor: float = 1.0,
          precision: float | None = cont.DEFAULT_PRECISION, log: bool | None = None, stability=None):
    """A quasi-static sweep as an ``xarray.Dataset`` with dimensions (``direction``, ``axis``) (+ ``oscillator``,
    ``source``), its switching points located.

    Parameters
    ----------
    base, axis, values, directions, options, fixed, progress, ramp_time, ramp_factor
        As :func:`sweep_history`.
    precision : float or None
        Relative precision of the located switching points, in (0, 0.1) (default 1e-3); None: not refined.
    log : bool or None
        Whether the values are log-spaced (the coordinate's 'spacing' attribute; None: inferred from 3 or more
        values).
    stability : int, StabilityOptions or None
        Also each point's leading Lyapunov exponents (:func:`point_stability`; k of them, or these options): the
        stability fields of :func:`hmfreduced.studies.record.empty_dataset`. None: none (they cost (k + 1) times a
        point's run each).

    Returns
    -------
    xarray.Dataset
        The records (and ``branch``: the branch number along the history), the switching points
        (``attrs['switching_points']``, JSON) and :func:`hysteresis` (``attrs['hysteresis']``, JSON).
    """
    opts = RunOptions.build(options, progress=False, checkpoint=None)
    values, dirs = _check_history_args(axis, values, directions, ramp_time, ramp_factor)
    if precision is not None:
        precision = cont.check_precision(precision)
    fixed = dict(fixed or {})
    if stability is not None:       # bad stability options are refused before any work
        stability_.StabilityOptions.build(stability).check(base.N, opts.method)
    points = history(base, axis, values, dirs, opts, fixed, progress, ramp_time, ramp_factor)
    switches = switching_points(base, axis, points, opts, fixed=fixed, precision=precision, ramp_factor=ramp_factor)
    n_exponents = 0 if stability is None else point_stability(base, axis, points, opts, stability, fixed=fixed)
    hist = _by_direction(points, dirs, values.size)
    ds = empty_dataset({"direction": np.array(dirs, dtype=object), axis: values},
                       max(r.get("N", base.N) for recs in hist.values() for r in recs), base, n_exponents=n_exponents)
    ds[axis].attrs.update(axis_attrs(axis, values, log))
    ds["direction"].attrs["long_name"] = "sweep direction: up (ascending values) or down, in the order visited"
    for di, d in enumerate(dirs):
        for i, rec in enumerate(hist[d]):
            fill(ds, {"direction": di, axis: i}, rec)
    branch = _branch_index(points, switches)
    ds["branch"] = (("direction", axis), np.array([[branch[(d, i)] for i in range(values.size)] for d in dirs], "i4"),
                    {"long_name": "branch along the history: the number of switching points met before the point "
                                  "(-1: failed)", "units": "1"})
    ds.attrs.update(dataset_attrs(base, opts) | {
        "title": f"hmfreduced quasi-static sweep along {axis} (Sosa & Zanette, PRE 102, 2020, Eqs. mot1/motn)",
        "sweep_axis": axis, "directions": ",".join(dirs), "fixed": json.dumps(fixed),
        "history": "one continuous history: each point continues the previous point's run (initial=Run) after a "
                   "C-infinity ramp of the parameter, the first direction from the initial condition",
        "ramp_rule": "given ramp_time" if ramp_time is not None else
                     f"studies.continuation.ramp_time x {ramp_factor:g}: at most RAMP_STEP = {cont.RAMP_STEP:g} of "
                     f"the parameter per relaxation time, at least {cont.RAMP_MIN_RELAXATIONS:g} relaxation times",
        "precision": "none" if precision is None else precision,
        "switching_points": json.dumps(switches)})
    ds.attrs["hysteresis"] = json.dumps(hysteresis(ds))
    return ds


# --------------------------------------------------------------------------- branches and loops
def _value(sel, name) -> float:
    v = float(sel[name])
    return v if math.isfinite(v) else math.nan


def same_state(a, b) -> bool:
    """Whether two points (records, or a Dataset's selections at one point) are the same stationary state.

    Different when oscillator 1's or the Omega-set's locking differs (mean frequency 1 or not, Eq. (16) (theta1)),
    when their mean frequencies differ beyond the sum of their error bars (plus regimes.FREQ_TOL), or when w_1^Omega, w_1^Gamma
    or w_1^F of Eq. (7) (rate) differ beyond the sum of their error bars (plus :data:`RATE_RTOL` relative). A failed
    point is the same as nothing: False.

    Parameters
    ----------
    a, b : dict or xarray.Dataset
        Two records (both dicts), or a sweep Dataset's selections at one point.

    Returns
    -------
    bool
    """
    get = (lambda r, k: float(r.get(k, math.nan))) if isinstance(a, dict) else _value
    if any(str(r["regime"] if isinstance(r, dict) else r["regime"].values) in ("failed", "") for r in (a, b)):
        return False
    err = get(a, "max_frequency_err") + get(b, "max_frequency_err") + FREQ_TOL
    for k in ("frequency_1", "frequency_omega"):
        fa, fb = get(a, k), get(b, k)
        if (abs(fa - 1.0) < cont.FREQ_JUMP) != (abs(fb - 1.0) < cont.FREQ_JUMP) or not abs(fa - fb) <= err:
            return False
    for k in _RATES:
        va, vb = get(a, k), get(b, k)
        tol = get(a, k + "_err") + get(b, k + "_err") + RATE_RTOL * max(abs(va), abs(vb))
        if not abs(va - vb) <= tol:
            return False
    return True


def _runs(flags):
    """[(flag, first index, last index)] of the runs of equal consecutive flags."""
    out = []
    for i, f in enumerate(flags):
        if out and out[-1][0] == f:
            out[-1][2] = i
        else:
            out.append([f, i, i])
    return [tuple(r) for r in out]


def _edge(switches, x, i, j, side):
    """The located switching point in the grid interval [x[i], x[j]] bounding a loop, else the interval itself."""
    lo, hi = sorted((float(x[i]), float(x[j])))
    for sw in switches:
        a, b = sorted(sw["between"])
        if a == lo and b == hi:
            return {"at": sw["at"], "precision": sw["precision"], "located": bool(sw["located"]),
                    "direction": sw["direction"], "how": sw["how"]}
    at = 0.5 * (lo + hi)
    return {"at": at, "precision": (hi - lo) / 2 / abs(at) if at else math.inf, "located": False,
            "direction": None, "how": f"no switching point found between the grid values on the {side} side"}


def hysteresis(ds) -> dict:
    """Branches, switching points and hysteresis loops of a sweep Dataset.

    * ``branches``: per direction, [{branch, regimes, from, to}] (grid ranges followed without a switching point);
    * ``switches``: per direction, the located switching points (:func:`switching_points`) in the order visited;
    * ``loops``: [{from, to, from_precision, to_precision, located, grid: [first, last], regimes}]: the ranges of
      consecutive values where the two directions are in different states (:func:`same_state`), bounded by the
      located switching points (an edge at the end of the grid is open: 'open_below' / 'open_above').

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep Dataset (:func:`sweep`), with a 'direction' dimension.

    Returns
    -------
    dict
        {'axis': the swept parameter, 'branches': {direction: [...]}, 'switches': {direction: [...]},
        'loops': [...]}, as described above (loops only with two or more directions, from the first two).
    """
    axis = ds.attrs.get("sweep_axis") or [d for d in ds["regime"].dims if d != "direction"][0]
    x = np.asarray(ds[axis].values, dtype=float)
    dirs = [str(d) for d in ds["direction"].values]
    switches = json.loads(ds.attrs.get("switching_points", "[]"))
    out = {"axis": axis, "branches": {}, "switches": {}, "loops": []}
    has_branch = "branch" in ds
    for d in dirs:
        sub = ds.sel(direction=d)
        lab = [int(v) for v in sub["branch"].values] if has_branch else [str(v) for v in sub["regime"].values]
        regs = [str(v) for v in sub["regime"].values]
        out["branches"][d] = [{"branch": lab[a], "regimes": sorted(set(regs[a:b + 1])), "from": float(x[a]),
                               "to": float(x[b])} for _, a, b in _runs(lab)]
        out["switches"][d] = [sw for sw in switches if sw["direction"] == d]
    if len(dirs) >= 2:
        a, b = (ds.sel(direction=d) for d in dirs[:2])
        differ = [not same_state(a.isel({axis: i}), b.isel({axis: i})) and
                  "failed" not in (str(a["regime"].values[i]), str(b["regime"].values[i])) for i in range(x.size)]
        for flag, i, j in _runs(differ):
            if not flag:
                continue
            lo = _edge(switches, x, i - 1, i, "lower") if i > 0 else None
            hi = _edge(switches, x, j, j + 1, "upper") if j + 1 < x.size else None
            out["loops"].append({
                "from": lo["at"] if lo else float(x[0]), "to": hi["at"] if hi else float(x[-1]),
                "from_precision": lo["precision"] if lo else None, "to_precision": hi["precision"] if hi else None,
                "located": bool(lo and hi and lo["located"] and hi["located"]),
                "open_below": lo is None, "open_above": hi is None, "grid": [float(x[i]), float(x[j])],
                "edges": [lo, hi],
                "regimes": {d: [str(v) for v in ds["regime"].sel(direction=d).values[i:j + 1]] for d in dirs[:2]}})
    return out


def _status(sw) -> str:
    if sw["located"]:
        return "located"
    if not sw.get("probes"):
        return "not refined"
    return "refined but " + ("not confirmed by a longer hold" if not sw.get("confirmed") else
                             "not bracketed: the state stays at the ramp's event value when ramped slowly")


def _fmt_edge(v, prec, open_) -> str:
    if open_:
        return f"{v:.6g} (grid end: open)"
    return f"{v:.6g} +- {prec * abs(v):.2g}"


def report(ds) -> str:
    """Readable report of a sweep: per direction the regimes and frequencies; branches, switches, loops.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep Dataset (:func:`sweep`).

    Returns
    -------
    str
        The report, one line per point and per branch, switching point and loop (:func:`hysteresis`).
    """
    h = hysteresis(ds)
    axis = h["axis"]
    lines = []
    for d in ds["direction"].values:
        d = str(d)
        sub = ds.sel(direction=d)
        lines.append(f"{d}:")
        lines.append(f"  {axis:>10s}  regime  branch  {'freq_1':>10s}  {'freq_Omega':>10s}  {'w_1^Omega':>11s}  "
                     f"{'err w1O paper':>13s}  {'ramp tau':>8s}")
        idx = range(ds.sizes[axis]) if d == "up" else range(ds.sizes[axis] - 1, -1, -1)
        for i in idx:
            s = sub.isel({axis: i})
            e = float(s["err_w1_Omega"].sel(source="paper"))
            br = int(s["branch"]) if "branch" in s else -1
            lines.append(f"  {float(s[axis]):10.4g}  {str(s['regime'].values):>6s}  {br:6d}  "
                         f"{float(s['frequency_1']):10.6f}  {float(s['frequency_omega']):10.6f}  "
                         f"{float(s['w1_Omega']):11.4e}  {'—' if not math.isfinite(e) else format(e, '13.2e')}  "
                         f"{float(s['ramp_time']) if 'ramp_time' in s else math.nan:8.4g}")
        br = ", ".join(f"{b['branch']} ({'/'.join(b['regimes'])}) [{b['from']:.4g}, {b['to']:.4g}]"
                       for b in h["branches"][d])
        lines.append(f"  branches: {br}")
        sw = "; ".join(f"{s['from_regime']} -> {s['to_regime']} ({s['how']}) at {axis} = "
                       f"{_fmt_edge(s['at'], s['precision'], False)} "
                       f"({_status(s)}, between {s['between'][0]:.4g} and "
                       f"{s['between'][1]:.4g})" for s in h["switches"][d]) or "none"
        lines.append(f"  switching points: {sw}")
    if h["loops"]:
        for lp in h["loops"]:
            regs = "; ".join(f"{d}: {'/'.join(sorted(set(r)))}" for d, r in lp["regimes"].items())
            lines.append(f"hysteresis loop: {axis} from {_fmt_edge(lp['from'], lp['from_precision'], lp['open_below'])}"
                         f" to {_fmt_edge(lp['to'], lp['to_precision'], lp['open_above'])} ({regs})")
    else:
        lines.append("hysteresis loops: none (the directions reach the same state at every value)")
    return "\n".join(lines)


def point_stability(base: Params, axis: str, points, opts: RunOptions, stability, *, fixed: dict | None = None) -> int:
    """The leading Lyapunov exponents of every visited point's state, added to its record.

    Each point's state is continued from its end (``initial`` = its State) by
    :func:`hmfreduced.studies.stability.simulate` at the point's parameters: the default transient, over which the
    tangent vectors align, then the window the exponents are measured over; the sweep's own history is not
    changed. A point whose run failed, or whose stability run fails, keeps no exponents (its 'stability' says why).

    Parameters
    ----------
    base : Params
    axis : str
    points : list of Point
        :func:`history`'s points (their records are updated in place).
    opts : RunOptions
        The sweep's run options.
    stability : int or StabilityOptions
        k, or the options of :class:`~hmfreduced.studies.stability.StabilityOptions`.
    fixed : dict, optional
        Other parameters held fixed, as for :func:`sweep_history`.

    Returns
    -------
    int
        The number of exponents k.
    """
    st = stability_.StabilityOptions.build(stability)
    for pt in points:
        if pt.state is None:
            continue
        p = point_params(base, **dict(fixed or {}), **{axis: pt.value})
        try:
            st.check(p.N, opts.method)
            run = stability_.simulate(p, opts.replace(initial=pt.state), stability=st)
        except (SolverError, ValueError, ArithmeticError) as exc:      # a failed stability run is recorded
            pt.record["stability"] = f"not computed: {type(exc).__name__}: {exc}"
            continue
        pt.record.update(stability_record(run.stability))
    return st.k
