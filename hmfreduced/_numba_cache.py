"""Keep numba's on-disk cache consistent with the package's compiled code, and start its threads properly.

numba invalidates a cached function only when the source file that defines it changes, not when a function it
calls (and compiles into itself) changes in another file: after an edit of ``model/kernels.py`` or
``solve/steppers.py`` the cached loops of ``solve/_compiled.py`` would still hold the old code (seen: a crash with a
stale stepper). So before the first compiled call of a process (:func:`ready`, not at import) the package compares a
digest of its compiled modules with the one recorded next to the cache and, when they differ, removes the package's
cache entries; numba then compiles once and caches again. A read-only installation is left alone.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
from pathlib import Path

import numpy as np

__all__ = ["ready", "refresh", "lock", "call", "COMPILED_DIRS"]

_PKG = Path(__file__).resolve().parent
#: the folders whose modules define numba functions calling into other modules' numba functions (and averaging.py)
COMPILED_DIRS = ("model", "solve")
_STAMP = "hmfreduced-numba-sources.sha256"

# How numba's OpenMP threads (libgomp, loaded when the threading layer starts) wait between parallel loops.
# libgomp's default spins ~3 ms before sleeping: with more runnable processes than cores the spinning threads took
# the cores the working threads needed (N = 30001, 1 + 1 tau: 29 s threaded vs 1.4 s serial at load 12 on 2 cores).
# Passive waiting (no spin) avoids that but makes every parallel loop pay a thread wake-up (~60 us here against ~2 us
# when spinning; a DOP853 step has ~40 loops), which held the speed-up at N = 1e5 to 1.4x on 2 free cores. A short
# spin, 10^4 iterations (~0.1 ms by libgomp's estimate), gets 1.7-1.8x there and costs little at load 5
# (bench/README.md, "Size scaling"). A user's OMP_WAIT_POLICY or GOMP_SPINCOUNT wins. libgomp reads it once, when it
# is loaded: :func:`ready` sets it just before it starts the threading layer (never at import).
GOMP_SPINCOUNT = "10000"


def _sources() -> list[Path]:
    files = [_PKG / "averaging.py"]
    for d in COMPILED_DIRS:
        files += sorted((_PKG / d).glob("*.py"))
    return files


def refresh() -> None:
    """Remove the package's numba cache entries if its compiled sources changed since they were written."""
    h = hashlib.sha256()
    for f in _sources():
        try:
            h.update(str(f.relative_to(_PKG)).encode() + f.read_bytes())
        except OSError:
            return
    digest = h.hexdigest()
    stamp = _PKG / "__pycache__" / _STAMP
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    with lock():
        try:
            if stamp.read_text() == digest:      # another process refreshed it meanwhile
                return
        except OSError:
            pass
        try:
            for d in ["", *COMPILED_DIRS]:
                cache = _PKG / d / "__pycache__"
                cache.mkdir(exist_ok=True)
                for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                    f.unlink(missing_ok=True)
            stamp.write_text(digest)
        except OSError:
            pass


# Several processes (the figure pipeline's workers, an atlas's dask workers, the test suite) may compile the same
# function at once, and numba's cache is not safe for that: two processes that both save a new entry of one function
# can pair one's index with the other's machine code (seen here: a segmentation fault in a worker). Compiling,
# loading and saving therefore happen under a file lock, once per function and argument types in each process;
# later calls take no lock.
_SEEN: set = set()
_READY = False


@contextlib.contextmanager
def lock():
    """An exclusive lock on the package's numba cache (a no-op where the cache folder is not writable)."""
    path = _PKG / "__pycache__" / "hmfreduced-numba.lock"
    try:
        path.parent.mkdir(exist_ok=True)
        fh = open(path, "a")
    except OSError:
        yield
        return
    try:
        fcntl.flock(fh, fcntl.LOCK_EX)
        yield
    finally:
        fcntl.flock(fh, fcntl.LOCK_UN)
        fh.close()


def ready() -> None:
    """Before the first compiled call of a process: the cache checked (:func:`refresh`), the threads' wait policy
    set, numba's threading layer started. Cheap after the first call.

    The threading layer must be started explicitly: the cached stepper loops are plain (not ``parallel=True``)
    functions whose code includes the threaded loops, and numba starts the layer only when it compiles or calls a
    parallel function itself; a loop loaded from the disk cache in a fresh process then ran with the layer unset and
    crashed (a segmentation fault in the figure pipeline's workers). ``numba.get_num_threads()`` starts it.
    """
    global _READY
    if _READY:
        return
    if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
        os.environ["GOMP_SPINCOUNT"] = GOMP_SPINCOUNT
    import numba

    refresh()
    numba.get_num_threads()
    _READY = True


def _signature(a):
    """A key of the numba type an argument gets, at least as fine as ``numba.typeof`` (arrays by dtype, dimensions,
    contiguity, writeability and alignment; tuples by class and elements; Python numbers by type; anything else by
    identity) and ~20x cheaper: a stability run calls the compiled loops a few hundred times, and ``numba.typeof`` of
    the work tuples cost ~0.3 ms a call."""
    t = type(a)
    if t is float or t is int or t is bool or a is None:
        return t
    if isinstance(a, np.ndarray):
        f = a.flags
        return a.dtype.str, a.ndim, f.c_contiguous, f.f_contiguous, f.writeable, f.aligned
    if isinstance(a, tuple):
        return t, tuple(_signature(x) for x in a)
    if isinstance(a, np.generic):
        return a.dtype.str
    return t, id(a)


def call(fn, *args):
    """``fn(*args)`` for a numba dispatcher, after :func:`ready`; its first call with these argument types holds
    :func:`lock`.

    Parameters
    ----------
    fn : numba dispatcher
    *args
        Its arguments.

    Returns
    -------
    object
        What ``fn`` returns.
    """
    ready()
    key = (id(fn), tuple(_signature(a) for a in args))
    if key in _SEEN:
        return fn(*args)
    with lock():
        out = fn(*args)
    _SEEN.add(key)
    return out
