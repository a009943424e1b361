"""Fig. 2: regime 1a rates w_n^Omega, w_n^Gamma, w_n^F of the Omega-set against gamma_n (Eqs. w1a)."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import plt, rates_panel, save, save_csv  # noqa: E402


def draw(*, panels, fig1=None, outdir):
    p = panels["fig2"]
    shown = p["shown"]
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    series = rates_panel(ax, shown, title=f"regime 1a — {shown['caption']}")
    ax.set_ylabel(r"$w_n$")
    if p["substituted"]:
        ax.text(0.01, 0.01, "substituted: " + p["substituted"], transform=ax.transAxes, fontsize=6, va="bottom",
                wrap=True)
    ax.legend(fontsize=6, ncol=3, loc="center right")
    paths = save(fig, outdir, "fig2", {"panel": p, "series": series})
    paths.append(save_csv(outdir, "fig2", series))
    return paths


if __name__ == "__main__":
    from hmfreduced.pipeline import panel
    quick = "--quick" in sys.argv
    out = Path(__file__).resolve().parent
    print("\n".join(map(str, draw(panels={"fig2": panel("fig2", quick=quick)}, outdir=out))))
