"""Fig. 1: phases against time in the three regimes, in the frame of the force (phase minus tau).

Oscillator 1 bold, five Omega-set oscillators thin (spread over the damping range), the force's
phase dashed (zero in its own frame). Data: real simulations from hmfreduced.pipeline.fig1_data.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import plt, save  # noqa: E402


def draw(*, panels=None, fig1, outdir):
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.2), sharey=False)
    series = {}
    for ax, regime in zip(axes, ("1a", "1b", "2")):
        d = fig1[regime]
        t = np.asarray(d["t"])
        th = np.asarray(d["theta"])
        s = t - t[0]
        rel = th - t[:, None]
        rel -= 2 * np.pi * np.round(rel[0] / (2 * np.pi))        # each phase starts on its branch nearest the force
        ax.plot(s, np.zeros_like(s), "k--", lw=1.0, label="force")
        ax.plot(s, rel[:, 0], "k-", lw=2.4, label="oscillator 1")
        for j in range(1, rel.shape[1]):
            ax.plot(s, rel[:, j], lw=0.8, color=plt.cm.viridis(j / rel.shape[1]),
                    label=r"$\Omega$-set" if j == 1 else None)
        reached = d["regime_reached"]["regime"]
        ax.set_title(f"regime {regime} ({d['case']}; reached {reached})", fontsize=9)
        ax.set_xlabel(r"$\tau - \tau_0$")
        series[regime] = {"t": t, "phase_minus_tau": rel, "indices": d["indices"], "gamma": d["gamma"]}
    axes[0].set_ylabel(r"$\theta_n - \tau$")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return save(fig, outdir, "fig1", series)


if __name__ == "__main__":
    from hmfreduced.pipeline import fig1_data
    quick = "--quick" in sys.argv
    print("\n".join(map(str, draw(fig1=fig1_data(quick=quick), outdir=Path(__file__).resolve().parent))))
