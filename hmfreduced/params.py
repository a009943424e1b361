"""Parameters of the forced, damped HMF ensemble in the paper's non-dimensional units.

The equations of motion (Sosa & Zanette, Eqs. mot1/motn) in the time tau = omega t are

    theta_1'' = Kbar R sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)        (mot1)
    theta_n'' = Kbar R sin(Theta - theta_n) - gamma_n theta_n' + k sin(theta_1 - theta_n)    (motn)

with Kbar = (N-1) K / N and k = K / N. ``gamma[0]`` is oscillator 1; ``gamma[1:]`` is the
Omega-set (n = 2..N), over which the paper's <gamma> is taken. Gamma = sum of all gamma_n.

Conversion from dimensional quantities (Sect. II): K -> K/omega^2, F -> F/omega^2,
gamma_n -> gamma_n/omega, and rates w -> w/omega^3; see :func:`nondimensionalize`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._checks import check_number
from ._io import require_memory

__all__ = ["Params", "draw_gamma", "nondimensionalize", "require_oscillators"]

# A non-positive draw from the normal damping distribution is redrawn (the distribution is
# truncated to gamma > 0). Redrawing too often means the requested distribution is not one with
# positive support; we refuse rather than silently produce a very different distribution.
_MAX_REDRAW_FRACTION = 0.05
# Memory per oscillator below which N damping coefficients are of no use: the cheapest thing done with
# them, the closed forms of hmfreduced.harmonic, holds some 40 float64 vectors of length N (a run needs
# ~260). Checked before drawing, so that draw_gamma(10**9) is refused at once with the estimate.
_MIN_USE_BYTES_PER_OSCILLATOR = 40 * 8
# Memory per oscillator of one full-model run (the estimate above: ~260 float64 vectors of length N), what a grid of
# runs (an atlas's N axis) needs at its largest N.
_RUN_BYTES_PER_OSCILLATOR = 260 * 8


def require_oscillators(N: int, what: str, *, run: bool = False) -> None:
    """ValueError (one line, with the estimate) unless N oscillators fit in the memory available now.

    Parameters
    ----------
    N : int or float
        Number of oscillators.
    what : str
        What needs them (the message's subject).
    run : bool
        For a full-model run at N (~260 float64 vectors of length N) instead of their cheapest use (~40: the
        damping draw and the closed forms).

    Returns
    -------
    None
    """
    require_memory((_RUN_BYTES_PER_OSCILLATOR if run else _MIN_USE_BYTES_PER_OSCILLATOR) * N, what)


def _check_N(N: Any) -> int:
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)):
        if isinstance(N, float) and N.is_integer():
            N = int(N)
        else:
            raise ValueError(f"N must be an integer, got {N!r}")
    N = int(N)
    if N < 2:
        raise ValueError(f"N must be >= 2 (oscillator 1 plus a non-empty Omega-set), got {N}")
    return N


@dataclass(frozen=True, eq=False)
class Params:
    """One parameter set of the model, non-dimensional (Eqs. mot1/motn).

    Attributes
    ----------
    N : int
        Number of oscillators, N >= 2.
    K : float
        Coupling strength (>= 0). Use :meth:`from_Kbar` to give Kbar = (N-1) K / N instead.
    F : float
        Amplitude of the periodic force on oscillator 1 (>= 0).
    gamma : ndarray, shape (N,)
        Damping coefficients, all > 0; ``gamma[0]`` is oscillator 1. Stored read-only.
    """

    N: int
    K: float
    F: float
    gamma: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        N = _check_N(self.N)
        K = check_number("K", self.K, nonnegative=True)
        F = check_number("F", self.F, nonnegative=True)
        try:
            raw = np.asarray(self.gamma)
        except (TypeError, ValueError):
            raise ValueError("gamma must be an array of N real numbers") from None
        if raw.dtype.kind not in "iuf" and raw.dtype != object:
            raise ValueError(f"gamma must be an array of N real numbers, got dtype {raw.dtype}")
        try:
            g = np.array(raw, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("gamma must be an array of N real numbers") from None
        if g.ndim != 1:
            raise ValueError(f"gamma must be one-dimensional of length N={N}, got shape {g.shape}")
        if g.shape[0] != N:
            raise ValueError(f"gamma must have length N={N}, got {g.shape[0]}")
        if not np.all(np.isfinite(g)):
            bad = int(np.flatnonzero(~np.isfinite(g))[0])
            raise ValueError(f"gamma must be finite; gamma[{bad}] = {g[bad]}")
        if not np.all(g > 0):
            bad = int(np.flatnonzero(~(g > 0))[0])
            raise ValueError(f"gamma must be > 0 for every oscillator; gamma[{bad}] = {g[bad]}")
        g.setflags(write=False)
        object.__setattr__(self, "N", N)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "F", F)
        object.__setattr__(self, "gamma", g)

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_Kbar(cls, N: int, Kbar: float, F: float, gamma) -> Params:
        """Build from Kbar = (N-1) K / N, the coupling the paper's captions mostly quote (Eqs. (4)/(5)).

        Parameters
        ----------
        N : int
        Kbar : float
            Coupling of each oscillator to the Omega-set's mean field (>= 0).
        F : float
        gamma : array_like, shape (N,)

        Returns
        -------
        Params

        Examples
        --------
        >>> p = Params.from_Kbar(100, 0.8, 100.0, np.full(100, 0.2))
        >>> round(p.K, 6), round(p.k, 8)
        (0.808081, 0.00808081)
        """
        N = _check_N(N)
        Kbar = check_number("Kbar", Kbar, nonnegative=True)
        return cls(N=N, K=Kbar * N / (N - 1), F=F, gamma=gamma)

    @classmethod
    def from_dict(cls, d: dict) -> Params:
        """Inverse of :meth:`to_dict`: needs N, F, gamma and K (or Kbar); derived entries are ignored.

        Parameters
        ----------
        d : dict

        Returns
        -------
        Params
        """
        if not isinstance(d, dict):
            raise ValueError(f"Params.from_dict needs a dict, got {type(d).__name__}")
        missing = [k for k in ("N", "F", "gamma") if k not in d] + ([] if "K" in d or "Kbar" in d else ["K"])
        if missing:
            raise ValueError(f"Params.from_dict: missing {', '.join(missing)} (needs N, K or Kbar, F, gamma)")
        if "K" in d:
            return cls(N=d["N"], K=d["K"], F=d["F"], gamma=d["gamma"])
        return cls.from_Kbar(d["N"], d["Kbar"], d["F"], d["gamma"])

    def replace(self, **changes) -> Params:
        """A copy with some fields changed.

        Parameters
        ----------
        **changes
            N, K or Kbar, F, gamma.

        Returns
        -------
        Params
        """
        unknown = sorted(set(changes) - {"N", "K", "Kbar", "F", "gamma"})
        if unknown:
            raise ValueError(f"unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
                             f"known: N, K, Kbar, F, gamma")
        d = {"N": self.N, "K": self.K, "F": self.F, "gamma": self.gamma}
        if "Kbar" in changes:
            if "K" in changes:
                raise ValueError("give K or Kbar, not both")
            N = _check_N(changes.get("N", self.N))
            changes["K"] = check_number("Kbar", changes.pop("Kbar"), nonnegative=True) * N / (N - 1)
        d.update(changes)
        return Params(**d)

    # ----------------------------------------------------------------- derived quantities
    @property
    def Kbar(self) -> float:
        """Kbar = (N-1) K / N, coupling of each oscillator to the Omega-set mean field.

        Returns
        -------
        float
            (N-1) K / N.
        """
        return (self.N - 1) * self.K / self.N

    @property
    def k(self) -> float:
        """k = K / N, pairwise coupling between oscillator 1 and one Omega-set oscillator.

        Returns
        -------
        float
            K / N.
        """
        return self.K / self.N

    @property
    def gamma1(self) -> float:
        """gamma_1, the damping of the forced oscillator.

        Returns
        -------
        float
            gamma[0].
        """
        return float(self.gamma[0])

    @property
    def gamma_omega(self) -> np.ndarray:
        """Damping of the Omega-set, gamma_n for n = 2..N (shape (N-1,)).

        Returns
        -------
        ndarray, shape (N-1,)
            gamma[1:].
        """
        return self.gamma[1:]

    @property
    def gamma_mean(self) -> float:
        """<gamma>, the mean damping over the Omega-set (the paper's <gamma>).

        Returns
        -------
        float
            The mean of gamma_2, ..., gamma_N.
        """
        return float(np.mean(self.gamma[1:]))

    @property
    def sigma_gamma(self) -> float:
        """Standard deviation of the Omega-set damping (population, ddof=0).

        Returns
        -------
        float
            The standard deviation of gamma_2, ..., gamma_N (0 for identical dampings).
        """
        return float(np.std(self.gamma[1:]))

    @property
    def Gamma(self) -> float:
        """Gamma = sum over all N oscillators of gamma_n (Eq. (21) (eta1a)).

        Returns
        -------
        float
            gamma_1 + ... + gamma_N.
        """
        return float(np.sum(self.gamma))

    # ----------------------------------------------------------------- identity and I/O
    def _key(self) -> tuple:
        return (self.N, self.K, self.F, self.gamma.tobytes())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Params):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        return (f"Params(N={self.N}, K={self.K:.6g} [Kbar={self.Kbar:.6g}, k={self.k:.6g}], F={self.F:.6g}, "
                f"gamma_1={self.gamma1:.6g}, <gamma>={self.gamma_mean:.6g}, sigma_gamma={self.sigma_gamma:.3g})")

    def to_dict(self) -> dict:
        """JSON-ready dictionary with the parameters and their derived quantities.

        Returns
        -------
        dict
            N, K, F, gamma (list), Kbar, k, gamma_1, gamma_mean, sigma_gamma, Gamma.
        """
        return {
            "N": self.N, "K": self.K, "F": self.F, "gamma": self.gamma.tolist(),
            "Kbar": self.Kbar, "k": self.k, "gamma_1": self.gamma1, "gamma_mean": self.gamma_mean,
            "sigma_gamma": self.sigma_gamma, "Gamma": self.Gamma,
        }


def draw_gamma(N: int, mean: float, std: float, *, seed: int | None = 0,
               gamma1: float | None = None, truncate: float | None = None) -> np.ndarray:
    """Seeded damping coefficients as in the paper's figures: gamma_n ~ Normal(mean, std).

    Policy for non-positive draws: each such value is redrawn from the same normal until it is
    positive (a normal truncated to gamma > 0). If more than 5% of the draws would need it, the
    requested distribution does not have effectively positive support and ValueError is raised.

    Parameters
    ----------
    N : int
        Number of oscillators (length of the result).
    mean, std : float
        Mean (> 0) and standard deviation (>= 0) of the normal distribution.
    seed : int or None
        Seed of ``numpy.random.default_rng``; the same seed gives the same array.
    gamma1 : float, optional
        If given, gamma[0] (oscillator 1) is set to this value instead of a draw.
    truncate : float, optional
        If given (> 0), draws outside mean +- truncate * std are redrawn too: a normal truncated to
        [max(0, mean - truncate std), mean + truncate std]. For large-N studies: with N draws the
        smallest untruncated gamma_n falls like mean - std sqrt(2 ln N) towards 0 (about 1e-3 at
        N = 10^5 for Normal(0.2, 0.05)), and the default transient 60 / min(gamma) grows with it;
        truncate=3 keeps min(gamma) >= mean - 3 std at every N. The same seed without ``truncate``
        gives the same array as before this option existed.

    Returns
    -------
    gamma : ndarray, shape (N,)
    """
    N = _check_N(N)
    mean = check_number("gamma mean", mean, positive=True)
    std = check_number("gamma std", std, nonnegative=True)
    require_oscillators(N, f"N={N} damping coefficients (the draw and the closed forms that are the cheapest use of "
                        f"them)")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
    lo, hi = 0.0, math.inf
    if truncate is not None:
        truncate = check_number("truncate", truncate, positive=True)
        lo, hi = max(0.0, mean - truncate * std), mean + truncate * std
    rng = np.random.default_rng(seed)
    g = rng.normal(mean, std, size=N)
    bad = g <= 0
    if bad.mean() > _MAX_REDRAW_FRACTION:
        raise ValueError(f"gamma ~ Normal({mean}, {std}) gives {bad.mean():.0%} non-positive damping "
                         f"coefficients; use a smaller std or a larger mean")
    bad |= (g < lo) | (g > hi)
    while bad.any():
        g[bad] = rng.normal(mean, std, size=int(bad.sum()))
        bad = (g <= 0) | (g < lo) | (g > hi)
    if gamma1 is not None:
        g[0] = check_number("gamma1", gamma1, positive=True)
    return g


def nondimensionalize(omega: float, K: float, F: float, gamma) -> dict:
    """Dimensional -> non-dimensional parameters of Sect. II (time tau = omega t; Eq. (2) (Newton) to (4)/(5)).

    Parameters
    ----------
    omega : float
        The force's angular frequency (> 0).
    K, F : float
        Dimensional coupling and force amplitude (>= 0).
    gamma : array_like
        Dimensional damping coefficients (> 0).

    Returns
    -------
    dict
        ``K = K/omega^2``, ``F = F/omega^2``, ``gamma = gamma/omega`` and ``rate_scale = omega^3``, the factor that
        turns a non-dimensional rate w back into energy per unit time.

    Examples
    --------
    >>> nondimensionalize(2.0, 8.0, 40.0, [0.4, 0.6])["F"]
    10.0
    """
    omega = check_number("omega", omega, positive=True)
    K = check_number("K", K, nonnegative=True)
    F = check_number("F", F, nonnegative=True)
    g = np.asarray(gamma, dtype=float)
    if not np.all(np.isfinite(g)) or not np.all(g > 0):
        raise ValueError("gamma must be finite and > 0")
    return {"K": K / omega**2, "F": F / omega**2, "gamma": g / omega, "rate_scale": omega**3}
