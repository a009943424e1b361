"""Large N: threaded kernels against the serial ones, memory O(N) and its estimate, damping truncation."""

import math
import tracemalloc
import warnings

import numba
import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.model import full, parallel
from hmfreduced.model.contract import Phase
from hmfreduced.solve import methods as integrate

TWO_PI = 2 * math.pi


def _params(N, seed=1):
    return h.Params.from_Kbar(N, 0.8, 100.0, h.draw_gamma(N, 0.2, 0.05, seed=seed, gamma1=0.22))


def _state(N, seed=3):
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(-50, 50, N), rng.normal(1.0, 0.3, N), np.zeros(8 * N + 2)])


# N = 9001: three blocks of the mean-field sums and two of the element-wise loops; N = 50: one block.
@pytest.mark.parametrize("N", [50, 9001])
@pytest.mark.parametrize("acc", [False, True])
def test_threaded_kernel_is_bitwise_the_serial_kernel(N, acc):
    p = _params(N)
    y = _state(N)
    if not acc:
        y = y[:2 * N].copy()
    out = []
    for threaded in (False, True):
        m = full.model(p, threaded=threaded)
        assert m.threaded is threaded
        ydot = np.full(y.size, np.nan)
        m.kernel(3.7, y, ydot, m.make_args(Phase((1.0, 5.0, 2)) if acc else Phase()))
        out.append(ydot)
    assert np.all(np.isfinite(out[0]))
    assert np.array_equal(out[0], out[1])


@pytest.mark.parametrize("extra", ["integrands", "tapered"])
def test_threaded_window_outputs_are_bitwise_serial(extra):
    """The derivative, the window's outputs (the integrands Q, 4N + 1 values, or the tapered blocks, 8N + 2) and
    the sines and cosines the threaded right-hand side leaves in its work array are bitwise the serial ones."""
    N = 9001
    p = _params(N)
    y = _state(N)
    n = 2 * N + (4 * N + 1 if extra == "integrands" else 8 * N + 2)
    res = []
    for rhs in (full._rhs, full._rhs_threaded):
        w = np.full((2, N), np.nan)
        ydot = np.full(n, np.nan)
        rhs(2.5, y, ydot, p.gamma, p.Kbar, p.k, p.F, w, True, 1.0, 5.0, 2)
        res.append(np.concatenate([w.ravel(), ydot]))
    assert np.all(np.isfinite(res[0]))
    assert np.array_equal(res[0], res[1])


@pytest.mark.parametrize("N", [3, 4097, 20000])
def test_blocked_mean_field_against_exact_sums(N):
    """The blocked sums equal the correctly rounded sums (math.fsum) to within their rounding bound."""
    p = _params(N)
    y = _state(N)[:2 * N]
    theta = y[:N]
    C = math.fsum(np.cos(theta[1:])) / (N - 1)
    S = math.fsum(np.sin(theta[1:])) / (N - 1)
    f = full.forces(0.0, y, p)
    expect = p.Kbar * (S * np.cos(theta) - C * np.sin(theta))
    # summation of N - 1 terms of size <= 1 in any order errs by <= (N - 2) eps (N - 1) before the
    # division (Higham, Eq. 4.4); C and S both enter; allow as much again for sin/cos ulps
    bound = 4 * p.Kbar * N * np.finfo(float).eps
    assert np.max(np.abs(f.Omega - expect)) < bound


def test_threaded_run_is_bitwise_the_serial_run():
    """A whole run (transient, window with accumulators, dense-output samples) is bitwise equal."""
    N = 9001
    p = _params(N)
    t_eval = np.linspace(0.5, 14.0, 6)
    runs = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # sub-windows far shorter than 12 periods
        for threaded in (False, True):
            runs.append(h.simulate(p, transient=2.0, window=2 * TWO_PI, n_sub=2, threaded=threaded, t_eval=t_eval))
    a, b = runs
    assert a.stats["nfev"] == b.stats["nfev"] and a.stats["nsteps"] == b.stats["nsteps"]
    for name in ("w_Omega", "w_Gamma", "w_F", "frequency", "w_Omega_err", "state", "theta", "dtheta"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_default_choice_of_threads():
    assert full.model(_params(100)).threaded is False
    assert full.use_threads(10**6) == (numba.get_num_threads() > 1)
    assert full.use_threads(100, True) is True


@pytest.mark.parametrize("method, n_sub, n_t", [("dop853", 2, 0), ("dop853", 8, 0), ("dop853", 8, 10),
                                                 ("rk4", 8, 0)])
def test_peak_memory_is_O_N_and_within_the_estimate(method, n_sub, n_t):
    """Arrays traced at the peak of a run: below memory_estimate and not far below it (it is honest),
    far below a stored 16-stage copy of the window state (16 x (10N + 2) doubles = 1280 B/osc alone)."""
    N = 20000
    p = _params(N)
    t_eval = np.linspace(0.1, 0.2 + n_sub * TWO_PI, n_t) if n_t else None
    kw = {"transient": 0.2, "window": n_sub * TWO_PI, "n_sub": n_sub, "threaded": False, "method": method}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        h.simulate(_params(100), **kw)      # compile outside the trace
        tracemalloc.start()
        try:
            h.simulate(p, t_eval=t_eval, **kw)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    est = integrate.memory_estimate(N, method, n_sub=n_sub, n_t=n_t)
    assert 0.8 * est < peak <= est
    if method == "dop853" and n_sub == 2:
        assert peak / N < 1100


def test_a_run_that_does_not_fit_is_refused_before_allocating(monkeypatch):
    monkeypatch.setattr(h._io, "available_memory", lambda: 100 * 2**20)
    with pytest.raises(ValueError, match=r"N=1000000 does not fit in memory: a dop853 run needs about 1\.4\d GiB"):
        integrate.check_memory(10**6)
    p = _params(50000)
    with pytest.raises(ValueError, match="bytes per oscillator"):
        h.simulate(p, transient=1.0, window=8 * TWO_PI)
    assert integrate.check_memory(1000, available=10 * 2**30) == integrate.memory_estimate(1000)
    with pytest.raises(ValueError, match="method"):
        integrate.memory_estimate(100, "euler")


def test_draw_gamma_truncation():
    N = 10**6
    plain = h.draw_gamma(N, 0.2, 0.05, seed=1)
    assert np.array_equal(plain, h.draw_gamma(N, 0.2, 0.05, seed=1, truncate=None))
    g = h.draw_gamma(N, 0.2, 0.05, seed=1, truncate=3.0)
    assert g.min() >= 0.05 and g.max() <= 0.35
    assert plain.min() < 1e-3                       # why the truncation is needed at large N
    first = np.random.default_rng(1).normal(0.2, 0.05, N)     # the first draw of the same seed
    inside = (first >= 0.05) & (first <= 0.35)
    assert np.array_equal(g[inside], first[inside])  # draws inside the bounds are kept
    assert not np.any(np.isin(g[~inside], first[~inside]))
    # a normal truncated at +-3 std: std factor sqrt(1 - 2 a phi(a) / (2 Phi(a) - 1)), a = 3
    a = 3.0
    phi = math.exp(-a * a / 2) / math.sqrt(2 * math.pi)
    Phi2 = math.erf(a / math.sqrt(2))
    expect_std = 0.05 * math.sqrt(1 - 2 * a * phi / Phi2)
    assert g.std() == pytest.approx(expect_std, rel=3e-3)
    assert g.mean() == pytest.approx(0.2, abs=3 * 0.05 / math.sqrt(N))
    with pytest.raises(ValueError, match="truncate"):
        h.draw_gamma(10, 0.2, 0.05, truncate=0.0)


@numba.njit(parallel=True)
def _count_visits(nb, visits):
    ctr = np.zeros(1, np.int64)
    for _lane in numba.prange(parallel.lanes(nb)):
        while True:
            b = parallel.fetch_add(ctr, 0)
            if b >= nb:
                break
            visits[b] += 1
    return ctr          # the array: numba folds a read of ctr[0] here to the 0 it was created with


@pytest.mark.parametrize("nb", [1, 2, 3, 63, 64, 65, 1000])
def test_dynamic_schedule_visits_every_block_once(nb):
    """The threaded loops' scheduler (parallel.fetch_add over parallel.lanes lanes) hands out each block
    exactly once, whatever the thread timing (repeated to catch races)."""
    for _ in range(20):
        visits = np.zeros(nb, np.int64)
        final = _count_visits(nb, visits)[0]
        assert np.all(visits == 1)
        assert final == nb + parallel.lanes(nb)        # every lane's last fetch found the blocks used up


@pytest.mark.parametrize("n_dyn, n_q, m", [(1, 0, 0), (8192, 1, 1), (18002, 36005, 2), (3, 70000, 1),
                                            (20000, 0, 0), (8193, 8193, 2)])
def test_accepted_step_updates_every_component(n_dyn, n_q, m):
    """An accepted DOP853 step, serial and threaded: y[:n_dyn] <- ynew, each of the m extra blocks += the step's
    weighted sum hh sum_j b_j g_k(t_j) Q_j (in stage order), the FSAL row becomes row 0; over every block."""
    from hmfreduced.solve import _blocks, steppers

    rng = np.random.default_rng(5)
    out = []
    for threaded in (False, True):
        w = steppers.dop853_work(n_dyn, n_q, m, np.zeros(0), 0, rtol=1e-10, atol=1e-12, n_err=n_dyn, max_chunk=1,
                                 threaded=threaded)
        rng = np.random.default_rng(5)
        w.Kw[:] = rng.normal(size=w.Kw.shape)
        w.g[:] = rng.normal(size=w.g.shape)
        w.ynew[:] = rng.normal(size=n_dyn)
        y = rng.normal(size=n_dyn + m * n_q)
        expect = y.copy()
        expect[:n_dyn] = w.ynew
        for k in range(m):
            s = 0.0
            for jj, j in enumerate(_blocks.QUAD_STAGES):
                s = s + (0.3 * _blocks.B[j] * w.g[k, _blocks.WIDE[j]]) * w.Kw[_blocks.WIDE[j], n_dyn:]
            expect[n_dyn + k * n_q:n_dyn + (k + 1) * n_q] += s
        fsal = w.Kw[_blocks.FSAL_ROW].copy()
        steppers._accept(y, w, 0.3)
        assert np.array_equal(y, expect)
        assert np.array_equal(w.Kw[0], fsal) and np.array_equal(w.g[:, 0], w.g[:, _blocks.FSAL_ROW])
        out.append(y)
    assert np.array_equal(out[0], out[1])
