"""Clips absorbed into the solids under them: the same solid everywhere, two nodes fewer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.solids import Ball, Box, CappedCone
from csgsynth.csg.surfaces import Cylinder, Plane
from csgsynth.csg.tree import Complement, Difference, Intersection, Leaf, Union
from csgsynth.synth.clip import absorb_clips

CLIP = Leaf(Box.from_bounds([-2.0, -3.0, -1.0], [2.0, 3.0, 1.0]))


def _same_everywhere(a, b, seed: int = 0) -> None:
    """Equal on points well beyond the clip on every side (not only inside it)."""
    pts = np.random.default_rng(seed).uniform(-6.0, 6.0, (200_000, 3))
    assert np.array_equal(inside(a, pts), inside(b, pts))


def _rotated_box(angle: float, half, centre) -> Box:
    c, s = math.cos(angle), math.sin(angle)
    axes = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) * np.asarray(half, float)[:, None]
    return Box(tuple(centre), tuple(map(tuple, axes)))


def test_a_clipped_union_of_open_and_overhanging_terms_loses_the_clip():
    terms = [
        Leaf(Cylinder((1.0, 2.0, 0.0), (0.0, 0.0, 1.0), 0.5)),  # infinite: capped by the clip's faces
        Leaf(Box.from_bounds([-1.0, -5.0, -3.0], [0.5, 1.0, 0.2])),  # the clip's frame, overhanging: cut
        Leaf(Plane((1.0, 0.0, 0.0), -1.5)),  # a halfspace of the frame: the clip cut by it
        Difference(Leaf(CappedCone((-1.0, 1.0, -4.0), (0.0, 0.0, 1.0), 8.0, 0.4, 0.4)),
                   Leaf(Ball((-1.0, 1.0, 0.0), 0.2))),  # a difference passes the clip to its first operand
        Leaf(_rotated_box(0.5, (0.3, 0.3, 0.3), (1.0, -1.5, 0.0))),  # another frame, but inside
    ]
    tree = Intersection(CLIP, Union(*terms))
    out = absorb_clips(tree)
    assert node_count(out) == node_count(tree) - 2
    assert CLIP not in set(_leaves(out))
    _same_everywhere(tree, out)


def test_a_term_that_cannot_take_the_clip_keeps_it():
    overhang = [
        Leaf(_rotated_box(0.5, (0.3, 0.3, 3.0), (1.0, -1.5, 0.0))),  # another frame, sticking out in z
        Leaf(CappedCone((0.0, 0.0, -4.0), (0.0, 0.0, 1.0), 8.0, 0.4, 0.1)),  # a cone, overhanging
        Leaf(Cylinder((0.0, 0.0, 0.0), (1.0, 0.0, 1.0), 0.3)),  # a cylinder across the frame
        Complement(Leaf(Ball((0.0, 0.0, 0.0), 0.5))),  # unbounded
        Leaf(Cylinder((0.0, 2.8, 0.0), (0.0, 0.0, 1.0), 0.5)),  # along z, but wider than the clip in y
    ]
    for term in overhang:
        tree = Intersection(CLIP, Union(Leaf(Box.from_bounds([-1, -1, -1], [1, 1, 1])), term))
        out = absorb_clips(tree)
        assert out == tree, term
        assert node_count(out) == node_count(tree)


def test_nested_clip_and_an_intersection_operand():
    # The clip inside a difference, and an intersection that passes it to one operand.
    inner = Intersection(Leaf(Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 1.0)), Leaf(Ball((0.0, 0.0, 0.5), 1.2)))
    tree = Difference(Intersection(CLIP, inner), Leaf(Ball((0.0, 0.0, -1.0), 0.3)))
    out = absorb_clips(tree)
    assert node_count(out) == node_count(tree) - 2
    _same_everywhere(tree, out)


def _leaves(tree):
    from csgsynth.csg.tree import walk

    return [n for n in walk(tree) if isinstance(n, Leaf)]


_coordinate = st.floats(-4.0, 4.0, allow_nan=False)


@st.composite
def _term(draw):
    kind = draw(st.sampled_from(["box", "cylinder", "capped", "plane", "ball"]))
    axis = draw(st.sampled_from([(1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0)]))
    p = np.array([draw(_coordinate) for _ in range(3)])
    size = draw(st.floats(0.2, 3.0))
    if kind == "box":
        q = p + np.array([draw(st.floats(0.2, 5.0)) for _ in range(3)])
        return Leaf(Box.from_bounds(p, q))
    if kind == "cylinder":
        return Leaf(Cylinder(tuple(p), axis, size / 2))
    if kind == "capped":
        return Leaf(CappedCone(tuple(p), axis, size * 2, size / 3, size / 3))
    if kind == "plane":
        return Leaf(Plane(axis, float(draw(_coordinate))))
    return Leaf(Ball(tuple(p), size / 2))


@settings(max_examples=60, deadline=None)
@given(st.lists(_term(), min_size=1, max_size=4), st.integers(0, 2**16))
def test_absorption_never_changes_the_solid_nor_grows_the_tree(terms, seed):
    tree = Intersection(CLIP, Union(*terms) if len(terms) > 1 else terms[0])
    out = absorb_clips(tree)
    assert node_count(out) <= node_count(tree)
    pts = np.random.default_rng(seed).uniform(-6.0, 6.0, (20_000, 3))
    assert np.array_equal(inside(tree, pts), inside(out, pts))


@pytest.mark.parametrize("clip_angle", [0.0, 0.7])
def test_a_rotated_clip_takes_boxes_and_cylinders_of_its_own_frame(clip_angle):
    clip = Leaf(_rotated_box(clip_angle, (2.0, 3.0, 1.0), (0.5, 0.0, 0.0)))
    frame = np.asarray(clip.primitive.axes) / np.array([2.0, 3.0, 1.0])[:, None]
    overhanging = Box(tuple(frame.T @ np.array([1.5, 0.0, 0.0]) + np.array([0.5, 0, 0])),
                      tuple(map(tuple, frame * np.array([1.0, 0.5, 2.0])[:, None])))
    rod = Cylinder(tuple(np.array([0.5, 0, 0]) + frame[0] * -0.8), tuple(frame[2]), 0.4)
    tree = Intersection(clip, Union(Leaf(overhanging), Leaf(rod)))
    out = absorb_clips(tree)
    assert node_count(out) == node_count(tree) - 2
    _same_everywhere(tree, out)


@pytest.mark.parametrize("normal, offset", [((1.0, 0.0, 0.0), 0.5), ((1.0, 0.0, 0.0), 3.5), ((0.0, -1.0, 0.0), 4.0),
                                            ((0.0, 0.0, -1.0), 0.25)])
def test_a_plane_of_the_frame_becomes_the_clip_cut_by_it(normal, offset):
    # Offsets inside the clip and beyond it (then the cut is the clip itself).
    tree = Intersection(CLIP, Union(Leaf(Plane(normal, offset)), Leaf(Ball((0.0, 0.0, 0.0), 0.5))))
    out = absorb_clips(tree)
    assert node_count(out) == node_count(tree) - 2
    _same_everywhere(tree, out)


def test_a_cuboid_minus_a_cuboid_that_leaves_a_cuboid_is_that_cuboid():
    block = Leaf(Box.from_bounds([0, 0, 0], [4, 2, 1]))
    end = Leaf(Box.from_bounds([3, -1, -1], [9, 3, 2]))  # spans y and z, reaches past x = 4
    hole = Leaf(CappedCone((1, 1, -1), (0, 0, 1), 3, 0.3, 0.3))
    tree = Difference(block, end, hole)
    out = absorb_clips(tree)
    assert node_count(out) == node_count(tree) - 2
    _same_everywhere(tree, out)
    kept = [
        Leaf(Box.from_bounds([1.5, -1, -1], [2.5, 3, 2])),  # a slot through the middle: two pieces
        Leaf(Box.from_bounds([3, 0.5, -1], [9, 3, 2])),  # spans only z
        Leaf(_rotated_box(0.3, (3.0, 3.0, 3.0), (6.0, 1.0, 0.5))),  # another frame
    ]
    for cutter in kept:
        tree = Difference(block, cutter)
        assert absorb_clips(tree) == tree, cutter
