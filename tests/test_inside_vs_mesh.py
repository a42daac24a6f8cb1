"""The analytic ``inside`` against containment in our own fine mesh of the same tree.

The mesh uses at least 256 fragments per circle, so it is within ``r (1 - cos(pi/256))``
(about 1e-4 r) of the round surfaces; points closer than 1e-3 of the bounding-box
diagonal to any surface of the tree are dropped, since the solid's boundary lies on
those surfaces. Everywhere else the two must agree exactly. Containment is the
winding number along vertical rays (``csgsynth.metrics.mesh_contains``): trimesh's
embree ray parity fails on these meshes where manifold3d leaves zero-thickness sheets.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from csgsynth.csg.evaluate import bounds, inside, surfaces
from csgsynth.csg.mesh import to_trimesh
from csgsynth.csg.solids import Ball, Box, CappedCone, Polytope, Ring
from csgsynth.csg.surfaces import Plane
from csgsynth.csg.tree import Complement, Difference, Intersection, Leaf, Union
from csgsynth.metrics import mesh_contains

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared/benchmarks/inversecsg"
sys.path.insert(0, str(REPO / "benchmarks"))
import openscad_oracle as oracle  # noqa: E402

FINE_FRAGMENTS = 256
MARGIN = 1e-3  # of the bounding-box diagonal
POINTS = 100_000


def disagreements(tree, n: int, seed: int) -> tuple[int, int]:
    """(points that disagree, points compared) for ``n`` uniform points in the bounds."""
    box = bounds(tree)
    assert box is not None and np.all(box[1] > box[0])
    diagonal = float(np.linalg.norm(box[1] - box[0]))
    rng = np.random.default_rng(seed)
    pad = 0.05 * (box[1] - box[0])
    points = rng.uniform(box[0] - pad, box[1] + pad, size=(n, 3))
    for surface in surfaces(tree):  # one surface at a time: trees have hundreds
        points = points[np.abs(surface.f(points)) >= MARGIN * diagonal]
    mesh = to_trimesh(tree, min_fragments=FINE_FRAGMENTS)
    analytic = inside(tree, points)
    meshed = mesh_contains(mesh, points)
    return int(np.sum(analytic != meshed)), len(points)


def hand_built_trees():
    cube = Leaf(Box.cube((4, 3, 2), center=True))
    ball = Leaf(Ball((1.5, 0.5, 0.5), 1.2, fragments=12))
    drill = Leaf(CappedCone((-1, 0, -3), (0.1, 0.2, 1), 6, 0.5, 0.5, fragments=10))
    cone = Leaf(CappedCone((0, -1, -1), (1, 0, 0.3), 2.5, 0.9, 0.0, fragments=16))
    ring = Leaf(Ring((0, 0, 0.8), (0.2, 1, 0.1), 1.4, 0.35, fragments=12, minor_fragments=8))
    hexagon = Leaf(Polytope.hull([(math.cos(a), math.sin(a), z) for a in np.arange(6) * math.pi / 3 for z in (-2, 2)]))
    slab = Leaf(Plane((0.3, 0.1, 1), 0.4))
    return {
        "difference": Difference(Union(cube, ball), drill, hexagon),
        "torus_and_cone": Union(Intersection(cube, Complement(ring)), cone),
        "halfspace_cut": Intersection(Union(cube, ball), slab, Complement(drill)),
    }


@pytest.mark.parametrize("name", sorted(hand_built_trees()))
def test_inside_agrees_with_the_fine_mesh(name):
    bad, compared = disagreements(hand_built_trees()[name], POINTS, seed=7)
    assert compared > POINTS // 2
    assert bad == 0, f"{bad} of {compared} points disagree"


FILES = oracle.benchmark_files(DATA) if DATA.is_dir() else []


@pytest.mark.benchmark_data
@pytest.mark.slow
@pytest.mark.parametrize("path", FILES, ids=[oracle.label(p) for p in FILES])
def test_benchmark_inside_agrees_with_the_fine_mesh(path):
    scad = pytest.importorskip("csgsynth.csg.scad")
    bad, compared = disagreements(scad.read_scad(path), POINTS, seed=11)
    assert compared > POINTS // 4
    assert bad == 0, f"{oracle.label(path)}: {bad} of {compared} points disagree"
