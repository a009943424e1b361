"""numba's on-disk cache across processes.

The figure pipeline's two worker processes compile the stepper wrappers at the same time from an
empty cache; the next process that loaded those entries crashed with a segmentation fault (numba's
threading layer was not started: the wrappers are plain functions whose code holds the threaded
loops, and numba starts the layer only for parallel functions it compiles or calls itself). Seen
every time with `hmfreduced figures --quick` run twice from an empty cache, before
``hmfreduced._numba_cache.call`` started the layer. The test runs that sequence on a private copy of
the package, so its cache is empty and no other test's processes share it.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _figures(pkg: Path, out: Path, tmp: Path):
    env = dict(os.environ, PYTHONPATH=str(pkg), HMFREDUCED_CACHE=str(tmp / "panels"))
    return subprocess.run([sys.executable, "-X", "faulthandler", "-m", "hmfreduced", "figures", "--quick",
                           "--no-check", "--outdir", str(out)], cwd=tmp, env=env, capture_output=True, text=True,
                          timeout=600)


@pytest.mark.slow        # ~60 s: three fresh interpreters compiling the stepper wrappers (make test-slow)
def test_cache_written_by_two_workers_at_once_loads_in_new_processes(tmp_path):
    pkg = tmp_path / "pkg"
    shutil.copytree(ROOT / "hmfreduced", pkg / "hmfreduced", ignore=shutil.ignore_patterns("__pycache__"))
    cold = _figures(pkg, tmp_path / "out", tmp_path)
    assert cold.returncode == 0, cold.stderr[-2000:]
    assert list((pkg / "hmfreduced" / "__pycache__").glob("*.nbi")), "nothing was cached"
    shutil.rmtree(tmp_path / "panels")          # recompute the panels: load every compiled loop from disk
    warm = _figures(pkg, tmp_path / "out", tmp_path)
    assert warm.returncode == 0, warm.stderr[-2000:]
    assert "computed" in warm.stderr


def test_call_keys_are_at_least_as_fine_as_numba_types():
    """``call`` holds the first-call lock per key of its arguments (a cheap structural signature, not numba.typeof):
    arguments numba types differently must never share a key, or a compilation would run without the lock."""
    import collections

    import numba

    from hmfreduced._numba_cache import _signature

    Pair = collections.namedtuple("Pair", "a b")
    a = np.zeros((4, 3))
    ro = np.zeros(5)
    ro.setflags(write=False)
    samples = [1.0, 2, True, None, np.float64(1.0), np.int32(3), np.zeros(3), np.zeros(3, np.int64), np.zeros((2, 2)),
               a, a[:, 1], a.T, np.asfortranarray(a), ro, (np.zeros(3), 1.0), (np.zeros(3), 1), (1.0, np.zeros(3)),
               Pair(np.zeros(3), 1.0), (np.zeros(3), (1.0, np.zeros(2))), (np.zeros(3), (1.0, np.zeros((2, 2))))]
    by_key = {}
    for s in samples:
        by_key.setdefault(repr(_signature(s)), set()).add(str(numba.typeof(s)))
    assert all(len(types) == 1 for types in by_key.values()), by_key
    assert len({str(numba.typeof(s)) for s in samples}) <= len(by_key)
