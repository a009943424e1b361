"""Fig. 3: regime 1b normalised rates u_n = 2 w_n / A^2 (A of Eq. A1b) against gamma_n, cases A, B, C."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import plt, rates_panel, row, save, save_csv  # noqa: E402

FIGURE, PANELS = "fig3", ("fig3A", "fig3B", "fig3C")


def draw(*, panels, fig1=None, outdir, figure=FIGURE, names=PANELS):
    fig, axes = plt.subplots(3, 1, figsize=(4.8, 8.4))
    data, paths = {}, []
    for ax, name in zip(axes, names):
        p = panels[name]
        shown = p["shown"]
        A = row(shown, "A")["analytic"]
        series = rates_panel(ax, shown, normalise=A * A / 2, legend=(name == names[0]),
                             title=f"{name} (regime {p['regime']}): {shown['caption']}")
        ax.set_ylabel(r"$u_n = 2 w_n / A^2$")
        reached = shown["classification"]["full"]["regime"]
        if reached != p["regime"] or p["substituted"]:
            ax.text(0.01, 0.02, f"full model reached {reached}" + (f"; {p['substituted']}" if p["substituted"] else ""),
                    transform=ax.transAxes, fontsize=6, color="C3")
        data[name] = {"panel": p, "series": series, "A_analytic": A}
        paths.append(save_csv(outdir, f"{figure}_{name[-1]}", series))
    axes[0].legend(fontsize=6, ncol=3)
    fig.tight_layout()
    return save(fig, outdir, figure, data) + paths


if __name__ == "__main__":
    from hmfreduced.pipeline import panel
    quick = "--quick" in sys.argv
    out = Path(__file__).resolve().parent
    print("\n".join(map(str, draw(panels={n: panel(n, quick=quick) for n in PANELS}, outdir=out))))
