"""The parameter axes of sweeps, atlases and continuations: what changing one parameter means.

Axes (:data:`AXES`), applied in this order by :func:`point_params`:

* ``N``: the number of oscillators, Kbar kept; the Omega-set damping resampled at N-1 evenly spaced quantiles of the
  base's Omega-set damping and rescaled to its <gamma> and sigma_gamma (gamma_1 kept). A sweep cannot continue a
  state across N.
* ``K`` or ``Kbar``: the coupling;
* ``F``: the force amplitude;
* ``gamma1``: oscillator 1's damping;
* ``gamma_mean``: the Omega-set's damping rescaled to this mean (its relative dispersion kept);
* ``sigma_gamma``: the Omega-set's deviations from <gamma> rescaled to this standard deviation.
"""

from __future__ import annotations

import math

import numpy as np

from ..params import Params, require_oscillators

__all__ = ["AXES", "RAMPABLE", "Axis", "point_params", "parse_axis", "check_axes", "axis_attrs", "is_log", "axis_is_log"]

AXES = ("F", "K", "Kbar", "gamma1", "gamma_mean", "sigma_gamma", "N")
#: the axes a state can be carried along (N changes the state's size)
RAMPABLE = tuple(a for a in AXES if a != "N")
_ORDER = ("N", "K", "Kbar", "F", "gamma1", "gamma_mean", "sigma_gamma")


# --------------------------------------------------------------------------- axes
def _resample_gamma(base: Params, N: int) -> np.ndarray:
    if N == base.N:
        return base.gamma.copy()
    require_oscillators(N, f"axis value N={N} (its damping coefficients and the cheapest use of them)")
    om = np.sort(base.gamma_omega)
    # the quantiles at (i + 1/2)/(N - 1) with linear interpolation (np.quantile's default), by np.interp: the same
    # values to rounding, at ~1 % of np.quantile's cost for many quantiles (1 s at N = 1e6)
    q = (np.arange(N - 1) + 0.5) / (N - 1)
    new = np.interp(q * (om.size - 1), np.arange(om.size), om)
    if new.size > 1 and new.std() > 0:
        new = base.gamma_mean + (new - new.mean()) * (base.sigma_gamma / new.std())
    else:
        new = np.full(N - 1, base.gamma_mean)
    return np.concatenate([[base.gamma1], new])


def point_params(base: Params, **values) -> Params:
    """``base`` with the axis values applied (see the module docstring for their meaning).

    Parameters
    ----------
    base : Params
        The parameters the values modify.
    **values : float
        {axis name of :data:`AXES`: value}.

    Returns
    -------
    Params
        ValueError (one line) for an unknown axis or values that give invalid parameters.
    """
    for name in values:
        if name not in AXES:
            raise ValueError(f"unknown axis {name!r}; choose from {', '.join(AXES)}")
    if "K" in values and "Kbar" in values:
        raise ValueError("give K or Kbar as an axis, not both")
    p = base
    for name in _ORDER:
        if name not in values:
            continue
        v = values[name]
        if name == "N":
            if float(v) != int(v) or int(v) < 2:
                raise ValueError(f"axis N needs integers >= 2, got {v!r}")
            N = int(v)
            p = Params.from_Kbar(N, p.Kbar, p.F, _resample_gamma(p, N))
        elif name in ("K", "Kbar", "F"):
            p = p.replace(**{name: float(v)})
        elif name == "gamma1":
            g = p.gamma.copy()
            g[0] = float(v)
            p = p.replace(gamma=g)
        elif name == "gamma_mean":
            g = p.gamma.copy()
            with np.errstate(over="ignore"):    # a rescaling beyond float64 gives inf: Params refuses it in one line
                g[1:] *= float(v) / g[1:].mean()
            p = p.replace(gamma=g)
        else:
            g = p.gamma.copy()
            s = float(np.std(g[1:]))
            if s == 0 and float(v) != 0:
                raise ValueError("axis sigma_gamma needs a base with dispersed Omega-set damping (sigma_gamma > 0)")
            m = g[1:].mean()
            g[1:] = m + (g[1:] - m) * (float(v) / s if s > 0 else 0.0)
            if np.any(g[1:] <= 0):
                raise ValueError(f"sigma_gamma = {float(v):g} makes some Omega-set damping non-positive "
                                 f"(<gamma> = {m:g}); use a smaller dispersion")
            p = p.replace(gamma=g)
    return p


class Axis(tuple):
    """An axis: the pair (name, values), which unpacks as one, and its spacing.

    The spacing comes from the axis specification (``NAME=lo:hi:n:log``), so a log axis of two points is stored
    and drawn as one (two values alone cannot tell).

    Parameters
    ----------
    name : str
        A name of :data:`AXES`.
    values : ndarray
        The axis's values.
    log : bool or None
        Log-spaced (True), evenly spaced (False), or not said (None: inferred from 3 or more values).

    Examples
    --------
    >>> name, values = Axis("F", [1.0, 100.0], log=True)
    >>> name, Axis("F", [1.0, 100.0], log=True).log
    ('F', True)
    """

    def __new__(cls, name: str, values, log: bool | None = None):
        self = super().__new__(cls, (name, values))
        self.log = log
        return self

    @property
    def name(self) -> str:
        """The axis's name.

        Returns
        -------
        str
        """
        return self[0]

    @property
    def values(self) -> np.ndarray:
        """The axis's values.

        Returns
        -------
        ndarray
        """
        return self[1]


def parse_axis(text: str) -> Axis:
    """'NAME=lo:hi:n[:log]' -> (NAME, n values from lo to hi, evenly or log-spaced); ValueError (one line).

    Parameters
    ----------
    text : str
        ``NAME=lo:hi:n`` (evenly spaced) or ``NAME=lo:hi:n:log`` (geometric), NAME in :data:`AXES`.

    Returns
    -------
    Axis
        Unpacks as ``name, values``; ``.log`` is the spacing asked for.

    Examples
    --------
    >>> name, values = ax = parse_axis("F=1:100:2:log")
    >>> name, values.tolist(), ax.log
    ('F', [1.0, 100.0], True)
    """
    try:
        name, rng = text.split("=", 1)
        parts = rng.split(":")
        if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
            raise ValueError
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        raise ValueError(f"axis must look like NAME=lo:hi:n or NAME=lo:hi:n:log, got {text!r}") from None
    log = len(parts) == 4
    name = name.strip()
    if name not in AXES:
        raise ValueError(f"unknown axis {name!r} in {text!r}; choose from {', '.join(AXES)}")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"axis {text!r}: bounds must be finite")
    if n < 1:
        raise ValueError(f"axis {text!r}: need n >= 1 points")
    if log and (lo <= 0 or hi <= 0):
        raise ValueError(f"axis {text!r}: a log axis needs positive bounds")
    if hi < lo or (n > 1 and hi == lo):
        raise ValueError(f"axis {text!r}: empty range (need lo < hi for n > 1, lo <= hi always)")
    with np.errstate(over="ignore", invalid="ignore"):     # a range near float64's limits: refused below, in one line
        values = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"axis {text!r}: the range's values exceed float64 (lo, hi and hi - lo must stay below 1.8e308)")
    if name == "N":
        values = np.round(values)
        if np.any(values < 2) or np.unique(values).size != values.size:
            got = ", ".join(f"{v:.0f}" for v in values)     # not astype(int): 1e19 overflows int64
            raise ValueError(f"axis {text!r}: N values must be distinct integers >= 2, got {got}")
    return Axis(name, values, log)


def check_axes(base: Params, axes, options=None) -> None:
    """ValueError (one line) unless every (name, values) axis is distinct and its extreme values give valid parameters.

    Parameters
    ----------
    base : Params
        The parameters the axes modify (:func:`point_params`).
    axes : sequence of (str, array_like)
        The axes' names and values.
    options : RunOptions, optional
        Also refuse the corners whose run :func:`hmfreduced.simulate` would refuse before integrating
        (:meth:`~hmfreduced.solve.options.RunOptions.resolve`: a default transient beyond float64's reach at
        an extreme damping), with the message ``simulate`` gives.

    Returns
    -------
    None
    """
    names = [a[0] for a in axes]
    for name in names:
        if name not in AXES:
            raise ValueError(f"unknown axis {name!r}; choose from {', '.join(AXES)}")
    if len(set(names)) != len(names):
        raise ValueError(f"the same axis twice ({', '.join(names)}): give two different parameters")
    if {"K", "Kbar"} <= set(names):
        raise ValueError("give K or Kbar as an axis, not both")
    for name, values in axes:
        values = np.asarray(values, dtype=float)
        if values.ndim != 1 or values.size < 1 or not np.all(np.isfinite(values)):
            raise ValueError(f"axis {name}: need a non-empty one-dimensional array of finite values")
    if options is not None and "N" in names:       # the runs at the largest N must fit (checked before resampling)
        n_max = float(np.max(np.asarray(dict(axes)["N"], dtype=float)))
        if n_max.is_integer():
            require_oscillators(n_max, f"a run at axis value N={n_max:.0f}", run=True)
    corners = [dict(zip(names, c)) for c in _corners([np.asarray(v, float) for _, v in axes])]
    for c in corners:
        try:
            p = point_params(base, **c)
            if options is not None:
                options.resolve(p)
        except ValueError as exc:
            raise ValueError(f"axis values {', '.join(f'{k}={v:g}' for k, v in c.items())}: {exc}") from None


def _corners(arrays):
    if not arrays:
        return [()]
    return [(v,) + rest for v in (arrays[0].min(), arrays[0].max()) for rest in _corners(arrays[1:])]


def axis_attrs(axis: str, values=None, log: bool | None = None) -> dict:
    """CF-style attributes of an axis coordinate: long name, units and (given its values) its spacing.

    Parameters
    ----------
    axis : str
        A name of :data:`AXES`.
    values : array_like, optional
        The axis's values.
    log : bool, optional
        Whether the axis is log-spaced (None: inferred from ``values`` by :func:`is_log`).

    Returns
    -------
    dict
        'long_name', 'units' and, with ``values``, 'spacing' ('log' or 'linear').
    """
    names = {"F": "force amplitude F", "K": "coupling K", "Kbar": "coupling Kbar = (N-1) K / N",
             "gamma1": "damping gamma_1 of oscillator 1", "gamma_mean": "mean damping <gamma> of the Omega-set",
             "sigma_gamma": "standard deviation sigma_gamma of the Omega-set damping", "N": "number of oscillators N"}
    attrs = {"long_name": names[axis], "units": "1"}
    if values is not None:
        attrs["spacing"] = "log" if (is_log(values) if log is None else log) else "linear"
    return attrs


def is_log(v) -> bool:
    """Whether axis values are log-spaced (at least 3 positive values in geometric progression).

    Parameters
    ----------
    v : array_like
        Axis values.

    Returns
    -------
    bool
    """
    v = np.asarray(v, float)
    if v.size < 3 or np.any(v <= 0):
        return False
    d = np.diff(np.log(v))
    return bool(np.allclose(d, d[0], rtol=1e-6))


def axis_is_log(ds, name: str) -> bool:
    """Whether the axis ``name`` of a sweep or atlas Dataset is log-spaced.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep (:func:`hmfreduced.studies.sweep.sweep`) or an atlas.
    name : str
        One of its axes.

    Returns
    -------
    bool
        The coordinate's 'spacing' attribute (written from the axis specification, so a log axis of two points is
        one), else the atlas's 'x_log'/'y_log' (files written before 'spacing'), else :func:`is_log` of the values.
    """
    spacing = ds[name].attrs.get("spacing")
    if spacing is not None:
        return spacing == "log"
    for which in ("x", "y"):
        if ds.attrs.get(f"{which}_axis") == name and f"{which}_log" in ds.attrs:
            return bool(ds.attrs[f"{which}_log"])
    return is_log(ds[name].values)
