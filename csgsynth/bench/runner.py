"""Fan benchmark tasks out to isolated processes, locally or on a Dask cluster.

Every task runs in its own child interpreter (:func:`run_isolated`) with a time and a
memory limit; its record is appended to a :class:`ResultStore` the moment it finishes,
so an interrupted run loses only the tasks in flight and a rerun skips finished keys.
A task whose child crashes is retried once; a Dask worker that dies is retried once by
the scheduler (``allowed-failures = 1``) and then recorded as failed, never lost.

On Dask, a task may fan its own work out to the same cluster: one with a
``scheduler_arg`` receives the scheduler's address (the InverseCSG models then send
a large model's parts there, :mod:`csgsynth.synth.divide`); :func:`execute` and
:func:`run_tasks` explain how that avoids a deadlock.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field

from .isolate import Outcome, run_isolated
from .store import ResultStore


@dataclass(frozen=True)
class Task:
    """One unit of work: ``key`` names its record, ``task`` is ``"module:function"``.

    ``scheduler_arg``: the keyword under which the task receives the Dask scheduler's
    address when it runs on a Dask worker (so it can submit work of its own to the same
    cluster); None: it takes none.
    """

    key: str
    task: str
    kwargs: dict = field(default_factory=dict)
    scheduler_arg: str | None = None


@dataclass
class RunSummary:
    done: int = 0
    failed: int = 0
    skipped: int = 0
    seconds: float = 0.0
    keys_failed: list[str] = field(default_factory=list)


def execute(task: Task, time_limit: float | None, memory_limit_mb: float | None, retries: int = 1) -> dict:
    """Run one task isolated, retrying a crash ``retries`` times; return its record.

    On a Dask worker, the task receives the scheduler's address (as the worker itself
    reaches it) under ``task.scheduler_arg``, and its thread first leaves the worker's
    thread pool (``distributed.secede``). The thread only waits for the child process,
    and the child may submit parts to this same cluster and wait for them: were the
    thread kept, every worker thread could be held by a model waiting for parts that no
    thread is free to run, a deadlock (until the time limits kill the children).
    Seceding gives the worker a fresh thread for the part tasks; :func:`run_tasks`
    keeps no more tasks in flight than the cluster has threads, so the freed threads
    go to parts, not to further models. The task does not ``rejoin`` the pool: after the
    wait it only builds its record, and rejoining would block that until a busy thread
    finished.
    """
    kwargs = task.kwargs
    worker = _dask_worker()
    if worker is not None:
        from distributed import secede

        if task.scheduler_arg:
            kwargs = {**kwargs, task.scheduler_arg: worker.scheduler.address}
        secede()
    attempts = 0
    while True:
        attempts += 1
        outcome: Outcome = run_isolated(task.task, kwargs, time_limit=time_limit, memory_limit_mb=memory_limit_mb)
        if outcome.status != "crashed" or attempts > retries:
            break
    record = {"model": task.key, "status": outcome.status, "attempts": attempts,
              "seconds": round(outcome.seconds, 3), "peak_rss_mb": outcome.peak_rss_mb}
    if outcome.error:
        record["error"] = outcome.error.strip().splitlines()[0][:500]
    if outcome.value:
        record.update({k: v for k, v in outcome.value.items() if k not in ("model", "status")})
    return record


def _dask_worker():
    """The Dask worker running this thread's task, or None (not on Dask)."""
    try:
        from distributed import get_worker
    except ImportError:
        return None
    try:
        return get_worker()
    except ValueError:
        return None


class _Progress:
    """A rich progress bar on a terminal's stderr; silent otherwise."""

    def __init__(self, total: int, enabled: bool | None = None):
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.failed = 0
        self._bar = None
        if self.enabled and total:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
            from rich.console import Console

            self._bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("failed {task.fields[failed]}"), TimeRemainingColumn(),
                                 console=Console(stderr=True))
            self._bar.start()
            self._task = self._bar.add_task("models", total=total, failed=0)

    def advance(self, ok: bool):
        self.failed += not ok
        if self._bar is not None:
            self._bar.update(self._task, advance=1, failed=self.failed)

    def close(self):
        if self._bar is not None:
            self._bar.stop()


@contextmanager
def _dask_client(jobs: int, scheduler: str | None):
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          "distributed.worker.daemon": False,
                          "distributed.logging.distributed": "error"}):
        if scheduler:
            with Client(scheduler, timeout="30s") as client:
                yield client
        else:
            with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=":0", memory_limit=0, silence_logs=40) as cluster, \
                    Client(cluster) as client:
                yield client


def run_tasks(tasks: list[Task], store: ResultStore, *, jobs: int = 1, scheduler: str | None = None,
              time_limit: float | None = None, memory_limit_mb: float | None = None,
              progress: bool | None = None, rerun_failed: bool = False) -> RunSummary:
    """Run the tasks not yet finished in ``store``; append each record as it completes.

    On Dask, no more tasks are submitted at a time than the cluster has threads (counted
    anew whenever one finishes): each task secedes from its worker's thread pool while
    it waits for its child (:func:`execute`), so without this bound the scheduler would
    start every task at once; with it, the threads the tasks free run the parts they
    submit themselves.

    Parameters
    ----------
    jobs : int
        Parallel workers; 1 without ``scheduler`` runs in this process, one isolated
        child at a time; otherwise a Dask ``LocalCluster`` with ``jobs`` workers.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``).
    rerun_failed : bool
        Also rerun keys whose last record is not ``ok``.
    """
    start = time.perf_counter()
    finished = store.finished() if rerun_failed else set(store.records())
    todo = [t for t in tasks if t.key not in finished]
    summary = RunSummary(skipped=len(tasks) - len(todo))
    bar = _Progress(len(todo), progress)

    def record(rec: dict):
        store.append(rec)
        ok = rec.get("status") == "ok"
        summary.done += ok
        summary.failed += not ok
        if not ok:
            summary.keys_failed.append(rec["model"])
        bar.advance(ok)

    try:
        if jobs <= 1 and not scheduler:
            for task in todo:
                record(execute(task, time_limit, memory_limit_mb))
        elif todo:
            from distributed import as_completed

            with _dask_client(jobs, scheduler) as client:
                queue = list(todo)
                futures: dict = {}

                def launch() -> list:
                    threads = max(1, sum(client.nthreads().values()))
                    launched = []
                    while queue and len(futures) < threads:
                        t = queue.pop(0)
                        future = client.submit(execute, t, time_limit, memory_limit_mb, key=f"task-{t.key}",
                                               pure=False, retries=0)
                        futures[future] = t
                        launched.append(future)
                    return launched

                finished = as_completed(launch())
                for future in finished:
                    task = futures.pop(future)
                    try:
                        record(future.result())
                    except Exception as exc:  # KilledWorker after the retry, or a lost worker
                        record({"model": task.key, "status": "crashed", "error": f"{type(exc).__name__}: {exc}"[:500]})
                    for new in launch():
                        finished.add(new)
    finally:
        bar.close()
    summary.seconds = time.perf_counter() - start
    return summary


__all__ = ["Task", "RunSummary", "run_tasks", "execute", "asdict"]
