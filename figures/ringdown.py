"""Ring-down figure: the force switched off in a stationary state of regimes 1a, 1b and 2 (and a capture case).

    python figures/ringdown.py            # N = 100, the paper's panels (1a at Kbar = 50), ~10 min
    python figures/ringdown.py --quick    # N = 20, for the tests

Writes figures/ringdown.{png,pdf} and figures/ringdown.json (every number drawn, and each comparison's
table rows). Top row: the energy E(tau) and the kinetic energies of oscillator 1 and of the Omega-set
(log scale); full model = symbols, reduced model = thin line, closed form = dashed. Middle row: the
libration amplitude a of phi = theta_1 - Theta against time (turning points) with the slow flow
J = J0 exp(-gamma_phi tau); bottom row: the libration frequency against amplitude with the backbone
pi sqrt(K)/(2 K(sin^2(a/2))) and its damped form.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from hmfreduced import ringdown as rdm  # noqa: E402
from hmfreduced._generated import ringdown as g  # noqa: E402
from hmfreduced._io import atomic_write, atomic_write_text  # noqa: E402
from hmfreduced.params import Params  # noqa: E402

# The capture case: Fig. 3A's force with Kbar = 0.1, so that oscillator 1, turning at the forcing speed ~1,
# starts above the separatrix speed 2 sqrt(K) = 0.64 of the relative motion; dampings 20x weaker than
# Fig. 3A's (<gamma> = 0.01, sigma = 0.0025, gamma_1 = 0.011), so that gamma_phi/sqrt(K) = 0.03 is small
# (the slow flow's hypothesis) while (reg1b) <gamma> >> k = 0.001 still holds.
CAPTURE_KBAR = 0.1
CAPTURE_GAMMA = dict(gamma_mean=0.01, gamma_std=0.0025, gamma1=0.011)
MAX_POINTS = 800  # samples per curve written to the figure data (decimated)


def cases(quick: bool) -> list:
    out = []
    for reg in ("1a", "1b", "2"):
        c = rdm.regime_case(reg)
        out.append((reg, replace(c, N=20) if quick else c))
    c = replace(rdm.regime_case("1b"), name="capture", Kbar=CAPTURE_KBAR, **CAPTURE_GAMMA,
                caption=f"Fig. 3A's force, Kbar={CAPTURE_KBAR}, <gamma>=0.01, sigma=0.0025, gamma_1=0.011: "
                        "a rotating start under weak damping")
    out.append(("1b", replace(c, N=20) if quick else c))
    return out


def _decimate(*arrays):
    n = len(arrays[0])
    step = max(1, n // MAX_POINTS)
    return [np.asarray(a)[::step] for a in arrays]


def _linear_energy(params: Params, cf: dict, t: np.ndarray) -> np.ndarray:
    """Energy of the linearised two-body problem from the switch-off state (matrix exponential)."""
    from scipy.linalg import expm

    N, Kb, k, g1, gm = int(params.N), float(params.Kbar), float(params.k), float(params.gamma[0]), \
        float(params.gamma_mean)
    Kr = g.K_rel(Kb, k)
    mu = g.reduced_mass(N)
    A = np.array([[-g.gamma_bar(N, g1, gm), 0, -g.c_X(N, g1, gm)], [0, 0, 1],
                  [-g.d_X(g1, gm), -Kr, -g.gamma_phi(N, g1, gm)]])
    z0 = np.array([cf["Xd0"], cf["phi0"], cf["phid0"]])
    dt = t[1] - t[0]
    step = expm(A * dt)
    z = np.empty((t.size, 3))
    z[0] = expm(A * t[0]) @ z0
    for i in range(1, t.size):
        z[i] = step @ z[i - 1]
    return N * z[:, 0] ** 2 / 2 + mu * (z[:, 2] ** 2 / 2 + Kr * z[:, 1] ** 2 / 2) + _dev_energy(params, cf, t)


def _dev_energy(params: Params, cf: dict, t: np.ndarray) -> np.ndarray:
    """The deviations' energy at the switch-off, each decaying at its own gamma_n ((mea) at F = 0)."""
    gn = np.asarray(params.gamma[1:])
    return (np.asarray(cf["E_dev_n"])[None, :] * np.exp(-gn[None, :] * t[:, None])).sum(axis=1)


def data_for(regime: str, case) -> dict:
    params = case.params()
    c = rdm.ringdown(params, regime, name=case.name)
    out = {"name": case.name, "regime": regime, "caption": case.caption, "table": c.table(), "comparison": c.to_dict()}
    for m, rd in c.runs.items():
        i0 = int(np.searchsorted(rd.t, rd.tau_off + rd.ramp))
        t = rd.t[i0:] - rd.t[i0]
        t_d, E, E1, EO = _decimate(t, rd.E[i0:], rd.E1[i0:], rd.E_Omega[i0:])
        lib = rdm.libration(rd, after=rd.t[i0])
        out[m] = {"tau": t_d, "E": E, "E1": E1, "E_Omega": EO, "lib_tau": lib["tau"] - rd.t[i0], "lib_a": lib["a"],
                  "lib_omega": lib["omega"], "capture_time": rdm.capture_time(rd) - rd.t[i0]}
    # closed forms from the full model's switch-off state
    rd = c.runs["full"]
    i0 = int(np.searchsorted(rd.t, rd.tau_off + rd.ramp))
    Xd0, phi0, phid0, E_dev = rdm._state_at(rd, i0)
    cf = rdm.closed_forms(params, Xd0, phi0, phid0, E_dev)
    cf.update(Xd0=Xd0, phi0=float(np.angle(np.exp(1j * phi0))), phid0=phid0)
    t = np.linspace(0, rd.t[-1] - rd.t[i0], 600)
    N, Kb, k, g1, gm = int(params.N), float(params.Kbar), float(params.k), float(params.gamma[0]), \
        float(params.gamma_mean)
    Kr = g.K_rel(Kb, k)
    a_c = rdm.amplitude_closed(params, cf, t)
    under = Kr > g.gamma_phi(N, g1, gm) ** 2 / 4
    if cf["rotating"]:
        # before capture: the rigid decay plus the rotation (slow flow, fast-rotation energy J^2/(8 pi^2));
        # after: the libration of amplitude a(tau) in the full eye
        J = g.rotation_action_tau(N, g1, gm, t, cf["J0"], Xd0)
        E_rot = g.reduced_mass(N) * (J / (2 * np.pi)) ** 2 / 2 + g.reduced_mass(N) * Kr
        E_lib = g.reduced_mass(N) * 2 * Kr * np.sin(np.nan_to_num(a_c) / 2) ** 2
        E_c = (N * Xd0**2 / 2 * np.exp(-2 * cf["rigid_rate"] * t) + np.where(t < cf["tau_c"], E_rot, E_lib)
               + _dev_energy(params, cf, t))
        E_c_kind = "slow flow (rotation, then libration)"
    elif not (Kr > g.gamma_phi(N, g1, gm) ** 2 / 4) or cf["a0"] < 0.7:
        E_c = _linear_energy(params, cf, t)
        E_c_kind = "linearised two-body problem"
    else:
        E_c = (N * Xd0**2 / 2 * np.exp(-2 * cf["rigid_rate"] * t)
               + g.reduced_mass(N) * 2 * Kr * np.sin(np.nan_to_num(a_c) / 2) ** 2 + _dev_energy(params, cf, t))
        E_c_kind = "rigid decay + slow-flow libration"
    a_grid = np.linspace(1e-3, math.pi * (1 - 1e-6), 400)
    if not under:
        a_c = np.full(t.shape, np.nan)      # overdamped relative mode: no libration to follow
    out["closed"] = {"tau": t, "E": E_c, "E_kind": E_c_kind, "a": a_c, "a_grid": a_grid,
                     "backbone": g.backbone_frequency(Kb, k, a_grid),
                     "backbone_damped": g.backbone_frequency_damped(N, Kb, k, g1, gm, a_grid) if under
                     else np.full(a_grid.shape, np.nan),
                     "tau_c": cf["tau_c"], "share1": cf["share1"], "rotating": cf["rotating"]}
    return out


def _arrays(d):
    """Lists from the JSON (None for NaN) back to float arrays, recursively."""
    if isinstance(d, dict):
        return {k: (_arrays(v) if k != "comparison" else v) for k, v in d.items()}
    if isinstance(d, list) and d and all(isinstance(x, (int, float)) or x is None for x in d):
        return np.asarray(d, dtype=float)
    return d


def draw(data: list, out_base: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(data)
    fig, ax = plt.subplots(3, n, figsize=(3.6 * n, 9.0), squeeze=False)
    for j, d in enumerate(data):
        a0, a1, a2 = ax[0, j], ax[1, j], ax[2, j]
        f, r, c = d["full"], d["reduced"], d["closed"]
        for key, col, lab in (("E", "k", "E"), ("E1", "C0", "osc. 1 kinetic"), ("E_Omega", "C1", "Omega-set kinetic")):
            a0.semilogy(f["tau"][::8], np.maximum(f[key][::8], 1e-300), "o", ms=2.5, color=col, label=f"{lab} (full)")
            a0.semilogy(r["tau"], np.maximum(r[key], 1e-300), "-", lw=0.7, color=col, label=f"{lab} (reduced)")
        a0.semilogy(c["tau"], c["E"], "--", color="k", lw=1.2, label=f"E closed: {c['E_kind']}")
        if c["rotating"] and np.isfinite(c["tau_c"]):
            a0.axvline(c["tau_c"], color="gray", ls=":", lw=1)
            a0.text(c["tau_c"], a0.get_ylim()[1], " capture", va="top", fontsize=7, color="gray")
        top = max(np.max(f["E"]), np.max(r["E"]))
        a0.set_ylim(top * 1e-9, top * 3)
        a0.set_title(f"{d['name']} (regime {d['regime']})", fontsize=9)
        a0.set_xlabel("tau - tau_off")
        if j == 0:
            a0.set_ylabel("energy")
        if j == 0:
            a0.legend(fontsize=5.5, loc="upper right")
        if len(f["lib_a"]):
            a1.semilogy(f["lib_tau"], f["lib_a"], "o", ms=2.5, color="C0", label="full (turning points)")
            a1.semilogy(r["lib_tau"], r["lib_a"], "-", lw=0.8, color="C3", label="reduced")
            ok = np.isfinite(c["a"])
            if ok.any():
                a1.semilogy(c["tau"][ok], c["a"][ok], "--", color="k", label="slow flow J0 exp(-gamma_phi tau)")
            else:
                a1.text(0.5, 0.9, "relative mode overdamped: no slow flow", ha="center", transform=a1.transAxes,
                        fontsize=7)
            a1.legend(fontsize=6)
            a2.plot(f["lib_a"], f["lib_omega"], "o", ms=2.5, color="C0", label="full")
            a2.plot(r["lib_a"], r["lib_omega"], "-", lw=0.8, color="C3", label="reduced")
            a2.plot(c["a_grid"], c["backbone"], "--", color="k", label="backbone pi sqrt(K)/(2K(m))")
            a2.plot(c["a_grid"], c["backbone_damped"], ":", color="k", label="x sqrt(1 - gamma_phi^2/4K)")
            a2.set_xlim(0, math.pi)
            a2.legend(fontsize=6)
        else:
            roots = np.array([complex(*r) for r in d["comparison"]["closed"]["full"]["roots"]])
            slow = roots[np.argmax(roots.real)]
            msg = (f"relative mode overdamped (gamma_phi > 2 sqrt(K)):\nno libration. Linear two-body roots\n"
                   + ", ".join(f"{r.real:.3g}{r.imag:+.3g}i" for r in roots if r.imag >= 0)
                   + f"\n(slowest decay {-slow.real:.3g})")
            for a_ in (a1, a2):
                a_.text(0.5, 0.5, msg, ha="center", va="center", transform=a_.transAxes, fontsize=7)
        a1.set_xlabel("tau - tau_off")
        a2.set_xlabel("libration amplitude a of theta_1 - Theta")
        if j == 0:
            a1.set_ylabel("amplitude a")
            a2.set_ylabel("frequency omega")
    fig.tight_layout()
    paths = []
    for ext in ("png", "pdf"):
        p = out_base.with_suffix(f".{ext}")
        meta = {"CreationDate": None} if ext == "pdf" else {}
        atomic_write(p, lambda fh, ext=ext, meta=meta: fig.savefig(fh, format=ext, dpi=130, metadata=meta))
        paths.append(p)
    plt.close(fig)
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 20 (seconds; for the tests)")
    ap.add_argument("--outdir", type=Path, default=ROOT / "figures")
    ap.add_argument("--redraw", action="store_true", help="only redraw from the figure data ringdown.json")
    args = ap.parse_args(argv)
    args.outdir.mkdir(parents=True, exist_ok=True)
    base = args.outdir / "ringdown"
    if args.redraw:
        data = [_arrays(d) for d in json.loads(base.with_suffix(".json").read_text())]
        for p in draw(data, base):
            print(p)
        return 0
    data = [data_for(reg, case) for reg, case in cases(args.quick)]
    paths = draw(data, base)
    atomic_write_text(base.with_suffix(".json"), json.dumps(rdm._json_safe(data), allow_nan=False) + "\n")
    for d in data:
        print(d["table"])
    for p in [*paths, base.with_suffix(".json")]:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
