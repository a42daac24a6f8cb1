"""Minimal-set fits, residuals, refits and the RANSAC search on analytic samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus
from csgsynth.geometry.ransac import SampleGraph, _plausible, inlier_mask, ransac
from csgsynth.geometry.ransac_fit import FITS, MIN_HALF_ANGLE, MINIMAL_POINTS, refit, residuals, to_surface
from csgsynth.geometry.selection import same_surface
from csgsynth.geometry.tolerances import Tolerances


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _frame(axis):
    e1 = _unit(np.cross(axis, [0.3, 0.5, 0.7]))
    return e1, np.cross(axis, e1)


def random_surface(kind, rng):
    axis = _unit(rng.normal(size=3))
    center = rng.uniform(-2, 2, size=3)
    if kind == "plane":
        return Plane(tuple(axis), float(rng.uniform(-2, 2)))
    if kind == "sphere":
        return Sphere(tuple(center), float(rng.uniform(0.5, 3)))
    if kind == "cylinder":
        return Cylinder(tuple(center), tuple(axis), float(rng.uniform(0.5, 3)))
    if kind == "cone":
        return Cone(tuple(center), tuple(axis), float(rng.uniform(0.2, 1.2)))
    return Torus(tuple(center), tuple(axis), float(rng.uniform(2, 4)), float(rng.uniform(0.3, 1.5)))


def surface_samples(surface, n, rng, *, patch=1.0):
    """Points on ``surface`` with outward unit normals (``patch`` < 1: a local patch)."""
    if isinstance(surface, Plane):
        nrm = np.asarray(surface.normal)
        e1, e2 = _frame(nrm)
        uv = rng.uniform(-2, 2, size=(n, 2)) * patch
        pts = nrm * surface.offset + uv[:, :1] * e1 + uv[:, 1:] * e2
        return pts, np.tile(nrm, (n, 1))
    if isinstance(surface, Sphere):
        d = _unit(rng.normal(size=(n, 3)))
        return np.asarray(surface.center) + surface.radius * d, d
    a = np.asarray(surface.axis)
    e1, e2 = _frame(a)
    t = rng.uniform(0, 2 * math.pi * patch, size=n)
    u = np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2
    if isinstance(surface, Cylinder):
        h = rng.uniform(-2, 2, size=n) * patch
        return np.asarray(surface.point) + surface.radius * u + h[:, None] * a, u
    if isinstance(surface, Cone):
        s = rng.uniform(0.5, 3, size=n)
        ca, sa = math.cos(surface.half_angle), math.sin(surface.half_angle)
        pts = np.asarray(surface.apex) + s[:, None] * (ca * a + sa * u)
        return pts, ca * u - sa * a[None, :]
    phi = rng.uniform(0, 2 * math.pi * patch, size=n)
    nrm = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * a
    return np.asarray(surface.center) + surface.major_radius * u + surface.minor_radius * nrm, nrm


KINDS = ["plane", "sphere", "cylinder", "cone", "torus"]


@pytest.mark.parametrize("kind", KINDS)
def test_minimal_fits_recover_the_surface(kind):
    rng = np.random.default_rng(11)
    k = MINIMAL_POINTS[kind]
    recovered = 0
    trials = 20
    for _ in range(trials):
        truth = random_surface(kind, rng)
        pts, nrm = surface_samples(truth, k, rng)
        params, valid = FITS[kind](pts[None], nrm[None])
        if valid[0] and same_surface(to_surface(kind, params[0]), truth, diag=1.0, angle=1e-3,
                                     offset=1e-6, radius=1e-6):
            recovered += 1
    # Exact data: every fit is exact (random configurations are never degenerate here).
    assert recovered == trials


def test_cones_narrower_than_the_limit_are_cylinders():
    """Minimal sets on a 1.5-degree cone give no cone (it is a cylinder to any tolerance
    over a part's faces), on a 10-degree cone the cone; refits are held to the same
    limit."""
    rng = np.random.default_rng(5)
    for degrees, expect in ((1.5, False), (10.0, True)):
        truth = Cone((0.0, 0.0, -5.0), (0.0, 0.0, 1.0), math.radians(degrees))
        pts, nrm = surface_samples(truth, 3, rng)
        params, valid = FITS["cone"](pts[None], nrm[None])
        assert bool(valid[0]) is expect
        if expect:
            assert abs(params[0, 6] - math.radians(degrees)) < 1e-9
    rows = np.array([[0, 0, 0, 0, 0, 1, 0.5 * MIN_HALF_ANGLE], [0, 0, 0, 0, 0, 1, 2 * MIN_HALF_ANGLE]])
    assert _plausible("cone", rows, 1.0, Tolerances()).tolist() == [False, True]


def test_a_cavity_torus_is_fitted_from_inward_normals():
    rng = np.random.default_rng(2)
    truth = Torus((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 3.0, 1.0)
    pts, nrm = surface_samples(truth, 4, rng)
    params, valid = FITS["torus"](pts[None], -nrm[None])
    assert valid[0]
    assert same_surface(to_surface("torus", params[0]), truth, diag=1.0, angle=1e-3, offset=1e-6, radius=1e-6)


@pytest.mark.parametrize("kind", KINDS)
def test_residual_distance_is_the_surface_distance(kind):
    rng = np.random.default_rng(5)
    truth = random_surface(kind, rng)
    params, _ = FITS[kind](*[a[None] for a in surface_samples(truth, MINIMAL_POINTS[kind], rng)])
    surface = to_surface(kind, params[0])
    pts = rng.uniform(-5, 5, size=(500, 3))
    dist, _, _ = residuals(kind, params, pts)
    oracle = np.abs(surface.f(pts))
    if kind == "cone":
        # Cone.f is the lateral distance only where the closest point is not the apex.
        d = pts - np.asarray(surface.apex)
        s = d @ np.asarray(surface.axis)
        rho = np.linalg.norm(d - np.outer(s, surface.axis), axis=1)
        behind = s * math.cos(surface.half_angle) + rho * math.sin(surface.half_angle) < 0
        oracle = np.where(behind, np.linalg.norm(d, axis=1), oracle)
    assert np.allclose(dist[0], oracle, atol=1e-9)


@pytest.mark.parametrize("kind", KINDS)
def test_residual_normals_agree_on_the_surface(kind):
    rng = np.random.default_rng(6)
    truth = random_surface(kind, rng)
    params, _ = FITS[kind](*[a[None] for a in surface_samples(truth, MINIMAL_POINTS[kind], rng)])
    pts, nrm = surface_samples(truth, 300, rng)
    dist, cos, _ = residuals(kind, params, pts, nrm)
    assert np.allclose(dist, 0.0, atol=1e-8)
    assert np.allclose(cos, 1.0, atol=1e-8)
    # A normal turned by 30 degrees shows up as cos 30.
    side = _unit(np.cross(nrm, rng.normal(size=(300, 3))))
    turned = math.cos(math.radians(30)) * nrm + math.sin(math.radians(30)) * side
    _, cos, _ = residuals(kind, params, pts, turned)
    assert np.allclose(cos, math.cos(math.radians(30)), atol=1e-8)


@pytest.mark.parametrize("kind", ["sphere", "cylinder", "cone", "torus"])
def test_refit_removes_a_perturbation(kind):
    rng = np.random.default_rng(9)
    truth = random_surface(kind, rng)
    pts, nrm = surface_samples(truth, 800, rng)
    params, _ = FITS[kind](*[a[None] for a in surface_samples(truth, MINIMAL_POINTS[kind], rng)])
    rough = params[0] + rng.normal(0, 0.02, size=params.shape[1])
    rough[3:6] /= np.linalg.norm(rough[3:6]) if kind != "sphere" else 1.0
    noisy = pts + rng.normal(0, 1e-4, size=pts.shape)
    fitted = refit(kind, rough, noisy, nrm)
    before = residuals(kind, rough[None], pts)[0].mean()
    after = residuals(kind, fitted[None], pts)[0].mean()
    assert after < 1e-3 and after < before / 10


def test_ransac_finds_each_primitive_of_a_point_cloud():
    rng = np.random.default_rng(0)
    parts = [
        Plane((0.0, 0.0, 1.0), -3.0),
        Sphere((4.0, 0.0, 0.0), 1.0),
        Cylinder((-4.0, 0.0, 0.0), (0.0, 1.0, 0.0), 0.8),
    ]
    pts, nrm = zip(*(surface_samples(p, 3000, rng, patch=0.5) for p in parts))
    pts, nrm = np.concatenate(pts), np.concatenate(nrm)
    diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    tol = Tolerances(spacing=0.01)
    graph = SampleGraph.build(pts, tol.connect * tol.spacing * diag)
    found = ransac(pts, nrm, np.zeros(len(pts)), diag=diag, tolerances=tol, graph=graph, seed=3, scale=0.3)
    for part in parts:
        match = [c for c in found if same_surface(to_surface(c.kind, c.params), part, diag=diag)]
        assert match, f"{part} not found in {[to_surface(c.kind, c.params) for c in found]}"
        assert max(c.inliers.size for c in match) > 2500
    # Same seed, same result.
    again = ransac(pts, nrm, np.zeros(len(pts)), diag=diag, tolerances=tol, graph=graph, seed=3, scale=0.3)
    assert [c.kind for c in again] == [c.kind for c in found]
    assert all(np.array_equal(a.params, b.params) for a, b in zip(again, found))


def test_inlier_test_uses_distance_and_normal():
    plane = np.array([[0.0, 0.0, 1.0, 0.0]])
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.05], [0.0, 0.0, 0.0]])
    nrm = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    tol = Tolerances(plane_distance=0.002)
    mask = inlier_mask("plane", plane, pts, nrm, np.zeros(3), diag=10.0, tolerances=tol)
    assert mask.tolist() == [[True, False, False]]
