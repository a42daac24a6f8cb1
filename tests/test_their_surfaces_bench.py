"""benchmarks/their_surfaces.py on a model folder of our own: the surfaces InverseCSG's
tree has and ours lacks are found, added, and both trees are valid on their problems."""

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import their_surfaces as bench  # noqa: E402
from csgsynth.bench.inversecsg import foreign_surfaces  # noqa: E402
from mesh_cases import benchmark_folder  # noqa: E402
from csgsynth.csg.mesh import to_trimesh  # noqa: E402
from csgsynth.csg.scad import read_scad  # noqa: E402
from csgsynth.csg.solids import Box, CappedCone  # noqa: E402
from csgsynth.csg.surfaces import Plane  # noqa: E402
from csgsynth.csg.tree import Leaf  # noqa: E402
from csgsynth.geometry.frontend import build_problem  # noqa: E402

PLATE = Leaf(Box.from_bounds([0, 0, 0], [4, 2, 0.5])) - Leaf(CappedCone((1, 1, -1), (0, 0, 1), 3, 0.3, 0.3, fragments=64))
# The same plate as two cubes meeting at x = 2, a face on no mesh facet: a plane the
# front end has no reason to add (it splits no impure cell).
HALVES = """difference() {
  union() { cube([2, 2, 0.5]); translate([2, 0, 0]) cube([2, 2, 0.5]); }
  translate([1, 1, -1]) cylinder(h = 3, r = 0.3, $fn = 64);
}
"""


def test_foreign_surfaces_are_the_planes_ours_lack(tmp_path):
    problem = build_problem(to_trimesh(PLATE), seed=0).problem
    found = foreign_surfaces(read_scad_text(tmp_path, HALVES), problem)
    assert len(found) == 1 and isinstance(found[0], Plane)
    assert np.isclose(abs(found[0].normal[0]), 1.0) and np.isclose(abs(found[0].offset), 2.0)
    # The tree of our own surfaces has none to add.
    assert foreign_surfaces(PLATE, problem) == []


def read_scad_text(tmp_path: Path, text: str):
    path = tmp_path / "t.scad"
    path.write_text(text)
    return read_scad(path)


def test_the_rows_say_what_was_added_and_both_trees_are_valid(tmp_path):
    data = benchmark_folder(tmp_path, "900", PLATE, HALVES)
    out = tmp_path / "their_surfaces.json"
    assert bench.main(["--data", str(data), "--models", "900", "--timeout", "60", "--jobs", "1",
                       "--volume-samples", "100000", "--out", str(out)]) == 0
    row = json.loads(out.read_text())["models"][0]
    assert row["model"] == "900" and row["inversecsg_nodes"] == 5 and row["added"] == {"plane": 1}
    ours, plus = row["ours"], row["with_theirs"]
    assert plus["surfaces"] > ours["surfaces"] and plus["cits"] > ours["cits"]
    for r in (ours, plus):
        assert r["valid"] and r["cit_errors"] == 0 and r["volume_errors"] == 0
        assert r["rel_volume_error"] < 0.01
    assert bench.main(["--data", str(data), "--models", "901", "--out", str(out)]) == 2
