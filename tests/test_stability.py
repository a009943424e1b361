"""Tangent equations, Lyapunov exponents beside a run, the exact exponents of regime 1a (hmfreduced.studies.stability).

References are independent of the code under test: finite differences of the full model's right-hand side,
closed-form spectra of linear and symmetric cases, Liouville's sum rule, and the eigenvalues of the co-rotating
frame's Jacobian at the Newton-converged locked state (not the Lyapunov code).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import hmfreduced as h
from hmfreduced.averaging import accumulator_size
from hmfreduced.cases import case_params
from hmfreduced.model import full, variational
from hmfreduced.model.contract import WINDOW_OFF, Phase, Schedule
from hmfreduced.solve.integrate import Segment, StopSegments, run_segments
from hmfreduced.solve.options import RunOptions
from hmfreduced.solve.simulate import simulate as plain_simulate
from hmfreduced.studies import record, stability
from hmfreduced.studies.stability import floquet_1a, jacobian, lyapunov, verdict

TWO_PI = 2 * math.pi
# Central differences with step EPS are accurate to ~EPS^2 |f'''| + ulp |f| / EPS ~ 1e-10 relative here.
FD_EPS = 1e-5
FD_RTOL = 1e-7


def _fd_jvp(tau, y, v, model, phase=WINDOW_OFF):
    """(f(y + eps v) - f(y - eps v)) / (2 eps) with the full model's own kernel."""
    args = model.make_args(phase)
    out = []
    for s in (1.0, -1.0):
        ydot = np.empty(2 * model.params.N)
        full.kernel(tau, y + s * FD_EPS * v, ydot, args)
        out.append(ydot)
    return (out[0] - out[1]) / (2 * FD_EPS)


def _random_params(N, seed, F=3.1, K=2.7):
    return h.Params(N=N, K=K, F=F, gamma=h.draw_gamma(N, 0.5, 0.1, seed=seed))


def _locked_case():
    """Regime 1a at N = 8: <gamma>/k = 0.1, Gamma/F = 0.04, damping dispersion 20 %."""
    return h.Params(N=8, K=8.0, F=20.0, gamma=h.draw_gamma(8, 0.1, 0.02, seed=4))


def _covered(est, err, exact):
    return np.abs(np.asarray(est) - np.asarray(exact)) <= np.asarray(err)


# ----------------------------------------------------------------------------- the tangent kernel
@pytest.mark.parametrize("N", [2, 3, 17])
def test_jvp_matches_finite_differences(N, rng):
    p = _random_params(N, N)
    m = full.model(p, False)
    for _ in range(4):
        y = rng.uniform(-20, 20, 2 * N)
        tau = rng.uniform(0, 1000)
        V = rng.standard_normal((2 * N, 3))
        ydot, JV = variational.jvp(tau, y, V, p)
        assert np.array_equal(ydot, full.rhs(tau, y, p))          # the state's part is the full model's
        for j in range(3):
            fd = _fd_jvp(tau, y, V[:, j], m)
            assert np.max(np.abs(JV[:, j] - fd)) <= FD_RTOL * np.max(np.abs(fd))


def test_jvp_follows_a_parameter_ramp(rng):
    """During a ramp of F, K and the damping the Jacobian is that of the parameters at tau."""
    N = 5
    p = _random_params(N, 1)
    start = _random_params(N, 2, F=0.4, K=1.1)
    sched = Schedule(start=start, t_a=10.0, T=4.0)
    tan, plain = variational.model(p, 2, schedule=sched), full.model(p, False, schedule=sched)
    args = tan.make_args(WINDOW_OFF)
    for tau in (5.0, 11.3, 13.9, 20.0):
        y = rng.uniform(-3, 3, 2 * N)
        V = rng.standard_normal((2 * N, 2))
        ext = np.concatenate([y, V.T.ravel()])
        out = np.empty_like(ext)
        variational.kernel(tau, ext, out, args)
        for j in range(2):
            fd = _fd_jvp(tau, y, V[:, j], plain)
            assert np.max(np.abs(out[2 * N * (j + 1):2 * N * (j + 2)] - fd)) <= FD_RTOL * np.max(np.abs(fd))


def test_jvp_is_linear_and_the_dense_jacobian_matches_finite_differences(rng):
    N = 6
    p = _random_params(N, 7)
    y = rng.uniform(-5, 5, 2 * N)
    v, w = rng.standard_normal((2, 2 * N))
    _, Jv = variational.jvp(0.4, y, v, p)
    _, Jw = variational.jvp(0.4, y, w, p)
    _, Jvw = variational.jvp(0.4, y, 1.7 * v - 0.3 * w, p)
    assert np.max(np.abs(Jvw - (1.7 * Jv - 0.3 * Jw))) <= 1e-13 * np.max(np.abs(Jvw))
    J = jacobian(0.4, y, p)
    fd = np.column_stack([_fd_jvp(0.4, y, e, full.model(p, False)) for e in np.eye(2 * N)])
    assert np.max(np.abs(J - fd)) <= FD_RTOL * np.max(np.abs(fd))
    assert np.array_equal(J[:N, :N], np.zeros((N, N))) and np.array_equal(J[:N, N:], np.eye(N))
    assert np.array_equal(np.diag(J[N:, N:]), -p.gamma)


def test_accumulators_beside_the_tangents_are_the_full_models(rng):
    """With the window's accumulators on, the extended kernel's state and accumulators are bitwise the full model's."""
    N, k = 4, 2
    p = _random_params(N, 5)
    y = rng.uniform(-3, 3, 2 * N)
    phase = Phase((10.0, 6.0, 3))
    n_acc = accumulator_size(N)
    plain = np.empty(2 * N + n_acc)
    m = full.model(p, False)
    full.kernel(12.5, np.concatenate([y, np.zeros(n_acc)]), plain, m.make_args(phase))
    ext = np.concatenate([y, rng.standard_normal(2 * N * k), np.zeros(n_acc)])
    out = np.empty_like(ext)
    variational.kernel(12.5, ext, out, variational.model(p, k).make_args(phase))
    assert np.array_equal(out[:2 * N], plain[:2 * N])
    assert np.array_equal(out[2 * N * (k + 1):], plain[2 * N:])


def test_threaded_kernel_is_bitwise_the_serial_one(rng):
    """Several mean-field blocks and element-wise blocks, accumulators on."""
    N, k = 2 * 4096 + 5, 3
    p = h.Params(N=N, K=1.3, F=2.0, gamma=h.draw_gamma(N, 0.3, 0.05, seed=9))
    ext = np.concatenate([rng.uniform(-9, 9, 2 * N), rng.standard_normal(2 * N * k), np.zeros(accumulator_size(N))])
    outs = []
    for threaded in (False, True):
        m = variational.model(p, k, threaded=threaded)
        assert m.threaded == threaded
        out = np.empty_like(ext)
        m.kernel(431.7, ext, out, m.make_args(Phase((400.0, 20.0, 3))))
        outs.append(out)
    assert np.array_equal(outs[0], outs[1])


def test_threaded_stability_run_is_bitwise_the_serial_one():
    p = _random_params(5, 2)
    st = stability.StabilityOptions(k=3, align=20.0)
    a, b = (stability.simulate(p, stability=st, transient=20.0, window=2 * 12 * TWO_PI, n_sub=2, threaded=t)
            for t in (False, True))
    assert np.array_equal(a.stability.exponents, b.stability.exponents) and np.array_equal(a.state, b.state)
    assert np.array_equal(a.w_Omega, b.w_Omega)


# ----------------------------------------------------------------------------- the runner's hook
def _hook_plan(p):
    return [Segment(t, WINDOW_OFF, label="run") for t in (1.0, 2.5, 4.0, 6.0)]


def _hook_case():
    """(model, start state, plan) of the between-hook tests: 3 oscillators, four segments."""
    p = _random_params(3, 4)
    return full.model(p, False), np.linspace(-1, 1, 6), _hook_plan(p)


def test_between_may_stop_the_run_after_a_segment():
    """StopSegments from ``between`` ends the run at that segment's end, its state unchanged by the hook (the state
    of a run of the segments up to there), with ``stopped`` set; nothing after it is integrated."""
    m, y0, plan = _hook_case()
    calls = []

    def stop_at_2(i, t, y):
        calls.append(i)
        if i == 1:
            raise StopSegments
        return None, None

    pr = run_segments(m, plan, 0.0, y0, RunOptions(), between=stop_at_2)
    assert pr.stopped and pr.seg_done == 2 and pr.t == 2.5 and calls == [0, 1]
    assert np.array_equal(pr.y, run_segments(m, plan[:2], 0.0, y0, RunOptions()).y)
    assert not run_segments(m, plan, 0.0, y0, RunOptions()).stopped


def test_between_replaces_the_state_and_its_records_are_checkpointed(tmp_path):
    """``between`` acts on the state between segments (the method restarts there with its last step: bitwise a run
    restarted by hand) and its records survive an interruption."""
    m, y0, plan = _hook_case()
    seen = []

    def halve(i, t, y):
        seen.append(t)
        return y * 0.5, np.array([i, t])

    opts = RunOptions()
    ref = run_segments(m, plan, 0.0, y0, opts, between=halve)
    assert seen == [1.0, 2.5, 4.0, 6.0]
    assert np.array_equal(np.array(ref.records), [[0, 1.0], [1, 2.5], [2, 4.0], [3, 6.0]])
    step = run_segments(m, plan[:1], 0.0, y0, opts)         # the first segment, then the halving by hand
    assert np.array_equal(run_segments(m, [Segment(2.5)], 1.0, step.y * 0.5, opts, h0=step.stats["h_last"]).y * 0.5,
                          run_segments(m, plan[:2], 0.0, y0, opts, between=halve).y)

    def broken(i, t, y):
        if i == 2:
            raise KeyboardInterrupt
        return halve(i, t, y)

    ck = opts.replace(checkpoint=tmp_path / "ck.npz")
    with pytest.raises(KeyboardInterrupt):
        run_segments(m, plan, 0.0, y0, ck, between=broken)
    calls = []
    again = run_segments(m, plan, 0.0, y0, ck, between=lambda i, t, y: (calls.append(i), halve(i, t, y))[1])
    assert calls == [2, 3]                                     # resumed after the two segments checkpointed
    assert np.array_equal(np.array(again.records), np.array(ref.records))
    # a resumed run restarts the method (its first step chosen anew): equal to the tolerance, not bitwise
    assert np.allclose(again.y, ref.y, rtol=1e-8, atol=0)


def test_a_plain_run_is_unchanged_by_the_stability_api():
    """stability=None is the plain run, bitwise, and its record has no stability fields."""
    p = _random_params(4, 3)
    kw = dict(transient=30.0, window=2 * 12 * TWO_PI, n_sub=2)
    a, b = plain_simulate(p, **kw), h.simulate(p, **kw)
    assert b.stability is None and "stability" not in b.to_dict()
    assert np.array_equal(a.state, b.state) and np.array_equal(a.w_F, b.w_F)
    assert a.summary().splitlines()[:-1] == b.summary().splitlines()[:-1]        # all but the wall time
    assert "lambda_max" not in record.point_record(b)


# ----------------------------------------------------------------------------- linear cases
@pytest.mark.parametrize("method", ["dop853", "cvode", "rk4"])
def test_uncoupled_unforced_exponents(method):
    """K = 0, F = 0: theta_n'' = -gamma_n theta_n', exponents 0 (N times) and -gamma_n; all 2N asked."""
    gamma = np.array([0.15, 0.4, 0.9])
    p = h.Params(N=3, K=0.0, F=0.0, gamma=gamma)
    r = lyapunov(p, k=6, initial=np.array([0.1, -0.2, 0.3, 0.5, -1.0, 2.0]), transient=0, align=0,
                 window=8 * 16 * TWO_PI, method=method, interval=1.0)
    exact = np.concatenate([np.zeros(3), -np.sort(gamma)])
    err = r.exponents_err
    if method == "rk4":
        # the error bars exclude rk4's truncation (it has no tolerance): on this linear system its exponents are
        # log|R(mu dt)|/dt with R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 (steps shortened onto the
        # re-orthonormalisation times err less)
        dt = RunOptions(method="rk4").dt
        z = exact * dt
        err = err + np.abs(np.log(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)) / dt - exact)
    assert np.all(_covered(r.exponents, err, exact)), (r.exponents, err)
    assert np.all(r.exponents_err < 0.02)                        # resolves 0 from -0.15
    assert r.verdict == "torus" and r.n_zero == 3


def test_synchronous_rest_state_exponents():
    """F = 0, identical damping, all phases equal at rest: the force block is (K/N) 1 1^T - K I, so the exponents
    are 0 and -gamma (the uniform mode) and Re (-gamma +- sqrt(gamma^2 - 4K))/2, 2(N - 1) times."""
    N, K, g = 4, 2.0, 0.3
    p = h.Params(N=N, K=K, F=0.0, gamma=np.full(N, g))
    r = lyapunov(p, k=2 * N, initial="rest", transient=0, align=0, window=8 * 16 * TWO_PI, interval=TWO_PI)
    pair = ((-g + np.sqrt(complex(g * g - 4 * K))) / 2).real
    exact = np.array([0.0] + [pair] * (2 * (N - 1)) + [-g])
    assert np.all(_covered(r.exponents, r.exponents_err, exact)), (r.exponents, r.exponents_err)
    assert r.verdict == "torus" and r.n_zero == 1                 # the rotation symmetry's neutral direction


def _regime2_all_exponents():
    g = h.draw_gamma(6, 0.2, 0.05, seed=1, gamma1=10.0)
    return h.Params.from_Kbar(6, 0.8, 0.5, g)


@pytest.fixture(scope="module")
def all_exponents_reorthonormalised_often():
    """All 12 exponents of :func:`_regime2_all_exponents`, re-orthonormalised every 0.5 (shared by two tests)."""
    return lyapunov(_regime2_all_exponents(), k=12, interval=0.5)


def test_all_exponents_sum_to_minus_Gamma(all_exponents_reorthonormalised_often):
    """Liouville: the 2N exponents sum to the mean of tr J = -sum_n gamma_n, in any state. Regime 2 with gamma_1 = 10
    spreads them over [-10, 0]; re-orthonormalised every 0.5 the vectors keep their precision."""
    p = _regime2_all_exponents()
    r = all_exponents_reorthonormalised_often
    assert r.max_cancellation <= stability.MAX_CANCELLATION
    assert abs(r.exponents.sum() + p.Gamma) <= r.exponents_err.sum()
    assert r.exponents.min() < -9                               # oscillator 1's overdamped mode, ~ -gamma_1


def test_too_long_an_interval_is_warned(all_exponents_reorthonormalised_often):
    """The same spectrum re-orthonormalised at the default interval (four forcing periods) loses the trailing
    exponents' precision: the run says so (and the trailing exponent is indeed off)."""
    p = _regime2_all_exponents()
    good = all_exponents_reorthonormalised_often
    with pytest.warns(RuntimeWarning, match="shorten the re-orthonormalisation interval"):
        bad = lyapunov(p, k=12)
    assert bad.max_cancellation > stability.MAX_CANCELLATION
    assert abs(bad.exponents[-1] - good.exponents[-1]) > 10 * good.exponents_err[-1]


# ----------------------------------------------------------------------------- regime 1a: exact exponents
def test_floquet_closed_form_with_identical_damping():
    """All gamma_n equal: the Omega-set locks as one (theta_n = Theta), sin(theta_1 - Theta) = gamma/k, and N - 2
    deviation modes obey mu^2 + gamma mu + Kbar + k cos(theta_1 - Theta) = 0; the other four are those of the
    two-body linearisation of (theta_1, Theta)."""
    N, g = 7, 0.1
    p = h.Params(N=N, K=7.0, F=20.0, gamma=np.full(N, g))
    fl = floquet_1a(p)
    c = math.sqrt(1 - (g / p.k) ** 2)
    dev = np.roots([1.0, g, p.Kbar + p.k * c])
    c1 = math.sqrt(1 - (p.Gamma / p.F) ** 2)          # cos(tau - theta_1) of the locked oscillator 1
    two_body = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                         [-p.Kbar * c - p.F * c1, p.Kbar * c, -g, 0],
                         [p.k * c, -p.k * c, 0, -g]])
    expect = np.concatenate([np.repeat(dev, N - 2), np.linalg.eigvals(two_body)])
    got = fl.eigenvalues
    for mu in expect:                                 # every expected eigenvalue, with multiplicity
        i = int(np.argmin(np.abs(got - mu)))
        assert abs(got[i] - mu) <= 1e-9 * abs(mu)
        got = np.delete(got, i)
    assert got.size == 0
    assert fl.stable and fl.residual < 1e-11


def test_floquet_locked_state_from_a_run():
    """Newton from a run's end state finds the state the run converged to, and the closed-form start the same."""
    p = _locked_case()
    run = h.simulate(p, initial="corotating", window=2 * 16 * TWO_PI, n_sub=2)
    assert h.classify(run).regime == "1a"
    a, b = floquet_1a(p), floquet_1a(p, start=run)
    assert np.max(np.abs(np.angle(np.exp(1j * (a.phi - b.phi))))) < 1e-12
    assert np.max(np.abs(a.eigenvalues - b.eigenvalues)) < 1e-10
    lag = np.angle(np.exp(1j * (run.theta_final - run.t_end - a.phi)))
    assert np.max(np.abs(lag)) < 1e-8 and np.max(np.abs(run.dtheta_final - 1)) < 1e-8
    assert np.max(np.abs(full.rhs(3.7, a.state(3.7), p)[p.N:])) < 1e-11      # a fixed point of the co-rotating frame


def test_lyapunov_reproduces_the_exact_1a_exponents():
    p = _locked_case()
    fl = floquet_1a(p)
    r = lyapunov(p, initial="corotating", exact="never")
    assert r.method == "lyapunov"
    assert np.all(_covered(r.exponents, r.exponents_err, fl.exponents[:4])), (r.exponents, r.exponents_err,
                                                                               fl.exponents[:4])
    assert r.verdict == "stable point" and r.n_zero == 0
    # the error bars are useful, not just large: below a tenth of the exponents' distance from zero
    assert np.all(r.exponents_err < 0.1 * np.abs(fl.exponents[:4]))


def test_refining_interval_and_tolerances_changes_less_than_the_error_bars():
    p = _locked_case()
    base = lyapunov(p, initial="corotating", exact="never")
    finer = lyapunov(p, initial="corotating", interval=TWO_PI, exact="never")
    tighter = lyapunov(p, initial="corotating", rtol=1e-12, atol=1e-14, tangent_rtol=1e-9, exact="never")
    assert tighter.stats["window"]["nsteps"] > 1.5 * base.stats["window"]["nsteps"]
    assert finer.t_qr.size > 3.5 * base.t_qr.size
    for other in (finer, tighter):
        assert np.all(np.abs(other.exponents - base.exponents) <= base.exponents_err)


def test_the_tangent_vectors_must_be_in_the_error_norm():
    """On the locked state the state alone lets the steps grow until the tangent vectors are integrated badly. The
    sum of a complex pair's two exponents is free of the pair's oscillation (the QR method only shares it out between
    them), so it shows the integration error: 2 Re mu_1 exactly."""
    p = _locked_case()
    fl = floquet_1a(p)
    pair = 2 * fl.exponents[0]
    assert fl.exponents[0] == fl.exponents[1]
    good = lyapunov(p, initial="corotating", exact="never")
    bad = lyapunov(p, initial="corotating", error_norm="state")
    assert bad.stats["window"]["nsteps"] < good.stats["window"]["nsteps"] / 2
    err_good = abs(good.exponents[:2].sum() - pair)
    err_bad = abs(bad.exponents[:2].sum() - pair)
    assert err_good < 1e-5 * abs(pair)
    assert err_bad > 100 * err_good


@pytest.mark.slow
def test_lyapunov_reproduces_the_exact_1a_exponents_N100():
    """Fig. 2's damping at Kbar = 50 (k = 0.505 > <gamma>: the panel's regime 1a), N = 100."""
    p = h.Params.from_Kbar(100, 50.0, 100.0, h.draw_gamma(100, 0.2, 0.05, seed=1, gamma1=0.22))
    fl = floquet_1a(p)
    assert fl.stable
    r = lyapunov(p, initial="corotating", exact="never")
    assert np.all(_covered(r.exponents, r.exponents_err, fl.exponents[:4])), (r.exponents, r.exponents_err,
                                                                               fl.exponents[:4])
    assert r.verdict == "stable point"


# ----------------------------------------------------------------------------- exact='auto': a locked state's exact exponents
def test_a_locked_state_gets_its_exact_exponents_beside_the_plain_runs_rates():
    """From the co-rotating start the state locks during the alignment; the run then goes on without tangent vectors,
    over the plain run's own window, and reports the exact exponents (which the tangent vectors reproduce within their
    error bars, above)."""
    p = _locked_case()
    kw = dict(initial="corotating", window=4 * 16 * TWO_PI, n_sub=4)
    plain, run = h.simulate(p, **kw), h.simulate(p, stability=4, **kw)
    st = run.stability
    assert st.method == "exact" and st.verdict == "stable point" and st.n_zero == 0
    exact = floquet_1a(p).exponents[:4]                   # numpy's eigvals on the Newton state of the closed form
    assert np.all(np.abs(st.exponents - exact) <= st.exponents_err), (st.exponents, st.exponents_err, exact)
    assert np.all(st.exponents_err < 1e-9)
    assert run.t_start == plain.t_start and run.t_end == plain.t_end          # the plain run's window
    assert np.array_equal(run.boundary_t, plain.boundary_t)
    for name in ("w_Omega", "w_Gamma", "w_F", "frequency"):
        a, b, e = getattr(plain, name), getattr(run, name), getattr(plain, name + "_err") + getattr(run, name + "_err")
        assert np.all(np.abs(a - b) <= e), name
    assert t0_lock(st) > run.t_start and t0_lock(st) < st.tau0
    assert st.stats["window"]["nsteps"] == run.stats["window"]["nsteps"] <= 1.05 * plain.stats["window"]["nsteps"]
    tangents = h.simulate(p, stability=stability.StabilityOptions(k=4, exact="never"), **kw)
    assert tangents.stability.method == "lyapunov"
    assert tangents.stats["nsteps"] > 1.5 * run.stats["nsteps"]               # what the exact exponents save
    d = json.loads(json.dumps(run.to_dict()))
    assert d["stability"]["method"] == "exact" and len(d["stability"]["exponents"]) == 4
    assert "exact" in st.summary() and record.stability_record(st)["stability"] == "stable point"


def t0_lock(st):
    return st.settings["locked_at"]


def test_the_exact_error_bars_cover_a_high_precision_spectrum():
    """The error bars of the exact exponents (LAPACK's backward error over the eigenvalues' condition numbers, and
    Newton's last correction) cover the eigenvalues of the same Jacobian computed in 40 digits (mpmath)."""
    mpmath = pytest.importorskip("mpmath")
    p = _locked_case()
    fl = floquet_1a(p)
    mu, err = stability._exact_spectrum(p, fl.phi, fl.residual)
    J = jacobian(0.0, fl.state(0.0), p)
    with mpmath.workdps(40):
        ref = np.array([complex(z) for z in mpmath.eig(mpmath.matrix(J.tolist()))[0]])
    for m, e in zip(mu, err):
        assert np.min(np.abs(ref - m)) <= e, (m, e)
    assert np.max(err) < 1e-10            # and they are useful: far below the gaps between the exponents


def test_a_state_not_locked_gets_tangent_vectors_under_auto():
    g = h.draw_gamma(10, 0.2, 0.05, seed=1, gamma1=0.22)
    run = stability.simulate(h.Params.from_Kbar(10, 0.8, 100.0, g), stability=2, window=4 * 16 * TWO_PI, n_sub=4)
    assert h.classify(run).regime == "1b" and run.stability.method == "lyapunov"


def test_a_locked_state_that_is_left_is_repeated_with_tangent_vectors():
    """An unstable locked state (oscillator 1 at the other root of sin eta = Gamma/F): the run starts on it within
    rounding, counts as locked, leaves it in the window; the run is then repeated with tangent vectors, which see the
    state it goes to."""
    p = _locked_case()
    fl = floquet_1a(p)
    phi = fl.phi.copy()
    phi[0] = math.pi - phi[0] + 2 * (fl.phi[1:].mean())     # eta -> pi - eta about the Omega-set
    saddle = floquet_1a(p, start=phi)
    assert not saddle.stable and saddle.exponents[0] > 0.05
    kw = dict(initial=saddle.state(0.0), transient=0.0, window=4 * 16 * TWO_PI, n_sub=4)
    with pytest.warns(RuntimeWarning, match="repeated with tangent vectors"):
        run = h.simulate(p, stability=stability.StabilityOptions(k=1, align=0), **kw)
    assert run.stability.method == "lyapunov"
    assert abs(run.t_end - run.t_start - 4 * 16 * TWO_PI) < 1e-9


# ----------------------------------------------------------------------------- the verdict
def test_verdict_rules():
    assert verdict([-0.1, -0.2], [0.01, 0.01])[:2] == ("stable point", 0)
    assert verdict([0.001, -0.2], [0.01, 0.01])[:2] == ("torus", 1)
    assert verdict([0.001, -0.002, -0.2], [0.01, 0.01, 0.01])[:2] == ("torus", 2)
    assert verdict([0.05, 0.0, -0.2], [0.01, 0.01, 0.01])[:2] == ("chaotic", 1)
    assert "there may be more" in verdict([0.0, 0.0], [0.01, 0.01])[2]


def test_verdicts_of_the_three_regimes_at_small_N():
    """Regimes 1b (oscillator 1 locked, the Omega-set precessing) and 2 (everything precessing) are limit cycles of
    the co-rotating frame: one zero exponent; 1a is a fixed point: none."""
    g = h.draw_gamma(10, 0.2, 0.05, seed=1, gamma1=0.22)
    cases = {"1b": (h.Params.from_Kbar(10, 0.8, 100.0, g), "rest", "torus", 1),
             "2": (h.Params.from_Kbar(10, 0.8, 0.5, np.concatenate([[10.0], g[1:]])), "rest", "torus", 1),
             "1a": (_locked_case(), "corotating", "stable point", 0)}
    for regime, (p, init, name, n_zero) in cases.items():
        for exact in ("auto", "never"):
            run = stability.simulate(p, stability=stability.StabilityOptions(k=2, exact=exact), initial=init)
            assert h.classify(run).regime == regime
            st = run.stability
            assert (st.verdict, st.n_zero) == (name, n_zero), (regime, exact, st.summary())
            assert st.method == ("exact" if (regime, exact) == ("1a", "auto") else "lyapunov")


# the atlas's Kbar and F axes (docs/atlas/atlas_N100.nc: geomspace(0.1, 100, 8), geomspace(0.1, 300, 10))
ATLAS_KBAR = 0.7196856730011519
ATLAS_F_LOCKED = 1.442249570307409
ATLAS_F_CHAOS = 0.5925071727239736


@pytest.mark.slow
def test_verdicts_at_N100_and_the_other_states():
    """Fig. 3A's damping at N = 100: regimes 1b and 2 (Fig. 4A) are limit cycles; two of the atlas's 'other' states
    (docs/findings.md, Sect. 13): at Kbar = 0.72, F = 1.44 a 1:6 locked periodic orbit (one zero exponent, oscillator 1
    slipping once per six slips of the Omega-set), reached after chaotic transients of different lengths from
    different starts, at F = 0.59 from co-rotating a weakly chaotic regime-2 state.

    How long the chaotic transient before the orbit lasts from a given start depends on the last bits of the
    integration (with tangent vectors in the error norm the state's steps differ too), so the test continues a
    plain run from rest until its frequencies are the orbit's, then asks for the exponents there."""
    base = case_params("fig3A")
    for p in (base, case_params("fig4A")):
        r = lyapunov(p)
        assert (r.verdict, r.n_zero) == ("torus", 1), r.summary()
    p = base.replace(Kbar=ATLAS_KBAR, F=ATLAS_F_LOCKED)
    ratio = lambda r: (1 - r.frequency[0]) / (1 - r.frequency[1:].mean())  # noqa: E731
    run = h.simulate(p, initial="rest")
    for _ in range(8):                                   # the atlas's run, continued until on the orbit
        if abs(ratio(run) - 1 / 6) < 1e-6:
            break
        run = h.simulate(p, initial=run)
    assert abs(ratio(run) - 1 / 6) < 1e-6, ratio(run)
    locked = h.simulate(p, initial=run, stability=4)
    assert (locked.stability.verdict, locked.stability.n_zero) == ("torus", 1), locked.stability.summary()
    assert abs(ratio(locked) - 1 / 6) < 1e-6
    p = base.replace(Kbar=ATLAS_KBAR, F=ATLAS_F_CHAOS)
    st = stability.StabilityOptions(k=4, align=h.default_window())
    chaos = h.simulate(p, initial=h.simulate(p, initial="corotating"), stability=st, window=8 * h.default_window())
    st = chaos.stability
    assert st.verdict == "chaotic" and st.exponents[0] > 3 * st.exponents_err[0], st.summary()
    assert abs(st.exponents[1]) <= st.exponents_err[1]                 # the flow's zero exponent beside it
    assert h.classify(chaos).regime == "2"                            # on average, still regime 2


# ----------------------------------------------------------------------------- the run, its records
def test_the_stability_run_is_the_plain_run_with_exponents():
    """Same transient, window and end; the rates agree within their error bars; the JSON and the record carry the
    exponents; the run continues (tangent vectors included) from its end."""
    p = _random_params(4, 6, F=40.0, K=1.0)
    kw = dict(transient=400.0, window=4 * 12 * TWO_PI, n_sub=4)
    plain, run = h.simulate(p, **kw), h.simulate(p, stability=2, **kw)
    assert (run.t_start, run.t_end) == (plain.t_start, plain.t_end)
    assert np.array_equal(run.boundary_t, plain.boundary_t)
    for name in ("w_Omega", "w_Gamma", "w_F", "frequency"):
        a, b, e = getattr(plain, name), getattr(run, name), getattr(plain, name + "_err") + getattr(run, name + "_err")
        assert np.all(np.abs(a - b) <= e), name
    d = json.loads(json.dumps(run.to_dict()))
    assert d["stability"]["k"] == 2 and len(d["stability"]["exponents_err"]) == 2
    assert d["stability"]["verdict"] in stability.VERDICTS and "lambda_1" in run.summary()
    rec = record.point_record(run)
    assert rec["stability"] == run.stability.verdict and rec["lambda_max"] == run.stability.exponents.max()
    ds = record.empty_dataset({"F": [40.0]}, p.N, n_exponents=2)
    record.fill(ds, {"F": 0}, rec)
    assert np.array_equal(ds.exponents.values[0], run.stability.exponents)
    assert int(ds.stability_code.values[0]) == record.STABILITY_CODES[run.stability.verdict]
    more = h.simulate(p, stability=2, initial=run, transient=0, window=2 * 12 * TWO_PI, n_sub=2)
    assert more.t_start == run.t_end and more.stability.align == 0
    assert more.stability.exponents.shape == (2,)


@pytest.mark.parametrize("exact", ["never", "auto"])
def test_trajectory_samples_of_a_stability_run_are_the_states(exact):
    """Samples across the tangent-free transient, the alignment and the window: the state's phases and velocities
    (not the tangent vectors), as the plain run's within the integration tolerance."""
    p = _random_params(4, 3, F=40.0, K=1.0)
    kw = dict(transient=300.0, window=2 * 12 * TWO_PI, n_sub=2)
    t = np.linspace(50.0, 300.0 + 2 * 12 * TWO_PI, 9)
    plain = h.simulate(p, t_eval=t, **kw)
    run = h.simulate(p, t_eval=t, stability=stability.StabilityOptions(k=2, align=100.0, exact=exact), **kw)
    assert run.theta.shape == plain.theta.shape == (t.size, 4) and np.array_equal(run.t, plain.t)
    assert np.max(np.abs(run.theta - plain.theta)) < 1e-6 and np.max(np.abs(run.dtheta - plain.dtheta)) < 1e-6


def test_alignment_is_taken_from_the_transient():
    """The tangent vectors align over the end of the transient: a default transient shorter than the alignment is
    lengthened, a given one kept (and the short alignment warned about)."""
    p = _random_params(3, 8)
    W = 2 * 12 * TWO_PI
    with pytest.warns(RuntimeWarning, match="align over only 50 tau"):
        short = lyapunov(p, k=1, transient=50.0, window=W, n_sub=2, exact="never")
    assert short.align == pytest.approx(50.0) and short.stats["transient"]["nsteps"] == 0
    long = lyapunov(p, k=1, transient=400.0, window=W, n_sub=2, align=100.0, exact="never")
    assert long.align == pytest.approx(100.0) and long.stats["transient"]["nsteps"] > 0
    assert long.t_qr[0] == pytest.approx(300.0)
    W = 2 * 60 * TWO_PI                                         # longer than the default transient, 50 periods
    assert h.default_transient(p) < W
    run = h.simulate(p, stability=stability.StabilityOptions(k=1, exact="never"), window=W, n_sub=2)
    assert run.stability.align == pytest.approx(W) and run.settings["transient"] == pytest.approx(W)


@pytest.mark.parametrize("exact", ["never", "auto"])
def test_stability_checkpoint_resumes(tmp_path, exact):
    """(This case locks: with exact='auto' the run after the lock has its own checkpoint, run.locked.npz.)"""
    p = _random_params(3, 9)
    kw = dict(transient=300.0, window=2 * 12 * TWO_PI, n_sub=2, align=100.0, k=2, exact=exact)
    ck = tmp_path / "run.npz"
    a = lyapunov(p, checkpoint=ck, **kw)
    assert a.method == ("lyapunov" if exact == "never" else "exact")
    assert (tmp_path / "run.transient.npz").exists()
    assert ck.exists() if exact == "never" else (tmp_path / "run.locked.npz").exists()
    b = lyapunov(p, checkpoint=ck, **kw)                # every segment done: nothing is integrated again
    assert np.array_equal(a.exponents, b.exponents) and np.array_equal(a.log_growth, b.log_growth)


# ----------------------------------------------------------------------------- bad input (Python API)
@pytest.mark.parametrize("kw, match", [
    (dict(k=0), "k .* must be >= 1"), (dict(k=7), "k .* must be <= 2N = 6"), (dict(k=2.5), "k .* integer"),
    (dict(k=True), "k .* integer"), (dict(interval=0.0), "interval .* > 0"), (dict(interval=-1.0), "interval .* > 0"),
    (dict(interval=math.inf), "interval .* finite"), (dict(interval=math.nan), "interval .* finite"),
    (dict(align=-1.0), "align"), (dict(error_norm="x"), "error_norm"), (dict(tangent_rtol=0.0), "tangent_rtol"),
    (dict(tangent_rtol=2.0), "tangent_rtol"), (dict(seed=-1), "seed"),
    (dict(error_norm="state", method="cvode"), "'dop853' only"), (dict(window=-3.0), "window"),
])
def test_bad_input_is_one_line(kw, match):
    p = h.Params(N=3, K=1.0, F=1.0, gamma=[0.2, 0.3, 0.4])
    with pytest.raises(ValueError, match=match) as e:
        lyapunov(p, **kw)
    assert "\n" not in str(e.value)


def test_floquet_bad_input_is_one_line():
    for p, match in ((h.Params(N=3, K=1.0, F=0.0, gamma=[0.2, 0.3, 0.4]), "F = 0"),
                     (h.Params(N=4, K=0.4, F=5.0, gamma=[0.2, 0.3, 0.4, 0.3]), "no locked state")):
        with pytest.raises(ValueError, match=match) as e:
            floquet_1a(p)
        assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="start"):
        floquet_1a(_locked_case(), start=np.zeros(3))
