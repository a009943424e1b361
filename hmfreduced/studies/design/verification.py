"""The full model's verdict on a design: the objective it reaches there beside the prediction, the baselines run
the same way, and a derivative-free optimum of the full model itself.

The full model is Eqs. (4) (mot1) and (5) (motn), integrated by :func:`hmfreduced.simulate`; its stationary rates
of Eq. (7) (rate) carry error bars from the sub-window averages, which :func:`~.objectives.objective_value`
propagates to the objective. The regime the run reaches is decided by :func:`hmfreduced.classify`: a design is
only meaningful in the regime it was designed for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..._checks import check_int
from ..._io import finite_tree
from ...regimes import classify
from ...solve.simulate import simulate
from ..compare import rel, rms
from .constraints import bounds, equalities
from .core import Design
from .objectives import SUMMED, objective_value
from .problem import build

__all__ = ["Verification", "verify", "FullModelOptimum", "full_model_optimum", "GOAL"]

#: The goal of issue 25: the full model's objective within 1 % of the design's prediction.
GOAL = 0.01
# COBYQA's trust region, as fractions of the bounds' range: it starts at a tenth of it (the designs' levels are
# that far apart) and stops at 1e-6 of it, where the full model's averaging errors (~1e-9 relative) still resolve
# the objective.
INITIAL_RADIUS = 0.1
FINAL_RADIUS = 1e-6


@dataclass(frozen=True)
class Verification:
    """A design and its baselines run through the full model (Eqs. (4)/(5)).

    Attributes
    ----------
    design : Design
    full, full_err : float
        The objective the full model reaches at the design, and its error bar (from the run's averaging errors).
    error : float
        ``(full - predicted) / |predicted|``, against the closed forms' prediction.
    error_rms : float
        (full - predicted) over the objective's natural scale: ``|S|`` times the RMS over the Omega-set of the full
        model's rate the objective sums (w_n^Gamma, w_n^F or w_n^Omega; for a pattern w_n^Omega), the measure of
        docs/findings.md for rates that cross zero; ``|full|`` for absorb and share.
    within_goal : bool
        The full model within :data:`GOAL` of the design's best prediction (:attr:`Design.best_prediction`: the
        harmonic balance's when it converged, else the closed forms').
    regime, reason : str
        The regime :func:`hmfreduced.classify` finds, and why.
    rates : dict of str -> ndarray, shape (N,)
        Full-model w_Omega, w_Gamma, w_F and their errors (``*_err``).
    baselines : dict
        Per baseline: predicted, full, full_err, regime.
    error_refined : float
        ``(full - refined) / |refined|`` against :attr:`Design.refined`'s prediction (NaN without one).
    """

    design: Design
    full: float
    full_err: float
    error: float
    error_rms: float
    within_goal: bool
    regime: str
    reason: str
    rates: dict
    baselines: dict
    error_refined: float = float("nan")

    def beats(self, baseline: str) -> bool | None:
        """The design's full-model objective better than the baseline's by more than both error bars.

        Parameters
        ----------
        baseline : {"uniform", "random"}

        Returns
        -------
        bool or None
            None when the baseline was not run.
        """
        b = self.baselines.get(baseline)
        if not b or b.get("full") is None:
            return None
        margin = self.full_err + b["full_err"]
        return (self.full - b["full"] > margin) if self.design.sense == "max" else (b["full"] - self.full > margin)

    def to_dict(self) -> dict:
        """JSON-ready: the design's record, the full model's objective and rates, the baselines' verdicts.

        Returns
        -------
        dict
        """
        return finite_tree({"design": self.design.to_dict(), "full": self.full, "full_err": self.full_err,
                            "error": self.error, "error_rms": self.error_rms, "error_refined": self.error_refined,
                            "within_goal": self.within_goal,
                            "regime": self.regime, "reason": self.reason, "rates": self.rates,
                            "baselines": self.baselines, "beats": {b: self.beats(b) for b in self.baselines}})

    def __str__(self) -> str:
        d = self.design
        refined = "" if np.isnan(self.error_refined) else f"; refined {self.error_refined:+.2e}"
        lines = [str(d), f"  full model: {self.full:.6g} +- {self.full_err:.2g} (predicted {d.predicted:.6g}: "
                 f"{self.error:+.3%}, on the rates' scale {self.error_rms:+.2%}{refined}; goal {GOAL:.0%}: "
                 f"{'met' if self.within_goal else 'NOT met'}); regime "
                 f"{self.regime}" + ("" if self.regime == d.regime else f" (designed for {d.regime}: {self.reason})")]
        for b, v in self.baselines.items():
            lines.append(f"  baseline {b} in the full model: {v['full']:.6g} (regime {v['regime']}); design beats it: "
                         f"{self.beats(b)}")
        return "\n".join(lines)


def _full_objective(d: Design, run) -> tuple[float, float]:
    v, e = objective_value(d.objective, d.S, run.w_Omega, run.w_Gamma, run.w_F,
                           errors=(run.w_Omega_err, run.w_Gamma_err, run.w_F_err))
    return v, (e if e is not None else float("nan"))


def _rates_scale(d: Design, run, full: float) -> float:
    """The objective's natural scale in the full model (see :attr:`Verification.error_rms`)."""
    key = SUMMED.get(d.objective)
    if key is None:
        return abs(full)
    return (1 if d.objective == "pattern" else len(d.S)) * rms(getattr(run, key)[1:])


def _error(full: float, predicted: float) -> float:
    return rel(full, predicted) if predicted != 0 else float("inf")


def verify(d: Design, options=None, *, baselines: bool = True, **overrides) -> Verification:
    """Run a design (and its baselines) through the full model, Eqs. (4) (mot1) and (5) (motn).

    Parameters
    ----------
    d : Design
    options : RunOptions, optional
        Run options of :func:`hmfreduced.simulate` (defaults: DOP853 at rtol 1e-10, transient 60/min(gamma)).
    baselines : bool
        Also run the uniform and random baselines (two more runs).
    **overrides
        Single run options (``transient=``, ``window=``, ``initial=`` ...).

    Returns
    -------
    Verification
    """
    if not isinstance(d, Design):
        raise ValueError(f"verify needs a Design, got {type(d).__name__}")
    run = simulate(d.params, options, **overrides)
    c = classify(run)
    full, err = _full_objective(d, run)
    error = _error(full, d.predicted)
    error_refined = _error(full, d.refined["predicted"]) if d.refined is not None and d.refined["converged"] else math.nan
    scale = _rates_scale(d, run, full)
    error_rms = (full - d.predicted) / scale if scale > 0 else float("inf")
    rates = {k: getattr(run, k) for k in ("w_Omega", "w_Gamma", "w_F", "w_Omega_err", "w_Gamma_err", "w_F_err")}
    out = {}
    for name, b in (d.baselines.items() if baselines else ()):
        if "gamma" not in b:
            continue
        rb = simulate(d.params.replace(gamma=b["gamma"]), options, **overrides)
        fb, eb = _full_objective(d, rb)
        out[name] = {"predicted": b["predicted"], "full": fb, "full_err": eb, "regime": classify(rb).regime}
    within = abs(_error(full, d.best_prediction)) <= GOAL
    return Verification(d, full, err, error, error_rms, bool(within), c.regime, c.reason, rates, out, error_refined)


@dataclass(frozen=True)
class FullModelOptimum:
    """A derivative-free optimum of the full model's own objective (:func:`full_model_optimum`).

    Attributes
    ----------
    gamma : ndarray, shape (N,)
    full : float
        The full model's objective there.
    design_full : float
        The full model's objective at the closed-form design.
    gap : float
        ``(full - design_full) / |design_full|``, signed so that > 0 means the full-model optimum is better.
    nfev : int
    regime : str
        The classifier's regime at the full-model optimum.
    message : str
    """

    gamma: np.ndarray
    full: float
    design_full: float
    gap: float
    nfev: int
    regime: str
    message: str

    def to_dict(self) -> dict:
        """JSON-ready (lists; None for non-finite numbers).

        Returns
        -------
        dict
        """
        return finite_tree({"gamma": self.gamma, "full": self.full, "design_full": self.design_full, "gap": self.gap,
                            "nfev": self.nfev, "regime": self.regime, "message": self.message})


def full_model_optimum(d: Design, options=None, *, maxfev: int = 200, start: str = "uniform",
                       **overrides) -> FullModelOptimum:
    """Optimise the design's objective on the full model itself, derivative-free (COBYQA), for small N.

    The closed forms are not used: every evaluation is one run of :func:`hmfreduced.simulate`, under the design's
    bounds and linear and sigma constraints (the regime's conditions are not imposed; the classifier checks the
    result). It starts from the best uniform damping (``start="uniform"``, independent of the design) or from the
    design (``start="design"``).

    Parameters
    ----------
    d : Design
    options : RunOptions, optional
    maxfev : int
        Runs of the full model allowed.
    start : {"uniform", "design"}
    **overrides
        Single run options.

    Returns
    -------
    FullModelOptimum
    """
    if not isinstance(d, Design):
        raise ValueError(f"full_model_optimum needs a Design, got {type(d).__name__}")
    if d.objective == "pattern":
        raise ValueError("full_model_optimum optimises a scalar objective; 'pattern' is a margin over all oscillators")
    maxfev = check_int("maxfev", maxfev, minimum=2)
    if start not in ("uniform", "design"):
        raise ValueError(f"start must be 'uniform' or 'design', got {start!r}")
    if start == "uniform" and "gamma" not in d.baselines["uniform"]:
        raise ValueError(f"no uniform baseline to start from ({d.baselines['uniform'].get('reason')}); use "
                         f"start='design'")
    c = d.constraints
    p = build(d.params, d.regime, d.objective, d.S, sense=d.sense, bounds=c["bounds"], mean=c["mean"],
              total=c["total"], gamma1=c["gamma1"], gamma1_bounds=c["gamma1_bounds"], sigma=c["sigma"],
              conditions="none", source=d.source)
    x0 = p.x_of(p.point(np.asarray(d.baselines["uniform"]["gamma"] if start == "uniform" else d.gamma)))
    sgn = -1.0 if d.sense == "max" else 1.0
    design_full, _ = _full_objective(d, simulate(d.params, options, **overrides))
    scale = abs(design_full) if design_full != 0 else 1.0
    lo, hi = bounds(p)
    nfev = [0]

    def f(x):
        nfev[0] += 1
        run = simulate(d.params.replace(gamma=p.gamma(np.clip(x, lo, hi))[:p.N]), options, **overrides)
        return sgn * _full_objective(d, run)[0] / scale

    cons = [optimize.NonlinearConstraint(lambda x: equalities(p, p.gamma(x))[0], 0.0, 0.0,
                                         jac=lambda x: p.xgrad(equalities(p, p.gamma(x))[1]))]
    if equalities(p, p.gamma(x0))[0].size == 0:
        cons = []
    res = optimize.minimize(f, x0, method="COBYQA", bounds=optimize.Bounds(lo, hi), constraints=cons,
                            options={"maxfev": maxfev, "initial_tr_radius": INITIAL_RADIUS * (p.hi - p.lo),
                                     "final_tr_radius": FINAL_RADIUS * (p.hi - p.lo)})
    gamma = p.gamma(np.clip(res.x, lo, hi))[:p.N]
    run = simulate(d.params.replace(gamma=gamma), options, **overrides)
    full, _ = _full_objective(d, run)
    return FullModelOptimum(gamma, full, design_full, sgn * (design_full - full) / scale, nfev[0], classify(run).regime,
                            str(res.message))
