"""The regimes' a-priori conditions as smooth constraint rows c(gamma) >= 0, with their Jacobians.

Each condition of :func:`hmfreduced.harmonic.conditions` that depends on the damping becomes one or more rows
normalised to 1 where its measure vanishes and 0 at its threshold (SMALL for an amplitude, MUCH_LESS for "a << b",
LESS for "a < b"): regime 1b, (reg1b) k/<gamma> <= 0.1 and A, nu, eta (etar1b), eps_n (eps1b) small; regime 2,
a_1, A (A2), nu (nu2), Theta_0 and eps_n small; regime 1a, (reg1a) <gamma> < k, Gamma < F, eta (eta1a) and
eps_n (epsr1a) small; everywhere sigma_gamma/<gamma> <= 0.1. The amplitudes are those of the second-order
solution (1a: Eqs. (21), (22)). max|eps_n| is a row per value of the profile, imposed smoothly as
amp_n^2 + mean_n^2 <= SMALL^2/2, which implies ``amp_n + |mean_n| <= SMALL``, the measure of harmonic.conditions.

Rows are on the last axis of the values (a batch of profiles gives shape (B, rows)); Jacobians, shape
(rows, 1 + 2J) over the profile's point (gamma_1, values, weights), are formed for one profile.
"""

from __future__ import annotations

import numpy as np

from ...harmonic import LESS, MUCH_LESS, SMALL

__all__ = ["CONDITIONS", "GAMMA1_BOUND", "EXCLUDED", "STRICT", "FEASIBILITY"]

# A point is feasible when no constraint is violated by more than this, relative to the constraint's scale
# (damping range for bounds and sums, threshold for conditions, range^2 for the variance): far below SLSQP's
# resolution of a constraint's value (~1e-10 here) times any change that matters, far above round-off.
FEASIBILITY = 1e-7

# Conditions of harmonic.conditions not imposed by default. sigma_gamma/<gamma> <= 0.1 fails at every panel of the
# paper (0.22), where the second-order forms still hold to 1e-4, and would forbid any design far from uniform; in
# 1a, eta = Gamma/F <= 0.1 fails at Fig. 2's substitute (0.196), where the 1a rates are exact (1e-14; findings
# Sects. 2, 9). The full model judges the dispersion a design creates instead; conditions="all" imposes them.
EXCLUDED = {"1a": ("sigma_gamma/<gamma>", "eta"), "1b": ("sigma_gamma/<gamma>",), "2": ("sigma_gamma/<gamma>",)}
# The strict inequalities of regime 1a's existence (<gamma> < k, Gamma < F) are imposed with this relative margin.
STRICT = 1e-6


def _rows(v, grad, jac: bool, sel):
    """Rows ``sel`` (a boolean mask over the last axis, None: all) of values v and, when ``jac``, of the Jacobian."""
    sel = slice(None) if sel is None else sel
    return (v[..., sel], grad[sel]) if jac else (v[..., sel], None)


def _scalar(v, grad, jac, sel):
    """One row from a scalar measure (a Num's value and gradient)."""
    return _rows(np.expand_dims(v, -1), None if grad is None else grad[None, :], jac, sel)


def _small(name):
    def rows(p, st, jac, sel):
        a = p.forms.num(p.forms.amp_fns[name], st)
        return _scalar(1.0 - a.v / SMALL, None if a.grad is None else -a.grad / SMALL, jac, sel)
    return rows


def _small_abs(name):
    def rows(p, st, jac, sel):
        a = p.forms.num(p.forms.amp_fns[name], st)
        v = np.stack([1.0 - a.v / SMALL, 1.0 + a.v / SMALL], axis=-1)
        return _rows(v, None if a.grad is None else np.stack([-a.grad, a.grad]) / SMALL, jac, sel)
    return rows


def _eps(p, st, jac, sel):
    amp2 = p.forms.vec(p.forms.amp_fns["eps_amp2"], st)
    mean = p.forms.vec(p.forms.amp_fns["eps_mean"], st)
    c = 2.0 / SMALL**2
    v = 1.0 - c * (amp2.v + mean.v**2)
    if not jac:
        return _rows(v, None, False, sel)
    sel = np.ones(v.size, dtype=bool) if sel is None else sel
    return v[sel], -c * (amp2.jac(sel) + 2.0 * mean.v[sel][:, None] * mean.jac(sel))


def _k_mean(p, st, jac, sel):
    mu = st.mean_num()
    c = p.params.k / MUCH_LESS
    return _scalar(1.0 - c / mu.v, None if mu.grad is None else c / mu.v**2 * mu.grad, jac, sel)


def _sigma(p, st, jac, sel):
    var, mu = st.var_num(), st.mean_num()
    c = MUCH_LESS**2
    grad = None if var.grad is None else -(var.grad / mu.v**2 - 2.0 * var.v / mu.v**3 * mu.grad) / c
    return _scalar(1.0 - var.v / mu.v**2 / c, grad, jac, sel)


def _1a_mean(p, st, jac, sel):
    mu = st.mean_num()
    return _scalar(LESS * (1.0 - STRICT) - mu.v / p.params.k, None if mu.grad is None else -mu.grad / p.params.k,
                   jac, sel)


def _1a_Gamma(p, st, jac, sel):
    G = st.Gamma_num()
    return _scalar(LESS * (1.0 - STRICT) - G.v / p.params.F, None if G.grad is None else -G.grad / p.params.F,
                   jac, sel)


def _1a_eta(p, st, jac, sel):
    G = st.Gamma_num()
    c = SMALL * p.params.F
    return _scalar(1.0 - G.v / c, None if G.grad is None else -G.grad / c, jac, sel)


def _1a_eps(p, st, jac, sel):
    # (epsr1a): eps_n = -(gamma_n - <gamma>)/K, linear in the damping (the linear program takes every row)
    c = SMALL * p.params.K
    dev = st.g - np.expand_dims(st.mean, -1)
    v = np.concatenate([1.0 - dev / c, 1.0 + dev / c], axis=-1)
    if not jac:
        return _rows(v, None, False, sel)
    D = np.zeros((st.J, 1 + 2 * st.J))
    D[:, 1:1 + st.J] = np.eye(st.J) - st.w / st.m
    D[:, 1 + st.J:] = -st.g / st.m
    return _rows(v, np.concatenate([-D / c, D / c]), True, sel)


#: regime -> name -> (what it depends on, rows): "gamma1", "mean", "Gamma" or "all"; a condition that the
#: constraints make independent of the design is reported, not imposed
CONDITIONS = {
    "1a": {"<gamma>/k": ("mean", _1a_mean), "Gamma/F": ("Gamma", _1a_Gamma), "eta": ("Gamma", _1a_eta),
           "max|eps_n|": ("all", _1a_eps), "sigma_gamma/<gamma>": ("all", _sigma)},
    "1b": {"k/<gamma>": ("mean", _k_mean), "A": ("all", _small("A")), "nu": ("all", _small("nu")),
           "eta_mean": ("all", _small_abs("eta_mean")), "eta_amp": ("gamma1", _small("eta_amp")),
           "max|eps_n|": ("all", _eps), "sigma_gamma/<gamma>": ("all", _sigma)},
    "2": {"a1": ("all", _small("a1")), "A": ("all", _small("A")), "nu": ("all", _small("nu")),
          "|Theta0|": ("all", _small_abs("Theta0")), "max|eps_n|": ("all", _eps), "sigma_gamma/<gamma>": ("all", _sigma)},
}
#: conditions on gamma_1 alone, imposed as bounds on a free gamma_1: (name, side, factor x F): (reg1) gamma_1 <=
#: MUCH_LESS F in 1a and 1b, gamma_1 >= F/MUCH_LESS in regime 2
GAMMA1_BOUND = {"1a": ("gamma1/F", "hi", MUCH_LESS), "1b": ("gamma1/F", "hi", MUCH_LESS),
                "2": ("F/gamma1", "lo", 1.0 / MUCH_LESS)}
