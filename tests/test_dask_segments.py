"""Parts of a large model on a Dask cluster: the same tree as in one process, the parts
really run on the workers, a part task that raises falls back without losing the model,
and benchmark tasks that submit work to their own cluster do not deadlock it."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from csgsynth.bench.runner import Task, run_tasks  # noqa: E402
from csgsynth.bench.store import ResultStore  # noqa: E402
from csgsynth.csg.evaluate import inside, node_count  # noqa: E402
from csgsynth.csg.solids import Ball, Box, CappedCone  # noqa: E402
from csgsynth.csg.tree import Leaf, Union  # noqa: E402
from csgsynth.geometry.segment import segment_positive_cits  # noqa: E402
from csgsynth.synth import backend as backends  # noqa: E402
from csgsynth.synth.divide import segment_groups  # noqa: E402
from csgsynth.synth.run import DASK_MIN_SEGMENTS, synthesize  # noqa: E402
from csgsynth.synth.testing import problem_from_tree  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as local, distributed.Client(local) as client:
        yield local.scheduler_address, client


def _four_objects_problem(objects: int = 4):
    """Blocks with a hole and balls with a slot in a row: 65 positive CITs in 15 HAC
    segments for four objects, so the first part (all positives, above ``max_part``)
    is split and its halves are attempted apart."""
    def block(x):
        return Leaf(Box.from_bounds((x - 1, -1, -0.5), (x + 1, 1, 0.5))) - Leaf(CappedCone((x, 0, -1), (x, 0, 1), 2, 0.4, 0.4))

    def ball(x):
        return Leaf(Ball((x, 0, 0), 0.9)) - Leaf(Box.from_bounds((x - 0.4, -0.2, -2), (x + 0.4, 0.2, 2)))

    tree = Union(*((block if k % 2 == 0 else ball)(3.0 * k) for k in range(objects)))
    problem = problem_from_tree(tree, n=10000 * objects, seed=4)
    return dataclasses.replace(problem, segments=segment_positive_cits(problem, max_size=6))


def test_parts_on_the_cluster_give_the_same_tree_as_one_process(cluster):
    address, client = cluster
    problem = _four_objects_problem()
    assert len(segment_groups(problem)) >= DASK_MIN_SEGMENTS  # large enough for the default rule
    here = synthesize(problem, jobs=1, minimizer=None)
    there = synthesize(problem, scheduler=address, minimizer=None)
    assert there.info["options"]["scheduler"] == address
    assert node_count(there.tree) == node_count(here.tree)
    assert np.array_equal(inside(there.tree, problem.points), inside(here.tree, problem.points))
    assert np.array_equal(inside(there.tree, problem.points), problem.labels)
    assert [(r.path, r.status, r.leaves, r.used) for r in there.segments] == \
        [(r.path, r.status, r.leaves, r.used) for r in here.segments]
    workers = set(client.scheduler_info(n_workers=-1)["workers"])
    assert len(there.segments) >= 3  # the split root and its halves: several part tasks
    assert all(r.worker in workers for r in there.segments)
    assert all(r.worker == "" for r in here.segments)
    assert there.metrics["cluster_parts"] == len(there.segments)


def test_a_small_problem_keeps_its_parts_here(cluster):
    address, _ = cluster
    problem = _four_objects_problem(objects=1)
    assert len(segment_groups(problem)) < DASK_MIN_SEGMENTS
    result = synthesize(problem, scheduler=address, minimizer=None)
    assert result.info["options"]["scheduler"] is None
    assert result.metrics["cluster_parts"] == 0 and result.metrics["valid"]


class _Raising:
    """A session that raises (a part task that fails on its worker)."""

    def add_sample(self, *args):
        raise RuntimeError("injected part failure")

    def solve(self, time_limit):  # pragma: no cover
        return None

    def program(self):  # pragma: no cover
        return ()

    def close(self):
        pass


def _raising_backend():
    return backends.Backend("raising", "test: every session raises", lambda template, seed: _Raising())


def _install_raising_backend():
    backends.BACKENDS["raising"] = _raising_backend()


def test_a_part_task_that_raises_falls_back_and_the_model_stays_valid(cluster, monkeypatch):
    address, client = cluster
    client.run(_install_raising_backend)  # on the workers, where the parts run
    monkeypatch.setitem(backends.BACKENDS, "raising", _raising_backend())  # here, where synthesize looks it up
    problem = _four_objects_problem()
    result = synthesize(problem, backend="raising", scheduler=address, minimizer=None)
    assert np.array_equal(inside(result.tree, problem.points), problem.labels) and result.metrics["valid"]
    failed = [r for r in result.segments if r.status == "fallback" and "injected part failure" in r.reason]
    assert failed and all("worker failed: RuntimeError" in r.reason and r.worker == "" for r in failed)
    # Every part is accounted for: the split root (run on a worker) and its two failed halves.
    assert [r.path for r in result.segments] == ["0", "0.0", "0.1"]
    assert result.segments[0].status == "split" and result.segments[0].worker


def nested_task(scheduler: str | None = None, seconds: float = 0.0) -> dict:
    """A benchmark-style task (run in the runner's child process): it submits a task of
    its own to the cluster it runs on and waits for it, as a large model's parts do."""
    from distributed import Client

    start = time.time()
    with Client(scheduler, timeout="30s") as client:
        value = client.submit(sum, [1, 2], pure=False).result(timeout=30)
    time.sleep(seconds)
    return {"value": value, "start": start, "end": time.time()}


def test_tasks_that_submit_to_their_own_cluster_neither_deadlock_nor_oversubscribe(tmp_path, monkeypatch):
    """Three tasks on two one-thread workers, each waiting for a sub-task on the same
    cluster: without seceding, both threads would hold tasks waiting for sub-tasks no
    thread could run; and no more than two tasks run at once."""
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).resolve().parent))  # the children import this module
    store = ResultStore(tmp_path / "r.jsonl")
    # Each task lasts long enough (1.5 s after its sub-task) that three would overlap unbounded.
    tasks = [Task(f"n{i}", f"{__name__}:nested_task", {"seconds": 1.5}, scheduler_arg="scheduler") for i in range(3)]
    summary = run_tasks(tasks, store, jobs=2, time_limit=60, progress=False)
    records = store.records()
    assert summary.done == 3 and summary.failed == 0, records
    assert all(records[f"n{i}"]["value"] == 3 for i in range(3))
    spans = [(records[f"n{i}"]["start"], records[f"n{i}"]["end"]) for i in range(3)]
    most = max(sum(s <= t < e for s, e in spans) for t, _ in spans)
    assert most <= 2
