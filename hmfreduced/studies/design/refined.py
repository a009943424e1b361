"""A design's objective on the numerical harmonic balance of the second-order reduction, converged in the harmonics.

The closed forms the optimiser works on are the one-harmonic solution of the reduced model: Eqs. (37)/(38)
(w1b1)/(w1b) and (39)/(40) (w21)/(w2) with the second-order effective damping. In regime 2 their ansatz (30) is
truncated in F/Kbar, and outside the condition F << Kbar of Eq. (29) that truncation is the prediction's largest error
(docs/findings.md Sect. 14.5: 1.1 % at Fig. 4A's receive-F design, where the second-order reduced model integrated in
time is within 3e-7 of the full model). :func:`refine` solves the same second-order reduction by harmonic balance
(:func:`hmfreduced.harmonic.balance.solve`, ``form="second-order"``) with H = 1, 2, 3, ... harmonics until the rates
of Eq. (7) (rate) stop changing, and evaluates the objective on them: the design's prediction without the ansatz's
truncation, at ~0.1 s for N = 100. The optimum itself is still found on the closed forms (their gradients are exact
and cheap); the refined value is what the full model is judged against (:func:`~.verification.verify`).
"""

from __future__ import annotations

import numpy as np

from ...harmonic import balance as hb
from ...params import Params
from .objectives import objective_value

__all__ = ["refine", "RATES_TOL", "MAX_H"]

# The harmonics have converged when no rate changes by more than this fraction of the largest rate between H and
# H + 1: the orbits are analytic, their harmonics fall geometrically (by ~1e-3 per harmonic at Fig. 4A), and 1e-10
# is ~2 decades above the Newton tolerance's effect on the rates (harmonic.balance.NEWTON_TOL = 1e-12).
RATES_TOL = 1e-10
# The last H tried: at the paper's panels the rates converge by H = 3-6; more harmonics than this signal an orbit the
# reduction does not describe (a phase slip, a near-resonance), which the refined value should not hide.
MAX_H = 16


def refine(params: Params, regime: str, objective: str, S) -> dict:
    """The objective of a design on the second-order reduction solved by harmonic balance to convergence in H.

    Parameters
    ----------
    params : Params
        The model with the designed damping.
    regime : {"1a", "1b", "2"}
    objective : str
        One of :data:`~.objectives.OBJECTIVES`.
    S : sequence of int
        The set (paper numbering, n >= 2).

    Returns
    -------
    dict
        "predicted" (the objective, NaN without a converged solution), "H" (harmonics of the last solution),
        "change" (the largest change of a rate between the last two H, relative to the largest rate), "converged"
        (change <= :data:`RATES_TOL`), "reason" (None, or why there is no refined value), "rates" (w_Omega,
        w_Gamma, w_F, each shape (N,)), "method".

    Examples
    --------
    >>> import hmfreduced as h
    >>> p = h.Params.from_Kbar(12, 0.8, 0.5, h.draw_gamma(12, 0.2, 0.05, seed=1, gamma1=10.0))
    >>> r = refine(p, "2", "receive-F", (2, 3))
    >>> r["converged"], r["H"] <= 8
    (True, True)
    """
    method = "harmonic balance of the second-order reduction (harmonic.balance, form='second-order')"
    prev, H, change, reason = None, 0, float("nan"), None
    for H in range(1, MAX_H + 1):
        sol = hb.solve(params, regime, H, form="second-order")
        if sol.reason is not None:
            reason = f"no harmonic-balance solution at H = {H}: {sol.reason}"
            break
        rates = np.array(sol.rates())
        if prev is not None:
            change = float(np.max(np.abs(rates - prev)) / max(np.max(np.abs(rates)), np.finfo(float).tiny))
            if change <= RATES_TOL:
                break
        prev = rates
    else:
        reason = f"the rates did not converge in {MAX_H} harmonics (last change {change:.2g} of the largest rate)"
    if reason is not None or prev is None:
        nan = np.full(params.N, np.nan)
        return {"predicted": float("nan"), "H": H, "change": change, "converged": False, "reason": reason,
                "rates": {"w_Omega": nan, "w_Gamma": nan, "w_F": nan}, "method": method}
    value, _ = objective_value(objective, S, *rates)
    return {"predicted": value, "H": H, "change": change, "converged": True, "reason": None,
            "rates": dict(zip(("w_Omega", "w_Gamma", "w_F"), rates)), "method": method}
