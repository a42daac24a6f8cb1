"""CEGIS (Algorithm 2): valid, minimal (checked by brute force), few samples, time limits."""

import numpy as np
import pytest

from csgsynth.csg.evaluate import inside
from csgsynth.csg.solids import Ball, Box, CappedCone
from csgsynth.csg.tree import Leaf
from csgsynth.encodings.template import literals_from_problem, program_tree, program_values
from csgsynth.errors import InputError
from csgsynth.synth.brute import smallest_tree
from csgsynth.synth.cegis import cegis
from csgsynth.synth.testing import problem_from_tree


def _flange():
    plate = Leaf(Box.cube([4, 4, 1], center=True))
    hub = Leaf(CappedCone((0, 0, -0.5), (0, 0, 1), 2.0, 1.0, 1.0))
    bore = Leaf(CappedCone((0, 0, -1), (0, 0, 1), 3.0, 0.5, 0.5))
    hole = Leaf(CappedCone((1.4, 1.4, -1), (0, 0, 1), 3.0, 0.3, 0.3))
    return ((plate | hub) - bore) - hole


@pytest.mark.parametrize("backend", ["sat", "smt"])
def test_cegis_finds_a_minimal_valid_tree_from_few_samples(backend):
    tree = _flange()
    problem = problem_from_tree(tree, n=20000, seed=2, extra_solids=[Ball((0, 0, 3), 0.5)])
    literals = literals_from_problem(problem)
    result = cegis(literals.values, problem.labels, problem.counts, backend=backend, max_leaves=6, time_limit=120)
    assert result.solved and result.optimal
    found = program_tree(literals.nodes, result.program)
    assert np.array_equal(inside(found, problem.points), problem.labels)
    # The generating tree has 4 solid leaves; brute force over the same literals agrees on the minimum.
    brute = smallest_tree(literals.nodes, literals.values, problem.labels, max_leaves=4)
    assert brute is not None and brute.leaves == result.leaves
    # Counterexample guidance: the solver saw a fraction of the constraints.
    assert result.samples < len(problem.labels)


def test_cegis_reports_timeout_and_validates_input():
    values = np.random.default_rng(0).random((50, 8)) < 0.5
    labels = np.random.default_rng(1).random(50) < 0.5
    result = cegis(values, labels, time_limit=0.0)
    assert result.status in ("timeout", "solved")
    if result.status == "timeout":
        assert result.program is None and not result.optimal
    with pytest.raises(InputError):
        cegis(values, labels[:10])
    with pytest.raises(InputError):
        cegis(values, labels, max_leaves=0)


def test_single_literal_answer_needs_no_solver():
    values = np.array([[True, False], [False, True], [True, True]])
    labels = np.array([False, True, True])
    result = cegis(values, labels)
    assert result.solved and result.leaves == 1 and result.literal == 1 and result.rounds == 0


def test_best_effort_sizes_are_not_marked_optimal():
    tree = _flange()
    problem = problem_from_tree(tree, n=20000, seed=2)
    literals = literals_from_problem(problem)
    exact = cegis(literals.values, problem.labels, problem.counts, max_leaves=6)
    # With no time per size every size is skipped: nothing is proven, nothing is found.
    rushed = cegis(literals.values, problem.labels, problem.counts, max_leaves=6, size_time=0.0)
    assert exact.optimal and exact.proven_lower == exact.leaves
    assert not rushed.solved and rushed.proven_lower == 2
    assert np.array_equal(program_values(literals.values, exact.program), problem.labels)
