"""Three-way, term-by-term validation: full numerics vs reduced numerics vs closed forms.

For one parameter set and regime, every rate of every oscillator and the regime's amplitudes and
frequencies are computed three ways:

1. full: Eqs. (mot1)/(motn) under CVODE at rtol 1e-10 (:func:`hmfreduced.simulate`), with error bars;
2. reduced: Eqs. (m1a)/(mna)/(mea) under the same integrator (:func:`hmfreduced.reduced.simulate_reduced`);
3. analytic: the harmonic-balance closed forms (:mod:`hmfreduced.harmonic`).

The *reduction error* (reduced - full) measures the hypotheses R = 1, decorrelated friction and
Kbar >> k; the *harmonic-balance error* (analytic - reduced) measures the truncation of the ansatz.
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

from .full import order_parameter, simulate
from .params import Params, draw_gamma
from .reduced import simulate_reduced
from .regimes import classify

__all__ = ["CASES", "Case", "Validation", "case_params", "validate", "measure_amplitudes"]

TWO_PI = 2 * math.pi
# periods at the end of the window sampled for amplitude fits, and samples per period
_FIT_PERIODS = 6
_FIT_SAMPLES = 64

# The sources beyond "paper" and "derived" (hmfreduced.harmonic.SOURCES), each with the reduced model its
# harmonic balance solves: the reduction/truncation split of "second-order" is measured against the
# second-order reduced model, that of "consistent" (first-order Theta) against (m1a)/(mna)/(mea).
_EXTRA_SOURCES = {"consistent": "reduced two-body", "second-order": "reduced second-order"}
_EXTRA_COLUMNS = ["reduced_second_order", "reduction_err_second_order"] + [
    f"{c}_{s.replace('-', '_')}" for s in _EXTRA_SOURCES for c in ("analytic", "hb_err", "total_err")]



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


# --------------------------------------------------------------------------- validation
@dataclass
class Validation:
    """Result of :func:`validate`: rows of the error budget, per-oscillator data, the evidence."""

    name: str
    regime: str
    params: Params
    rows: list
    per_n: dict
    classification: dict
    conditions: dict
    flagged: list = field(default_factory=list)
    runs: dict = field(default_factory=dict, repr=False)

    COLUMNS = ("quantity", "full", "full_err", "reduced", "analytic", "derived", "reduction_err", "hb_err",
               "hb_err_derived", "total_err", "total_err_derived", "note") + tuple(_EXTRA_COLUMNS)

    def table(self) -> str:
        """Readable terminal table."""
        head = f"{self.name}: regime {self.regime} — {self.params!r}"
        lines = [head]
        for msg in self.flagged:
            lines.append(f"  !!! {msg}")
        lines.append(f"  numerical regime: full {self.classification['full']['regime']}, "
                     f"reduced {self.classification['reduced']['regime']}")
        fmt = "  {:<16s} {:>13s} {:>8s} {:>13s} {:>13s} {:>13s} {:>10s} {:>10s} {:>10s} {:>10s} {:>10s}" \
              " {:>10s} {:>10s} {:>10s} {:>10s}"
        lines.append(fmt.format("quantity", "full", "+-", "reduced", "paper", "derived", "reduct.err",
                                "HB paper", "HB derived", "tot paper", "tot deriv", "tot consis", "red. 2nd",
                                "HB 2nd", "tot 2nd"))
        for r in self.rows:
            def f(v, spec=".5e"):
                return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)
            lines.append(fmt.format(r["quantity"], f(r["full"]), f(r["full_err"], ".1e"), f(r["reduced"]),
                                    f(r["analytic"]), f(r["derived"]), f(r["reduction_err"], ".2e"),
                                    f(r["hb_err"], ".2e"), f(r["hb_err_derived"], ".2e"), f(r["total_err"], ".2e"),
                                    f(r["total_err_derived"], ".2e"), f(r.get("total_err_consistent"), ".2e"),
                                    f(r.get("reduction_err_second_order"), ".2e"),
                                    f(r.get("hb_err_second_order"), ".2e"), f(r.get("total_err_second_order"), ".2e")))
        lines.append("  errors: reduction = reduced vs full, HB = closed form vs reduced, tot = closed form vs full "
                     "('2nd': the second-order reduced model and closed forms); "
                     "relative, or for w_n/eps_n rows the per-n error over the RMS of the values (max or RMS over n)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"name": self.name, "regime": self.regime, "params": self.params.to_dict(), "rows": self.rows,
                "per_n": {k: np.asarray(v).tolist() for k, v in self.per_n.items()},
                "classification": self.classification, "conditions": self.conditions, "flagged": self.flagged}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), default=float)

    def to_csv(self) -> str:
        buf = io.StringIO()
        wr = csv.DictWriter(buf, fieldnames=self.COLUMNS, extrasaction="ignore")
        wr.writeheader()
        for r in self.rows:
            wr.writerow(r)
        return buf.getvalue()


def _rel(a, b):
    if a is None or b is None or not np.isfinite(a) or not np.isfinite(b) or b == 0:
        return float("nan")
    return float((a - b) / abs(b))


def _vector_errors(a, b):
    """Per-n error of a vs b over the Omega-set, relative to the RMS of b: (max |.|, RMS)."""
    scale = float(np.sqrt(np.mean(b ** 2)))
    if scale == 0:
        return float("nan"), float("nan"), np.full(b.shape, np.nan)
    e = (a - b) / scale
    return float(np.max(np.abs(e))), float(np.sqrt(np.mean(e ** 2))), e


def _extra_columns(rows, vals: dict) -> None:
    """Add the columns of _EXTRA_COLUMNS to ``rows`` from ``vals[quantity][which]`` (a float or an
    Omega-set array; which in full, the reduced models and the sources), errors as in the other columns."""
    for r in rows:
        v = vals.get(r["quantity"])
        if v is None:
            continue
        kind = v["kind"]

        def err(a, b):
            if kind == "scalar":
                return _rel(a, b)
            if kind == "sum rule":
                return _vector_errors(a - a.mean(), b)[0]
            return _vector_errors(a, b)[0 if kind == "max" else 1]

        r["reduced_second_order"] = v["value"](v["reduced second-order"])
        r["reduction_err_second_order"] = None if kind == "sum rule" else err(v["reduced second-order"], v["full"])
        for src, red_form in _EXTRA_SOURCES.items():
            tag = src.replace("-", "_")
            r[f"analytic_{tag}"] = v["value"](v[src])
            r[f"hb_err_{tag}"] = err(v[src], v[red_form])
            r[f"total_err_{tag}"] = err(v[src], v["full"])


# measured quantity -> name of the closed-form quantity, per regime (hmfreduced.harmonic)
_ANALYTIC_NAMES = {
    "1a": {"eta": "eta", "Phi": "Phi", "eps": "eps"},
    "1b": {"eta": "eta_mean", "eta_amp": "eta_amp", "A": "A", "nu": "nu", "eps": "eps_amp"},
    "2": {"A": "A", "nu": "nu", "a1": "a1", "r": "r", "eps": "eps_amp"},
}


def validate(params: Params, regime: str, *, name: str = "custom", transient=None, window=None,
             rtol: float = 1e-10, atol: float = 1e-12, method: str = "cvode", initial="rest",
             progress=False) -> Validation:
    """Full vs reduced vs closed forms (the paper's printed and the consistent derived ones) for ``regime``.

    The full and reduced models run with the same integrator settings; the amplitudes are fitted on
    trajectory samples of the last periods of the window (:func:`measure_amplitudes`). A run whose
    numerical regime differs from ``regime`` is listed in ``flagged``.
    """
    from . import harmonic
    from .integrate import default_transient, default_window

    if regime not in ("1a", "1b", "2"):
        raise ValueError(f"regime must be '1a', '1b' or '2', got {regime!r}")
    T0 = default_transient(params) if transient is None else transient
    W = default_window() if window is None else window
    t_end = T0 + W
    t_eval = np.linspace(t_end - _FIT_PERIODS * TWO_PI, t_end, _FIT_PERIODS * _FIT_SAMPLES + 1)
    opts = dict(transient=T0, window=W, rtol=rtol, atol=atol, method=method, initial=initial, progress=progress,
                t_eval=t_eval)
    full = simulate(params, **opts)
    red = simulate_reduced(params, **opts)
    ana = {src: harmonic.solve(params, regime, source=src) for src in harmonic.SOURCES}
    red2 = simulate_reduced(params, form="second-order", **opts)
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
        fv, fe, rv = getattr(full, w), getattr(full, w + "_err"), getattr(red, w)
        av = {src: np.asarray(getattr(a, w), dtype=float) for src, a in ana.items()}
        sym = w.replace("w_", "")
        rows.append({"quantity": f"w_1^{sym}", "full": float(fv[0]), "full_err": float(fe[0]),
                     "reduced": float(rv[0]), "analytic": float(av["paper"][0]), "derived": float(av["derived"][0]),
                     "reduction_err": _rel(rv[0], fv[0]), "hb_err": _rel(av["paper"][0], rv[0]),
                     "hb_err_derived": _rel(av["derived"][0], rv[0]), "total_err": _rel(av["paper"][0], fv[0]),
                     "total_err_derived": _rel(av["derived"][0], fv[0]), "note": "relative"})
        rmax, rrms, _ = _vector_errors(rv[1:], fv[1:])
        h = {src: _vector_errors(a[1:], rv[1:]) for src, a in av.items()}
        tot = {src: _vector_errors(a[1:], fv[1:]) for src, a in av.items()}
        rows.append({"quantity": f"w_n^{sym} max", "full": float(np.max(np.abs(fv[1:]))),
                     "full_err": float(np.max(fe[1:])), "reduced": float(np.max(np.abs(rv[1:]))),
                     "analytic": float(np.max(np.abs(av["paper"][1:]))),
                     "derived": float(np.max(np.abs(av["derived"][1:]))), "reduction_err": rmax,
                     "hb_err": h["paper"][0], "hb_err_derived": h["derived"][0], "total_err": tot["paper"][0],
                     "total_err_derived": tot["derived"][0], "note": "max_n |err_n| / RMS_n"})
        rows.append({"quantity": f"w_n^{sym} rms", "full": float(np.sqrt(np.mean(fv[1:] ** 2))), "full_err": None,
                     "reduced": float(np.sqrt(np.mean(rv[1:] ** 2))),
                     "analytic": float(np.sqrt(np.mean(av["paper"][1:] ** 2))),
                     "derived": float(np.sqrt(np.mean(av["derived"][1:] ** 2))), "reduction_err": rrms,
                     "hb_err": h["paper"][1], "hb_err_derived": h["derived"][1], "total_err": tot["paper"][1],
                     "total_err_derived": tot["derived"][1], "note": "RMS_n err_n / RMS_n"})
        if w == "w_Omega":
            # The exact sum rule sum_{n>=2} w_n^Omega = 0 (an average of a total derivative) which the
            # closed forms break at O(sigma^2): the error left once their Omega-set mean is removed.
            h0 = {src: _vector_errors(a[1:] - a[1:].mean(), rv[1:]) for src, a in av.items()}
            rows.append({"quantity": "w_n^Omega max, sum rule", "full": float(np.sum(fv[1:])), "full_err": None,
                         "reduced": float(np.sum(rv[1:])), "analytic": float(np.sum(av["paper"][1:])),
                         "derived": float(np.sum(av["derived"][1:])), "reduction_err": None,
                         "hb_err": h0["paper"][0], "hb_err_derived": h0["derived"][0],
                         "total_err": _vector_errors(av["paper"][1:] - av["paper"][1:].mean(), fv[1:])[0],
                         "total_err_derived": _vector_errors(av["derived"][1:] - av["derived"][1:].mean(), fv[1:])[0],
                         "note": "values: sum_n w_n^Omega; errors: max_n |err_n| / RMS_n with the mean removed"})
        per_n.update({f"{w}_full": fv, f"{w}_full_err": fe, f"{w}_reduced": rv, f"{w}_analytic": av["paper"],
                      f"{w}_derived": av["derived"]})
    per_n["gamma"] = params.gamma

    mf, mr = measure_amplitudes(full, regime), measure_amplitudes(red, regime)
    names = _ANALYTIC_NAMES[regime]
    for key, aname in names.items():
        if key == "eps":
            continue
        a, d = float(ana["paper"].quantities[aname]), float(ana["derived"].quantities[aname])
        rows.append({"quantity": key, "full": mf[key], "full_err": None, "reduced": mr[key], "analytic": a,
                     "derived": d, "reduction_err": _rel(mr[key], mf[key]), "hb_err": _rel(a, mr[key]),
                     "hb_err_derived": _rel(d, mr[key]), "total_err": _rel(a, mf[key]),
                     "total_err_derived": _rel(d, mf[key]), "note": "relative"})
    ea = {src: np.abs(np.asarray(a.quantities[names["eps"]], dtype=float)) for src, a in ana.items()}
    ef, er = np.abs(mf["eps"]), np.abs(mr["eps"])
    rmax, _, _ = _vector_errors(er, ef)
    rows.append({"quantity": "|eps_n| max", "full": float(ef.max()), "full_err": None, "reduced": float(er.max()),
                 "analytic": float(ea["paper"].max()), "derived": float(ea["derived"].max()), "reduction_err": rmax,
                 "hb_err": _vector_errors(ea["paper"], er)[0], "hb_err_derived": _vector_errors(ea["derived"], er)[0],
                 "total_err": _vector_errors(ea["paper"], ef)[0], "total_err_derived": _vector_errors(ea["derived"], ef)[0],
                 "note": "max_n |err_n| / RMS_n"})
    per_n.update({"eps_full": ef, "eps_reduced": er, "eps_analytic": ea["paper"], "eps_derived": ea["derived"]})

    runs = {"full": full, "reduced two-body": red, "reduced second-order": red2}
    meas = {"full": mf, "reduced two-body": mr, "reduced second-order": measure_amplitudes(red2, regime)}
    vals = {}
    for w in ("w_Omega", "w_Gamma", "w_F"):
        sym = w.replace("w_", "")
        got = {**{key: np.asarray(getattr(run, w), dtype=float) for key, run in runs.items()},
               **{src: np.asarray(getattr(ana[src], w), dtype=float) for src in _EXTRA_SOURCES}}
        vals[f"w_1^{sym}"] = {"kind": "scalar", "value": float, **{key: v[0] for key, v in got.items()}}
        vals[f"w_n^{sym} max"] = {"kind": "max", "value": lambda a: float(np.max(np.abs(a))),
                                  **{key: v[1:] for key, v in got.items()}}
        vals[f"w_n^{sym} rms"] = {"kind": "rms", "value": lambda a: float(np.sqrt(np.mean(a ** 2))),
                                  **{key: v[1:] for key, v in got.items()}}
        if w == "w_Omega":
            vals["w_n^Omega max, sum rule"] = {"kind": "sum rule", "value": lambda a: float(np.sum(a)),
                                               **{key: v[1:] for key, v in got.items()}}
        per_n.update({f"{w}_reduced_second_order": got["reduced second-order"],
                      **{f"{w}_{src.replace('-', '_')}": got[src] for src in _EXTRA_SOURCES}})
    for key, aname in names.items():
        if key != "eps":
            vals[key] = {"kind": "scalar", "value": float, **{m: meas[m][key] for m in meas},
                         **{src: float(ana[src].quantities[aname]) for src in _EXTRA_SOURCES}}
    vals["|eps_n| max"] = {"kind": "max", "value": lambda a: float(np.max(a)),
                           **{m: np.abs(meas[m]["eps"]) for m in meas},
                           **{src: np.abs(np.asarray(ana[src].quantities[names["eps"]], dtype=float))
                              for src in _EXTRA_SOURCES}}
    _extra_columns(rows, vals)
    return Validation(name=name, regime=regime, params=params, rows=rows, per_n=per_n, classification=cls,
                      conditions=conditions, flagged=flagged, runs={"full": full, "reduced": red, "reduced_second_order": red2, **ana})
