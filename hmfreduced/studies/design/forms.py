"""The closed-form rates of a damping profile with their exact gradients (regimes 1b and 2), and regime 1a's.

In regimes 1b and 2 every rate of an Omega-set oscillator is a function of its own damping and of Omega-set means,

    w_n^X = f_X(gamma_n; gamma_1, <gamma>, M_0, M_1),   M_j = <gamma_n^j / D_n>,   D_n = (Kd - 1)^2 + gamma_n^2,

Kd = Kbar in 1b and Kbar + k in 2: Eqs. (37)/(38) (w1b1)/(w1b) and (39)/(40) (w21)/(w2) as printed (``source=
"paper"``, <gamma> only) or the second-order reduction (``source="second-order"``: the effective damping
gamma_R + i gamma_I = <chi gamma>/<chi> built on M_0, M_1; docs/findings.md Sect. 8). The generated functions of
:mod:`hmfreduced._generated.design` (derivations/design.py) return each form with its partial derivatives with
respect to gamma_n, gamma_1, <gamma>, M_0 and M_1; here they are assembled by the chain rule.

A profile is a list of damping *values* g_j with *weights* c_j: c_j Omega-set oscillators share the value g_j
(sum_j c_j = N - 1). The damping vector itself is the case c_j = 1; a profile of a few levels with their counts
is what the optimiser works on (:mod:`.optimise`), and with weights relaxed to real numbers, a mixture of levels.
Means are weighted, <gamma> = sum_j c_j g_j / (N - 1), M_0 = sum_j c_j / D_j / (N - 1), ..., linear in the weights,
and so are their derivatives: d<gamma>/dg_j = c_j/(N-1), dM_0/dg_j = -2 c_j g_j/((N-1) D_j^2), dM_1/dg_j =
c_j ((Kd-1)^2 - g_j^2)/((N-1) D_j^2); d<gamma>/dc_j = g_j/(N-1), dM_0/dc_j = 1/((N-1) D_j), dM_1/dc_j = g_j/((N-1)
D_j). A profile's *point* is z = (gamma_1, g_1..g_J, c_1..c_J); gradients are with respect to it. Values may
carry leading batch axes (many profiles at once, values only: the random draws and the uniform grid of the
baselines); gradients are formed for one profile.

Regime 1a (:class:`Forms1a`): Eqs. (35)/(36) (w1a1)/(w1a) are linear in the damping (w_n^Gamma = -gamma_n,
w_1^F = Gamma, ...), with constant gradients.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from ..._generated import design as _gen
from ...params import Params

__all__ = ["Stats", "Vec", "Num", "Forms", "Forms1a", "forms", "RATE_NAMES"]

#: the Omega-set's rates and oscillator 1's, as the forms return them
RATE_NAMES = ("wn_Omega", "wn_Gamma", "wn_F", "w1_Omega", "w1_Gamma", "w1_F")


class Stats:
    """A profile's values and weights and the Omega-set means its rates depend on, with their derivatives.

    Parameters
    ----------
    gamma1 : float or ndarray, shape (...)
        Oscillator 1's damping.
    g, w : ndarray, shape (..., J)
        The profile's values and their weights (how many oscillators share each value; sum_j w_j = N - 1 on a
        feasible profile, and the means divide by N - 1 itself, so that they are linear in the weights).
    a2 : float
        (Kd - 1)^2 of the moments' D_j.
    m : int
        N - 1.

    Gradients are with respect to the profile's point (gamma_1, g_1..g_J, w_1..w_J), length 1 + 2J.
    """

    __slots__ = ("gamma1", "g", "w", "m", "mean", "M0", "M1", "grads", "batched")

    def __init__(self, gamma1, g: np.ndarray, w: np.ndarray, a2: float, m: int):
        self.g, self.w, self.m = g, w, float(m)
        D = a2 + g * g
        self.gamma1 = gamma1
        self.mean = (w * g).sum(axis=-1) / self.m
        self.M0 = (w / D).sum(axis=-1) / self.m
        self.M1 = (w * g / D).sum(axis=-1) / self.m
        self.batched = g.ndim > 1
        # d<gamma>, dM_0, dM_1 with respect to (g_j, w_j) (one profile only)
        self.grads = None if self.batched else np.stack([
            np.concatenate([w, g]), np.concatenate([-2.0 * w * g / D**2, 1.0 / D]),
            np.concatenate([w * (a2 - g * g) / D**2, g / D])]) / self.m

    @property
    def J(self) -> int:
        """The number of the profile's values.

        Returns
        -------
        int
        """
        return self.g.shape[-1]

    def _num(self, v, grad_g1, grad_rest) -> Num:
        return Num(v, None if self.batched else np.concatenate([[grad_g1], grad_rest]))

    def mean_num(self) -> Num:
        """<gamma> with its gradient.

        Returns
        -------
        Num
            The weighted mean sum_j w_j g_j / (N - 1), with its gradient over the point (None when batched).
        """
        return self._num(self.mean, 0.0, None if self.batched else self.grads[0])

    def var_num(self) -> Num:
        """The variance sigma_gamma^2 over the Omega-set, sum_j w_j (g_j - <gamma>)^2 / (N - 1), with its gradient.

        Returns
        -------
        Num
            The variance, with its gradient over the point (None when batched).
        """
        dev = self.g - np.expand_dims(self.mean, -1)
        var = (self.w * dev**2).sum(axis=-1) / self.m
        if self.batched:
            return Num(var, None)
        s1 = float(self.w @ dev) / self.m  # zero on a feasible profile; kept, so that the gradient is exact anywhere
        dg = 2.0 * self.w * (dev - s1) / self.m
        dw = (dev**2 - 2.0 * s1 * self.g) / self.m
        return self._num(var, 0.0, np.concatenate([dg, dw]))

    def Gamma_num(self) -> Num:
        """Gamma = gamma_1 + sum_j w_j g_j, with its gradient.

        Returns
        -------
        Num
            The sum of the dampings, with its gradient over the point (None when batched).
        """
        G = self.gamma1 + (self.w * self.g).sum(axis=-1)
        return self._num(G, 1.0, None if self.batched else np.concatenate([self.w, self.g]))


@dataclass
class Vec:
    """A per-value quantity f_j with its Jacobian in factored form: diagonal + gamma_1 column + rank 3 through the
    means (``d_stats[s, j] = df_j/ds``, ``grads[s, i] = ds/dz_i`` over the values and weights)."""

    v: np.ndarray
    d_self: np.ndarray
    d_g1: np.ndarray
    d_stats: np.ndarray
    grads: np.ndarray | None

    def vjp(self, c: np.ndarray) -> np.ndarray:
        """c^T J, shape (1 + 2J,) (gamma_1, the values, the weights).

        Parameters
        ----------
        c : ndarray, shape (J,)
            The coefficients of the values' f_j.

        Returns
        -------
        ndarray, shape (1 + 2J,)
            The gradient of sum_j c_j f_j over the point.
        """
        J = c.size
        out = np.empty(1 + 2 * J)
        out[0] = c @ self.d_g1
        out[1:] = self.grads.T @ (self.d_stats @ c)
        out[1:1 + J] += c * self.d_self
        return out

    def jac(self, rows=None) -> np.ndarray:
        """J, shape (J, 1 + 2J), or its ``rows`` (a boolean mask over the values).

        Parameters
        ----------
        rows : ndarray of bool, shape (J,), optional
            The values whose rows are formed (default: all).

        Returns
        -------
        ndarray, shape (rows, 1 + 2J)
            The Jacobian df_j/dz of the selected values.
        """
        idx = np.arange(self.v.size) if rows is None else np.flatnonzero(rows)
        out = np.empty((idx.size, 1 + 2 * self.v.size))
        out[:, 0] = self.d_g1[idx]
        out[:, 1:] = self.d_stats[:, idx].T @ self.grads
        out[np.arange(idx.size), 1 + idx] += self.d_self[idx]
        return out


@dataclass
class Num:
    """A scalar (or a batch of scalars) and its gradient with respect to the profile's point, or None."""

    v: float | np.ndarray
    grad: np.ndarray | None

    def _combine(self, o: Num, v, grad) -> Num:
        return Num(v, None if self.grad is None or o.grad is None else grad())

    def __add__(self, o: Num) -> Num:
        return self._combine(o, self.v + o.v, lambda: self.grad + o.grad)

    def __neg__(self) -> Num:
        return Num(-self.v, None if self.grad is None else -self.grad)

    def __truediv__(self, o: Num) -> Num:
        return self._combine(o, self.v / o.v, lambda: (self.grad * o.v - self.v * o.grad) / o.v**2)

    def scaled(self, c: float) -> Num:
        """The number times a constant.

        Parameters
        ----------
        c : float
            The factor.

        Returns
        -------
        Num
            c v with gradient c grad (None if this gradient is None).
        """
        return Num(c * self.v, None if self.grad is None else c * self.grad)


def weighted_sum(vec: Vec, sel: np.ndarray, st: Stats) -> Num:
    """sum_j w_j s_j f_j over the values (``sel``: 1 for the values summed, 0 for the others), with its gradient
    (the weights' own part s_j f_j included)."""
    c = st.w * sel
    v = (vec.v * c).sum(axis=-1)
    if st.batched:
        return Num(v, None)
    grad = vec.vjp(c)
    grad[1 + st.J:] += sel * vec.v
    return Num(v, grad)


def _bind(name: str):
    fn = getattr(_gen, name)
    return fn, tuple(inspect.signature(fn).parameters)


class Forms:
    """Closed forms of regime 1b or 2 (source "second-order" or "paper") with gradients, from the generated code.

    Parameters
    ----------
    params : Params
        N, K, F (the damping is the profile's).
    regime : {"1b", "2"}
    source : {"second-order", "paper"}
    """

    def __init__(self, params: Params, regime: str, source: str):
        self.regime, self.source, self.N = regime, source, params.N
        Kd = params.Kbar if regime == "1b" else params.Kbar + params.k
        self.a2 = (Kd - 1.0) ** 2
        self.fixed = {"N": params.N, "Kbar": params.Kbar, "k": params.k, "F": params.F}
        prefix = source.replace("-", "_")
        names = RATE_NAMES if source == "paper" else ("wn_Omega", "wn_Gamma", "wn_F", "w1_Gamma")
        self.rate_fns = {n: _bind(f"{prefix}_{regime}_{n}") for n in names}
        amps = ("A", "nu", "eta_mean", "eta_amp") if regime == "1b" else ("A", "nu", "a1", "Theta0")
        self.amp_fns = {n: _bind(f"second_order_{regime}_{n}") for n in amps + ("eps_amp2", "eps_mean")}

    def stats(self, gamma1, g, w) -> Stats:
        """The profile of values ``g`` with weights ``w`` and the means its rates depend on.

        Parameters
        ----------
        gamma1 : float or ndarray, shape (...)
            Oscillator 1's damping.
        g, w : ndarray, shape (..., J)
            The profile's values and weights.

        Returns
        -------
        Stats
        """
        return Stats(gamma1, g, w, self.a2, self.N - 1)

    def _call(self, fa, st: Stats, gamma_n=None):
        fn, args = fa
        lift = (lambda v: np.expand_dims(v, -1)) if st.batched else (lambda v: v)
        vals = {**self.fixed, "gamma1": lift(st.gamma1), "gamma_mean": lift(st.mean), "M_0": lift(st.M0),
                "M_1": lift(st.M1), "gamma_n": st.g if gamma_n is None else gamma_n}
        with np.errstate(invalid="ignore", divide="ignore"):
            return fn(**{a: vals[a] for a in args})

    def vec(self, fa, st: Stats, gamma_n=None) -> Vec:
        """A per-value form at the profile's values (or at ``gamma_n``, for one oscillator's curve).

        Parameters
        ----------
        fa : tuple
            A generated function and the names of its arguments (an entry of ``rate_fns``).
        st : Stats
            The profile.
        gamma_n : ndarray, optional
            Dampings at which to evaluate the form instead of the profile's values.

        Returns
        -------
        Vec
            The values and the factored Jacobian.
        """
        shape = np.broadcast_shapes(np.shape(st.g if gamma_n is None else gamma_n), np.shape(st.mean) + (1,))
        out = [np.broadcast_to(np.asarray(x, dtype=float), shape) for x in self._call(fa, st, gamma_n)]
        return Vec(out[0], out[1], out[2], np.stack(out[3:]), st.grads)

    def num(self, fa, st: Stats) -> Num:
        """A form of oscillator 1 or an amplitude (no gamma_n), with its gradient for one profile.

        Parameters
        ----------
        fa : tuple
            A generated function and the names of its arguments (an entry of ``rate_fns`` or ``amp_fns``).
        st : Stats
            The profile.

        Returns
        -------
        Num
            The value (an array for a batched profile, then without gradient) and its gradient over the point.
        """
        out = self._call(fa, st)
        if st.batched:
            v = np.asarray(out[0], dtype=float)
            return Num(np.broadcast_to(v[..., 0] if v.ndim and v.shape[-1] == 1 else v, np.shape(st.mean)), None)
        out = [float(x) for x in out]
        return Num(out[0], np.concatenate([[out[2]], st.grads.T @ np.array(out[3:])]))

    def rates(self, st: Stats) -> dict:
        """The rates of :data:`RATE_NAMES`: the Omega-set's as :class:`Vec`, oscillator 1's as :class:`Num`.

        Eqs. (37)/(38) (w1b1)/(w1b) in 1b and (39)/(40) (w21)/(w2) in 2 (``source="paper"``), or their
        second-order reduction.

        Parameters
        ----------
        st : Stats
            The profile.

        Returns
        -------
        dict
            ``RATE_NAMES`` -> Vec (``wn_*``) or Num (``w1_*``).
        """
        r = {n: self.vec(self.rate_fns[n], st) for n in ("wn_Omega", "wn_Gamma", "wn_F")}
        r["w1_Gamma"] = self.num(self.rate_fns["w1_Gamma"], st)
        if self.source == "paper":
            r["w1_Omega"] = self.num(self.rate_fns["w1_Omega"], st)
            r["w1_F"] = self.num(self.rate_fns["w1_F"], st)
        else:  # the exact identities the second-order source is built on: w_1^Omega = sum_n w_n^Gamma, balance of 1
            r["w1_Omega"] = weighted_sum(r["wn_Gamma"], np.ones(st.J), st)
            r["w1_F"] = -(r["w1_Omega"] + r["w1_Gamma"])
        return r

    def curves(self, st: Stats, grid: np.ndarray) -> dict:
        """w_n^X(gamma) of one oscillator of damping ``grid`` in the Omega-set of ``st`` (the figure's lines).

        Parameters
        ----------
        st : Stats
            The profile (one, not batched) fixing the means.
        grid : ndarray
            The oscillator's dampings.

        Returns
        -------
        dict
            "Omega", "Gamma", "F" -> ndarray of the rate on ``grid``.
        """
        return {k: self.vec(self.rate_fns[f"wn_{k}"], st, grid).v for k in ("Omega", "Gamma", "F")}


class Forms1a:
    """Regime 1a, Eqs. (35)/(36) (w1a1)/(w1a): rates linear in the damping (exact in the locked state for
    oscillator 1 and w_n^Gamma; w_n^Omega, w_n^F to 0.24 %, 0.02 %, docs/findings.md Sect. 2).

    Parameters
    ----------
    params : Params
    """

    regime, source = "1a", "paper"

    def __init__(self, params: Params):
        self.N = params.N
        self.a2 = 1.0  # the moments M_0, M_1 are not used in 1a

    def stats(self, gamma1, g, w) -> Stats:
        """The profile of values ``g`` with weights ``w`` (only <gamma> and Gamma are used in 1a).

        Parameters
        ----------
        gamma1 : float or ndarray, shape (...)
            Oscillator 1's damping.
        g, w : ndarray, shape (..., J)
            The profile's values and weights.

        Returns
        -------
        Stats
        """
        return Stats(gamma1, g, w, self.a2, self.N - 1)

    def rates(self, st: Stats) -> dict:
        """The rates of Eqs. (35)/(36) (w1a1)/(w1a), linear in the damping, with constant gradients.

        Parameters
        ----------
        st : Stats
            The profile.

        Returns
        -------
        dict
            ``RATE_NAMES`` -> Vec (``wn_*``) or Num (``w1_*``).
        """
        c = 1.0 - 1.0 / self.N
        one = np.ones(st.g.shape[-1])
        mean_ = np.expand_dims(st.mean, -1)

        def vec(v, d_self, d_mean):
            return Vec(v, d_self * one, 0.0 * one, np.stack([d_mean * one, 0.0 * one, 0.0 * one]), st.grads)

        g1 = Num(st.gamma1, None if st.batched else np.eye(1 + 2 * st.J)[0])
        mean, G = st.mean_num(), st.Gamma_num()
        return {"wn_Omega": vec(c * (st.g - mean_), c, -c), "wn_Gamma": vec(-st.g, -1.0, 0.0),
                "wn_F": vec(st.g / self.N + c * mean_, 1.0 / self.N, c), "w1_Omega": mean.scaled(-(self.N - 1.0)),
                "w1_Gamma": -g1, "w1_F": G}

    def curves(self, st: Stats, grid: np.ndarray) -> dict:
        """w_n^X(gamma) of one oscillator of damping ``grid`` in the Omega-set of ``st``, Eq. (36) (w1a).

        Parameters
        ----------
        st : Stats
            The profile fixing <gamma>.
        grid : ndarray
            The oscillator's dampings.

        Returns
        -------
        dict
            "Omega", "Gamma", "F" -> ndarray of the rate on ``grid``.
        """
        c = 1.0 - 1.0 / self.N
        return {"Omega": c * (grid - st.mean), "Gamma": -grid, "F": grid / self.N + c * st.mean}


def forms(params: Params, regime: str, source: str):
    """The forms of ``regime``: :class:`Forms1a` in 1a (always the paper's rates), else :class:`Forms`.

    Parameters
    ----------
    params : Params
        The model (N, K, F).
    regime : {"1a", "1b", "2"}
    source : {"second-order", "paper"}
        The closed forms in 1b and 2 (ignored in 1a).

    Returns
    -------
    Forms or Forms1a
    """
    return Forms1a(params) if regime == "1a" else Forms(params, regime, source)
