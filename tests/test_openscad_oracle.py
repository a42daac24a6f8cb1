"""Our meshes against Debian OpenSCAD 2021.01's own renders.

1. Single primitives: our vertices are OpenSCAD's vertices (STL precision).
2. Every benchmark SCAD file (35 ``csg.scad``, 50 ``sketch_final.scad``): our
   manifold3d volume of the parsed tree is within 0.5% of the volume of OpenSCAD's
   render. Renders take up to ~40 s each (440 s for all 85, measured on the 2-core
   machine), so they are cached by file hash under ``benchmarks/results/cache/``;
   without pytest-xdist the missing ones are rendered up front by two OpenSCAD
   processes, with xdist each worker renders its own share. The 14 files whose render
   took 9.5 s or more (:data:`HEAVY`, 265 of the 440 s) are marked ``long``: ``make
   test`` leaves them to ``make long`` (and ``make bench``'s ``io_eval.py`` renders
   all 85 again); the constructs they use are the lighter files' too (unions of
   spheres: two and three spheres; hundreds of nodes: ``153/sketch_final.scad``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from csgsynth.csg.mesh import to_manifold, to_trimesh, volume
from csgsynth.csg.solids import Ball, CappedCone, Ring
from csgsynth.csg.tree import Leaf

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
import openscad_oracle as oracle  # noqa: E402

DATA = REPO.parent / "shared/benchmarks/inversecsg"
VOLUME_TOLERANCE = 0.005
STL_PRECISION = 1e-5  # OpenSCAD writes STL coordinates with about 6 significant digits

pytestmark = [
    pytest.mark.openscad,
    pytest.mark.skipif(not oracle.available(), reason="openscad is not installed"),
]

PRIMITIVES = [
    ("sphere(r = 2, $fn = 12);", Ball((0, 0, 0), 2.0, fragments=12)),
    ("sphere(r = 1.5, $fn = 9);", Ball((0, 0, 0), 1.5, fragments=9)),
    ("translate([1, 2, 3]) cylinder(h = 3, r1 = 1, r2 = 0.5, $fn = 10);", CappedCone((1, 2, 3), (0, 0, 1), 3, 1, 0.5, 10)),
    ("cylinder(h = 2, r1 = 0, r2 = 1, $fn = 13);", CappedCone((0, 0, 0), (0, 0, 1), 2, 0, 1, 13)),
    ("rotate([0, 90, 0]) cylinder(h = 2, r = 1, center = true, $fn = 11);", CappedCone((-1, 0, 0), (1, 0, 0), 2, 1, 1, 11)),
    ("rotate([90, 0, 0]) cylinder(h = 2, r = 1, $fn = 11);", CappedCone((0, 0, 0), (0, -1, 0), 2, 1, 1, 11)),
    ("rotate_extrude($fn = 9) translate([3, 0]) circle(r = 1, $fn = 7);", Ring((0, 0, 0), (0, 0, 1), 3, 1, 9, 7)),
    (
        "rotate([90, 0, 0]) rotate_extrude($fn = 12) translate([2, 0]) circle(r = 0.5, $fn = 10);",
        Ring((0, 0, 0), (0, -1, 0), 2, 0.5, 12, 10),
    ),
]


@pytest.mark.parametrize("source, solid", PRIMITIVES, ids=[p[0] for p in PRIMITIVES])
def test_primitive_vertices_are_openscads(tmp_path, source, solid):
    import trimesh

    scad = tmp_path / "primitive.scad"
    scad.write_text(source + "\n")
    render = oracle.render(scad, cache_dir=tmp_path / "cache")
    theirs = trimesh.load(render.stl, force="mesh").vertices
    ours = to_trimesh(Leaf(solid)).vertices
    assert len(np.unique(np.round(theirs, 4), axis=0)) == len(ours)
    assert cKDTree(ours).query(theirs)[0].max() < STL_PRECISION
    assert cKDTree(theirs).query(ours)[0].max() < STL_PRECISION
    assert volume(Leaf(solid)) == pytest.approx(render.volume, rel=1e-5)


def _benchmark_files() -> list[Path]:
    return oracle.benchmark_files(DATA) if DATA.is_dir() else []


FILES = _benchmark_files()

# Renders of 9.5 s or more here (OpenSCAD 2021.01, cache JSON "seconds", 2026-12-23).
HEAVY = {
    "eight_spheres/csg.scad", "068/sketch_final.scad", "seven_spheres/csg.scad", "six_spheres/csg.scad",
    "143/sketch_final.scad", "tower_of_hanoi/csg.scad", "five_spheres/csg.scad", "mount_with_hole/csg.scad",
    "155/sketch_final.scad", "150/sketch_final.scad", "mount/csg.scad", "four_spheres/csg.scad",
    "base/csg.scad", "160/csg.scad",
}


@pytest.fixture(scope="session")
def prefetched_renders(request):
    """Render the uncached benchmark files this session runs two at a time (not under
    xdist, whose two workers already render in parallel)."""
    chosen = [item.callspec.params["path"] for item in request.session.items
              if getattr(item, "originalname", None) == "test_benchmark_volume_matches_openscad"]
    if chosen and "PYTEST_XDIST_WORKER" not in os.environ:
        oracle.render_many(chosen, jobs=2)
    return True


@pytest.mark.benchmark_data
@pytest.mark.slow
@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.long) if oracle.label(p) in HEAVY else p for p in FILES],
    ids=[oracle.label(p) for p in FILES],
)
def test_benchmark_volume_matches_openscad(path, prefetched_renders):
    scad = pytest.importorskip("csgsynth.csg.scad")
    render = oracle.render(path)
    assert render.closed, f"OpenSCAD's render of {oracle.label(path)} is not a closed surface"
    ours = to_manifold(scad.read_scad(path))
    assert ours.status().name == "NoError"
    error = abs(ours.volume() - render.volume) / render.volume
    assert error < VOLUME_TOLERANCE, (
        f"{oracle.label(path)}: manifold3d {ours.volume():.6f} vs OpenSCAD {render.volume:.6f} "
        f"({100 * error:.3f}%)"
    )


def test_benchmark_files_are_all_there():
    if not DATA.is_dir():
        pytest.skip(f"benchmark data not found at {DATA}")
    names = [oracle.label(p) for p in FILES]
    assert sum(n.endswith("/csg.scad") for n in names) == 35
    assert sum(n.endswith("/sketch_final.scad") for n in names) == 50
