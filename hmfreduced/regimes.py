"""Numerical classification of the stationary regime reached by a run (Sect. III).

* 1a: oscillator 1 and the whole Omega-set are entrained by the force (all mean frequencies 1).
* 1b: oscillator 1 is entrained; the Omega-set moves coherently at a lower mean frequency nu.
* 2:  neither is entrained; oscillator 1 and the Omega-set move together at one frequency nu < 1.
* other: mixed (e.g. the Omega-set splits into groups of different frequency, or oscillator 1 and
  the Omega-set are not entrained and do not move together) or not stationary.

The evidence is the run's mean frequencies, the phase slips of oscillator 1 and of the Omega-set
relative to the force over the averaging window, and the order parameter R at the sub-window
boundaries. The a-priori conditions of the paper (reg1, reg1a, reg1b, regime-2 limit) are separate:
:func:`hmfreduced.harmonic.conditions`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Classification", "classify", "REGIMES", "CLOSED_FORM_REGIMES", "CODES", "NOT_RUN"]

#: The regimes a run is classified into: the paper's three (Sect. III) and 'other'. The one list of them.
REGIMES = ("1a", "1b", "2", "other")
#: The regimes with harmonic-balance closed forms (hmfreduced.harmonic).
CLOSED_FORM_REGIMES = tuple(r for r in REGIMES if r != "other")
#: Integer codes of stored regimes (CF flag values of sweeps and atlases): the index in REGIMES, -1 a failed run;
#: NOT_RUN marks a point not computed yet.
CODES = {r: i for i, r in enumerate(REGIMES)} | {"failed": -1}
NOT_RUN = -2

# Mean frequencies closer than this are "the same". A locked state reproduces the force's frequency
# to the averaging/integration error (~1e-10 here); the smallest precession frequency of the paper's
# cases is nu ~ 3e-5 (regime 1b, case A), which this keeps distinguishable from entrainment.
FREQ_TOL = 1e-6
# Fewer than half a phase slip relative to the force over the window counts as entrained.
MAX_SLIPS = 0.5
# A run whose frequency error bars exceed this is not stationary.
STATIONARY_FREQ_ERR = 1e-5


@dataclass(frozen=True)
class Classification:
    """The regime a run reached, why, and the evidence."""

    regime: str
    reason: str
    frequency_1: float
    frequency_omega_mean: float
    frequency_omega_spread: float
    slips_1: float
    slips_Theta: float
    R_min: float
    R_mean: float
    stationary: bool
    max_frequency_err: float

    def to_dict(self) -> dict:
        """The classification as a JSON-ready dict (every field).

        Returns
        -------
        dict
        """
        return asdict(self)


def classify(run) -> Classification:
    """Classify a run (full or reduced model) into 1a / 1b / 2 / other (Sect. III).

    Parameters
    ----------
    run : Run
        A :class:`~hmfreduced.solve.result.Run`: its mean frequencies, their error bars, and the phases at the
        sub-window boundaries are read.

    Returns
    -------
    Classification
        The regime, the reason in words, and the evidence (frequencies, slips relative to the force, R).
    """
    f = np.asarray(run.frequency)
    f_err = np.asarray(run.frequency_err)
    t = np.asarray(run.boundary_t)
    th = np.asarray(run.boundary_theta)
    span = t[-1] - t[0]
    slips_1 = ((t[-1] - t[0]) - (th[-1, 0] - th[0, 0])) / (2 * np.pi)
    # mean phase of the Omega-set, unwrapped along the boundaries (phases are unwrapped already)
    Theta = th[:, 1:].mean(axis=1)
    slips_T = (span - (Theta[-1] - Theta[0])) / (2 * np.pi)
    Z = np.exp(1j * th[:, 1:]).mean(axis=1)
    R = np.abs(Z)
    f1 = float(f[0])
    fo = f[1:]
    spread = float(fo.max() - fo.min())
    max_err = float(np.nanmax(f_err))
    stationary = bool(max_err < STATIONARY_FREQ_ERR)
    ev = dict(frequency_1=f1, frequency_omega_mean=float(fo.mean()), frequency_omega_spread=spread,
              slips_1=float(slips_1), slips_Theta=float(slips_T), R_min=float(R.min()), R_mean=float(R.mean()),
              stationary=stationary, max_frequency_err=max_err)
    one_locked = abs(f1 - 1.0) < FREQ_TOL and abs(slips_1) < MAX_SLIPS
    omega_locked = bool(np.all(np.abs(fo - 1.0) < FREQ_TOL)) and abs(slips_T) < MAX_SLIPS
    coherent = spread < FREQ_TOL
    if not stationary:
        return Classification("other", f"not stationary: frequency error up to {max_err:.1e}", **ev)
    if one_locked and omega_locked:
        return Classification("1a", "oscillator 1 and the Omega-set entrained by the force", **ev)
    if one_locked and coherent:
        return Classification("1b", f"oscillator 1 entrained; the Omega-set precesses coherently at "
                              f"nu = {fo.mean():.3g}", **ev)
    if not one_locked and coherent and abs(f1 - fo.mean()) < FREQ_TOL and fo.mean() < 1:
        return Classification("2", f"neither entrained; oscillator 1 and the Omega-set move together at "
                              f"nu = {f1:.3g}", **ev)
    if not coherent:
        return Classification("other", f"mixed: the Omega-set's mean frequencies spread over {spread:.2g}", **ev)
    return Classification("other", f"mixed: oscillator 1 at {f1:.6g}, the Omega-set at {fo.mean():.6g}", **ev)
