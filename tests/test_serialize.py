"""Tree JSON (exact round trip, DAG storage, schema errors), tree files by extension,
and ``csgsynth convert``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from strategies import trees

from csgsynth.cli import main
from csgsynth.csg.evaluate import inside
from csgsynth.csg.scad import parse_scad, read_scad
from csgsynth.csg.serialize import dumps, loads, tree_from_json, tree_to_json
from csgsynth.csg.solids import Ball, Box, CappedCone, Polytope, Ring
from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus
from csgsynth.csg.tree import EMPTY, EVERYTHING, Complement, Difference, Intersection, Leaf, Union, walk
from csgsynth.csg.treeio import read_tree, write_tree
from csgsynth.errors import InputError


def _sample_tree():
    shared = Leaf(Box.cube([1, 2, 3], center=True)) - Leaf(Sphere((0, 0, 0), 0.7))
    leaves = [
        Leaf(Plane((0, 0, 1), 0.25)), Leaf(Cylinder((0, 0, 0), (0, 1, 0), 0.3)), Leaf(Cone((0, 0, 2), (0, 0, -1), 0.4)),
        Leaf(Torus((0, 0, 0), (1, 0, 0), 2, 0.5)), Leaf(CappedCone((0, 0, 0), (0, 0, 1), 2, 1, 0.5, 12)),
        Leaf(Ball((1, 1, 1), 0.5)), Leaf(Ring((0, 0, 0), (0, 0, 1), 2, 0.3, 12, 8)),
        Leaf(Polytope.hull([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])),
    ]
    return Union(Intersection(shared, Complement(leaves[0])), Difference(shared, *leaves[1:]), EMPTY, EVERYTHING)


def test_round_trip_is_the_same_object_and_shared_subtrees_are_stored_once():
    tree = _sample_tree()
    doc = tree_to_json(tree)
    assert doc["kind"] == "csgsynth.tree" and doc["version"] == 1
    assert len(doc["nodes"]) == len(list(walk(tree)))  # one entry per distinct node
    assert tree_from_json(doc) is tree
    assert loads(dumps(tree)) is tree
    assert tree_from_json(json.loads(json.dumps(doc))) is tree


def test_dumps_is_deterministic_and_primitives_are_kind_plus_params():
    tree = _sample_tree()
    assert dumps(tree) == dumps(loads(dumps(tree)))
    doc = tree_to_json(Leaf(Sphere((1, 2, 3), 4)))
    assert doc["nodes"] == [{"kind": "leaf", "primitive": {"kind": "sphere", "center": [1, 2, 3], "radius": 4}}]


@given(trees(max_leaves=10))
def test_random_trees_round_trip_exactly(tree):
    assert loads(dumps(tree)) is tree


def _doc(**changes):
    doc = tree_to_json(Leaf(Sphere((0, 0, 0), 1)) | Leaf(Plane((1, 0, 0), 0)))
    doc.update(changes)
    return doc


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.update(kind="mesh"), "not a csgsynth tree: kind is 'mesh'"),
    (lambda d: d.update(version=2), "unsupported csgsynth tree version 2"),
    (lambda d: d.pop("nodes"), "missing field 'nodes'"),
    (lambda d: d.update(root=7), "root 7 is not a node index"),
    (lambda d: d["nodes"][0]["primitive"].pop("radius"), r"nodes\[0\].primitive: bad parameters"),
    (lambda d: d["nodes"][0]["primitive"].update(kind="blob"), "unknown primitive kind 'blob'"),
    (lambda d: d["nodes"][0]["primitive"].update(radius=float("nan")), r"nodes\[0\].primitive.radius is nan"),
    (lambda d: d["nodes"][0]["primitive"].update(radius=-1.0), "sphere radius must be a positive"),
    (lambda d: d["nodes"][2].update(kind="xor"), "unknown node kind 'xor'"),
    (lambda d: d["nodes"][2].update(children=[0, 2]), r"children\[1\] = 2 is not the index of an earlier node"),
    (lambda d: d["nodes"][2].update(children=[True]), "is not the index"),
    (lambda d: d["nodes"][2].update(kind="difference", children=[]), "difference needs at least one child"),
    (lambda d: d["nodes"][1].pop("primitive"), r"nodes\[1\]: missing field 'primitive'"),
])
def test_bad_documents_are_rejected_with_the_reason(mutate, message):
    doc = _doc()
    mutate(doc)
    with pytest.raises(InputError, match=message):
        tree_from_json(doc)


def test_loads_rejects_nan_literals_and_bad_json():
    text = dumps(Leaf(Sphere((0, 0, 0), 1))).replace('"radius": 1.0', '"radius": NaN')
    with pytest.raises(InputError, match="NaN"):
        loads(text)
    with pytest.raises(InputError, match="not valid JSON"):
        loads("{")
    with pytest.raises(InputError, match="must be a JSON object"):
        tree_from_json([1, 2])


# ------------------------------------------------------------------------- files and CLI
def test_tree_files_by_extension(tmp_path):
    tree = _sample_tree()
    write_tree(tree, tmp_path / "t.json")
    assert read_tree(tmp_path / "t.json") is tree
    solid = parse_scad("difference() { cube(2, center = true); sphere(1.2); }")
    write_tree(solid, tmp_path / "t.scad")
    assert read_tree(tmp_path / "t.scad") is solid
    with pytest.raises(InputError, match="output exists"):
        write_tree(solid, tmp_path / "t.scad")
    write_tree(Leaf(Ball((0, 0, 0), 1)), tmp_path / "t.scad", force=True)
    assert read_tree(tmp_path / "t.scad") == Leaf(Ball((0, 0, 0), 1, 64))
    with pytest.raises(InputError, match="expected one of"):
        write_tree(solid, tmp_path / "t.txt")
    with pytest.raises(InputError, match="expected one of"):
        read_tree(tmp_path / "t.stl")
    bad = tmp_path / "bad.json"
    bad.write_text('{"kind": "csgsynth.tree", "version": 9}')
    with pytest.raises(InputError, match=r"bad\.json: unsupported csgsynth tree version 9"):
        read_tree(bad)


def test_write_tree_meshes_for_mesh_formats(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    write_tree(parse_scad("cube([1, 2, 3]);"), tmp_path / "box.stl")
    mesh = trimesh.load(tmp_path / "box.stl")
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(6.0)


def test_convert_command(tmp_path, capsys):
    source = tmp_path / "a.scad"
    source.write_text("difference() { cube(2, center = true); cylinder(h = 3, r = 0.5, center = true, $fn = 24); }\n")
    assert main(["convert", str(source), str(tmp_path / "b.json")]) == 0
    assert "3 nodes" in capsys.readouterr().out
    assert read_tree(tmp_path / "b.json") is read_scad(source)
    assert main(["convert", str(tmp_path / "b.json"), str(tmp_path / "c.scad")]) == 0
    points = np.random.default_rng(3).uniform(-1.5, 1.5, size=(2000, 3))
    np.testing.assert_array_equal(inside(read_tree(tmp_path / "c.scad"), points), inside(read_scad(source), points))
    assert main(["convert", str(source), str(tmp_path / "b.json")]) == 2  # exists, no --force
    assert "output exists" in capsys.readouterr().err
    assert main(["convert", str(source), str(tmp_path / "b.json"), "--force"]) == 0
    (tmp_path / "bad.scad").write_text("hull() cube(1);")
    assert main(["convert", str(tmp_path / "bad.scad"), str(tmp_path / "d.json")]) == 2
    assert "1:1: unsupported construct 'hull'" in capsys.readouterr().err
    assert not (tmp_path / "d.json").exists()
