"""The benchmark runner: crash-safe results, resume after kill -9, isolation, Dask."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from csgsynth.bench.runner import Task, run_tasks
from csgsynth.bench.store import ResultStore, encode_record

DEMO = "csgsynth.bench.demo_tasks"


def test_store_skips_torn_and_corrupt_lines_and_keeps_appending(tmp_path):
    path = tmp_path / "r.jsonl"
    store = ResultStore(path)
    store.append({"model": "a", "status": "ok", "nodes": 3})
    with open(path, "a") as handle:
        handle.write(encode_record({"model": "b", "status": "ok"})[:-20])  # torn by a kill
    store.append({"model": "c", "status": "ok"})
    tampered = encode_record({"model": "d", "status": "ok"}).replace('"ok"', '"OK"', 1)
    with open(path, "a") as handle:
        handle.write(tampered)
    with pytest.warns(UserWarning, match="2 torn or corrupt"):
        records = store.records()
    assert sorted(records) == ["a", "c"]
    store.append({"model": "a", "status": "ok", "nodes": 2})
    with pytest.warns(UserWarning):
        assert store.records()["a"]["nodes"] == 2


def test_isolation_reports_failures_without_taking_the_run_down(tmp_path):
    store = ResultStore(tmp_path / "r.jsonl")
    tasks = [
        Task("ok", f"{DEMO}:sleep_task", {"seconds": 0.0, "value": 7}),
        Task("raises", f"{DEMO}:failing_task"),
        Task("crash", f"{DEMO}:crashing_task"),
        Task("slow", f"{DEMO}:sleep_task", {"seconds": 60}),
        Task("hog", f"{DEMO}:memory_task", {"megabytes": 3000}),
    ]
    summary = run_tasks(tasks, store, jobs=1, time_limit=5, memory_limit_mb=1500, progress=False)
    records = store.records()
    assert (summary.done, summary.failed) == (1, 4)
    assert records["ok"]["status"] == "ok" and records["ok"]["value"] == 7
    assert records["raises"]["status"] == "error" and "always fails" in records["raises"]["error"]
    assert records["crash"]["status"] == "crashed" and records["crash"]["attempts"] == 2  # retried once
    assert records["slow"]["status"] == "timeout"
    assert records["hog"]["status"] == "memory"


DRIVER = textwrap.dedent("""
    import sys
    from csgsynth.bench.runner import Task, run_tasks
    from csgsynth.bench.store import ResultStore
    if __name__ == "__main__":
        tasks = [Task(f"m{i}", "csgsynth.bench.demo_tasks:sleep_task", {"seconds": 0.6, "value": i}) for i in range(6)]
        run_tasks(tasks, ResultStore(sys.argv[1]), jobs=1, progress=False)
""")


def test_kill_minus_nine_loses_only_in_flight_tasks_and_resume_skips_finished(tmp_path):
    path = tmp_path / "r.jsonl"
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    proc = subprocess.Popen([sys.executable, str(driver), str(path)], start_new_session=True)
    store = ResultStore(path)
    deadline = time.time() + 60
    while time.time() < deadline and len(store.records()) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    survived = store.records()
    assert 2 <= len(survived) < 6
    assert all(r["status"] == "ok" for r in survived.values())
    tasks = [Task(f"m{i}", f"{DEMO}:sleep_task", {"seconds": 0.0, "value": i}) for i in range(6)]
    summary = run_tasks(tasks, store, jobs=1, progress=False)
    assert summary.skipped == len(survived)
    assert summary.done == 6 - len(survived)
    final = store.records()
    assert sorted(final) == [f"m{i}" for i in range(6)]
    assert all(final[f"m{i}"]["value"] == i for i in range(6))


def test_local_dask_cluster_with_two_workers(tmp_path):
    pytest.importorskip("distributed")
    store = ResultStore(tmp_path / "r.jsonl")
    tasks = [Task(f"m{i}", f"{DEMO}:sleep_task", {"seconds": 0.5, "value": i}) for i in range(3)]
    tasks.append(Task("crash", f"{DEMO}:crashing_task"))
    summary = run_tasks(tasks, store, jobs=2, progress=False)
    records = store.records()
    assert summary.done == 3 and summary.failed == 1
    assert {records[f"m{i}"]["value"] for i in range(3)} == {0, 1, 2}
    assert records["crash"]["status"] == "crashed"


def test_local_cluster_runs_three_real_models_like_a_single_process(tmp_path):
    """Three small benchmark models on a 2-worker LocalCluster: every record ok and
    valid, and each written tree byte-identical to a one-process run's."""
    pytest.importorskip("distributed")
    from pathlib import Path

    from csgsynth.bench.inversecsg import benchmark_tasks
    from csgsynth.csg.evaluate import node_count
    from csgsynth.csg.treeio import read_tree

    data = Path(__file__).resolve().parents[1].parent / "shared/benchmarks/inversecsg"
    models = ["011", "161", "067"]
    if not all((data / m / "csg_high_res.off").exists() for m in models):
        pytest.skip("the InverseCSG benchmark is not under ../shared")
    runs = {}
    for jobs, chosen in ((2, models), (1, models[:2])):
        out = tmp_path / f"jobs{jobs}"
        store = ResultStore(out / "r.jsonl")
        tasks = benchmark_tasks(data, chosen, seed=0, timeout=60.0, volume_samples=20_000,
                                trees_dir=str(out / "trees"))
        summary = run_tasks(tasks, store, jobs=jobs, progress=False)
        assert summary.done == len(chosen) and summary.failed == 0
        runs[jobs] = (out, store.records())
    out2, records = runs[2]
    for m in models:
        assert records[m]["status"] == "ok" and records[m]["valid"], records[m]
        assert records[m]["merge_stopped"] in ("", "tries", "deadline") and records[m]["merge_tried"] >= 0
        assert node_count(read_tree(out2 / "trees" / f"{m}.json")) == records[m]["nodes"]
    out1, _ = runs[1]
    for m in models[:2]:
        assert (out1 / "trees" / f"{m}.json").read_bytes() == (out2 / "trees" / f"{m}.json").read_bytes()


def test_inversecsg_tree_errors_reads_the_program_as_drawn_and_with_fine_round_primitives(tmp_path):
    """A $fn = 12 cylinder against a finely meshed cylinder: the 12-gon prism misses
    1 - 3/pi of the volume (4.5%); meshed with 64 fragments it is within 0.2%."""
    import math

    from csgsynth.bench.inversecsg import inversecsg_tree_errors
    from csgsynth.csg.mesh import to_trimesh
    from csgsynth.csg.solids import CappedCone
    from csgsynth.csg.tree import Leaf

    (tmp_path / "sketch_final.scad").write_text("cylinder(h = 2, r = 1, $fn = 12);\n")
    mesh = to_trimesh(Leaf(CappedCone((0, 0, 0), (0, 0, 1), 2, 1, 1, 512)))
    errors = inversecsg_tree_errors(tmp_path, mesh)
    assert abs(errors["inversecsg_rel_volume_error"] - (1 - 3 / math.pi)) < 2e-3
    assert errors["inversecsg_rel_volume_error_round"] < 2e-3


def test_tree_validity_counts_the_cits_and_volume_samples_a_tree_gets_wrong():
    """A cube's problem against the cube itself (valid) and against the cube cut by
    x <= 1: the CITs beyond the cut are wrong, and so are the volume samples in the
    cube's far half (its share of the padded box)."""
    import numpy as np

    from csgsynth.bench.inversecsg import tree_validity
    from csgsynth.csg.solids import Box
    from csgsynth.csg.surfaces import Plane
    from csgsynth.csg.tree import Leaf
    from csgsynth.synth.testing import problem_from_tree

    cube = Leaf(Box.from_bounds((0, 0, 0), (2, 2, 2)))
    cut = Plane((1.0, 0.0, 0.0), 1.0)
    problem = problem_from_tree(cube, n=20_000, seed=0, extra_surfaces=(cut,))
    whole = tree_validity(cube, problem, volume_samples=100_000)
    assert whole["cit_errors"] == 0 and whole["volume_errors"] == 0 and whole["cits"] == len(problem.labels)
    assert whole["volume_checked"] == 100_000  # every cell of a box and a plane is sampled, all pure
    half = tree_validity(cube & Leaf(cut), problem, volume_samples=100_000)
    beyond = np.asarray(problem.labels, bool) & (np.asarray(problem.points)[:, 0] > 1.0)
    assert half["cit_errors"] == int(beyond.sum()) > 0
    # The wrong samples are the points of the box's far half: x in (1, 2], y, z in [0, 2].
    lo, hi = np.asarray(problem.bbox)
    share = (1.0 * 2 * 2) / np.prod(hi - lo)
    assert abs(half["volume_errors"] / 100_000 - share) < 0.01
