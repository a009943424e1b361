"""Plotting helpers shared by the figure scripts (no physics here: data come from hmfreduced.pipeline)."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

RATES = (("w_Omega", r"$\Omega$", "C0", "o"), ("w_Gamma", r"$\Gamma$", "C3", "s"), ("w_F", r"$F$", "C2", "^"))


def save(fig, outdir: Path, stem: str, data: dict) -> list[Path]:
    """PNG + PDF of ``fig`` and the plotted data beside them as JSON (and CSV for per-n tables)."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        p = outdir / f"{stem}.{ext}"
        # no creation date in the PDF, so an unchanged figure regenerates byte for byte
        fig.savefig(p, dpi=150 if ext == "png" else None, bbox_inches="tight",
                    metadata={"CreationDate": None} if ext == "pdf" else None)
        paths.append(p)
    plt.close(fig)
    p = outdir / f"{stem}.json"
    p.write_text(json.dumps(data, default=lambda o: np.asarray(o).tolist(), indent=1))
    paths.append(p)
    return paths


def save_csv(outdir: Path, stem: str, columns: dict) -> Path:
    p = Path(outdir) / f"{stem}.csv"
    names = list(columns)
    rows = zip(*[np.asarray(columns[n]).ravel() for n in names])
    with open(p, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for r in rows:
            w.writerow([f"{v:.10g}" for v in r])
    return p


def row(panel_data: dict, quantity: str) -> dict | None:
    for r in panel_data["rows"]:
        if r["quantity"] == quantity:
            return r
    return None


def rates_panel(ax, shown: dict, *, normalise: float = 1.0, legend: bool = True, title: str = ""):
    """Omega-set rates against gamma_n: analytic lines, full numerics (filled), reduced numerics (open)."""
    per = shown["per_n"]
    g = np.asarray(per["gamma"])[1:]
    order = np.argsort(g)
    series = {"gamma_n": g[order]}
    for key, label, color, marker in RATES:
        a = np.asarray(per[f"{key}_analytic"])[1:][order] / normalise
        f = np.asarray(per[f"{key}_full"])[1:][order] / normalise
        r = np.asarray(per[f"{key}_reduced"])[1:][order] / normalise
        ax.plot(g[order], a, "-", color=color, lw=1.2, label=f"{label} analytic" if legend else None)
        ax.plot(g[order], f, marker, color=color, ms=3.5, ls="none", label=f"{label} full" if legend else None)
        ax.plot(g[order], r, marker, color=color, ms=6, mfc="none", mew=0.7, ls="none",
                label=f"{label} reduced" if legend else None)
        series.update({f"{key}_analytic": a, f"{key}_full": f, f"{key}_reduced": r})
    ax.axhline(0, color="0.7", lw=0.6, zorder=0)
    ax.set_xlabel(r"$\gamma_n$")
    if title:
        ax.set_title(title, fontsize=9)
    return series
