"""``synthesize(restarts=N)``: whole runs with further seeds, the smallest valid tree kept."""

import numpy as np
import pytest

from csgsynth import synthesize
from csgsynth.cli import main
from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.mesh import to_trimesh
from csgsynth.csg.serialize import dumps
from csgsynth.csg.solids import Box, CappedCone
from csgsynth.csg.tree import Leaf
from csgsynth.errors import InputError
from csgsynth.synth.run import RESTART_MAX_SEGMENTS
from csgsynth.synth.testing import problem_from_tree


def _part():
    """A plate with a boss and a through hole: a few HAC segments, seconds per run."""
    return ((Leaf(Box.cube([4, 3, 0.6], center=True)) | Leaf(CappedCone((1, 0, 0), (0, 0, 1), 1.2, 0.7, 0.7)))
            - Leaf(CappedCone((1, 0, -1), (0, 0, 1), 3, 0.3, 0.3)) - Leaf(Box.from_bounds([-1.8, -0.4, 0], [-1.0, 0.4, 1])))


@pytest.fixture(scope="module")
def mesh():
    return to_trimesh(_part(), min_fragments=48)


@pytest.fixture(scope="module")
def runs(mesh):
    """The same mesh with seeds 0, 1, 2 one by one, and with seed 0 and two restarts
    (with the progress messages of that run)."""
    options = dict(timeout=120, volume_samples=200_000)
    alone = [synthesize(mesh, seed=s, **options) for s in range(3)]
    messages: list[str] = []
    result = synthesize(mesh, seed=0, restarts=2, progress=lambda stage, message: messages.append(message), **options)
    return alone, result, messages


def test_restarts_keep_the_smallest_valid_tree_of_the_runs_with_those_seeds(runs):
    alone, result, messages = runs
    nodes = [r.metrics["nodes"] for r in alone]
    assert result.metrics["restart_nodes"] == nodes  # each restart is the run with its seed
    kept = int(np.argmin(nodes))  # the first of the smallest
    assert result.metrics["restart_seed"] == kept and result.info["restarts"]["kept_seed"] == kept
    assert result.metrics["nodes"] == min(nodes) == node_count(result.tree)
    assert dumps(result.tree) == dumps(alone[kept].tree)  # the same seed, the same tree
    # Valid on its own problem's CITs, and the kept run's volume samples were checked.
    assert np.array_equal(inside(result.tree, result.problem.points), result.problem.labels)
    assert result.metrics["valid"] and result.metrics["volume_samples"] > 0 and result.metrics["volume_errors"] == 0
    assert result.metrics["restarts"] == 2 and "restarts: seed 0" in result.summary()
    assert result.info["timing"]["total"] >= result.info["timing"]["restarts"] > 0
    # one by one, each restart's count is reported as it finishes
    assert all(f"seed {s}: {nodes[s]} nodes" in messages for s in (1, 2))


def test_restarts_side_by_side_give_the_runs_one_by_one(mesh, runs):
    """jobs=2: the two restarts run in two processes at once, with the same trees."""
    _, one_by_one, _ = runs
    messages = []
    result = synthesize(mesh, seed=0, restarts=2, jobs=2, timeout=120, volume_samples=200_000,
                        progress=lambda stage, message: messages.append(message))
    assert result.metrics["restart_nodes"] == one_by_one.metrics["restart_nodes"]
    assert result.metrics["restart_seed"] == one_by_one.metrics["restart_seed"]
    assert dumps(result.tree) == dumps(one_by_one.tree)
    assert result.metrics["valid"] and result.metrics["restarts"] == 2
    assert any(m.startswith("seed 1:") for m in messages) and any(m.startswith("seed 2:") for m in messages)


def test_no_restarts_on_a_problem_with_more_segments_than_the_limit(runs):
    alone, _, _ = runs
    segments = len({int(v) for v in alone[0].problem.segments if v >= 0})
    if segments < 2:
        pytest.skip("the part has one segment")  # pragma: no cover - the part above has several
    result = synthesize(alone[0].problem, restarts=3, restart_max_segments=segments - 1)
    assert result.metrics["restarts"] == 0 and result.metrics["restart_nodes"] == [result.metrics["nodes"]]
    assert f"{segments} HAC segments" in result.info["restarts"]["skipped"]


def test_restarts_do_not_start_past_the_timeout():
    tree = Leaf(Box.cube([2, 2, 1], center=True)) - Leaf(CappedCone((0, 0, -1), (0, 0, 1), 3, 0.4, 0.4))
    problem = problem_from_tree(tree, n=5000, seed=1)
    result = synthesize(problem, timeout=1e-3, restarts=2)
    assert result.metrics["restarts"] == 0 and "timeout" in result.info["restarts"]["skipped"]
    assert np.array_equal(inside(result.tree, problem.points), problem.labels)


def test_restart_options_are_checked(tmp_path):
    tree = Leaf(Box.cube([2, 2, 1], center=True))
    problem = problem_from_tree(tree, n=2000, seed=1)
    for bad in (-1, 1.5, True):
        with pytest.raises(InputError, match="restarts"):
            synthesize(problem, restarts=bad)
    with pytest.raises(InputError, match="restart_max_segments"):
        synthesize(problem, restarts=1, restart_max_segments=0)
    source = tmp_path / "problem.json"
    problem.save(source)
    assert main(["synthesize", str(source), "-o", str(tmp_path / "t.json"), "--restarts", "-1"]) == 2
    assert not (tmp_path / "t.json").exists()


def test_the_cli_default_segment_limit_is_the_library_s():
    from csgsynth.cli import build_parser

    args = build_parser().parse_args(["synthesize", "m.off", "-o", "t.json"])
    assert args.restart_max_segments == RESTART_MAX_SEGMENTS and args.restarts == 0


@pytest.mark.benchmark_data
def test_restarts_on_a_benchmark_model_keep_the_first_smallest_valid_run():
    from csgsynth.bench.inversecsg import benchmark_mesh, default_data_dir

    data = default_data_dir()
    if data is None or not (data / "011").is_dir():
        pytest.skip("the InverseCSG benchmark is not in ../shared")
    mesh, _ = benchmark_mesh(data / "011")
    result = synthesize(mesh, seed=0, restarts=3, timeout=150, volume_samples=200_000)
    nodes = result.metrics["restart_nodes"]
    assert len(nodes) == 4 and result.metrics["nodes"] == min(nodes) == node_count(result.tree)
    assert result.metrics["restart_seed"] == nodes.index(min(nodes))
    assert np.array_equal(inside(result.tree, result.problem.points), result.problem.labels)
    assert result.metrics["valid"] and result.metrics["volume_samples"] > 0


def test_the_benchmark_table_shows_restart_time_apart_from_the_front_end():
    from csgsynth.bench.inversecsg import markdown_table

    timing = {"detect": 2.0, "sample": 1.0, "synth": 5.0, "merge": 3.0, "restarts": 40.0, "total": 52.0}
    kept = {"status": "ok", "nodes": 11, "seed": 0, "restarts": 3, "restart_seed": 3, "restart_nodes": [15, 17, 15, 11],
            "timing": timing, "valid": True}
    single = {"status": "ok", "nodes": 9, "seed": 0, "restarts": 0, "restart_seed": 0, "restart_nodes": [9],
              "timing": {"detect": 1.0, "synth": 2.0, "total": 3.0}, "valid": True}
    failed = {"status": "timeout", "error": "over the limit"}
    table = markdown_table({"011": kept, "067": single, "068": failed})
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in table.splitlines() if line.startswith("| 0")}
    head = table.splitlines()[0].split(" | ")
    front, merge, restarts = head.index("front s"), head.index("merge s"), head.index("restarts s")
    assert rows["011"][front] == "3.0" and rows["011"][merge] == "3.0" and rows["011"][restarts] == "40.0"
    assert rows["067"][restarts] == "–"
    assert all(line.count("|") == table.splitlines()[0].count("|") for line in table.splitlines()[:5])
    assert "a restart's tree kept on 1 of the 1 restarted" in table


def test_the_benchmark_passes_the_restart_segment_limit_to_each_model_and_refuses_a_bad_one(tmp_path):
    """``csgsynth bench inversecsg --restarts N --restart-max-segments M``: each task gets
    both options (and a run without --restarts gets neither, so its records keep their
    keys); M below 1 is bad input, exit 2, one line, nothing written."""
    import subprocess
    import sys

    from csgsynth.bench.inversecsg import benchmark_tasks
    from csgsynth.cli import build_parser

    data = tmp_path / "data"
    (data / "011").mkdir(parents=True)
    (data / "011" / "csg_high_res.off").write_text("OFF\n0 0 0\n")
    args = build_parser().parse_args(["bench", "inversecsg", "--restarts", "3", "--restart-max-segments", "15"])
    assert (args.restarts, args.restart_max_segments) == (3, 15)
    tasks = benchmark_tasks(data, ["011"], restarts=3, restart_max_segments=15)
    assert tasks[0].kwargs["restarts"] == 3 and tasks[0].kwargs["restart_max_segments"] == 15
    plain = build_parser().parse_args(["bench", "inversecsg"])
    assert plain.restart_max_segments is None and plain.restarts == 0
    results = tmp_path / "out" / "inversecsg.jsonl"
    results.parent.mkdir()
    run = subprocess.run([sys.executable, "-m", "csgsynth.cli", "bench", "inversecsg", "--data", str(data),
                          "--restarts", "3", "--restart-max-segments", "0", "--results", str(results)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "--restart-max-segments must be at least 1" in run.stderr
    assert "Traceback" not in run.stderr and not results.exists()
