"""Direction regularization: near-parallel surfaces become exactly parallel, and the
solid candidates built from them are bounded by the problem's own surfaces."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from csgsynth.csg.evaluate import inside
from csgsynth.csg.surfaces import Cylinder, Plane
from csgsynth.csg.tree import Leaf
from csgsynth.geometry.auxiliary import surface_faces
from csgsynth.geometry.cit import sign_matrix
from csgsynth.geometry.regularize import direction_clusters, regularize
from csgsynth.geometry.solids import solid_candidates

TOL = math.radians(0.5)


def _tilt(v, rng, angle):
    """``v`` rotated by ``angle`` radians about a random perpendicular axis."""
    v = np.asarray(v, float)
    w = np.cross(v, rng.normal(size=3))
    w /= np.linalg.norm(w)
    return math.cos(angle) * v + math.sin(angle) * w


def _noisy_box_planes(rng, angle=2e-4, shift=1e-4):
    """The six planes of the box [-1, 1] x [-2, 2] x [-0.5, 0.5], each slightly skewed."""
    half = np.array([1.0, 2.0, 0.5])
    planes = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            planes.append(Plane(tuple(_tilt(n, rng, angle)), half[axis] + rng.uniform(-shift, shift)))
    return planes


@pytest.fixture
def box_mesh():
    return trimesh.creation.box(extents=(2.0, 4.0, 1.0))


@pytest.mark.parametrize("seed", range(5))
def test_skewed_box_planes_become_exactly_parallel_and_stay_in_place(box_mesh, seed):
    rng = np.random.default_rng(seed)
    planes = _noisy_box_planes(rng)
    patches = surface_faces(planes, box_mesh, tol=1e-2)
    assert all(len(p) for p in patches)
    out = regularize(planes, box_mesh, patches, angle_tol=TOL)
    assert len(out) == len(planes)
    for i in range(0, 6, 2):
        a, b = np.asarray(out[i].normal), np.asarray(out[i + 1].normal)
        assert np.array_equal(a, -b)  # exactly anti-parallel
        assert np.count_nonzero(a) == 1  # snapped to the coordinate axis
    # Every plane passes through its face patch (the box's true faces).
    for plane, patch in zip(out, patches):
        centers = np.asarray(box_mesh.triangles_center)[patch]
        assert np.max(np.abs(plane.f(centers))) < 1e-9


def test_directions_farther_apart_than_the_tolerance_stay_apart():
    a = np.array([1.0, 0.0, 0.0])
    b = np.array([math.cos(2 * TOL), math.sin(2 * TOL), 0.0])
    labels, means = direction_clusters([a, b], np.array([1.0, 1.0]), TOL)
    assert labels[0] != labels[1]
    assert np.allclose(means[labels[1]], b)


def test_exact_input_is_unchanged(box_mesh):
    planes = []
    for axis, half in enumerate((1.0, 2.0, 0.5)):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            planes.append(Plane(tuple(n), half))
    patches = surface_faces(planes, box_mesh, tol=1e-6)
    assert regularize(planes, box_mesh, patches, angle_tol=TOL) == tuple(planes)


@pytest.mark.parametrize("seed", range(3))
def test_candidates_from_regularized_surfaces_have_no_slivers(seed):
    """A cuboid and a capped cylinder built from the regularized surfaces are constant
    on every cell of the surfaces' arrangement: each solid's value equals the
    intersection of its halfspaces' sign columns at 200k random points."""
    rng = np.random.default_rng(seed)
    mesh = trimesh.creation.box(extents=(2.0, 4.0, 1.0)).union(
        trimesh.creation.cylinder(radius=0.4, height=2.0, sections=128))
    planes = _noisy_box_planes(rng)
    caps = [Plane(tuple(_tilt([0, 0, 1], rng, 3e-4)), 1.0), Plane(tuple(_tilt([0, 0, -1], rng, 3e-4)), 1.0)]
    cyl = Cylinder((1e-4, -1e-4, 0.0), tuple(_tilt([0, 0, 1], rng, 3e-4)), 0.4)
    # The box's top and bottom are inside the cylinder where it passes; fine for patches.
    surfaces = planes + caps + [cyl]
    patches = surface_faces(surfaces, mesh, tol=1e-2)
    out = regularize(surfaces, mesh, patches, angle_tol=TOL)
    solids = solid_candidates(out, mesh, patches=patches, angle_tol=TOL, tol=1e-2)
    assert any(s.kind == "capped_cone" for s in solids) and any(s.kind == "box" for s in solids)
    points = rng.uniform(-2.5, 2.5, (200_000, 3))
    signs = sign_matrix(out, points)
    for solid in solids:
        cells = np.ones(len(points), bool)
        for h in solid.halfspaces():
            # the problem surface this halfspace lies on (same direction, same offset)
            match = [j for j, s in enumerate(out) if _same(s, h)]
            assert match, f"{solid.kind}: halfspace {h} is not a problem surface"
            cells &= signs[:, match[0]]
        assert np.array_equal(inside(Leaf(solid), points), cells)


def _same(a, b) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, Plane):
        return np.allclose(a.normal, b.normal, atol=1e-12) and abs(a.offset - b.offset) < 1e-12
    return (np.allclose(a.axis, b.axis, atol=1e-12) and abs(a.radius - b.radius) < 1e-12
            and np.allclose(np.cross(np.subtract(a.point, b.point), a.axis), 0, atol=1e-12))
