"""Auxiliary planes: hidden planes are found at anchors and only when they cut impurity."""

from __future__ import annotations

import numpy as np
import pytest

from csgsynth.csg import Ball, Box, Leaf, inside, surfaces
from csgsynth.csg.mesh import to_trimesh
from csgsynth.csg.surfaces import Cylinder, Plane
from csgsynth.geometry.auxiliary import (
    anchor_planes,
    auxiliary_planes,
    distinct_planes,
    misclassified,
    slot_planes,
    surface_directions,
    surface_faces,
)
from csgsynth.geometry.cit import group_signs, sign_matrix


def _samples(tree, n=60000, seed=0, lo=-2.0, hi=3.5):
    points = np.random.default_rng(seed).uniform(lo, hi, (n, 3))
    return points, inside(tree, points)


@pytest.fixture(scope="module")
def ball_and_bar():
    """A bar whose face x = 0.5 is buried in a ball: that plane is on no mesh face."""
    ball = Leaf(Ball((0.0, 0.0, 0.0), 1.0, fragments=48))
    bar = Leaf(Box.from_bounds([0.5, -0.3, -0.3], [3.0, 0.3, 0.3]))
    tree = ball | bar
    visible = [s for s in surfaces(tree) if not (isinstance(s, Plane) and abs(s.normal[0]) > 0.99 and abs(abs(s.offset) - 0.5) < 1e-9)]
    return tree, to_trimesh(tree), visible


def test_a_hidden_plane_is_added_and_makes_the_cits_pure(ball_and_bar):
    tree, mesh, visible = ball_and_bar
    points, labels = _samples(tree)
    _, before, _ = group_signs(sign_matrix(visible, points))
    assert misclassified(before, labels) > 100  # the visible surfaces do not describe it
    aux = auxiliary_planes(visible, mesh, points=points, labels=labels, seed=0)
    assert 1 <= len(aux) <= 3
    # Only planes x = c split the bar's slab, and only with |c| < 1 (through the ball)
    # do they separate its two ends.
    assert all(abs(abs(p.normal[0]) - 1) < 1e-9 for p in aux)
    assert abs(aux[0].offset) < 1.0
    _, after, _ = group_signs(sign_matrix(list(visible) + list(aux), points))
    assert misclassified(after, labels) == 0


def test_no_plane_is_added_when_the_surfaces_already_describe_the_shape(ball_and_bar):
    tree, mesh, _ = ball_and_bar
    points, labels = _samples(tree, n=20000)
    assert auxiliary_planes(surfaces(tree), mesh, points=points, labels=labels) == ()


def test_anchor_candidates_include_bbox_and_sphere_centre_planes(ball_and_bar):
    tree, mesh, visible = ball_and_bar
    patches = surface_faces(visible, mesh, tol=1e-3)
    planes = distinct_planes(anchor_planes(visible, mesh, patches, angle_tol=1e-3), visible, angle_tol=1e-3, offset_tol=1e-6)
    lo, hi = mesh.bounds

    def has(normal, offset):
        return any(abs(abs(np.dot(p.normal, normal)) - 1) < 1e-9 and abs(abs(p.offset) - abs(offset)) < 1e-6 for p in planes)

    assert has((0, 1, 0), lo[1]) and has((0, 0, 1), hi[2])  # bounding box
    assert has((1, 0, 0), 0.0)  # through the sphere's centre
    # Detected planes are not repeated as candidates.
    assert not has((1, 0, 0), 3.0)


def test_surface_faces_finds_the_faces_of_each_surface(ball_and_bar):
    tree, mesh, visible = ball_and_bar
    patches = surface_faces(visible, mesh, tol=1e-6)
    area = np.asarray(mesh.area_faces)
    for surface, patch in zip(visible, patches):
        assert len(patch) > 0
        if isinstance(surface, Plane):
            # Every face on a bar plane lies on it exactly.
            verts = mesh.vertices[mesh.faces[patch]].reshape(-1, 3)
            np.testing.assert_allclose(surface.f(verts), 0, atol=1e-9)
    # The end cap x = 3 of the bar is a 0.6 x 0.6 square.
    cap = next(p for s, p in zip(visible, patches) if isinstance(s, Plane) and abs(s.offset - 3) < 1e-9)
    assert abs(area[cap].sum() - 0.36) < 1e-9


def test_surface_directions_merge_parallel_normals():
    planes = [Plane((1, 0, 0), 1), Plane((-1, 0, 0), 2), Plane((1, 1e-6, 0), 3), Plane((0, 1, 1), 0)]
    dirs = surface_directions(planes, 1e-3)
    assert len(dirs) == 2


def test_support_offsets_find_the_faces_of_a_noisy_box():
    from csgsynth.geometry.auxiliary import support_offsets

    box = trimesh_box = __import__("trimesh").creation.box(extents=(4.0, 2.0, 1.0))
    fine = trimesh_box.subdivide().subdivide().subdivide()
    noisy = fine.copy()
    noisy.vertices = fine.vertices + np.random.default_rng(0).normal(0, 0.01, fine.vertices.shape)
    offsets = support_offsets(noisy, np.array([1.0, 0.0, 0.0]), angle=np.radians(20))
    # Both x faces, within a few noise widths, and nothing in between (no x-facing area there).
    assert min(abs(o + 2.0) for o in offsets) < 0.05 and min(abs(o - 2.0) for o in offsets) < 0.05
    assert all(abs(abs(o) - 2.0) < 0.1 for o in offsets)
    assert box.faces.shape == (12, 3)


def _corner_case(n=4000, seed=0):
    """One group whose inside is the corner x < 0.5, y < 0.5: a single plane x = 0.5 (or
    y = 0.5) leaves as many samples misclassified as before (a quarter either way); only
    the two together split the corner off."""
    points = np.random.default_rng(seed).uniform(0.0, 1.0, (n, 3))
    labels = (points[:, 0] < 0.5) & (points[:, 1] < 0.5)
    candidates = [Plane((1.0, 0.0, 0.0), 0.5), Plane((0.0, 1.0, 0.0), 0.5), Plane((1.0, 0.0, 0.0), 0.3),
                  Plane((0.0, 1.0, 0.0), 0.8), Plane((0.0, 0.0, 1.0), 0.5), Plane((1.0, 0.0, 0.0), 0.7)]
    return candidates, np.zeros(n, dtype=int), points, labels


def test_two_planes_that_only_help_together_are_added_as_a_pair():
    from csgsynth.geometry.auxiliary import select_by_impurity

    candidates, groups, points, labels = _corner_case()
    kwargs = dict(max_planes=8, min_gain=4, max_memory=1 << 24, seed=0, uniform=np.ones(len(points), dtype=bool))
    # Singles gain nothing here (brute force over the candidates) ...
    before = misclassified(groups, labels)
    signs = sign_matrix(candidates, points)
    singles = [before - misclassified(group_signs(np.c_[groups, signs[:, [i]]])[1], labels) for i in range(len(candidates))]
    assert max(singles) < 4
    assert select_by_impurity(candidates, groups, points, labels, pair_pool=0, **kwargs) == []
    # A pair must also correct pair_min_volume of the solid (here all of its 25% share
    # of the box is misclassified before: correcting it is 100% of the solid's volume).
    assert select_by_impurity(candidates, groups, points, labels, pair_min_volume=1.01, **kwargs) == []
    assert select_by_impurity(candidates, groups, points, labels, pair_min_volume=0.99, **kwargs)[:2] in ([0, 1], [1, 0])
    # ... and the pair found is the best of all pairs (brute force), leaving no sample misclassified.
    chosen = select_by_impurity(candidates, groups, points, labels, **kwargs)
    assert sorted(chosen[:2]) == [0, 1]
    best = min(misclassified(group_signs(signs[:, [i, j]])[1], labels)
               for i in range(len(candidates)) for j in range(i + 1, len(candidates)))
    assert best == 0 == misclassified(group_signs(signs[:, chosen])[1], labels)


def _slot(y_faces: bool = True):
    """The surfaces of a stadium slot along y: cylinders of radius 1 about (0, +-2), its
    sides x = +-1 tangent to both, the bottom z = 0 and (optionally) end faces y = +-5."""
    out = [Cylinder((0.0, 2.0, 0.0), (0.0, 0.0, 1.0), 1.0), Cylinder((0.0, -2.0, 0.0), (0.0, 0.0, 1.0), 1.0),
           Plane((1.0, 0.0, 0.0), 1.0), Plane((-1.0, 0.0, 0.0), 1.0), Plane((0.0, 0.0, -1.0), 0.0)]
    if y_faces:
        out += [Plane((0.0, 1.0, 0.0), 5.0), Plane((0.0, -1.0, 0.0), 5.0)]
    return out


def test_slot_planes_end_the_straight_part_of_a_slot_at_the_cylinder_axes():
    planes = slot_planes(_slot(), tol=1e-6)
    # One plane through each axis, perpendicular to the tangent sides: y = 2 and y = -2.
    assert len(planes) == 2
    for plane, y in zip(planes, (2.0, -2.0)):
        assert np.allclose(np.abs(plane.normal), [0.0, 1.0, 0.0])
        assert np.isclose(plane.offset * plane.normal[1], y)


def test_slot_planes_need_a_tangent_plane_parallel_to_the_axis():
    moved = _slot()
    moved[2:4] = [Plane((1.0, 0.0, 0.0), 1.3), Plane((-1.0, 0.0, 0.0), 0.7)]  # cut the cylinders, not tangent
    assert slot_planes(moved, tol=1e-3) == []
    tilted = _slot()
    tilted[2:4] = [Plane((np.sqrt(0.5), 0.0, np.sqrt(0.5)), 1.0), Plane((-np.sqrt(0.5), 0.0, np.sqrt(0.5)), 1.0)]
    assert slot_planes(tilted, tol=1e-3) == []  # tangent, but not parallel to the axis
    # Within the tolerance the sides still count as tangent.
    near = _slot()
    near[2] = Plane((1.0, 0.0, 0.0), 1.0005)
    assert len(slot_planes(near, tol=1e-3)) == 2


def test_slot_planes_only_in_directions_the_part_has_faces_in_and_never_twice():
    assert slot_planes(_slot(y_faces=False), tol=1e-6) == []  # no face has a normal along y
    existing = _slot() + [Plane((0.0, -1.0, 0.0), 2.0)]  # y = -2 is already a surface
    planes = slot_planes(existing, tol=1e-6)
    assert len(planes) == 1 and np.isclose(planes[0].offset * planes[0].normal[1], 2.0)
