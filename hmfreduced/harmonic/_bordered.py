"""Linear algebra of the harmonic balance's Jacobians: a dense border around many small blocks.

In the second-order reduction every deviation eps_n couples to the others only through the Omega-set's moments
m2 = <eps^2> and C = <(gamma_n - <gamma>) eps_n'> (:func:`hmfreduced.model.reduced.second_order_jac`), so the
harmonic balance's Jacobian, its Hill matrices and the continuation's extended systems all have the form

    A = [[C, R],          C: (c, c) dense "core" (oscillator 1, the mean phase, Omega, a parameter, ...),
         [L, E]]          R: (c, m nh), L: (m nh, c),
    E = blockdiag(B_1, ..., B_m) + 1 (x) [W_1 ... W_m]     (every block row n holds the same W_l in column l),

with m deviations of nh harmonic coefficients each. :class:`Bordered` stores the pieces and solves A x = b by
eliminating the blocks one by one: O(m nh^2 (nh + c) + c^3) operations and O(m nh^2) memory, instead of
O((m nh)^3) and O((m nh)^2) for the dense matrix. Every piece may carry leading batch axes (one system per shift
of a Hill problem), and entries may be complex.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Bordered", "pencil_solve"]


@dataclass(frozen=True)
class Bordered:
    """A = [[C, R], [L, E]], E = blockdiag(B) + 1 (x) W (module docstring); leading axes ``...`` are batches.

    Attributes
    ----------
    C : ndarray, shape (..., c, c)
    R : ndarray, shape (..., c, m, nh)
    L : ndarray, shape (..., m, nh, c)
    B : ndarray, shape (..., m, nh, nh)
    W : ndarray, shape (..., m, nh, nh)
    """

    C: np.ndarray
    R: np.ndarray
    L: np.ndarray
    B: np.ndarray
    W: np.ndarray

    @property
    def sizes(self) -> tuple[int, int, int]:
        """(c, m, nh).

        Returns
        -------
        tuple of int
            c, the core size; m, the number of blocks; nh, the size of each block.
        """
        return self.C.shape[-1], self.B.shape[-3], self.B.shape[-1]

    @property
    def n(self) -> int:
        """Size of the system.

        Returns
        -------
        int
            n = c + m nh, the number of unknowns (and of equations).
        """
        c, m, nh = self.sizes
        return c + m * nh

    def combine(self, *others_and_coefficients) -> Bordered:
        """``self + sum_i a_i X_i`` for pairs (X_i, a_i) of the same structure; ``a_i`` scalars or batch arrays.

        Parameters
        ----------
        *others_and_coefficients : Bordered and array_like, alternating
            X_1, a_1, X_2, a_2, ...: systems of the same sizes and scalar or batch-shaped coefficients (an ``a_i``
            of shape ``s`` multiplies each piece of ``X_i`` as an array of shape ``s`` + the piece's shape).

        Returns
        -------
        Bordered
            The linear combination, piece by piece.
        """
        out = {f: getattr(self, f) for f in _FIELDS}
        for X, a in zip(others_and_coefficients[::2], others_and_coefficients[1::2]):
            a = np.asarray(a)
            for f in _FIELDS:
                v = getattr(X, f)
                out[f] = out[f] + a.reshape(a.shape + (1,) * v.ndim) * v
        return Bordered(**out)

    def extend(self, col_c, col_e, row_c, row_e, corner) -> Bordered:
        """The system bordered by one more unknown and one more equation (a continuation's parameter and its
        arclength condition): column (col_c (c,), col_e (m, nh)), row (row_c (c,), row_e (m, nh)), corner.

        Parameters
        ----------
        col_c : array_like, shape (c,)
            The new column's core entries.
        col_e : array_like, shape (m, nh)
            The new column's block entries.
        row_c : array_like, shape (c,)
            The new row's core entries.
        row_e : array_like, shape (m, nh)
            The new row's block entries.
        corner : float
            The new diagonal entry.

        Returns
        -------
        Bordered
            The system with core size c + 1 and the same blocks B, W (no batch axes).
        """
        C = np.block([[self.C, np.asarray(col_c)[:, None]], [np.asarray(row_c)[None, :], np.array([[corner]])]])
        R = np.concatenate([self.R, np.asarray(row_e)[None]], axis=0)
        L = np.concatenate([self.L, np.asarray(col_e)[:, :, None]], axis=2)
        return Bordered(C, R, L, self.B, self.W)

    def split(self, x):
        """(core part (..., c, k), block part (..., m, nh, k)) of columns x of shape (..., n, k).

        Parameters
        ----------
        x : ndarray, shape (..., n, k)
            Columns ordered as the unknowns: the c core entries, then the m blocks of nh.

        Returns
        -------
        xc : ndarray, shape (..., c, k)
            The core part.
        xe : ndarray, shape (..., m, nh, k)
            The block part.
        """
        c, m, nh = self.sizes
        return x[..., :c, :], x[..., c:, :].reshape(x.shape[:-2] + (m, nh, x.shape[-1]))

    def join(self, xc, xe):
        """Inverse of :meth:`split`: columns of shape (..., n, k).

        Parameters
        ----------
        xc : ndarray, shape (..., c, k)
            The core part.
        xe : ndarray, shape (..., m, nh, k)
            The block part.

        Returns
        -------
        ndarray, shape (..., n, k)
            The core rows followed by the blocks' rows.
        """
        return np.concatenate([xc, xe.reshape(xe.shape[:-3] + (-1, xe.shape[-1]))], axis=-2)

    def _flat(self):
        """R as (..., c, m nh) and the common row W as (..., nh, m nh): the sums over the blocks as one product."""
        c, m, nh = self.sizes
        batch = self.C.shape[:-2]
        return (self.R.reshape(batch + (c, m * nh)),
                np.moveaxis(self.W, -3, -2).reshape(batch + (nh, m * nh)))

    def matvec(self, x):
        """The product with the matrix.

        Parameters
        ----------
        x : ndarray, shape (n,) or (..., n, k)

        Returns
        -------
        ndarray
            A @ x, of the shape of x.
        """
        xx = _columns(x)
        xc, xe = self.split(xx)
        R, W = self._flat()
        flat = xx[..., self.sizes[0]:, :]
        yc = self.C @ xc + R @ flat
        ye = self.B @ xe + (W @ flat)[..., None, :, :] + self.L @ xc[..., None, :, :]
        return _uncolumns(self.join(yc, ye), x)

    def solve(self, b):
        """Solve A x = b by the block elimination (module docstring).

        Parameters
        ----------
        b : ndarray, shape (n,) or (..., n, k)

        Returns
        -------
        ndarray
            x, of the shape of b; LinAlgError if a block or the reduced system is singular.
        """
        R, W = self._flat()
        return _uncolumns(_solve(self.C, self.L, self.B, lambda Z: R @ Z, lambda Z: W @ Z, _columns(b)), b)

    def dense(self) -> np.ndarray:
        """The matrix A, shape (..., n, n) (for tests and small systems).

        Returns
        -------
        ndarray, shape (..., n, n)
            The dense matrix [[C, R], [L, E]].
        """
        c, m, nh = self.sizes
        batch = self.C.shape[:-2]
        row = np.moveaxis(self.W, -3, -2).reshape(batch + (1, nh, m * nh))
        E = np.broadcast_to(row, batch + (m, nh, m * nh)).copy()
        E = E.reshape(batch + (m * nh, m * nh))
        for i in range(m):
            E[..., i * nh:(i + 1) * nh, i * nh:(i + 1) * nh] += self.B[..., i, :, :]
        top = np.concatenate([self.C, self.R.reshape(batch + (c, m * nh))], axis=-1)
        bottom = np.concatenate([self.L.reshape(batch + (m * nh, c)), E], axis=-1)
        return np.concatenate([top, bottom], axis=-2)


_FIELDS = ("C", "R", "L", "B", "W")


def pencil_solve(M0: Bordered, M1: Bordered, shifts, b, *, quadratic: bool = True):
    """Solve a batch of shifted systems in the block structure.

    Parameters
    ----------
    M0, M1 : Bordered
        Of the same structure, no batch axes.
    shifts : array_like, shape (s,)
    b : ndarray, shape (s, n, k)
    quadratic : bool
        Include s_j^2 I (Hill's quadratic problem) or not (a linear pencil).

    Returns
    -------
    ndarray, shape (s, n, k)
        x_j with (M0 + s_j M1 [+ s_j^2 I]) x_j = b_j: one structured solve per shift, without forming the shifted
        border R and common row W.
    """
    s = np.asarray(shifts)
    col = s[:, None, None]
    blk = s[:, None, None, None]
    C = M0.C + col * M1.C
    B = M0.B + blk * M1.B
    if quadratic:
        C = C + (col * col) * np.eye(C.shape[-1])
        B = B + (blk * blk) * np.eye(B.shape[-1])
    L = M0.L + blk * M1.L
    (R0, W0), (R1, W1) = M0._flat(), M1._flat()
    return _solve(C, L, B, lambda Z: R0 @ Z + col * (R1 @ Z), lambda Z: W0 @ Z + col * (W1 @ Z), b)


def _solve(C, L, B, Rprod, Wprod, bb):
    """The elimination of :meth:`Bordered.solve`; Rprod(Z), Wprod(Z) give R @ Z and W @ Z for Z of shape
    (..., m nh, k)."""
    c = C.shape[-1]
    m, nh = B.shape[-3], B.shape[-1]
    if m == 0:
        return np.linalg.solve(C, bb)
    k = bb.shape[-1]
    bc, be = bb[..., :c, :], bb[..., c:, :].reshape(bb.shape[:-2] + (m, nh, k))
    # B_l^{-1} [b_l | L_l | I]: the blocks' inverses once, then products (cheaper than a solve with k + c + nh
    # right-hand sides; the blocks are small and, away from their own eigenvalues, well conditioned)
    Binv = np.linalg.inv(B)
    Z = np.concatenate([Binv @ be, Binv @ L, Binv], axis=-1)
    Zf = Z.reshape(Z.shape[:-3] + (m * nh, Z.shape[-1]))
    gb, GL, S = np.split(Wprod(Zf), [k, k + c], axis=-1)          # sum_l W_l B_l^{-1} [b_l | L_l | I]
    hb, HA, K = np.split(Rprod(Zf), [k, k + c], axis=-1)          # sum_l R_l B_l^{-1} [b_l | L_l | I]
    # y = sum_l W_l x_l solves (I + S) y = gb - GL x_c
    Yb, YL = np.split(np.linalg.solve(np.eye(nh) + S, np.concatenate([gb, GL], axis=-1)), [k], axis=-1)
    xc = np.linalg.solve(C - HA + K @ YL, bc - hb + K @ Yb)
    y = Yb - YL @ xc
    Zb, ZL, ZI = Z[..., :k], Z[..., k:k + c], Z[..., k + c:]
    xe = Zb - ZL @ xc[..., None, :, :] - ZI @ y[..., None, :, :]
    return np.concatenate([xc, xe.reshape(xe.shape[:-3] + (m * nh, k))], axis=-2)


def _columns(x):
    x = np.asarray(x)
    return x[:, None] if x.ndim == 1 else x


def _uncolumns(y, x):
    return y[..., 0] if np.asarray(x).ndim == 1 else y
