"""Regime 1 (1a and 1b): oscillator 1 entrained by the force -- (m1r1), (mnr1), Sect. III-A.

With theta_1 = tau - eta, (theta1), and |eta| << 1 under (reg1) F >> Kbar, gamma_1:

1. :func:`substitute` -- theta_1 = tau - mu eta into (m1a) and (mna) (mu counts powers of eta);
2. :func:`expand_in_eta` -- to first order in eta for (m1a), zeroth order for (mna);
3. :func:`drop_parametric` -- (reg1): -Kbar eta cos(tau - Theta) is Kbar/F of -F eta: dropped.

Note on orders: relative to F eta, the terms kept in (m1r1), eta'' and -gamma_1 eta', are of
relative order 1/F and gamma_1/F, while the dropped -Kbar eta cos(tau - Theta) is of relative
order Kbar/F; (m1r1) is "linear in eta, F >> Kbar", not a consistent expansion in 1/F.
"""

from __future__ import annotations

import sympy as sp

from . import paper
from .core import Derivation, compare, truncate
from .symbols import Kbar, epsilon, k, mu, tau

theta1, Theta, eta_t, d = paper.theta1, paper.Theta, paper.eta_t, paper.d


def substitute(D: Derivation, m1a, mna) -> None:
    th1 = tau - mu * eta_t
    # theta_1'' = -mu eta''  =>  eta'' = -(rhs of m1a)/mu
    eta_dd = -m1a.subs(theta1, th1).doit() / mu
    Theta_dd = mna.subs(theta1, th1).doit()
    D.step("substitute theta_1 = tau - eta", "(theta1) into (m1a) and (mna); mu counts powers of eta",
           eta_dd=eta_dd, Theta_dd=Theta_dd)


def expand_in_eta(D: Derivation) -> None:
    full = D.product("eta_dd")
    ser = sp.expand(sp.series(full, mu, 0, 3).removeO())  # mu^-1 (the forcing) .. mu^2
    lin = truncate(ser, {mu: 0})
    Theta_ser = sp.expand(sp.series(D.product("Theta_dd"), mu, 0, 2).removeO())
    Theta_zeroth = truncate(Theta_ser, {mu: 0})
    D.step("expand in eta", "to first order in eta for oscillator 1 (terms mu^-1 and mu^0 of eta''); "
           "(mna) to zeroth order in eta", eta_dd=lin.subs(mu, 1), Theta_dd_zeroth=Theta_zeroth,
           dropped={"O(eta^2), O(eta^3) of oscillator 1": (ser - lin).subs(mu, 1),
                    "O(eta) of (mna)": (Theta_ser - Theta_zeroth).subs(mu, 1)})


def drop_parametric(D: Derivation) -> None:
    lin = D.product("eta_dd")
    parametric = -Kbar * eta_t * sp.cos(tau - Theta)
    m1r1 = sp.expand(lin - parametric)
    if sp.expand(sp.expand_trig(lin - m1r1 - parametric)) != 0:
        raise AssertionError("the parametric term is not the one dropped")
    D.step("drop the parametric coupling", "(reg1) F >> Kbar: -Kbar eta cos(tau - Theta) against -F eta",
           m1r1=m1r1, mnr1=D.product("Theta_dd_zeroth"), dropped={"parametric": parametric})
    D.results["m1r1"] = m1r1
    D.results["mnr1"] = D.product("Theta_dd_zeroth")
    D.comparisons.append(compare(
        "m1r1", "eta''", lin, paper.m1r1, hypotheses="(theta1) with |eta| << 1; (reg1) F >> Kbar",
        order="linear in eta, leading order in Kbar/F", scaling={Kbar: Kbar * epsilon}, kept=0, base=False,
        size="-Kbar eta cos(tau - Theta): relative Kbar/F to -F eta; also drops O(Kbar eta^2), O(F eta^3)",
        display=parametric))
    Theta_first = -paper.gamma_mean * d(Theta) + k * sp.sin(tau - Theta) - k * eta_t * sp.cos(tau - Theta)
    D.comparisons.append(compare(
        "mnr1", "Theta''", Theta_first, paper.mnr1, hypotheses="(theta1) with |eta| << 1",
        order="zeroth order in eta", scaling={eta_t: eta_t * epsilon}, kept=0, base=False,
        size="-k eta cos(tau - Theta) = O(k eta)", display=-k * eta_t * sp.cos(tau - Theta)))


def derive(reduced: Derivation) -> Derivation:
    D = Derivation("Regime 1: theta_1 = tau - eta -> (m1r1), (mnr1)")
    substitute(D, reduced.results["m1a"], reduced.results["mna"])
    expand_in_eta(D)
    drop_parametric(D)
    return D
