"""Exact identities of the model, checked on the paper's rates and on the derived ones.

For the full model (mot1)/(motn), averaging total derivatives gives, in any stationary state,

* per-oscillator balance: w_n^Omega + w_n^Gamma + w_n^F = 0 (the average of d(theta_n'^2/2)/dtau);
* sum_{n>=2} w_n^Omega = 0 (the Omega-set's internal coupling is a total derivative);
* w_1^Omega + sum_{n>=2} w_n^F = 0 (the pair coupling of oscillator 1 with the Omega-set likewise);
* in the reduced problem: w_1^Omega = -(N-1) <gamma> <Theta'^2> (from (mna), using the previous line).

Sums over the Omega-set are evaluated for a damping distribution of mean <gamma> and standard
deviation sigma_gamma: sum_n f(gamma_n) = (N-1) [f(<gamma>) + sigma^2 f''(<gamma>)/2] + O(third moment).
Each identity is reported as its residual at O(sigma^0) (per oscillator: exactly) and its O(sigma^2) term.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from . import paper
from .core import simplify_rational
from .symbols import A, Gamma, Kbar, N, gamma1, gamma_mean, gamma_n, k, nu, to_base


@dataclass
class Identity:
    regime: str
    source: str  # "paper" or "derived"
    name: str
    residual: sp.Expr  # sigma^0 part (exact expression for the per-oscillator balances)
    sigma2: sp.Expr  # coefficient of sigma_gamma^2 (0 for per-oscillator identities)

    @property
    def holds(self) -> bool:
        return self.residual == 0


def _omega_sum(f):
    """(sigma^0, sigma^2) coefficients of sum_{n>=2} f(gamma_n): (N-1) f(<gamma>), (N-1) f''(<gamma>)/2.

    f = p/q is handled as polynomials in gamma_n evaluated at <gamma> before combining, which keeps the
    second derivative of the large rational expressions cheap.
    """
    f = to_base(sp.sympify(f))
    p, q = sp.fraction(sp.cancel(sp.together(f)))
    g = sp.Dummy("g")
    P, Q = sp.Poly(p.subs(gamma_n, g), g), sp.Poly(q.subs(gamma_n, g), g)
    ev = {}
    for name, poly in (("p", P), ("q", Q)):
        for j in range(3):
            ev[name + str(j)] = sp.expand(poly.diff((g, j)).as_expr().subs(g, gamma_mean)) if j else \
                sp.expand(poly.as_expr().subs(g, gamma_mean))
    p0, p1, p2, q0, q1, q2 = (ev[s] for s in ("p0", "p1", "p2", "q0", "q1", "q2"))
    f0 = p0 / q0
    f2 = ((p2 * q0 - p0 * q2) * q0 - 2 * q1 * (p1 * q0 - p0 * q1)) / q0**3
    return (N - 1) * f0, (N - 1) * f2 / 2


def _s(e):
    """Simplified, then written with Kbar (k = Kbar/(N-1)) for reading."""
    z = simplify_rational(to_base(e))
    if z == 0:
        return z
    return sp.factor(simplify_rational(z.subs(k, Kbar / (N - 1))))


def check_rates(regime: str, source: str, w: dict, Theta_sq=None, extra_subs=None) -> list[Identity]:
    """The identities for one set of rates (expressions in gamma_n for the Omega-set)."""
    extra_subs = extra_subs or {}
    out = [Identity(regime, source, "w_1^Omega + w_1^Gamma + w_1^F = 0",
                    _s(w["w1_Omega"] + w["w1_Gamma"] + w["w1_F"]), sp.Integer(0)),
           Identity(regime, source, "w_n^Omega + w_n^Gamma + w_n^F = 0",
                    _s(w["wn_Omega"] + w["wn_Gamma"] + w["wn_F"]), sp.Integer(0))]
    s0, s2 = _omega_sum(w["wn_Omega"])
    out.append(Identity(regime, source, "sum_n w_n^Omega = 0", _s(s0.subs(extra_subs)), _s(s2.subs(extra_subs))))
    f0, f2 = _omega_sum(w["wn_F"])
    out.append(Identity(regime, source, "w_1^Omega + sum_n w_n^F = 0", _s((w["w1_Omega"] + f0).subs(extra_subs)),
                        _s(f2.subs(extra_subs))))
    if Theta_sq is not None:
        out.append(Identity(regime, source, "w_1^Omega = -(N-1) <gamma> <Theta'^2>",
                            _s((w["w1_Omega"] + (N - 1) * gamma_mean * Theta_sq).subs(extra_subs)), sp.Integer(0)))
    return out


def all_identities(D: dict) -> list[Identity]:
    res = []
    # regime 1a
    res += check_rates("1a", "paper", {**paper.w1a1, **paper.w1a}, Theta_sq=1)
    res += check_rates("1a", "derived", {kk: v.subs(Gamma, gamma1 + (N - 1) * gamma_mean)
                                          for kk, v in D["regime1a"].results["rates_derived"].items()}, Theta_sq=1)
    # regime 1b (paper: amplitudes kept as symbols, the identities are structural)
    res += check_rates("1b", "paper", {**paper.w1b1, **paper.w1b}, Theta_sq=A**2 / 2)
    d1b = {kk: v for kk, v in D["regime1b"].results["rates_derived"].items() if not kk.endswith("_nu2")}
    res += check_rates("1b", "derived", d1b, Theta_sq=D["regime1b"].results["A"] ** 2 / 2)
    # regime 2
    res += check_rates("2", "paper", {**paper.w21, **paper.w2}, Theta_sq=nu**2 + A**2 / 2)
    d2 = D["regime2"].results["rates_derived"]
    nuA = D["regime2"].results["rates_A"]["nu"]
    res += check_rates("2", "derived", d2, Theta_sq=nu**2 + A**2 / 2, extra_subs={nu: nuA})
    return res
