"""The machinery shared by the derivations: recorded steps, phases, expansion, projection, comparison.

A derivation is a :class:`Derivation`, a list of named :class:`Step` records in the order they
were taken. Each step keeps its products (the intermediate SymPy expressions, inspectable) and
what it dropped, with the hypothesis that allowed it. The regime modules build their results by
calling, in order, one small function per operation

    ansatz -> substitute -> expand in small parameters -> project on harmonics -> solve -> simplify

using the helpers below:

* :class:`Phase` -- theta(tau) = fast x + slow nu tau + osc(x), with x = (1 - nu) tau the fast phase;
  differences of phases that enter sines have no slow part, so everything is 2 pi-periodic in x;
* :func:`scale` / :func:`truncate` -- bookkeeping parameters (epsilon, mu, delta) and truncation
  of a (Laurent) polynomial in them;
* :func:`sin_series` / :func:`cos_series` -- Taylor expansion of sin(m x + small);
* :func:`harmonics` / :func:`time_average` -- projection on 1, cos x, sin x (exact Fourier
  coefficients of trigonometric polynomials, through z = exp(i x));
* :func:`compare` -- a derived expression against the paper's printed one: "identical",
  "identical to the stated order" or "different", with the difference and its leading term.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from .symbols import epsilon, to_base, x

__all__ = [
    "Step", "Derivation", "Phase", "Comparison", "scale", "truncate", "order_part", "sin_shift", "cos_shift",
    "sin_series", "cos_series",
    "harmonics", "time_average", "simplify_rational", "is_zero", "leading_term", "compare",
]

STATUS_IDENTICAL = "identical"
STATUS_TO_ORDER = "identical to the stated order"
STATUS_DIFFERENT = "different"


# ---------------------------------------------------------------------------------------- records
@dataclass
class Step:
    """One named operation of a derivation, with its products and what it dropped."""

    name: str
    description: str
    products: dict[str, sp.Expr] = field(default_factory=dict)
    dropped: dict[str, sp.Expr] = field(default_factory=dict)


@dataclass
class Derivation:
    """An ordered record of steps; ``results`` holds the final expressions by name."""

    title: str
    steps: list[Step] = field(default_factory=list)
    results: dict[str, sp.Expr] = field(default_factory=dict)
    comparisons: list[Comparison] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def step(self, name: str, description: str, *, dropped: dict | None = None, **products) -> Step:
        s = Step(name, description, dict(products), dict(dropped or {}))
        self.steps.append(s)
        return s

    def product(self, name: str) -> sp.Expr:
        """The latest product called ``name`` (products are looked up from the last step back)."""
        for s in reversed(self.steps):
            if name in s.products:
                return s.products[name]
        raise KeyError(name)


# ----------------------------------------------------------------------------------------- phases
@dataclass(frozen=True)
class Phase:
    """theta(tau) = fast * x + slow * nu * tau + osc(x), with x = (1 - nu) tau.

    ``fast`` and ``slow`` are integers (0 or 1 here); ``osc`` is a function of x (a trigonometric
    polynomial with constant coefficients, possibly with a constant part).
    """

    fast: int
    slow: int
    osc: sp.Expr

    def __sub__(self, other: Phase) -> Phase:
        return Phase(self.fast - other.fast, self.slow - other.slow, self.osc - other.osc)

    def __add__(self, other: Phase) -> Phase:
        return Phase(self.fast + other.fast, self.slow + other.slow, self.osc + other.osc)

    def velocity(self, nu) -> sp.Expr:
        """d theta / d tau, with dx/dtau = 1 - nu."""
        return self.fast * (1 - nu) + self.slow * nu + (1 - nu) * sp.diff(self.osc, x)

    def acceleration(self, nu) -> sp.Expr:
        return (1 - nu) ** 2 * sp.diff(self.osc, x, 2)

    def angle(self) -> tuple[int, sp.Expr]:
        """(m, s) with theta = m x + s(x); only for phase differences (no secular slow part)."""
        if self.slow != 0:
            raise ValueError("a sine of a phase with a secular nu*tau part is not periodic in x")
        return self.fast, self.osc


# ----------------------------------------------------------------------------- expansion helpers
def scale(expr, weights: dict) -> sp.Expr:
    """Substitute each small symbol s -> s * weight (weight a power of a bookkeeping parameter)."""
    return sp.sympify(expr).xreplace({s: s * w for s, w in weights.items()})


def _degree(term, sym) -> int:
    return int(term.as_powers_dict().get(sym, 0))


def truncate(expr, orders: dict) -> sp.Expr:
    """Keep the terms whose degree in each bookkeeping symbol is <= the given order.

    ``expr`` is expanded first, so it must be a (Laurent) polynomial in the bookkeeping symbols.
    """
    expr = sp.expand(expr)
    keep = [t for t in sp.Add.make_args(expr) if all(_degree(t, s) <= n for s, n in orders.items())]
    return sp.Add(*keep)


def order_part(expr, sym, n: int) -> sp.Expr:
    """The coefficient of sym**n in the expanded expression."""
    expr = sp.expand(expr)
    return sp.Add(*[t / sym**n for t in sp.Add.make_args(expr) if _degree(t, sym) == n])


def _taylor_sin(s, degree: int):
    return sp.Add(*[(-1) ** (j // 2) * s**j / sp.factorial(j) for j in range(1, degree + 1, 2)])


def _taylor_cos(s, degree: int):
    return sp.Add(*[(-1) ** (j // 2) * s**j / sp.factorial(j) for j in range(0, degree + 1, 2)])


def sin_shift(a, h, degree: int) -> sp.Expr:
    """sin(a + h) = sin(a) cos(h) + cos(a) sin(h), with cos h and sin h to h**degree (h small)."""
    return sp.sin(a) * _taylor_cos(h, degree) + sp.cos(a) * _taylor_sin(h, degree)


def cos_shift(a, h, degree: int) -> sp.Expr:
    """cos(a + h) = cos(a) cos(h) - sin(a) sin(h), expanded like :func:`sin_shift`."""
    return sp.cos(a) * _taylor_cos(h, degree) - sp.sin(a) * _taylor_sin(h, degree)


def sin_series(m: int, s, degree: int) -> sp.Expr:
    """sin(m x + s) for a small periodic s(x), to s**degree."""
    return sin_shift(m * x, s, degree)


def cos_series(m: int, s, degree: int) -> sp.Expr:
    """cos(m x + s) for a small periodic s(x), to s**degree."""
    return cos_shift(m * x, s, degree)


# ----------------------------------------------------------------------------- harmonic projection
_z = sp.Dummy("z")


def harmonics(expr, nmax: int = 1) -> dict:
    """Fourier coefficients in x of a trigonometric polynomial with x-independent coefficients.

    Returns {0: mean, ("cos", n): a_n, ("sin", n): b_n} for n = 1..nmax, so that
    expr = mean + sum_n a_n cos(n x) + b_n sin(n x) + (higher harmonics).
    """
    e = sp.expand(sp.sympify(expr))
    e = e.subs({sp.cos(x): (_z + 1 / _z) / 2, sp.sin(x): (_z - 1 / _z) / (2 * sp.I)})
    if e.has(x):
        e = sp.expand_trig(e)
        e = e.subs({sp.cos(x): (_z + 1 / _z) / 2, sp.sin(x): (_z - 1 / _z) / (2 * sp.I)})
        if e.has(x):
            raise ValueError(f"not a trigonometric polynomial in x: {expr}")
    e = sp.expand(e)
    coeff: dict[int, list] = {}
    for t in sp.Add.make_args(e):
        c, p = t.as_coeff_exponent(_z)
        coeff.setdefault(int(p), []).append(c)
    c = {p: sp.Add(*v) for p, v in coeff.items()}
    out = {0: sp.expand(c.get(0, 0))}
    for n in range(1, nmax + 1):
        cp, cm = c.get(n, 0), c.get(-n, 0)
        out[("cos", n)] = sp.expand(cp + cm)
        out[("sin", n)] = sp.expand(sp.I * (cp - cm))
    return out


def time_average(expr) -> sp.Expr:
    """<expr>_x over one period of the fast phase."""
    return harmonics(expr, nmax=0)[0]


# ------------------------------------------------------------------------------------ simplifying
def simplify_rational(expr) -> sp.Expr:
    """Canonical form for the rational (and mildly radical) expressions of the derivations."""
    e = sp.cancel(sp.sympify(expr))
    if e.has(sp.Pow) and any(p.exp.is_Rational and not p.exp.is_Integer for p in e.atoms(sp.Pow)):
        e = sp.radsimp(e)
        e = sp.cancel(sp.together(e))
    return e


def _is_rational_function(e) -> bool:
    return all(p.exp.is_Integer for p in e.atoms(sp.Pow)) and not e.atoms(sp.Function, sp.Derivative)


def _numerically_nonzero(e) -> bool:
    """True if e is clearly non-zero at a few rational points (exact arithmetic, deterministic points)."""
    syms = sorted(e.free_symbols, key=lambda s: s.name)
    for j in range(3):
        point = {s: sp.Rational(7 + 3 * i + 5 * j, 11 + 2 * i + j) for i, s in enumerate(syms)}
        try:
            v = sp.N(e.subs(point), 30)
        except (TypeError, ValueError, ZeroDivisionError):
            continue
        if v.is_number and v.is_finite and abs(v) > sp.Float("1e-20"):
            return True
    return False


def is_zero(expr) -> bool:
    """Symbolic zero test: cancel (canonical, hence decisive, for rational functions); for other
    expressions a numeric screen at exact rational points, then ``simplify``."""
    e = simplify_rational(expr)
    if e == 0:
        return True
    if _is_rational_function(e):
        return False
    if e.atoms(sp.Function, sp.Derivative) and not e.free_symbols:
        return sp.simplify(e) == 0
    if not e.atoms(sp.Derivative) and _numerically_nonzero(e):
        return False
    return sp.simplify(e) == 0


def _is_polynomial_in(p, param) -> bool:
    return sp.expand(p).is_polynomial(param)


def _lowest(p, param) -> tuple[sp.Expr, int]:
    """(coefficient, degree) of the lowest power of param with a non-zero coefficient."""
    poly = sp.Poly(sp.expand(p), param)
    for (deg,), c in sorted(poly.terms()):
        c = simplify_rational(c)
        if c != 0:
            return c, deg
    raise ValueError("zero polynomial")


def leading_term(expr, scaling: dict, param=epsilon) -> tuple[sp.Expr, int | None]:
    """Leading term of ``expr`` in ``param`` after substituting ``scaling`` (symbol -> replacement).

    Returns (term with param set to 1, its order). The order is None when expr vanishes.
    """
    e = sp.sympify(expr).subs(scaling)
    if is_zero(e):
        return sp.Integer(0), None
    num, den = sp.fraction(sp.cancel(sp.together(e)))
    if all(_is_polynomial_in(p, param) for p in (num, den)):
        (cn, on), (cd, od) = _lowest(num, param), _lowest(den, param)
        return sp.factor(simplify_rational(cn / cd)), on - od
    for n in range(1, 14):
        s = sp.expand(sp.series(e, param, 0, n).removeO())
        terms = {}
        for t in sp.Add.make_args(s):
            c, p = t.as_coeff_exponent(param)
            terms.setdefault(p, []).append(c)
        for p in sorted(terms):
            c = simplify_rational(sp.Add(*terms[p]))
            if c != 0:
                return sp.factor(c), int(p)
    raise ValueError("no leading term up to order 13")


# ------------------------------------------------------------------------------------ comparison
@dataclass
class Comparison:
    """A derived expression against the paper's printed one."""

    label: str  # the paper's equation label (or a description for unlabelled equations)
    quantity: str  # e.g. "A", "w_n^Omega"
    derived: sp.Expr
    paper: sp.Expr
    hypotheses: str  # what the derivation assumed
    order: str  # the order kept, in words
    status: str = ""
    difference: sp.Expr = sp.Integer(0)  # derived - paper, in base parameters, simplified
    leading: sp.Expr | None = None  # leading term of the difference (bookkeeping set to 1)
    leading_order: int | None = None
    size: str = ""  # the size/order of the difference, in words
    variant: str = "paper hypotheses"  # which set of hypotheses produced ``derived``
    note: str = ""
    param_meaning: str = ""  # what the bookkeeping parameter of ``scaling`` stands for
    base: bool = True  # whether both sides were brought to base parameters before comparing
    display: sp.Expr | None = None  # a readable form of the difference, verified equal to it


def compare(label: str, quantity: str, derived, paper, *, hypotheses: str, order: str,
            scaling: dict | None = None, kept: int | None = None, size: str = "",
            variant: str = "paper hypotheses", note: str = "", display=None, base: bool = True,
            param=epsilon, param_meaning: str = "") -> Comparison:
    """Compare ``derived`` with ``paper`` and classify the agreement.

    Both are first brought to base parameters (:func:`to_base`) when ``base`` is true. If their
    difference is zero the status is "identical". Otherwise, with ``scaling`` (symbol -> symbol *
    epsilon**w) and ``kept`` (the highest order in epsilon that the paper's formula keeps), the
    difference's leading order decides: above ``kept`` -> "identical to the stated order",
    otherwise "different". Without a scaling, a non-zero difference is "different".
    ``display``, if given, is a readable form of the difference; it is verified to equal it.
    ``param`` is the bookkeeping symbol of ``scaling`` (epsilon unless said).
    """
    d_exp = to_base(derived) if base else sp.sympify(derived)
    p_exp = to_base(paper) if base else sp.sympify(paper)
    diff = simplify_rational(d_exp - p_exp)
    c = Comparison(label, quantity, sp.sympify(derived), sp.sympify(paper), hypotheses, order,
                   variant=variant, note=note, size=size, param_meaning=param_meaning, base=base)
    if is_zero(diff):
        c.status, c.difference = STATUS_IDENTICAL, sp.Integer(0)
        return c
    c.difference = diff
    if display is not None:
        dd = to_base(display) if base else sp.sympify(display)
        if not is_zero(dd - diff):
            raise AssertionError(f"{label} {quantity}: the displayed difference {display} is not derived - paper")
        c.display = sp.sympify(display)
    if scaling is not None:
        lead, n = leading_term(diff, scaling, param)
        c.leading, c.leading_order = lead, n
        c.status = STATUS_TO_ORDER if (kept is not None and n is not None and n > kept) else STATUS_DIFFERENT
    else:
        c.status = STATUS_DIFFERENT
        c.leading = diff
    return c
