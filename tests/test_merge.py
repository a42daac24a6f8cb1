"""Term merging: extended boxes, the don't-care context of a union, merges that keep every label."""

import numpy as np
import pytest

from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.solids import Box
from csgsynth.csg.surfaces import Plane
from csgsynth.csg.tree import Difference, Intersection, Leaf, Union
from csgsynth.synth.merge import box_extensions, context, merge_terms, plane_boxes, unions_by_size
from csgsynth.synth.testing import problem_from_tree


def box(lo, hi):
    return Leaf(Box.from_bounds(lo, hi))


def test_box_extensions_reach_the_outermost_parallel_planes():
    unit = Box.from_bounds((0, 0, 0), (1, 1, 1))
    planes = [Plane((1, 0, 0), 4.0), Plane((-1, 0, 0), 2.0), Plane((0, 0, 1), 0.5), Plane((0.6, 0.8, 0), 3.0)]
    out = box_extensions(unit, planes)
    # x: the far face to x = 4, the near one to x = -2, both; z: the outermost z-plane
    # (0.5) lies inside the box, so z is not extended; no plane is parallel to y.
    got = sorted(tuple(np.round(b.bounds().ravel(), 9)) for b in out)
    want = sorted([(0, 0, 0, 4, 1, 1), (-2, 0, 0, 1, 1, 1), (-2, 0, 0, 4, 1, 1)])
    assert got == [tuple(float(v) for v in w) for w in want]
    q = np.random.default_rng(0).uniform(-3, 5, (20_000, 3))
    for b in out:  # each contains the box
        assert np.all(inside(Leaf(b), q)[inside(Leaf(unit), q)])


def test_two_halves_of_a_bar_become_one_box():
    # A cross: the x bar written as two arms beside the y bar; the arms merge into one
    # box reaching from the left arm's end to the right arm's.
    left, right = box((-3, -0.5, -0.5), (-0.5, 0.5, 0.5)), box((0.5, -0.5, -0.5), (3, 0.5, 0.5))
    ybar = box((-0.5, -3, -0.5), (0.5, 3, 0.5))
    tree = Union(left, right, ybar)
    problem = problem_from_tree(tree, n=20_000, seed=1)
    merged, report = merge_terms(tree, problem, subtrees=False)  # the union pass alone
    assert np.array_equal(inside(merged, problem.points), problem.labels)
    assert node_count(merged) == 3 < node_count(tree) == 5
    assert report.merged == [[[1, 1], 1]] and report.subtrees == [] and report.after == 3
    xbar = box((-3, -0.5, -0.5), (3, 0.5, 0.5))
    fresh = np.random.default_rng(2).uniform(-3.5, 3.5, (50_000, 3))
    assert np.array_equal(inside(merged, fresh), inside(xbar | ybar, fresh))


def test_the_subtracted_union_of_a_complement_tree_is_merged_too():
    block = box((-3, -3, -0.5), (3, 3, 0.5))
    slot = Union(box((-4, -0.3, -1), (0, 0.3, 1)), box((0, -0.3, -1), (4, 0.3, 1)))
    tree = Difference(block, slot)
    problem = problem_from_tree(tree, n=20_000, seed=3)
    union = unions_by_size(tree)[0]
    target, care = context(tree, union, problem.points, problem.labels)
    # The slot decides the value only inside the block, where it must be the negatives.
    assert np.array_equal(care, inside(block, problem.points))
    assert np.array_equal(target[care], ~problem.labels[care])
    merged, _ = merge_terms(tree, problem, subtrees=False)
    assert np.array_equal(inside(merged, problem.points), problem.labels)
    assert node_count(merged) == 3


def test_nested_differences_are_resynthesized_as_one_subtree():
    # block - left half of a slot - right half: no union for the union pass to merge;
    # the subtree pass re-solves the whole difference with one leaf fewer: block - slot.
    block = box((-3, -3, -0.5), (3, 3, 0.5))
    tree = Difference(Difference(block, box((-4, -0.3, -1), (0, 0.3, 1))), box((0, -0.3, -1), (4, 0.3, 1)))
    problem = problem_from_tree(tree, n=20_000, seed=4)
    alone, report = merge_terms(tree, problem, subtrees=False)
    assert node_count(alone) == 5 and report.merged == []
    merged, report = merge_terms(tree, problem)
    assert np.array_equal(inside(merged, problem.points), problem.labels)
    assert node_count(merged) == 3 and report.subtrees == [[5, 3]]
    fresh = np.random.default_rng(5).uniform(-3.5, 3.5, (50_000, 3))
    slot = box((-4, -0.3, -1), (4, 0.3, 1))
    assert np.array_equal(inside(merged, fresh), inside(Difference(block, slot), fresh))


@pytest.mark.parametrize("seed", range(6))
def test_merging_never_changes_a_label_or_grows_the_tree(seed):
    rng = np.random.default_rng(seed)
    grid = np.arange(0.0, 4.5, 1.0)
    terms = []
    for _ in range(4):
        lo = rng.choice(grid[:-1], 3)
        hi = lo + rng.integers(1, 3, 3)
        terms.append(box(lo, hi))
    tree = Intersection(box((0, 0, 0), (4, 4, 4)), Union(*terms))
    problem = problem_from_tree(tree, n=8000, seed=seed)
    for subtrees in (False, True):
        merged, report = merge_terms(tree, problem, subtrees=subtrees)
        assert np.array_equal(inside(merged, problem.points), problem.labels)
        assert node_count(merged) <= node_count(tree)
        assert report.after == node_count(merged) and report.before == node_count(tree)


def test_a_past_deadline_returns_the_tree_untouched():
    left, right = box((-3, -0.5, -0.5), (-0.5, 0.5, 0.5)), box((0.5, -0.5, -0.5), (3, 0.5, 0.5))
    tree = Union(left, right, box((-0.5, -3, -0.5), (0.5, 3, 0.5)))
    problem = problem_from_tree(tree, n=5000, seed=1)
    import time

    merged, report = merge_terms(tree, problem, deadline=time.time() - 1)
    assert merged is tree and report.stopped == "deadline" and report.tried == 0


@pytest.mark.parametrize("seed", range(3))
def test_an_attempt_limit_stops_the_search_there_and_the_tree_stays_valid(seed):
    # Eight unit cubes of a 2 x 4 bar as eight terms: many groups to try. The search
    # stops once it has made exactly max_tries attempts; every prefix of the search is
    # a valid tree no larger than the input, and the same limit gives the same tree.
    terms = [box((x, y, 0), (x + 1, y + 1, 1)) for x in range(2) for y in range(4)]
    rng = np.random.default_rng(seed)
    tree = Union(*[terms[k] for k in rng.permutation(len(terms))])
    problem = problem_from_tree(tree, n=6000, seed=seed)
    full, full_report = merge_terms(tree, problem, subtrees=False)
    assert full_report.stopped == "" and full_report.tried >= 3 and node_count(full) < node_count(tree)
    for limit in (1, 2, full_report.tried - 1):
        merged, report = merge_terms(tree, problem, subtrees=False, max_tries=limit)
        assert report.tried == limit and report.stopped == "tries"
        assert np.array_equal(inside(merged, problem.points), problem.labels)
        assert node_count(merged) <= node_count(tree)
        again, _ = merge_terms(tree, problem, subtrees=False, max_tries=limit)
        assert again == merged
    enough, report = merge_terms(tree, problem, subtrees=False, max_tries=full_report.tried)
    assert enough == full and report.tried == full_report.tried


def test_plane_boxes_find_the_block_two_boxes_make_and_stay_pure():
    # An L of three boxes: the best pure box on the problem's planes is the 3 x 2 x 1
    # bar the two lower boxes make, though no candidate solid has those six faces.
    tree = Union(box((0, 0, 0), (1, 2, 1)), box((1, 0, 0), (3, 2, 1)), box((0, 2, 0), (1, 4, 1)))
    problem = problem_from_tree(tree, n=20_000, seed=6)
    must, forbid = problem.labels, ~problem.labels
    boxes = plane_boxes(problem, must, forbid)
    assert boxes
    best = np.asarray(boxes[0].bounds())
    assert np.allclose(best, [[0, 0, 0], [3, 2, 1]], atol=1e-9)
    counts = np.asarray(problem.counts, float)
    held = [counts[inside(Leaf(b), problem.points) & must].sum() for b in boxes]
    assert held[0] == max(held) == counts[inside(box((0, 0, 0), (3, 2, 1)), problem.points) & must].sum()
    for b in boxes:  # each holds only positives or only negatives
        v = inside(Leaf(b), problem.points)
        assert not (v & must).any() or not (v & forbid).any()
