"""Keep numba's on-disk cache consistent with the package's compiled code.

numba invalidates a cached function only when the source file that defines it changes, not when a
function it calls (and compiles into itself) changes in another file: after an edit of
``kernels.py`` or ``_steppers.py`` the cached right-hand sides and stepper wrappers of ``full.py``,
``reduced.py`` and ``ringdown.py`` would still hold the old code (seen: a crash with a stale
stepper). So at import the package compares a digest of its compiled modules with the one recorded
next to the cache and, when they differ, removes the package's cache entries; numba then compiles
once and caches again. A read-only installation is left alone.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
from pathlib import Path

# every module that defines numba functions calling into another module's numba functions
COMPILED = ("averaging.py", "kernels.py", "_steppers.py", "full.py", "reduced.py", "ringdown.py")


def refresh() -> None:
    pkg = Path(__file__).resolve().parent
    cache = pkg / "__pycache__"
    h = hashlib.sha256()
    for name in COMPILED:
        try:
            h.update(name.encode() + (pkg / name).read_bytes())
        except OSError:
            return
    digest = h.hexdigest()
    stamp = cache / "hmfreduced-numba-sources.sha256"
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
            cache.mkdir(exist_ok=True)
            for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                f.unlink(missing_ok=True)
            stamp.write_text(digest)
        except OSError:
            pass


# Several processes (the figure pipeline's workers, an atlas's dask workers, the test suite) may
# compile the same function at once, and numba's cache is not safe for that: two processes that both
# save a new entry of one function can pair one's index with the other's machine code (seen here: a
# segmentation fault in a worker). Compiling, loading and saving therefore happen under a file lock,
# once per function and argument types in each process; later calls take no lock.
_SEEN: set = set()


@contextlib.contextmanager
def lock():
    """An exclusive lock on the package's numba cache (a no-op where the cache folder is not writable)."""
    path = Path(__file__).resolve().parent / "__pycache__" / "hmfreduced-numba.lock"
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


def call(fn, *args):
    """``fn(*args)`` for a numba dispatcher; its first call with these argument types holds :func:`lock`.

    The first call in a process also starts numba's threading layer. The cached stepper wrappers are
    plain (not ``parallel=True``) functions whose code includes the threaded loops, and numba starts
    the layer only when it compiles or calls a parallel function itself: a wrapper loaded from the
    disk cache in a fresh process then ran with the layer unset and crashed (a segmentation fault in
    the figure pipeline's workers, reproducible with a cache written by two processes at once).
    ``numba.get_num_threads()`` starts it (public API; cheap: libgomp makes its threads at the first
    parallel loop).
    """
    import numba

    if not _SEEN:
        numba.get_num_threads()
    key = (id(fn), tuple(numba.typeof(a) for a in args))
    if key in _SEEN:
        return fn(*args)
    with lock():
        out = fn(*args)
    _SEEN.add(key)
    return out
