"""The SCAD reader and writer against Debian OpenSCAD 2021.01 as an oracle.

1. Low-``$fn`` cylinders and spheres, which the reader turns into polytopes: OpenSCAD's
   render has the volume of our polytope (so the vertex placement is OpenSCAD's).
2. The writer's prelude: OpenSCAD renders a written tree of halfspaces, complements,
   polytopes and mirrored boxes with the volume csgsynth's exact ``inside`` gives.
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from csgsynth.csg.evaluate import inside
from csgsynth.csg.scad import parse_scad, write_scad
from csgsynth.csg.solids import Ball, Box, Polytope, Ring
from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Torus
from csgsynth.csg.tree import Complement, Intersection, Leaf, Union

OPENSCAD = shutil.which("openscad")

pytestmark = [
    pytest.mark.openscad,
    pytest.mark.slow,
    pytest.mark.skipif(OPENSCAD is None, reason="openscad is not installed"),
]


def _openscad_volume(source: str, tmp_path) -> float:
    import trimesh

    scad, stl = tmp_path / "model.scad", tmp_path / "model.stl"
    scad.write_text(source)
    done = subprocess.run([OPENSCAD, "-o", str(stl), str(scad)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return float(trimesh.load(stl).volume)


@pytest.mark.parametrize("source", [
    "cylinder(h = 2, r = 1, $fn = 6);",
    "cylinder(h = 1.5, r1 = 1, r2 = 0.4, center = true, $fn = 5);",
    "sphere(r = 1.3, $fn = 7);",
    "sphere(r = 1, $fn = 4);",
    "rotate([30, 45, 60]) translate([1, 0, 0]) cylinder(h = 1, r1 = 0, r2 = 1, $fn = 3);",
])
def test_low_fn_primitives_are_openscads_polytopes(source, tmp_path):
    poly = parse_scad(source).primitive
    assert isinstance(poly, Polytope)
    ours = ConvexHull(np.asarray(poly.vertices)).volume
    assert _openscad_volume(source, tmp_path) == pytest.approx(ours, rel=1e-4)


def test_written_halfspaces_render_as_the_same_solid(tmp_path):
    box = Leaf(Box.cube([4, 4, 4], center=True))
    tree = Union(
        Intersection(box, Leaf(Plane((0.3, 0.4, 0.866), 0.5)), Complement(Leaf(Cylinder((0, 0.5, 0), (1, 1, 0), 0.8)))),
        Intersection(Leaf(Box.cube([3, 3, 3]).transformed(np.diag([1.0, 1.0, -1.0, 1.0]))), Leaf(Cone((1, 1, -4), (0, 0.2, 1), 0.4))),
        Leaf(Polytope.hull(np.random.default_rng(0).uniform(-1, 1, (10, 3)) + [-2, -2, 2])),
        Intersection(box, Leaf(Torus((0, 0, 0), (0, 1, 1), 1.2, 0.5))),
        Leaf(Ring((0.5, 0, 0), (1, 0, 0), 1.5, 0.4, 48, 24)) - Leaf(Ball((2, 0, 0), 0.7, 32)),
    )
    bound = np.array([[-4.0, -4.0, -4.0], [4.0, 4.0, 4.0]])
    points = np.random.default_rng(1).uniform(bound[0], bound[1], size=(1_000_000, 3))
    ours = inside(tree, points).mean() * np.prod(bound[1] - bound[0])
    assert _openscad_volume(write_scad(tree, bound=bound), tmp_path) == pytest.approx(ours, rel=0.02)
