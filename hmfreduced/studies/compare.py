"""One comparison type for every study that sets models against each other: rows, errors, one renderer.

A :class:`Comparison` (the validation's error budget, the ring-down's) is a list of :class:`Row`: one quantity
computed by the full model (with its error bar), by reduced models and by closed forms, and the three errors
between them -- *reduction* (reduced vs full: the hypotheses R = 1, decorrelated friction, Kbar >> k), *truncation*
(closed form vs the reduced model it solves), *total* (closed form vs full: what a user of the formula sees).
:func:`render` writes rows as text, markdown, CSV or JSON; :meth:`Comparison.to_pandas` and
:meth:`Comparison.to_xarray` hand them to the usual tools. The relative errors every study reports are
:func:`rel`, :func:`vector_errors` and :func:`rms` (one definition each).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass, field

import numpy as np

from .._io import finite_tree, json_default
from ..params import Params

__all__ = ["Row", "Comparison", "render", "rel", "vector_errors", "rms", "rms_rel", "scalar_row", "tag", "num"]


def rel(a, b) -> float:
    """The relative error of a against the reference b.

    Parameters
    ----------
    a, b : float or None

    Returns
    -------
    float
        ``(a - b)/|b|``; NaN if either is missing or not finite, or b = 0.

    Examples
    --------
    >>> rel(1.01, 1.0)
    0.010000000000000009
    """
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return math.nan
    return float((a - b) / abs(b))


def vector_errors(a, b) -> tuple[float, float]:
    """Per-n error of a vs b over the Omega-set, relative to the RMS of b: (``max_n |err_n|``, RMS_n err_n).

    Individual rates cross zero at gamma_n = <gamma>, where a pointwise relative error is meaningless; this
    scale is the size of the reference values.

    Parameters
    ----------
    a, b : array_like, shape (m,)
        Values and reference values.

    Returns
    -------
    max_err, rms_err : float
        NaN if the reference is all zero or ``a`` is not finite.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = float(np.sqrt(np.mean(b ** 2)))
    if scale == 0 or not np.all(np.isfinite(a)):
        return math.nan, math.nan
    e = (a - b) / scale
    return float(np.max(np.abs(e))), float(np.sqrt(np.mean(e ** 2)))


def rms_rel(a, b) -> float:
    """RMS over n of the per-n error of a vs b relative to the RMS of b (:func:`vector_errors`).

    Parameters
    ----------
    a, b : array_like

    Returns
    -------
    float
    """
    return vector_errors(a, b)[1]


def rms(a) -> float:
    """Root mean square of the values of ``a``.

    Parameters
    ----------
    a : array_like

    Returns
    -------
    float
    """
    return float(np.sqrt(np.mean(np.asarray(a, dtype=float) ** 2)))


def tag(name: str) -> str:
    """A source or form name as part of a column or key name.

    Parameters
    ----------
    name : str

    Returns
    -------
    str
        ``"second-order"`` -> ``"second_order"``.
    """
    return name.replace("-", "_")


def num(v) -> float | None:
    """A finite float, or None (missing or not finite).

    Parameters
    ----------
    v : float or None

    Returns
    -------
    float or None
    """
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class Row:
    """One quantity of the error budget: full and reduced numerics, each closed form, the errors.

    ``reduced`` and ``reduction_err`` map each reduced model ('two-body', 'second-order') to a value; ``closed``
    maps each closed form (a source of :data:`hmfreduced.harmonic.SOURCES`, or the ring-down's closed forms fed
    with a model's state) to a value, ``truncation_err`` its error against the reduced model it solves and
    ``total_err`` against the full model. Errors are relative (``(x - ref) / |ref|``), or, for per-oscillator rows
    (``w_n^...``, ``|eps_n|``), the max or RMS over n of the per-n error relative to the RMS of the reference values
    (``note`` says which). None marks a value that does not exist (e.g. no error bar).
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
        """The row as JSON-ready data (None for non-finite numbers).

        Returns
        -------
        dict
        """
        return {"quantity": self.quantity, "full": num(self.full), "full_err": num(self.full_err),
                "reduced": {m: num(v) for m, v in self.reduced.items()},
                "closed": {s: num(v) for s, v in self.closed.items()},
                "reduction_err": {m: num(v) for m, v in self.reduction_err.items()},
                "truncation_err": {s: num(v) for s, v in self.truncation_err.items()},
                "total_err": {s: num(v) for s, v in self.total_err.items()}, "note": self.note}

    @classmethod
    def from_dict(cls, d: dict) -> Row:
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        d : dict

        Returns
        -------
        Row
        """
        return cls(**{k: d[k] for k in ("quantity", "full", "full_err", "reduced", "closed", "reduction_err",
                                        "truncation_err", "total_err")}, note=d.get("note", ""))


def scalar_row(quantity, full, full_err, reduced: dict, closed: dict, reference_of=None, note="relative") -> Row:
    """A :class:`Row` of one number: errors relative to the reference of each.

    Parameters
    ----------
    quantity : str
    full, full_err : float or None
        The full model's value and its error bar.
    reduced : dict
        Reduced model -> value.
    closed : dict
        Closed form -> value.
    reference_of : callable, optional
        ``reference_of(source)`` names the reduced model whose truncation error a closed form has (default: the
        first of ``reduced``).
    note : str

    Returns
    -------
    Row
    """
    first = next(iter(reduced), None)
    ref = reference_of or (lambda s: first)
    return Row(quantity, full, full_err, dict(reduced), dict(closed), {m: rel(v, full) for m, v in reduced.items()},
               {s: rel(v, reduced.get(ref(s))) for s, v in closed.items()}, {s: rel(v, full) for s, v in closed.items()},
               note)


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
    cols += [(f"reduced_{tag(m)}", f"reduced {m}", (lambda r, m=m: r.reduced.get(m)), ".5e") for m in forms]
    cols += [(tag(s), s, (lambda r, s=s: r.closed.get(s)), ".5e") for s in sources]
    cols += [(f"reduction_err_{tag(m)}", f"reduction err {m}", (lambda r, m=m: r.reduction_err.get(m)), ".2e")
             for m in forms]
    cols += [(f"truncation_err_{tag(s)}", f"truncation err {s}", (lambda r, s=s: r.truncation_err.get(s)), ".2e")
             for s in sources]
    cols += [(f"total_err_{tag(s)}", f"total err {s}", (lambda r, s=s: r.total_err.get(s)), ".2e")
             for s in sources]
    return cols


def _cell(v, spec, missing="—") -> str:
    if spec is None:
        return str(v)
    v = num(v)
    return missing if v is None else format(v, spec)


def _csv_cell(v) -> str:
    """A number in full precision (repr round-trips), or empty when missing."""
    v = num(v)
    return "" if v is None else repr(v)


def render(rows, fmt: str) -> str:
    """The error-budget rows as text: one column per closed-form source present in the rows.

    CSV and JSON leave missing values empty or null (never NaN) and keep every number in full precision; markdown
    and text print them rounded, and "—" where missing.

    Parameters
    ----------
    rows : sequence of Row or dict
    fmt : {'markdown', 'csv', 'json', 'text'}

    Returns
    -------
    str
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
            wr.writerow([_csv_cell(get(r)) if spec else get(r) for _, _, get, spec in cols] + [r.note])
        return buf.getvalue()
    if fmt == "markdown":
        lines = ["| " + " | ".join(c[1] for c in cols) + " |",
                 "|" + "|".join("---" if c[3] is None else "---:" for c in cols) + "|"]
        # a '|' inside a cell (the quantity "|eps_n| max") would end the cell: escaped, as GitHub and MyST read it
        lines += ["| " + " | ".join(_cell(get(r), spec).replace("|", r"\|") for _, _, get, spec in cols) + " |"
                  for r in rows]
        return "\n".join(lines)
    if fmt == "text":
        table = [[c[1] for c in cols]] + [[_cell(get(r), spec) for _, _, get, spec in cols] for r in rows]
        widths = [max(len(line[i]) for line in table) for i in range(len(cols))]
        return "\n".join("  " + "  ".join(cell.ljust(w) if i == 0 else cell.rjust(w)
                                          for i, (cell, w) in enumerate(zip(line, widths))) for line in table)
    raise ValueError(f"unknown format {fmt!r}; expected 'markdown', 'csv', 'json' or 'text'")



@dataclass
class Comparison:
    """Models set against each other on one parameter set: rows of the error budget and the evidence.

    Attributes
    ----------
    name : str
        The case ('fig3A', 'custom', ...).
    regime : str
        The regime compared.
    params : Params
    rows : list of Row
    classification : dict
        The regime each model reached (the classifier's record).
    flagged : list of str
        Warnings: a model that reached another regime, a closed form outside its domain.
    runs : dict
        The runs behind the rows (not in the JSON).
    """

    name: str
    regime: str
    params: Params
    rows: list
    classification: dict
    flagged: list = field(default_factory=list)
    runs: dict = field(default_factory=dict, repr=False)

    title = "comparison"
    footer = ("  errors: reduction = reduced vs full, truncation = closed form vs reduced, total = closed form vs full; "
              "relative, or for w_n/eps_n rows the per-n error over the RMS of the values (max or RMS over n)")

    @property
    def sources(self) -> tuple:
        """The closed-form columns present in the rows (a tuple of names).

        Returns
        -------
        tuple of str
        """
        return _keys_of(self.rows, "closed")

    def row(self, quantity: str) -> Row:
        """The row of ``quantity``.

        Parameters
        ----------
        quantity : str
            E.g. ``"w_1^Omega"``, ``"w_n^F rms"``, ``"A"``.

        Returns
        -------
        Row
            KeyError, naming the rows there are, if there is none.
        """
        for r in self.rows:
            if r.quantity == quantity:
                return r
        raise KeyError(f"no row {quantity!r}; rows: {', '.join(r.quantity for r in self.rows)}")

    def header(self) -> list:
        """The lines above the table (subclasses say what was compared).

        Returns
        -------
        list of str
        """
        return [f"{self.name}: {self.title} of regime {self.regime} — {self.params!r}"]

    def table(self) -> str:
        """Readable terminal table.

        Returns
        -------
        str
        """
        lines = self.header() + [f"  !!! {msg}" for msg in self.flagged]
        lines.append(render(self.rows, "text"))
        lines.append(self.footer)
        return "\n".join(lines)

    def __repr__(self) -> str:
        p = self.params
        first = self.rows[0] if self.rows else None
        lead = ""
        if first is not None:
            errs = ", ".join(f"{s} {_signed_percent(e)}" for s, e in first.total_err.items())
            lead = f"; {first.quantity} = {_cell(first.full, '.4g')}" + (f" (total error: {errs})" if errs else "")
        return (f"<{type(self).__name__} {self.name}: {self.title} of regime {self.regime}, N={p.N}, "
                f"Kbar={p.Kbar:.4g}, F={p.F:.4g}; {len(self.rows)} rows{lead}; {len(self.flagged)} flagged>")

    def _repr_html_(self) -> str:
        import html

        head = "".join(f"<p>{html.escape(line)}</p>" for line in self.header())
        flags = "".join(f"<p><b>flagged</b>: {html.escape(line)}</p>" for line in self.flagged)
        return head + flags + _markdown_table_html(self.rows) + f"<p><small>{html.escape(self.footer.strip())}</small></p>"

    def __str__(self) -> str:
        return self.table()

    def extra(self) -> dict:
        """Fields of the JSON besides the common ones (subclasses).

        Returns
        -------
        dict
        """
        return {}

    def to_dict(self) -> dict:
        """The comparison as JSON-ready data (non-finite numbers as None).

        Returns
        -------
        dict
        """
        return finite_tree({"name": self.name, "regime": self.regime, "params": self.params.to_dict(),
                            "sources": list(self.sources), "rows": [r.to_dict() for r in self.rows],
                            "classification": self.classification, "flagged": self.flagged, **self.extra()})

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text.

        Returns
        -------
        str
        """
        return json.dumps(self.to_dict(), default=json_default, allow_nan=False)

    def to_csv(self) -> str:
        """The rows as CSV: numbers as numbers (full precision), missing values empty.

        Returns
        -------
        str
        """
        return render(self.rows, "csv")

    def to_pandas(self):
        """The rows as a ``pandas.DataFrame`` indexed by quantity.

        Returns
        -------
        pandas.DataFrame
            Columns as in the CSV (:meth:`to_csv`): numbers as float64 in full precision, NaN where missing; the
            column 'note' as text.
        """
        import pandas as pd

        df = pd.read_csv(io.StringIO(self.to_csv()), index_col="quantity")
        df["note"] = df["note"].fillna("").astype(str)
        return df

    def to_xarray(self):
        """The rows as an ``xarray.Dataset`` on a ``quantity`` dimension, one variable per column.

        Returns
        -------
        xarray.Dataset
            Variables named as the CSV's columns (made identifiers: "closed (full state)" -> "closed_full_state"),
            each with a ``long_name`` (the table's header) and ``units`` "1"; 'full' is linked to its error bar
            'full_err' by ``ancillary_variables``. The case, regime and parameters are attributes.
        """
        import xarray as xr

        df = self.to_pandas()
        headers = {c[0]: c[1] for c in _columns(_keys_of(self.rows, "reduced"), self.sources)}
        ds = xr.Dataset.from_dataframe(df.rename(columns=_identifier))
        for col in df.columns:
            v = ds[_identifier(col)]
            v.attrs["long_name"] = headers.get(col, col).replace("±", "averaging error of full")
            if col != "note":
                v.attrs["units"] = "1"
        ds["full"].attrs["ancillary_variables"] = "full_err"
        ds["quantity"].attrs["long_name"] = "the quantity compared"
        ds.attrs.update({"title": f"hmfreduced {self.title} of regime {self.regime}: {self.name}",
                         "Conventions": "CF-1.10", "name": self.name, "regime": self.regime,
                         "params": repr(self.params), "flagged": "; ".join(self.flagged), "errors": self.footer.strip()})
        return ds


def _identifier(name: str) -> str:
    """A column name as a variable name: runs of other characters than letters, digits and _ become one _."""
    return re.sub(r"\W+", "_", name).strip("_")


def _signed_percent(v) -> str:
    v = num(v)
    return "—" if v is None else f"{100 * v:+.2g}%"


def _markdown_table_html(rows) -> str:
    import html

    cols = _columns(_keys_of(rows, "reduced"), _keys_of(rows, "closed"))
    head = "".join(f"<th>{html.escape(c[1])}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(get(r), spec))}</td>" for _, _, get, spec in cols) +
                   "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"
