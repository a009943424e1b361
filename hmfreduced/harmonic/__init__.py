"""Harmonic balance of the three regimes: closed forms (Sosa & Zanette, Sects. III-IV) and numerics to any order.

* :mod:`.closed` -- the closed forms of regimes 1a, 1b, 2 (thin over the SymPy-generated code of
  :mod:`hmfreduced._generated`): :func:`solve` with a ``source`` ("paper", "derived", "consistent",
  "second-order"), :func:`conditions`, :func:`summary`, :func:`closed_form`; NaN rates with a ``reason`` where a
  necessary condition of the regime fails (:func:`existence`).
* :mod:`.balance` -- the numerical harmonic balance of the reduced models, Eqs. (13)-(15) (m1a)/(mna)/(mea) or
  their O(sigma_gamma^2) reduction, with H harmonics: ``solve(params, regime, harmonics=H)``.
* :mod:`.floquet` -- the stability of each solution: Floquet exponents by Hill's method, the slow flow's eigenvalues.

Every name of the closed-form API is importable from here (``from hmfreduced import harmonic``;
``harmonic.solve``, ``harmonic.conditions``, ``harmonic.SOURCES`` ...).
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from .._io import finite_tree
from ..params import Params
from . import balance, closed, floquet
from .closed import (
    DOMAIN,
    LESS,
    MEASURED,
    MUCH_LESS,
    RATE_KINDS,
    REGIMES,
    SMALL,
    SOURCES,
    HarmonicSolution,
    check_domain,
    closed_form,
    conditions,
    existence,
    follow_reason,
    regime_1a,
    regime_1b,
    regime_2,
)

__all__ = ["closed_form", "check_domain", "DOMAIN", "REGIMES", "SOURCES", "RATE_KINDS", "HarmonicSolution", "solve",
           "regime_1a", "regime_1b", "regime_2", "conditions", "summary", "existence", "follow_reason", "MUCH_LESS",
           "LESS", "SMALL", "MEASURED", "hb_form"]


def hb_form(source: str) -> str:
    """The reduced model whose harmonic balance a closed-form source asks for.

    Parameters
    ----------
    source : str
        One of SOURCES.

    Returns
    -------
    str
        "second-order" for the O(sigma_gamma^2) reduction, "two-body" (Eqs. (13)-(15)) for every other source.
    """
    return "second-order" if source == "second-order" else "two-body"


def solve(params: Params, regime: str, *, source: str = "paper", harmonics: int | None = None) -> HarmonicSolution:
    """Closed-form (or numerical harmonic-balance) amplitudes and rates of ``regime`` for ``params``.

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}
    source : str
        One of SOURCES (:func:`hmfreduced.harmonic.closed.solve`). With ``harmonics`` it chooses the reduced model
        whose harmonic balance is solved (:func:`hb_form`).
    harmonics : int, optional
        None (default): the closed forms. H >= 1: the numerical harmonic balance with H harmonics
        (:func:`hmfreduced.harmonic.balance.solve`), started from the closed forms; its quantities are the first
        harmonics' amplitudes, its rates the period averages of Eq. (7) (rate) on the reconstructed phases.

    Returns
    -------
    HarmonicSolution
        Where the regime cannot exist (a necessary condition fails, or Newton finds no solution) every rate is NaN
        and ``reason`` says why; ``hb`` holds the numerical solution.
    """
    check_domain(params, regime)
    closed._check_source(source)
    if harmonics is None:
        return closed.solve(params, regime, source=source)
    form = hb_form(source)
    sol = balance.solve(params, regime, harmonics, form=form)
    w = sol.rates()
    q = sol.quantities()
    for a in (*w, *(v for v in q.values() if isinstance(v, np.ndarray))):
        a.setflags(write=False)
    notes = (f"numerical harmonic balance of the {form} reduced model, H = {sol.H}, Newton from the closed forms "
             f"({sol.iterations} iterations, residual {sol.residual:.1e})",)
    return HarmonicSolution(regime, f"harmonic-balance ({form})", params, MappingProxyType(q), w[0], w[1], w[2],
                            MappingProxyType({}), notes, sol.reason, sol)


def summary(params: Params, regime: str, *, source: str = "paper", harmonics: int | None = None) -> dict:
    """JSON-ready summary (:func:`hmfreduced.harmonic.closed.summary`); with ``harmonics`` that of the numerical
    harmonic balance, with its Newton record and its stability (:func:`hmfreduced.harmonic.floquet.stability`).

    Parameters
    ----------
    params : Params
    regime : {"1a", "1b", "2"}
    source : str
    harmonics : int, optional

    Returns
    -------
    dict
        Non-finite numbers (a regime whose solution does not exist) become None.
    """
    if harmonics is None:
        return closed.summary(params, regime, source=source)
    sol = solve(params, regime, source=source, harmonics=harmonics)
    return finite_tree({
        "regime": regime, "source": sol.source, "params": params.to_dict(), "reason": sol.reason,
        "harmonics": sol.hb.H, "converged": sol.hb.converged, "iterations": sol.hb.iterations,
        "stability": floquet.stability(sol.hb).to_dict(),
        "quantities": dict(sol.quantities),
        "w_Omega": sol.w_Omega, "w_Gamma": sol.w_Gamma, "w_F": sol.w_F, "balance": sol.w,
        "conditions": conditions(params, regime, source=source),
        "notes": list(sol.notes),
    })
