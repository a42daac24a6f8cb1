"""Divide and conquer (Algorithm 3): valid unions, jobs-independent, crash and deadline fallbacks."""

import dataclasses
import os
import time

import numpy as np

from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.solids import Ball, Box, CappedCone
from csgsynth.csg.tree import Difference, Leaf
from csgsynth.encodings.template import literals_from_problem
from csgsynth.geometry.segment import segment_positive_cits
from csgsynth.synth import backend as backends
from csgsynth.synth.divide import (DivideOptions, complement_cover, divide_and_conquer, greedy_cover, relevant_columns,
                                   split_part)
from csgsynth.synth.testing import problem_from_tree


def _two_parts_problem():
    left = Leaf(Box.cube([2, 2, 1], center=True)) - Leaf(CappedCone((0, 0, -1), (0, 0, 1), 2, 0.4, 0.4))
    right = Leaf(Ball((3.0, 0, 0), 0.9)) - Leaf(Box.from_bounds((2.6, -0.2, -2), (3.4, 0.2, 2)))
    problem = problem_from_tree(left | right, n=20000, seed=4)
    segments = segment_positive_cits(problem, max_size=6)
    return dataclasses.replace(problem, segments=segments)


def _valid(tree, problem):
    return np.array_equal(inside(tree, problem.points), problem.labels)


def test_union_of_parts_is_valid_and_independent_of_jobs():
    problem = _two_parts_problem()
    literals = literals_from_problem(problem)
    options = DivideOptions(attempt_time=30, size_time=None, max_leaves=6)
    tree1, records1 = divide_and_conquer(problem, literals, options)
    tree2, records2 = divide_and_conquer(problem, literals, dataclasses.replace(options, jobs=2))
    assert _valid(tree1, problem)
    assert tree1 is tree2  # hash-consed: the same tree
    assert [(r.path, r.status, r.leaves) for r in records1] == [(r.path, r.status, r.leaves) for r in records2]
    assert all(r.status != "fallback" for r in records1)


def test_parts_cover_their_positives_and_exclude_all_negatives():
    problem = _two_parts_problem()
    literals = literals_from_problem(problem)
    segment_of = np.where(problem.labels, problem.segments, -1)
    first, second = split_part(problem.points, segment_of, problem.positive)
    assert len(first) and len(second) and not set(first) & set(second)
    assert set(first) | set(second) == set(problem.positive)
    for part in (first, second):
        cols = relevant_columns(literals.values, problem.points, part, problem.negative, literals.surface_index, 0.5)
        keys = {literals.values[p, cols].tobytes() for p in part}
        # Describable over the restricted literals: no negative looks like a positive.
        assert not any(literals.values[n, cols].tobytes() in keys for n in problem.negative)


def test_deadline_in_the_past_falls_back_to_a_valid_algorithm_1():
    problem = _two_parts_problem()
    literals = literals_from_problem(problem)
    tree, records = divide_and_conquer(problem, literals, DivideOptions(deadline=time.time() - 1))
    assert _valid(tree, problem)
    assert records and all(r.status == "fallback" and "time budget" in r.reason for r in records)


class _Dying:
    """A session that kills its worker process (tests the crash fallback)."""

    def add_sample(self, *args):
        os._exit(3)

    def solve(self, time_limit):  # pragma: no cover
        return None

    def program(self):  # pragma: no cover
        return ()

    def close(self):  # pragma: no cover
        pass


def test_worker_crash_is_reported_and_falls_back(monkeypatch):
    problem = _two_parts_problem()
    literals = literals_from_problem(problem)
    monkeypatch.setitem(backends.BACKENDS, "dying", backends.Backend("dying", "test", lambda t, s: _Dying()))
    tree, records = divide_and_conquer(problem, literals, DivideOptions(backend="dying", jobs=2))
    assert _valid(tree, problem)
    assert any(r.status == "fallback" and "died" in r.reason for r in records)


def _comb():
    """A bar with three slots cut into it: 7 nodes (three differences of four boxes)."""
    tree = Leaf(Box.from_bounds((0, 0, 0), (4, 1, 1)))
    for i in range(3):
        tree = tree - Leaf(Box.from_bounds((0.5 + 1.2 * i, 0.3, 0.5), (1.1 + 1.2 * i, 0.7, 2)))
    return tree, problem_from_tree(tree, n=4000, seed=1)


def test_greedy_and_complement_covers_are_valid_on_every_cit():
    for problem in (_two_parts_problem(), _comb()[1]):
        literals = literals_from_problem(problem)
        positive, complement = greedy_cover(problem, literals), complement_cover(problem, literals)
        assert _valid(positive, problem) and _valid(complement, problem)
        assert isinstance(complement, Difference)
        # The subtracted cover holds every negative CIT inside the box and no positive one.
        box, cover = complement.children
        inner = inside(box, problem.points)
        assert np.array_equal(inside(cover, problem.points)[inner], ~problem.labels[inner])


def test_complement_cover_reaches_the_slotted_bars_seven_nodes():
    from csgsynth.synth.run import _finish

    truth, problem = _comb()
    literals = literals_from_problem(problem)
    finished = _finish(complement_cover(problem, literals), problem, "setcover-sat", 0, lambda: 10.0, True)
    assert _valid(finished.tree, problem)
    assert finished.nodes <= node_count(truth) == 7
    # Nothing is lost between the sampled CITs either.
    pts = np.random.default_rng(2).uniform(problem.bbox[0], problem.bbox[1], (50_000, 3))
    assert np.array_equal(inside(finished.tree, pts), inside(truth, pts))


def test_divide_and_conquer_over_the_negatives_gives_a_valid_box_minus_tree():
    from csgsynth.synth.divide import box_minus, swapped_problem

    truth, problem = _comb()
    swapped = swapped_problem(problem)
    assert np.array_equal(swapped.labels, ~problem.labels)
    # Every negative CIT (and only those) is in a segment of at most 24 (the front end's default).
    assert np.array_equal(swapped.segments >= 0, ~problem.labels)
    assert np.bincount(swapped.segments[swapped.segments >= 0]).max() <= 24
    cover, records = divide_and_conquer(swapped, literals_from_problem(problem),
                                        DivideOptions(attempt_time=30, size_time=None, max_leaves=6))
    assert _valid(cover, swapped)
    tree = box_minus(problem, cover)
    assert _valid(tree, problem)
    assert all(r.status != "fallback" for r in records)
