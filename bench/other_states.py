"""What are the atlas's 'other' states? Lyapunov exponents, spectra and phase slips (docs/findings.md, Sect. 13).

    .venv/bin/python bench/other_states.py [--atlas docs/atlas/atlas_N100.nc] [--k 4] [--span 8192] [--dt 0.25]
                                           [--out bench/results-other-states.json]

For every point of the atlas classified 'other': its run is reproduced as the atlas ran it (the point's parameters
and options; from rest or co-rotating, or within the quasi-static sweep along the atlas's F axis at its Kbar for the
'up' and 'down' starts) and checked against the atlas's frequencies; then continued with the leading k Lyapunov
exponents (:func:`hmfreduced.studies.stability.simulate` with its defaults: one window of alignment, then the
window); then continued over ``--span`` tau sampled every ``--dt``, for

* the power spectrum of theta_1' (Hann window): the fraction of its power in its strongest lines (the 20 largest
  peaks, +-2 bins each), ~1 for a quasi-periodic signal, small for a broadband one;
* the phase slips of oscillator 1 behind the force (tau - theta_1 passing a multiple of 2 pi): their number, and the
  intervals between them (mean, coefficient of variation, min, max): regular for a torus, irregular for chaos.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import xarray as xr

import hmfreduced as h
from hmfreduced.regimes import classify
from hmfreduced.solve.methods import METHOD_TABLE
from hmfreduced.solve.options import METHOD_OPTIONS
from hmfreduced.studies.axes import point_params
from hmfreduced.studies.record import run_with_record

TWO_PI = 2 * math.pi
#: strongest spectral peaks counted as lines, and the bins each takes (Hann leakage: the main lobe is 4 bins wide)
N_LINES = 20
LINE_HALF_WIDTH = 2


def atlas_points(ds) -> list:
    """(Kbar, F, start, the atlas's record) of every 'other' point."""
    out = []
    reg = ds.regime.values.astype(str)
    for j, i, s in np.argwhere(reg == "other"):
        pt = ds.isel(Kbar=j, F=i, start=s)
        out.append((float(pt.Kbar), float(pt.F), str(pt.start.values),
                    {k: float(pt[k]) for k in ("frequency_1", "frequency_omega", "slips_1", "max_frequency_err")}))
    return out


def reproduce(ds, base, opts, Kbar: float, F: float, start: str):
    """The atlas's run at (Kbar, F) from ``start`` (a sweep along F for 'up' and 'down')."""
    if start in ("rest", "corotating"):
        return run_with_record(point_params(base, Kbar=Kbar, F=F), opts.replace(initial=start))[0]
    values = ds.F.values
    order = list(range(values.size)) + (list(range(values.size - 1, -1, -1)) if start == "down" else [])
    prev = opts.initial
    for n, i in enumerate(order):
        run, _ = run_with_record(point_params(base, Kbar=Kbar, F=float(values[i])), opts.replace(initial=prev))
        prev = run if run is not None else prev
        if float(values[i]) == F and (start == "up" or n >= values.size):
            return run
    raise AssertionError("F not on the atlas's axis")


def spectrum_lines(x: np.ndarray) -> float:
    """Fraction of the power of x - mean(x) in its N_LINES strongest peaks (+-LINE_HALF_WIDTH bins)."""
    x = (x - x.mean()) * np.hanning(x.size)
    P = np.abs(np.fft.rfft(x)) ** 2
    P[0] = 0.0
    peaks = np.flatnonzero((P[1:-1] > P[:-2]) & (P[1:-1] >= P[2:])) + 1
    top = peaks[np.argsort(P[peaks])[::-1][:N_LINES]]
    mask = np.zeros(P.size, bool)
    for p in top:
        mask[max(0, p - LINE_HALF_WIDTH):p + LINE_HALF_WIDTH + 1] = True
    return float(P[mask].sum() / P.sum())


def slips(t: np.ndarray, theta1: np.ndarray) -> dict:
    """Net phase slips of oscillator 1 behind the force: tau - theta_1 reaching a new multiple of 2 pi (a lag that
    oscillates back across a multiple is not counted again)."""
    lag = (t - theta1) - (t[0] - theta1[0])
    m = np.maximum.accumulate(np.floor(lag / TWO_PI))
    times = t[1:][np.diff(m) != 0]
    gaps = np.diff(times)
    if gaps.size < 2:
        return {"n": int(times.size), "mean": math.nan, "cv": math.nan, "min": math.nan, "max": math.nan}
    return {"n": int(times.size), "mean": float(gaps.mean()), "cv": float(gaps.std() / gaps.mean()),
            "min": float(gaps.min()), "max": float(gaps.max())}


def stability_row(run) -> dict:
    st = run.stability
    return {"exponents": st.exponents.tolist(), "exponents_err": st.exponents_err.tolist(), "verdict": st.verdict,
            "n_zero": st.n_zero, "tau": [st.tau0, st.t_end]}


def analyse(p, run, k: int, span: float, dt: float) -> dict:
    """Exponents from the atlas's end state (early), the long trajectory after them, exponents again after it (late)."""
    early = h.simulate(p, stability=k, initial=run)
    t = early.t_end + dt * np.arange(int(span / dt))
    traj = h.simulate(p, initial=early, transient=0, window=span, t_eval=t)
    late = h.simulate(p, stability=k, initial=traj)
    c = classify(traj)
    return {"early": stability_row(early), "late": stability_row(late), "regime_after": c.regime,
            "frequency_1": c.frequency_1, "frequency_omega": c.frequency_omega_mean,
            "frequency_1_err": float(traj.frequency_err[0]), "slip_ratio": (1 - c.frequency_1) / (1 - c.frequency_omega_mean),
            "R_min": float(np.abs(np.exp(1j * traj.theta[:, 1:]).mean(axis=1)).min()),
            "lines_theta1_dot": spectrum_lines(traj.dtheta[:, 0]), "slips_1": slips(traj.t, traj.theta[:, 0]),
            "tau_trajectory": [float(t[0]), float(t[-1])]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--atlas", default="docs/atlas/atlas_N100.nc")
    ap.add_argument("--k", type=int, default=4)
    ap.add_argument("--span", type=float, default=8192.0)
    ap.add_argument("--dt", type=float, default=0.25)
    ap.add_argument("--out", default="bench/results-other-states.json")
    a = ap.parse_args()
    ds = xr.open_dataset(a.atlas)
    base = h.Params.from_dict(json.loads(ds.attrs["base_params"]))
    d = json.loads(ds.attrs["run_options"])
    own = METHOD_TABLE[d["method"]].OPTIONS           # the atlas's options, without those of other methods
    opts = h.RunOptions(**{k: v for k, v in d.items()
                           if v is not None and k != "initial" and (k not in METHOD_OPTIONS or k in own)})
    rows = []
    for Kbar, F, start, atlas in atlas_points(ds):
        run = reproduce(ds, base, opts, Kbar, F, start)
        c = classify(run)
        row = {"Kbar": Kbar, "F": F, "start": start, "atlas": atlas,
               "reproduced": {"regime": c.regime, "frequency_1": c.frequency_1,
                              "frequency_omega": c.frequency_omega_mean, "slips_1": c.slips_1}}
        row.update(analyse(point_params(base, Kbar=Kbar, F=F), run, a.k, a.span, a.dt))
        rows.append(row)
        lam = {w: ", ".join(f"{v:.2e} +- {e:.0e}" for v, e in zip(row[w]["exponents"], row[w]["exponents_err"]))
               + f" [{row[w]['verdict']}, n_zero {row[w]['n_zero']}]" for w in ("early", "late")}
        print(f"Kbar={Kbar:.4g} F={F:.4g} {start:10s} atlas f1={atlas['frequency_1']:.6g} reproduced "
              f"{c.frequency_1:.6g} ({c.regime}); early: {lam['early']}; trajectory: {row['regime_after']} "
              f"f1={row['frequency_1']:.6g} fO={row['frequency_omega']:.6g} (1-f1)/(1-fO)={row['slip_ratio']:.5f} "
              f"lines {row['lines_theta1_dot']:.3f} slips {row['slips_1']}; late: {lam['late']}", flush=True)
    Path(a.out).write_text(json.dumps({"atlas": a.atlas, "k": a.k, "span": a.span, "dt": a.dt, "rows": rows},
                                      indent=1, default=float))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
