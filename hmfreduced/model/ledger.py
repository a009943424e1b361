"""The energy ledger: the models' energies and the cumulative work of each named force on each oscillator.

The full model, Eqs. (4)/(5) (mot1)/(motn), derives from

    E = sum_n theta_n'^2/2 + k sum_{i<j} (1 - cos(theta_i - theta_j))
      = sum_n theta_n'^2/2 + Kbar (1 - R cos(theta_1 - Theta)) + (N - 1) Kbar (1 - R^2)/2,

with R exp(i Theta) of Eq. (3) (Z): the pair energy of oscillator 1 with the Omega-set plus the Omega-set's internal
energy, O(N) (derivations/ringdown.py, step "energy"). Then exactly dE/dtau = sum_n P_n^Gamma + P_1^F with
P_n^Gamma = -gamma_n theta_n'^2, P_1^F = F(tau) sin(tau - theta_1) theta_1'. The reduced model (13)-(15)
(m1a)/(mna)/(mea) conserves, without friction and force,

    E_red = theta_1'^2/2 + (N-1) Theta'^2/2 + Kbar (1 - cos(theta_1 - Theta)) + sum_n (eps_n'^2 + Kbar eps_n^2)/2,

and its per-oscillator terms (n >= 2: Theta'^2/2 + eps_n'^2/2 is oscillator n's kinetic energy) are
P_n^Omega = -Kbar eps_n eps_n', P_n^F = k sin(theta_1 - Theta) Theta' and
P_n^Gamma = -<gamma> Theta'^2 - gamma_n eps_n'^2 - (gamma_n - <gamma>) Theta' eps_n'; they sum to dE_red/dtau exactly.

The cumulative work W_n^X(tau) = int_{t0}^{tau} P_n^X of each named term on each oscillator is integrated as 3N
extra states beside the dynamics (no dense storage is needed): :func:`model` wraps a full or reduced model's kernel.
"""

from __future__ import annotations

import numba
import numpy as np

from ..params import Params
from . import full, reduced
from .contract import CONSTANT, Model, Schedule
from .kernels import blend, full_rhs_block, mean_field, ramped
from .sincos import sincos

__all__ = ["potential", "energy", "reduced_energy", "model", "LEDGER_KINDS"]

#: the ledger's blocks of N cumulative works, in state order
LEDGER_KINDS = ("Omega", "Gamma", "F")


def potential(theta, Kbar: float) -> np.ndarray:
    """V = k sum_{i<j}(1 - cos(theta_i - theta_j)) in O(N).

    Parameters
    ----------
    theta : array_like, shape (..., N)
        Phases, index 0 = oscillator 1.
    Kbar : float

    Returns
    -------
    ndarray, shape (...)
        Kbar (1 - R cos(theta_1 - Theta)) + (N-1) Kbar (1 - R^2)/2.
    """
    theta = np.asarray(theta, dtype=float)
    N = theta.shape[-1]
    C = np.cos(theta[..., 1:]).mean(axis=-1)
    S = np.sin(theta[..., 1:]).mean(axis=-1)
    th1 = theta[..., 0]
    R_cos = C * np.cos(th1) + S * np.sin(th1)
    one_minus_R2 = 1.0 - (C * C + S * S)
    return Kbar * (1.0 - R_cos) + (N - 1) * Kbar * one_minus_R2 / 2


def energy(theta, dtheta, Kbar: float) -> dict:
    """Energy of the full model (module docstring).

    Parameters
    ----------
    theta, dtheta : array_like, shape (..., N)
    Kbar : float

    Returns
    -------
    dict
        'E' (total), 'E1' (theta_1'^2/2), 'E_Omega' (sum_{n>=2} theta_n'^2/2), 'V' (:func:`potential`).
    """
    dtheta = np.asarray(dtheta, dtype=float)
    E1 = dtheta[..., 0] ** 2 / 2
    EO = (dtheta[..., 1:] ** 2).sum(axis=-1) / 2
    V = potential(theta, Kbar)
    return {"E": E1 + EO + V, "E1": E1, "E_Omega": EO, "V": V}


def reduced_energy(y, N: int, Kbar: float) -> dict:
    """Conserved energy E_red of the reduced model (module docstring).

    Parameters
    ----------
    y : array_like, shape (..., 2N + 2)
        Reduced states [theta_1, Theta, eps_2..eps_N, and their velocities].
    N : int
    Kbar : float

    Returns
    -------
    dict
        'E', 'E1', 'E_Omega', 'V' as :func:`energy`.
    """
    y = np.asarray(y, dtype=float)
    M = N + 1
    th1, Th, eps = y[..., 0], y[..., 1], y[..., 2:M]
    v1, V, deps = y[..., M], y[..., M + 1], y[..., M + 2:2 * M]
    E1 = v1**2 / 2
    EO = (N - 1) * V**2 / 2 + (deps**2).sum(axis=-1) / 2
    Vp = Kbar * (1 - np.cos(th1 - Th)) + Kbar * (eps**2).sum(axis=-1) / 2
    return {"E": E1 + EO + Vp, "E1": E1, "E_Omega": EO, "V": Vp}


# ------------------------------------------------------------------------------ ledger kernels
@numba.njit(cache=True)
def full_kernel(tau, y, ydot, args):
    """The full model's right-hand side and, when ydot holds them (length >= 5N), the powers of its three named terms
    into ydot[2N:5N]: one pass (:func:`hmfreduced.model.kernels.full_rhs_block`). args = (the full kernel's args,)."""
    gamma_a, gamma_b, gamma_t, sched, work = args[0][:5]
    N = gamma_a.shape[0]
    _, gamma, Kbar, k, F = ramped(tau, sched, gamma_a, gamma_b, gamma_t)
    theta, p = y[:N], y[N:2 * N]
    C, S = mean_field(theta, work[0], work[1])
    qd = ydot[2 * N:5 * N] if ydot.shape[0] >= 5 * N else ydot[2 * N:2 * N]
    full_rhs_block(tau, theta, p, gamma, Kbar, k, F, C, S, work[0], work[1], ydot, qd, 0.0, 0.0, 0, N)


@numba.njit(cache=True)
def reduced_kernel(tau, y, ydot, args):
    """The reduced model's kernel, then (when ydot holds them) its per-oscillator powers (module docstring) into
    ydot[2N+2:5N+2]."""
    dyn, gamma_a, gamma_b, gamma_t, sched, gmean_ab = args
    reduced.kernel(tau, y, ydot, dyn)
    s, gamma, Kbar, k, F = ramped(tau, sched, gamma_a, gamma_b, gamma_t)
    gmean = blend(gmean_ab[0], gmean_ab[1], s)
    N = gamma.shape[0]
    M = N + 1
    o = 2 * M
    if ydot.shape[0] < o + 3 * N:
        return
    th1, Th, v1, V = y[0], y[1], y[M], y[M + 1]
    ydot[o] = Kbar * sincos(Th - th1)[0] * v1
    ydot[o + N] = -gamma[0] * v1 * v1
    ydot[o + 2 * N] = F * sincos(tau - th1)[0] * v1
    pF = k * sincos(th1 - Th)[0] * V
    e, de, g = y[2:M], y[M + 2:2 * M], gamma[1:N]
    wO, wG, wF = ydot[o + 1:o + N], ydot[o + N + 1:o + 2 * N], ydot[o + 2 * N + 1:o + 3 * N]
    for i in range(N - 1):
        wO[i] = -Kbar * e[i] * de[i]
        wG[i] = -gmean * V * V - g[i] * de[i] * de[i] - (g[i] - gmean) * V * de[i]
        wF[i] = pF


def model(params: Params, which: str = "full", *, schedule: Schedule = CONSTANT) -> Model:
    """A model plus its 3N cumulative works W_n^Omega, W_n^Gamma, W_n^F (extra states, in :data:`LEDGER_KINDS`).

    Parameters
    ----------
    params : Params
    which : {'full', 'reduced'}
        The full model Eqs. (4)/(5) or the reduced two-body model Eqs. (13)-(15).
    schedule : Schedule
        Parameters moving in time (the ring-down's switched-off force).

    Returns
    -------
    Model
        Its extra states (in every phase) are the cumulative works, from 0 at the run's start.
    """
    N = params.N
    if which == "full":
        base = full.model(params, threaded=False, schedule=schedule)
        kern = full_kernel
    elif which == "reduced":
        base = reduced.model(params, "two-body", schedule=schedule)
        kern = reduced_kernel
    else:
        raise ValueError(f"which must be 'full' or 'reduced', got {which!r}")
    start = params if schedule.start is None else schedule.start
    gmean_ab = np.array([start.gamma_mean, params.gamma_mean])

    def make_args(phase):
        if which == "full":
            return (base.make_args(phase),)
        sched, gamma_a, gamma_b = schedule.arrays(params, phase.hold)
        return (base.make_args(phase), gamma_a, gamma_b, np.empty(N), sched, gmean_ab)

    return Model(name=base.name + " with ledger", params=params, n_state=base.n_state, kernel=kern,
                 make_args=make_args, extra=lambda phase: 3 * N, phases=base.phases,
                 velocities=base.velocities, initial=base.initial, compiled=f"ledger_{which}", schedule=schedule)
