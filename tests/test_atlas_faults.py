"""Faults of the distributed atlas on a real external ``dask scheduler`` / ``dask worker`` pair started by the test.

* the scheduler killed (SIGKILL) mid-atlas: the command says so in one line and exits 3 (it exited 0 with a table of
  "not run" points and a client traceback, issue 27); a rerun on a new scheduler resumes and the store then equals
  a serial run's;
* the client (the command itself) killed with SIGKILL: a rerun resumes, nothing stored lost.

The runs use CVODE on N = 4 (no per-process compilation in the fresh workers), as tests/test_atlas.py does.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import hmfreduced as h
from hmfreduced.studies.atlas import STATUS_DONE, STATUS_NOT_RUN, atlas, open_atlas
from tests.test_atlas import assert_bitwise_equal

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals and process groups")

ROOT = Path(__file__).resolve().parent.parent
TWO_PI = 2 * np.pi
# a point takes ~0.3-1 s of CVODE here: enough points in flight to kill the scheduler among them
WINDOW = 12 * 12 * TWO_PI
ARGS = ["--N", "4", "--Kbar", "0.1", "--F", "1", "--seed", "1", "--gamma1", "0.22", "--method", "cvode",
        "--transient", "50", "--window", str(WINDOW), "--n-sub", "4", "--x", "F=0.4:30:6:log", "--y",
        "Kbar=0.1:1:2", "--starts", "rest,corotating"]
X = ("F", np.geomspace(0.4, 30.0, 6))
Y = ("Kbar", np.linspace(0.1, 1.0, 2))
OPTS = h.RunOptions(method="cvode", transient=50.0, window=WINDOW, n_sub=4)
# how long a freshly started scheduler and worker may take to come up
START_TIMEOUT = 60.0


def _base():
    return h.Params.from_Kbar(4, 0.1, 1.0, h.draw_gamma(4, 0.2, 0.05, seed=1, gamma1=0.22))


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "atlas.zarr"
    return atlas(_base(), X, Y, out=out, starts=("rest", "corotating"), options=OPTS, client="serial")


class Pair:
    """A ``dask scheduler`` and one single-threaded ``dask worker``, each its own process group."""

    def __init__(self, folder: Path):
        self.file = folder / f"scheduler-{time.monotonic_ns()}.json"
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        common = dict(cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        dask = [sys.executable, "-m", "dask"]
        self.scheduler = subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                                           "--no-dashboard", "--scheduler-file", str(self.file)], **common)
        deadline = time.monotonic() + START_TIMEOUT
        while not (self.file.exists() and self.file.stat().st_size):
            assert self.scheduler.poll() is None and time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.2)                                   # the file is written in one go, but be sure it is whole
        self.address = json.loads(self.file.read_text())["address"]
        self.worker = subprocess.Popen([*dask, "worker", "--scheduler-file", str(self.file), "--nthreads", "1",
                                        "--nworkers", "2", "--no-dashboard", "--memory-limit", "0"], **common)

    def kill_scheduler(self):
        os.killpg(self.scheduler.pid, signal.SIGKILL)
        self.scheduler.wait(timeout=30)

    def close(self):
        for p in (self.worker, self.scheduler):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


@pytest.fixture
def pairs(tmp_path):
    made = []

    def make():
        made.append(Pair(tmp_path))
        return made[-1]
    yield make
    for p in made:
        p.close()


def _start_atlas(out: Path, address: str):
    return subprocess.Popen([sys.executable, "-m", "hmfreduced", "atlas", *ARGS, "--out", str(out), "--scheduler",
                             address, "--progress"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)), start_new_session=True)


def _wait_stored(out: Path, proc, n: int, timeout: float = 120.0) -> int:
    """Poll the store until at least ``n`` points are stored; the number stored."""
    deadline = time.monotonic() + timeout
    while True:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"{n} points stored within {timeout:g} s"
        if out.exists():
            try:
                done = int((open_atlas(out)["status"].values == STATUS_DONE).sum())
            except Exception:   # noqa: BLE001 -- the store is being created
                done = 0
            if done >= n:
                return done
        time.sleep(0.1)


def _rerun_completes(out: Path, pairs, serial, n_before: int):
    pair = pairs()
    r = subprocess.run([sys.executable, "-m", "hmfreduced", "atlas", *ARGS, "--out", str(out), "--scheduler",
                        pair.address, "--progress"], cwd=ROOT, capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 0, r.stderr
    n_all = serial["status"].size
    assert f"{n_all - n_before} of {n_all} points to run" in r.stderr, r.stderr
    ds = xr.open_zarr(out).load()
    assert np.all(ds["status"].values == STATUS_DONE)
    assert_bitwise_equal(ds.drop_attrs(), serial.drop_attrs())


@pytest.mark.slow        # ~24 s with its set-up (make test-slow)
def test_scheduler_killed_mid_atlas_exits_3_in_one_line_and_resumes(serial, pairs, tmp_path):
    out = tmp_path / "a.zarr"
    pair = pairs()
    proc = _start_atlas(out, pair.address)
    try:
        _wait_stored(out, proc, 2)
        pair.kill_scheduler()
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    lines = [ln for ln in err.splitlines() if not ln.startswith(("atlas ", "stored "))]    # --progress lines
    assert proc.returncode == 3, err
    assert len(lines) == 1 and lines[0].startswith("hmfreduced atlas: cluster failure: lost the dask scheduler"), err
    assert "rerun the same command" in lines[0]
    st = open_atlas(out)["status"].values
    done = int((st == STATUS_DONE).sum())
    assert 2 <= done < st.size and np.all((st == STATUS_DONE) | (st == STATUS_NOT_RUN))
    _rerun_completes(out, pairs, serial, done)


@pytest.mark.slow     # ~15-75 s: a real cluster killed and rerun
def test_client_killed_with_sigkill_resumes(serial, pairs, tmp_path):
    """SIGKILL gives the command no chance to clean up: its lock dies with it (a rerun is not refused), the points
    stored stay stored, the rerun runs only the others."""
    out = tmp_path / "k.zarr"
    pair = pairs()
    proc = _start_atlas(out, pair.address)
    try:
        _wait_stored(out, proc, 2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
    st = open_atlas(out)["status"].values
    done = int((st == STATUS_DONE).sum())
    assert done >= 2 and np.all((st == STATUS_DONE) | (st == STATUS_NOT_RUN))
    pair.close()                     # its tasks of the dead client would otherwise still run there
    _rerun_completes(out, pairs, serial, done)


@pytest.mark.slow      # ~45 s; the default suite keeps tests/test_atlas.py's lock test (a lock held by the test itself)
def test_two_atlases_on_one_store_the_second_is_refused(tmp_path, capsys):
    """While one atlas (a real command on its own LocalCluster) writes a store, a second on the same store is refused
    with one line and exit 2, and writes nothing; the first completes."""
    from hmfreduced.cli import main

    out = tmp_path / "two.zarr"
    first = subprocess.Popen([sys.executable, "-m", "hmfreduced", "atlas", *ARGS, "--out", str(out), "--workers", "1"],
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=dict(os.environ, PYTHONPATH=str(ROOT)), start_new_session=True)
    try:
        _wait_stored(out, first, 1)
        before = open_atlas(out)["status"].values.copy()
        assert main(["atlas", *ARGS, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "another process is writing" in err, err
        assert np.all(open_atlas(out)["status"].values >= before)          # nothing undone by the refused one
        _, ferr = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
            first.communicate()
    assert first.returncode == 0, ferr
    assert np.all(open_atlas(out)["status"].values == STATUS_DONE)


# the soak: 200 points (10 x 10 x 2 starts), a worker killed every KILL_EVERY s while they run
SOAK_X = ("F", np.geomspace(0.4, 30.0, 10))
SOAK_Y = ("Kbar", np.geomspace(0.1, 1.0, 10))
# (window 8 x 12 periods: with 4 x 12 the faster kernels of Dec 18 finished the 200 points in ~20 s, two kills)
SOAK_OPTS = h.RunOptions(method="cvode", transient=50.0, window=8 * 12 * TWO_PI, n_sub=4)
# a killed worker's restart (a fresh process importing the package) takes 2-10 s here: kills more often than that
# only stall the atlas (measured: at 1.5-6 s, 53 of 200 points in 4 min)
KILL_EVERY = 8.0


@pytest.mark.slow
def test_soak_random_worker_kills(tmp_path):
    """200 points on a LocalCluster of 2 workers, one of them SIGKILLed at random every 4-12 s (the nanny
    restarts it): every point is stored once, done, and equal bit for bit to a serial run."""
    import logging
    import random
    import threading

    from distributed import Client

    from hmfreduced.studies.atlas import local_cluster

    starts = ("rest", "corotating")
    ref = atlas(_base(), SOAK_X, SOAK_Y, out=tmp_path / "serial.zarr", starts=starts, options=SOAK_OPTS,
                client="serial")
    rng = random.Random(27)
    stop, kills = threading.Event(), []
    stored = []
    with local_cluster(2, silence_logs=logging.CRITICAL) as lc, Client(lc) as client:
        def killer():
            while not stop.wait(rng.uniform(0.5, 1.5) * KILL_EVERY):
                try:
                    pids = client.run(os.getpid, nanny=False)
                except Exception:   # noqa: BLE001 -- a worker is restarting: try at the next tick
                    continue
                if len(pids) == 2:          # both up: one is killed, the other keeps the atlas going
                    pid = rng.choice(sorted(pids.values()))
                    os.kill(pid, signal.SIGKILL)
                    kills.append(pid)

        t = threading.Thread(target=killer, daemon=True)
        t.start()
        try:
            ds = atlas(_base(), SOAK_X, SOAK_Y, out=tmp_path / "soak.zarr", starts=starts, options=SOAK_OPTS,
                       client=client, on_event=stored.append)
        finally:
            stop.set()
            t.join()
    assert len(kills) >= 3, f"only {len(kills)} kills: the soak did not soak"
    labels = [s for s in stored if s.startswith("stored ")]
    assert len(labels) == 200 and len(set(labels)) == 200          # every point stored once
    assert np.all(ds["status"].values == STATUS_DONE)
    assert_bitwise_equal(ds, ref)


def _hog(spec):
    """A task that holds ``spec['bytes']`` of memory for a moment (pages touched, so that they count)."""
    a = np.ones(spec["bytes"] // 8)
    time.sleep(2.0)
    return {"sum": float(a[:10].sum())}


# a worker's memory limit, and what the hog takes: far beyond the nanny's terminate threshold (95 % of the limit)
WORKER_LIMIT = "400MB"
HOG_BYTES = 1_000_000_000


@pytest.mark.slow     # ~11 s: a worker grows past 1 GB
def test_a_worker_over_its_memory_limit_fails_the_task_with_the_reason():
    """The nanny kills a worker that exceeds its memory limit; the scheduler retries the task on a restarted worker
    and, after dask's allowed failures, gives up: the engine returns the task as an error naming KilledWorker (what
    the atlas stores as a failed point with its reason, tests/test_atlas.py), and the engine does not hang."""
    import logging

    from distributed import Client, LocalCluster

    from hmfreduced.studies import engine

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      memory_limit=WORKER_LIMIT, silence_logs=logging.CRITICAL) as lc, Client(lc) as client:
        eng = engine.Distributed(client).submit([{"fn": _hog, "spec": {"bytes": HOG_BYTES}, "key": "hog-1",
                                                  "label": "the hog"}])
        got = list(eng.run())
    assert len(got) == 1
    _, result, error = got[0]
    assert result is None and error is not None and "KilledWorker" in error, error


# the store of the small atlas below takes ~1 MB; the disk is a tmpfs of this size, filled by a ballast file
TMPFS_SIZE = "16m"


@pytest.fixture
def small_disk(tmp_path):
    """A folder on a tmpfs of its own (root only: CI runs as root); skipped where it cannot be mounted."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={TMPFS_SIZE}", "tmpfs", str(disk)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


def _fill(disk: Path) -> Path:
    """Write a ballast file until the device is full."""
    ballast = disk / "ballast"
    block = b"\0" * 65536
    fd = os.open(ballast, os.O_WRONLY | os.O_CREAT)
    try:
        while True:
            try:
                os.write(fd, block)
            except OSError:
                try:                       # the last partial block
                    os.write(fd, block[:4096])
                except OSError:
                    break
    finally:
        os.close(fd)
    return ballast


def test_disk_filling_during_the_store_writes(serial, small_disk, capsys, monkeypatch):
    """The disk fills after the first point is stored: the command says so in one line (exit 4, results not written
    where asked), the store opens and loads whole (no corrupt chunk) with the stored points intact; once space is
    freed the same command resumes and the store equals a serial run's."""
    from hmfreduced.cli import main
    from hmfreduced.studies import store

    out = small_disk / "a.zarr"
    real = store.Writer.write
    ballast = []

    def write_then_fill(self, *a, **k):
        real(self, *a, **k)
        if not ballast:
            ballast.append(_fill(small_disk))
    monkeypatch.setattr(store.Writer, "write", write_then_fill)
    argv = ["atlas", *ARGS, "--out", str(out), "--workers", "1"]
    assert main(argv) == 4
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no space left on the device" in err and "rerun the same command" in err, err
    ds = xr.open_zarr(out).load()                 # every chunk readable
    done = ds["status"].values == STATUS_DONE
    assert 1 <= done.sum() < done.size
    for k in ("w1_Omega", "w1_F", "frequency_1"):
        assert np.array_equal(ds[k].values[done], serial[k].values[done])
    monkeypatch.setattr(store.Writer, "write", real)
    ballast[0].unlink()
    assert main(argv) == 0, capsys.readouterr().err
    capsys.readouterr()
    assert_bitwise_equal(xr.open_zarr(out).load().drop_attrs(), serial.drop_attrs())
