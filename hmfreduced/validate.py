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

import csv
import io
import json
import math
from dataclasses import dataclass, field

import numpy as np

from ._io import finite_tree, json_default
from .full import order_parameter, simulate
from .options import RunOptions
from .params import Params, draw_gamma
from .reduced import simulate_reduced
from .regimes import classify

__all__ = ["CASES", "Case", "Row", "Validation", "case_params", "validate", "measure_amplitudes", "render",
           "COLUMNS_DOC"]

TWO_PI = 2 * math.pi
# periods at the end of the window sampled for amplitude fits, and samples per period
_FIT_PERIODS = 6
_FIT_SAMPLES = 64

# The reduced models the validation runs (hmfreduced.reduced FORMS): the first-order reduction
# (m1a)/(mna)/(mea) and the second-order one that keeps what it drops at O(sigma_gamma^2).
REDUCED_FORMS = ("two-body", "second-order")
# The reduced model whose harmonic balance each closed-form source solves; its truncation error is
# measured against that model. Sources not listed solve the first-order reduction.
_REDUCED_OF_SOURCE = {"second-order": "second-order"}


def reduced_form_of(source: str) -> str:
    """The reduced model (in :data:`REDUCED_FORMS`) whose harmonic balance ``source`` solves."""
    return _REDUCED_OF_SOURCE.get(source, REDUCED_FORMS[0])


def _tag(name: str) -> str:
    """A source or form name as part of a column or key name ("second-order" -> "second_order")."""
    return name.replace("-", "_")


@dataclass(frozen=True)
class Case:
    """A named parameter set from a figure caption of the paper (N = 100)."""

    name: str
    regime: str
    caption: str
    N: int = 100
    Kbar: float | None = None
    K: float | None = None
    F: float = 100.0
    gamma_mean: float = 0.2
    gamma_std: float = 0.05
    gamma1: float = 0.22
    seed: int = 1

    def params(self) -> Params:
        g = draw_gamma(self.N, self.gamma_mean, self.gamma_std, seed=self.seed, gamma1=self.gamma1)
        if self.Kbar is not None:
            return Params.from_Kbar(self.N, self.Kbar, self.F, g)
        return Params(N=self.N, K=self.K, F=self.F, gamma=g)


# Captions: Fig. 2 (regime 1a), Fig. 3 (1b, cases A/B/C), Fig. 4 (2: as Fig. 3 with F = 0.5 and
# gamma_1 = 10). Cases B and C quote K (not Kbar) in the caption; we take them as printed.
CASES = {c.name: c for c in [
    Case("fig2", "1a", "Kbar=10, F=100, <gamma>=0.2, sigma=0.05, gamma_1=0.22", Kbar=10.0),
    Case("fig3A", "1b", "case A: Kbar=0.8, <gamma>=0.2, F=100 (gamma as Fig. 2)", Kbar=0.8),
    Case("fig3B", "1b", "case B: K=3, <gamma>=2, sigma=0.5, gamma_1=1.6, F=100", K=3.0, gamma_mean=2.0,
         gamma_std=0.5, gamma1=1.6),
    Case("fig3C", "1b", "case C: K=1.2, <gamma>=0.2, F=100 (gamma as Fig. 2)", K=1.2),
    Case("fig4A", "2", "as Fig. 3A with F=0.5, gamma_1=10", Kbar=0.8, F=0.5, gamma1=10.0),
    Case("fig4B", "2", "as Fig. 3B with F=0.5, gamma_1=10", K=3.0, F=0.5, gamma_mean=2.0, gamma_std=0.5,
         gamma1=10.0),
    Case("fig4C", "2", "as Fig. 3C with F=0.5, gamma_1=10", K=1.2, F=0.5, gamma1=10.0),
]}


def case_params(name: str) -> Params:
    if name not in CASES:
        raise ValueError(f"unknown case {name!r}; known: {', '.join(CASES)}")
    return CASES[name].params()


# --------------------------------------------------------------------------- amplitude fits
def _fit_amplitudes(t, X, w):
    """Amplitude of the harmonic at angular frequency w in each column of X (shape (n_t, m)), fitted
    with mean, linear trend and second harmonic; returns amplitudes (m,) and means (m,)."""
    cols = np.column_stack([np.ones_like(t), t - t.mean(), np.cos(w * t), np.sin(w * t),
                            np.cos(2 * w * t), np.sin(2 * w * t)])
    coef, *_ = np.linalg.lstsq(cols, X, rcond=None)
    return np.hypot(coef[2], coef[3]), coef[0]


def _fit_amplitude(t, x, w):
    """:func:`_fit_amplitudes` for one series x(t): (amplitude, mean) as floats."""
    amp, mean = _fit_amplitudes(t, np.asarray(x)[:, None], w)
    return float(amp[0]), float(mean[0])


def measure_amplitudes(run, regime: str) -> dict:
    """Amplitudes and frequencies of ``regime`` measured on the run's trajectory samples.

    Returns a dict with, where the regime defines them: 'nu' (mean frequency of the Omega-set),
    'eta' (mean of tau - theta_1), 'eta_amp', 'A' (amplitude of Theta), 'a1' (amplitude of
    theta_1), 'eps' (per-oscillator amplitude (1b, 2) or value (1a) of eps_n, shape (N-1,)).
    """
    t, th = run.t, run.theta
    if t.size < 8:
        raise ValueError("the run holds no trajectory samples: pass t_eval over the last periods")
    nu = float(np.mean(run.frequency[1:]))
    w = 1.0 - nu
    R, Theta = order_parameter(th)
    Theta = np.unwrap(Theta)
    # keep Theta on the branch of the mean phase
    Theta += TWO_PI * np.round((th[:, 1:].mean(axis=1) - Theta).mean() / TWO_PI)
    eps = th[:, 1:] - Theta[:, None]
    eta_series = t - th[:, 0]
    out = {"nu": nu}
    if regime == "1a":
        out["eta"] = float(np.mean(eta_series))
        out["Phi"] = float(np.mean(t - Theta))
        out["eps"] = eps.mean(axis=0)
        return out
    A, _ = _fit_amplitude(t, Theta - nu * t, w)
    out["A"] = A
    amp, _ = _fit_amplitudes(t, eps, w)
    out["eps"] = amp
    if regime == "1b":
        a, m = _fit_amplitude(t, eta_series, w)
        out["eta"] = m
        out["eta_amp"] = a
    else:
        a1, _ = _fit_amplitude(t, th[:, 0] - nu * t, w)
        out["a1"] = a1
        out["r"] = (A / a1) ** 2 if a1 > 0 else float("nan")
    return out


# --------------------------------------------------------------------------- rows and rendering
def _num(v) -> float | None:
    """A finite float, or None (missing or not finite)."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class Row:
    """One quantity of the error budget: full and reduced numerics, each closed form, the errors.

    ``reduced`` and ``reduction_err`` map each reduced model of :data:`REDUCED_FORMS` to a value;
    ``closed``, ``truncation_err`` (against the source's reduced model, :func:`reduced_form_of`) and
    ``total_err`` map each source of :data:`harmonic.SOURCES` to a value. Errors are relative
    ((x - ref) / |ref|), or, for per-oscillator rows (``w_n^...``, ``|eps_n|``), the max or RMS over n
    of the per-n error relative to the RMS of the reference values (``note`` says which). None marks a value that does not exist (e.g. no error bar).
    """

    quantity: str
    full: float | None
    full_err: float | None
    reduced: dict
    closed: dict
    reduction_err: dict
    truncation_err: dict
    total_err: dict
    note: str = ""

    def to_dict(self) -> dict:
        """JSON-ready (None for non-finite numbers)."""
        return {"quantity": self.quantity, "full": _num(self.full), "full_err": _num(self.full_err),
                "reduced": {m: _num(v) for m, v in self.reduced.items()},
                "closed": {s: _num(v) for s, v in self.closed.items()},
                "reduction_err": {m: _num(v) for m, v in self.reduction_err.items()},
                "truncation_err": {s: _num(v) for s, v in self.truncation_err.items()},
                "total_err": {s: _num(v) for s, v in self.total_err.items()}, "note": self.note}

    @classmethod
    def from_dict(cls, d: dict) -> Row:
        return cls(**{k: d[k] for k in ("quantity", "full", "full_err", "reduced", "closed", "reduction_err",
                                        "truncation_err", "total_err")}, note=d.get("note", ""))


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


def _keys_of(rows, attr: str) -> tuple:
    out = []
    for r in rows:
        for s in getattr(r, attr):
            if s not in out:
                out.append(s)
    return tuple(out)


def _columns(forms, sources) -> list:
    """(CSV name, display header, getter, number format) of every column, in order."""
    cols = [("quantity", "quantity", lambda r: r.quantity, None),
            ("full", "full", lambda r: r.full, ".5e"),
            ("full_err", "±", lambda r: r.full_err, ".1e")]
    cols += [(f"reduced_{_tag(m)}", f"reduced {m}", (lambda r, m=m: r.reduced.get(m)), ".5e") for m in forms]
    cols += [(_tag(s), s, (lambda r, s=s: r.closed.get(s)), ".5e") for s in sources]
    cols += [(f"reduction_err_{_tag(m)}", f"reduction err {m}", (lambda r, m=m: r.reduction_err.get(m)), ".2e")
             for m in forms]
    cols += [(f"truncation_err_{_tag(s)}", f"truncation err {s}", (lambda r, s=s: r.truncation_err.get(s)), ".2e")
             for s in sources]
    cols += [(f"total_err_{_tag(s)}", f"total err {s}", (lambda r, s=s: r.total_err.get(s)), ".2e")
             for s in sources]
    return cols


def _cell(v, spec, missing="—") -> str:
    if spec is None:
        return str(v)
    v = _num(v)
    return missing if v is None else format(v, spec)


def render(rows, fmt: str) -> str:
    """The error-budget rows as ``fmt``: "markdown", "csv", "json" or "text" (a terminal table).

    One column per closed-form source present in the rows. CSV and JSON leave missing values empty
    or null (never NaN); markdown and text print them as "—".
    """
    rows = [r if isinstance(r, Row) else Row.from_dict(r) for r in rows]
    cols = _columns(_keys_of(rows, "reduced"), _keys_of(rows, "closed"))
    if fmt == "json":
        return json.dumps([r.to_dict() for r in rows], allow_nan=False)
    if fmt == "csv":
        buf = io.StringIO()
        wr = csv.writer(buf, lineterminator="\n")
        wr.writerow([c[0] for c in cols] + ["note"])
        for r in rows:
            wr.writerow([_cell(get(r), spec, missing="") if spec else get(r) for _, _, get, spec in cols] + [r.note])
        return buf.getvalue()
    if fmt == "markdown":
        lines = ["| " + " | ".join(c[1] for c in cols) + " |",
                 "|" + "|".join("---" if c[3] is None else "---:" for c in cols) + "|"]
        lines += ["| " + " | ".join(_cell(get(r), spec) for _, _, get, spec in cols) + " |" for r in rows]
        return "\n".join(lines)
    if fmt == "text":
        table = [[c[1] for c in cols]] + [[_cell(get(r), spec) for _, _, get, spec in cols] for r in rows]
        widths = [max(len(line[i]) for line in table) for i in range(len(cols))]
        return "\n".join("  " + "  ".join(cell.ljust(w) if i == 0 else cell.rjust(w)
                                          for i, (cell, w) in enumerate(zip(line, widths))) for line in table)
    raise ValueError(f"unknown format {fmt!r}; expected 'markdown', 'csv', 'json' or 'text'")


# --------------------------------------------------------------------------- validation
@dataclass
class Validation:
    """Result of :func:`validate`: rows of the error budget, per-oscillator data, the evidence.

    ``per_n`` holds arrays over the oscillators (shape (N,), index 0 = oscillator 1; ``eps_*`` shape
    (N-1,)): ``{rate}_full``, ``{rate}_full_err``, ``{rate}_reduced_{form}`` and ``{rate}_{source}`` for
    each rate in ("w_Omega", "w_Gamma", "w_F"), reduced model and closed-form source ("-" written "_"),
    ``eps_full``, ``eps_reduced_{form}``, ``eps_{source}``, ``gamma``. ``runs`` keeps the full and
    reduced :class:`~hmfreduced.Run` (keys "full" and the forms) and the closed-form solutions.
    """

    name: str
    regime: str
    params: Params
    rows: list
    per_n: dict
    classification: dict
    conditions: dict
    flagged: list = field(default_factory=list)
    runs: dict = field(default_factory=dict, repr=False)

    @property
    def sources(self) -> tuple:
        return _keys_of(self.rows, "closed")

    def row(self, quantity: str) -> Row:
        for r in self.rows:
            if r.quantity == quantity:
                return r
        raise KeyError(f"no row {quantity!r}; rows: {', '.join(r.quantity for r in self.rows)}")

    def table(self) -> str:
        """Readable terminal table."""
        lines = [f"{self.name}: regime {self.regime} — {self.params!r}"]
        lines += [f"  !!! {msg}" for msg in self.flagged]
        lines.append(f"  numerical regime: full {self.classification['full']['regime']}, "
                     f"reduced {self.classification['reduced']['regime']}")
        lines.append(render(self.rows, "text"))
        lines.append("  errors: reduction = reduced vs full, truncation = closed form vs reduced, total = closed form "
                     "vs full; relative, or for w_n/eps_n rows the per-n error over the RMS of the values "
                     "(max or RMS over n)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready (non-finite numbers as None)."""
        return finite_tree({"name": self.name, "regime": self.regime, "params": self.params.to_dict(),
                             "sources": list(self.sources), "rows": [r.to_dict() for r in self.rows],
                             "per_n": self.per_n, "classification": self.classification,
                             "conditions": self.conditions, "flagged": self.flagged})

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), default=json_default, allow_nan=False)

    def to_csv(self) -> str:
        return render(self.rows, "csv")


def _rel(a, b):
    if a is None or b is None or not np.isfinite(a) or not np.isfinite(b) or b == 0:
        return float("nan")
    return float((a - b) / abs(b))


def _vector_errors(a, b):
    """Per-n error of a vs b over the Omega-set, relative to the RMS of b: (max |.|, RMS)."""
    scale = float(np.sqrt(np.mean(b ** 2)))
    if scale == 0:
        return float("nan"), float("nan")
    e = (a - b) / scale
    return float(np.max(np.abs(e))), float(np.sqrt(np.mean(e ** 2)))


def _rms(a) -> float:
    return float(np.sqrt(np.mean(np.asarray(a) ** 2)))


# measured quantity -> name of the closed-form quantity, per regime (hmfreduced.harmonic)
_CLOSED_NAMES = {
    "1a": {"eta": "eta", "Phi": "Phi", "eps": "eps"},
    "1b": {"eta": "eta_mean", "eta_amp": "eta_amp", "A": "A", "nu": "nu", "eps": "eps_amp"},
    "2": {"A": "A", "nu": "nu", "a1": "a1", "r": "r", "eps": "eps_amp"},
}


def _scalar_row(quantity, full, full_err, reduced: dict, closed: dict, note="relative") -> Row:
    return Row(quantity, full, full_err, dict(reduced), dict(closed), {m: _rel(v, full) for m, v in reduced.items()},
               {s: _rel(v, reduced[reduced_form_of(s)]) for s, v in closed.items()},
               {s: _rel(v, full) for s, v in closed.items()}, note)


def _vector_rows(label, fv, fe, rv: dict, closed: dict) -> list:
    """The max and RMS rows of one per-oscillator quantity over the Omega-set."""
    red = {m: _vector_errors(a, fv) for m, a in rv.items()}
    trunc = {s: _vector_errors(a, rv[reduced_form_of(s)]) for s, a in closed.items()}
    tot = {s: _vector_errors(a, fv) for s, a in closed.items()}
    out = [Row(f"{label} max", float(np.max(np.abs(fv))), None if fe is None else float(np.max(fe)),
               {m: float(np.max(np.abs(a))) for m, a in rv.items()},
               {s: float(np.max(np.abs(a))) for s, a in closed.items()}, {m: e[0] for m, e in red.items()},
               {s: e[0] for s, e in trunc.items()}, {s: e[0] for s, e in tot.items()}, "max_n |err_n| / RMS_n")]
    if label.startswith("w_"):
        out.append(Row(f"{label} rms", _rms(fv), None, {m: _rms(a) for m, a in rv.items()},
                       {s: _rms(a) for s, a in closed.items()}, {m: e[1] for m, e in red.items()},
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
    """Full vs reduced vs every closed-form source of ``harmonic.SOURCES`` for ``regime``.

    ``options`` (default :data:`VALIDATION_OPTIONS`: CVODE, the reference, at rtol 1e-10) with
    keyword ``overrides`` (any :class:`~hmfreduced.options.RunOptions` field) set the full model's
    run; the reduced models run over the same transient and window with ``reduced_method``
    (default :data:`REDUCED_METHOD` when the full model runs under CVODE, else the same method);
    the amplitudes are fitted on
    trajectory samples of the last periods of the window (:func:`measure_amplitudes`). A run whose
    numerical regime differs from ``regime`` is listed in ``flagged``. Rates: Eqs. (w1a1)/(w1a),
    (w1b1)/(w1b), (w21)/(w2); amplitudes (A1b), (nu1b), (etar1b), (eps1b), (A2), (nu2), (r).
    """
    from . import harmonic

    if regime not in harmonic.REGIMES:
        raise ValueError(f"regime must be one of {', '.join(map(repr, harmonic.REGIMES))}, got {regime!r}")
    opts = RunOptions.build(VALIDATION_OPTIONS if options is None else options, **overrides)
    T0, W = opts.resolve(params)
    opts = opts.replace(transient=T0, window=W)
    if reduced_method is None:
        reduced_method = REDUCED_METHOD if opts.method == "cvode" else opts.method
    red_opts = opts if reduced_method == opts.method else opts.replace(method=reduced_method, dt=None,
                                                                       cvode_max_order=None)
    # a run continued from a Run/State (or given t0) starts at that time, not at 0
    t_start = opts.t0 if opts.t0 is not None else float(getattr(opts.initial, "t_end", 0.0))
    t_end = t_start + T0 + W
    t_eval = np.linspace(t_end - _FIT_PERIODS * TWO_PI, t_end, _FIT_PERIODS * _FIT_SAMPLES + 1)
    full = simulate(params, opts, t_eval=t_eval)
    reds = {m: simulate_reduced(params, m, red_opts, t_eval=t_eval) for m in REDUCED_FORMS}
    red = reds[REDUCED_FORMS[0]]
    closed = {src: harmonic.solve(params, regime, source=src) for src in harmonic.SOURCES}
    cls = {"full": classify(full).to_dict(), "reduced": classify(red).to_dict()}
    flagged = []
    for which in ("full", "reduced"):
        got = cls[which]["regime"]
        if got != regime:
            flagged.append(f"the {which} model reached regime {got!r}, not the requested {regime!r} "
                           f"({cls[which]['reason']}): the closed forms of {regime} do not apply here")
    conditions = harmonic.conditions(params, regime)

    rows, per_n = [], {}
    for w in ("w_Omega", "w_Gamma", "w_F"):
        fv, fe = getattr(full, w), getattr(full, w + "_err")
        rv = {m: np.asarray(getattr(run, w), dtype=float) for m, run in reds.items()}
        cv = {src: np.asarray(getattr(sol, w), dtype=float) for src, sol in closed.items()}
        sym = w[2:]
        rows.append(_scalar_row(f"w_1^{sym}", float(fv[0]), float(fe[0]), {m: float(a[0]) for m, a in rv.items()},
                                {s: float(a[0]) for s, a in cv.items()}))
        rows += _vector_rows(f"w_n^{sym}", fv[1:], fe[1:], {m: a[1:] for m, a in rv.items()},
                             {s: a[1:] for s, a in cv.items()})
        if w == "w_Omega":
            # The exact sum rule sum_{n>=2} w_n^Omega = 0 (an average of a total derivative) which the
            # closed forms break at O(sigma^2): the error left once their Omega-set mean is removed.
            centred = {s: a[1:] - a[1:].mean() for s, a in cv.items()}
            rows.append(Row("w_n^Omega max, sum rule", float(np.sum(fv[1:])), None,
                            {m: float(np.sum(a[1:])) for m, a in rv.items()},
                            {s: float(np.sum(a[1:])) for s, a in cv.items()}, {m: None for m in rv},
                            {s: _vector_errors(c, rv[reduced_form_of(s)][1:])[0] for s, c in centred.items()},
                            {s: _vector_errors(c, fv[1:])[0] for s, c in centred.items()},
                            "values: sum_n w_n^Omega; errors: max_n |err_n| / RMS_n with the mean removed"))
        per_n.update({f"{w}_full": fv, f"{w}_full_err": fe})
        per_n.update({f"{w}_reduced_{_tag(m)}": a for m, a in rv.items()})
        per_n.update({f"{w}_{_tag(s)}": a for s, a in cv.items()})
    per_n["gamma"] = params.gamma

    mf = measure_amplitudes(full, regime)
    mr = {m: measure_amplitudes(run, regime) for m, run in reds.items()}
    names = _CLOSED_NAMES[regime]
    for key, cname in names.items():
        if key != "eps":
            rows.append(_scalar_row(key, mf[key], None, {m: v[key] for m, v in mr.items()},
                                    {s: float(sol.quantities.get(cname, math.nan)) for s, sol in closed.items()}))
    ce = {s: np.abs(np.asarray(sol.quantities[names["eps"]], dtype=float)) for s, sol in closed.items()}
    ef, er = np.abs(mf["eps"]), {m: np.abs(v["eps"]) for m, v in mr.items()}
    rows += _vector_rows("|eps_n|", ef, None, er, ce)
    per_n["eps_full"] = ef
    per_n.update({f"eps_reduced_{_tag(m)}": a for m, a in er.items()})
    per_n.update({f"eps_{_tag(s)}": a for s, a in ce.items()})
    return Validation(name=name, regime=regime, params=params, rows=rows, per_n=per_n, classification=cls,
                      conditions=conditions, flagged=flagged, runs={"full": full, **reds, **closed})
