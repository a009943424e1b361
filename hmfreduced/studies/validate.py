"""Three-way, term-by-term validation: full numerics vs reduced numerics vs closed forms.

For one parameter set and regime, every rate of every oscillator and the regime's amplitudes and
frequencies are computed three ways:

1. full: Eqs. (mot1)/(motn) under CVODE at rtol 1e-10 (:func:`hmfreduced.simulate`), with error bars;
2. reduced: Eqs. (m1a)/(mna)/(mea) under the same integrator (:func:`hmfreduced.reduced.simulate_reduced`);
3. closed forms: the harmonic-balance formulas of :mod:`hmfreduced.harmonic`, one value per source
   in ``harmonic.SOURCES`` (the paper's printed formulas, the consistent derivation, ...).

The *reduction error* (reduced - full) measures the hypotheses R = 1, decorrelated friction and
Kbar >> k; the *truncation error* (closed form - reduced) measures the truncation of the
harmonic-balance ansatz; the *total error* (closed form - full) is what a user of the formula sees.
For the Omega-set the errors are reported per oscillator relative to the RMS of the full values
over the Omega-set (individual rates cross zero at gamma_n = <gamma>, where a pointwise relative
error is meaningless), as their maximum and RMS.

Amplitudes are measured on the last periods of the window by a least-squares fit of
c0 + c1 tau + a cos(w tau) + b sin(w tau) (+ the second harmonic) with w = 1 - nu, the frequency of
the state in the frame of the force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import harmonic
from ..averaging import RATES
from ..params import Params
from ..regimes import classify
from ..solve.options import RunOptions
from ..solve.simulate import simulate, simulate_reduced
from .compare import Comparison, Row, render, rms, scalar_row, tag, vector_errors  # noqa: F401 (render, Row: API)
from .measure import FIT_PERIODS, FIT_SAMPLES, measure_amplitudes

__all__ = ["Validation", "validate", "render", "Row", "COLUMNS_DOC", "REDUCED_FORMS", "reduced_form_of",
           "VALIDATION_OPTIONS"]

TWO_PI = 2 * math.pi

# The reduced models the validation runs (hmfreduced.model.reduced FORMS): the first-order reduction
# (m1a)/(mna)/(mea) and the second-order one that keeps what it drops at O(sigma_gamma^2).
REDUCED_FORMS = ("two-body", "second-order")
# The reduced model whose harmonic balance each closed-form source solves; its truncation error is
# measured against that model. Sources not listed solve the first-order reduction.
_REDUCED_OF_SOURCE = {"second-order": "second-order"}


def reduced_form_of(source: str) -> str:
    """The reduced model whose harmonic balance a closed-form source solves.

    Parameters
    ----------
    source : str
        A source of :data:`hmfreduced.harmonic.SOURCES`.

    Returns
    -------
    str
        A form of :data:`REDUCED_FORMS`.
    """
    return _REDUCED_OF_SOURCE.get(source, REDUCED_FORMS[0])


COLUMNS_DOC = (
    "Columns: *full* numerics (CVODE rtol 1e-10) with *±* its averaging error; *reduced* numerics of "
    "the first-order reduction (*two-body*: Eqs. m1a/mna/mea) and of the *second-order* one; one column "
    "per closed-form source (*paper*: the formulas as printed; "
    "*derived*: the consistent derivation of `derivations/REPORT.md`; further sources as they exist). "
    "Errors: *reduction* = (reduced - full)/|full| (the hypotheses R = 1, decorrelated friction, "
    "Kbar >> k); *truncation* = (closed form - reduced)/|reduced| (the harmonic-balance ansatz; against "
    "the second-order reduced model for the second-order source, the first-order one otherwise); "
    "*total* = (closed form - full)/|full|. Rows `w_n^... max/rms` and `|eps_n| max`: max or RMS over "
    "the Omega-set of the per-oscillator error relative to the RMS of the reference values. The "
    "*sum rule* row gives sum_n w_n^Omega (exactly 0 in the dynamics) and the error left once the "
    "closed form's Omega-set mean is removed.")



@dataclass
class Validation(Comparison):
    """Result of :func:`validate`: the error budget (a :class:`~hmfreduced.studies.compare.Comparison`),
    per-oscillator data and the a-priori conditions.

    ``per_n`` holds arrays over the oscillators (shape (N,), index 0 = oscillator 1; ``eps_*`` shape (N-1,)):
    ``{rate}_full``, ``{rate}_full_err``, ``{rate}_reduced_{form}`` and ``{rate}_{source}`` for each rate in
    ("w_Omega", "w_Gamma", "w_F"), reduced model and closed-form source ("-" written "_"), ``eps_full``,
    ``eps_reduced_{form}``, ``eps_{source}``, ``gamma``. ``runs`` keeps the full and reduced
    :class:`~hmfreduced.Run` (keys "full" and the forms) and the closed-form solutions.
    """

    per_n: dict = None
    conditions: dict = None

    title = "validation"

    def header(self) -> list:
        """The case, the parameters, and the regime each model reached.

        Returns
        -------
        list of str
        """
        return [f"{self.name}: regime {self.regime} — {self.params!r}",
                f"  numerical regime: full {self.classification['full']['regime']}, "
                f"reduced {self.classification['reduced']['regime']}"]

    def extra(self) -> dict:
        """The per-oscillator arrays and the a-priori conditions, for the JSON.

        Returns
        -------
        dict
        """
        return {"per_n": self.per_n, "conditions": self.conditions}


def _vector_rows(label, fv, fe, rv: dict, closed: dict) -> list:
    """The max and RMS rows of one per-oscillator quantity over the Omega-set."""
    red = {m: vector_errors(a, fv) for m, a in rv.items()}
    trunc = {s: vector_errors(a, rv[reduced_form_of(s)]) for s, a in closed.items()}
    tot = {s: vector_errors(a, fv) for s, a in closed.items()}
    out = [Row(f"{label} max", float(np.max(np.abs(fv))), None if fe is None else float(np.max(fe)),
               {m: float(np.max(np.abs(a))) for m, a in rv.items()},
               {s: float(np.max(np.abs(a))) for s, a in closed.items()}, {m: e[0] for m, e in red.items()},
               {s: e[0] for s, e in trunc.items()}, {s: e[0] for s, e in tot.items()}, "max_n |err_n| / RMS_n")]
    if label.startswith("w_"):
        out.append(Row(f"{label} rms", rms(fv), None, {m: rms(a) for m, a in rv.items()},
                       {s: rms(a) for s, a in closed.items()}, {m: e[1] for m, e in red.items()},
                       {s: e[1] for s, e in trunc.items()}, {s: e[1] for s, e in tot.items()}, "RMS_n err_n / RMS_n"))
    return out


# The reduced models are integrated with DOP853 at the same tolerances: 2-5x cheaper than CVODE in
# regimes 1a/1b, and its error (~rtol) stays orders of magnitude below the reduction errors measured
# (>= 1e-7 relative); CVODE remains the full model's reference.
REDUCED_METHOD = "dop853"


#: The validation's reference settings: CVODE (the independent integrator) at rtol 1e-10.
VALIDATION_OPTIONS = RunOptions(method="cvode")


def validate(params: Params, regime: str, options: RunOptions | None = None, *, name: str = "custom",
             reduced_method: str | None = None, **overrides) -> Validation:
    """Full vs reduced vs every closed-form source of ``harmonic.SOURCES`` for ``regime``, term by term.

    Parameters
    ----------
    params : Params
    regime : {'1a', '1b', '2'}
        The regime whose closed forms are validated: rates Eqs. (35)/(36) (w1a1)/(w1a), (37)/(38) (w1b1)/(w1b),
        (39)/(40) (w21)/(w2); amplitudes (25) (A1b), (26) (nu1b), (27) (etar1b), (28) (eps1b), (32) (A2), (33) (nu2),
        (34) (r).
    options : RunOptions, optional
        The full model's run (default :data:`VALIDATION_OPTIONS`: CVODE, the reference, at rtol 1e-10); keyword
        ``overrides`` replace single fields. The reduced models run over the same transient and window with
        ``reduced_method`` (default :data:`REDUCED_METHOD` when the full model runs under CVODE, else the same).
    name : str
        Names the case in the result.

    Returns
    -------
    Validation
        The rows of the error budget; a model whose numerical regime differs from ``regime`` is listed in
        ``flagged``. The amplitudes are fitted on the last periods of the window
        (:func:`~hmfreduced.studies.measure.measure_amplitudes`).
    """
    if regime not in harmonic.REGIMES:
        raise ValueError(f"regime must be one of {', '.join(map(repr, harmonic.REGIMES))}, got {regime!r}")
    full, reds = _runs(params, RunOptions.build(VALIDATION_OPTIONS if options is None else options, **overrides),
                       reduced_method)
    closed = {src: harmonic.solve(params, regime, source=src) for src in harmonic.SOURCES}
    cls = {"full": classify(full).to_dict(), "reduced": classify(reds[REDUCED_FORMS[0]]).to_dict()}
    flagged = [f"the {which} model reached regime {cls[which]['regime']!r}, not the requested {regime!r} "
               f"({cls[which]['reason']}): the closed forms of {regime} do not apply here"
               for which in ("full", "reduced") if cls[which]["regime"] != regime]
    rows, per_n = _rate_rows(full, reds, closed)
    per_n["gamma"] = params.gamma
    amp_rows, amp_per_n = _amplitude_rows(full, reds, closed, regime)
    per_n.update(amp_per_n)
    return Validation(name=name, regime=regime, params=params, rows=rows + amp_rows, per_n=per_n, classification=cls,
                      conditions=harmonic.conditions(params, regime), flagged=flagged,
                      runs={"full": full, **reds, **closed})


def _runs(params: Params, opts: RunOptions, reduced_method: str | None):
    """The full run and the reduced runs over the same span, with samples of the last periods."""
    T0, W = opts.resolve(params)
    opts = opts.replace(transient=T0, window=W)
    if reduced_method is None:
        reduced_method = REDUCED_METHOD if opts.method == "cvode" else opts.method
    red_opts = opts if reduced_method == opts.method else opts.replace(method=reduced_method, dt=None,
                                                                       cvode_max_order=None)
    # a run continued from a Run/State (or given t0) starts at that time, not at 0
    t_start = opts.t0 if opts.t0 is not None else float(getattr(opts.initial, "t_end", 0.0))
    t_end = t_start + T0 + W
    t_eval = np.linspace(t_end - FIT_PERIODS * TWO_PI, t_end, FIT_PERIODS * FIT_SAMPLES + 1)
    full = simulate(params, opts, t_eval=t_eval)
    return full, {m: simulate_reduced(params, m, red_opts, t_eval=t_eval) for m in REDUCED_FORMS}


def _rate_rows(full, reds: dict, closed: dict):
    """Rows and per-oscillator arrays of the rates of Eq. (7), oscillator 1 and the Omega-set, and the sum rule."""
    rows, per_n = [], {}
    for w in RATES:
        fv, fe = getattr(full, w), getattr(full, w + "_err")
        rv = {m: np.asarray(getattr(run, w), dtype=float) for m, run in reds.items()}
        cv = {src: np.asarray(getattr(sol, w), dtype=float) for src, sol in closed.items()}
        sym = w[2:]
        rows.append(scalar_row(f"w_1^{sym}", float(fv[0]), float(fe[0]), {m: float(a[0]) for m, a in rv.items()},
                               {s: float(a[0]) for s, a in cv.items()}, reduced_form_of))
        rows += _vector_rows(f"w_n^{sym}", fv[1:], fe[1:], {m: a[1:] for m, a in rv.items()},
                             {s: a[1:] for s, a in cv.items()})
        if w == "w_Omega":
            # The exact sum rule sum_{n>=2} w_n^Omega = 0 (an average of a total derivative) which the
            # closed forms break at O(sigma^2): the error left once their Omega-set mean is removed.
            centred = {s: a[1:] - a[1:].mean() for s, a in cv.items()}
            rows.append(Row("w_n^Omega max, sum rule", float(np.sum(fv[1:])), None,
                            {m: float(np.sum(a[1:])) for m, a in rv.items()},
                            {s: float(np.sum(a[1:])) for s, a in cv.items()}, {m: None for m in rv},
                            {s: vector_errors(c, rv[reduced_form_of(s)][1:])[0] for s, c in centred.items()},
                            {s: vector_errors(c, fv[1:])[0] for s, c in centred.items()},
                            "values: sum_n w_n^Omega; errors: max_n |err_n| / RMS_n with the mean removed"))
        per_n.update({f"{w}_full": fv, f"{w}_full_err": fe})
        per_n.update({f"{w}_reduced_{tag(m)}": a for m, a in rv.items()})
        per_n.update({f"{w}_{tag(s)}": a for s, a in cv.items()})
    return rows, per_n


def _amplitude_rows(full, reds: dict, closed: dict, regime: str):
    """Rows of the regime's amplitudes and frequencies, measured and predicted (harmonic.MEASURED), and eps_n."""
    mf = measure_amplitudes(full, regime)
    mr = {m: measure_amplitudes(run, regime) for m, run in reds.items()}
    names = harmonic.MEASURED[regime]
    rows = [scalar_row(key, mf[key], None, {m: v[key] for m, v in mr.items()},
                       {s: float(sol.quantities.get(cname, math.nan)) for s, sol in closed.items()}, reduced_form_of)
            for key, cname in names.items() if key != "eps"]
    ce = {s: np.abs(np.asarray(sol.quantities[names["eps"]], dtype=float)) for s, sol in closed.items()}
    ef, er = np.abs(mf["eps"]), {m: np.abs(v["eps"]) for m, v in mr.items()}
    rows += _vector_rows("|eps_n|", ef, None, er, ce)
    per_n = {"eps_full": ef}
    per_n.update({f"eps_reduced_{tag(m)}": a for m, a in er.items()})
    per_n.update({f"eps_{tag(s)}": a for s, a in ce.items()})
    return rows, per_n
