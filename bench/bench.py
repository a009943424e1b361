"""Work-precision benchmark of the integrators for the stationary rates (issue 2, item 6: Speed).

Run from the repository root::

    .venv/bin/python bench/bench.py            # full run (~15 min on 2 shared cores) -> bench/results.json
    .venv/bin/python bench/bench.py --quick    # smoke run (~1 min) -> bench/results-quick.json

What is timed, side by side in one process and with interleaved repetitions (medians reported):

* ``hmf-cvode``  : ``hmfreduced.simulate(method='cvode')`` (scikits.odes CVODE, Adams + fixed point);
* ``hmf-dop853`` : ``hmfreduced.simulate(method='dop853')`` (first stage: scikits.odes' wrapper of Hairer's
  DOP853; now hmfreduced's compiled DOP853, see floor_bench.py);
* ``scipy-dop853``: ``scipy.integrate.solve_ivp(method='DOP853')`` with a plain numpy right-hand
  side of the same equations (O(N) mean field), written here independently of hmfreduced;
* ``rk4``        : fixed-step classical Runge-Kutta, dt = 2 pi / 100 (the paper's method),
  compiled with numba, written here independently of hmfreduced;
* ``native-cvode``: ``bench/native_cvode.c`` -- CVODE with a C right-hand side and the settings
  hmfreduced hands CVODE (the "1.3x criterion"), compiled with gcc into ``bench/build/``.

Every method integrates the same problem: the same parameters, the same initial state (a warm,
near-stationary state reached beforehand, so start-up transients do not set the step size), the
same two phases as :func:`hmfreduced.solve.integrate.run_model` (a dynamics-only phase of ``2N`` states,
then the averaging window with ``4N + 1`` tapered accumulators, ``hmfreduced.averaging.taper``,
rates normalised by the accumulated weight with ``hmfreduced.averaging.subwindow_statistics``) and
the same segment ends. The rates w_Omega, w_Gamma, w_F of all N oscillators are compared with a
tight-tolerance reference (hmfreduced DOP853, rtol 1e-12), itself cross-checked against CVODE at
rtol 1e-11 and the independent scipy implementation at rtol 1e-12.

Diagnostics recorded next to the tables: the cost of one right-hand-side call split into its parts,
CVODE (C program) with its maximum Adams order capped at 5, and the step statistics of Hairer's
DOP853 against scipy's port of it. bench/README.md discusses the results.

Output: a JSON file (``--out``) and markdown tables on stdout; progress goes to stderr.
"""

from __future__ import annotations

import os

# numpy/scipy's OpenBLAS thread pools spin after a BLAS call; on 2 shared cores that steals time
# from the run being measured. Nothing timed here uses BLAS.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import math
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numba
import numpy as np
import scipy
from scipy.integrate import ode, solve_ivp

import hmfreduced
from hmfreduced.averaging import BUMP_NORM, accumulator_size, subwindow_statistics, taper
from hmfreduced.model.full import _rhs as _hmf_rhs  # the compiled kernel, only for the callback-cost breakdown

HERE = Path(__file__).resolve().parent
BUILD = HERE / "build"
TWO_PI = 2.0 * math.pi
RATES = ("w_Omega", "w_Gamma", "w_F")

# Reference: hmfreduced DOP853 at the tightest tolerance Hairer's code handles comfortably. Its own
# error is checked against REF_CHECKS: CVODE at 1e-11 (another method) and the independent numpy
# implementation of the equations at 1e-12 (another code).
REF = ("hmf-dop853", 1e-12)
REF_CHECKS = (("hmf-cvode", 1e-11), ("scipy-dop853", 1e-12))
# atol = rtol * ATOL_RATIO for every adaptive method (hmfreduced's defaults are 1e-8 / 1e-10).
ATOL_RATIO = 1e-2
RK4_STEPS_PER_PERIOD = 100
MAX_STEPS = 500_000

# Per N: spans in forcing periods (dynamics-only phase, sub-windows x periods each), repetitions.
# Sub-windows hold >= 10 periods (hmfreduced warns below); the averaging error of such short
# windows cancels in the comparison because every method uses the identical taper.
FULL_PLAN = {
    100: {"transient": 40, "n_sub": 4, "sub": 16, "reps": 9},
    1000: {"transient": 10, "n_sub": 2, "sub": 10, "reps": 3},
    10000: {"transient": 5, "n_sub": 2, "sub": 10, "reps": 2},
}
QUICK_PLAN = {
    100: {"transient": 5, "n_sub": 2, "sub": 10, "reps": 3},
    1000: {"transient": 2, "n_sub": 2, "sub": 10, "reps": 1},
    10000: {"transient": 1, "n_sub": 2, "sub": 10, "reps": 1},
}
# Warm-up before the timed spans: the ringing of oscillator 1 at sqrt(F) (which sets the step size
# in regime 1b) decays as exp(-gamma_1 tau / 2); 60 periods leave < 1e-16 of it.
WARM_PERIODS = 60


# ----------------------------------------------------------------------------- cases
def make_case(regime: str, N: int, seed: int = 1):
    """Regime 1b (Fig. 3, case A) or regime 2 (Fig. 4, case A) with N oscillators."""
    if regime == "1b":
        gamma = hmfreduced.draw_gamma(N, 0.2, 0.05, seed=seed)
        return hmfreduced.Params.from_Kbar(N, 0.8, 100.0, gamma)
    if regime == "2":
        gamma = hmfreduced.draw_gamma(N, 0.2, 0.05, seed=seed, gamma1=10.0)
        return hmfreduced.Params.from_Kbar(N, 0.8, 0.5, gamma)
    raise ValueError(regime)


def warm_state(params, periods: int = WARM_PERIODS) -> np.ndarray:
    """State after ``periods`` forcing periods from rest; phases reduced mod 2 pi.

    The end time is a whole number of periods, so the state can restart a run at tau = 0
    (the equations are 2 pi-periodic in tau and in every phase).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # two 1-period sub-windows: unused averages
        run = hmfreduced.simulate(params, transient=(periods - 2) * TWO_PI, window=2 * TWO_PI, n_sub=2,
                                  method="dop853", rtol=1e-10, atol=1e-12)
    y = run.y_final.copy()
    y[:params.N] = np.mod(y[:params.N], TWO_PI)
    return y


def segments(transient: float, window: float, n_sub: int):
    """Segment ends of hmfreduced.solve.integrate.run_model (mirrored so every method stops at the same times)."""
    n_tr = 0 if transient == 0 else max(1, min(10, int(transient // (20 * TWO_PI))))
    tr_ends = [transient * (i + 1) / n_tr for i in range(n_tr)]
    boundaries = transient + (window / n_sub) * np.arange(n_sub + 1)
    boundaries[-1] = transient + window
    return tr_ends, list(boundaries[1:])


def rates_from_boundaries(acc_at: np.ndarray, N: int) -> dict:
    _, mean, _ = subwindow_statistics(np.asarray(acc_at))
    return {name: mean[j * N:(j + 1) * N].copy() for j, name in enumerate(RATES + ("frequency",))}


# ----------------------------------------------------------------------------- numpy rhs (scipy)
def numpy_rhs(params, acc: bool, tau0: float = 0.0, sub_len: float = 1.0, n_sub: int = 1):
    """Plain numpy right-hand side of (mot1)/(motn), O(N) mean field; with the accumulators if acc."""
    N = params.N
    gamma = np.array(params.gamma)
    Kbar, k, F = params.Kbar, params.k, params.F

    def f(t, y):
        theta = y[:N]
        p = y[N:2 * N]
        s = np.sin(theta)
        c = np.cos(theta)
        S = s[1:].sum() / (N - 1)
        C = c[1:].sum() / (N - 1)
        fO = Kbar * (S * c - C * s)
        fG = -gamma * p
        fF = k * (s[0] * c - c[0] * s)
        fF[0] = F * math.sin(t - theta[0])
        if not acc:
            return np.concatenate((p, fO + fG + fF))
        g = taper(t, tau0, sub_len, n_sub)
        gp = g * p
        return np.concatenate((p, fO + fG + fF, fO * gp, fG * gp, fF * gp, gp, (g,)))

    return f


# ----------------------------------------------------------------------------- compiled RK4
@numba.njit(cache=True)
def _rhs_nb(tau, y, ydot, gamma, Kbar, k, F, sn, cn, acc, tau0, sub_len, n_sub):
    N = gamma.shape[0]
    for n in range(N):
        sn[n] = math.sin(y[n])
        cn[n] = math.cos(y[n])
    C = 0.0
    S = 0.0
    for n in range(1, N):
        C += cn[n]
        S += sn[n]
    C /= N - 1
    S /= N - 1
    s1 = sn[0]
    c1 = cn[0]
    g = taper(tau, tau0, sub_len, n_sub) if acc else 0.0
    for n in range(N):
        p = y[N + n]
        fO = Kbar * (S * cn[n] - C * sn[n])
        fG = -gamma[n] * p
        if n == 0:
            fF = F * math.sin(tau - y[0])
        else:
            fF = k * (s1 * cn[n] - c1 * sn[n])
        ydot[n] = p
        ydot[N + n] = fO + fG + fF
        if acc:
            gp = g * p
            ydot[2 * N + n] = fO * gp
            ydot[3 * N + n] = fG * gp
            ydot[4 * N + n] = fF * gp
            ydot[5 * N + n] = gp
    if acc:
        ydot[6 * N] = g


@numba.njit(cache=True)
def _rk4(y, t0, t1, n_steps, gamma, Kbar, k, F, acc, tau0, sub_len, n_sub):
    """Classical RK4 from t0 to t1 in n_steps equal steps; y (updated in place) has 2N or 6N+1 entries."""
    n = y.shape[0]
    N = gamma.shape[0]
    sn = np.empty(N)
    cn = np.empty(N)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    h = (t1 - t0) / n_steps
    for i in range(n_steps):
        t = t0 + i * h
        _rhs_nb(t, y, k1, gamma, Kbar, k, F, sn, cn, acc, tau0, sub_len, n_sub)
        for j in range(n):
            tmp[j] = y[j] + 0.5 * h * k1[j]
        _rhs_nb(t + 0.5 * h, tmp, k2, gamma, Kbar, k, F, sn, cn, acc, tau0, sub_len, n_sub)
        for j in range(n):
            tmp[j] = y[j] + 0.5 * h * k2[j]
        _rhs_nb(t + 0.5 * h, tmp, k3, gamma, Kbar, k, F, sn, cn, acc, tau0, sub_len, n_sub)
        for j in range(n):
            tmp[j] = y[j] + h * k3[j]
        _rhs_nb(t + h, tmp, k4, gamma, Kbar, k, F, sn, cn, acc, tau0, sub_len, n_sub)
        for j in range(n):
            y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


# ----------------------------------------------------------------------------- runners
# Each runner returns {"rates": {...}, "wall": total s, "wall_transient": s, "wall_window": s,
# "nsteps": int or None, "nfev": int or None, "y_final": ndarray (2N,)}.
def run_hmf(params, y0, spans, method, rtol):
    transient, window, n_sub = spans
    t = time.perf_counter()
    run = hmfreduced.simulate(params, transient=transient, window=window, n_sub=n_sub, method=method,
                              rtol=rtol, atol=rtol * ATOL_RATIO, initial=y0, max_steps=MAX_STEPS)
    wall = time.perf_counter() - t
    s = run.stats
    return {"rates": {"w_Omega": run.w_Omega, "w_Gamma": run.w_Gamma, "w_F": run.w_F, "frequency": run.frequency},
            "wall": wall, "wall_transient": s["transient"]["wall_time"], "wall_window": s["window"]["wall_time"],
            "nsteps": s["nsteps"], "nfev": s["nfev"],
            "phase_steps": [s["transient"]["nsteps"], s["window"]["nsteps"]],
            "phase_nfev": [s["transient"]["nfev"], s["window"]["nfev"]], "y_final": run.y_final}


def run_scipy(params, y0, spans, rtol):
    transient, window, n_sub = spans
    N = params.N
    tr_ends, win_ends = segments(transient, window, n_sub)
    atol = rtol * ATOL_RATIO
    nfev = 0
    c0 = time.perf_counter()
    f = numpy_rhs(params, False)
    y, t = np.array(y0, dtype=float), 0.0
    for t1 in tr_ends:
        r = solve_ivp(f, (t, t1), y, method="DOP853", rtol=rtol, atol=atol, t_eval=[t1])
        if not r.success:
            raise RuntimeError(f"solve_ivp failed: {r.message}")
        y, t, nfev = r.y[:, -1], t1, nfev + r.nfev
    c1 = time.perf_counter()
    f = numpy_rhs(params, True, transient, window / n_sub, n_sub)
    y = np.concatenate([y, np.zeros(4 * N + 1)])
    acc_at = [y[2 * N:].copy()]
    for t1 in win_ends:
        r = solve_ivp(f, (t, t1), y, method="DOP853", rtol=rtol, atol=atol, t_eval=[t1])
        if not r.success:
            raise RuntimeError(f"solve_ivp failed: {r.message}")
        y, t, nfev = r.y[:, -1], t1, nfev + r.nfev
        acc_at.append(y[2 * N:].copy())
    c2 = time.perf_counter()
    return {"rates": rates_from_boundaries(np.array(acc_at), N), "wall": c2 - c0, "wall_transient": c1 - c0,
            "wall_window": c2 - c1, "nsteps": None, "nfev": nfev, "y_final": y[:2 * N].copy()}


def run_rk4(params, y0, spans, rtol=None):
    transient, window, n_sub = spans
    N = params.N
    tr_ends, win_ends = segments(transient, window, n_sub)
    dt = TWO_PI / RK4_STEPS_PER_PERIOD
    g, Kbar, k, F = np.array(params.gamma), params.Kbar, params.k, params.F
    sub_len = window / n_sub
    nsteps = 0
    c0 = time.perf_counter()
    y, t = np.array(y0, dtype=float), 0.0
    for t1 in tr_ends:
        n = max(1, round((t1 - t) / dt))
        _rk4(y, t, t1, n, g, Kbar, k, F, False, 0.0, 1.0, 1)
        t, nsteps = t1, nsteps + n
    c1 = time.perf_counter()
    y = np.concatenate([y, np.zeros(4 * N + 1)])
    acc_at = [y[2 * N:].copy()]
    for t1 in win_ends:
        n = max(1, round((t1 - t) / dt))
        _rk4(y, t, t1, n, g, Kbar, k, F, True, transient, sub_len, n_sub)
        t, nsteps = t1, nsteps + n
        acc_at.append(y[2 * N:].copy())
    c2 = time.perf_counter()
    return {"rates": rates_from_boundaries(np.array(acc_at), N), "wall": c2 - c0, "wall_transient": c1 - c0,
            "wall_window": c2 - c1, "nsteps": nsteps, "nfev": 4 * nsteps, "y_final": y[:2 * N].copy()}


def build_native() -> Path:
    """Compile bench/native_cvode.c into bench/build/ (gcc -O2, Debian's SUNDIALS 6)."""
    BUILD.mkdir(exist_ok=True)
    exe = BUILD / "native_cvode"
    src = HERE / "native_cvode.c"
    if exe.exists() and exe.stat().st_mtime > src.stat().st_mtime:
        return exe
    cmd = ["gcc", "-O2", "-o", str(exe), str(src), "-lsundials_cvode", "-lsundials_nvecserial",
           "-lsundials_sunnonlinsolfixedpoint", "-lm"]
    subprocess.run(cmd, check=True)
    return exe


def f32(x: float) -> float:
    """scikits.odes 2.7.0 converts rtol/atol through a C float (its .pxd types sunrealtype as float)."""
    return float(np.float32(x))


def native_input(params, y0, spans, rtol, max_order: int = 0) -> str:
    transient, window, n_sub = spans
    tr_ends, win_ends = segments(transient, window, n_sub)
    fmt = lambda a: " ".join(repr(float(v)) for v in a)  # noqa: E731  (repr: exact round trip)
    return "\n".join([
        f"N {params.N}", f"Kbar {params.Kbar!r}", f"k {params.k!r}", f"F {params.F!r}",
        f"rtol {f32(rtol)!r}", f"atol {f32(rtol * ATOL_RATIO)!r}", f"max_steps {MAX_STEPS}", "t0 0.0",
        f"transient_out {len(tr_ends)} {fmt(tr_ends)}", f"window_out {len(win_ends)} {fmt(win_ends)}",
        f"tau0 {float(transient)!r}", f"sub_len {window / n_sub!r}", f"n_sub {n_sub}", f"bump_norm {BUMP_NORM!r}",
        f"max_order {int(max_order)}",
        f"gamma {fmt(params.gamma)}", f"y0 {fmt(y0)}", ""])


def run_native(params, y0, spans, rtol, exe, workdir, max_order: int = 0):
    N = params.N
    path = Path(workdir) / f"native_{N}_{params.F:g}_{rtol:g}_q{max_order}.txt"
    if not path.exists():
        path.write_text(native_input(params, y0, spans, rtol, max_order))
    p = subprocess.run([str(exe), str(path)], capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"native_cvode failed ({p.returncode}): {p.stderr[-2000:]} {p.stdout[:500]}")
    out = json.loads(p.stdout)
    tr, win = out["transient"], out["window"]
    return {"rates": rates_from_boundaries(np.array(out["boundary_acc"]), N), "wall": out["total_s"],
            "cpu": out["total_cpu_s"], "wall_transient": tr["solve_s"], "wall_window": win["solve_s"],
            "netf": tr["netf"] + win["netf"], "nncf": tr["nncf"] + win["nncf"], "nni": tr["nni"] + win["nni"],
            "setup": tr["setup_s"] + win["setup_s"],
            "nsteps": tr["nsteps"] + win["nsteps"], "nfev": tr["nfev"] + win["nfev"],
            "phase_steps": [tr["nsteps"], win["nsteps"]], "phase_nfev": [tr["nfev"], win["nfev"]],
            "y_final": np.array(out["y_final"])}


# ----------------------------------------------------------------------------- errors
def rate_errors(rates: dict, ref: dict) -> dict:
    """Errors of the rates against the reference.

    ``all``: max over X in (Omega, Gamma, F) and all N oscillators of |w_n^X - ref_n^X|, divided by
    the largest reference rate max |ref_n^X| (in practice |w_1^F| ~ |w_1^Gamma|);
    ``set``: the same over the Omega-set n = 2..N only (the rates of Figs. 2-4), scaled by the
    largest Omega-set rate; ``w1_Omega``: relative error of w_1^Omega, the smallest of oscillator 1's
    rates; ``X`` / ``X_set``: per rate, scaled by that rate's own largest value; ``abs``: the
    unscaled max abs error.
    """
    d = {X: np.abs(rates[X] - ref[X]) for X in RATES}
    scale = max(np.abs(ref[X]).max() for X in RATES)
    scale_set = max(np.abs(ref[X][1:]).max() for X in RATES)
    e = {"all": float(max(d[X].max() for X in RATES) / scale),
         "set": float(max(d[X][1:].max() for X in RATES) / scale_set),
         "w1_Omega": float(d["w_Omega"][0] / abs(ref["w_Omega"][0])),
         "abs": float(max(d[X].max() for X in RATES))}
    for X in RATES:
        e[X] = float(d[X].max() / np.abs(ref[X]).max())
        e[X + "_set"] = float(d[X][1:].max() / np.abs(ref[X][1:]).max())
    return e


# ----------------------------------------------------------------------------- callback cost
@numba.njit(cache=True)
def _kernel_loop(n_calls, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub):
    for i in range(n_calls):
        _hmf_rhs(10.0 + 1e-3 * i, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub)


@numba.njit(cache=True)
def _noop12(tau, y, ydot, gamma, Kbar, k, F, work, acc, tau0, sub_len, n_sub):
    pass


@numba.njit(cache=True)
def _noop3(tau, y, ydot):
    pass


def callback_breakdown(params, n_calls: int = 20000, reps: int = 5) -> dict:
    """Cost of one right-hand-side call of hmfreduced's CVODE callback, split into its parts (us).

    ``kernel``: hmfreduced.model.full._rhs itself, called from compiled code (no dispatch);
    ``closure``: the Python callback that hmfreduced hands scikits.odes (closure -> numba dispatch
    with 12 arguments -> kernel), called from a Python loop; ``dispatch12`` / ``dispatch3``: a
    numba function that does nothing, called with the same 12 arguments / with (t, y, ydot) only;
    ``python_call``: a Python function that does nothing. scikits.odes' own per-call work (copying
    y into a numpy array and ydot back, the Cython -> Python call) is what remains of the measured
    per-call difference to the native C program.
    """
    from hmfreduced.model import full
    from hmfreduced.model.contract import Phase
    N = params.N
    model = full.model(params)
    work = np.empty((2, N))
    out = {}
    for acc in (False, True):
        n = 2 * N + accumulator_size(N) if acc else 2 * N
        y = np.random.default_rng(0).uniform(-1.0, 1.0, n)
        ydot = np.empty(n)
        f = model.rhs(Phase((5.0, 50.0, 2)) if acc else Phase())
        args = (params.gamma, params.Kbar, params.k, params.F, work, acc, 5.0, 50.0, 2)
        _kernel_loop(2, y, ydot, *args)
        _noop12(0.0, y, ydot, *args)
        _noop3(0.0, y, ydot)
        f(0.0, y, ydot)

        def python_noop(t, y, ydot):
            pass

        timings = {"kernel": [], "closure": [], "dispatch12": [], "dispatch3": [], "python_call": []}
        for _ in range(reps):
            c = time.perf_counter()
            _kernel_loop(n_calls, y, ydot, *args)
            timings["kernel"].append(time.perf_counter() - c)
            c = time.perf_counter()
            for i in range(n_calls):
                f(10.0, y, ydot)
            timings["closure"].append(time.perf_counter() - c)
            c = time.perf_counter()
            for i in range(n_calls):
                _noop12(10.0, y, ydot, *args)
            timings["dispatch12"].append(time.perf_counter() - c)
            c = time.perf_counter()
            for i in range(n_calls):
                _noop3(10.0, y, ydot)
            timings["dispatch3"].append(time.perf_counter() - c)
            c = time.perf_counter()
            for i in range(n_calls):
                python_noop(10.0, y, ydot)
            timings["python_call"].append(time.perf_counter() - c)
        out["window" if acc else "dynamics"] = {k: 1e6 * statistics.median(v) / n_calls for k, v in timings.items()}
    return out


# ----------------------------------------------------------------------------- DOP853 controllers
def dop853_step_statistics(params, y0, periods: int = 30, tols=(1e-6, 1e-8, 1e-10)) -> list:
    """Accepted/rejected steps of Hairer's DOP853 (the Fortran code behind scikits.odes' 'dop853',
    here through scipy.integrate.ode) against scipy's Python port of the same method, on the
    dynamics only (2N states) over ``periods`` forcing periods, numpy right-hand side for both.
    ``beta`` is Hairer's stabilised step-size control parameter (0 is the default)."""
    f = numpy_rhs(params, False)
    T = periods * TWO_PI
    rows = []
    for rtol in tols:
        row = {"rtol": rtol}
        for beta in (0.0, 0.04):
            count = [0]

            def g(t, y):
                count[0] += 1
                return f(t, y)

            o = ode(g).set_integrator("dop853", rtol=rtol, atol=rtol * ATOL_RATIO, nsteps=MAX_STEPS, beta=beta)
            o.set_initial_value(y0, 0.0)
            o.integrate(T)
            iw = o._integrator.iwork  # Hairer's IWORK(17..20): NFCN, NSTEP, NACCPT, NREJCT
            row[f"hairer_beta{beta:g}"] = {"nfev": count[0], "accepted": int(iw[18]), "rejected": int(iw[19])}
        r = solve_ivp(f, (0.0, T), y0, method="DOP853", rtol=rtol, atol=rtol * ATOL_RATIO)
        h = np.diff(r.t)
        row["scipy"] = {"nfev": int(r.nfev), "accepted": int(h.size), "h_median": float(np.median(h)),
                        "h_min": float(h.min()), "h_max": float(h.max())}
        rows.append(row)
    return rows


# ----------------------------------------------------------------------------- the benchmark
def configs(tols, with_native: bool):
    """Units of work for one repetition; hmfreduced's CVODE and the C program run back to back as
    one unit, so that each pair of runs sees the same load on the shared cores."""
    c = []
    for rtol in tols:
        c.append((("hmf-cvode", rtol), ("native-cvode", rtol)) if with_native else (("hmf-cvode", rtol),))
        c.append((("hmf-dop853", rtol),))
        c.append((("scipy-dop853", rtol),))
    c.append((("rk4", None),))
    return c


def run_one(name, rtol, params, y0, spans, exe, workdir):
    """One run of one method; adds "cpu", the CPU time of the run (the C program measures its own)."""
    if name == "native-cvode":
        # the same maximum Adams order as hmfreduced's CVODE driver
        from hmfreduced.solve.methods import METHOD_TABLE
        return run_native(params, y0, spans, rtol, exe, workdir,
                          max_order=METHOD_TABLE["cvode"].DEFAULTS["cvode_max_order"])
    c = time.process_time()
    if name == "hmf-cvode":
        r = run_hmf(params, y0, spans, "cvode", rtol)
    elif name == "hmf-dop853":
        r = run_hmf(params, y0, spans, "dop853", rtol)
    elif name == "scipy-dop853":
        r = run_scipy(params, y0, spans, rtol)
    elif name == "rk4":
        r = run_rk4(params, y0, spans)
    else:
        raise ValueError(name)
    r["cpu"] = time.process_time() - c
    return r


def _reference(regime, N, params, y0, spans, exe, workdir, log, ref_checks):
    """The reference run and, optionally, its cross-checks against other methods."""
    c = time.perf_counter()
    ref = run_one(*REF, params, y0, spans, exe, workdir)
    log(f"[{regime} N={N}] reference {REF[0]} rtol {REF[1]:g}: {time.perf_counter() - c:.1f} s")
    checks = {}
    if ref_checks:
        for name, rtol in REF_CHECKS:
            c = time.perf_counter()
            r = run_one(name, rtol, params, y0, spans, exe, workdir)
            checks[f"{name}@{rtol:g}"] = rate_errors(r["rates"], ref["rates"])
            log(f"[{regime} N={N}] reference check {name} rtol {rtol:g}: err all {checks[f'{name}@{rtol:g}']['all']:.2e}"
                f" ({time.perf_counter() - c:.1f} s)")
    return ref, checks


def _repetitions(regime, N, reps, units, params, y0, spans, exe, workdir, log):
    """Every configuration ``reps`` times, interleaved; returns (timings per config, the first run of each)."""
    samples = {cfg: [] for unit in units for cfg in unit}
    first = {}
    for rep in range(reps):
        # Rotate the order each repetition so no method always runs first/last on the shared cores.
        order = units[rep % len(units):] + units[:rep % len(units)]
        if rep % 2:
            order = [unit[::-1] for unit in order[::-1]]
        for unit in order:
            for cfg in unit:
                r = run_one(*cfg, params, y0, spans, exe, workdir)
                samples[cfg].append({k: r[k] for k in ("wall", "cpu", "wall_transient", "wall_window")})
                first.setdefault(cfg, r)
        log(f"[{regime} N={N}] repetition {rep + 1}/{reps} done")
    return samples, first


def _row(regime, N, cfg, runs, r, ref, T0, W):
    """The table row of one configuration from its timed repetitions and its first run."""
    name, rtol = cfg
    med = {k: statistics.median(s[k] for s in runs) for k in ("wall", "wall_transient", "wall_window")}
    return {"regime": regime, "N": N, "method": name, "rtol": rtol,
            "atol": None if rtol is None else rtol * ATOL_RATIO,
            "wall_median_s": med["wall"], "wall_transient_median_s": med["wall_transient"],
            "wall_window_median_s": med["wall_window"],
            "wall_other_median_s": statistics.median(s["wall"] - s["wall_transient"] - s["wall_window"] for s in runs),
            "per_tau_total": med["wall"] / (T0 + W), "per_tau_transient": med["wall_transient"] / T0,
            "per_tau_window": med["wall_window"] / W,
            "cpu_median_s": statistics.median(s["cpu"] for s in runs), "walls": [s["wall"] for s in runs],
            "nsteps": r["nsteps"], "nfev": r["nfev"], "phase_steps": r.get("phase_steps"),
            "phase_nfev": r.get("phase_nfev"), "netf": r.get("netf"), "nncf": r.get("nncf"),
            "errors": rate_errors(r["rates"], ref["rates"])}


def _native_ratio(regime, N, rtol, samples, first):
    """hmfreduced's CVODE against the C program at the same settings, from their paired repetitions."""
    py, cc = samples[("hmf-cvode", rtol)], samples[("native-cvode", rtol)]
    rp, rc = first[("hmf-cvode", rtol)], first[("native-cvode", rtol)]

    def med(xs, k):
        return statistics.median(x[k] for x in xs)

    return {
        "regime": regime, "N": N, "rtol": rtol, "reps": len(py),
        "hmf_total_s": med(py, "wall"), "native_total_s": med(cc, "wall"),
        "ratio_total": med(py, "wall") / med(cc, "wall"),
        "ratio_total_min": min(x["wall"] for x in py) / min(x["wall"] for x in cc),
        "ratio_total_cpu": med(py, "cpu") / med(cc, "cpu"),
        "ratio_transient": med(py, "wall_transient") / med(cc, "wall_transient"),
        "ratio_window": med(py, "wall_window") / med(cc, "wall_window"),
        # ratio of paired (same repetition) runs, as a check on the medians
        "ratio_total_paired": [a["wall"] / b["wall"] for a, b in zip(py, cc)],
        "ratio_total_paired_median": statistics.median(a["wall"] / b["wall"] for a, b in zip(py, cc)),
        # extra time per right-hand-side call of hmfreduced over the C program, per phase (us)
        "extra_us_per_rhs_call": [1e6 * (med(py, k) - med(cc, k)) / nf for k, nf in
                                  zip(("wall_transient", "wall_window"), rc["phase_nfev"])],
        "native_us_per_rhs_call": [1e6 * med(cc, k) / nf for k, nf in
                                   zip(("wall_transient", "wall_window"), rc["phase_nfev"])],
        "hmf_phase_steps": rp["phase_steps"], "native_phase_steps": rc["phase_steps"],
        "hmf_phase_nfev": rp["phase_nfev"], "native_phase_nfev": rc["phase_nfev"],
        "rates_max_rel_diff": rate_errors(rp["rates"], rc["rates"])["all"],
        "y_final_max_abs_diff": float(np.max(np.abs(rp["y_final"] - rc["y_final"]))),
    }


def _max_order(regime, N, tols, params, y0, spans, exe, workdir, ref, log):
    """CVODE's maximum Adams order 12 (SUNDIALS' default) against 5, C program only, N = 100."""
    rows = []
    for rtol in tols:
        for q in (0, 5):
            runs = [run_native(params, y0, spans, rtol, exe, workdir, max_order=q) for _ in range(3)]
            r = runs[0]
            rows.append({"regime": regime, "N": N, "rtol": rtol, "max_order": q or 12,
                         "wall_median_s": statistics.median(x["wall"] for x in runs),
                         "nsteps": r["nsteps"], "nfev": r["nfev"], "netf": r["netf"], "nncf": r["nncf"],
                         "errors": rate_errors(r["rates"], ref["rates"])})
    log(f"[{regime} N={N}] CVODE max-order comparison done")
    return rows


def bench_case(regime, N, plan, tols, exe, workdir, log, ref_checks=True):
    """One (regime, N): the reference, every method's interleaved repetitions, the native-C ratios, the CVODE
    order comparison; returns (case record, rows, native ratios, max-order rows)."""
    params = make_case(regime, N)
    T0 = plan["transient"] * TWO_PI
    W = plan["n_sub"] * plan["sub"] * TWO_PI
    spans = (T0, W, plan["n_sub"])
    c = time.perf_counter()
    y0 = warm_state(params)
    log(f"[{regime} N={N}] warm state after {WARM_PERIODS} periods: {time.perf_counter() - c:.1f} s")
    ref, checks = _reference(regime, N, params, y0, spans, exe, workdir, log, ref_checks)
    units = configs(tols, exe is not None)
    samples, first = _repetitions(regime, N, plan["reps"], units, params, y0, spans, exe, workdir, log)
    rows = [_row(regime, N, cfg, samples[cfg], first[cfg], ref, T0, W) for unit in units for cfg in unit]
    native = [_native_ratio(regime, N, rtol, samples, first) for rtol in tols] if exe is not None else []
    max_order = _max_order(regime, N, tols, params, y0, spans, exe, workdir, ref, log) if exe is not None and N == 100 \
        else []
    case = {"regime": regime, "N": N, "params": {k: v for k, v in params.to_dict().items() if k != "gamma"},
            "spans": {"transient": T0, "window": W, "n_sub": plan["n_sub"], "warm_periods": WARM_PERIODS},
            "reps": plan["reps"], "reference": {"method": REF[0], "rtol": REF[1], "atol": REF[1] * ATOL_RATIO,
                                                "nsteps": ref["nsteps"], "nfev": ref["nfev"],
                                                "w1": {X: float(ref["rates"][X][0]) for X in RATES},
                                                "set_max_abs": {X: float(np.abs(ref["rates"][X][1:]).max()) for X in RATES}},
            "reference_checks": checks}
    return case, rows, native, max_order


# ----------------------------------------------------------------------------- report
def fmt_e(x):
    return "-" if x is None else f"{x:.1e}"


def _md_cases(results) -> list:
    out = []
    for case in results["cases"]:
        sp = case["spans"]
        out.append(f"### Regime {case['regime']}, N = {case['N']} (F = {case['params']['F']:g}, Kbar = "
                   f"{case['params']['Kbar']:g}, gamma_1 = {case['params']['gamma_1']:.3g}, <gamma> = "
                   f"{case['params']['gamma_mean']:.3g}); spans: dynamics {sp['transient']:.4g} + window "
                   f"{sp['window']:.4g} tau ({sp['n_sub']} sub-windows), {case['reps']} repetitions\n")
        ref = case["reference"]
        chk = "; ".join(f"{k}: all {v['all']:.1e}, set {v['set']:.1e}, w1_Omega {v['w1_Omega']:.1e}"
                        for k, v in case["reference_checks"].items())
        out.append(f"Reference {ref['method']} rtol {ref['rtol']:g} (w_1^Omega = {ref['w1']['w_Omega']:.6e}, "
                   f"w_1^F = {ref['w1']['w_F']:.6e}). Its cross-checks: {chk or 'not run'}.\n")
        out.append("| method | rtol | window ms/tau | dynamics ms/tau | total ms/tau | steps | rhs evals | "
                   "err all | err Omega-set | err w1_Omega |")
        out.append("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in (r for r in results["rows"] if r["regime"] == case["regime"] and r["N"] == case["N"]):
            e = r["errors"]
            rt = "dt=2pi/100" if r["rtol"] is None else f"{r['rtol']:g}"
            out.append(f"| {r['method']} | {rt} | {1e3 * r['per_tau_window']:.3g} | {1e3 * r['per_tau_transient']:.3g} | "
                       f"{1e3 * r['per_tau_total']:.3g} | {r['nsteps'] if r['nsteps'] is not None else '-'} | "
                       f"{r['nfev']} | {fmt_e(e['all'])} | {fmt_e(e['set'])} | {fmt_e(e['w1_Omega'])} |")
        out.append("")
    return out


def _md_native(results) -> list:
    if not results["native"]:
        return []
    out = ["### hmfreduced CVODE vs native C CVODE (same settings, same problem and span)\n",
           "Ratios hmf / C: of the median wall times of whole runs (**bold**), of the fastest runs, of the "
           "median CPU times, median of the paired (back-to-back) ratios; of the median solver wall times "
           "of the dynamics-only phase and of the window.\n",
           "| regime | N | rtol | hmf total s | C total s | ratio total | ratio min | ratio CPU | ratio paired | "
           "ratio dynamics | ratio window | steps hmf (dyn, win) | steps C (dyn, win) | rates rel. diff |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for n in results["native"]:
        out.append(f"| {n['regime']} | {n['N']} | {n['rtol']:g} | {n['hmf_total_s']:.3g} | {n['native_total_s']:.3g} | "
                   f"**{n['ratio_total']:.2f}** | {n['ratio_total_min']:.2f} | {n['ratio_total_cpu']:.2f} | "
                   f"{n['ratio_total_paired_median']:.2f} | {n['ratio_transient']:.2f} | {n['ratio_window']:.2f} | "
                   f"{n['hmf_phase_steps'][0]}, {n['hmf_phase_steps'][1]} | "
                   f"{n['native_phase_steps'][0]}, {n['native_phase_steps'][1]} | {n['rates_max_rel_diff']:.1e} |")
    out += ["", "Extra time of hmfreduced per right-hand-side call, (hmf - C) / rhs evaluations, us "
            "(dynamics phase, window phase), against the C program's total time per call:\n",
            "| regime | N | rtol | extra us/call (dyn, win) | C us/call (dyn, win) |", "|---|---:|---:|---:|---:|"]
    for n in results["native"]:
        out.append(f"| {n['regime']} | {n['N']} | {n['rtol']:g} | {n['extra_us_per_rhs_call'][0]:.2f}, "
                   f"{n['extra_us_per_rhs_call'][1]:.2f} | {n['native_us_per_rhs_call'][0]:.1f}, "
                   f"{n['native_us_per_rhs_call'][1]:.1f} |")
    return out + [""]


def _md_max_order(results) -> list:
    mo = results.get("cvode_max_order")
    if not mo:
        return []
    out = ["### CVODE (C program) with the default maximum Adams order 12 vs 5, N = 100, same runs as above\n",
           "| regime | rtol | max order | wall s (median of 3) | steps | rhs evals | error-test failures | "
           "err all | err Omega-set | err w1_Omega |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in mo:
        e = r["errors"]
        out.append(f"| {r['regime']} | {r['rtol']:g} | {r['max_order']} | {r['wall_median_s']:.3g} | {r['nsteps']} | "
                   f"{r['nfev']} | {r['netf']} | {fmt_e(e['all'])} | {fmt_e(e['set'])} | {fmt_e(e['w1_Omega'])} |")
    return out + [""]


def _md_callback(results) -> list:
    cb = results.get("callback_breakdown_N100")
    if not cb:
        return []
    out = ["### Cost of one right-hand-side call at N = 100 (us, medians)\n",
           "| phase | kernel (compiled loop) | hmfreduced callback from Python | numba no-op, 12 args | "
           "numba no-op, 3 args | Python no-op |", "|---|---:|---:|---:|---:|---:|"]
    for ph, v in cb.items():
        out.append(f"| {ph} | {v['kernel']:.2f} | {v['closure']:.2f} | {v['dispatch12']:.2f} | "
                   f"{v['dispatch3']:.2f} | {v['python_call']:.2f} |")
    return out + [""]


def _md_steps(results) -> list:
    ds = results.get("dop853_steps_N100")
    if not ds:
        return []
    out = ["### DOP853 step control at N = 100: Hairer's code (scikits.odes' 'dop853') vs scipy's port\n",
           "Dynamics only, numpy right-hand side for both, from the warm state; steps accepted + rejected.\n",
           "| regime | rtol | Hairer beta=0: acc + rej (nfev) | Hairer beta=0.04: acc + rej (nfev) | "
           "scipy DOP853: steps (nfev) |", "|---|---:|---:|---:|---:|"]
    for regime, rows in ds.items():
        for r in rows:
            a, b, c = r["hairer_beta0"], r["hairer_beta0.04"], r["scipy"]
            out.append(f"| {regime} | {r['rtol']:g} | {a['accepted']} + {a['rejected']} ({a['nfev']}) | "
                       f"{b['accepted']} + {b['rejected']} ({b['nfev']}) | {c['accepted']} ({c['nfev']}) |")
    return out + [""]


def markdown(results) -> str:
    """The results as the markdown sections of bench/README.md."""
    m = results["machine"]
    head = (f"Machine: {m['cpu']}, {m['cores']} cores; Python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, "
            f"numba {m['numba']}, scikits.odes {m['scikits.odes']}, SUNDIALS {m['sundials']}, gcc {m['gcc']}. "
            f"Run: `{results['command']}`, {results['run_time_s'] / 60:.1f} min.\n")
    sections = (_md_cases, _md_native, _md_max_order, _md_callback, _md_steps)
    return "\n".join([head] + [line for section in sections for line in section(results)])


def machine_info() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        gcc = subprocess.run(["gcc", "-dumpfullversion"], capture_output=True, text=True).stdout.strip()
    except OSError:
        gcc = "none"
    sundials = "unknown"
    hdr = Path("/usr/include/sundials/sundials_config.h")
    if hdr.exists():
        for line in hdr.read_text().splitlines():
            if line.startswith("#define SUNDIALS_VERSION "):
                sundials = line.split()[-1].strip('"')
    from importlib.metadata import version
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__, "scikits.odes": version("scikits.odes"),
            "sundials": sundials, "gcc": gcc, "hmfreduced": hmfreduced.__version__, "platform": platform.platform()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short spans, one or few repetitions (< 2 min)")
    ap.add_argument("--N", type=int, nargs="+", default=None, help="ensemble sizes (default 100 1000 10000; quick: 100 1000)")
    ap.add_argument("--regimes", nargs="+", default=["1b", "2"], choices=["1b", "2"])
    ap.add_argument("--tols", type=float, nargs="+", default=[1e-6, 1e-8, 1e-10], help="rtol of the adaptive methods")
    ap.add_argument("--reps", type=int, default=None, help="override the repetitions of the plan")
    ap.add_argument("--no-native", action="store_true", help="skip the native C CVODE program")
    ap.add_argument("--no-ref-checks", action="store_true", help="skip the cross-checks of the reference")
    ap.add_argument("--out", default=None, help="JSON output (default bench/results.json, quick: bench/results-quick.json)")
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = str(HERE / ("results-quick.json" if args.quick else "results.json"))
    plan = QUICK_PLAN if args.quick else FULL_PLAN
    Ns = args.N or ([100, 1000] if args.quick else [100, 1000, 10000])
    t_start = time.perf_counter()
    log = lambda s: print(f"{time.perf_counter() - t_start:7.1f} s  {s}", file=sys.stderr, flush=True)  # noqa: E731

    exe = None
    if not args.no_native:
        if shutil.which("gcc") is None:
            log("gcc not found: skipping the native C comparison")
        else:
            exe = build_native()

    results = {"command": "", "machine": machine_info(), "cases": [], "rows": [], "native": [],
               "callback_breakdown_N100": None, "dop853_steps_N100": {}, "cvode_max_order": []}
    results["command"] = " ".join([".venv/bin/python", "bench/bench.py"] + (argv if argv is not None else sys.argv[1:]))
    with tempfile.TemporaryDirectory(prefix="hmfbench-") as workdir, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # short sub-windows are deliberate (see FULL_PLAN)
        # Compile/load every kernel once before any timing.
        p = make_case("1b", 10)
        y = warm_state(p, periods=3)
        for unit in configs([1e-6], False):
            for name, rtol in unit:
                run_one(name, rtol, p, y, (TWO_PI, 2 * TWO_PI, 2), None, None)
        if 100 in Ns:
            results["callback_breakdown_N100"] = callback_breakdown(make_case("1b", 100))
            log("callback breakdown at N=100 done")
            for regime in args.regimes:
                p = make_case(regime, 100)
                results["dop853_steps_N100"][regime] = dop853_step_statistics(p, warm_state(p), 10 if args.quick else 30)
            log("DOP853 step statistics at N=100 done")
        for N in Ns:
            pl = dict(plan[min(plan, key=lambda n: abs(math.log(n / N)))])  # the nearest planned N
            if args.reps:
                pl["reps"] = args.reps
            for regime in args.regimes:
                case, rows, native, max_order = bench_case(regime, N, pl, args.tols, exe, workdir, log,
                                                ref_checks=not args.no_ref_checks and not args.quick)
                results["cases"].append(case)
                results["rows"].extend(rows)
                results["native"].extend(native)
                results["cvode_max_order"].extend(max_order)
                results["run_time_s"] = time.perf_counter() - t_start
                Path(args.out).write_text(json.dumps(results, indent=1))
    results["run_time_s"] = time.perf_counter() - t_start
    Path(args.out).write_text(json.dumps(results, indent=1))
    print(markdown(results))
    log(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
