"""Metrics against closed-form answers and against each other (exact vs Monte Carlo)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from csgsynth.csg.evaluate import node_count as evaluate_node_count
from csgsynth.csg.mesh import to_trimesh, volume
from csgsynth.csg.solids import Ball, Box, CappedCone
from csgsynth.csg.tree import Leaf
from csgsynth.errors import InputError
from csgsynth.metrics import (
    Estimate,
    as_manifold,
    hausdorff_rel,
    mc_rel_volume_error,
    mc_volume,
    mesh_contains,
    node_count,
    rel_volume_error,
)

CUBE = Leaf(Box.cube(2, center=True))
SHIFTED = Leaf(Box.from_bounds((-0.5, -1, -1), (1.5, 1, 1)))  # overlaps CUBE in 3/4 of it
BALL = Leaf(Ball((1, 0, 0), 1.0, fragments=32))


def test_node_count_is_the_evaluate_one():
    assert node_count is evaluate_node_count


def test_rel_volume_error_closed_forms():
    assert rel_volume_error(CUBE, CUBE) == 0.0
    # xor of two unit-offset cubes: 2 slabs of 0.5 * 2 * 2, over the cube's 8.
    assert rel_volume_error(SHIFTED, CUBE) == pytest.approx(4.0 / 8.0, rel=1e-12)
    far = Leaf(Box.from_bounds((5, 5, 5), (6, 6, 7)))
    assert rel_volume_error(far, CUBE) == pytest.approx((2.0 + 8.0) / 8.0, rel=1e-12)
    # Trees, meshes and manifolds are interchangeable.
    assert rel_volume_error(to_trimesh(SHIFTED), as_manifold(CUBE)) == pytest.approx(0.5, rel=1e-12)


def test_rel_volume_error_needs_a_reference_with_volume():
    from csgsynth.csg.tree import EMPTY

    with pytest.raises(InputError):
        rel_volume_error(CUBE, EMPTY)


def test_hausdorff_of_offset_cubes():
    # The farthest point of either surface from the other is a face 0.5 away. Distances
    # are to the other surface's samples, so the estimate is high by up to a few sample
    # spacings (about sqrt(area / n) = 0.025 here).
    diagonal = math.sqrt(4 + 4 + 4)
    d = hausdorff_rel(SHIFTED, CUBE, n=40000, seed=1)
    assert 0.5 / diagonal <= d < 0.6 / diagonal
    assert hausdorff_rel(CUBE, CUBE, n=40000, seed=2) < 0.1 / diagonal


@pytest.mark.parametrize("seed", [0, 1])
def test_mc_volume_agrees_with_the_exact_volume(seed):
    tree = CUBE | BALL
    estimate = mc_volume(tree, 200_000, seed)
    assert isinstance(estimate, Estimate) and estimate.stderr > 0
    # The analytic inside sees the round ball, the mesh an inscribed 32-gon sphere.
    exact = volume(tree, min_fragments=512)
    assert abs(estimate.value - exact) < 4 * estimate.stderr
    assert mc_volume(tree, 1000, seed) == mc_volume(tree, 1000, seed)


def test_mc_rel_volume_error_agrees_with_the_exact_one():
    mesh_b = to_trimesh(CUBE)
    exact = rel_volume_error(SHIFTED | BALL, CUBE, min_fragments=256)
    for a in (SHIFTED | BALL, to_trimesh(SHIFTED | BALL, min_fragments=256)):
        estimate = mc_rel_volume_error(a, mesh_b, 100_000, 5)
        assert abs(estimate.value - exact) < 4 * estimate.stderr + 1e-3


def test_mesh_contains_matches_inside_for_a_box():
    rng = np.random.default_rng(4)
    points = rng.uniform(-2, 2, size=(20000, 3))
    # Keep away from the faces, where float rounding may go either way.
    points = points[np.all(np.abs(np.abs(points) - 1) > 1e-6, axis=1)]
    expected = np.all(np.abs(points) <= 1, axis=1)
    assert np.array_equal(mesh_contains(to_trimesh(CUBE), points), expected)
    rotated = Leaf(CappedCone((0, 0, 0), (1, 1, 0), 3.0, 1.0, 1.0, fragments=8))
    cyl_points = rng.uniform(-1, 3, size=(20000, 3))
    from csgsynth.csg.evaluate import inside

    mesh = to_trimesh(rotated, min_fragments=1024)
    agree = mesh_contains(mesh, cyl_points) == inside(rotated, cyl_points)
    assert agree.mean() > 0.999


def test_bad_arguments_are_input_errors():
    with pytest.raises(InputError):
        mc_volume(CUBE, 0, 0)
    with pytest.raises(InputError):
        as_manifold("not a solid")


def test_triangle_soup_input_is_merged():
    import trimesh

    mesh = to_trimesh(SHIFTED)
    soup = trimesh.Trimesh(mesh.triangles.reshape(-1, 3), np.arange(3 * len(mesh.faces)).reshape(-1, 3), process=False)
    assert rel_volume_error(soup, CUBE) == pytest.approx(0.5, rel=1e-12)
    open_box = trimesh.Trimesh(mesh.vertices, mesh.faces[:-1], process=False)
    with pytest.raises(InputError, match="not a closed"):
        rel_volume_error(open_box, CUBE)
