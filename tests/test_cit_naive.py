"""CIT grouping and Algorithm 1: the union of positive CITs reproduces every label."""

import numpy as np

from csgsynth.csg import Ball, Box, CappedCone, Leaf, inside, node_count, surfaces
from csgsynth.geometry.cit import cits_from_samples, sign_matrix
from csgsynth.problem import Problem
from csgsynth.synth.naive import naive_tree


def _problem(tree, n=40000, seed=0, lo=-1.5, hi=1.5):
    rng = np.random.default_rng(seed)
    points = rng.uniform(lo, hi, (n, 3))
    labels = inside(tree, points)
    surf = tuple(surfaces(tree))
    cits = cits_from_samples(surf, points, labels)
    problem = Problem.from_cits(surf, (), cits, np.array([[lo] * 3, [hi] * 3]))
    return problem, points, labels, cits


def test_cits_group_samples_by_sign_vector():
    tree = Leaf(Box.cube([2, 2, 2], center=True)) - Leaf(Ball((0.5, 0.5, 0.5), 0.8))
    problem, points, labels, cits = _problem(tree)
    signs = sign_matrix(problem.surfaces, points)
    np.testing.assert_array_equal(signs, cits.signs[cits.sample_cit])
    assert cits.counts.sum() == len(points)
    # Representatives are samples of their own CIT.
    np.testing.assert_array_equal(sign_matrix(problem.surfaces, cits.points), cits.signs)
    # Labels of a tree over exactly these surfaces are constant on each CIT: no impurity.
    assert np.all(cits.impurity == 0)
    np.testing.assert_array_equal(cits.labels[cits.sample_cit], labels)


def test_majority_label_and_impurity():
    from csgsynth.csg import Plane

    surf = (Plane((1, 0, 0), 0.0),)
    points = np.array([[-1, 0, 0], [-2, 0, 0], [-3, 0, 0], [1, 0, 0.0]])
    cits = cits_from_samples(surf, points, np.array([True, True, False, False]))
    inner = np.flatnonzero(cits.signs[:, 0])[0]
    assert cits.labels[inner] and cits.counts[inner] == 3
    assert abs(cits.impurity[inner] - 1 / 3) < 1e-12


def test_naive_tree_reproduces_every_label():
    tree = (Leaf(Box.cube([2, 2, 1], center=True)) | Leaf(CappedCone((0, 0, 0), (0, 0, 1), 1.2, 0.6, 0.3))) \
        - Leaf(CappedCone((0, 0, -1), (0, 0, 1), 3, 0.25, 0.25))
    problem, points, labels, _ = _problem(tree)
    naive = naive_tree(problem)
    np.testing.assert_array_equal(inside(naive, problem.points), problem.labels)
    np.testing.assert_array_equal(inside(naive, points), labels)
    assert node_count(naive) >= node_count(tree)
