"""The atlas: store, resumption, dask.distributed engine (a real LocalCluster), bad input.

The runs use CVODE on N = 4 with short windows: CVODE needs no per-process compilation (the compiled
DOP853 loop is compiled once in every new worker process), so two fresh worker processes are ready
in seconds; the engine does not depend on the method.
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

import hmfreduced as h
from hmfreduced.cli import main
from hmfreduced.studies.atlas import STATUS_DONE, atlas, boundary_table, map_table, open_atlas
from tests.conftest import interrupt_when_ready

TWO_PI = 2 * np.pi
OPTS = h.RunOptions(method="cvode", transient=50.0, window=4 * 12 * TWO_PI, n_sub=4)
X = ("F", [0.4, 30.0])
Y = ("Kbar", [0.1, 1.0])
STARTS = ("rest", "corotating", "up", "down")
# the only variable that differs between identical computations
NONDETERMINISTIC = {"wall_time"}


def base():
    return h.Params.from_Kbar(4, 0.1, 1.0, h.draw_gamma(4, 0.2, 0.05, seed=1, gamma1=0.22))


def assert_bitwise_equal(a: xr.Dataset, b: xr.Dataset, skip=()):
    assert set(a.variables) == set(b.variables)
    for k in a.variables:
        if k in NONDETERMINISTIC or k in skip:
            continue
        va, vb = np.asarray(a[k].values), np.asarray(b[k].values)
        assert va.shape == vb.shape, k
        if va.dtype.kind == "f":
            assert va.tobytes() == vb.tobytes(), k
        else:
            assert [str(v) for v in va.ravel()] == [str(v) for v in vb.ravel()], k
    assert a.attrs == b.attrs


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "atlas.zarr"
    ds = atlas(base(), X, Y, out=out, starts=STARTS, options=OPTS, client="serial")
    return out, ds


@pytest.fixture(scope="module")
def cluster():
    import logging

    from distributed import Client

    from hmfreduced.studies.atlas import local_cluster

    with local_cluster(2, silence_logs=logging.CRITICAL) as lc, Client(lc) as client:   # what the command starts
        yield lc, client


def test_store_holds_everything(serial):
    out, ds = serial
    o = xr.open_zarr(out)
    assert o["w1_Omega"].dims == ("Kbar", "F", "start") and o["w_Omega"].dims == ("Kbar", "F", "start", "oscillator")
    assert o["err_w1_Omega"].dims == ("Kbar", "F", "start", "source")
    assert o.attrs["hmfreduced_version"] == h.__version__ and "transient" in o.attrs["run_options"]
    assert np.all(o["status"].values == STATUS_DONE)
    assert [str(s) for s in o["start"].values] == list(STARTS)
    # a strong force at weak coupling entrains oscillator 1 only, from every start; stationary rates balance
    assert [str(r) for r in ds["regime"].sel(F=30.0, Kbar=0.1).values] == ["1b"] * 4
    st = ds["stationary"].values == 1
    assert st.sum() >= 4 and np.all(ds["balance_max"].values[st] < 1e-6)
    # the sweep starts are the two branches of one history along F: down continues from the end of up
    up, down = ds.sel(start="up"), ds.sel(start="down")
    assert np.array_equal(down["t_start"].isel(F=-1).values, up["t_end"].isel(F=-1).values)


def test_a_written_point_reads_back_exactly(tmp_path):
    """The writer's concurrent writes of a point's arrays store what record_arrays gives, at that cell
    only (every other cell keeps what it held)."""
    import shutil

    from hmfreduced.studies.atlas import run_point
    from hmfreduced.studies.record import record_arrays
    from hmfreduced.studies.store import Writer as _Writer

    out = tmp_path / "a.zarr"
    atlas(base(), X, Y, out=out, starts=("rest",), options=OPTS, client="serial")
    fresh = tmp_path / "b.zarr"
    shutil.copytree(out, fresh)
    rec = run_point({"base": base().to_dict(), "values": {X[0]: float(X[1][0]), Y[0]: float(Y[1][0])},
                     "options": {k: v for k, v in OPTS.to_dict().items() if k not in ("initial", "progress", "checkpoint")},
                     "initial": "corotating"})
    w = _Writer(fresh)
    j, i = len(Y[1]) - 1, len(X[1]) - 1
    w.write(j, i, 0, rec)
    before, after = xr.open_zarr(out, chunks=None), xr.open_zarr(fresh, chunks=None)
    for k, v in record_arrays(rec, w.n_osc).items():
        got = np.asarray(after[k].values[j, i, 0])
        want = np.asarray(v, dtype=got.dtype) if got.dtype.kind != "O" else np.asarray(v, dtype=object)
        if got.dtype.kind == "f":
            assert got.tobytes() == want.tobytes(), k
        else:
            assert [str(a) for a in np.ravel(got)] == [str(a) for a in np.ravel(want)], k
        mask = np.ones(after[k].shape[:3], bool)
        mask[j, i, 0] = False
        a, b = np.asarray(after[k].values)[mask], np.asarray(before[k].values)[mask]
        same = a.tobytes() == b.tobytes() if a.dtype.kind == "f" else [str(x) for x in a.ravel()] == [str(x) for x in b.ravel()]
        assert same, k


def test_coexistence_and_necessary_condition_of_1a(serial):
    """At Kbar = 1 (k = 0.33 > <gamma>) and F = 30 the corotating start locks everything (1a); from rest the
    ensemble does not reach 1a: coexisting states. <gamma> < k is necessary for 1a in the full model (a locked Omega-set
    needs <gamma> = k <sin(theta_1 - theta_n)> <= k), so it must hold wherever 1a is found."""
    _, ds = serial
    cell = ds.sel(Kbar=1.0, F=30.0)
    regimes = [str(r) for r in cell["regime"].values]
    assert regimes[1] == "1a" and regimes[0] != "1a" and int(cell["coexist"]) == 1
    assert str(cell["regimes_reached"].values) == "/".join(regimes)
    row = next(r for r in boundary_table(ds) if r["regime"] == "1a" and r["condition"] == "<gamma>/k")
    assert row["recall"] == 1.0
    assert "*" in map_table(ds)


def test_distributed_equals_serial_bit_for_bit(serial, cluster, tmp_path):
    _, client = cluster
    ds = atlas(base(), X, Y, out=tmp_path / "d.zarr", starts=STARTS, options=OPTS, client=client)
    assert_bitwise_equal(ds, serial[1])


def test_resume_after_interruption_loses_nothing(serial, tmp_path):
    out = tmp_path / "r.zarr"
    starts = ("rest", "corotating")
    seen = []

    def stop_after_three(line):
        seen.append(line)
        if sum(s.startswith("stored") for s in seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atlas(base(), X, Y, out=out, starts=starts, options=OPTS, client="serial", on_event=stop_after_three)
    done = int((open_atlas(out)["status"].values == STATUS_DONE).sum())
    assert done >= 3
    lines = []
    ds = atlas(base(), X, Y, out=out, starts=starts, options=OPTS, client="serial", on_event=lines.append)
    assert lines[0].startswith(f"atlas Kbar x F x start: {8 - done} of 8 points")
    # the summaries over the starts (coexist, regimes_reached) differ: fewer starts here
    assert_bitwise_equal(ds.drop_attrs(), serial[1].sel(start=list(starts)).drop_attrs(),
                         skip={"coexist", "regimes_reached"})
    # a third invocation has nothing to do
    lines.clear()
    atlas(base(), X, Y, out=out, starts=starts, options=OPTS, client="serial", on_event=lines.append)
    assert lines == ["atlas Kbar x F x start: 0 of 8 points to run in 0 tasks"]


def _worker_settings():
    import dask
    from dask.utils import parse_timedelta
    return (dask.config.get("distributed.worker.profile.enabled"),
            parse_timedelta(dask.config.get("distributed.worker.memory.monitor-interval")))


def test_worker_killed_mid_task_loses_no_point(serial, cluster, tmp_path):
    """A worker process is killed (SIGKILL) while it runs a task; the scheduler reschedules the task on
    the other worker (the nanny restarts the killed one) and every point is stored as a serial run stores it."""
    import threading

    lc, client = cluster
    killed, done = {}, threading.Event()
    pids = client.run(os.getpid)

    def kill_a_busy_worker():
        while not done.is_set() and not killed:
            for addr, ws in list(lc.scheduler.workers.items()):
                if ws.processing and addr in pids:
                    killed["keys"] = [ts.key for ts in ws.processing]
                    os.kill(pids[addr], signal.SIGKILL)
                    return
            time.sleep(0.02)

    starts = ("rest", "up", "down")
    t = threading.Thread(target=kill_a_busy_worker, daemon=True)
    t.start()
    try:
        ds = atlas(base(), X, Y, out=tmp_path / "k.zarr", starts=starts, options=OPTS, client=client)
    finally:
        done.set()
        t.join()
    assert killed and killed["keys"], "no worker was busy while the atlas ran"
    assert np.all(ds["status"].values == STATUS_DONE)
    # the worker the nanny started again has the cluster's settings (no profiler, 1 s monitors)
    client.wait_for_workers(2, timeout=60)
    settings = client.run(_worker_settings)
    assert len(settings) == 2 and set(settings) != set(pids)
    assert all(v == (False, 1.0) for v in settings.values()), settings
    assert_bitwise_equal(ds.drop_attrs(), serial[1].sel(start=list(starts)).drop_attrs(),
                         skip={"coexist", "regimes_reached"})


def test_tasks_are_cancelled_when_the_store_cannot_be_made(cluster, tmp_path, monkeypatch):
    """The tasks go to the cluster before the store is created (the workers start at once); if the
    store then cannot be made, none of them is left running or queued on the user's cluster."""
    import hmfreduced.studies.atlas as atlas_mod

    lc, client = cluster

    def no_space(*args, **kwargs):
        deadline = time.monotonic() + 30
        while not any(ws.processing for ws in lc.scheduler.workers.values()) and time.monotonic() < deadline:
            time.sleep(0.01)                      # the workers have started on the submitted tasks
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atlas_mod.store, "create", no_space)
    # the traceback is kept, as an interactive session keeps it (sys.last_traceback): it holds the
    # atlas's frame, so dropping the futures by garbage collection would not release the tasks
    with pytest.raises(OSError, match="No space") as excinfo:
        atlas(base(), X, Y, out=tmp_path / "c.zarr", starts=("rest", "up", "down"), options=OPTS, client=client)
    deadline = time.monotonic() + 10
    while any(k.startswith("atlas-") for k in lc.scheduler.tasks) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not [k for k in lc.scheduler.tasks if k.startswith("atlas-")], "tasks left on the cluster"
    assert excinfo.tb is not None
    assert not (tmp_path / "c.zarr").exists()


def test_failed_points_are_stored_with_reason_and_retried(tmp_path):
    out = tmp_path / "f.zarr"
    tight = OPTS.replace(max_steps=5)
    ds = atlas(base(), X, Y, out=out, starts=("rest",), options=tight, client="serial")
    assert set(np.asarray(ds["regime"].values).ravel()) == {"failed"}
    assert all("SolverError" in str(r) and "max_steps" in str(r) for r in np.asarray(ds["reason"].values).ravel())
    lines = []
    atlas(base(), X, Y, out=out, starts=("rest",), options=tight, client="serial", on_event=lines.append)
    assert lines[0].startswith("atlas Kbar x F x start: 4 of 4 points")


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "hmfreduced", "atlas", *args], capture_output=True, text=True,
                          timeout=120)


SMALL = ["--N", "4", "--Kbar", "0.1", "--F", "1", "--method", "cvode", "--transient", "50", "--window",
         str(4 * 12 * TWO_PI), "--n-sub", "4"]


@pytest.mark.parametrize("args, match", [
    (["--x", "G=1:2:2", "--y", "Kbar=1:2:2"], "unknown axis"),
    (["--x", "F=1:2:2", "--y", "F=1:2:2"], "same axis twice"),
    (["--x", "F=2:1:2", "--y", "Kbar=1:2:2"], "empty range"),
    (["--x", "F=0:1:2:log", "--y", "Kbar=1:2:2"], "positive bounds"),
    (["--x", "F=1:2:0", "--y", "Kbar=1:2:2"], "n >= 1"),
    (["--x", "F=1:2:2", "--y", "Kbar=1:2:2", "--starts", "rest,sideways"], "starts"),
    (["--x", "F=1:2:2", "--y", "Kbar=1:2:2", "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the dask scheduler"),
])
def test_cli_bad_input(tmp_path, capsys, args, match):
    assert main(["atlas", *SMALL, *args, "--out", str(tmp_path / "a.zarr")]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1, err
    assert not (tmp_path / "a.zarr").exists()


def test_cli_refuses_an_existing_store_of_other_arguments(serial, tmp_path, capsys):
    out, _ = serial
    assert main(["atlas", *SMALL, "--x", "F=0.4:30:3", "--y", "Kbar=0.1:1:2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "exists and holds another atlas" in err and err.count("\n") == 1
    (tmp_path / "plain").mkdir()
    assert main(["atlas", *SMALL, "--x", "F=0.4:30:2", "--y", "Kbar=0.1:1:2", "--out", str(tmp_path / "plain")]) == 2
    assert "exists" in capsys.readouterr().err


def test_cli_on_a_given_scheduler(serial, cluster, tmp_path):
    lc, _ = cluster
    out = tmp_path / "s.zarr"
    r = run_cli("--N", "4", "--Kbar", "0.1", "--F", "1", "--seed", "1", "--gamma1", "0.22", "--method", "cvode",
                "--transient", "50", "--window", str(4 * 12 * TWO_PI), "--n-sub", "4", "--x", "F=0.4:30:2",
                "--y", "Kbar=0.1:1:2", "--out", str(out), "--scheduler", lc.scheduler_address)
    assert r.returncode == 0, r.stderr
    assert "counts:" in r.stdout and "| regime | condition |" in r.stdout
    ds = xr.open_zarr(out).load()
    ref = serial[1].sel(start=["rest", "corotating", "up", "down"])
    assert_bitwise_equal(ds.drop_attrs(), ref.drop_attrs())


def test_a_second_writer_of_one_store_is_refused(tmp_path, capsys):
    """Two atlas runs on one --out would duplicate work and lose updates: the second is refused (exit 2)
    while the first holds the store's lock; once it is released the same command runs."""
    import fcntl

    out = tmp_path / "a.zarr"
    lock = open(out.with_name(out.name + ".lock"), "a")
    fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)       # what a running atlas holds
    try:
        assert main(["atlas", *SMALL, "--x", "F=0.4:30:2", "--y", "Kbar=0.1:1:1", "--starts", "rest",
                     "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "another process is writing" in err and err.count("\n") == 1, err
        assert not out.exists()
    finally:
        fcntl.flock(lock, fcntl.LOCK_UN)
        lock.close()


def _cmdline(process) -> str:
    """A child's command line, '' for one that ended (or became a zombie) while the tree was read."""
    import psutil

    try:
        return " ".join(process.cmdline())
    except (psutil.NoSuchProcess, psutil.AccessDenied):    # ZombieProcess is a NoSuchProcess
        return ""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process tree")
def test_ctrl_c_on_the_command_stops_promptly_and_resumes(tmp_path):
    """SIGINT to `hmfreduced atlas` on its own LocalCluster while points are in flight: exit 130 with
    one line, soon (the nannies stop their busy workers at once instead of waiting 4 s for them), no
    worker process left; the same command then completes the atlas, nothing stored lost."""
    import psutil

    out = tmp_path / "i.zarr"
    args = ["--N", "4", "--Kbar", "0.1", "--F", "1", "--method", "cvode", "--transient", "50", "--window", "3000",
            "--x", "F=0.4:30:4:log", "--y", "Kbar=0.1:1:2:log", "--starts", "up,down", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "hmfreduced", "atlas", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    workers = []

    def started():                                       # the store is made once the tasks are submitted
        workers[:] = [c for c in psutil.Process(proc.pid).children(recursive=True)
                      if "multiprocessing" in _cmdline(c)]
        return len(workers) >= 2 and out.exists()

    # settle: the workers are inside their sweeps (several s each)
    _, err, elapsed = interrupt_when_ready(proc, started, "the atlas's start", settle=1.0)
    assert proc.returncode == 130, err
    assert [ln for ln in err.splitlines() if "Warning" not in ln and "simulate(" not in ln] == \
        ["hmfreduced atlas: interrupted"]
    assert elapsed < 3.0, f"took {elapsed:.1f} s to stop (dask's default close waits 4 s for busy workers)"
    assert psutil.wait_procs(workers, timeout=5)[1] == [], "worker processes left running"
    st = open_atlas(out)["status"].values
    done_before = int((st == STATUS_DONE).sum())
    assert done_before < st.size
    res = run_cli(*args, "--progress")
    assert res.returncode == 0, res.stderr
    assert f"{st.size - done_before} of {st.size} points to run" in res.stdout + res.stderr
    assert np.all(open_atlas(out)["status"].values == STATUS_DONE)
