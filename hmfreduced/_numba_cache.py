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
    try:
        cache.mkdir(exist_ok=True)
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            f.unlink(missing_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass
