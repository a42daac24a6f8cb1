"""synthesize() and `csgsynth synthesize`: valid trees, timeouts that fall back, safe output."""

import json
from pathlib import Path

import numpy as np
import pytest

from csgsynth import synthesize
from csgsynth.cli import main
from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.solids import Ball, Box, CappedCone
from csgsynth.csg.tree import Leaf
from csgsynth.csg.treeio import read_tree
from csgsynth.errors import InputError
from csgsynth.synth.naive import naive_tree
from csgsynth.synth.testing import problem_from_tree

DATA = Path(__file__).resolve().parents[1].parent / "shared/benchmarks/inversecsg"


def _problem():
    tree = (Leaf(Box.cube([3, 3, 1], center=True)) | Leaf(CappedCone((0, 0, 0), (0, 0, 1), 1.5, 0.8, 0.8))) \
        - Leaf(CappedCone((0, 0, -1), (0, 0, 1), 4, 0.4, 0.4))
    return tree, problem_from_tree(tree, n=20000, seed=5, extra_solids=[Ball((1, 1, 1), 0.4)])


def test_synthesize_a_problem_gives_a_valid_small_tree():
    truth, problem = _problem()
    result = synthesize(problem, seed=0)
    assert result.metrics["valid"] and result.metrics["cit_errors"] == 0
    assert np.array_equal(inside(result.tree, problem.points), problem.labels)
    assert result.metrics["nodes"] <= node_count(truth) < node_count(naive_tree(problem))
    assert {"synth", "simplify", "total"} <= set(result.info["timing"])
    assert "nodes" in result.summary()


def test_timeout_returns_a_valid_tree_and_names_the_fallbacks():
    _, problem = _problem()
    result = synthesize(problem, timeout=1e-3)
    assert result.metrics["valid"] and result.metrics["timed_out"]
    assert result.fallback_segments and "fallback" in result.summary()


def test_bad_options_are_input_errors():
    _, problem = _problem()
    with pytest.raises(InputError):
        synthesize(problem, timeout=-1)
    with pytest.raises(InputError):
        synthesize(problem, backend="nope")
    with pytest.raises(InputError):
        synthesize(object())


def test_cli_writes_the_tree_atomically_and_refuses_to_overwrite(tmp_path, capsys):
    _, problem = _problem()
    source = tmp_path / "problem.json"
    problem.save(source)
    out = tmp_path / "out.json"
    assert main(["synthesize", str(source), "-o", str(out), "--backend", "smt"]) == 0
    tree = read_tree(out)
    assert np.array_equal(inside(tree, problem.points), problem.labels)
    assert "nodes" in capsys.readouterr().out
    assert main(["synthesize", str(source), "-o", str(out)]) == 2  # exists, no --force
    assert main(["synthesize", str(source), "-o", str(tmp_path / "x.txt")]) == 2
    assert main(["synthesize", str(tmp_path / "missing.off"), "-o", str(tmp_path / "y.json")]) == 2


@pytest.mark.benchmark_data
@pytest.mark.slow
def test_benchmark_model_is_valid_on_volume_samples():
    folder = DATA / "011"
    if not folder.is_dir():
        pytest.skip("benchmark data not available")
    from csgsynth.geometry.io import load_mesh

    result = synthesize(load_mesh(folder / "csg_high_res.off"), timeout=60, volume_samples=200_000)
    assert result.metrics["cit_errors"] == 0
    assert result.metrics["volume_samples"] > 100_000
    # Volume samples in pure CITs agree with the mesh up to the front end's sampling noise.
    assert result.metrics["volume_errors"] <= 1e-3 * result.metrics["volume_samples"]


def test_optimization_pass_shrinks_the_naive_tree_and_keeps_every_label():
    """The Friedrich pipeline after synthesis, fed the problem's CITs, must keep the
    label of every CIT representative and never grow the tree."""
    from csgsynth.synth.run import _bounded, optimize_result

    _, problem = _problem()
    naive = _bounded(naive_tree(problem), problem)
    tree, info = optimize_result(naive, problem, "setcover-sat", seed=0)
    assert np.array_equal(inside(tree, problem.points), problem.labels)
    assert node_count(tree) < node_count(naive)
    assert info["nodes"][0] == node_count(naive) and info["nodes"][-1] == node_count(tree)
    assert info["nodes"] == sorted(info["nodes"], reverse=True)


def test_minimizer_none_skips_the_optimization_pass():
    _, problem = _problem()
    with_pass = synthesize(problem, seed=0, volume_samples=0)
    without = synthesize(problem, seed=0, volume_samples=0, minimizer=None)
    assert without.info["optimization"] == {}
    assert with_pass.metrics["nodes"] <= without.metrics["nodes"]
    assert np.array_equal(inside(without.tree, problem.points), problem.labels)


def test_sample_tree_extra_points_are_cits_of_the_tree_problem():
    from csgsynth.geometry.cit import sign_matrix
    from csgsynth.synth.tree_sampling import sample_tree

    truth, problem = _problem()
    sampled = sample_tree(truth, samples=500, seed=1, extra_points=problem.points)
    keys = {row.tobytes() for row in np.packbits(np.asarray(sampled.signs, bool), axis=1)}
    extra = np.packbits(sign_matrix(sampled.surfaces, problem.points), axis=1)
    assert all(row.tobytes() in keys for row in extra)


def test_solid_leaves_gather_planes_without_changing_the_solid():
    """With box / cylinder leaves the tree has fewer nodes and the same inside on
    the CITs and on fresh samples of the sampled box; without, one leaf per plane."""
    from csgsynth.csg.surfaces import Plane
    from csgsynth.csg.tree import walk

    folder = DATA / "112"
    if not folder.is_dir():
        pytest.skip("benchmark data not available")
    from csgsynth.geometry.io import load_mesh

    mesh = load_mesh(folder / "csg_high_res.off")
    # The CEGIS path alone, so that both runs keep the tree of the same path, and no
    # term merging (which may change the solid away from the CITs).
    solid = synthesize(mesh, seed=0, timeout=60, volume_samples=0, greedy_path=False, merge=False)
    planes = synthesize(mesh, seed=0, timeout=60, volume_samples=0, solid_leaves=False, greedy_path=False, merge=False)
    problem = solid.problem
    assert np.array_equal(inside(solid.tree, problem.points), problem.labels)
    assert solid.metrics["nodes_before_contract"] == planes.metrics["nodes_before_fold"]
    assert solid.metrics["nodes"] < planes.metrics["nodes"]
    pts = np.random.default_rng(3).uniform(problem.bbox[0], problem.bbox[1], (100_000, 3))
    assert np.array_equal(inside(solid.tree, pts), inside(planes.tree, pts))
    plane_leaves = [n for n in walk(solid.tree) if isinstance(n, Leaf) and isinstance(n.primitive, Plane)]
    assert len(plane_leaves) < sum(isinstance(n, Leaf) and isinstance(n.primitive, Plane) for n in walk(planes.tree))


def test_greedy_path_keeps_the_smaller_tree_and_leaves_the_cegis_path_alone():
    _, problem = _problem()
    both = synthesize(problem, seed=0, volume_samples=0)
    cegis_only = synthesize(problem, seed=0, volume_samples=0, greedy_path=False)
    m = both.metrics
    # No deadline: the CEGIS path is deterministic and the greedy path does not touch it.
    assert m["cegis_nodes"] == cegis_only.metrics["nodes"] == cegis_only.metrics["cegis_nodes"]
    assert cegis_only.metrics["greedy_nodes"] is None and cegis_only.metrics["path"] == "cegis"
    paths = {"cegis": m["cegis_nodes"], "complement-cegis": m["complement_cegis_nodes"], "greedy": m["greedy_nodes"],
             "complement": m["complement_nodes"]}
    assert None not in paths.values()
    assert m["nodes"] == min(paths.values()) == node_count(both.tree)
    assert m["path"] == min(paths, key=paths.get)  # the first of the smallest, in this order
    assert np.array_equal(inside(both.tree, problem.points), problem.labels)
    assert "greedy" in both.summary() and "greedy s" not in both.summary()


@pytest.mark.benchmark_data
def test_a_five_second_timeout_on_the_largest_model_gives_a_valid_tree_and_says_so():
    folder = DATA / "139"
    if not folder.is_dir():
        pytest.skip("benchmark data not available")
    result = synthesize(folder / "csg_high_res.off", seed=0, timeout=5, volume_samples=100_000)
    assert result.metrics["valid"] and result.metrics["cit_errors"] == 0
    assert result.info["frontend"]["ransac_runs"] == 1  # no second RANSAC run after 1.25 s
    summary = result.summary()
    assert "in RANSAC run 1 of 3" in summary
    fell = [r for r in result.segments if r.status == "fallback"]
    assert result.metrics["timed_out"] and fell and "Algorithm 1" in summary
