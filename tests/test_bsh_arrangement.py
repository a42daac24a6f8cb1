"""Voxel arrangement and patch graph: cells, patch areas, connectivity."""

import math

import numpy as np
import pytest

from csgsynth.bsh.arrangement import build_arrangement, grid_for_box
from csgsynth.bsh.patches import build_patches, components
from csgsynth.csg.surfaces import Cylinder, Plane, Sphere
from csgsynth.errors import InputError


def test_two_crossing_planes_make_four_cells_with_distinct_signs():
    grid = grid_for_box([[-1, -1, -1], [1, 1, 1]], resolution=20)
    arr = build_arrangement([Plane((1, 0, 0), 0.1), Plane((0, 1, 0), -0.2)], grid)
    assert arr.n_cells == 4
    assert len({tuple(row) for row in arr.cell_signs}) == 4
    # every voxel's own sign vector is its cell's
    centers = grid.centers()
    signs = np.stack([centers[:, 0] <= 0.1, centers[:, 1] <= -0.2], axis=1)
    assert np.array_equal(arr.cell_signs[arr.voxel_cell], signs)


def test_a_slab_thinner_than_a_voxel_is_exact_on_axis_aligned_planes():
    # Planes x <= 0.1 and x >= 0.1 + 0.4 voxel: the slab between them holds no voxel
    # centre of the uniform grid, but axis-aligned planes get voxel edges of their own.
    box = [[-1, -1, -1], [1, 1, 1]]
    spacing = grid_for_box(box, resolution=20).spacing
    planes = [Plane((1, 0, 0), 0.1), Plane((-1, 0, 0), -(0.1 + 0.4 * spacing))]
    uniform = build_arrangement(planes, grid_for_box(box, resolution=20))
    fitted_grid = grid_for_box(box, resolution=20, surfaces=planes)
    fitted = build_arrangement(planes, fitted_grid)
    slab = (False, False)  # outside x <= 0.1 and outside x >= 0.1 + 0.4 voxel
    assert slab not in {tuple(r) for r in uniform.cell_signs}
    assert slab in {tuple(r) for r in fitted.cell_signs}
    assert fitted.n_cells == 3
    # every voxel's sign vector is that of its centre; no voxel straddles a plane
    x = fitted_grid.centers()[:, 0]
    assert np.array_equal(fitted.cell_signs[fitted.voxel_cell], np.stack([x <= 0.1, x >= 0.1 + 0.4 * spacing], axis=1))
    edges = fitted_grid.edges[0]
    assert np.isclose(edges, 0.1, rtol=0, atol=1e-12).any()
    assert np.isclose(edges, 0.1 + 0.4 * spacing, rtol=0, atol=1e-12).any()
    assert np.diff(edges).max() <= spacing * (1 + 1e-9)
    # faces tile the grid's cross-section exactly: the x = 0.1 plane's faces sum to 2 x 2
    # plus the padding
    dom = fitted_grid.domain()
    on_plane = np.isclose(fitted.face_centers()[:, 0], 0.1, rtol=0, atol=1e-12)
    assert np.isclose(fitted.face_areas()[on_plane].sum(), np.prod(dom[1, 1:] - dom[0, 1:]))


def test_knots_closer_than_the_minimum_gap_are_skipped():
    from csgsynth.bsh.arrangement import MIN_KNOT_GAP

    box = [[-1, -1, -1], [1, 1, 1]]
    spacing = grid_for_box(box, resolution=20).spacing
    near = 0.2 + 0.5 * MIN_KNOT_GAP * spacing
    grid = grid_for_box(box, resolution=20, knots=[[0.2, near, 0.5], [], []])
    edges = grid.edges[0]
    assert np.isclose(edges, 0.2, atol=1e-12).any() and np.isclose(edges, 0.5, atol=1e-12).any()
    assert not np.isclose(edges, near, atol=1e-12).any()
    assert grid.knots[0] == (0.2, near, 0.5)  # kept as given: a reader applies the same rule


def test_same_sign_vector_in_two_components_gives_two_cells():
    # inside a cylinder along x and outside a ball at its middle: two pieces, x < -1 and x > 1
    grid = grid_for_box([[-3, -1.5, -1.5], [3, 1.5, 1.5]], resolution=48)
    arr = build_arrangement([Sphere((0, 0, 0), 1.0), Cylinder((0, 0, 0), (1, 0, 0), 0.5)], grid)
    pieces = [c for c in range(arr.n_cells) if not arr.cell_signs[c, 0] and arr.cell_signs[c, 1]]
    assert len(pieces) == 2
    centers = grid.centers()
    sides = {int(np.sign(centers[arr.voxel_cell == c, 0].mean())) for c in pieces}
    assert sides == {-1, 1}


@pytest.mark.parametrize("resolution", [48, 64])
def test_sphere_area_is_normal_corrected(resolution):
    r = 1.0
    grid = grid_for_box([[-1.2] * 3, [1.2] * 3], resolution=resolution)
    arr = build_arrangement([Sphere((0, 0, 0), r)], grid)
    graph = build_patches(arr, [0], [1])
    exact = 4 * math.pi * r * r
    corrected = graph.area.sum()
    raw = arr.face_areas().sum()  # plain staircase face area
    assert abs(corrected - exact) / exact < 0.03
    assert raw / exact > 1.3  # what the correction is for (about 3/2 for a sphere)


def test_circle_length_in_2d():
    grid = grid_for_box([[-1.5, -1.5, 0], [1.5, 1.5, 0]], resolution=64, dims=2)
    arr = build_arrangement([Cylinder((0.1, 0.0, 0.0), (0, 0, 1), 1.0)], grid)
    graph = build_patches(arr, [0], [-1])
    assert abs(graph.area.sum() - 2 * math.pi) / (2 * math.pi) < 0.03


def test_2d_rejects_non_planar_surfaces():
    grid = grid_for_box([[-1, -1, 0], [1, 1, 0]], resolution=16, dims=2)
    with pytest.raises(InputError, match="not a 2D curve"):
        build_arrangement([Sphere((0, 0, 0), 0.5)], grid)


def test_square_boundary_is_one_component_per_side():
    grid = grid_for_box([[-1.2, -1.2, 0], [1.2, 1.2, 0]], resolution=40, dims=2)
    planes = [Plane((1, 0, 0), 1), Plane((-1, 0, 0), 1), Plane((0, 1, 0), 1), Plane((0, -1, 0), 1)]
    arr = build_arrangement(planes, grid)
    graph = build_patches(arr, [0, 1, 2, 3], [1, 1, 1, 1])
    square = np.all(arr.cell_signs, axis=1)
    on_b = square[graph.inner] & ~square[graph.outer]
    comp, n = components(graph, on_b)
    assert n == 4
    assert abs(graph.area[on_b].sum() - 8.0) < 1e-9  # axis-aligned: the staircase is exact


def test_unique_pairs_matches_numpy_unique_rows():
    from csgsynth.bsh.patches import _unique_pairs

    rng = np.random.default_rng(3)
    for _ in range(100):
        pairs = rng.integers(0, int(rng.integers(1, 400)), size=(int(rng.integers(0, 200)), 2))
        assert np.array_equal(_unique_pairs(pairs), np.unique(pairs, axis=0).reshape(-1, 2))
