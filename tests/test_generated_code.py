"""The generated closed forms (hmfreduced/_generated) against the derivation's SymPy expressions, and their form.

Every public generated function is evaluated on random parameter grids (arrays that broadcast: shape (G, 1)
for each parameter, (M,) for the Omega-set dampings gamma_n) and compared with the quantity's expression
from derivations/ -- its chain of intermediates substituted in, lambdified here by SymPy's own printer in
extended precision, independently of derivations/codegen.py and of any earlier generated code. The grids
include points outside the regimes' domains (F = 0, K = 0, <gamma> > k, overdamped ring-down), where the
values must be nan or inf exactly where the SymPy expression and the generated code before the shared
helpers (commit PRE_HELPERS) give nan or inf.

The form: each public function is one statement, and each shared intermediate (Gamma, A, nu, gamma_I, ...)
is assigned in exactly one function of its module.
"""

import ast
import importlib
import importlib.util
import inspect
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.special
import sympy as sp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from derivations import design, generate, ringdown  # noqa: E402
from derivations.second_order import OmegaMean  # noqa: E402

MODULES = ("regime1a", "regime1b", "regime2", "ringdown", "design")
# modules written after the shared helpers (no earlier generated code whose nan/inf they must keep)
NEW_MODULES = ("design",)
# modules whose functions return a value and its partial derivatives
GRADIENT_MODULES = ("design",)
# |generated - reference| <= RTOL * scale, the scale being |reference| for a scalar and its largest modulus
# over the oscillators for a per-oscillator array (where gamma_n ~ <gamma> the value is a cancellation of
# terms of that size, so rounding is relative to them). The reference is evaluated in long double, so this
# measures the generated code's own rounding: a few ulps times the expressions' condition, ~1e-14 here.
RTOL = 1e-12
# the generated code of the commit before the shared helpers (its nan/inf are the ones to keep)
PRE_HELPERS = "4858bca"
G = 40  # grid points per function
M = 7  # Omega-set oscillators


@pytest.fixture(scope="module")
def quantities():
    """Module name -> the Quantity list the generator prints (the derivation's expressions and chains)."""
    D = generate.derive_all()
    out = {name: fn(D)[0] for name, (_, fn, _) in generate.MODULES.items()}
    out["ringdown"] = ringdown.generated_quantities(D["ringdown"])
    by = {"1b": out["regime1b"], "2": out["regime2"]}
    out["design"] = design.gradient_quantities(by) + design.optimum_quantities(D["design"].results["optima"])
    return out


NAMESPACE = {"OmegaMean": np.mean, "elliptic_k": scipy.special.ellipk, "elliptic_e": scipy.special.ellipe}


def _lambdified(e):
    syms = sorted(e.free_symbols, key=lambda t: t.name)
    return syms, sp.lambdify(syms, e, modules=[NAMESPACE, "numpy"])


def _reference(q, params):
    """The quantity's expression after its chain of intermediates, each lambdified by SymPy and evaluated in
    the derivation's order; a function of ``params`` (the generated function's names) by keyword."""
    chain = [(s, sp.sympify(e)) for s, e in q.chain]
    expr = sp.sympify(q.expr)
    steps = [(s, *_lambdified(e)) for s, e in chain] + [(None, *_lambdified(expr))]

    def ref(**kw):
        env = {t: kw[t.name] for _, syms, _ in steps for t in syms if t.name in kw}
        for s, syms, f in steps:
            if all(t in env for t in syms):  # a chain entry that needs what this quantity lacks is not used
                env[s] = f(*[env[t] for t in syms])
        return env[None]

    exprs = [expr] + [e for _, e in chain]
    return ref, any(e.has(OmegaMean) for e in exprs), any(e.has(sp.elliptic_k, sp.elliptic_e) for e in exprs)


def _grid(rng):
    """Random parameters of shape (G, 1), gamma_n of shape (M,); the last rows are edge points."""
    col = lambda lo, hi: rng.uniform(lo, hi, (G, 1))  # noqa: E731
    p = {"N": rng.integers(3, 300, (G, 1)), "Kbar": col(0.1, 12.0), "k": col(0.005, 3.0),
         "F": np.where(rng.random((G, 1)) < 0.5, col(0.05, 1.0), col(10.0, 300.0)), "gamma1": col(0.05, 12.0),
         "gamma_mean": col(0.05, 3.0), "gamma_n": rng.uniform(0.01, 3.5, M),
         # the ring-down's own arguments: amplitudes, times, energies and initial values
         "a": col(0.01, 3.1), "tau": col(0.0, 50.0), "eps_rel": col(0.1, 40.0), "J0": col(1.0, 80.0),
         "Xdot0": col(-2.0, 2.0), "phi0": col(-3.0, 3.0), "phidot0": col(-3.0, 3.0), "u0": col(0.5, 20.0),
         "a0": col(0.01, 2.0), "tau_c": col(0.0, 30.0)}
    p = {n: v.astype(float) for n, v in p.items()}
    p["F"][-1] = 0.0  # outside 1a/1b's domain (they divide by F)
    p["k"][-2] = 0.0  # K = 0: outside 1a/2's domain
    p["Kbar"][-2] = 0.0
    p["gamma_mean"][-3] = 2.0 * p["k"][-3]  # no locked state (1a)
    p["gamma1"][-4] = 3.0 * np.sqrt(p["Kbar"][-4] + p["k"][-4])  # an overdamped relative mode (ring-down)
    p["gamma_mean"][-4] = p["gamma1"][-4]
    # the design's Omega-set moments M_0 = <1/D_n>, M_1 = <gamma_n/D_n>, D_n = (Kbar - 1)^2 + gamma_n^2, of the
    # grid's dampings (arbitrary moments are not those of any damping: gamma_R, gamma_I outside their range)
    D = (p["Kbar"] - 1.0) ** 2 + p["gamma_n"] ** 2
    p["M_0"], p["M_1"] = np.mean(1.0 / D, axis=-1, keepdims=True), np.mean(p["gamma_n"] / D, axis=-1, keepdims=True)
    return p


def _baseline(name, tmp_path):
    try:
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{PRE_HELPERS}:hmfreduced/_generated/{name}.py"],
                              capture_output=True, text=True, check=True, timeout=60).stdout
    except (OSError, subprocess.CalledProcessError, subprocess.TimeoutExpired):
        pytest.skip(f"commit {PRE_HELPERS} is not available")
    path = tmp_path / f"pre_helpers_{name}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(f"pre_helpers_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _scale(ref):
    finite = np.where(np.isfinite(ref), np.abs(ref), 0.0)
    return np.max(finite, axis=-1, keepdims=True) if finite.ndim else finite


def _evaluations(fn, ref, per_point, double, p):
    """[(generated, reference, arguments)] on the grid; the reference in long double unless ``double`` (scipy's
    elliptic integrals have no long-double loop). Per point (gamma_n the Omega-set, every other argument a
    number) for the forms that average over the Omega-set, whose numpy.mean does not broadcast over a grid."""
    names = list(inspect.signature(fn).parameters)
    lift = (lambda v: np.asarray(v, dtype=float)) if double else (lambda v: np.asarray(v, dtype=np.longdouble))
    points = [{n: p[n] for n in names}] if not per_point else \
        [{n: p[n] if n == "gamma_n" else p[n][i, 0] for n in names} for i in range(G)]
    out = []
    with np.errstate(all="ignore"):
        for args in points:
            out.append((_array(fn(**args)).astype(float), _array(ref(**{n: lift(v) for n, v in args.items()})), args))
    return out


def _gradient_scale(want, args):
    """The scale of a value and its partial derivatives (f, df/dx_1, ...; design's order, derivations/design.py WRT):
    the derivative with respect to x is measured against max(|df/dx|, |f|/|x|), the size it has when it changes f by
    its own relative order under a relative change of x. A partial derivative that is a cancellation (df/d<gamma> of
    w_1^Gamma, 1e-6 of the other terms) is then held to what it contributes to a gradient, not to its own size."""
    wrt = [args.get(n) for n in ("gamma_n", "gamma1", "gamma_mean", "M_0", "M_1")]
    f = np.abs(np.where(np.isfinite(want[0]), want[0], 0.0))
    out = [_scale(want[0])]
    for j, x in enumerate(wrt, 1):
        d = np.abs(np.where(np.isfinite(want[j]), want[j], 0.0))
        own = f / np.abs(x) if x is not None else 0.0
        out.append(_scale(np.maximum(d, np.broadcast_to(own, d.shape))))
    return np.stack(np.broadcast_arrays(*out))


def _array(v):
    """A value as one array; a tuple of values (the characteristic polynomial's coefficients) stacked."""
    return np.stack(np.broadcast_arrays(*v)) if isinstance(v, tuple) else np.asarray(v)


@pytest.mark.parametrize("name", MODULES)
def test_generated_functions_equal_the_derivation(name, quantities, rng, tmp_path):
    mod = importlib.import_module(f"hmfreduced._generated.{name}")
    old = _baseline(name, tmp_path) if name not in NEW_MODULES else None
    qs = quantities[name]
    assert [q.name for q in qs] == [n for n in mod.__all__ if n != "STATUS"]
    p = _grid(rng)
    checked = 0
    for q in qs:
        fn = getattr(mod, q.name)
        names = list(inspect.signature(fn).parameters)
        assert old is None or names == list(inspect.signature(getattr(old, q.name)).parameters), q.name
        ref, per_point, scipy_fns = _reference(q, names)
        for gen, want, args in _evaluations(fn, ref, per_point, scipy_fns, p):
            with np.errstate(all="ignore"):
                before = gen if old is None else _array(getattr(old, q.name)(**args)).astype(float)
            assert gen.shape == before.shape, q.name
            if not per_point:  # the whole grid in one call
                shape = np.broadcast_shapes(*[np.shape(v) for v in args.values()])
                shape = (len(q.expr),) + shape if isinstance(q.expr, sp.Tuple) else shape
                assert gen.shape == shape, q.name
            want = np.broadcast_to(want, gen.shape).astype(float)
            for kind in (np.isnan, np.isinf):
                assert np.array_equal(kind(gen), kind(before)), (q.name, kind.__name__, "vs the code before")
                assert np.array_equal(kind(gen), kind(want)), (q.name, kind.__name__, "vs the SymPy expression")
            ok = np.isfinite(want)
            err = np.abs(np.where(ok, gen, 0.0) - np.where(ok, want, 0.0))
            scale = _gradient_scale(want, args) if name in GRADIENT_MODULES and isinstance(q.expr, sp.Tuple) \
                else _scale(want)
            assert np.all(err <= RTOL * scale), (q.name, float(np.max(err / np.maximum(scale, 1e-300))))
            checked += int(ok.sum())
    assert checked > 10 * len(qs)  # finite values, not only edge points


def _functions(tree):
    return {f.name: f for f in tree.body if isinstance(f, ast.FunctionDef)}


@pytest.mark.parametrize("name", MODULES)
def test_public_functions_are_one_statement_and_intermediates_are_computed_once(name, quantities):
    path = ROOT / "hmfreduced" / "_generated" / f"{name}.py"
    tree = ast.parse(path.read_text())
    fns = _functions(tree)
    public = [n for n in importlib.import_module(f"hmfreduced._generated.{name}").__all__ if n != "STATUS"]
    for n in public:
        body = fns[n].body
        assert ast.get_docstring(fns[n]) and "Parameters" in ast.get_docstring(fns[n]), n
        assert len(body) == 2 and isinstance(body[1], ast.Return), f"{n}: the body is not one return statement"
    assert all(n.startswith("_") for n in set(fns) - set(public))
    # each named intermediate of the chains is computed in one function only (its helper):
    # unpacking a helper's outputs is not computing them
    computed: dict[str, set] = {}
    for f in fns.values():
        for node in ast.walk(f):
            if isinstance(node, ast.Assign) and not (isinstance(node.value, ast.Call) and
                                                     isinstance(node.value.func, ast.Name) and
                                                     node.value.func.id.startswith("_")):
                for t in node.targets:
                    for el in (t.elts if isinstance(t, ast.Tuple) else [t]):
                        computed.setdefault(el.id, set()).add(f.name)
    shared = {s.name for q in quantities[name] for s, _ in q.chain}
    for s in sorted(shared & set(computed)):
        helpers = computed[s]
        # the same symbol may name different intermediates (A of the paper's chain and of the second-order one);
        # then each is computed once, each in its own helper
        assert len(helpers) <= len({(s2.name, sp.srepr(e)) for q in quantities[name] for s2, e in q.chain
                                    if s2.name == s}), (s, sorted(helpers))
        assert all(h.startswith("_") for h in helpers), (s, sorted(helpers))
    assert computed  # the walk saw the modules' assignments
