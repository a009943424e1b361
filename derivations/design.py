"""(e) Damping design: exact gradients of the closed forms, and the optima that have a closed form.

Gradients (for :mod:`hmfreduced.studies.design`). In regimes 1b and 2 every rate of an Omega-set oscillator is
a function of its own damping gamma_n, of gamma_1 and of Omega-set means only:

    w_n^X = f_X(gamma_n; gamma_1, <gamma>, M_0, M_1),   M_j = <gamma_n^j / D_n>,  D_n = (Kd - 1)^2 + gamma_n^2,

with Kd = Kbar in 1b and Kbar + k in 2 (the moments of the effective damping gamma_R + i gamma_I of the
second-order source, derivations/second_order.py; the paper's Eqs. (38) (w1b), (40) (w2) use <gamma> only).
Oscillator 1's rates and the amplitudes (A, nu, a_1, eta, Theta_0) are functions of gamma_1 and of the same
means. So for a damping vector the gradient of any rate is assembled by the chain rule from the five partial
derivatives df/dgamma_n, df/dgamma_1, df/d<gamma>, df/dM_0, df/dM_1 (the means move with every gamma_m:
d<gamma>/dgamma_m = 1/(N-1), dM_0/dgamma_m = -2 gamma_m / ((N-1) D_m^2), dM_1/dgamma_m = ((Kd-1)^2 -
gamma_m^2) / ((N-1) D_m^2)), which hmfreduced.studies.design.forms does. Here each closed form of
:mod:`derivations.generate` (with its named intermediates gamma_R, gamma_I, A, nu, ...) becomes one function
returning (f, df/dgamma_n, df/dgamma_1, df/d<gamma>, df/dM_0, df/dM_1): :func:`with_gradient` keeps the
intermediates and differentiates through them (each intermediate's total derivative is itself a named
intermediate), so nothing is expanded. The second-order w_1^Omega = (N-1) <w_n^Gamma> (an Omega-set sum) and
w_1^F = -(w_1^Omega + w_1^Gamma) are assembled from these by the design's forms, as hmfreduced.harmonic does.

Closed-form optima (:func:`optima`), from the paper's rates at fixed Omega-set means (a fixed <gamma>: A and
nu of Eqs. (25) (A1b), (32) (A2), (33) (nu2) depend on the damping only through <gamma> and gamma_1, so one
oscillator's damping moves only its own rate, the others compensating in the mean):

1. dissipation at oscillator n, -w_n^Gamma of Eq. (38) (w1b), is A^2/2 ((Kbar-1)^2 + <gamma>^2) times
   gamma_n/((Kbar-1)^2 + gamma_n^2): the power a damper of rate gamma_n draws from a unit-mass oscillator of
   stiffness Kbar driven at frequency 1 through the mean field; it peaks at gamma_n = |Kbar - 1|, the
   deviation's detuning from the drive (an impedance match), with the gain over a uniform <gamma>
   G = ((Kbar-1)^2 + <gamma>^2) / (2 |Kbar-1| <gamma>) >= 1 (equality at <gamma> = |Kbar - 1|);
2. regime 2, Eq. (40) (w2): the nu^2 term adds gamma_n nu^2, so the match becomes a local maximum at the
   smaller root of nu^2 u^2 + (2 nu^2 a^2 - c) u + nu^2 a^4 + c a^2 = 0 (u = gamma_n^2, a = Kbar - 1,
   c = A^2 ((Kbar-1)^2 + <gamma>^2)/2), which exists while c >= 8 nu^2 a^2; beyond the larger root the
   dissipation grows without bound (the upper bound of a design then competes);
3. the power received from oscillator 1, w_n^F of (w1b) (and of (w2): its nu^2 term <gamma> nu^2 does not
   depend on gamma_n), is stationary at the positive root of q gamma^2 - 2 p gamma - q a^2 = 0, p = a Kbar
   <gamma>, q = a - <gamma>^2: a maximum for Kbar < 1 + <gamma>^2 (cases A, B), a minimum in case C;
4. the power received from the Omega-set, w_n^Omega of (w1b), is stationary at gamma_n = <gamma> +
   sqrt(<gamma>^2 + (Kbar-1)^2): a maximum for Kbar > 1 (cases B, C), the largest donation for Kbar < 1.

Each optimum is checked here (first derivative zero, sign of the second) and generated as a function.
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from . import paper
from .codegen import ARG_DOC, HEADER, Quantity, functions_source
from .core import Derivation, simplify_rational
from .second_order import M0, M1, OmegaMean
from .symbols import F, Gamma, Kbar, N, a1, gamma1, gamma_mean, gamma_n, k, nu, r, rbar

GENERATED = Path("hmfreduced") / "_generated" / "design.py"

# what every generated gradient function returns after the value, in this order
WRT = (gamma_n, gamma1, gamma_mean, M0, M1)
ARG_ORDER = (N, Kbar, k, F, gamma1, gamma_mean, M0, M1, gamma_n)
ARG_DOC_DESIGN = {
    **ARG_DOC,
    M0: "M_0 = <1/D_n> over the Omega-set, D_n = (Kd - 1)^2 + gamma_n^2 (Kd = Kbar in 1b, Kbar + k in 2)",
    M1: "M_1 = <gamma_n/D_n> over the Omega-set",
}
RETURNS = "(f, df/dgamma_n, df/dgamma1, df/dgamma_mean, df/dM_0, df/dM_1)"
# the sources of the generated function names (helpers are named after the first that uses them)
PREFIXES = ("paper", "second_order")

# the closed forms differentiated: per source prefix, the names of derivations.generate's quantities.
# Rates: the Omega-set's three and oscillator 1's friction; the paper's oscillator-1 rates are explicit, the
# second-order ones follow from the Omega-set's (module docstring). Amplitudes: those the a-priori conditions
# of hmfreduced.harmonic.conditions measure, from the second-order source (eta_amp is the derived form there).
RATES = {"paper": ("wn_Omega", "wn_Gamma", "wn_F", "w1_Omega", "w1_Gamma", "w1_F"),
         "second_order": ("wn_Omega", "wn_Gamma", "wn_F", "w1_Gamma")}
AMPLITUDES = {"1b": (("second_order", "A"), ("second_order", "nu"), ("second_order", "eta_mean"),
                     ("derived", "eta_amp"), ("second_order", "eps_amp"), ("second_order", "eps_mean")),
              "2": (("second_order", "A"), ("second_order", "nu"), ("second_order", "a1"),
                    ("second_order", "Theta0"), ("second_order", "eps_amp"), ("second_order", "eps_mean"))}


# ------------------------------------------------------------------------------------------ gradients
def _dsym(s: sp.Symbol, x: sp.Symbol) -> sp.Symbol:
    return sp.Symbol(f"d_{s.name}_d_{x.name}", real=True)


def with_gradient(q: Quantity, name: str, doc: str) -> Quantity:
    """``q`` as a function of the moments M_0, M_1 (inputs, not Omega-set means) returning its value and its five
    partial derivatives :data:`WRT`, differentiated through the named intermediates of its chain.

    The total derivative of each intermediate s with respect to x is the intermediate ``d_s_d_x`` (omitted when
    it vanishes): d e/dx = de/dx|explicit + sum_c de/dc dc/dx over the earlier intermediates c."""
    chain = [(s, e) for s, e in q.chain if s not in (M0, M1)]
    for _, e in chain + [(None, q.expr)]:
        if sp.sympify(e).has(OmegaMean):
            raise ValueError(f"{q.name}: an Omega-set mean inside the expression (assemble it from per-oscillator "
                             f"forms instead)")
    total: dict[tuple, sp.Symbol] = {}
    done: list[sp.Symbol] = []
    out_chain = []

    def derivative(e, x):
        d = sp.diff(e, x)
        for c in done:
            if (c, x) in total and e.has(c):
                d += sp.diff(e, c) * total[(c, x)]
        return d

    for s, e in chain:
        out_chain.append((s, e))
        for x in WRT:
            d = derivative(e, x)
            if d != 0:
                total[(s, x)] = _dsym(s, x)
                out_chain.append((total[(s, x)], d))
        done.append(s)
    grads = [derivative(sp.sympify(q.expr), x) for x in WRT]
    return Quantity(name, sp.Tuple(q.expr, *grads), f"{doc} Returns {RETURNS}.", chain=out_chain)


def _squared(q: Quantity) -> Quantity:
    """|first harmonic| of eps_n squared: its square root is singular where it vanishes (a uniform damping, where
    the derivative of the amplitude is infinite), the square is smooth."""
    return Quantity(q.name, sp.sympify(q.expr) ** 2, q.doc.replace("|amplitude|", "squared amplitude"),
                    chain=q.chain)


def gradient_quantities(by_regime: dict) -> list[Quantity]:
    """The gradient functions of every rate and amplitude in :data:`RATES`, :data:`AMPLITUDES`.

    Parameters
    ----------
    by_regime : dict
        "1b", "2" -> the list of :class:`~derivations.codegen.Quantity` that
        :func:`derivations.generate.quantities_1b` / ``quantities_2`` return.

    Returns
    -------
    list of Quantity
        ``<source>_<regime>_<name>`` returning (value, five partial derivatives).
    """
    out = []
    for regime in ("1b", "2"):
        named = {q.name: q for q in by_regime[regime]}
        for prefix, names in RATES.items():
            for nm in names:
                q = named[f"{prefix}_{nm}"]
                out.append(with_gradient(q, f"{prefix}_{regime}_{nm}", q.doc))
        for prefix, nm in AMPLITUDES[regime]:
            q = named[f"{prefix}_{nm}"]
            if nm == "eps_amp":
                q, nm = _squared(q), "eps_amp2"
            out.append(with_gradient(q, f"second_order_{regime}_{nm}", q.doc))
    return out


# ------------------------------------------------------------------------------- closed-form optima
def _check_stationary(label: str, f, root, *, maximum: bool | None, at: dict) -> None:
    """f'(root) = 0 identically, and the sign of f''(root) at the sample parameters ``at`` (None: not checked)."""
    d1 = sp.diff(f, gamma_n)
    if simplify_rational(sp.together(d1.subs(gamma_n, root))) != 0:
        resid = sp.N(d1.subs(gamma_n, root).subs(at))
        if abs(resid) > 1e-12:
            raise AssertionError(f"{label}: f'(root) = {resid} != 0")
    if maximum is not None:
        d2 = float(sp.N(sp.diff(f, gamma_n, 2).subs(gamma_n, root).subs(at)))
        if (d2 < 0) != maximum:
            raise AssertionError(f"{label}: f'' = {d2} at {at}, expected a {'maximum' if maximum else 'minimum'}")


def impedance_match(D: Derivation) -> dict:
    """1. -w_n^Gamma of (w1b) at fixed <gamma>: the maximum at |Kbar - 1| and its gain over the uniform damping."""
    a, mu, A = Kbar - 1, gamma_mean, sp.Symbol("A", positive=True)
    P = -paper.w1b["wn_Gamma"]
    num = sp.factor(sp.numer(sp.together(sp.diff(P, gamma_n))))
    if sp.expand(num.subs(gamma_n, a)) != 0:
        raise AssertionError("dP/dgamma_n does not vanish at |Kbar - 1|")
    for kb in (sp.Rational(4, 5), 3):  # the two sides of Kbar = 1
        _check_stationary("impedance match", P, sp.Abs(a), maximum=True,
                          at={Kbar: kb, A: sp.Rational(1, 100), mu: sp.Rational(1, 5)})
    gain = sp.factor(sp.cancel(P.subs(gamma_n, sp.Abs(a)) / P.subs(gamma_n, mu)))
    expected = (a**2 + mu**2) / (2 * sp.Abs(a) * mu)
    if sp.simplify(gain - expected) != 0:
        raise AssertionError(f"gain of the impedance match: {gain}")
    D.step("impedance match", "-w_n^Gamma of (w1b) at fixed <gamma> (A fixed) is stationary where "
           "(Kbar-1)^2 - gamma_n^2 = 0: a maximum at gamma_n = |Kbar - 1|; gain over gamma_n = <gamma>",
           dP_numerator=num, gamma_star=sp.Abs(a), gain=expected)
    return {"match": sp.Abs(a), "gain": expected}


def regime_2_dissipation(D: Derivation) -> dict:
    """2. -w_n^Gamma of (w2): the nu^2 term turns the match into a local maximum that exists while c >= 8 nu^2 a^2."""
    a, c, u = Kbar - 1, *sp.symbols("c u", positive=True)
    P2 = c * gamma_n / (a**2 + gamma_n**2) + nu**2 * gamma_n
    poly = sp.Poly(sp.expand(sp.numer(sp.together(sp.diff(P2, gamma_n))).subs(gamma_n, sp.sqrt(u))), u)
    if poly.degree() != 2:
        raise AssertionError(f"regime 2: stationarity is not quadratic in gamma_n^2: {poly}")
    # the smaller root (-B - sqrt(B^2 - 4AC))/(2A) written as 2C/(-B + sqrt(B^2 - 4AC)): the same number without
    # the cancellation of c against the square root when nu^2 a^2 << c (the physical case)
    u_minus = (2 * (nu**2 * a**4 + c * a**2)) / (c - 2 * nu**2 * a**2 + sp.sqrt(c**2 - 8 * c * nu**2 * a**2))
    if sp.simplify(poly.as_expr().subs(u, u_minus)) != 0:
        raise AssertionError("regime 2: u_minus is not a root")
    if sp.simplify(u_minus - (c - 2 * nu**2 * a**2 - sp.sqrt(c**2 - 8 * c * nu**2 * a**2)) / (2 * nu**2)) != 0:
        raise AssertionError("regime 2: u_minus is not the smaller root")
    if sp.simplify(sp.limit(u_minus, nu, 0) - a**2) != 0:
        raise AssertionError("regime 2: the local maximum does not tend to (Kbar-1)^2 as nu -> 0")
    _check_stationary("regime 2 local maximum", P2, sp.sqrt(u_minus), maximum=True,
                      at={Kbar: sp.Rational(4, 5), c: sp.Rational(1, 10**4), nu: sp.Rational(1, 10**3)})
    D.step("regime 2 dissipation", "-w_n^Gamma of (w2) = c gamma_n/((Kbar-1)^2 + gamma_n^2) + nu^2 gamma_n, "
           "c = A^2 ((Kbar-1)^2 + <gamma>^2)/2: stationary where nu^2 u^2 + (2 nu^2 a^2 - c) u + nu^2 a^4 + c a^2 = 0 "
           "(u = gamma_n^2); the smaller root is a local maximum (-> (Kbar-1)^2 as nu -> 0), real while "
           "c >= 8 nu^2 a^2", stationarity=poly.as_expr(), u_minus=u_minus,
           c=sp.Symbol("A", positive=True) ** 2 / 2 * (a**2 + gamma_mean**2))
    return {"u_minus": u_minus}


def received_powers(D: Derivation) -> dict:
    """3., 4. The stationary points of w_n^F and w_n^Omega of (w1b) at fixed <gamma>."""
    a, mu, A = Kbar - 1, gamma_mean, sp.Symbol("A", positive=True)
    p_, q_ = a * Kbar * mu, a - mu**2
    U = (p_ - q_ * gamma_n) / (a**2 + gamma_n**2)
    if sp.simplify(U * A**2 / 2 - paper.w1b["wn_F"]) != 0:
        raise AssertionError("w_n^F of (w1b) is not A^2/2 (p - q gamma_n)/D_n")
    g_plus = (p_ + sp.sqrt(p_**2 + q_**2 * a**2)) / q_  # the root that is positive when q > 0 ...
    g_minus = (p_ - sp.sqrt(p_**2 + q_**2 * a**2)) / q_  # ... and when q < 0
    for kb, is_max in ((sp.Rational(4, 5), True), (sp.Rational(101, 100), True), (sp.Rational(6, 5), False)):
        at = {Kbar: kb, mu: sp.Rational(1, 5)}
        root = (g_minus if q_.subs(at) < 0 else g_plus).subs(at)
        if not root > 0:
            raise AssertionError(f"receive-F: stationary point {root} not positive at {at}")
        _check_stationary("receive-F", U.subs(at), root, maximum=is_max, at={})
    g_F = sp.Piecewise((g_minus, q_ < 0), (g_plus, True))
    D.step("power from oscillator 1", "w_n^F of (w1b) = A^2/2 (p - q gamma_n)/((Kbar-1)^2 + gamma_n^2), p = (Kbar-1) "
           "Kbar <gamma>, q = Kbar - 1 - <gamma>^2: stationary at the positive root of q gamma^2 - 2 p gamma - q "
           "(Kbar-1)^2; a maximum in cases A (Kbar < 1) and B (1 < Kbar < 1 + <gamma>^2), a minimum in case C",
           gamma_star=g_F)
    V = (gamma_n - mu) / (a**2 + gamma_n**2)
    g_O = mu + sp.sqrt(mu**2 + a**2)
    for kb, is_max in ((sp.Rational(4, 5), False), (sp.Rational(6, 5), True)):
        at = {Kbar: kb, mu: sp.Rational(1, 5)}
        _check_stationary("receive-Omega", (a * Kbar * V).subs(at), g_O.subs(at), maximum=is_max, at={})
    D.step("power from the Omega-set", "w_n^Omega of (w1b) = A^2 (Kbar-1) Kbar/2 (gamma_n - <gamma>)/D_n: stationary "
           "at gamma_n = <gamma> + sqrt(<gamma>^2 + (Kbar-1)^2), a maximum for Kbar > 1, a minimum for Kbar < 1",
           gamma_star=g_O)
    return {"receive_F": g_F, "receive_Omega": g_O}


def optimum_quantities(opt: dict) -> list[Quantity]:
    """The closed-form optima as generated functions (regime 2's with the paper's A and nu of (A2), (nu2))."""
    a = Kbar - 1
    A, c = sp.Symbol("A", positive=True), sp.Symbol("c", positive=True)
    # regime 2's optimum with (A2), (nu2) written in (the paper's chain Gamma, r, rbar, a_1, A, nu, then c):
    # sharing that chain's nodes with the gradient functions, whose chains extend it by derivatives, is what
    # codegen's helper plan cannot split ("the helpers called together return one name twice")
    u2 = opt["u_minus"]
    for s, e in reversed([(Gamma, gamma1 + (N - 1) * gamma_mean), (r, paper.r_def), (rbar, 1 - r), (a1, paper.a1_2),
                          (A, paper.A2), (nu, paper.nu2), (c, A**2 / 2 * (a**2 + gamma_mean**2))]):
        u2 = u2.xreplace({s: e})
    return [
        Quantity("optimum_1b_dissipate", opt["match"], "gamma_n maximising the dissipation -w_n^Gamma of Eq. (38) (w1b) "
                 "at fixed <gamma>: |Kbar - 1|, the impedance match."),
        Quantity("gain_1b_dissipate", opt["gain"], "-w_n^Gamma of (w1b) at the impedance match over its value at "
                 "gamma_n = <gamma> (fixed <gamma>): ((Kbar-1)^2 + <gamma>^2)/(2 |Kbar-1| <gamma>)."),
        Quantity("optimum_2_dissipate", sp.sqrt(u2), "gamma_n of the local maximum of the dissipation "
                 "-w_n^Gamma of Eq. (40) (w2) at fixed <gamma> and gamma_1, with A, nu of (A2), (nu2); nan where it "
                 "does not exist (c < 8 nu^2 (Kbar-1)^2)."),
        Quantity("stationary_1b_receive_F", opt["receive_F"], "gamma_n where w_n^F of (w1b) (and of (w2)) is stationary "
                 "at fixed <gamma>: a maximum for Kbar < 1 + <gamma>^2, a minimum above."),
        Quantity("stationary_1b_receive_Omega", opt["receive_Omega"], "gamma_n where w_n^Omega of (w1b) is stationary "
                 "at fixed <gamma>: a maximum for Kbar > 1, a minimum for Kbar < 1."),
    ]


# ------------------------------------------------------------------------------------------ the module
def derive() -> Derivation:
    """The closed-form optima of the module docstring, each checked; ``results["optima"]``."""
    D = Derivation("(e) Damping design: gradients of the closed forms and closed-form optima")
    D.results["optima"] = {**impedance_match(D), **regime_2_dissipation(D), **received_powers(D)}
    return D


def module_source(gradients: list[Quantity], optimum: list[Quantity]) -> str:
    doc = ("Functions ``<source>_<regime>_<name>`` return a closed form of hmfreduced.harmonic (source paper or\n"
           "second-order) and its partial derivatives,\n"
           f"{RETURNS},\n"
           "with the Omega-set moments M_0, M_1 as arguments; hmfreduced.studies.design.forms assembles gradients\n"
           "by the chain rule. ``optimum_*``, ``gain_*``, ``stationary_*``: the closed-form optima of the paper's\n"
           "rates at fixed <gamma>.")
    out = HEADER.format(title="Damping design: closed forms with their gradients, and closed-form optima.",
                        source="design", doc=doc)
    qs = gradients + optimum
    out += "__all__ = [\n" + "".join(f'    "{q.name}",\n' for q in qs) + "]\n"
    return out + "\n\n" + functions_source(qs, arg_order=ARG_ORDER, arg_doc=ARG_DOC_DESIGN,
                                             agreement="Agreement with the stated form", prefixes=PREFIXES)


def generated_files(D: Derivation, by_regime: dict) -> dict:
    """Path (relative to the repository root) -> content of hmfreduced/_generated/design.py.

    Parameters
    ----------
    D : Derivation
        :func:`derive`'s record (its optima).
    by_regime : dict
        "1b", "2" -> the quantities of :func:`derivations.generate.quantities_1b` / ``quantities_2``.

    Returns
    -------
    dict
    """
    return {GENERATED: module_source(gradient_quantities(by_regime), optimum_quantities(D.results["optima"]))}
