"""Lower bounds on the node count: the vocabulary is what its nodes say, the bound is
confirmed by brute force, and no valid tree is ever below it."""

from __future__ import annotations

import numpy as np
import pytest

from csgsynth.csg.evaluate import inside, leaf_count, node_count
from csgsynth.csg.solids import Box, CappedCone
from csgsynth.csg.tree import Leaf
from csgsynth.errors import InputError
from csgsynth.synth.bound import node_lower_bound, solid_vocabulary
from csgsynth.synth.brute import smallest_tree
from csgsynth.synth.testing import problem_from_tree

BOSS = (Leaf(Box.cube([3, 3, 1], center=True)) | Leaf(CappedCone((0, 0, 0), (0, 0, 1), 1.5, 0.8, 0.8))) \
    - Leaf(CappedCone((0, 0, -1), (0, 0, 1), 4, 0.4, 0.4))
ELL = (Leaf(Box.from_bounds([0, 0, 0], [3, 1, 1])) | Leaf(Box.from_bounds([0, 0, 0], [1, 3, 1]))) \
    - Leaf(CappedCone((2.2, 0.5, -1), (0, 0, 1), 3, 0.3, 0.3))


@pytest.fixture(scope="module", params=["boss", "ell"])
def case(request):
    tree = {"boss": BOSS, "ell": ELL}[request.param]
    return tree, problem_from_tree(tree, n=20000, seed=5)


def test_every_column_is_its_node_and_the_trees_solids_are_in_it(case):
    tree, problem = case
    vocab = solid_vocabulary(problem)
    points = problem.points
    for j, node in enumerate(vocab.nodes):
        assert np.array_equal(inside(node, points), vocab.values[:, j]), node
    keys = {vocab.values[:, j].tobytes() for j in range(vocab.values.shape[1])}
    assert len(keys) == vocab.values.shape[1]  # distinct
    assert vocab.values.any(axis=0).all() and not vocab.values.all(axis=0).any()  # no constant column
    from csgsynth.csg.tree import walk

    for leaf in (n for n in walk(tree) if isinstance(n, Leaf)):
        assert inside(leaf, points).tobytes() in keys, leaf


def test_the_bound_agrees_with_brute_force_and_a_found_tree_is_valid(case):
    tree, problem = case
    vocab = solid_vocabulary(problem)
    labels = np.asarray(problem.labels, bool)
    bound = node_lower_bound(problem, leaf_count(tree), vocabulary=vocab, time_limit=120)
    assert bound.status == "found" and bound.leaves == bound.found_leaves
    # Brute force over the same vocabulary: nothing with one leaf fewer fits.
    assert smallest_tree(vocab.nodes, vocab.values, labels, max_leaves=bound.leaves - 1) is None
    assert np.array_equal(inside(bound.found, problem.points), labels)
    assert node_count(bound.found) == bound.nodes <= node_count(tree)
    refuted = node_lower_bound(problem, bound.leaves - 1, vocabulary=vocab, time_limit=120)
    assert refuted.status == "proven" and refuted.leaves == bound.leaves and refuted.found is None
    # every smaller size has the time it was refuted at, in order
    sizes = sorted(refuted.refuted)
    assert sizes[-1] == bound.leaves - 1 and set(range(max(2, sizes[0]), bound.leaves)) <= set(sizes)
    times = [refuted.refuted[k] for k in sizes]
    assert times == sorted(times) and times[-1] <= refuted.seconds


def test_no_synthesized_tree_is_below_the_bound(case):
    from csgsynth import synthesize

    _, problem = case
    result = synthesize(problem, seed=0)
    assert result.metrics["valid"]
    bound = node_lower_bound(problem, max(1, result.metrics["nodes"] // 2), time_limit=120)
    assert bound.status in ("proven", "found")
    assert bound.nodes <= result.metrics["nodes"]


def test_a_tiny_time_limit_reports_the_bound_so_far():
    problem = problem_from_tree(BOSS, n=20000, seed=5)
    bound = node_lower_bound(problem, 6, time_limit=1e-6)
    assert bound.status == "timeout" and 1 <= bound.leaves <= 3 and bound.found is None


def test_bad_requests_are_input_errors():
    problem = problem_from_tree(BOSS, n=20000, seed=5)
    with pytest.raises(InputError):
        node_lower_bound(problem, 0)
    with pytest.raises(InputError, match="more than 10 distinct"):
        solid_vocabulary(problem, max_columns=10)


def test_cli_proves_a_tree_minimal_and_rejects_bad_input(tmp_path, capsys):
    from csgsynth.cli import main
    from csgsynth.csg.serialize import dumps

    problem = problem_from_tree(BOSS, n=20000, seed=5)
    problem.save(tmp_path / "problem.json")
    (tmp_path / "boss.json").write_text(dumps(BOSS))
    assert main(["bound", str(tmp_path / "problem.json"), "--tree", str(tmp_path / "boss.json")]) == 0
    out = capsys.readouterr().out
    assert "0 of" in out and "at least 3 leaves, 5 nodes: proven" in out and "is minimal" in out
    assert main(["bound", str(tmp_path / "problem.json"), "--max-leaves", "3"]) == 0
    assert "a tree of 3 leaves (5 nodes) fits every CIT" in capsys.readouterr().out
    assert main(["bound", str(tmp_path / "problem.json"), "--time", "0"]) == 2
    assert main(["bound", str(tmp_path / "missing.stl")]) == 2
    assert main(["bound", str(tmp_path / "problem.json"), "--max-leaves", "0"]) == 2
