"""Tree -> BSH -> JSON -> extraction reproduces the tree (3D and 2D), and the CLI."""

import json
from pathlib import Path

import numpy as np
import pytest

from csgsynth.bsh.format import Bsh
from csgsynth.bsh.generate import bsh_from_tree
from csgsynth.bsh.solid import extract_bsh
from csgsynth.csg.evaluate import bounds, inside
from csgsynth.csg.solids import Box
from csgsynth.csg.surfaces import Cylinder, Plane, Sphere
from csgsynth.csg.tree import Complement, Difference, Intersection, Leaf, Union

DATA = Path(__file__).resolve().parents[1].parent / "shared/benchmarks/inversecsg"


def _iou(tree, solid, n=60000, seed=0):
    box = bounds(tree)
    pts = np.random.default_rng(seed).uniform(box[0], box[1], size=(n, 3))
    a, b = inside(tree, pts), solid.inside(pts)
    return np.count_nonzero(a & b) / np.count_nonzero(a | b)


def _round_trip(tree, **kw):
    gen = bsh_from_tree(tree, **kw)
    again = extract_bsh(Bsh.from_json(json.loads(gen.bsh.dumps())))
    return gen, again


def test_box_with_hole_and_ball():
    box = Leaf(Box.cube((4, 4, 2)))
    hole = Leaf(Cylinder((0, 0, 0), (0, 0, 1), 0.8))
    ball = Leaf(Sphere((2, 2, 1), 0.9))
    tree = Union(Difference(box, hole), ball)
    gen, solid = _round_trip(tree, resolution=48)
    assert gen.reproduced
    assert gen.components <= len(gen.bsh.samples) <= gen.patches
    assert {s.orientation for s in gen.bsh.samples if isinstance(gen.bsh.halfspaces[s.halfspace], Cylinder)} == {-1}
    assert _iou(tree, solid) > 0.99
    # the same shape as the solid the generation ended with
    assert np.array_equal(solid.labels, gen.solid.labels)


def test_thin_plate_survives_the_round_trip():
    # A wide plate 0.4 voxels thick on a post: on a uniform grid the plate falls between
    # voxel centres and is lost (IoU about 0.5); with voxel edges on its planes it is exact.
    post = Leaf(Box.from_bounds((-0.3, -0.3, -1.0), (0.3, 0.3, 0.0)))
    box = [[-1.1, -1.1, -1.1], [1.1, 1.1, 1.1]]
    from csgsynth.bsh.arrangement import grid_for_box

    spacing = grid_for_box(box, resolution=32).spacing
    plate = Leaf(Box.from_bounds((-1.0, -1.0, 0.0), (1.0, 1.0, 0.4 * spacing)))
    tree = Union(post, plate)
    gen, solid = _round_trip(tree, resolution=32, bbox=box)
    assert gen.reproduced
    rng = np.random.default_rng(1)
    pts = rng.uniform((-1, -1, 0), (1, 1, 0.4 * spacing), size=(5000, 3))
    assert solid.inside(pts).all()
    assert _iou(tree, solid) > 0.99


def test_separating_plane_is_dropped():
    # A plane that bounds no part of the shape (here one cutting the ball through its
    # centre, both halves kept) carries no sample and is not in the BSH.
    ball = Leaf(Sphere((0, 0, 0), 1.0))
    plane = Leaf(Plane((1, 0, 0), 0.0))
    tree = Union(Intersection(ball, plane), Intersection(ball, Complement(plane)))
    gen, solid = _round_trip(tree, resolution=32)
    assert [h.kind for h in gen.bsh.halfspaces] == ["sphere"]
    assert len(gen.bsh.samples) == 1
    assert _iou(tree, solid) > 0.99


def test_2d_tree_of_lines_and_circles():
    square = Intersection(*(Leaf(Plane(n, 1.0)) for n in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))))
    disc = Leaf(Cylinder((1, 1, 0), (0, 0, 1), 0.6))
    tree = Difference(Union(square, disc), Leaf(Cylinder((0, 0, 0), (0, 0, 1), 0.4)))
    box = np.array([[-1.2, -1.2, 0], [1.8, 1.8, 0]])
    gen, solid = _round_trip(tree, resolution=64, dims=2, bbox=box)
    assert gen.reproduced and gen.bsh.dims == 2
    pts = np.random.default_rng(1).uniform(box[0], box[1], size=(40000, 3))
    pts[:, 2] = 0
    a, b = inside(tree, pts), solid.inside(pts)
    assert np.count_nonzero(a & b) / np.count_nonzero(a | b) > 0.99


def test_cell_tree_is_exact_when_unambiguous():
    tree = Difference(Leaf(Box.cube((2, 2, 2))), Leaf(Sphere((1, 1, 1), 0.8)))
    gen, solid = _round_trip(tree, resolution=32)
    assert solid.ambiguous_terms() == 0
    cells = solid.cell_tree()
    pts = np.random.default_rng(2).uniform(-1.2, 1.2, size=(30000, 3))
    assert np.mean(inside(cells, pts) == inside(tree, pts)) == 1.0


def test_cli_bsh_and_extract(tmp_path):
    from csgsynth.cli import main

    scad = tmp_path / "part.scad"
    scad.write_text("difference() { cube([4, 3, 2], center = true); cylinder(h = 4, r = 0.7, center = true, $fn = 40); }\n")
    out = tmp_path / "part.bsh.json"
    assert main(["bsh", str(scad), "-o", str(out), "--resolution", "40"]) == 0
    assert main(["bsh", str(scad), "-o", str(out)]) == 2  # exists, no --force
    stl = tmp_path / "part.stl"
    assert main(["bsh-extract", str(out), "-o", str(stl), "--mesher", "voxel"]) == 0
    import trimesh

    mesh = trimesh.load(str(stl))
    exact = 4 * 3 * 2 - np.pi * 0.7**2 * 2
    area = 2 * (12 + 8 + 6) + 2 * np.pi * 0.7 * 2 - 2 * np.pi * 0.7**2
    spacing = extract_bsh(Bsh.load(out)).arrangement.grid.spacing
    # a staircase face is at most half a voxel from the true surface
    assert mesh.is_watertight and abs(mesh.volume - exact) <= 0.5 * spacing * area
    exact_stl = tmp_path / "exact.stl"
    assert main(["bsh-extract", str(out), "-o", str(exact_stl), "--mesher", "csg"]) == 0
    assert abs(trimesh.load(str(exact_stl)).volume - exact) / exact < 0.01  # the cell tree has the exact surfaces
    bad = tmp_path / "bad.bsh.json"
    data = json.loads(out.read_text())
    data["halfspaces"][0]["kind"] = "blob"
    bad.write_text(json.dumps(data))
    assert main(["bsh-extract", str(bad), "-o", str(tmp_path / "x.stl")]) == 2


@pytest.mark.benchmark_data
@pytest.mark.skipif(not DATA.is_dir(), reason="benchmark data not present")
@pytest.mark.parametrize("model", ["one_cube", "two_cuboids_one_cylinder", "159"])
def test_benchmark_ground_truth_round_trip(model):
    from csgsynth.csg.scad import read_scad

    tree = read_scad(DATA / model / "csg.scad")
    gen, solid = _round_trip(tree, resolution=48)
    assert gen.components <= len(gen.bsh.samples) <= max(gen.patches, gen.components)
    assert _iou(tree, solid) >= 0.99
