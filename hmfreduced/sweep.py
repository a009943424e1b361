"""Parameter sweeps: where each regime holds (numerically), on a grid of two parameters.

Every grid point is an independent full-model run classified by :func:`hmfreduced.classify`.
Points run in local worker processes by default (``concurrent.futures.ProcessPoolExecutor``); any
executor with the same ``submit`` interface can be passed instead (e.g. a ``dask.distributed``
``Client`` for a cluster). Results are written atomically to an ``.npz`` after every finished
point, and a rerun with the same arguments skips the points already there, so an interrupted
sweep resumes where it stopped.

Axes: ``F``, ``K``, ``Kbar``, ``gamma1`` (oscillator 1's damping) and ``gamma_mean`` (the
Omega-set's damping rescaled to that mean, keeping its relative dispersion).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._io import atomic_write
from .params import Params
from .regimes import REGIMES

__all__ = ["AXES", "RegimeMap", "point_params", "regime_map", "parse_axis"]

AXES = ("F", "K", "Kbar", "gamma1", "gamma_mean")


def point_params(base: Params, **values) -> Params:
    """``base`` with the axis values applied (see module docstring for their meaning)."""
    p = base
    for name, v in values.items():
        if name not in AXES:
            raise ValueError(f"unknown axis {name!r}; choose from {AXES}")
        v = float(v)
        if name in ("F", "K", "Kbar"):
            p = p.replace(**{name: v})
        elif name == "gamma1":
            g = p.gamma.copy()
            g[0] = v
            p = p.replace(gamma=g)
        else:
            g = p.gamma.copy()
            g[1:] *= v / g[1:].mean()
            p = p.replace(gamma=g)
    return p


def parse_axis(text: str) -> tuple[str, np.ndarray]:
    """'NAME=lo:hi:n[:log]' -> (NAME, values)."""
    try:
        name, rng = text.split("=", 1)
        parts = rng.split(":")
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        log = len(parts) > 3 and parts[3] == "log"
    except (ValueError, IndexError):
        raise ValueError(f"axis must look like NAME=lo:hi:n or NAME=lo:hi:n:log, got {text!r}") from None
    if name not in AXES:
        raise ValueError(f"unknown axis {name!r}; choose from {AXES}")
    if n < 1 or (log and (lo <= 0 or hi <= 0)):
        raise ValueError(f"axis {text!r}: need n >= 1 and positive bounds for a log axis")
    return name, (np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n))


def _run_point(base_dict, values, options):
    from .full import simulate
    from .regimes import classify

    p = point_params(Params.from_dict(base_dict), **values)
    try:
        run = simulate(p, **options)
    except Exception as exc:  # a failed point is recorded, not fatal to the sweep
        return {"regime": "failed", "reason": str(exc)}
    c = classify(run)
    return {"regime": c.regime, "reason": c.reason, "frequency_1": c.frequency_1,
            "frequency_omega": c.frequency_omega_mean, "w1_Omega": float(run.w_Omega[0]),
            "w1_F": float(run.w_F[0]), "wall_time": run.stats["wall_time"]}


@dataclass(frozen=True)
class RegimeMap:
    """Regimes on the grid ``x`` (columns) by ``y`` (rows); codes index :data:`REGIMES` (-1: failed / missing)."""

    x_name: str
    x: np.ndarray
    y_name: str
    y: np.ndarray
    code: np.ndarray
    frequency_1: np.ndarray
    frequency_omega: np.ndarray
    w1_Omega: np.ndarray

    def counts(self) -> dict:
        return {r: int(np.sum(self.code == i)) for i, r in enumerate(REGIMES)} | {"failed": int(np.sum(self.code < 0))}


def _save(path: Path, arrays: dict) -> None:
    atomic_write(path, lambda fh: np.savez(fh, **arrays))


def regime_map(base: Params, x: tuple[str, np.ndarray], y: tuple[str, np.ndarray], *, out: str | os.PathLike,
               run_options: dict | None = None, executor=None, processes: int = 2, progress=True) -> RegimeMap:
    """Classify the regime reached on a grid of two parameters; resumable through ``out`` (.npz)."""
    (xn, xv), (yn, yv) = x, y
    xv, yv = np.asarray(xv, dtype=float), np.asarray(yv, dtype=float)
    run_options = dict(run_options or {})
    out = Path(out)
    spec = json.dumps({"base": base.to_dict(), "x": [xn, xv.tolist()], "y": [yn, yv.tolist()],
                       "options": run_options}, sort_keys=True)
    key = hashlib.sha256(spec.encode()).hexdigest()
    shape = (len(yv), len(xv))
    fields = {k: np.full(shape, np.nan) for k in ("frequency_1", "frequency_omega", "w1_Omega")}
    code = np.full(shape, -2, dtype=int)          # -2: not yet run, -1: failed
    if out.exists():
        with np.load(out, allow_pickle=False) as z:
            if str(z["key"]) == key:
                code = z["code"].copy()
                fields = {k: z[k].copy() for k in fields}
    say = (lambda s: print(s, file=sys.stderr, flush=True)) if progress is True else (progress or (lambda s: None))
    todo = [(i, j) for i in range(shape[0]) for j in range(shape[1]) if code[i, j] == -2]
    say(f"regime map {yn} x {xn}: {len(todo)} of {code.size} points to run")
    own = executor is None and todo
    ex = ProcessPoolExecutor(max_workers=processes) if own else executor
    t0 = time.perf_counter()
    try:
        futs = {ex.submit(_run_point, base.to_dict(), {xn: xv[j], yn: yv[i]}, run_options): (i, j) for i, j in todo}
        for n, fut in enumerate(as_completed(futs), 1):
            i, j = futs[fut]
            r = fut.result()
            code[i, j] = REGIMES.index(r["regime"]) if r["regime"] in REGIMES else -1
            for k in fields:
                fields[k][i, j] = r.get(k, np.nan)
            _save(out, {"key": np.array(key), "x_name": np.array(xn), "x": xv, "y_name": np.array(yn), "y": yv,
                        "code": code, "regimes": np.array(REGIMES), **fields})
            say(f"  [{n}/{len(todo)}] {yn}={yv[i]:.4g} {xn}={xv[j]:.4g}: {r['regime']} "
                f"({time.perf_counter() - t0:.0f} s)")
    finally:
        if own:
            ex.shutdown()
    return RegimeMap(xn, xv, yn, yv, code, fields["frequency_1"], fields["frequency_omega"], fields["w1_Omega"])
