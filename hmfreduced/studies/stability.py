"""Stability of the full model's states: Lyapunov exponents beside a run, the exact exponents of regime 1a, a verdict.

The full model, Eqs. (4) (mot1)/(5) (motn), in the state y = (theta, p), p = theta':

    theta_1'' = Kbar R sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)        (mot1)
    theta_n'' = Kbar R sin(Theta - theta_n) - gamma_n theta_n' + k sin(theta_1 - theta_n)    (motn)

with R exp(i Theta) of Eq. (3) (Z); its tangent equations v' = J(tau, y) v are :mod:`hmfreduced.model.tangent`
(Jacobian-vector products in O(N) through the mean field), integrated beside the state by
:mod:`hmfreduced.model.variational`.

**The co-rotating frame.** In phi_n = theta_n - tau, psi_n = p_n - 1 the equations are autonomous (the coupling
depends on phase differences only, the force term becomes -F sin phi_1). The change of frame is a time-dependent
translation, so J(tau, y) = J_rot(theta - tau, p): the 2N Lyapunov exponents of the lab-frame equations are those of
the autonomous co-rotating system. There

* a state locked to the force (regime 1a: theta_n = tau + phi_n*, p_n = 1) is a *fixed point*; its exponents are the
  real parts of the eigenvalues of the 2N x 2N Jacobian J_rot(phi*, 0) (its Floquet exponents: in the lab frame it is
  a periodic orbit of period 2 pi, with multipliers exp(2 pi mu)), none of them zero when it is hyperbolic
  (:func:`floquet_1a`);
* any other bounded attractor has at least one zero exponent, along the flow. Regimes 1b and 2 are periodic orbits
  of the co-rotating frame (the Omega-set's, or the whole ensemble's, precession at nu, everything else slaved at
  1 - nu): one zero. A state with m zero exponents (the rest negative) is an m-torus of the co-rotating frame;
* a positive exponent is chaos.

**Lyapunov exponents** (:func:`simulate`, :func:`lyapunov`): the leading k by the QR method of Benettin et al. and
Shimada & Nagashima, beside the run that gives the rates: the plain run's transient and window, with k tangent vectors
(seeded random, or continued from a stability run) integrated with the state by the same compiled kernels and method
over the last ``align`` of the transient (default one window; a default transient shorter than that is lengthened to
it, a given one kept and the shorter alignment warned about) and over the window, in one segment of
:func:`~hmfreduced.solve.integrate.run_segments` per re-orthonormalisation interval; between segments (its
``between`` hook) they are re-orthonormalised, V = Q R (Householder, R_ii > 0), and log R_ii is the growth of the
i-th volume direction over the interval. The intervals have the mean ``interval`` (four forcing periods by default),
each drawn within +-50 % of it (:data:`JITTER`), so that a periodic growth is sampled at every phase. The product of
the R's does not depend on where the re-orthonormalisations fall, so the interval only guards against the loss of
precision of vectors growing or decaying at different rates (:data:`MAX_CANCELLATION`, :data:`MAX_TANGENT_ERROR`,
warned).

The tangent vectors are in the adaptive methods' error norm at their own tolerance ``tangent_rtol`` (1e-6 of their
norm; the state keeps its rtol), by scaling them to atol / tangent_rtol: the equations are linear, and a component
of that size is weighed by ~atol, i.e. held to tangent_rtol of the vectors' norm. On a locked state the state alone
is a straight line whose local error vanishes, and the steps then grew until the tangent vectors were integrated
badly (tests/test_stability.py).

The window is cut into the run's n_sub sub-windows. Each gives lambda_i^b = (sum of log R_ii over its intervals) /
its length; the reported exponent is their mean, the whole-window estimate. Its error bar is the largest of

* the error of the block estimates (:func:`hmfreduced.averaging.mean_and_error`: standard error, drift between the
  halves), which covers chaos (nearly independent blocks) and a residual alignment;
* the *excursion*: the range over the window of the cumulative log growth minus the estimate's straight line,
  divided by the window. For a fixed point or a torus the growth is lambda t plus a bounded oscillation, and the
  estimate errs by the oscillation's difference between the window's ends, which this range bounds;

shared by exponents whose error bars overlap (:func:`_shared`: the QR method shares a cluster it has not resolved
among its members, a complex pair's two exponents swapping their oscillation), plus an integration floor,
averaging's INTEGRATION_FLOOR x (rtol + tangent_rtol <e^decay>) x steps / window (the tangent vectors' tolerance
relative to them degrades as they decay within an interval), and a rounding floor. rk4's truncation error
is not included (it has no tolerance; compare with an adaptive method), as for the rates. The exponents are reported
in decreasing order (within a cluster the QR method has not resolved, its i-th vector need not carry the i-th largest
exponent). Measured against the exact exponents of regime 1a (bench/lyapunov_coverage.py: N = 6 (all 12 exponents),
8 (k = 4), 20 (k = 6), 8 damping draws each, 2-3 seeds: 480 exponents): ``|error|`` / error bar at most 0.99 with an
alignment of 900 tau, 0.71 with 1608 (one default window; bench/results-lyapunov-coverage*.json); with 300, 3 of 480
exceeded their bars (by up to 1.3): exponents closer than ~1/align to each other, or to the first uncomputed one, come
out mixed, and neither the blocks nor the excursion see it (the mixing is steady over the window).

**Exact exponents of a locked state** (``StabilityOptions.exact`` = 'auto', the default). A state locked to the force
(regime 1a) is a fixed point of the co-rotating frame, and its Lyapunov exponents are the real parts of the
eigenvalues of J_rot there: exact, and far cheaper than tangent vectors, which must resolve the libration about the
locked phases (period ~1 tau) while the state alone is a uniform rotation that the method steps over (3-8x a plain
run's cost, bench/README.md). So, for N <= :data:`EXACT_MAX_N`, the run checks whether its state is locked (velocities
within :data:`LOCK_TOL` of 1, and Newton's method from its phases lands within LOCK_TOL of them) at the end of the
tangent-free transient and at the end of every alignment interval. Once it is, the tangent vectors are dropped and the
run goes on as the plain run (over the plain run's own window when it locks before it: the same rates as
:func:`hmfreduced.simulate`); the exponents are those of the locked state, Newton-converged, with error bars from
LAPACK's backward error over each eigenvalue's condition number (tests/test_stability.py checks them against a
40-digit spectrum), and the state must still be within LOCK_TOL of the locked state at the window's end (else the run
is repeated with tangent vectors, with a RuntimeWarning). Every other state, and exact = 'never', gets tangent
vectors. ``Stability.method`` says which ('exact' or 'lyapunov').

**Verdict** (:func:`verdict`): chaotic if an exponent is positive beyond its error bar; otherwise a stable point if
every exponent is negative beyond its error bar, else a torus with the number of exponents zero within their error
bars.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import harmonic
from .._checks import check_int, check_number
from .._io import finite_tree
from ..averaging import INTEGRATION_FLOOR, mean_and_error
from ..model import full, variational
from ..model.contract import CONSTANT, WINDOW_OFF, Schedule
from ..model.variational import ERROR_NORMS
from ..params import Params
from ..solve.integrate import (
    Segment,
    StopSegments,
    assemble_run,
    check_run,
    continued_step,
    run_segments,
    start_state,
    stationary_plan,
    transient_segments,
    window_keep,
)
from ..solve.methods import METHOD_TABLE, SolverError
from ..solve.options import MIN_RTOL, RunOptions
from ..solve.result import Run, State
from ..solve.simulate import simulate as simulate_plain

__all__ = ["StabilityOptions", "Stability", "Floquet", "simulate", "lyapunov", "floquet_1a", "jacobian", "verdict",
           "VERDICTS", "DEFAULT_K", "DEFAULT_INTERVAL", "DEFAULT_TANGENT_RTOL", "DENSE_MAX_N", "EXACT_CHOICES",
           "EXACT_MAX_N", "LOCK_TOL"]

TWO_PI = 2.0 * math.pi

#: Leading exponents computed by default (the issue's choice: enough to see the zero exponents of a torus of the
#: co-rotating frame and the nearest decaying modes).
DEFAULT_K = 4
#: Default tolerance of the tangent vectors relative to their norm (the adaptive methods; the state keeps its rtol).
#: The exponents need far less than the state's 1e-10: a locked state's tangent vectors ring in every mode, and at
#: 1e-10 they took 2.5-10x the steps of the state alone (bench/README.md).
DEFAULT_TANGENT_RTOL = 1e-6
#: Default mean re-orthonormalisation interval: four forcing periods. Every interval is one segment of the runner,
#: which restarts the method (about 2-3 ms of Python and dispatch per segment at N = 100, 40-100 % of a plain run's
#: cost with one period, bench/README.md). The default k = 4 leading exponents lie within ~0.1 of each other and of 0
#: here, so over 8 pi the vectors grow or decay by a few e-folds at most; asking for many exponents with a large
#: gamma_n needs a shorter interval (the run warns: MAX_TANGENT_ERROR, MAX_CANCELLATION).
DEFAULT_INTERVAL = 4 * TWO_PI
#: Default alignment span, in windows, taken from the end of the transient. A random start of k vectors in 2N
#: dimensions lacks ~(k/2) log(2N/k) e-folds of volume against the leading directions, spent at the rates of the gaps
#: between exponents. On the exact 1a spectra of bench/lyapunov_coverage.py (complex pairs 1e-3 - 3e-3 apart) an
#: alignment of 300 tau left 3 of 480 exponents outside their error bars (by up to 1.3 bars); 900 tau none (at most
#: 0.99, re-measured: too close to 1 to shorten the default), one window (1608) none (at most 0.71).
ALIGN_WINDOWS = 1.0
#: Relative spread of the re-orthonormalisation intervals (uniform in [1 - JITTER/2, 1 + JITTER/2] times the mean).
#: With a fixed interval of one forcing period, a periodic orbit of the co-rotating frame with period 2 pi/(1 - nu),
#: nu ~ 3e-5 (regime 1b, Fig. 3A), is sampled at a phase that drifts by 2 pi nu per interval: the flow's norm,
#: periodic, looked like a steady growth over the window, lambda_1 = 2.2e-7 +- 2.5e-9 for the exact 0. Random
#: intervals sample the orbit's phases evenly, so the excursion term sees the oscillation.
JITTER = 1.0
#: Rounding of the log R_ii, in ulps per re-orthonormalisation (an exponent that is exactly 0 came out as 1e-17 over
#: 256 intervals of a 1608 window: ~0.1 ulp each).
ROUNDING_ULPS = 16
#: A vector's norm may exceed its new orthogonal part (R_ii) by at most exp(MAX_CANCELLATION) within an interval:
#: e^14 ~ 1e6, the orthogonal part then being as small as the vectors' integration error at tangent_rtol 1e-6
#: relative to them; beyond it the run warns.
MAX_CANCELLATION = 14.0
#: The tangent vectors are held to an absolute error of ~tangent_rtol of their norm at the interval's start, so a
#: vector whose orthogonal part decays by e^d within an interval is integrated to ~tangent_rtol e^d of it: the error
#: bars' integration floor grows with it, and beyond MAX_TANGENT_ERROR the run warns. Measured (regime 2, N = 6,
#: gamma_1 = 10, all 12 exponents, lambda_12 ~ -10): an interval of 0.5 (decay e^8, 3e-3) gave the exact Liouville
#: sum; four forcing periods (e^250) a wrong lambda_12 (tests/test_stability.py).
MAX_TANGENT_ERROR = 1e-2
#: An exponent is "beyond its error bar" when it differs from zero by more than VERDICT_SIGMAS error bars. The error
#: bars are built to cover the truth (module docstring), so one is the natural unit.
VERDICT_SIGMAS = 1.0
#: Largest N for which :func:`floquet_1a` forms the dense 2N x 2N Jacobian (eigenvalues O(N^3): ~10 s at N = 1000
#: here; memory 32 N^2 bytes).
DENSE_MAX_N = 1500
#: Newton's iteration for the locked state stops when the residual force is below NEWTON_RTOL times the largest force
#: scale (F, Kbar, Gamma): a few hundred ulps of the terms that balance.
NEWTON_RTOL = 1e-13
NEWTON_MAX_ITER = 60
#: A stability run has one segment per re-orthonormalisation interval (hundreds); a line-by-line progress report
#: passes on at most one line per this many seconds.
PROGRESS_SECONDS = 1.0

VERDICTS = ("stable point", "torus", "chaotic")
#: When the exact exponents replace tangent vectors (:class:`StabilityOptions`, ``exact``): 'auto' gives a state locked
#: to the force (regime 1a, a fixed point of the co-rotating frame) its exact exponents and integrates tangent vectors
#: for every other state; 'never' integrates tangent vectors always.
EXACT_CHOICES = ("auto", "never")
#: Largest N for which 'auto' takes the exact exponents of a locked state: the dense 2N x 2N eigenproblem with left
#: and right eigenvectors (for the error bars) is O(N^3), 0.02 s at N = 100, 0.5 s at 400, 2.6 s at 800 here, about
#: the cost of the plain run at N = 800 (bench/README.md), while tangent vectors on a locked state cost 3-8x a plain
#: run. Beyond it the tangent vectors are integrated.
EXACT_MAX_N = 1000
#: A state counts as locked, for exact='auto', when its velocities are within LOCK_TOL of the force's (theta_n' = 1) and
#: Newton's method from its co-rotating phases reaches a locked state within LOCK_TOL of them (radians): at the end of
#: the tangent-free transient or of an alignment interval, and again at the end of the window (the state must still be
#: there; else the run is repeated with tangent vectors, and a RuntimeWarning says so).
LOCK_TOL = 1e-6


# --------------------------------------------------------------------------- the verdict
def verdict(exponents, errors, *, sigmas: float = VERDICT_SIGMAS) -> tuple[str, int, str]:
    """Stable point, torus or chaos from Lyapunov exponents and their error bars.

    Parameters
    ----------
    exponents, errors : array_like, shape (k,)
        Leading exponents (any order) and their error bars (>= 0).
    sigmas : float
        How many error bars make "beyond its error bar" (:data:`VERDICT_SIGMAS`).

    Returns
    -------
    verdict : str
        One of :data:`VERDICTS`: "chaotic" if some exponent exceeds +sigmas error bars; else "stable point" if every
        exponent is below -sigmas error bars; else "torus".
    n_zero : int
        How many exponents are zero within sigmas error bars (a torus of the co-rotating frame of that dimension;
        see the module docstring). If it is k, there may be more zeros beyond the k computed.
    reason : str
        One line saying why.

    Examples
    --------
    >>> verdict([0.001, -0.2], [0.01, 0.01])[:2]
    ('torus', 1)
    """
    lam = np.asarray(exponents, dtype=float)
    err = np.asarray(errors, dtype=float)
    if lam.ndim != 1 or lam.shape != err.shape or lam.size == 0:
        raise ValueError(f"exponents and errors must be 1-d arrays of the same length, got {lam.shape} and {err.shape}")
    if not (np.all(np.isfinite(lam)) and np.all(np.isfinite(err)) and np.all(err >= 0)):
        raise ValueError("exponents must be finite and their errors finite and >= 0")
    bar = sigmas * err
    pos = lam > bar
    n_zero = int((np.abs(lam) <= bar).sum())
    k = lam.size
    if pos.any():
        i = int(np.argmax(np.where(pos, lam - bar, -np.inf)))
        return "chaotic", n_zero, f"exponent {i + 1} = {lam[i]:.3g} +- {err[i]:.1g} is positive beyond its error bar"
    if n_zero == 0:
        return "stable point", 0, (f"all {k} exponents negative beyond their error bars (largest {lam.max():.3g}): "
                                   f"a fixed point of the co-rotating frame, locked to the force")
    more = f"; all {k} computed are zero, there may be more (ask for more exponents)" if n_zero == k else ""
    return "torus", n_zero, (f"{n_zero} exponent{'s' if n_zero > 1 else ''} zero within the error bars, the rest "
                             f"negative{more}: a {n_zero}-torus of the co-rotating frame"
                             + (" (a limit cycle)" if n_zero == 1 else "") + " or a symmetry's neutral directions")


# --------------------------------------------------------------------------- options and result
@dataclass(frozen=True)
class StabilityOptions:
    """What a stability run computes, validated on construction (one-line ValueError).

    Attributes
    ----------
    k : int
        Number of leading Lyapunov exponents, 1 <= k <= 2N (checked against N by :meth:`check`).
    interval : float
        Mean re-orthonormalisation interval (> 0, finite; default four forcing periods, :data:`DEFAULT_INTERVAL`);
        each interval is drawn within +-50 % of it (:data:`JITTER`).
    align : float or None
        Span (>= 0) over which the tangent vectors turn towards the leading directions before the window, taken from
        the end of the transient (never longer than it); None: :data:`ALIGN_WINDOWS` windows.
    seed : int
        Seed of the random orthonormal initial tangent vectors and of the intervals.
    tangent_rtol : float
        Tolerance of the tangent vectors relative to their norm in the adaptive methods' error control, 1e-15 <=
        tangent_rtol < 1 (default :data:`DEFAULT_TANGENT_RTOL`; the state keeps ``rtol``).
    error_norm : {'all', 'state'}
        Components in the adaptive step-size control (:data:`hmfreduced.model.variational.ERROR_NORMS`); 'state'
        (dop853 only) exists to show that the state alone does not control the tangent vectors' error.
    exact : {'auto', 'never'}
        :data:`EXACT_CHOICES`. 'auto' (default): a state locked to the force (:data:`LOCK_TOL`) at the end of the
        tangent-free transient or of an alignment interval, with N <= :data:`EXACT_MAX_N`, gets the exact exponents of
        its locked state (from there the run goes on without tangent vectors; :func:`floquet_1a`'s spectrum, with
        error bars from the eigenvalues' condition numbers); every other state, tangent vectors. 'never': tangent
        vectors always (as error_norm 'state' implies).
    """

    k: int = DEFAULT_K
    interval: float = DEFAULT_INTERVAL
    align: float | None = None
    seed: int = 0
    tangent_rtol: float = DEFAULT_TANGENT_RTOL
    error_norm: str = "all"
    exact: str = "auto"

    def __post_init__(self) -> None:
        set_ = lambda name, v: object.__setattr__(self, name, v)  # noqa: E731 - frozen dataclass
        set_("k", check_int("k (number of Lyapunov exponents)", self.k, minimum=1))
        set_("interval", check_number("interval (re-orthonormalisation)", self.interval, positive=True))
        if self.align is not None:
            set_("align", check_number("align", self.align, nonnegative=True))
        set_("seed", check_int("seed", self.seed, minimum=0))
        set_("tangent_rtol", check_number("tangent_rtol", self.tangent_rtol, at_least=MIN_RTOL, below=1.0))
        if self.error_norm not in ERROR_NORMS:
            raise ValueError(f"error_norm must be one of {', '.join(ERROR_NORMS)}, got {self.error_norm!r}")
        if self.exact not in EXACT_CHOICES:
            raise ValueError(f"exact (exponents) must be one of {', '.join(EXACT_CHOICES)}, got {self.exact!r}")

    @classmethod
    def build(cls, stability) -> StabilityOptions:
        """``stability`` itself if it is a StabilityOptions, else the defaults with k = ``stability``.

        Parameters
        ----------
        stability : int or StabilityOptions
            The number of exponents k, or the options.

        Returns
        -------
        StabilityOptions
        """
        return stability if isinstance(stability, cls) else cls(k=stability)

    def check(self, N: int, method: str) -> None:
        """ValueError (one line) if these options do not fit a run of N oscillators with ``method``.

        Parameters
        ----------
        N : int
            Number of oscillators (k must be <= 2N).
        method : str
            The integrator (error_norm 'state' needs 'dop853').

        Returns
        -------
        None
        """
        if self.k > 2 * N:
            raise ValueError(f"k (number of Lyapunov exponents) must be <= 2N = {2 * N}, got {self.k}")
        if self.error_norm == "state" and method != "dop853":
            raise ValueError(f"error_norm 'state' applies to method 'dop853' only, not to method {method!r}")

    def to_dict(self) -> dict:
        """The options as a JSON-safe dictionary.

        Returns
        -------
        dict
            The fields by name.
        """
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Stability:
    """Leading Lyapunov exponents of a state of the full model, Eqs. (4)/(5) (mot1)/(motn), with a verdict.

    Attributes
    ----------
    k : int
        Number of exponents.
    exponents, exponents_err : ndarray, shape (k,)
        The whole-window estimates (in units of 1/tau, largest first as the QR method orders them) and their error
        bars (module docstring).
    sub : ndarray, shape (n_sub, k)
        The sub-windows' estimates.
    verdict : str
        One of :data:`VERDICTS` (:func:`verdict`).
    n_zero : int
        Exponents zero within their error bars.
    reason : str
    interval : float
        The mean re-orthonormalisation interval asked for.
    align : float
        The alignment span used (the end of the transient, before ``tau0``).
    tau0, t_end : float
        The window (the run's averaging window).
    max_cancellation : float
        Largest ``log(|v_i| / R_ii)`` over the window's intervals (loss of precision to cancellation, in e-folds).
    max_decay : float
        Largest decay -log R_ii of a vector's orthogonal part within one of the window's intervals (e-folds; the
        tangent vectors' relative tolerance degrades by its exponential).
    t_qr : ndarray, shape (n_qr + 1,)
        The start of the tangent vectors and the times of the re-orthonormalisations, up to ``t_end``.
    log_growth : ndarray, shape (n_qr + 1, k)
        Cumulative sums of log R_ii at those times (0 at the first): the running estimates are
        (log_growth[j] - log_growth[i]) / (t_qr[j] - t_qr[i]).
    stats : dict
        'nsteps', 'nrejected', 'nfev', 'wall_time' per stage ('transient' without tangent vectors, 'align',
        'window').
    settings : dict
        The options (:class:`StabilityOptions`) and the tangent vectors' scale; for method 'exact' also the locked
        state's co-rotating phases 'phi', Newton's 'residual' and the run's largest 'distance' from the locked state
        at the end of the transient and of the window.
    method : {'lyapunov', 'exact'}
        'lyapunov': tangent vectors integrated beside the state (QR method); 'exact': the state is locked to the force
        and the exponents are the real parts of its co-rotating Jacobian's eigenvalues (:func:`floquet_1a`), with the
        error bars of their condition numbers; then ``sub`` repeats them, ``t_qr`` = [tau0] and ``log_growth`` is
        zero, and ``interval``, ``align``, ``max_cancellation``, ``max_decay`` are 0.
    """

    k: int
    exponents: np.ndarray
    exponents_err: np.ndarray
    sub: np.ndarray
    verdict: str
    n_zero: int
    reason: str
    interval: float
    align: float
    tau0: float
    t_end: float
    max_cancellation: float
    max_decay: float
    t_qr: np.ndarray
    log_growth: np.ndarray
    stats: dict
    settings: dict = field(default_factory=dict)
    method: str = "lyapunov"

    def to_dict(self) -> dict:
        """JSON-safe record: exponents, their errors, the verdict, the sub-window estimates, settings and cost.

        Returns
        -------
        dict
            The fields except ``t_qr`` and ``log_growth``, arrays as lists (non-finite values as None).
        """
        return finite_tree({
            "k": self.k, "exponents": self.exponents, "exponents_err": self.exponents_err, "verdict": self.verdict,
            "n_zero": self.n_zero, "reason": self.reason, "sub": self.sub, "interval": self.interval,
            "align": self.align, "tau0": self.tau0, "t_end": self.t_end, "max_cancellation": self.max_cancellation,
            "max_decay": self.max_decay, "stats": self.stats, "settings": self.settings, "method": self.method,
        })

    def summary(self) -> str:
        """The exponents with their error bars and the verdict, one per line.

        Returns
        -------
        str
            A header line (k, the window, the sub-windows, interval, alignment), one line per exponent, and the verdict
            with its reason.
        """
        if self.method == "exact":
            lines = [f"Lyapunov exponents (k={self.k}), exact: the state is locked to the force over tau "
                     f"[{self.tau0:.6g}, {self.t_end:.6g}] (regime 1a; the real parts of its co-rotating Jacobian's "
                     f"eigenvalues):"]
        else:
            lines = [f"Lyapunov exponents (k={self.k}) over tau [{self.tau0:.6g}, {self.t_end:.6g}] in "
                     f"{self.sub.shape[0]} sub-windows, re-orthonormalised every {self.interval:.4g} (mean), aligned "
                     f"over {self.align:.4g}:"]
        for i, (v, e) in enumerate(zip(self.exponents, self.exponents_err)):
            lines.append(f"  lambda_{i + 1} = {v: .6e} +- {e:.1e}")
        lines.append(f"stability: {self.verdict} ({self.reason})")
        return "\n".join(lines)


# --------------------------------------------------------------------------- the run
def simulate(params: Params, options: RunOptions | None = None, *, stability=None, t_eval=None,
             threaded: bool | None = None, schedule: Schedule = CONSTANT, **overrides) -> Run:
    """A run of the full model, Eqs. (4)/(5) (mot1)/(motn), with the leading Lyapunov exponents of its state.

    Parameters
    ----------
    params : Params
    options, t_eval, threaded, schedule, **overrides
        As :func:`hmfreduced.solve.simulate.simulate` (the same run: transient, window, rates of Eq. (7) (rate)).
    stability : int, StabilityOptions or None
        The number of exponents k, or the options of :class:`StabilityOptions`; None: a plain run (exactly
        :func:`hmfreduced.solve.simulate.simulate`).

    Returns
    -------
    Run
        With ``Run.stability`` a :class:`Stability` (exponents over the run's window, error bars, verdict); its state
        holds the tangent vectors after the phases and velocities, so that ``initial=run`` continues them too.

    Examples
    --------
    >>> import hmfreduced as h
    >>> p = h.Params(N=3, K=0.0, F=0.0, gamma=[0.15, 0.4, 0.9])     # uncoupled: exponents 0 (x3), -gamma_n
    >>> st = StabilityOptions(k=6, interval=1.0, align=0)   # the -0.9 direction decays fast: re-orthonormalise often
    >>> run = simulate(p, stability=st, initial=[0.1, -0.2, 0.3, 0.5, -1.0, 2.0], transient=0, window=8 * 16 * TWO_PI)
    >>> run.stability.verdict, run.stability.n_zero
    ('torus', 3)
    """
    if stability is None:
        return simulate_plain(params, options, t_eval=t_eval, threaded=threaded, schedule=schedule, **overrides)
    if not isinstance(params, Params):
        raise ValueError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    st = StabilityOptions.build(stability)
    opts = RunOptions.build(options, **overrides)
    st.check(params.N, opts.method)
    tan = variational.model(params, st.k, threaded, schedule=schedule, error_norm=st.error_norm)
    plain = full.model(params, tan.threaded, schedule=schedule)
    T, W = opts.resolve(params)
    check_run(tan, opts, W, t_eval)                 # memory of the extended state, before anything is allocated
    t0, y0 = start_state(tan, opts)
    carried = _carried_tangents(y0, params.N, st.k)
    as_plain = (T, dict(opts.settings(params), t_start=t0))   # the plain run's transient, for a locked state
    opts, T, A = _alignment(opts, st, T, W, carried is not None)
    first, second, tau_a = _plans(plain, opts, st, t0, T, W, A)
    t_eval = np.zeros(0) if t_eval is None else np.asarray(t_eval, dtype=float).ravel()
    settings = dict(opts.settings(params), t_start=t0)
    h0 = continued_step(opts.initial, opts.method)
    pr1 = None
    if first:
        ck = None if opts.checkpoint is None else _sibling(opts.checkpoint, "transient")
        pr1 = run_segments(plain, first, t0, y0[:2 * params.N], opts.replace(checkpoint=ck),
                           t_eval=t_eval[t_eval <= tau_a], settings=settings, h0=h0)
        y0 = np.concatenate([pr1.y[:2 * params.N], np.zeros(y0.size - 2 * params.N)])
        h0 = float(pr1.stats.get("h_last", 0.0))
    exact = st.exact == "auto" and st.error_norm == "all" and params.N <= EXACT_MAX_N
    spans = (t0, T, W, as_plain)
    if exact:
        locked = _locked(tau_a, y0[:2 * params.N], params)
        if locked is not None:
            run = _exact_run(params, plain, opts, st, spans, locked, tau_a, y0[:2 * params.N], [pr1], t_eval,
                             settings, h0)
            return run if run is not None else _repeated(params, options, st, t_eval, threaded, schedule, overrides)
    scale = 1.0 if (st.error_norm == "state" or opts.method == "rk4") else opts.atol / st.tangent_rtol
    y0[2 * params.N:] = _initial_tangents(carried, params.N, st, scale)
    between = _reorthonormalise(2 * params.N, st.k, scale)
    found = []
    if exact:
        between = _watch_lock(between, second, params, found)
    pr2 = run_segments(tan, second, tau_a, y0, opts.replace(progress=_throttled(opts.progress)),
                       t_eval=t_eval[t_eval > tau_a] if first else t_eval, n_out=2 * params.N, keep=window_keep(tan),
                       keep_initial=second[0].label == "window",
                       settings=dict(settings, stability=st.to_dict(), scale=scale), h0=h0, between=between)
    if pr2.stopped:
        state = pr2.y[:2 * params.N].copy()
        run = _exact_run(params, plain, opts, st, spans, found[-1], pr2.t, state, [pr1, pr2], t_eval, settings,
                         float(pr2.stats.get("h_last", 0.0)))
        return run if run is not None else _repeated(params, options, st, t_eval, threaded, schedule, overrides)
    stages = _stages([pr1], pr2)
    _merge_samples(pr1, pr2)
    run = assemble_run(tan, second, t0, pr2, settings)
    stab = _exponents(pr2, second, tau_a, W, st, scale, stages, METHOD_TABLE[opts.method].floor_rtol(settings))
    return dataclasses.replace(run, stability=stab)


def lyapunov(params: Params, options: RunOptions | None = None, *, k: int = DEFAULT_K,
             interval: float = DEFAULT_INTERVAL, align: float | None = None, seed: int = 0,
             tangent_rtol: float = DEFAULT_TANGENT_RTOL, error_norm: str = "all", exact: str = "auto",
             threaded: bool | None = None, schedule: Schedule = CONSTANT, **overrides) -> Stability:
    """The leading k Lyapunov exponents of the state a run reaches, with error bars and a verdict.

    Parameters
    ----------
    params : Params
    options, threaded, schedule, **overrides
        The run, as :func:`simulate` (its window is the exponents' window; ``initial=run`` continues a run).
    k, interval, align, seed, tangent_rtol, error_norm, exact
        :class:`StabilityOptions` (exact='never' integrates tangent vectors on a locked state too).

    Returns
    -------
    Stability
        ``simulate(params, options, stability=...).stability``.
    """
    st = StabilityOptions(k=k, interval=interval, align=align, seed=seed, tangent_rtol=tangent_rtol,
                          error_norm=error_norm, exact=exact)
    return simulate(params, options, stability=st, threaded=threaded, schedule=schedule, **overrides).stability


def _repeated(params: Params, options, st: StabilityOptions, t_eval, threaded, schedule, overrides) -> Run:
    """The stability run again with tangent vectors (a state that left its locked state within the window)."""
    return simulate(params, options, stability=dataclasses.replace(st, exact="never"),
                    t_eval=t_eval if t_eval.size else None, threaded=threaded, schedule=schedule, **overrides)


class _Locked(StopSegments):
    """The state became locked to the force during the alignment (exact 'auto')."""


def _watch_lock(between, plan, params: Params, found: list):
    """``between`` that also ends the run (:class:`StopSegments`) at the first alignment interval whose end state is
    locked to the force (:func:`_locked`, which tests the velocities before it tries Newton's method), appending what
    :func:`_locked` found to ``found``."""
    N = params.N

    def watch(i, t, y):
        if plan[i].label == "align":
            locked = _locked(t, y[:2 * N], params)
            if locked is not None:
                found.append(locked)
                raise _Locked
        return between(i, t, y)
    return watch


def _exact_run(params: Params, plain, opts: RunOptions, st: StabilityOptions, spans: tuple, locked: tuple,
               t_lock: float, state: np.ndarray, pieces: list, t_eval: np.ndarray, settings: dict,
               h0: float) -> Run | None:
    """exact='auto' on a state locked to the force at t_lock: the rest of the run without tangent vectors and the
    exact exponents of the locked state; None if the state leaves it within the window (with a RuntimeWarning; the
    caller repeats the run with tangent vectors).

    ``spans`` = (t0, T, W, (T_plain, settings_plain)): the run's start, transient (lengthened for the alignment),
    window, and the plain run's transient with its settings: when the state is locked before the plain run's window,
    the rest of the run is the plain run's (the same window as :func:`hmfreduced.simulate`). ``pieces``: the results
    of the run so far (None for a stage not run), whose statistics and samples come first.
    """
    t0, T, W, (T_plain, settings_plain) = spans
    phi, residual, d_start = locked
    if t_lock <= t0 + T_plain:
        T, settings = T_plain, settings_plain
    slack = 1e-12 * max(1.0, abs(t_lock))
    rest = tuple(seg for seg in stationary_plan(plain, t0, T, W, opts.n_sub) if seg.t_end > t_lock + slack)
    ck = None if opts.checkpoint is None else _sibling(opts.checkpoint, "locked")
    pr = run_segments(plain, rest, t_lock, state, opts.replace(checkpoint=ck),
                      t_eval=t_eval[t_eval > t_lock + slack], keep=window_keep(plain),
                      keep_initial=rest[0].label == "window", settings=dict(settings, stability=st.to_dict()), h0=h0)
    N = params.N
    d_end = _distance(pr.t, pr.y[:2 * N], phi)
    if not d_end <= LOCK_TOL:
        warnings.warn(f"the state was locked to the force at tau={t_lock:.6g} but is {d_end:.2g} from it at the "
                      f"window's end (tau={pr.t:.6g}): the run is repeated with tangent vectors", RuntimeWarning,
                      stacklevel=3)
        return None
    stages = _stages(pieces, pr)
    done = [p for p in pieces if p is not None]
    for a, b in zip(done, done[1:] + [pr]):
        _merge_samples(a, b)
    run = assemble_run(plain, rest, t0, pr, settings)
    with _one_blas_thread():
        mu, err = _exact_spectrum(params, phi, residual)
    k = st.k
    lam, e = mu.real[:k].copy(), err[:k].copy()
    name, n_zero, reason = verdict(lam, e)
    tau0 = t0 + T
    stab = Stability(k=k, exponents=lam, exponents_err=e, sub=np.tile(lam, (opts.n_sub, 1)), verdict=name,
                     n_zero=n_zero, reason=reason, interval=0.0, align=0.0, tau0=float(tau0), t_end=float(pr.t),
                     max_cancellation=0.0, max_decay=0.0, t_qr=np.array([tau0]), log_growth=np.zeros((1, k)),
                     stats=stages, settings=dict(st.to_dict(), scale=0.0, phi=phi.tolist(), residual=residual,
                                                 distance=max(d_start, d_end), locked_at=float(t_lock)),
                     method="exact")
    return dataclasses.replace(run, stability=stab)


def _distance(t: float, y: np.ndarray, phi: np.ndarray) -> float:
    """Largest distance of the state y = [theta, theta'] at time t from the locked state theta = tau + phi,
    theta' = 1 (radians and units of the force's frequency)."""
    N = phi.size
    if not np.all(np.isfinite(y)):
        return math.inf
    dphi = np.angle(np.exp(1j * (y[:N] - t - phi)))
    return float(max(np.max(np.abs(dphi)), np.max(np.abs(y[N:2 * N] - 1.0))))


def _one_blas_thread():
    """The linear algebra of the exact exponents on one BLAS thread: for these 2N <= 2000 problems OpenBLAS's
    threads gain little, and after a call its second thread spun on, taking the core the run (or an atlas's other
    worker) was using; a dense eigenproblem of N = 100 took 0.17 s instead of 0.018 s with the other core busy."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _locked(t: float, y: np.ndarray, params: Params) -> tuple | None:
    """(phi, residual, distance) of the locked state within LOCK_TOL of the state y at time t, else None."""
    N = params.N
    if not (np.all(np.isfinite(y)) and np.max(np.abs(y[N:2 * N] - 1.0)) <= LOCK_TOL):
        return None
    try:
        with _one_blas_thread():
            phi, residual, _ = _newton_locked(params, np.angle(np.exp(1j * (y[:N] - t))))
    except ValueError:
        return None
    d = _distance(t, y, phi)
    return (phi, residual, d) if d <= LOCK_TOL else None


def _exact_spectrum(params: Params, phi: np.ndarray, residual: float) -> tuple:
    """Eigenvalues of the co-rotating Jacobian at the locked phases phi (decreasing real part) and error bars.

    A computed eigenvalue is exact for a matrix J + E with ||E|| ~ p(n) eps ||J|| (LAPACK's backward error; p(n) = n
    here, generous), and the locked phases are exact up to Newton's last correction, which moves J by at most
    (4 K + F) |delta phi| (every entry's derivative is bounded by K/N, F); to first order an eigenvalue moves by
    ||E|| / s_i, s_i = |y_i^H x_i| / (|y_i| |x_i|) its condition (left and right eigenvectors y_i, x_i; the left
    ones are the rows of X^-1, for which y_i^H x_i = 1).
    """
    N = params.N
    J = jacobian(0.0, np.concatenate([phi, np.ones(N)]), params)
    A = J[N:, :N]
    G = _locked_force(phi, params)
    try:
        dphi = float(np.max(np.abs(np.linalg.solve(A, G))))
    except np.linalg.LinAlgError:
        dphi = math.inf
    mu, X = np.linalg.eig(J)
    try:
        s = 1.0 / (np.linalg.norm(X, axis=0) * np.linalg.norm(np.linalg.inv(X), axis=1))
    except np.linalg.LinAlgError:               # a defective J: no error bar can be trusted
        s = np.full(mu.size, np.finfo(float).eps)
    E = 2 * N * np.finfo(float).eps * np.linalg.norm(J) + (4 * params.K + params.F) * dphi
    err = E / np.maximum(s, np.finfo(float).tiny)
    order = np.lexsort((-mu.imag, -mu.real))
    return mu[order], err[order]


def _sibling(path, stage: str) -> Path:
    """The checkpoint of a run's earlier stage, beside the run's own: run.npz -> run.transient.npz."""
    path = Path(path)
    return path.with_name(f"{path.stem}.{stage}{path.suffix or '.npz'}")


def _intervals(a: float, b: float, mean: float, rng, phase, label: str, cuts=()) -> list:
    """Segments cutting [a, b] into jittered intervals of mean <= ``mean`` (and at ``cuts``); the last ends at b,
    kept."""
    if not b > a:
        return []
    n = max(1, math.ceil((b - a) / mean - 1e-9))
    w = 1.0 + JITTER * (rng.uniform(size=n) - 0.5)
    ends = a + (b - a) * np.cumsum(w) / w.sum()
    ends[-1] = b
    ends = sorted(set(ends.tolist()) | set(cuts))
    return [Segment(float(e), phase, keep=(e == b), label=label) for e in ends]


def _alignment(opts: RunOptions, st: StabilityOptions, T: float, W: float, carried: bool) -> tuple:
    """(options, transient, alignment span) of a stability run.

    Tangent vectors continued from a stability run go on over the whole transient. Fresh ones align over the last
    ``st.align`` (default :data:`ALIGN_WINDOWS` windows) of the transient; a default transient shorter than that is
    lengthened to it, a given one is kept and a shorter alignment warned about.
    """
    want = ALIGN_WINDOWS * W if st.align is None else st.align
    if carried:
        return opts, T, T
    if T < want and opts.transient is None:
        opts = opts.replace(transient=want)
        T = want
    if T < want:
        warnings.warn(f"the tangent vectors align over only {T:.4g} tau (the whole transient), less than the "
                      f"{want:.4g} asked: exponents closer than about the inverse of that span may come out mixed, "
                      f"beyond their error bars; give a longer transient or a smaller align", RuntimeWarning,
                      stacklevel=3)
    return opts, T, min(T, want)


def _plans(plain, opts: RunOptions, st: StabilityOptions, t0: float, T: float, W: float, A: float) -> tuple:
    """(segments without tangent vectors, segments with them, where those start): the run's plan of
    :func:`~hmfreduced.solve.integrate.stationary_plan`, the last A of its transient carrying the alignment and every
    segment with tangent vectors one re-orthonormalisation interval."""
    base = stationary_plan(plain, t0, T, W, opts.n_sub)      # refuses a ramp into the window; the sub-windows
    tau0 = t0 + T
    first = transient_segments(plain, t0, T - A) if A < T else ()
    tau_a = first[-1].t_end if first else t0
    rng = np.random.default_rng([st.seed, 1])
    second = _intervals(tau_a, tau0, st.interval, rng, WINDOW_OFF, "align", plain.schedule.cuts(tau_a, tau0))
    start = tau0
    for seg in base:
        if seg.label == "window":
            second += _intervals(start, seg.t_end, st.interval, rng, seg.phase, "window")
            start = seg.t_end
    return first, tuple(second), tau_a


def _carried_tangents(y0: np.ndarray, N: int, k: int) -> np.ndarray | None:
    """The k tangent vectors (columns) of a start state continued from a stability run, or None if it has none."""
    M = 2 * N
    V = y0[M:M * (k + 1)].reshape(k, M).T
    return V if np.all(np.isfinite(V)) and np.linalg.matrix_rank(V) == k else None


def _initial_tangents(carried: np.ndarray | None, N: int, st: StabilityOptions, scale: float) -> np.ndarray:
    """The scaled orthonormal tangent vectors to start with: the ``carried`` ones orthonormalised, else random ones
    of ``st.seed``."""
    if carried is not None:
        Q, R = np.linalg.qr(carried)
        Q = Q * np.sign(np.diag(R))
    else:
        Q = np.linalg.qr(np.random.default_rng([st.seed, 0]).standard_normal((2 * N, st.k)))[0]
    return scale * Q.T.ravel()


def _reorthonormalise(M: int, k: int, scale: float):
    """The runner's ``between``: the QR re-orthonormalisation of the k tangent vectors; its record is
    (log R_11, ..., log R_kk, the decay max(0, -min_i log R_ii), the cancellation max_i log(|v_i| / R_ii)), in units
    of the vectors at the interval's start."""
    def between(i, t, y):
        V = y[M:M * (k + 1)].reshape(k, M).T / scale
        Q, R = np.linalg.qr(V)
        d = np.diag(R)
        if not (np.all(np.isfinite(d)) and np.all(d != 0)):
            raise SolverError(f"the tangent vectors became degenerate at tau={t:.6g}: shorten the "
                              f"re-orthonormalisation interval or ask for fewer exponents")
        y = y.copy()
        y[M:M * (k + 1)] = scale * (Q * np.sign(d)).T.ravel()
        growth = np.log(np.abs(d))
        cancel = np.max(np.log(np.linalg.norm(V, axis=0)) - growth)
        return y, np.concatenate([growth, [max(0.0, -growth.min()), cancel]])
    return between


def _throttled(progress):
    """A line-by-line progress report passing on at most one line per PROGRESS_SECONDS (the first always)."""
    if not callable(progress):
        return progress
    last = [-math.inf]

    def say(line):
        now = time.monotonic()
        if now - last[0] >= PROGRESS_SECONDS:
            last[0] = now
            progress(line)
    return say


def _stages(pieces, last) -> dict:
    """Solver work per stage (the Stability's): 'transient' (without tangent vectors), 'align' and 'window', summed
    over ``pieces`` (the run's earlier results in order, None for one not run) and ``last`` (the one that ends with
    the window); ``last``'s statistics are rewritten as a plain run's, where the alignment is part of the 'transient'."""
    zero = {"nsteps": 0, "nrejected": 0, "nfev": 0, "wall_time": 0.0}
    done = [p for p in pieces if p is not None] + [last]
    stages = {label: {k: sum(p.stats.get(label, zero)[k] for p in done) for k in zero}
              for label in ("transient", "align", "window")}
    before = {k: stages["transient"][k] + stages["align"][k] for k in zero}
    last.stats = {"transient": before, "window": dict(stages["window"]),
                  **{k: before[k] + stages["window"][k] for k in zero}, "h_last": last.stats.get("h_last", 0.0)}
    return stages


def _merge_samples(pr1, pr2) -> None:
    """pr2's trajectory samples preceded by pr1's (the tangent-free transient's)."""
    if pr1 is None or pr1.n_samples == 0:
        return
    pr2.samples = np.concatenate([pr1.samples[:pr1.n_samples], pr2.samples[:pr2.n_samples]])
    pr2.times = np.concatenate([pr1.times[:pr1.n_samples], pr2.times[:pr2.n_samples]])
    pr2.n_samples += pr1.n_samples


def _exponents(pr, plan, tau_a: float, W: float, st: StabilityOptions, scale: float, stages: dict,
               floor_rtol: float) -> Stability:
    """The Stability of a run from the records of :func:`_reorthonormalise` (module docstring: the error bars)."""
    k = st.k
    rec = np.array(pr.records).reshape(len(plan), k + 2)
    growth, decay, cancel = rec[:, :k], rec[:, k], rec[:, k + 1]
    ends = np.array([s.t_end for s in plan])
    win = np.array([s.label == "window" for s in plan])
    bounds = ends[win & np.array([s.keep for s in plan])]
    tau0 = plan[-1].phase.window[0]
    sums = np.zeros((bounds.size, k))
    np.add.at(sums, np.searchsorted(bounds, ends[win]), growth[win])
    sub = sums / np.diff(np.concatenate([[tau0], bounds]))[:, None]
    value, spread = mean_and_error(sub)
    t = np.concatenate([[tau0], ends[win]]) - tau0
    D = np.vstack([np.zeros(k), np.cumsum(growth[win], axis=0)]) - np.outer(t, value)
    excursion = (D.max(axis=0) - D.min(axis=0)) / W
    # integration: the state's rtol per step; the tangent vectors' tolerance per step, relative to them, grows as they
    # decay within an interval (MAX_TANGENT_ERROR's comment); rounding of the log R_ii
    steps = stages["window"]["nsteps"]
    tangent = st.tangent_rtol * steps * np.mean(np.exp(decay[win])) if scale != 1.0 else 0.0
    floor = (INTEGRATION_FLOOR * (floor_rtol * steps + tangent) + ROUNDING_ULPS * np.finfo(float).eps * win.sum()) / W
    err = _shared(value, np.maximum(spread, excursion)) + floor
    # The spectrum is reported in decreasing order: within a cluster the QR method has not resolved, its i-th vector
    # need not carry the i-th largest exponent (two complex pairs 3e-3 apart, aligned over 300 tau, kept exchanging
    # growth over the whole window), while the ordered estimates are estimates of the ordered exponents.
    order = np.argsort(-value, kind="stable")
    value, err, sub, growth = value[order], err[order], sub[:, order], growth[:, order]
    worst, decayed = float(cancel[win].max()), float(decay[win].max())
    _warn_precision(worst, st.tangent_rtol * math.exp(decayed) if scale != 1.0 else 0.0, st.interval)
    name, n_zero, reason = verdict(value, err)
    return Stability(k=k, exponents=value, exponents_err=err, sub=sub, verdict=name, n_zero=n_zero, reason=reason,
                     interval=st.interval, align=float(tau0 - tau_a), tau0=float(tau0), t_end=float(ends[-1]),
                     max_cancellation=worst, max_decay=decayed, t_qr=np.concatenate([[tau_a], ends]),
                     log_growth=np.vstack([np.zeros(k), np.cumsum(growth, axis=0)]), stats=stages,
                     settings=dict(st.to_dict(), scale=scale))


def _warn_precision(cancellation: float, tangent_error: float, interval: float) -> None:
    """RuntimeWarning if the tangent vectors lost too much precision within a re-orthonormalisation interval."""
    lost = []
    if cancellation > MAX_CANCELLATION:
        lost.append(f"lost up to {cancellation / math.log(10):.1f} digits to cancellation")
    if tangent_error > MAX_TANGENT_ERROR:
        lost.append(f"decayed until integrated to only {tangent_error:.1g} of their size")
    if lost:
        warnings.warn(f"the tangent vectors {' and '.join(lost)} between re-orthonormalisations: the trailing "
                      f"exponents may be wrong; shorten the re-orthonormalisation interval (now {interval:.4g})",
                      RuntimeWarning, stacklevel=4)


def _shared(value: np.ndarray, err: np.ndarray) -> np.ndarray:
    """Exponents whose error bars overlap (chains of them) get the largest error bar among them.

    The QR method shares a cluster of exponents it cannot yet resolve among the cluster's members in ways that change
    with time (a complex pair's two exponents swap their oscillation; near-degenerate pairs mix), so a member's own
    block estimates understate its error: the cluster's is that of its worst-determined member.
    """
    order = np.argsort(-value, kind="stable")
    out = err.copy()
    group = [order[0]]
    for a, b in zip(order[:-1], order[1:]):
        if value[a] - value[b] <= err[a] + err[b]:
            group.append(b)
        else:
            out[group] = err[group].max()
            group = [b]
    out[group] = err[group].max()
    return out


# --------------------------------------------------------------------------- the Jacobian
def jacobian(tau: float, y, params: Params) -> np.ndarray:
    """The dense 2N x 2N Jacobian J(tau, y) of Eqs. (4)/(5) (mot1)/(motn) in y = [theta, theta'].

    The Jacobian-vector products of :func:`hmfreduced.model.variational.jvp` applied to the unit vectors (one owner
    of the derivatives). O(N^2) memory and work: for the exact spectrum of small systems and tests.

    Parameters
    ----------
    tau : float
    y : array_like, shape (2N,)
    params : Params

    Returns
    -------
    J : ndarray, shape (2N, 2N)
        [[0, I], [d f / d theta, -diag(gamma)]].
    """
    if not isinstance(params, Params):
        raise ValueError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    if params.N > DENSE_MAX_N:
        raise ValueError(f"the dense Jacobian is formed for N <= {DENSE_MAX_N}, got N={params.N}")
    return variational.jvp(tau, y, np.eye(2 * params.N), params)[1]


# --------------------------------------------------------------------------- regime 1a: exact exponents
@dataclass(frozen=True)
class Floquet:
    """The locked state of regime 1a and its exact exponents.

    Attributes
    ----------
    params : Params
    phi : ndarray, shape (N,)
        The locked phases in the co-rotating frame: theta_n(tau) = tau + phi[n] (phi[0] = -eta of Eq. (21) (eta1a)
        at leading order; phi[n] = -Phi + eps_n of Eq. (22) (epsr1a)), each in (-pi, pi].
    eigenvalues : ndarray, shape (2N,), complex
        Eigenvalues mu of the co-rotating frame's Jacobian at the locked state (its Floquet exponents; the lab-frame
        multipliers over one forcing period are exp(2 pi mu)), by decreasing real part.
    exponents : ndarray, shape (2N,)
        Their real parts: the Lyapunov spectrum of the locked state (largest first).
    residual : float
        ``max_n |force on n|`` at phi (zero at the locked state).
    iterations : int
        Newton iterations taken.
    stable : bool
        All exponents < 0.
    """

    params: Params
    phi: np.ndarray
    eigenvalues: np.ndarray
    exponents: np.ndarray
    residual: float
    iterations: int
    stable: bool

    def state(self, tau: float = 0.0) -> np.ndarray:
        """The lab-frame state [theta, theta'] of the locked solution at time tau.

        Parameters
        ----------
        tau : float
            The time.

        Returns
        -------
        ndarray, shape (2N,)
            theta = tau + phi, then theta' = 1.
        """
        return np.concatenate([tau + self.phi, np.ones(self.params.N)])

    def to_dict(self) -> dict:
        """JSON-safe record of the locked state and its spectrum.

        Returns
        -------
        dict
            'phi', 'eigenvalues_real', 'eigenvalues_imag', 'exponents', 'residual', 'iterations', 'stable' (arrays as
            lists, non-finite values as None).
        """
        return finite_tree({"phi": self.phi, "eigenvalues_real": self.eigenvalues.real,
                            "eigenvalues_imag": self.eigenvalues.imag, "exponents": self.exponents,
                            "residual": self.residual, "iterations": self.iterations, "stable": self.stable})


def _locked_force(phi: np.ndarray, params: Params) -> np.ndarray:
    """Force on every oscillator of the co-rotating state theta = tau + phi, theta' = 1 (at tau = 0)."""
    return full.rhs(0.0, np.concatenate([phi, np.ones(params.N)]), params)[params.N:]


def _start_phases(params: Params, start) -> np.ndarray:
    """Co-rotating phases where Newton starts (see :func:`floquet_1a`)."""
    N = params.N
    if start is None:
        sol = harmonic.solve(params, "1a", source="derived")
        if not (math.isfinite(sol.eta) and math.isfinite(sol.Phi)):
            raise ValueError(f"regime 1a has no locked state here (needs <gamma> < k and Gamma < F; <gamma>/k = "
                             f"{params.gamma_mean / params.k:.3g}, Gamma/F = {params.Gamma / params.F:.3g}); "
                             f"give a start state")
        return np.concatenate([[-sol.eta], -sol.Phi + np.asarray(sol.eps)])
    if isinstance(start, (Run, State)):
        if start.theta_final.shape != (N,):
            raise ValueError(f"start has {start.theta_final.shape[0]} oscillators, params N={N}")
        return np.asarray(start.theta_final, dtype=float) - float(start.t_end)
    phi = np.array(start, dtype=float)
    if phi.shape != (N,) or not np.all(np.isfinite(phi)):
        raise ValueError(f"start must be None, a Run, a State or {N} finite co-rotating phases, got shape {phi.shape}")
    return phi


def floquet_1a(params: Params, start=None) -> Floquet:
    """The locked state of regime 1a by Newton's method, and its exact exponents.

    Parameters
    ----------
    params : Params
        N <= :data:`DENSE_MAX_N` (the spectrum is that of the dense 2N x 2N Jacobian).
    start : None, Run, State or array_like (N,)
        Where Newton starts: None, the derived closed form of :func:`hmfreduced.harmonic.solve` (sin eta = Gamma/F,
        sin(theta_1 - Theta) = <gamma>/k, eps_n with the k-coupling kept); a Run or State, its end phases relative
        to the force (theta_n - t_end); an array, co-rotating phases phi.

    Returns
    -------
    Floquet
        The locked phases and the eigenvalues of the co-rotating frame's Jacobian, Eqs. (4)/(5) linearised.
    """
    if not isinstance(params, Params):
        raise ValueError(f"params must be a hmfreduced.Params, got {type(params).__name__}")
    N = params.N
    if N > DENSE_MAX_N:
        raise ValueError(f"floquet_1a forms the dense 2N x 2N Jacobian: N must be <= {DENSE_MAX_N}, got {N}")
    phi, residual, it = _newton_locked(params, np.angle(np.exp(1j * _start_phases(params, start))))
    mu = np.linalg.eigvals(jacobian(0.0, np.concatenate([phi, np.ones(N)]), params))
    mu = mu[np.lexsort((-mu.imag, -mu.real))]
    return Floquet(params, phi, mu, mu.real.copy(), residual, it, bool(np.all(mu.real < 0)))


def _newton_locked(params: Params, phi: np.ndarray) -> tuple:
    """(phi, residual, iterations): Newton's method for the locked co-rotating phases from phi (ValueError if it
    fails)."""
    N = params.N
    scale = max(params.F, params.Kbar, params.Gamma, 1e-300)
    G = _locked_force(phi, params)
    it = 0
    while np.max(np.abs(G)) > NEWTON_RTOL * scale:
        if it >= NEWTON_MAX_ITER:
            raise ValueError(f"Newton's method found no locked state in {NEWTON_MAX_ITER} iterations (residual "
                             f"{np.max(np.abs(G)):.2g}): the state is not in regime 1a, or give a better start")
        A = jacobian(0.0, np.concatenate([phi, np.ones(N)]), params)[N:, :N]
        try:
            phi = phi - np.linalg.solve(A, G)
        except np.linalg.LinAlgError:
            raise ValueError("the locked state's force Jacobian is singular (a symmetry without the force: F = 0?): "
                             "regime 1a needs F > 0 and K > 0") from None
        G = _locked_force(phi, params)
        if not np.all(np.isfinite(G)):
            raise ValueError("Newton's method diverged: the state is not in regime 1a, or give a better start")
        it += 1
    return np.angle(np.exp(1j * phi)), float(np.max(np.abs(G))), it
