"""The element-wise pieces of a DOP853 step, block by block (used serially and by the threaded drivers).

Each piece is a loop body ``body(b, args)`` over the components of block b, run serially or by the generated drivers
of :mod:`hmfreduced.solve._threaded` (blocks handed out dynamically, :mod:`hmfreduced.model.parallel`); the arithmetic
is the generated, unrolled tableau of :mod:`hmfreduced.solve._tableau`. Element-wise, so threaded and serial steps
are bitwise equal; the error norm's sums are cut into the same fixed blocks in both paths and added in block order.
The coefficients are the Dormand-Prince 8(5,3) tables of Hairer, Norsett & Wanner (Solving ODEs I, Sect. II.10) as
scipy ships them.
"""

from __future__ import annotations

import numba
import numpy as np

# scipy's tables of Hairer's DOP853 coefficients: scipy has no public name for them (its solve_ivp uses them
# through this module); a test integrates problems with exact solutions to the method's order, which would fail
# on a wrong table.
from scipy.integrate._ivp import dop853_coefficients as _c

from ..model.parallel import BLOCK, block_bounds, n_blocks
from ._tableau import (
    N_NARROW,
    N_WIDE,
    NARROW,
    QUAD_STAGES,
    WIDE,
    dense_coefficients,
    quadrature,
    solution_and_error,
    stage_argument,
)

__all__ = ["N_STAGES", "N_STAGES_EXTENDED", "B", "C", "BLOCK", "N_WIDE", "N_NARROW", "WIDE", "NARROW", "QUAD_STAGES",
           "FSAL_ROW", "nb", "stage_body", "solution_body", "dense_body", "accept_body", "stage_block", "solution_block",
           "accept_block", "quadrature_step_weights"]

N_STAGES = _c.N_STAGES                      # 12
N_STAGES_EXTENDED = _c.N_STAGES_EXTENDED    # 16
B = np.ascontiguousarray(_c.B, dtype=np.float64)
C = np.ascontiguousarray(_c.C, dtype=np.float64)
#: the FSAL stage's row in Kw (the next step's stage 0, row 0)
FSAL_ROW = int(WIDE[N_STAGES])


@numba.njit(cache=True)
def nb(n):
    """Blocks of :data:`BLOCK` components that cover n components.

    Parameters
    ----------
    n : int
        Number of components.

    Returns
    -------
    int
        ceil(n / BLOCK).
    """
    return n_blocks(n, BLOCK)


@numba.njit(cache=True)
def stage_body(b, args):
    """Block b of stage s's argument ystage = y + hh sum_j a_sj k_j. args = (s, hh, y, Kw, Kd, ystage, n_dyn).

    Parameters
    ----------
    b : int
        The block of :data:`BLOCK` components of the n_dyn dynamical ones.
    args : tuple
        (s, hh, y, Kw, Kd, ystage, n_dyn): the stage (int), the step size, the state, the two stage arrays
        (:class:`hmfreduced.solve.steppers.Dop853Work`), ystage (receives the argument) and the number of
        dynamical components.
    """
    s, hh, y, Kw, Kd, ystage, n_dyn = args
    stage_block(b, s, hh, y, Kw, Kd, ystage, n_dyn)


@numba.njit(cache=True)
def stage_block(b, s, hh, y, Kw, Kd, ystage, n_dyn):
    """:func:`stage_body` with its arguments spelled out (the serial steps call it directly: an argument tuple per
    block costs ~0.1 us, a tenth of a small system's kernel call)."""
    lo, hi = block_bounds(b, BLOCK, 0, n_dyn)
    stage_argument(s, hh, y, Kw, Kd, ystage, lo, hi)


@numba.njit(cache=True)
def solution_body(b, args):
    """Block b of the 8th-order solution ynew and of the error sums, into part[b].
    args = (hh, y, Kw, Kd, ynew, rtol, atol, n_err, n_dyn, part).

    Parameters
    ----------
    b : int
        The block of :data:`BLOCK` components of the n_dyn dynamical ones.
    args : tuple
        (hh, y, Kw, Kd, ynew, rtol, atol, n_err, n_dyn, part): the step size, the state, the stage arrays, ynew
        (receives the solution), the tolerances, the number of leading components in the error norm, the number of
        dynamical components, and part, shape (blocks, 2), whose row b receives the block's sums of the squared
        scaled 5th- and 3rd-order error estimates.
    """
    hh, y, Kw, Kd, ynew, rtol, atol, n_err, n_dyn, part = args
    solution_block(b, hh, y, Kw, Kd, ynew, rtol, atol, n_err, n_dyn, part)


@numba.njit(cache=True)
def solution_block(b, hh, y, Kw, Kd, ynew, rtol, atol, n_err, n_dyn, part):
    """:func:`solution_body` with its arguments spelled out (the serial steps call it directly)."""
    lo, hi = block_bounds(b, BLOCK, 0, n_dyn)
    e5, e3 = solution_and_error(hh, y, Kw, Kd, ynew, rtol, atol, lo, hi, n_err)
    part[b, 0] = e5
    part[b, 1] = e3


@numba.njit(cache=True)
def dense_body(b, args):
    """Block b of the dense output's coefficients F. args = (hh, y, ynew, Kw, Kd, F, n_out).

    Parameters
    ----------
    b : int
        The block of :data:`BLOCK` components of the n_out sampled ones.
    args : tuple
        (hh, y, ynew, Kw, Kd, F, n_out): the step size, the states at the step's start and end, the stage arrays
        (with the three extra stages), F, shape (7, n_out), which receives the 7th-order interpolant's
        coefficients, and the number of sampled components.
    """
    hh, y, ynew, Kw, Kd, F, n_out = args
    lo, hi = block_bounds(b, BLOCK, 0, n_out)
    dense_coefficients(hh, y, ynew, Kw, Kd, F, lo, hi)


@numba.njit(cache=True)
def quadrature_step_weights(hh, g, wq):
    """wq[k, jj] = hh b_j g_k(t_j) for the quadrature's stages j = QUAD_STAGES[jj] (g: the weights per Kw row).

    Parameters
    ----------
    hh : float
        The step size.
    g : ndarray, shape (m, N_WIDE)
        The quadrature's weights at each Kw row's time.
    wq : ndarray, shape (m, len(QUAD_STAGES))
        Receives the step's weights.
    """
    for k in range(wq.shape[0]):
        for jj in range(QUAD_STAGES.shape[0]):
            j = QUAD_STAGES[jj]
            wq[k, jj] = hh * B[j] * g[k, WIDE[j]]


@numba.njit(cache=True)
def accept_body(b, args):
    """Block b of an accepted step: dynamical blocks (b < nd) y <- ynew, then the quadrature's blocks, the extra states
    y[n_dyn:] += the step's weighted sum of Q; in both, the FSAL stage becomes stage 0. args = (y, ynew, Kw, wq,
    n_dyn, nd).

    Parameters
    ----------
    b : int
        The block: b < nd a block of the dynamical components, else block b - nd of the quadrature's integrands.
    args : tuple
        (y, ynew, Kw, wq, n_dyn, nd): the state (updated in place), the step's solution, the wide stage array, the
        step's quadrature weights (:func:`quadrature_step_weights`), the number of dynamical components and of
        their blocks.
    """
    y, ynew, Kw, wq, n_dyn, nd = args
    accept_block(b, y, ynew, Kw, wq, n_dyn, nd)


@numba.njit(cache=True)
def accept_block(b, y, ynew, Kw, wq, n_dyn, nd):
    """:func:`accept_body` with its arguments spelled out (the serial steps call it directly)."""
    if b < nd:
        lo, hi = block_bounds(b, BLOCK, 0, n_dyn)
        y[lo:hi] = ynew[lo:hi]
        Kw[0, lo:hi] = Kw[FSAL_ROW, lo:hi]
        return
    lo, hi = block_bounds(b - nd, BLOCK, 0, Kw.shape[1] - n_dyn)
    quadrature(wq, Kw, n_dyn, y[n_dyn:], lo, hi)
    Kw[0, n_dyn + lo:n_dyn + hi] = Kw[FSAL_ROW, n_dyn + lo:n_dyn + hi]
