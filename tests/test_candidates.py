"""Solid primitive candidates: the primitives a model was built from are among them."""

from __future__ import annotations

import numpy as np
import pytest

from csgsynth.csg import Ball, Box, CappedCone, Leaf, Ring, surfaces
from csgsynth.csg.mesh import to_trimesh
from csgsynth.geometry.solids import solid_candidates


def _same_solid(a, b, points) -> bool:
    """Same kind and the same inside on test points (an independent check of parameters)."""
    return a.kind == b.kind and np.array_equal(a.inside(points), b.inside(points))


@pytest.fixture(scope="module")
def points():
    return np.random.default_rng(0).uniform(-4, 4, (40000, 3))


def test_a_single_box_gives_exactly_that_box(points):
    box = Box.from_bounds([-1, -0.5, 0], [2, 0.5, 1.5])
    tree = Leaf(box)
    found = solid_candidates(surfaces(tree), to_trimesh(tree))
    assert len(found) == 1
    assert _same_solid(found[0], box, points)


def test_plate_with_boss_pocket_ball_and_ring(points):
    plate = Box.from_bounds([-3, -2, -0.5], [3, 2, 0.5])
    pocket = Box.from_bounds([1, -1, 0], [2.5, 1, 0.5])  # open at the top face z = 0.5
    boss = CappedCone((-1.5, 0, 0.5), (0, 0, 1), 1.0, 0.6, 0.6, fragments=48)
    ball = Ball((0.0, 0.0, 3.0), 0.5, fragments=32)
    ring = Ring((0.0, 0.0, -2.0), (0, 0, 1), 1.2, 0.3, fragments=48, minor_fragments=24)
    tree = ((Leaf(plate) - Leaf(pocket)) | Leaf(boss)) | Leaf(ball) | Leaf(ring)
    found = solid_candidates(surfaces(tree), to_trimesh(tree))
    for solid in (plate, boss, ball, ring):
        assert any(_same_solid(solid, f, points) for f in found), solid
    # The pocket's top plane is the plate's, so its box is found from its walls.
    assert any(_same_solid(pocket, f, points) for f in found)
    # Small: far fewer cuboids than the triples of plane pairs they could be made of.
    from math import comb

    from csgsynth.csg.surfaces import Plane

    planes = [s for s in surfaces(tree) if isinstance(s, Plane)]
    per_axis = [len({round(p.offset * p.normal[a], 9) for p in planes if abs(p.normal[a]) > 0.99}) for a in range(3)]
    combinations = comb(per_axis[0], 2) * comb(per_axis[1], 2) * comb(per_axis[2], 2)
    boxes = [f for f in found if isinstance(f, Box)]
    assert len(boxes) <= combinations / 10
    cones = [f for f in found if isinstance(f, CappedCone)]
    assert len(cones) == 1


def test_a_cylinder_without_perpendicular_planes_gives_no_capped_cylinder():
    from csgsynth.csg.surfaces import Cylinder, Plane

    # A cylinder clipped only by slanted planes: no caps perpendicular to its axis.
    tree = Leaf(Cylinder((0, 0, 0), (0, 0, 1), 1.0)) & Leaf(Plane((0, 0.6, 0.8), 1.0)) & Leaf(Plane((0, 0.6, -0.8), 1.0))
    mesh = to_trimesh(tree, bound=np.array([[-2.0, -2, -3], [2, 2, 3]]))
    found = solid_candidates(surfaces(tree), mesh)
    assert not any(isinstance(f, CappedCone) for f in found)
