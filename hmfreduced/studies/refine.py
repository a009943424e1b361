"""Adaptive refinement of the atlas: subdivide the cells across which the state changes.

The atlas of depth D runs on the fine grid whose axes insert 2^D - 1 values between every two of the given ones
(evenly in log for a log axis): level 0 is the given grid; after level l (cells of 2^(D-l) fine steps), every cell
whose corners *disagree* is subdivided, its five midpoints (four edges and the centre) run at level l + 1. Corners
disagree (:data:`CRITERIA`, for any start done at two corners) when

* ``regime``: they reach different regimes (``regimes.classify``);
* ``branch``: they reach different branches in the sweeps' sense (:func:`hmfreduced.studies.continuation.changed`:
  oscillator 1's frequency, the Omega-set's frequency or R jump between them, as locking does);
* ``error``: the relative error of w_1^Omega of a closed form (any source of ``harmonic.SOURCES``, Eqs. (15)
  (mea), (22) (epsr1a), (28) (eps1b), (40) (w2)) lies on different sides of the 1 % or the 10 % contour.

A boundary is then resolved to one fine step, 2^D times finer than the given grid, at the cost of the cells it
crosses. The points never run (inside cells whose corners agree) are drawn and tabulated with the values of the
nearest point run (:func:`filled`): the cell around them is uniform in every criterion.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt

from . import continuation
from .axes import is_log
from .store import STATUS_DONE

__all__ = ["FIELDS", "CRITERIA", "ERROR_CONTOURS", "MAX_FINE_POINTS", "fine_axis", "check_refinement", "coarse_mask",
           "select", "filled"]

CRITERIA = ("regime", "branch", "error")
#: the stored fields the criteria read
FIELDS = ("regime", "frequency_1", "frequency_omega", "R_min", "err_w1_Omega")
#: the closed forms' relative errors whose contours a refined atlas resolves (the validity map's levels)
ERROR_CONTOURS = (0.01, 0.1)
# the budget of one atlas: the store's template evaluates the a-priori conditions at every fine point (~3 ms
# each: 1e5 points are 5 min) and a fully refined grid of this size x 4 starts would be ~4 CPU-days at N = 100
MAX_FINE_POINTS = 100_000


def fine_axis(values, depth: int) -> np.ndarray:
    """The axis with 2^depth - 1 values inserted between every two (geometrically on a log axis).

    Parameters
    ----------
    values : array_like
        Increasing values.
    depth : int

    Returns
    -------
    ndarray
        (len(values) - 1) 2^depth + 1 values; the given ones at every 2^depth-th place.
    """
    v = np.asarray(values, float)
    m = 2 ** depth
    if depth == 0 or v.size < 2:
        return v.copy()
    log = is_log(v)
    u = np.log(v) if log else v
    t = np.arange(m) / m
    fine = np.concatenate([u[k] + (u[k + 1] - u[k]) * t for k in range(v.size - 1)] + [u[-1:]])
    out = np.exp(fine) if log else fine
    out[::m] = v          # the given values exactly
    return out


def check_refinement(depth, criteria, n_x: int, n_y: int, n_starts: int) -> tuple[int, tuple]:
    """(depth, criteria) checked: ValueError (one line) for a negative depth, one over the budget, or an unknown
    criterion.

    Parameters
    ----------
    depth : int
    criteria : sequence of str
        Names of :data:`CRITERIA`.
    n_x, n_y, n_starts : int
        The given grid's size and the number of starts.

    Returns
    -------
    depth : int
    criteria : tuple of str
    """
    if isinstance(depth, bool) or not isinstance(depth, (int, np.integer)) or depth < 0:
        raise ValueError(f"depth must be an integer >= 0, got {depth!r}")
    criteria = tuple(criteria)
    bad = [c for c in criteria if c not in CRITERIA]
    if bad or not criteria:
        raise ValueError(f"unknown refinement criterion {','.join(bad) or '(none)'}: give names of {', '.join(CRITERIA)}")
    nx, ny = (n_x - 1) * 2 ** depth + 1, (n_y - 1) * 2 ** depth + 1
    if nx * ny > MAX_FINE_POINTS:
        raise ValueError(f"depth {depth} makes a fine grid of {ny} x {nx} = {nx * ny} cells (up to {nx * ny * n_starts} "
                         f"points with {n_starts} starts), above the budget of {MAX_FINE_POINTS} cells: give a smaller "
                         f"depth or a coarser grid")
    return int(depth), criteria


def coarse_mask(shape, depth: int) -> np.ndarray:
    """The level-0 points of the fine grid of ``shape`` (ny, nx).

    Parameters
    ----------
    shape : (int, int)
    depth : int

    Returns
    -------
    ndarray of bool
    """
    m = np.zeros(shape, bool)
    m[::2 ** depth, ::2 ** depth] = True
    return m


def _disagree(fields: dict, status: np.ndarray, corners, criteria) -> bool:
    """Whether the corners (list of (j, i)) disagree in any criterion, for any start done at two of them."""
    for s in range(status.shape[-1]):
        recs = [_rec(fields, j, i, s) for j, i in corners if status[j, i, s] == STATUS_DONE]
        for k, a in enumerate(recs):
            for b in recs[k + 1:]:
                if "regime" in criteria and a["regime"] != b["regime"]:
                    return True
                if "branch" in criteria and continuation.changed(a, b) is not None:
                    return True
                if "error" in criteria and any(np.any((a["err"] <= c) != (b["err"] <= c)) for c in ERROR_CONTOURS):
                    return True
    return False


def _rec(fields, j, i, s) -> dict:
    err = np.abs(np.asarray(fields["err_w1_Omega"][j, i, s], float))
    return {"regime": str(fields["regime"][j, i, s]), "frequency_1": float(fields["frequency_1"][j, i, s]),
            "frequency_omega": float(fields["frequency_omega"][j, i, s]), "R_min": float(fields["R_min"][j, i, s]),
            "err": np.nan_to_num(err, nan=np.inf)}


def select(fields: dict, status: np.ndarray, ran: np.ndarray, depth: int, level: int, criteria) -> np.ndarray:
    """The points to run at ``level`` + 1: the midpoints of every cell of ``level`` whose corners disagree.

    Parameters
    ----------
    fields : dict
        'regime', 'frequency_1', 'frequency_omega', 'R_min' (ny, nx, n_start) and 'err_w1_Omega'
        (ny, nx, n_start, n_source), as stored.
    status : ndarray
        (ny, nx, n_start).
    ran : ndarray of bool
        (ny, nx): the points of the levels run so far (a cell is compared only when its four corners are).
    depth, level : int
        The atlas's depth and the level just run (< depth).
    criteria : sequence of str

    Returns
    -------
    ndarray of bool
        (ny, nx).
    """
    ny, nx = status.shape[:2]
    s = 2 ** (depth - level)
    h = s // 2
    out = np.zeros((ny, nx), bool)
    for j in range(0, ny - 1, s):
        for i in range(0, nx - 1, s):
            corners = [(j, i), (j + s, i), (j, i + s), (j + s, i + s)]
            if all(ran[c] for c in corners) and _disagree(fields, status, corners, criteria):
                out[j + h, i] = out[j, i + h] = out[j + h, i + s] = out[j + s, i + h] = out[j + h, i + h] = True
    return out


def filled(ds):
    """A refined atlas with every point not run (``level`` < 0, or of a level interrupted) given the values of the
    nearest point done (a start done at it).

    Parameters
    ----------
    ds : xarray.Dataset
        An atlas (loaded); one without refinement is returned as it is.

    Returns
    -------
    xarray.Dataset
        The same variables; ``level`` keeps -1 where the values are borrowed.
    """
    if "level" not in ds or int(ds["level"].max()) <= 0:
        return ds               # not refined: every point is drawn as it is (not run: blank)
    xn, yn = ds.attrs["x_axis"], ds.attrs["y_axis"]
    done = (np.asarray(ds["status"].values) == STATUS_DONE).any(axis=-1)   # an interrupted level's points: not done
    if done.all() or not done.any():
        return ds
    _, (jj, ii) = distance_transform_edt(~done, return_indices=True)
    out = ds.copy()
    for k, v in ds.data_vars.items():
        if v.dims[:2] == (yn, xn) and k != "level":
            out[k] = (v.dims, np.asarray(v.values)[jj, ii], v.attrs)
    return out
