"""Surfaces: implicit functions are signed distances, projections land on the surface,
transforms act as the geometry says."""

import math

import numpy as np
import pytest

from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus, evaluate_surfaces, surface_from_params
from csgsynth.errors import InputError

RNG_SEED = 7


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


SURFACES = [
    Plane((1, 2, -2), 3.0),
    Sphere((0.5, -1, 2), 1.5),
    Cylinder((1, 1, 0), (0, 1, 1), 0.75),
    Cone((0, 0, -1), (0.2, 0.1, 1), 0.4),
    Torus((0.3, 0.2, -0.1), (1, 0, 1), 2.0, 0.5),
]


@pytest.mark.parametrize("surface", SURFACES, ids=lambda s: s.kind)
def test_projection_lies_on_surface_and_f_is_the_distance(surface):
    rng = np.random.default_rng(RNG_SEED)
    points = rng.uniform(-3, 3, (2000, 3))
    projected = surface.project(points)
    np.testing.assert_allclose(surface.f(projected), 0.0, atol=1e-9)
    if surface.kind == "cone":
        # f is the distance to the lateral surface where the closest point is not the apex.
        keep = np.linalg.norm(projected - np.asarray(surface.apex), axis=1) > 1e-6
        points, projected = points[keep], projected[keep]
    dist = np.linalg.norm(points - projected, axis=1)
    np.testing.assert_allclose(np.abs(surface.f(points)), dist, atol=1e-9)


def test_cone_is_single_nappe_and_matches_radius():
    cone = Cone((0, 0, 0), (0, 0, 1), math.atan(0.5))
    assert cone.inside(np.array([[0.0, 0.0, 1.0], [0.49, 0.0, 1.0]])).all()
    assert not cone.inside(np.array([[0.51, 0.0, 1.0], [0.0, 0.0, -1.0], [0.1, 0.0, -1.0]])).any()
    assert cone.radius_at(2.0) == pytest.approx(1.0)


@pytest.mark.parametrize("surface", SURFACES, ids=lambda s: s.kind)
def test_similarity_transform_scales_the_distance(surface):
    rng = np.random.default_rng(RNG_SEED)
    scale = 1.7
    m = np.eye(4)
    m[:3, :3] = scale * _random_rotation(rng)
    m[:3, 3] = rng.normal(size=3)
    moved = surface.transformed(m)
    points = rng.uniform(-3, 3, (500, 3))
    images = points @ m[:3, :3].T + m[:3, 3]
    if surface.kind == "cone":
        # The cone's f is not a distance near the apex; compare signs there.
        np.testing.assert_array_equal(moved.f(images) <= 0, surface.f(points) <= 0)
    else:
        np.testing.assert_allclose(moved.f(images), scale * surface.f(points), atol=1e-9)


def test_plane_accepts_any_affine_map_and_keeps_the_halfspace():
    rng = np.random.default_rng(1)
    plane = Plane((0.3, -0.4, 0.87), 0.2)
    m = np.eye(4)
    m[:3, :3] = rng.normal(size=(3, 3))
    m[:3, 3] = rng.normal(size=3)
    moved = plane.transformed(m)
    points = rng.uniform(-2, 2, (1000, 3))
    images = points @ m[:3, :3].T + m[:3, 3]
    np.testing.assert_array_equal(moved.inside(images), plane.inside(points))


def test_round_surfaces_reject_non_uniform_scale():
    m = np.diag([2.0, 1.0, 1.0, 1.0])
    with pytest.raises(InputError, match="non-uniform scale"):
        Cylinder((0, 0, 0), (0, 0, 1), 1.0).transformed(m)


def test_canonical_forms_make_equal_surfaces_equal():
    assert Cylinder((0, 0, 5), (0, 0, 1), 1.0) == Cylinder((0, 0, -2), (0, 0, -1), 1.0)
    assert Plane((0, 0, 2), 4.0) == Plane((0, 0, 1), 2.0)
    assert hash(Torus((0, 0, 0), (0, 0, -1), 2, 1)) == hash(Torus((0, 0, 0), (0, 0, 1), 2, 1))


@pytest.mark.parametrize("bad", [
    lambda: Plane((0, 0, 0), 1.0),
    lambda: Sphere((0, 0, float("nan")), 1.0),
    lambda: Sphere((0, 0, 0), -1.0),
    lambda: Cone((0, 0, 0), (0, 0, 1), 2.0),
    lambda: Cylinder((0, 0, 0), (0, 0, 1), float("inf")),
])
def test_invalid_parameters_raise_input_error(bad):
    with pytest.raises(InputError):
        bad()


def test_params_round_trip_and_batch_evaluation():
    rng = np.random.default_rng(3)
    points = rng.uniform(-3, 3, (300, 3))
    values = evaluate_surfaces(SURFACES, points)
    for j, surface in enumerate(SURFACES):
        again = surface_from_params(surface.kind, surface.params())
        assert again == surface
        np.testing.assert_allclose(values[:, j], surface.f(points))
    with pytest.raises(InputError, match="unknown surface kind"):
        surface_from_params("paraboloid", {})
