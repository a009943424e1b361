"""The model contract: what the integrators need from a model, as data.

A model (the full N-body system, a reduced model, a model with an energy ledger ...) is a :class:`Model`: a compiled
right-hand side ``kernel(tau, y, ydot, args)``, the argument tuple for each :class:`Phase` of a run, the maps from
its state to the N phases and velocities, and the key of its compiled stepper loops. The integrators of
:mod:`hmfreduced.solve` know nothing of the physics beyond this.

A :class:`Schedule` moves a model's parameters in time: from ``start`` to the model's own parameters along the
C-infinity step of :func:`hmfreduced.model.kernels.ramp_fraction` over [t_a, t_a + T] (the ring-down's switched-off
force, a quasi-static sweep's ramp).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._checks import check_number
from ..params import Params

__all__ = ["Model", "Phase", "Schedule", "CONSTANT", "WINDOW_OFF"]


@dataclass(frozen=True)
class Phase:
    """What a model's kernel computes on one segment of a run.

    Attributes
    ----------
    window : tuple (tau0, sub_len, n_sub) or None
        The averaging window whose tapered accumulators of :mod:`hmfreduced.averaging` the kernel integrates beside
        the dynamics (None: the dynamics alone).
    hold : {None, 'start', 'end'}
        None: the parameters follow the model's :class:`Schedule`; 'start' / 'end': they are held at the schedule's
        start / the model's own. A segment that ends at an abrupt switch holds 'start' (it sees the old parameters up
        to and at its end) and the next holds 'end', so that no right-hand side is discontinuous within a segment.
    """

    window: tuple | None = None
    hold: str | None = None

    def __post_init__(self) -> None:
        if self.hold not in (None, "start", "end"):
            raise ValueError(f"hold must be None, 'start' or 'end', got {self.hold!r}")


WINDOW_OFF = Phase()


@dataclass(frozen=True)
class Schedule:
    """Parameters that move in time: ``start`` before t_a, the model's own from t_a + T on, the C-infinity step between.

    Attributes
    ----------
    start : Params or None
        The parameters before the ramp (None: constant parameters).
    t_a : float
        Start of the ramp (inf: never).
    T : float
        Its length (0: a switch at t_a).
    """

    start: Params | None = None
    t_a: float = math.inf
    T: float = 0.0

    def __post_init__(self) -> None:
        t_a = float(self.t_a) if not isinstance(self.t_a, bool) else math.nan
        if math.isnan(t_a) or t_a == -math.inf:
            raise ValueError(f"the ramp's start time must be a real number or inf, got {self.t_a!r}")
        object.__setattr__(self, "t_a", t_a)
        object.__setattr__(self, "T", check_number("ramp time", self.T, nonnegative=True))
        if self.start is not None and not isinstance(self.start, Params):
            raise ValueError(f"a schedule's start must be a Params, got {type(self.start).__name__}")

    @property
    def constant(self) -> bool:
        """True when the parameters never change (no start, or a ramp that never begins).

        Returns
        -------
        bool
            ``start is None`` or ``t_a`` is inf.
        """
        return self.start is None or self.t_a == math.inf

    @property
    def end(self) -> float:
        """When the model's own parameters are reached (t_a + T; inf for a constant schedule).

        Returns
        -------
        float
            t_a + T.
        """
        return self.t_a + self.T

    def arrays(self, params: Params, hold: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The schedule as the kernels take it (:func:`hmfreduced.model.kernels.ramped`).

        Parameters
        ----------
        params : Params
            The model's own parameters (reached at t_a + T).
        hold : {None, 'start', 'end'}
            A :class:`Phase`'s: 'start' keeps the start parameters (s = 0), 'end' the model's own (s = 1).

        Returns
        -------
        schedule : ndarray, shape (8,)
            [t_a, T, Kbar_a, Kbar_b, k_a, k_b, F_a, F_b].
        gamma_a, gamma_b : ndarray, shape (N,)
            The damping before and after (the same array when it does not change).
        """
        a = params if self.start is None else self.start
        if a.N != params.N:
            raise ValueError(f"a ramp cannot change N (from {a.N} to {params.N})")
        t_a = {None: self.t_a, "start": math.inf, "end": -math.inf}[hold]
        sched = np.array([t_a, self.T, a.Kbar, params.Kbar, a.k, params.k, a.F, params.F], dtype=float)
        gamma_a, gamma_b = np.ascontiguousarray(a.gamma, float), np.ascontiguousarray(params.gamma, float)
        return sched, gamma_a, (gamma_a if np.array_equal(gamma_a, gamma_b) else gamma_b)

    def name(self) -> str:
        """A suffix for the model's name (names key checkpoints, so they must differ).

        Returns
        -------
        str
            Empty for a constant schedule.
        """
        if self.constant:
            return ""
        return f" (ramp from {self.start!r} over [{self.t_a:.17g}, {self.end:.17g}])"

    def cuts(self, t0: float, t1: float) -> tuple:
        """The ramp's ends inside (t0, t1): where a run cuts its segments, so no step crosses a switch.

        Parameters
        ----------
        t0, t1 : float

        Returns
        -------
        tuple of float
        """
        return tuple(c for c in (self.t_a, self.end) if t0 < c < t1 and math.isfinite(c))


CONSTANT = Schedule()


@dataclass(frozen=True)
class Model:
    """A model as data: what the integrators need to integrate it and average its powers.

    Attributes
    ----------
    name : str
        Names the model in results and keys its checkpoints.
    params : Params
        The parameters (those reached after a ramp of ``schedule``).
    n_state : int
        Number of dynamical states, whose stages the compiled DOP853 stores (accumulators follow them).
    kernel : numba function
        ``kernel(tau, y, ydot, args)`` filling ydot in place; in a phase with extra states (``extra(phase) > 0``)
        it also fills what follows the n_state dynamical derivatives, by the length of ydot (``quadrature``): with
        ydot of length n_state, the dynamics alone.
    make_args : callable
        ``make_args(phase) -> args``, the kernel's argument tuple on a segment of that :class:`Phase`.
    extra : callable
        ``extra(phase) -> int``: the extra (accumulator) states in that phase, whose derivatives depend on tau and
        y[:n_state] only (the compiled DOP853 never stores their stages).
    phases, velocities : callable
        Map a state array (..., n_state) to the N phases / velocities theta_n, theta_n'.
    initial : callable
        ``initial(spec) -> y0`` of shape (n_state,), for 'rest', 'corotating', a full state [theta, theta'] of
        shape (2N,) or the model's own state.
    compiled : str
        Key of the model's compiled stepper loops (:data:`hmfreduced.solve._compiled.STEPPERS`): the loops are
        specialised to the kernel so that numba's on-disk cache serves them across processes.
    threaded : bool
        ``kernel`` runs on numba's threads; the compiled steppers then thread their loops too.
    schedule : Schedule
        How the parameters move in time (constant by default).
    n_err : int or None
        States in the integrators' error norm (None: n_state).
    quadrature : callable or None
        ``quadrature(phase) -> (n_q, spec)`` or None: the phase's extra states are extra(phase) / n_q blocks of n_q,
        block j the integral of g_j(tau) Q(tau, y[:n_state]), where Q is what the kernel writes after the n_state
        dynamical derivatives when its ydot has length n_state + n_q, and the weights g_j(tau) are
        :func:`hmfreduced.model.kernels.quadrature_weights` of ``spec`` (an averaging window's two tapers). The
        compiled DOP853 then stores Q per stage instead of the 2 n_q tapered derivatives. None (the default, and
        for a phase without extra states): one block of weight 1, Q the extra states' derivative itself. With a
        ydot of length n_state + extra(phase) every kernel writes the extra states' whole derivative (CVODE, RK4).
    """

    name: str
    params: Params
    n_state: int
    kernel: Callable
    make_args: Callable
    extra: Callable
    phases: Callable
    velocities: Callable
    initial: Callable
    compiled: str
    threaded: bool = False
    schedule: Schedule = CONSTANT
    n_err: int | None = None
    quadrature: Callable | None = None

    def rhs(self, phase: Phase = WINDOW_OFF):
        """A Python callable of the kernel in ``phase`` (for solvers that call back into Python).

        Parameters
        ----------
        phase : Phase

        Returns
        -------
        callable
            ``f(tau, y, ydot)`` filling ydot in place.
        """
        kernel, args = self.kernel, self.make_args(phase)

        def f(tau, y, ydot):
            kernel(tau, y, ydot, args)
        return f
