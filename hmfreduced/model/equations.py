"""The model's equations as SymPy objects, ready for ``sympy.lambdify`` (Sosa & Zanette, Sects. II-III).

    from hmfreduced.model.equations import EQUATIONS, symbols
    f = sympy.lambdify((symbols.tau, symbols.theta1, symbols.Theta, ...), EQUATIONS["m1a"].rhs)

Each entry is ``sympy.Eq(second derivative, force)`` with the paper's label as key: (mot1), (motn)
(the full model, in terms of the mean field R, Theta), (m1a), (mna) (the two-body problem), (mea)
(the deviations), (m1r1), (mnr1) (the regime-1 linearisation, in eta = tau - theta_1). The symbols
are in :data:`symbols`. ``tests/test_reduced_api.py`` checks that the lambdified right-hand sides equal
the package's numerical ones. The derivations that produce the closed forms from these equations are
in the repository's ``derivations/`` (SymPy, named steps, ``derivations/REPORT.md``).
"""

from __future__ import annotations

from types import SimpleNamespace

import sympy as sp

__all__ = ["EQUATIONS", "symbols"]

_tau = sp.Symbol("tau", real=True)
_Kbar, _k, _F = sp.symbols("Kbar k F", positive=True)
_g1, _gn, _gm = sp.symbols("gamma_1 gamma_n gamma_mean", positive=True)
_th1, _thn, _Th, _R, _eps, _eta = sp.symbols("theta_1 theta_n Theta R epsilon_n eta", real=True)
_dth1, _dthn, _dTh, _deps, _deta = sp.symbols("theta_1' theta_n' Theta' epsilon_n' eta'", real=True)
_d2 = {name: sp.Symbol(name + "''", real=True) for name in ("theta_1", "theta_n", "Theta", "epsilon_n", "eta")}

symbols = SimpleNamespace(tau=_tau, Kbar=_Kbar, k=_k, F=_F, gamma1=_g1, gamma_n=_gn, gamma_mean=_gm,
                          theta1=_th1, theta_n=_thn, Theta=_Th, R=_R, eps=_eps, eta=_eta, dtheta1=_dth1,
                          dtheta_n=_dthn, dTheta=_dTh, deps=_deps, deta=_deta)

EQUATIONS = {
    "mot1": sp.Eq(_d2["theta_1"], _Kbar * _R * sp.sin(_Th - _th1) - _g1 * _dth1 + _F * sp.sin(_tau - _th1)),
    "motn": sp.Eq(_d2["theta_n"], _Kbar * _R * sp.sin(_Th - _thn) - _gn * _dthn + _k * sp.sin(_th1 - _thn)),
    "m1a": sp.Eq(_d2["theta_1"], _Kbar * sp.sin(_Th - _th1) - _g1 * _dth1 + _F * sp.sin(_tau - _th1)),
    "mna": sp.Eq(_d2["Theta"], -_gm * _dTh + _k * sp.sin(_th1 - _Th)),
    "mea": sp.Eq(_d2["epsilon_n"], -_Kbar * _eps - _gn * _deps - (_gn - _gm) * _dTh),
    "m1r1": sp.Eq(_d2["eta"], _Kbar * sp.sin(_tau - _Th) - _g1 * (_deta - 1) - _F * _eta),
    "mnr1": sp.Eq(_d2["Theta"], -_gm * _dTh + _k * sp.sin(_tau - _Th)),
}
