"""The package's one number validator: a finite number or an integer in range, else one-line ValueError.

Every public entry point (Params, RunOptions, the studies, the command line through them) checks its numbers with
:func:`check_number` and :func:`check_int`, so that a bad value is refused before any work with a message naming
it (NaN, inf, booleans, complex numbers and strings included).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["check_number", "check_int"]


def check_number(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False,
                 below: float | None = None, at_least: float | None = None) -> float:
    """``value`` as a finite float, or ValueError with one line naming ``name``.

    Parameters
    ----------
    name : str
        How the message names the value (``"rtol"``, ``"gamma mean"``).
    value : object
        A real number (int, float, numpy scalar, numeric string); booleans and complex numbers are refused.
    positive, nonnegative : bool
        Require v > 0, or v >= 0.
    below, at_least : float, optional
        Require v < below, or v >= at_least.

    Returns
    -------
    float

    Examples
    --------
    >>> check_number("rtol", "1e-8", below=1.0)
    1e-08
    >>> check_number("F", float("nan"))
    Traceback (most recent call last):
    ...
    ValueError: F must be finite, got nan
    """
    if isinstance(value, bool) or isinstance(value, (complex, np.complexfloating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0, got {v:g}")
    if nonnegative and v < 0:
        raise ValueError(f"{name} must be >= 0, got {v:g}")
    if below is not None and not v < below:
        raise ValueError(f"{name} must be < {below:g}, got {v:g}")
    if at_least is not None and v < at_least:
        raise ValueError(f"{name} must be >= {at_least:g}, got {v:g}")
    return v


def check_int(name: str, value: Any, *, minimum: int, maximum: int | None = None) -> int:
    """``value`` as an int within [minimum, maximum], or ValueError with one line naming ``name``.

    Parameters
    ----------
    name : str
        How the message names the value.
    value : object
        An integer (a float with an integral value is accepted); booleans are refused.
    minimum : int
    maximum : int, optional

    Returns
    -------
    int

    Examples
    --------
    >>> check_int("n_sub", 8.0, minimum=2)
    8
    """
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        value = int(value)
    if not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {v}")
    return v
