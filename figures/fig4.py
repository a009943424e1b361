"""Fig. 4: regime 2 normalised rates u_n = 2 w_n / A^2 (A of Eq. A2) against gamma_n, cases A, B, C."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fig3  # noqa: E402

FIGURE, PANELS = "fig4", ("fig4A", "fig4B", "fig4C")


def draw(*, panels, fig1=None, outdir):
    return fig3.draw(panels=panels, outdir=outdir, figure=FIGURE, names=PANELS)


if __name__ == "__main__":
    from hmfreduced.pipeline import panel
    quick = "--quick" in sys.argv
    out = Path(__file__).resolve().parent
    print("\n".join(map(str, draw(panels={n: panel(n, quick=quick) for n in PANELS}, outdir=out))))
