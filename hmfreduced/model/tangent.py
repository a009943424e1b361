"""Compiled pieces of the tangent (variational) equations of the full model: block functions and loop bodies.

The full model, Eqs. (4)/(5) (mot1)/(motn), in the state y = (theta, p), p = theta', has the Jacobian-vector product
v' = J(tau, y) v, v = (dtheta, dp), in O(N) through the mean field C + i S = R exp(i Theta) of Eq. (3) (Z):

    dC = -(1/(N-1)) sum_{m>=2} sin theta_m dtheta_m,    dS = (1/(N-1)) sum_{m>=2} cos theta_m dtheta_m,

    dtheta_n' = dp_n
    dp_n'     = Kbar [dS cos theta_n - dC sin theta_n - (S sin theta_n + C cos theta_n) dtheta_n] - gamma_n dp_n
                + { -F cos(tau - theta_1) dtheta_1                          (n = 1)
                  {  k cos(theta_1 - theta_n) (dtheta_1 - dtheta_n)         (n >= 2),

with S sin theta_n + C cos theta_n = R cos(Theta - theta_n) and cos(theta_1 - theta_n) = cos theta_1 cos theta_n +
sin theta_1 sin theta_n. Every sine and cosine is the state's own (computed once per evaluation by the mean field of
:mod:`hmfreduced.model.kernels`): a tangent vector costs two sums and a few multiplications per oscillator, no
transcendental function.

Extended state (the layout of :mod:`hmfreduced.model.variational`): [theta, p, v_1, ..., v_n_vec] (length
2N (n_vec + 1)), each v_j of length 2N, then the averaging window's accumulators of the state, if any, at offset
2N (n_vec + 1).

Threads: the tangent vectors' mean-field sums are cut into the same fixed blocks of
:data:`~hmfreduced.model.parallel.MEAN_FIELD_BLOCK` oscillators as the state's, each summed in index order and the
block sums added in block order (:func:`tangent_totals`), so that the threaded kernel (these bodies on numba's
threads, drivers generated into :mod:`hmfreduced.model._threaded`) is bitwise the serial one. A body ``body(b,
args)`` computes block b; for the tangent bodies b counts (vector, block) pairs, vector-major. The state's own part
is the full model's block, :func:`hmfreduced.model.kernels.full_rhs_body`, with the window's outputs after the
tangent vectors.
"""

from __future__ import annotations

import numba
import numpy as np

from .parallel import MEAN_FIELD_BLOCK, block_bounds

__all__ = ["tangent_sums_body", "tangent_block_sums", "tangent_totals", "tangent_block", "tangent_body"]


@numba.njit(cache=True)
def tangent_sums_body(b, args):
    """Pair b = j nm + m: vector j's sums over mean-field block m, (-sum sin theta dtheta, sum cos theta dtheta).

    args = (sn, cn, y, part, nm): sines and cosines of the phases, the extended state, part[b] receives the pair.

    Parameters
    ----------
    b : int
        The pair j nm + m (vector j, mean-field block m of the Omega-set).
    args : tuple
        (sn, cn, y, part, nm): sn, cn, shape (N,), sin and cos of the phases; y the extended state (module
        docstring); part, shape (n_vec nm, 2), receives (-sum sin theta dtheta, sum cos theta dtheta) in part[b];
        nm the number of mean-field blocks.
    """
    sn, cn, y, part, nm = args
    N = sn.shape[0]
    j = b // nm
    lo, hi = block_bounds(b - j * nm, MEAN_FIELD_BLOCK, 1, N)
    part[b, 0], part[b, 1] = tangent_block_sums(sn, cn, y, 2 * N * (j + 1), lo, hi)


@numba.njit(cache=True)
def tangent_block_sums(sn, cn, y, off, lo, hi):
    """(-sum sin theta_m dtheta_m, sum cos theta_m dtheta_m) over m in [lo, hi), in index order, of the tangent
    vector at y[off:] (the serial kernel calls it per block directly, the threaded one through
    :func:`tangent_sums_body`).

    Parameters
    ----------
    sn, cn : ndarray, shape (N,)
        sin and cos of the phases.
    y : ndarray
        The extended state.
    off : int
        Where the tangent vector starts in y.
    lo, hi : int
        The block of oscillators.

    Returns
    -------
    c, s : float
    """
    c = 0.0
    s = 0.0
    for m in range(lo, hi):
        c -= sn[m] * y[off + m]
        s += cn[m] * y[off + m]
    return c, s


@numba.njit(cache=True)
def tangent_totals(part, n_vec, nm, N):
    """dC, dS (shape (n_vec,)) of every tangent vector from the block sums of :func:`tangent_sums_body`, in block
    order.

    Parameters
    ----------
    part : ndarray, shape (n_vec nm, 2)
        The block sums, vector-major.
    n_vec : int
        Number of tangent vectors.
    nm : int
        Number of mean-field blocks per vector.
    N : int
        Number of oscillators (the sums are divided by N - 1).

    Returns
    -------
    dC, dS : ndarray, shape (n_vec,)
        The variations of C and S of Eq. (3) (Z) along each tangent vector.
    """
    dC = np.empty(n_vec)
    dS = np.empty(n_vec)
    for j in range(n_vec):
        c = 0.0
        s = 0.0
        for m in range(nm):
            c += part[j * nm + m, 0]
            s += part[j * nm + m, 1]
        dC[j] = c / (N - 1)
        dS[j] = s / (N - 1)
    return dC, dS


@numba.njit(cache=True)
def tangent_block(gamma, Kbar, k, Fc1, C, S, dC, dS, sn, cn, v, vdot, lo, hi):
    """vdot = J v over oscillators [lo, hi) (module docstring); Fc1 = F cos(tau - theta_1); v, vdot of length 2N.

    J is the Jacobian of Eqs. (4)/(5) (mot1)/(motn).

    Parameters
    ----------
    gamma : ndarray, shape (N,)
        The damping.
    Kbar, k : float
        Coupling to the Omega-set and to oscillator 1.
    Fc1 : float
        F cos(tau - theta_1).
    C, S : float
        The state's mean field, Eq. (3) (Z).
    dC, dS : float
        The tangent vector's variations of C and S (:func:`tangent_totals`).
    sn, cn : ndarray, shape (N,)
        sin and cos of the phases.
    v : ndarray, shape (2N,)
        The tangent vector (dtheta, dp).
    vdot : ndarray, shape (2N,)
        Receives J v at the entries [lo, hi) and [N + lo, N + hi).
    lo, hi : int
        The block of oscillators [lo, hi).
    """
    N = gamma.shape[0]
    for n in range(lo, hi):
        vdot[n] = v[N + n]
        vdot[N + n] = Kbar * ((dS * cn[n] - dC * sn[n]) - (S * sn[n] + C * cn[n]) * v[n]) - gamma[n] * v[N + n]
    if lo == 0:
        vdot[N] -= Fc1 * v[0]
    s1 = sn[0]
    c1 = cn[0]
    d1 = v[0]
    for n in range(max(lo, 1), hi):
        vdot[N + n] += k * (c1 * cn[n] + s1 * sn[n]) * (d1 - v[n])


@numba.njit(cache=True)
def tangent_body(b, args):
    """Pair b = j nb + i: J v_j over element block i. args = (gamma, Kbar, k, Fc1, C, S, dC, dS, sn, cn, y, ydot, nb,
    block).

    Parameters
    ----------
    b : int
        The pair j nb + i (vector j, block i of ``block`` oscillators).
    args : tuple
        (gamma, Kbar, k, Fc1, C, S, dC, dS, sn, cn, y, ydot, nb, block): those of :func:`tangent_block` with dC, dS of
        shape (n_vec,) (:func:`tangent_totals`), the extended state y and its derivative ydot in place of v and vdot,
        the number of blocks per vector and the block length.
    """
    gamma, Kbar, k, Fc1, C, S, dC, dS, sn, cn, y, ydot, nb, block = args
    N = gamma.shape[0]
    j = b // nb
    lo, hi = block_bounds(b - j * nb, block, 0, N)
    off = 2 * N * (j + 1)
    tangent_block(gamma, Kbar, k, Fc1, C, S, dC[j], dS[j], sn, cn, y[off:off + 2 * N], ydot[off:off + 2 * N], lo, hi)
