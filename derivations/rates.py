"""(c) Energy-exchange rates of Sect. II/IV as time averages of power terms under an ansatz.

The six power terms (Sect. II, Eq. rate), with R = 1 as in the reduced problem:

    w_1^Omega = Kbar <sin(Theta - theta_1) theta_1'>      w_n^Omega = Kbar <sin(Theta - theta_n) theta_n'>
    w_1^Gamma = -gamma_1 <theta_1'^2>                     w_n^Gamma = -gamma_n <theta_n'^2>
    w_1^F     = F <sin(tau - theta_1) theta_1'>           w_n^F     = k <sin(theta_1 - theta_n) theta_n'>

Each is <f v> with a generalised force f and a velocity v. Under an ansatz, :func:`average`
computes it as

    <f v> = <f> <v> + <(f - <f>)(v - <v>)>

with each of <f>, <v> and the oscillating product truncated at the requested orders of the
bookkeeping parameters *separately*. This is the order the paper keeps in regime 2: the mean force
(O(F^2)) times the mean velocity nu (O(F^2)) gives the nu^2 terms of (w21)/(w2), while the
oscillating product is kept at O(F^2). In regime 1b the same rule gives the O(A^4) nu^2 terms,
which the paper drops; they are reported as such.

Two identities of the reduced problem (m1a)/(mna) (exact, averages of total derivatives, checked
in :mod:`derivations.identities`): w_1^Omega = -(N-1) <gamma> <Theta'^2> and the stationary balance
w_1^Omega + w_1^Gamma + w_1^F = 0.
"""

from __future__ import annotations

import sympy as sp

from .core import Phase, time_average, truncate
from .harmonic_balance import sin_phase
from .symbols import F, Kbar, gamma1, gamma_n, k

# the six rates of one regime, oscillator 1 (w1_*) and oscillator n >= 2 (wn_*); the generated
# functions are named <source>_<rate> after them (hmfreduced.harmonic joins them into w_Omega, w_Gamma, w_F)
RATE_NAMES = ("w1_Omega", "w1_Gamma", "w1_F", "wn_Omega", "wn_Gamma", "wn_F")


def power_terms(drive: Phase, th1: Phase, Th: Phase, thn: Phase, nu, degree: int,
                coefficients: dict | None = None) -> dict:
    """The (force, velocity) pair of each rate, with the sines expanded to ``degree``.

    The phases must already carry their bookkeeping factors; ``coefficients`` maps the coupling
    constants to their scaled forms (e.g. {F: F/mu} in regime 1, {k: epsilon k} in regime 1b).
    """
    c = {F: F, Kbar: Kbar, k: k, gamma1: gamma1, gamma_n: gamma_n}
    c.update(coefficients or {})
    v1, vn = th1.velocity(nu), thn.velocity(nu)

    def sin_of(p: Phase):
        return sin_phase(p, degree)

    return {
        "w1_Omega": (c[Kbar] * sin_of(Th - th1), v1),
        "w1_Gamma": (-c[gamma1] * v1, v1),
        "w1_F": (c[F] * sin_of(drive - th1), v1),
        "wn_Omega": (c[Kbar] * sin_of(Th - thn), vn),
        "wn_Gamma": (-c[gamma_n] * vn, vn),
        "wn_F": (c[k] * sin_of(th1 - thn), vn),
    }


def average(force, velocity, orders: dict) -> tuple[sp.Expr, sp.Expr]:
    """(<f><v>, <f~ v~>) each truncated at ``orders``."""
    f_t, v_t = truncate(force, orders), truncate(velocity, orders)
    f_mean, v_mean = time_average(f_t), time_average(v_t)
    f_osc = truncate(force, orders) - truncate(time_average(truncate(force, orders)), orders)
    v_osc = truncate(velocity, orders) - truncate(time_average(truncate(velocity, orders)), orders)
    osc = truncate(time_average(truncate(sp.expand(f_osc * v_osc), orders)), orders)
    return sp.expand(f_mean * v_mean), osc


def rates(terms: dict, orders: dict, *, unit: dict | None = None) -> dict:
    """Each rate as mean*mean + oscillating product; bookkeeping symbols set to 1 via ``unit``."""
    out = {}
    for name in RATE_NAMES:
        f, v = terms[name]
        mm, oo = average(f, v, orders)
        out[name] = {"mean": mm.subs(unit or {}), "osc": oo.subs(unit or {}),
                     "total": sp.expand((mm + oo).subs(unit or {}))}
    return out


def kinetic_square(p: Phase, nu) -> sp.Expr:
    """<theta'^2> over one period of x (exact for a trigonometric-polynomial ansatz)."""
    return time_average(sp.expand(p.velocity(nu) ** 2))


__all__ = ["RATE_NAMES", "power_terms", "average", "rates", "kinetic_square"]
