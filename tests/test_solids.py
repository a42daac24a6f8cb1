"""Solid primitives: inside agrees with independent formulas; bounds are conservative."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from csgsynth.csg.solids import Ball, Box, CappedCone, Polytope, Ring, solid_from_params
from csgsynth.errors import InputError


def _rigid(rng, scale=1.0):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    m = np.eye(4)
    m[:3, :3] = scale * q * np.sign(np.diag(r))
    m[:3, 3] = rng.normal(size=3)
    return m


def test_box_inside_matches_local_frame_test():
    rng = np.random.default_rng(0)
    m = _rigid(rng)
    m[:3, :3] = m[:3, :3] @ np.array([[1.0, 0.3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]])  # shear + scale
    box = Box.cube([1.0, 2.0, 3.0]).transformed(m)
    points = rng.uniform(-6, 6, (20000, 3))
    local = (points - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
    expected = np.all((local >= 0) & (local <= [1.0, 2.0, 3.0]), axis=1)
    np.testing.assert_array_equal(box.inside(points), expected)
    assert len(box.halfspaces()) == 6


@pytest.mark.parametrize("r1,r2", [(1.0, 1.0), (1.0, 0.25), (0.0, 1.5), (0.5, 2.0)])
def test_capped_cone_inside_matches_axial_formula(r1, r2):
    rng = np.random.default_rng(1)
    m = _rigid(rng, scale=1.3)
    solid = CappedCone((0, 0, 0), (0, 0, 1), 2.0, r1, r2).transformed(m)
    points = rng.uniform(-4, 4, (20000, 3))
    local = (points - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
    z = local[:, 2]
    radius = r1 + (r2 - r1) * z / 2.0
    expected = (z >= 0) & (z <= 2.0) & (np.hypot(local[:, 0], local[:, 1]) <= radius)
    got = solid.inside(points)
    assert np.mean(got != expected) < 1e-3  # only points on the boundary may differ by rounding
    assert (got == expected).sum() > 0


def test_ring_and_ball_inside():
    rng = np.random.default_rng(2)
    ring = Ring((1, 0, 0), (0, 1, 0), 2.0, 0.5)
    points = rng.uniform(-3, 4, (20000, 3))
    d = points - [1, 0, 0]
    rho = np.hypot(d[:, 0], d[:, 2])
    expected = (rho - 2.0) ** 2 + d[:, 1] ** 2 <= 0.25
    np.testing.assert_array_equal(ring.inside(points), expected)
    ball = Ball((0, 1, 0), 1.5)
    np.testing.assert_array_equal(ball.inside(points), np.linalg.norm(points - [0, 1, 0], axis=1) <= 1.5)


def test_polytope_hull_matches_delaunay_oracle():
    rng = np.random.default_rng(3)
    angles = np.arange(6) * np.pi / 3
    hexagon = np.c_[np.cos(angles), np.sin(angles)]
    vertices = np.r_[np.c_[hexagon, np.zeros(6)], np.c_[hexagon, np.ones(6)]]
    nut = Polytope.hull(vertices)
    assert len(nut.planes) == 8  # 6 sides + 2 caps, coplanar hull facets merged
    points = rng.uniform(-1.2, 1.2, (20000, 3))
    expected = Delaunay(vertices).find_simplex(points) >= 0
    assert np.mean(nut.inside(points) != expected) < 1e-3


@pytest.mark.parametrize("solid", [
    Box.cube([1, 2, 3], center=True),
    CappedCone((0, 0, 0), (1, 1, 0), 3.0, 1.0, 0.5),
    Ball((1, 2, 3), 0.5),
    Ring((0, 0, 0), (0.3, 0.4, 0.5), 2.0, 0.3),
], ids=lambda s: s.kind)
def test_bounds_contain_the_solid_and_params_round_trip(solid):
    rng = np.random.default_rng(4)
    lo, hi = solid.bounds()
    points = rng.uniform(lo - 1, hi + 1, (20000, 3))
    inner = points[solid.inside(points)]
    assert len(inner) > 0
    assert np.all(inner >= lo - 1e-9) and np.all(inner <= hi + 1e-9)
    assert solid_from_params(solid.kind, solid.params()) == solid


def test_invalid_solids():
    with pytest.raises(InputError):
        Box.cube([1, 0, 1])
    with pytest.raises(InputError):
        CappedCone((0, 0, 0), (0, 0, 1), 1.0, 0.0, 0.0)
    with pytest.raises(InputError, match="non-uniform"):
        Ball((0, 0, 0), 1.0).transformed(np.diag([1.0, 2.0, 1.0, 1.0]))
    with pytest.raises(InputError, match="unknown solid kind"):
        solid_from_params("blob", {})
