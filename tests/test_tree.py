"""Trees: hash-consing, immutability, evaluation semantics and the node-count rule."""

import pickle

import numpy as np
import pytest

from csgsynth.csg import (
    EMPTY, EVERYTHING, Ball, Box, CappedCone, Complement, Cylinder, Difference, Intersection, Leaf,
    Plane, Union, bounds, inside, leaf_count, node_count, primitives, surfaces,
)
from csgsynth.errors import InputError


def _cube(c, s=1.0):
    return Leaf(Box.cube([s, s, s], center=True).transformed(np.c_[np.eye(4)[:, :3], [*c, 1.0]]))


def test_hash_consing_makes_equal_trees_identical():
    a = _cube((0, 0, 0)) | (_cube((1, 0, 0)) - Leaf(Ball((0, 0, 0), 0.7)))
    b = _cube((0, 0, 0)) | (_cube((1, 0, 0)) - Leaf(Ball((0, 0, 0), 0.7)))
    assert a is b
    assert pickle.loads(pickle.dumps(a)) is a
    assert len({a, b}) == 1
    with pytest.raises(AttributeError):
        a.children = ()


def test_inside_matches_boolean_algebra_of_leaves():
    rng = np.random.default_rng(0)
    points = rng.uniform(-1.5, 2.5, (50000, 3))
    a, b = _cube((0, 0, 0), 2.0), Leaf(Ball((1, 0, 0), 1.0))
    c = Leaf(CappedCone((0, 0, -2), (0, 0, 1), 4.0, 0.4, 0.4))
    ia, ib, ic = (x.primitive.inside(points) for x in (a, b, c))
    np.testing.assert_array_equal(inside(Union(a, b, c), points), ia | ib | ic)
    np.testing.assert_array_equal(inside(Intersection(a, b, c), points), ia & ib & ic)
    np.testing.assert_array_equal(inside(Difference(a, b, c), points), ia & ~ib & ~ic)
    np.testing.assert_array_equal(inside(Complement(a), points), ~ia)
    np.testing.assert_array_equal(inside(EMPTY, points), np.zeros(len(points), bool))
    np.testing.assert_array_equal(inside(EVERYTHING, points), np.ones(len(points), bool))
    shared = a - b
    np.testing.assert_array_equal(inside(shared | (shared & c), points), ia & ~ib)


def test_node_count_rules():
    a, b, c = _cube((0, 0, 0)), _cube((1, 0, 0)), _cube((2, 0, 0))
    plane = Leaf(Plane((0, 0, 1), 0.0))
    assert node_count(a) == 1
    assert node_count(Union(a, b, c)) == 5  # 3 leaves + one 3-ary union counted as 2
    assert node_count(Difference(a, b, c)) == 5
    assert node_count(Union(a, Intersection(b, c))) == 5
    assert node_count(Complement(plane)) == 1  # the opposite halfspace is one leaf
    assert node_count(Complement(Union(a, b))) == 4
    shared = a - b
    assert node_count(Union(shared, Intersection(shared, c))) == 3 + 5 + 1
    assert leaf_count(Union(shared, Intersection(shared, c))) == 5
    assert primitives(Union(shared, shared)) == [a.primitive, b.primitive]
    assert len(surfaces(Union(a, plane))) == 7


def test_bounds_of_trees():
    a, b = _cube((0, 0, 0), 2.0), Leaf(Ball((3, 0, 0), 1.0))
    np.testing.assert_allclose(bounds(a | b), [[-1, -1, -1], [4, 1, 1]])
    np.testing.assert_allclose(bounds(a - b), [[-1, -1, -1], [1, 1, 1]])
    assert bounds(Leaf(Cylinder((0, 0, 0), (0, 0, 1), 1.0))) is None
    np.testing.assert_allclose(bounds(a & Leaf(Plane((0, 0, 1), 0.0))), [[-1, -1, -1], [1, 1, 1]])


def test_bad_construction():
    with pytest.raises(InputError):
        Leaf("cube")
    with pytest.raises(InputError):
        Union(_cube((0, 0, 0)), 3)
    with pytest.raises(InputError):
        Complement(_cube((0, 0, 0)), _cube((1, 0, 0)))
    with pytest.raises(InputError, match=r"\(n, 3\)"):
        inside(_cube((0, 0, 0)), np.zeros((4, 2)))


def test_sign_evaluator_equals_inside_for_any_surface_order():
    from csgsynth.csg.evaluate import SignEvaluator, _surface_signs

    rng = np.random.default_rng(3)
    tree = Complement(_cube((0, 0, 0), 1.5) - Leaf(Ball((0.3, 0, 0), 0.7))) | (Leaf(Cylinder((0, 0, 0), (0, 0, 1), 0.4)) & _cube((0.5, 0.5, 0)))
    pts = rng.uniform(-1.5, 1.5, (5000, 3))
    listed = surfaces(tree)[::-1] + [Plane((1.0, 0.0, 0.0), 9.0)]  # reordered, plus an unused one
    got = SignEvaluator(tree, listed)(_surface_signs(listed, pts), chunk=777)
    assert np.array_equal(got, inside(tree, pts))
    assert 0 < got.sum() < len(pts)
    with pytest.raises(InputError, match="no sign row"):
        SignEvaluator(tree, listed[1:])
