"""The atlas's task engine: dask.distributed (a LocalCluster of the command's own, a user's scheduler or client), or
this process (the reference of the distributed runs).

Tasks are pure functions of plain arguments, all submitted as ``client.submit(f, spec, key=..., retries=1)`` at once
(so that the workers compute while the client still prepares the store) and gathered with
``distributed.as_completed``. A worker that dies mid-task has its task rescheduled by the scheduler (or retried); a
task that still fails comes back as an error, stored as failed with its reason. A task's warnings travel with its
result (:func:`run_task`) and are warned once each by the client (:func:`relay`), not printed by the workers.
"""

from __future__ import annotations

import logging
import os
import warnings

__all__ = ["Serial", "Distributed", "ClusterError", "run_task", "relay", "connect", "close", "local_cluster",
           "LOCAL_CLUSTER_CONFIG", "SCHEDULER_TIMEOUT", "MAX_RESUBMITS"]

#: seconds to wait for a scheduler given by address before calling it unreachable
SCHEDULER_TIMEOUT = 5.0
#: times a task whose result was lost with its worker is submitted again (each loss needs another worker death
#: between the task's end and the gathering of its result: three in a row mean the cluster is failing)
MAX_RESUBMITS = 3


class ClusterError(RuntimeError):
    """The cluster went away mid-atlas (the scheduler died or the connection to it was lost): the tasks not done
    are left "not run" in the store, and a rerun of the same atlas resumes them (the command's exit status 3)."""


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def connect(client, scheduler, workers):
    """(client, owned objects to close) for an existing client, a scheduler address or a new LocalCluster.

    Parameters
    ----------
    client : distributed.Client or None
        A client of the caller's (used as is, never closed here).
    scheduler : str or None
        Address of a running scheduler (ValueError, one line, when it cannot be reached within
        :data:`SCHEDULER_TIMEOUT`).
    workers : int or None
        Worker processes of a new LocalCluster (default: one per core).

    Returns
    -------
    (distributed.Client, list)
        The client, and the objects this call made (to hand to :func:`close`).
    """
    if client is not None:
        return client, []
    from distributed import Client

    if scheduler is not None:
        try:
            c = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except Exception as exc:  # OSError/TimeoutError when unreachable, ValueError/TypeError on a bad address
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"cannot reach the dask scheduler at {scheduler!r} within {SCHEDULER_TIMEOUT:g} s "
                             f"({msg})") from None
        return c, [c]
    n = _cores() if not workers else int(workers)
    if n < 1:
        raise ValueError(f"workers must be >= 1, got {n}")
    # Its processes log only CRITICAL: they share the command's stderr, where an interrupted or lost scheduler made a
    # worker log a failed heartbeat after the command's one line (seen under load); what fails in a task reaches
    # the caller through its future (a failed point, ClusterError), in the command's terms.
    cluster = local_cluster(n, silence_logs=logging.CRITICAL)
    c = Client(cluster)
    return c, [c, cluster]


# The settings of the LocalCluster the atlas starts itself: its tasks are seconds of compiled code, so
# the monitors that dask runs between them at 10-100 ms intervals (the workers' statistical profiler,
# the event-loop tick, the nannies' memory monitor, the system monitor) only take CPU from them: an idle
# cluster of 2 workers used 13 % of a core with dask's defaults, 2 % with these (bench/README.md).
# The memory limit is still enforced, checked every second instead of every 0.1 s.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


def close(objs, hurry: bool) -> None:
    """Close the client and the cluster the atlas started.

    Parameters
    ----------
    objs : list
        From :func:`connect`.
    hurry : bool
        An interruption or an error: the nannies stop their workers at once (0.5 s for a worker to stop, then
        killed) instead of waiting 4 s for the tasks in flight, whose results would be dropped anyway.

    Returns
    -------
    None
    """
    from distributed import SpecCluster

    for o in objs:
        if hurry and isinstance(o, SpecCluster):       # the LocalCluster (never a user's cluster: not in objs)
            try:
                o.sync(_stop_nannies, list(o.workers.values()))
            except Exception:   # noqa: BLE001 -- the ordinary close below still runs
                pass
        o.close()


async def _stop_nannies(nannies):
    import asyncio
    await asyncio.gather(*(n.close(timeout=0.5, reason="atlas-stopped") for n in nannies), return_exceptions=True)


def local_cluster(n_workers: int, silence_logs=logging.ERROR):
    """The ``distributed.LocalCluster`` the atlas starts when it is given no client or scheduler.

    Parameters
    ----------
    n_workers : int
        Single-threaded worker processes, on 127.0.0.1 (:data:`LOCAL_CLUSTER_CONFIG`).
    silence_logs : int
        Logging level of the cluster's processes.

    Returns
    -------
    distributed.LocalCluster
    """
    import dask
    from distributed import LocalCluster

    # set while the scheduler and the nannies start (they read it then), and given to the nannies for
    # every worker process they start: a nanny otherwise restarts a killed worker with the settings of
    # the moment (its copy of dask's configuration shares the nested dictionaries that the context restores)
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                            dashboard_address="127.0.0.1:0", silence_logs=silence_logs,
                            config=dict(LOCAL_CLUSTER_CONFIG))


# warnings of a task that are about the code, not the run: dropped as the command line drops them
_CODE_WARNINGS = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


def run_task(fn, spec):
    """Run ``fn(spec)`` with its warnings caught, on a worker or here: (result, distinct one-line messages).

    A worker process prints a warning with its source line on its own stderr (the command's, for a LocalCluster):
    the messages travel with the result instead, and the client warns once per distinct message (:func:`relay`).

    Parameters
    ----------
    fn : callable
        The task (:func:`hmfreduced.studies.atlas.run_point` or ``run_sweep_line``).
    spec : dict
        Its plain-data argument.

    Returns
    -------
    (object, list of str)
        The task's result and its warnings' messages, each on one line, in order of first appearance.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = fn(spec)
    msgs = [" ".join(str(w.message).split()) for w in caught if not issubclass(w.category, _CODE_WARNINGS)]
    return result, list(dict.fromkeys(msgs))


def relay(messages, label: str, seen: set) -> None:
    """Warn here (one RuntimeWarning per message not in ``seen``) what a task warned, naming the first task.

    Parameters
    ----------
    messages : list of str
        From :func:`run_task`.
    label : str
        The task's label (its grid point or sweep).
    seen : set
        The messages already relayed by this atlas (updated).

    Returns
    -------
    None
    """
    for m in messages:
        if m not in seen:
            seen.add(m)
            warnings.warn(f"{m} (first at {label}; every point that warns the same is not repeated)", RuntimeWarning,
                          stacklevel=2)


class Serial:
    """Runs the tasks in this process, in submission order (the reference of the distributed runs)."""

    def submit(self, jobs):
        """Keep ``jobs`` (dicts with 'fn', 'spec', 'label') to run in order; returns self.

        Parameters
        ----------
        jobs : iterable of dict
            The jobs, each with 'fn' (the task), 'spec' (its argument) and 'label' (where its warnings are reported).

        Returns
        -------
        Serial
            This runner.
        """
        self.jobs, self.seen = list(jobs), set()
        return self

    def run(self):
        """Yield (job, result, None) or (job, None, error message) per job, in order."""
        for job in self.jobs:
            try:
                result, msgs = run_task(job["fn"], job["spec"])
            except Exception as exc:  # recorded as failed, exactly as a task error on a cluster
                yield job, None, f"{type(exc).__name__}: {exc}"
                continue
            relay(msgs, job["label"], self.seen)
            yield job, result, None

    def cancel(self):
        """Drop the jobs not yet run."""
        self.jobs = []


class Distributed:
    """The tasks on a dask.distributed cluster: submitted at once (``submit``, so that they run while the
    client still prepares the store), gathered as they complete (``run``); ``cancel`` drops what is left
    (the atlas calls it on every exit)."""

    def __init__(self, client):
        self.client, self.futs, self.lost, self.seen = client, {}, 0, set()

    def submit(self, jobs):
        """Submit every job (dicts with 'fn', 'spec', 'key', 'label', 'priority') at once; returns self.

        Parameters
        ----------
        jobs : iterable of dict
            The jobs, each with 'fn' (the task), 'spec' (its argument), 'key' (the task's key on the cluster), 'label'
            (where its warnings are reported) and optionally 'priority' (default 0).

        Returns
        -------
        Distributed
            This runner.
        """
        for job in jobs:
            self.futs[self._submit(job, job["key"])] = job
        return self

    def _submit(self, job, key):
        return self.client.submit(run_task, job["fn"], job["spec"], key=key, retries=1, pure=False,
                                  priority=job.get("priority", 0))

    def run(self):
        """Yield (job, result, None) or (job, None, error message) as the tasks complete.

        A task whose result was lost while the scheduler is up (its worker died after computing it, before the
        result was gathered: seen in the soak test, 14 of 200 tasks) is submitted again, up to
        :data:`MAX_RESUBMITS` times; a task still lost, or any task once the scheduler is gone, is yielded as
        (job, None, None), left not run, and :class:`ClusterError` is raised after the last.
        """
        from distributed import as_completed

        pending = as_completed(list(self.futs))
        for fut in pending:
            job = self.futs.pop(fut)
            if fut.status == "finished":
                try:
                    result, msgs = fut.result()
                except Exception:   # noqa: BLE001 -- the result was lost between completion and gathering
                    pass
                else:
                    relay(msgs, job["label"], self.seen)
                    yield job, result, None
                    continue
            elif fut.status == "error":
                exc = fut.exception()
                yield job, None, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                continue
            n = job.get("resubmits", 0)
            if self.client.status == "running" and n < MAX_RESUBMITS:
                job["resubmits"] = n + 1
                again = self._submit(job, f"{job['key']}-again-{n + 1}")
                self.futs[again] = job
                pending.add(again)
                continue
            self.lost += 1     # the scheduler went away: left not run, for the next invocation
            yield job, None, None
        if self.lost:
            raise ClusterError(f"lost the dask scheduler {self._address()}: {self.lost} tasks not run; every point "
                               f"stored so far is kept: rerun the same command (with a running scheduler) to resume")

    def _address(self) -> str:
        try:
            return f"at {self.client.scheduler.address}"
        except Exception:   # noqa: BLE001 -- only the message's detail
            return "of the atlas"

    def cancel(self):
        """Cancel the tasks not gathered yet."""
        for fut in self.futs:
            fut.cancel()
        self.futs = {}


