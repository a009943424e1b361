"""Adiabatic sweeps along one parameter (continuation, hysteresis).

A sweep is **one continuous history** (natural-parameter continuation): the first direction starts from
``options.initial`` at the first value, and every later point's run starts at the previous run's end time from its
final state (``initial=previous_run``), so the force F sin(tau - theta_1) of Eqs. (4)/(5) (mot1)/(motn) keeps its
phase across points; the second direction starts from where the first ended. With ``directions=("up", "down")`` the
parameter goes up from the lowest value and then comes back down over the same values. A stationary state that exists
on both sides of a switching point is followed as long as it is stable, so the two directions can reach different
regimes at the same parameters: a hysteresis loop (e.g. oscillator 1's entrainment, the single-pendulum bistability
of Eq. (9) (motphi) between locking and running, seen at weak coupling near F ~ gamma_1).

Every point is recorded by :func:`hmfreduced.studies.record.point_record`; the axes are those of
:mod:`hmfreduced.studies.axes`.
"""

from __future__ import annotations

import json
import math

import numpy as np

from .._io import progress_bar
from ..params import Params
from ..solve.options import RunOptions
from .axes import AXES, axis_attrs, point_params
from .record import dataset_attrs, empty_dataset, fill, run_with_record

__all__ = ["DIRECTIONS", "sweep", "sweep_history", "hysteresis", "report"]

DIRECTIONS = ("up", "down")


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
    bar = progress_bar(len(dirs) * len(values), desc=f"sweep {axis}", unit="point", leave=False)
    for d in dirs:
        order = range(values.size) if d == "up" else range(values.size - 1, -1, -1)
        recs = [None] * values.size
        for i in order:
            p = point_params(base, **fixed, **{axis: values[i]})
            run, rec = run_with_record(p, opts.replace(initial=prev))
            rec["order"] = float(len(out) * values.size + (i if d == "up" else values.size - 1 - i))
            recs[i] = rec
            if run is not None:
                prev = run
            bar.update(1)
            if progress is not None:
                progress(d, float(values[i]), rec)
        out[d] = recs
    bar.close()
    return out


def sweep(base: Params, axis: str, values, *, directions=DIRECTIONS, options: RunOptions | None = None,
          fixed: dict | None = None, progress=None, log: bool | None = None):
    """An adiabatic sweep as an ``xarray.Dataset`` with dimensions (``direction``, ``axis``) (+ ``oscillator``, ``source``).

    See :func:`sweep_history` for the history; :func:`hysteresis` for the branches, switching points
    and loops (also in ``Dataset.attrs['hysteresis']`` as JSON). ``log``: whether the values are log-spaced
    (the coordinate's 'spacing' attribute; None: inferred from 3 or more values).
    """
    values = np.asarray(values, dtype=float)
    opts = RunOptions.build(options)
    hist = sweep_history(base, axis, values, directions=directions, options=opts, fixed=fixed, progress=progress)
    dirs = list(hist)
    ds = empty_dataset({"direction": np.array(dirs, dtype=object), axis: values},
                       max(r.get("N", base.N) for recs in hist.values() for r in recs), base)
    ds[axis].attrs.update(axis_attrs(axis, values, log))
    ds["direction"].attrs["long_name"] = "sweep direction: up (ascending values) or down, in the order visited"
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


