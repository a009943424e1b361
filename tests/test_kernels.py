"""The vectorised kernels and DOP853 loops: bitwise their scalar definitions at every length, rates as with libm, and
a clear failure where the sin/cos range ends.

* Vector tails. LLVM turns the kernels' element loops into SIMD code with a scalar remainder; every length 0..65
  (beyond the 8 lanes of AVX-512 and its remainders) is compared, bit for bit, with the scalar definition written
  here in plain Python on the scalar :func:`~hmfreduced.model.sincos.sincos` (the force terms of Eqs. (4)/(5)) or on
  scipy's DOP853 tables (the stage sums, as the loop over the tableau's row wrote them before).
* Rates. The default run's rates against an independent reference: scipy's DOP853 on a numpy right-hand side with
  libm's sin and cos (np.sin, np.cos; the coupling to oscillator 1 as k sin(theta_1 - theta_n), not expanded), the
  same whole-window taper, from the same start.
* The limit. The phases are unwrapped and the vectorised sin/cos is NaN beyond |x| = 1.3e7: a run that gets there
  fails with one line that says so, in the dynamics (full model) and in the window's integrands only (reduced
  model, whose dynamics take sines of phase differences): never NaN rates.
"""

import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import llvmlite.binding as llvm
import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.integrate._ivp import dop853_coefficients as dop

import hmfreduced as h
from hmfreduced.averaging import INTEGRATION_FLOOR, taper
from hmfreduced.model import full, kernels, reduced
from hmfreduced.model.kernels import accumulate_weights, full_rhs_block
from hmfreduced.model.sincos import LIMIT, sincos
from hmfreduced.solve import _tableau
from hmfreduced.solve.methods import SolverError

ROOT = Path(__file__).resolve().parent.parent
TWO_PI = 2 * math.pi
LENGTHS = range(66)
#: the issue's bound for rates against the libm build: 1e-12 relative, or the error bars if larger
RATE_RTOL = 1e-12


def _params(N, F=100.0):
    return h.Params.from_Kbar(N, 0.8, F, h.draw_gamma(N, 0.2, 0.05, seed=1, gamma1=0.22))


def _state(N, seed=2):
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(-30, 30, N), rng.normal(1.0, 0.3, N)])


def _scalar_terms(tau, theta, p, gamma, Kbar, k, F):
    """Eqs. (4)/(5)'s three terms per oscillator, one scalar sincos at a time, the sums in index order."""
    N = len(theta)
    sc = [sincos(float(x)) for x in theta]
    C = S = 0.0
    for n in range(1, N):
        C += sc[n][1]
        S += sc[n][0]
    C, S = C / (N - 1), S / (N - 1)
    s1, c1 = sc[0]
    f1 = F * sincos(float(tau - theta[0]))[0]
    terms = []
    for n in range(N):
        s, c = sc[n]
        fF = f1 if n == 0 else k * (s1 * c - c1 * s)
        terms.append((Kbar * (S * c - C * s), -gamma[n] * p[n], fF))
    return C, S, sc, terms


@pytest.mark.parametrize("N", [n + 1 for n in LENGTHS if n >= 1])
def test_kernel_is_its_scalar_definition_at_every_length(N):
    """The full model's right-hand side and window outputs (integrands Q; tapered blocks) for an Omega-set of every
    length 1..65: bitwise the scalar evaluation."""
    p = _params(N)
    y = _state(N)
    tau, tau0, sub_len, n_sub = 2.5, 1.0, 5.0, 2
    _, _, _, terms = _scalar_terms(tau, y[:N], y[N:], p.gamma, p.Kbar, p.k, p.F)
    pw = np.array([[fO * v, fG * v, fF * v] for (fO, fG, fF), v in zip(terms, y[N:], strict=True)])
    Q = np.concatenate([pw[:, 0], pw[:, 1], pw[:, 2], y[N:], [1.0]])
    gs, gw = accumulate_weights(tau, tau0, sub_len, n_sub)
    expect = {"none": np.empty(0), "integrands": Q, "tapered": np.concatenate([gs * Q[:-1], [gs], gw * Q[:-1], [gw]])}
    for mode, extra in expect.items():
        ydot = np.full(2 * N + extra.size, np.nan)
        full._rhs(tau, y, ydot, p.gamma, p.Kbar, p.k, p.F, np.empty((2, N)), True, tau0, sub_len, n_sub)
        assert np.array_equal(ydot[:N], y[N:]), mode
        assert np.array_equal(ydot[N:2 * N], [(fO + fG) + fF for fO, fG, fF in terms]), mode
        assert np.array_equal(ydot[2 * N:], extra), mode


@pytest.mark.parametrize("m", LENGTHS)
def test_kernel_block_of_every_length(m):
    """One block [lo, lo + m) of the element loop writes exactly its oscillators, bitwise the scalar values."""
    N, lo = 80, 7
    p = _params(N)
    y = _state(N)
    C, S, sc, terms = _scalar_terms(1.5, y[:N], y[N:], p.gamma, p.Kbar, p.k, p.F)
    sn = np.array([s for s, _ in sc])
    cn = np.array([c for _, c in sc])
    yd = np.full(2 * N, np.nan)
    qd = np.full(4 * N + 1, np.nan)
    full_rhs_block(1.5, y[:N], y[N:], p.gamma, p.Kbar, p.k, p.F, C, S, sn, cn, yd, qd, 0.0, 0.0, lo, lo + m)
    inside = np.zeros(N, bool)
    inside[lo:lo + m] = True
    f = np.array([(fO + fG) + fF for fO, fG, fF in terms])
    assert np.array_equal(yd[N:][inside], f[inside]) and np.all(np.isnan(yd[N:][~inside]))
    for j in range(3):
        pj = np.array([t[j] for t in terms]) * y[N:]
        assert np.array_equal(qd[j * N:(j + 1) * N][inside], pj[inside])
    assert np.array_equal(qd[3 * N:4 * N][inside], y[N:][inside]) and np.isnan(qd[-1])


def _stages(n, seed=4):
    rng = np.random.default_rng(seed)
    K = rng.normal(size=(dop.N_STAGES_EXTENDED, n))
    Kw = np.zeros((_tableau.N_WIDE, n))
    Kd = np.zeros((_tableau.N_NARROW, n))
    for j in range(dop.N_STAGES_EXTENDED):
        if _tableau.WIDE[j] >= 0:
            Kw[_tableau.WIDE[j]] = K[j]
        else:
            Kd[_tableau.NARROW[j]] = K[j]
    return K, Kw, Kd, rng.normal(size=n) * 10


def _tableau_sum(coef, K, js, i):
    """The loop over a tableau row, as the stepper summed it before: acc = 0; acc += c_j k_j for every j."""
    acc = 0.0
    for j in js:
        acc += coef[j] * K[j, i]
    return acc


@pytest.mark.parametrize("m", LENGTHS)
def test_unrolled_tableau_is_the_tableau_at_every_length(m):
    """The generated stage arguments, solution and error sums, dense-output coefficients over [lo, lo + m): bitwise
    the loops over scipy's DOP853 rows (zero coefficients included), for every stage."""
    lo, n, hh, rtol, atol = 3, 80, 0.17, 1e-10, 1e-12
    K, Kw, Kd, y = _stages(n)
    rows = range(lo, lo + m)
    for s in [*range(1, dop.N_STAGES), *range(dop.N_STAGES + 1, dop.N_STAGES_EXTENDED)]:
        ys = np.full(n, np.nan)
        _tableau.stage_argument(s, hh, y, Kw, Kd, ys, lo, lo + m)
        assert np.array_equal(ys[lo:lo + m], [y[i] + hh * _tableau_sum(dop.A[s], K, range(s), i) for i in rows]), s
        assert np.all(np.isnan(np.delete(ys, rows)))
    ynew = np.full(n, np.nan)
    e_hi = lo + m // 2
    err5, err3 = _tableau.solution_and_error(hh, y, Kw, Kd, ynew, rtol, atol, lo, lo + m, e_hi)
    new = [y[i] + hh * _tableau_sum(dop.B, K, range(dop.N_STAGES), i) for i in rows]
    assert np.array_equal(ynew[lo:lo + m], new)
    r5 = r3 = 0.0
    for i in range(lo, e_hi):
        sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
        r5 += (_tableau_sum(dop.E5, K, range(dop.N_STAGES + 1), i) / sc) ** 2
        r3 += (_tableau_sum(dop.E3, K, range(dop.N_STAGES + 1), i) / sc) ** 2
    assert (err5, err3) == (r5, r3)
    F = np.full((7, n), np.nan)
    _tableau.dense_coefficients(hh, y, ynew, Kw, Kd, F, lo, lo + m)
    for r in range(4):
        d = [hh * _tableau_sum(dop.D[r], K, range(dop.N_STAGES_EXTENDED), i) for i in rows]
        assert np.array_equal(F[3 + r, lo:lo + m], d)


# ------------------------------------------------------------------------------------------- rates
def _libm_window(p, t0, y0, W, rtol):
    """Whole-window tapered averages of P^Omega, P^Gamma, P^F, theta' with libm's sin/cos (scipy DOP853)."""
    N = p.N

    def f(t, y):
        th, v = y[:N], y[N:2 * N]
        C, S = np.cos(th[1:]).mean(), np.sin(th[1:]).mean()
        fO = p.Kbar * (S * np.cos(th) - C * np.sin(th))
        fG = -p.gamma * v
        fF = p.k * np.sin(th[0] - th)
        fF[0] = p.F * np.sin(t - th[0])
        g = taper(t, t0, W, 1)
        return np.concatenate([v, fO + fG + fF, g * fO * v, g * fG * v, g * fF * v, g * v, [g]])

    sol = solve_ivp(f, (t0, t0 + W), np.concatenate([y0, np.zeros(4 * N + 1)]), method="DOP853", rtol=rtol,
                    atol=rtol * 1e-2)
    acc = sol.y[2 * N:, -1]
    return {name: acc[j * N:(j + 1) * N] / acc[-1] for j, name in enumerate(("w_Omega", "w_Gamma", "w_F",
                                                                              "frequency"))}


def test_rates_agree_with_a_libm_reference():
    """Regime 1b (Fig. 3A's law, N = 20), a window of 2 x 12 periods from a warm state: every rate and frequency of
    the default method (at rtol 1e-12) within max(1e-12 relative, the integration floor of its error bars, 4 rtol
    |w^Omega| + |w^Gamma| + |w^F|) of the libm reference at rtol 1e-13. The rest of the error bars (sub-window
    leakage, scatter) is left out: both compute the same whole-window tapered average, so it is common to both."""
    p = _params(20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warm = h.simulate(p, transient=200.0, window=2 * 12 * TWO_PI, n_sub=2)
        W, rtol = 2 * 12 * TWO_PI, 1e-12
        run = h.simulate(p, initial=warm.state, t0=warm.t_end, transient=0.0, window=W, n_sub=2, rtol=rtol,
                         atol=rtol * 1e-2)
    ref = _libm_window(p, warm.t_end, warm.state, W, 1e-13)
    scale = np.abs(ref["w_Omega"]) + np.abs(ref["w_Gamma"]) + np.abs(ref["w_F"])
    for name, r in ref.items():
        bound = np.maximum(RATE_RTOL * np.abs(r), INTEGRATION_FLOOR * rtol * (scale if name != "frequency" else 1.0))
        err = np.abs(getattr(run, name) - r)
        assert np.all(err <= bound), (name, np.max(err / bound))


# ------------------------------------------------------------------------------------------- the limit
def test_full_model_past_the_sincos_limit_fails_with_advice():
    N = 4
    x0 = LIMIT - 3.0
    y0 = np.concatenate([np.full(N, x0), np.ones(N)])
    for method in ("dop853", "rk4", "cvode"):
        with pytest.raises(SolverError, match=r"sin/cos range \(\|x\| <= 1\.3e\+07\).*mod 2 pi") as exc:
            h.simulate(_params(N, F=2.0), initial=y0, t0=x0, transient=10.0, window=2 * 12 * TWO_PI, n_sub=2,
                       method=method)
        assert "\n" not in str(exc.value)


def test_reduced_window_past_the_sincos_limit_fails_not_nan():
    """Theta_1 and Theta near the limit with tau: the reduced dynamics (sines of differences) stay finite, the
    window's integrands on the reconstructed phases do not, and the run stops instead of returning NaN rates."""
    N = 4
    x0 = LIMIT - 3.0
    y0 = np.concatenate([np.full(N, x0), np.ones(N)])
    with pytest.raises(SolverError, match=r"non-finite extra states.*sin/cos range"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            h.simulate_reduced(_params(N, F=2.0), initial=y0, t0=x0, transient=0.0, window=2 * 12 * TWO_PI, n_sub=2)


def test_below_the_limit_runs_as_near_zero():
    """Phases and tau shifted by a multiple of 2 pi to near the limit (1.2e7) give the rates of the unshifted run,
    to the accuracy of doubles there (ulp(1.2e7) = 1.9e-9 rad per step of the phases, ~3000 steps: ~1e-7). RK4 at
    its fixed step, so that both runs take the same steps (an adaptive method's relative tolerance on |theta| ~ 1e7
    would not)."""
    N = 4
    p = _params(N, F=2.0)
    y0 = np.concatenate([np.zeros(N), np.ones(N)])
    shift = TWO_PI * round(1.2e7 / TWO_PI)
    kw = {"transient": 50.0, "window": 2 * 12 * TWO_PI, "n_sub": 2, "method": "rk4"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        a = h.simulate(p, initial=y0, t0=0.0, **kw)
        b = h.simulate(p, initial=y0 + np.r_[np.full(N, shift), np.zeros(N)], t0=shift, **kw)
    assert np.allclose(b.w_F, a.w_F, rtol=1e-5, atol=1e-9)
    assert np.allclose(b.frequency, a.frequency, rtol=1e-6)


# ------------------------------------------------------------------------------------------- the code
def _asm(pyfunc, *args, **options):
    """Assembly of a fresh, uncached compilation of ``pyfunc`` for ``args`` (numba inspects no cached code), with
    the function's own njit options."""
    f = numba.njit(**options)(pyfunc)
    f(*args)
    return f.inspect_asm(f.signatures[0])


PACKED = re.compile(r"\bv(?:add|sub|mul|div)pd\s+[^\n]*%[yz]mm")
FMA = re.compile(r"\bvf(?:n)?m(?:add|sub)")
LIBM = re.compile(r"\$(?:sin|cos|sincos)\b")


@pytest.mark.skipif("avx2" not in llvm.get_host_cpu_features().flatten(), reason="no AVX2: no packed ymm code")
def test_element_loops_are_vectorised_without_fma_or_libm():
    """The kernels' element loops and the generated stage sums compile to packed double arithmetic in ymm/zmm
    registers, with no fused multiply-add and no libm call (the checks fail on a loop that calls np.sin)."""
    N = 64
    p = _params(N)
    y = _state(N)
    sn, cn = np.empty(N), np.empty(N)
    yd, qd = np.empty(2 * N), np.empty(4 * N + 1)
    K, Kw, Kd, yy = _stages(40)
    codes = {
        "mean-field block": _asm(kernels._sincos_block.py_func, y[:N], sn, cn, 1, N),
        "forces block": _asm(full_rhs_block.py_func, 1.0, y[:N], y[N:], p.gamma, p.Kbar, p.k, p.F, 0.1, 0.2, sn, cn,
                             yd, qd, 0.0, 0.0, 0, N),
        "stage 11": _asm(_tableau._stage_11.py_func, 0.1, yy, Kw, Kd, np.empty(40), 0, 40),
        "solution and error": _asm(_tableau.solution_and_error.py_func, 0.1, yy, Kw, Kd, np.empty(40), 1e-10, 1e-12,
                                   0, 40, 40, error_model="numpy"),
        "dense output": _asm(_tableau.dense_coefficients.py_func, 0.1, yy, yy, Kw, Kd, np.empty((7, 40)), 0, 40),
        "quadrature": _asm(_tableau._quadrature_2.py_func, np.ones((2, 8)), Kw, 8, np.zeros(64), 0, 32),
        "reduced deviations": _asm(reduced._deviations.py_func, _state(N + 1), np.empty(2 * N + 2), p.gamma, p.Kbar,
                                   0.2, 0.1, N + 1),
    }
    for name, asm in codes.items():
        assert len(PACKED.findall(asm)) >= 8, name
        assert not FMA.search(asm) and not LIBM.search(asm), name
    control = _asm(_libm_block, y[:N], sn, cn)
    assert LIBM.search(control) and not PACKED.findall(control)


def _libm_block(theta, sn, cn):
    for n in range(theta.shape[0]):
        sn[n] = np.sin(theta[n])
        cn[n] = np.cos(theta[n])


_WIDTH_PROBE = """
import sys
import numpy as np
sys.path.insert(0, "tests")
import test_kernels as t
np.save(sys.argv[1], t._probe())
"""


def _probe():
    """The kernel's three window outputs and every generated stage sum on fixed arrays, concatenated."""
    N = 37
    p = _params(N)
    y = _state(N)
    out = []
    for n in (2 * N, 6 * N + 1, 10 * N + 2):
        ydot = np.empty(n)
        full._rhs(2.5, y, ydot, p.gamma, p.Kbar, p.k, p.F, np.empty((2, N)), True, 1.0, 5.0, 2)
        out.append(ydot)
    _, Kw, Kd, yy = _stages(45)
    for s in [*range(1, dop.N_STAGES), *range(dop.N_STAGES + 1, dop.N_STAGES_EXTENDED)]:
        ys = np.empty(45)
        _tableau.stage_argument(s, 0.17, yy, Kw, Kd, ys, 0, 45)
        out.append(ys)
    ynew = np.empty(45)
    out.append(np.array(_tableau.solution_and_error(0.17, yy, Kw, Kd, ynew, 1e-10, 1e-12, 0, 45, 45)))
    return np.concatenate(out + [ynew])


@pytest.mark.parametrize("target", ["avx512-512bit", "x86-64-baseline"])
def test_same_bits_for_every_vector_width(tmp_path, target):
    """The kernel and the stage sums compiled for 512-bit vectors (LLVM keeps 256 here by default) and for the
    x86-64 baseline (SSE2, no FMA), in a fresh process with its own numba cache: bitwise this build's numbers."""
    features = llvm.get_host_cpu_features().flatten()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))
    if target == "avx512-512bit":
        if "avx512f" not in features:
            pytest.skip("no AVX-512 on this CPU")
        env["NUMBA_CPU_FEATURES"] = features + ",-prefer-256-bit"
    else:
        env["NUMBA_CPU_NAME"] = "x86-64"
        env["NUMBA_CPU_FEATURES"] = ""
    subprocess.run([sys.executable, "-c", _WIDTH_PROBE, str(tmp_path / "y.npy")], env=env, check=True, timeout=600,
                   cwd=ROOT)
    assert np.array_equal(np.load(tmp_path / "y.npy").view(np.int64), _probe().view(np.int64))
