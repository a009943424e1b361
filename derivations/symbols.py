"""The symbols of the derivations, named after the paper's notation (ASCII, as in the code).

Every parameter is a positive real symbol, so that sqrt(a**2) = a and the like simplify.
``LATEX`` maps each symbol to the paper's typesetting for REPORT.md.

Relations that are identities of the model, not approximations (Sect. II and Eq. eta1a):
Kbar = (N-1) k, K = N k, Gamma = gamma_1 + (N-1) <gamma>. :func:`to_base` applies them,
eliminating Kbar, K and Gamma in favour of (N, k, gamma_1, <gamma>).
"""

from __future__ import annotations

import sympy as sp

# time and the fast phase x = (1 - nu) tau of the oscillating ansatz (anz1), (regime 2)
tau = sp.Symbol("tau", real=True)
x = sp.Symbol("x", real=True)

# model parameters
N = sp.Symbol("N", positive=True, integer=True)
K = sp.Symbol("K", positive=True)
Kbar = sp.Symbol("Kbar", positive=True)
k = sp.Symbol("k", positive=True)
F = sp.Symbol("F", positive=True)
gamma1 = sp.Symbol("gamma1", positive=True)
gamma_n = sp.Symbol("gamma_n", positive=True)
gamma_mean = sp.Symbol("gamma_mean", positive=True)
Gamma = sp.Symbol("Gamma", positive=True)
sigma = sp.Symbol("sigma_gamma", positive=True)

# unknowns and amplitudes of the regimes
A = sp.Symbol("A", positive=True)
a1 = sp.Symbol("a1", positive=True)
nu = sp.Symbol("nu", positive=True)
r = sp.Symbol("r", positive=True)
rbar = sp.Symbol("rbar", positive=True)
eta = sp.Symbol("eta", real=True)
Phi = sp.Symbol("Phi", real=True)
Theta0 = sp.Symbol("Theta0", real=True)
# stiffness of the deviation equation: Kbar in (mea); Kbar + k <cos(theta_1 - Theta)> when the
# k-coupling that (mea) drops is kept at its mean value
Kd = sp.Symbol("Kd", positive=True)
cosPhi = sp.Symbol("c", positive=True)  # cos of the locked phase difference theta_1 - Theta (1a)

# bookkeeping parameters of the expansions (set to 1 at the end)
epsilon = sp.Symbol("epsilon", positive=True)  # oscillation amplitudes, k (1b), F (2)
mu = sp.Symbol("mu", positive=True)  # phase shift eta of oscillator 1 behind the force (1a, 1b)
delta = sp.Symbol("delta", positive=True)  # deviations epsilon_n inside the Omega-set

LATEX = {
    tau: r"\tau", x: "x", N: "N", K: "K", Kbar: r"\bar K", k: "k", F: "F", gamma1: r"\gamma_1",
    gamma_n: r"\gamma_n", gamma_mean: r"\langle\gamma\rangle", Gamma: r"\Gamma", sigma: r"\sigma_\gamma",
    A: "A", a1: "a_1", nu: r"\nu", r: "r", rbar: r"\bar r", eta: r"\eta", Phi: r"\Phi",
    Theta0: r"\Theta_0", Kd: r"K_d", cosPhi: r"c", epsilon: r"\epsilon", mu: r"\mu",
    delta: r"\delta",
}

BASE = {Kbar: (N - 1) * k, K: N * k, Gamma: gamma1 + (N - 1) * gamma_mean}


def to_base(expr):
    """Eliminate Kbar, K and Gamma by the model's identities (no approximation)."""
    return sp.sympify(expr).subs(BASE)


def latex(expr) -> str:
    """LaTeX in the paper's notation."""
    return sp.latex(expr, symbol_names=_latex_names(expr))


def _latex_names(expr):
    names = dict(LATEX)
    for s in sp.sympify(expr).free_symbols:
        if s not in names and s.name.startswith("_"):
            names[s] = s.name.lstrip("_")
    return names
