"""Inside/outside labels of points against closed meshes: rays, winding numbers, oracles."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from csgsynth.csg import Ball, Box, Leaf, inside
from csgsynth.csg.mesh import to_trimesh
from csgsynth.errors import InputError
from csgsynth.geometry.labels import has_embree, label_points, ray_parity, winding_numbers


def _away_from_boundary(tree, points, margin):
    """Points whose label is the same at distance ``margin`` in every axis direction."""
    base = inside(tree, points)
    keep = np.ones(len(points), dtype=bool)
    for axis in range(3):
        for sign in (-1, 1):
            shifted = points.copy()
            shifted[:, axis] += sign * margin
            keep &= inside(tree, shifted) == base
    return keep


@pytest.fixture(scope="module")
def hollow():
    """A box with a spherical cavity that pierces one face: cavity walls test parity."""
    tree = Leaf(Box.from_bounds([-1, -1, -1], [1, 1, 1])) - Leaf(Ball((0.3, 0.0, 0.6), 0.7, fragments=48))
    return tree, to_trimesh(tree)


@pytest.mark.parametrize("method", ["rays", "winding"])
def test_labels_match_the_analytic_solid(hollow, method):
    if method == "rays" and not has_embree():
        pytest.skip("embreex not installed")
    tree, mesh = hollow
    rng = np.random.default_rng(3)
    points = rng.uniform(-1.3, 1.3, (20000, 3))
    # The 48-gon sphere deviates from the true one by < 0.7 (1 - cos(pi/48)) ~ 0.0015.
    keep = _away_from_boundary(tree, points, 0.01)
    labels = label_points(mesh, points, method=method)
    np.testing.assert_array_equal(labels[keep], inside(tree, points[keep]))


def test_winding_number_is_one_inside_and_zero_outside(hollow):
    tree, mesh = hollow
    points = np.array([[-0.8, -0.8, -0.8], [2.0, 0.0, 0.0], [0.3, 0.0, 0.6], [0.9, 0.9, -0.9]])
    w = winding_numbers(mesh, points, chunk=3)  # chunking splits the query
    np.testing.assert_allclose(w, [1.0, 0.0, 0.0, 1.0], atol=0.01)  # fast (Barnes-Hut) approximation


def test_rays_through_a_vertex_fall_back_to_the_winding_number():
    mesh = trimesh.creation.box(extents=(2, 2, 2))
    from csgsynth.geometry.labels import RAY_DIRECTION

    # Points whose ray goes exactly through a box corner: parity may be wrong there.
    corner = np.array([1.0, 1.0, 1.0])
    points = corner - np.outer([0.5, 1.0, 1.5], RAY_DIRECTION)
    points = points[np.all(np.abs(points) < 1, axis=1)]
    assert len(points) > 0
    if has_embree():
        ray_parity(mesh, points)  # must not fail, whatever it says
    np.testing.assert_array_equal(label_points(mesh, points), np.ones(len(points), bool))


def test_bad_points_are_refused(hollow):
    _, mesh = hollow
    with pytest.raises(InputError, match="shape"):
        label_points(mesh, np.zeros((4, 2)))
    with pytest.raises(InputError, match="method"):
        label_points(mesh, np.zeros((4, 3)), method="contains")
