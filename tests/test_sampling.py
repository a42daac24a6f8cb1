"""Surface and volume sampling: on the surface, outward normals, density, seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from csgsynth.errors import InputError
from csgsynth.geometry.sampling import (bbox_diagonal, facet_allowance, fitted_normals,
                                        sample_surface, sample_volume)
from detect_meshes import box, capped_cylinder


def test_box_samples_lie_on_the_boundary_with_outward_normals():
    mesh = box((2.0, 3.0, 4.0))
    s = sample_surface(mesh, spacing=0.02, seed=1)
    half = np.array([1.0, 1.5, 2.0])
    scaled = np.abs(s.points) / half
    assert np.allclose(scaled.max(axis=1), 1.0, atol=1e-9)
    assert np.all(scaled <= 1.0 + 1e-9)
    # On a box the outward normal is the axis of the face the point is on.
    axis = np.argmax(scaled, axis=1)
    expected = np.zeros_like(s.points)
    expected[np.arange(len(axis)), axis] = np.sign(s.points[np.arange(len(axis)), axis])
    assert np.allclose(s.normals, expected)
    assert np.all((s.faces >= 0) & (s.faces < len(mesh.faces)))
    assert np.allclose(s.normals, mesh.face_normals[s.faces])


def test_count_and_area_weighting_follow_the_spacing():
    mesh = box((1.0, 2.0, 8.0))
    spacing = 0.01
    s = sample_surface(mesh, spacing=spacing, seed=3)
    assert len(s) == math.ceil(mesh.area / (spacing * bbox_diagonal(mesh)) ** 2)
    # Each of the 6 faces receives samples in proportion to its area.
    axis = np.argmax(np.abs(s.normals), axis=1)
    counts = np.bincount(axis, minlength=3) / len(s)
    areas = np.array([2 * 2.0 * 8.0, 2 * 1.0 * 8.0, 2 * 1.0 * 2.0]) / mesh.area
    assert np.allclose(counts, areas, atol=4 / math.sqrt(len(s)))


def test_samples_are_seeded():
    mesh = capped_cylinder(segments=24)
    a = sample_surface(mesh, spacing=0.03, seed=7)
    b = sample_surface(mesh, spacing=0.03, seed=7)
    c = sample_surface(mesh, spacing=0.03, seed=8)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.faces, b.faces)
    assert not np.array_equal(a.points, c.points)


@pytest.mark.parametrize("spacing", [0.0, -1.0, 0.5])
def test_bad_spacing_is_an_input_error(spacing):
    with pytest.raises(InputError, match="spacing"):
        sample_surface(box(), spacing=spacing, seed=0)


def test_volume_samples_are_uniform_and_seeded():
    bbox = np.array([[-1.0, 0.0, 2.0], [3.0, 1.0, 2.5]])
    pts = sample_volume(bbox, 5000, seed=4)
    assert pts.shape == (5000, 3)
    assert np.all(pts >= bbox[0]) and np.all(pts <= bbox[1])
    assert np.array_equal(pts, sample_volume(bbox, 5000, seed=4))
    # Stratified: every octant of the box holds close to an eighth of the samples.
    octant = ((pts - bbox[0]) / (bbox[1] - bbox[0]) >= 0.5) @ np.array([1, 2, 4])
    assert np.all(np.abs(np.bincount(octant, minlength=8) / 5000 - 0.125) < 0.02)
    with pytest.raises(InputError, match="extent"):
        sample_volume(np.array([[0, 0, 0], [1, 0, 1]]), 10, seed=0)


def test_facet_allowance_is_half_the_polygon_angle():
    mesh = capped_cylinder(segments=12)
    allowance = facet_allowance(mesh, math.radians(16))
    side = np.abs(mesh.face_normals[:, 2]) < 0.5
    # A 12-gon turns by 30 degrees per facet: 30 / sqrt(2) capped at the 16 degree limit.
    assert np.allclose(allowance[side], math.radians(16.0), atol=1e-6)
    allowance = facet_allowance(capped_cylinder(segments=30), math.radians(16))
    side = np.abs(capped_cylinder(segments=30).face_normals[:, 2]) < 0.5
    assert np.allclose(allowance[side], math.radians(12.0 / math.sqrt(2)), atol=1e-6)
    assert np.allclose(allowance[~side], 0.0, atol=1e-6)  # caps meet the side at 90 degrees
    assert np.allclose(facet_allowance(box(), math.radians(16)), 0.0, atol=1e-6)
    # An octagon (22.5 degrees per facet) is beyond a 16 degree limit: no allowance.
    assert np.allclose(facet_allowance(capped_cylinder(segments=8), math.radians(16)), 0.0, atol=1e-6)


def test_fitted_normals_recover_a_noisy_plane():
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-1, 1, 4000), rng.uniform(-1, 1, 4000), rng.normal(0, 0.005, 4000)])
    noisy = rng.normal(size=(4000, 3)) * 0.5 + np.array([0, 0, 1.0])
    noisy /= np.linalg.norm(noisy, axis=1, keepdims=True)
    fit = fitted_normals(pts, pts, noisy, neighbours=64)
    assert np.median(fit[:, 2]) > 0.99
