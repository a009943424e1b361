"""The design objectives: what a set S of Omega-set oscillators should do with the energy.

For a set S of oscillators n >= 2 (the paper's numbering) and the rates of Eq. (7) (rate),
w_n = w_n^Omega + w_n^Gamma + w_n^F:

=============== ===========================================================================================
dissipate       P_S = -sum_{n in S} w_n^Gamma, the power dissipated in S (``sense`` "max" or "min")
share           P_S / w_1^F, the share of the injected power that S dissipates
receive-F       sum_{n in S} w_n^F, the power S receives from oscillator 1
receive-Omega   sum_{n in S} w_n^Omega, the power S receives from the Omega-set
absorb          w_1^F, the power the force injects (no set)
pattern         min_n s_n w_n^Omega with s_n = -1 in S (net donors to the mean field) and +1 elsewhere
                (receivers): maximised, the smallest margin of the asked signs (> 0: the pattern holds)
=============== ===========================================================================================

:func:`objective_value` evaluates one from rate arrays (the full model's, with error bars, or a closed form's);
:func:`parts` from the forms of :mod:`.forms` (with gradients).
"""

from __future__ import annotations

import numpy as np

from .forms import weighted_sum

__all__ = ["OBJECTIVES", "SENSES", "SUMMED", "objective_value", "parts", "signs"]

OBJECTIVES = ("dissipate", "share", "receive-F", "receive-Omega", "absorb", "pattern")
SENSES = ("max", "min")
#: the Omega-set rate each objective sums (the scale of its error: docs/findings.md's measure for rates that
#: cross zero)
SUMMED = {"dissipate": "w_Gamma", "receive-F": "w_F", "receive-Omega": "w_Omega", "pattern": "w_Omega"}


def signs(in_S: np.ndarray) -> np.ndarray:
    """The signs s_n of the pattern objective: -1 in S (donors), +1 elsewhere (receivers).

    Parameters
    ----------
    in_S : ndarray of bool, shape (J,)
        Which values are those of S.

    Returns
    -------
    ndarray, shape (J,)
    """
    return np.where(in_S, -1.0, 1.0)


def parts(objective: str, in_S: np.ndarray, r: dict, st):
    """(numerator, denominator or None) of a scalar objective, as :class:`~.forms.Num`.

    Parameters
    ----------
    objective : str
        One of :data:`OBJECTIVES` but "pattern".
    in_S : ndarray of bool, shape (J,)
        Which values of the profile are those of S (each counts with its weight).
    r : dict
        :meth:`.forms.Forms.rates`.
    st : Stats
        The profile (:meth:`.forms.Forms.stats`).

    Returns
    -------
    tuple of Num
    """
    sel = np.asarray(in_S, dtype=float)
    if objective in ("dissipate", "share"):
        P = -weighted_sum(r["wn_Gamma"], sel, st)
        return P, (r["w1_F"] if objective == "share" else None)
    if objective == "receive-F":
        return weighted_sum(r["wn_F"], sel, st), None
    if objective == "receive-Omega":
        return weighted_sum(r["wn_Omega"], sel, st), None
    if objective == "absorb":
        return r["w1_F"], None
    raise ValueError(f"objective {objective!r} is not a sum over the set")


def objective_value(objective: str, S, w_Omega, w_Gamma, w_F, *, errors=None) -> tuple[float, float | None]:
    """An objective of :data:`OBJECTIVES` from rate arrays of shape (N,) (index 0 = oscillator 1), and its error.

    Parameters
    ----------
    objective : str
        One of :data:`OBJECTIVES`.
    S : sequence of int
        The set, oscillators n >= 2 in the paper's numbering (empty for "absorb").
    w_Omega, w_Gamma, w_F : array_like, shape (N,)
        Rates of Eq. (7) (rate), from the full model (:class:`hmfreduced.Run`) or a closed form.
    errors : tuple of three arrays, optional
        Error bars of the three rates; the objective's error is propagated linearly (sums add; a ratio adds the
        relative errors; a margin takes the error of the oscillator that sets it).

    Returns
    -------
    value, error : float, float or None

    Examples
    --------
    >>> w = [-1.0, 0.5, 0.2], [-0.2, -0.1, -0.3], [1.2, -0.4, 0.1]
    >>> objective_value("dissipate", (2, 3), *w)
    (0.4, None)
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; expected one of {', '.join(OBJECTIVES)}")
    w = [np.asarray(x, dtype=float) for x in (w_Omega, w_Gamma, w_F)]
    e = [np.asarray(x, dtype=float) for x in errors] if errors is not None else None
    idx = np.asarray(sorted(S), dtype=int) - 1
    if objective == "pattern":
        in_S = np.zeros(w[0].size, dtype=bool)
        in_S[idx] = True
        v = signs(in_S[1:]) * w[0][1:]
        i = int(np.argmin(v))
        return float(v[i]), (float(e[0][1:][i]) if e is not None else None)
    if objective == "absorb":
        return float(w[2][0]), (float(e[2][0]) if e is not None else None)
    which = {"dissipate": 1, "share": 1, "receive-F": 2, "receive-Omega": 0}[objective]
    sign = -1.0 if which == 1 else 1.0
    v = sign * float(w[which][idx].sum())
    err = float(e[which][idx].sum()) if e is not None else None
    if objective != "share":
        return v, err
    W = float(w[2][0])
    eW = float(e[2][0]) if e is not None else None
    share = v / W
    return share, (abs(share) * (err / abs(v) + eW / abs(W)) if err is not None and v != 0 else None)
