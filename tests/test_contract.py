"""Planes gathered into box and capped-cylinder leaves: same solid, never more nodes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.solids import Box, CappedCone
from csgsynth.csg.surfaces import Cylinder, Plane, Sphere
from csgsynth.csg.tree import Complement, Difference, Intersection, Leaf, Union, walk
from csgsynth.synth.contract import contract_solids

BBOX = np.array([[-2.0, -2.0, -2.0], [2.0, 2.0, 2.0]])


def _samples(n: int = 20_000, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(BBOX[0] * 1.05, BBOX[1] * 1.05, (n, 3))


def _frame(angle: float) -> np.ndarray:
    """An orthonormal frame rotated by ``angle`` about z, then tilted about x."""
    c, s = math.cos(angle), math.sin(angle)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, math.cos(angle / 3), -math.sin(angle / 3)], [0, math.sin(angle / 3), math.cos(angle / 3)]])
    return rx @ rz


def _same(a, b) -> None:
    pts = _samples()
    assert np.array_equal(inside(a, pts), inside(b, pts))


def test_six_planes_become_one_box():
    frame = _frame(0.4)
    planes = [Leaf(Plane(tuple(s * frame[:, i]), 0.5 + 0.2 * i)) for i in range(3) for s in (1, -1)]
    tree = Intersection(*planes, Leaf(Sphere((0, 0, 0), 1.5)))
    out = contract_solids(tree, BBOX)
    boxes = [n for n in walk(out) if isinstance(n, Leaf) and isinstance(n.primitive, Box)]
    assert len(boxes) == 1 and boxes[0].primitive.is_cuboid(1e-9)
    assert node_count(out) == 3  # box ∩ ball
    _same(tree, out)


def test_cylinder_takes_its_caps():
    cyl = Leaf(Cylinder((0.1, 0.2, 0.0), (0, 0, 1), 0.7))
    top, bottom = Leaf(Plane((0, 0, 1), 1.0)), Leaf(Plane((0, 0, -1), 0.5))
    tree = Intersection(cyl, top, bottom, Leaf(Plane((1, 0, 0), 0.3)))
    out = contract_solids(tree, BBOX)
    caps = [n.primitive for n in walk(out) if isinstance(n, Leaf) and isinstance(n.primitive, CappedCone)]
    assert len(caps) == 1 and caps[0].height == pytest.approx(1.5) and caps[0].r1 == pytest.approx(0.7)
    assert node_count(out) == 3
    _same(tree, out)


def test_union_of_planes_is_the_complement_of_a_box_and_differences_stay_exact():
    a, b = Leaf(Plane((1, 0, 0), -0.5)), Leaf(Plane((0, 1, 0), -0.5))
    ball = Leaf(Sphere((0, 0, 0), 1.8))
    tree = Intersection(ball, Union(a, b))  # 5 nodes
    out = contract_solids(tree, BBOX)
    assert node_count(out) == 3 and isinstance(out, Difference)
    _same(tree, out)
    cut = Difference(ball, Intersection(Leaf(Plane((0, 0, 1), 0.2)), Leaf(Plane((0, 0, -1), 0.2)), a))
    out = contract_solids(cut, BBOX)
    assert node_count(out) == 3
    _same(cut, out)


def test_oblique_planes_are_not_one_box():
    """Directions 60 degrees apart are two boxes' worth, never one cuboid."""
    n1, n2 = (1.0, 0.0, 0.0), (0.5, math.sqrt(3) / 2, 0.0)
    tree = Intersection(Leaf(Plane(n1, 0.5)), Leaf(Plane(n2, 0.5)), Leaf(Sphere((0, 0, 0), 1.0)))
    out = contract_solids(tree, BBOX)
    assert out == tree
    assert all(not isinstance(n.primitive, Box) or n.primitive.is_cuboid(1e-6)
               for n in walk(out) if isinstance(n, Leaf))


def test_two_boxes_of_one_frame_become_one():
    """A candidate box and planes (or another box) of its frame intersect to one box."""
    frame = _frame(0.7)
    a = Leaf(Box(tuple(frame @ np.array([0.2, 0.0, 0.0])), tuple(map(tuple, (frame * [1.0, 0.6, 0.8]).T))))
    b = Leaf(Box(tuple(frame @ np.array([0.5, 0.3, 0.0])), tuple(map(tuple, (frame * [1.0, 0.6, 2.0]).T))))
    cut = Leaf(Plane(tuple(frame[:, 2]), 0.3))
    tree = Union(Intersection(a, b, cut), Leaf(Sphere((3, 3, 3), 0.5)))
    out = contract_solids(tree, BBOX)
    assert node_count(out) == 3  # one box | ball
    _same(tree, out)


def test_boxes_that_meet_in_a_union_become_one_and_a_gap_keeps_them_apart():
    frame = _frame(0.2)

    def box(lo, hi):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return Leaf(Box(tuple(frame @ ((lo + hi) / 2)), tuple(map(tuple, (frame * ((hi - lo) / 2)).T))))

    ball = Leaf(Sphere((0, 0, 0), 0.3))
    touching = Union(box([-1, -1, -1], [0, 1, 1]), box([0, -1, -1], [1.5, 1, 1]), box([-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]), ball)
    out = contract_solids(touching, BBOX)
    assert node_count(out) == 3  # one box | ball
    _same(touching, out)
    apart = Union(box([-1, -1, -1], [0, 1, 1]), box([0.1, -1, -1], [1.5, 1, 1]), ball)
    assert node_count(contract_solids(apart, BBOX)) == 5


def test_constant_nodes_pass_through():
    from csgsynth.csg.tree import EMPTY, EVERYTHING

    planes = Intersection(Leaf(Plane((1, 0, 0), 0.5)), Leaf(Plane((-1, 0, 0), 0.5)))
    tree = Union(Intersection(planes, EVERYTHING), Intersection(Leaf(Sphere((0, 0, 0), 1.0)), Union(EMPTY, planes)))
    out = contract_solids(tree, BBOX)
    assert node_count(out) <= node_count(tree)
    _same(tree, out)


def test_redundant_parallel_plane_is_dropped():
    tight, loose = Leaf(Plane((1, 0, 0), 0.2)), Leaf(Plane((1, 0, 0), 0.9))
    tree = Intersection(tight, loose, Leaf(Plane((-1, 0, 0), 0.4)), Leaf(Sphere((0, 0, 0), 1.5)))
    out = contract_solids(tree, BBOX)
    assert node_count(out) == 3
    _same(tree, out)


# ------------------------------------------------------------- random trees


def _random_literal(draw, frame):
    kind = draw(st.sampled_from(["plane", "plane", "plane", "cylinder", "sphere", "box", "capped"]))
    if kind == "plane":
        axis = draw(st.integers(0, 2))
        sign = draw(st.sampled_from([1.0, -1.0]))
        offset = draw(st.floats(-1.5, 1.5))
        leaf = Leaf(Plane(tuple(sign * frame[:, axis]), offset))
    elif kind == "cylinder":
        axis = frame[:, draw(st.integers(0, 2))]
        leaf = Leaf(Cylinder(tuple(draw(st.floats(-0.5, 0.5)) * frame[:, 0]), tuple(axis), draw(st.floats(0.3, 1.5))))
    elif kind == "box":
        lo = np.array([draw(st.floats(-1.5, 0.5)) for _ in range(3)])
        half = np.array([draw(st.floats(0.1, 1.0)) for _ in range(3)])
        leaf = Leaf(Box(tuple(frame @ (lo + half)), tuple(map(tuple, (frame * half).T))))
    elif kind == "capped":
        axis = frame[:, draw(st.integers(0, 2))]
        leaf = Leaf(CappedCone(tuple(draw(st.floats(-1.5, 0.5)) * axis), tuple(axis), draw(st.floats(0.2, 2.0)),
                               0.8, 0.8))
    else:
        leaf = Leaf(Sphere((draw(st.floats(-1, 1)), 0.0, 0.0), draw(st.floats(0.3, 1.8))))
    return Complement(leaf) if draw(st.booleans()) else leaf


@st.composite
def trees(draw):
    frame = _frame(draw(st.sampled_from([0.0, 0.3, 1.1])))

    def build(depth):
        if depth == 0 or draw(st.integers(0, 3)) == 0:
            return _random_literal(draw, frame)
        op = draw(st.sampled_from([Union, Intersection, Difference]))
        kids = [build(depth - 1) for _ in range(draw(st.integers(2, 4)))]
        return op(*kids)

    return build(3)


@settings(max_examples=150, deadline=None)
@given(trees())
def test_random_trees_keep_their_solid_and_never_grow(tree):
    out = contract_solids(tree, BBOX)
    assert node_count(out) <= node_count(tree)
    _same(tree, out)
    for node in walk(out):
        if isinstance(node, Leaf) and isinstance(node.primitive, Box):
            assert node.primitive.is_cuboid(1e-6)


def _merged_by_restarting_scan(boxes, scale):
    """The reference order of joins: the first joinable pair (i < j), from the start, every time."""
    from csgsynth.synth.contract import _joined

    merged = list(boxes)
    changed = True
    while changed:
        changed = False
        for i in range(len(merged)):
            for j in range(i + 1, len(merged)):
                joined = _joined(merged[i], merged[j], scale)
                if joined is not None:
                    merged[i] = joined
                    del merged[j]
                    changed = True
                    break
            if changed:
                break
    return merged


@settings(max_examples=60, deadline=None)
# Two boxes (i, j) whose join joins an earlier one (k) that neither joins alone.
@example([(0, 0, 0, 2, 0), (0, 0, 1, 1, 0), (0, 1, 1, 1, 0), (1, 0, 0, 1, 0)])
@given(st.lists(st.tuples(st.integers(0, 1), st.integers(0, 3), st.integers(0, 3), st.integers(1, 2), st.integers(0, 1)),
                min_size=2, max_size=14))
def test_boxes_of_a_union_join_in_the_order_of_the_restarting_scan(cells):
    """The merge scan that resumes after each join joins the same pairs, in the same
    order, as the scan that restarts from the first pair (its definition): boxes on a
    grid of two frames, touching, nesting or apart."""
    from csgsynth.synth.contract import _merged_boxes, _Region

    frames = [np.eye(3), _frame(0.7)]
    boxes = []
    for f, x, y, length, tall in cells:
        lo = np.array([x, y, 0.0]) * 0.5 - 1.0
        hi = lo + np.array([0.5 * length, 0.5, 0.5 + 0.5 * tall])
        frame = frames[f]
        centre = frame.T @ ((lo + hi) / 2.0)
        boxes.append(Box(tuple(centre), tuple(map(tuple, frame * ((hi - lo) / 2.0)[:, None]))))
    corners = np.array([[BBOX[i, 0], BBOX[j, 1], BBOX[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    region = _Region(corners, 0.1 * float(np.linalg.norm(BBOX[1] - BBOX[0])))
    union = Union(*(Leaf(b) for b in boxes))
    expected = _merged_by_restarting_scan(boxes, 1e-9 * region.grow)
    out = _merged_boxes(union, region)
    got = [c.primitive for c in out.children] if isinstance(out, Union) else [out.primitive]
    if len(expected) == len(boxes):
        assert out is union
    else:
        assert got == expected
        _same(out, union)
