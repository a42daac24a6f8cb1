"""benchmarks/error_map.py on a model of our own: where the volume error lies, against geometry."""

import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import error_map as bench  # noqa: E402
from csgsynth.csg.mesh import to_trimesh  # noqa: E402
from csgsynth.csg.serialize import dumps  # noqa: E402
from csgsynth.csg.solids import Box, CappedCone  # noqa: E402
from csgsynth.csg.tree import Leaf  # noqa: E402

R, H = 0.6, 3.0
PLATE = Leaf(Box.from_bounds([0, 0, 0], [4, 2, 0.5])) - Leaf(CappedCone((2, 1, -1), (0, 0, 1), H, R, R))


def test_a_coarse_tessellation_s_error_is_the_polygon_gap_and_thin(tmp_path):
    """The "mesh" is our plate with its hole drawn as a 16-gon, the tree the same plate
    (meshed with 64 fragments, whose vertices include the 16-gon's): the whole error is
    the mesh's material between the two polygons, r^2 (32 sin(2 pi / 64) - 8 sin(2 pi / 16))
    per unit of the plate's thickness, none of the tree beyond the mesh, all of it thin."""
    folder = tmp_path / "data" / "900"
    folder.mkdir(parents=True)
    mesh = to_trimesh(PLATE, default_fragments=16)
    mesh.export(folder / "csg_high_res.off")
    trees = tmp_path / "trees"
    trees.mkdir()
    (trees / "900.json").write_text(dumps(PLATE))
    out = tmp_path / "out"
    assert bench.main(["--data", str(tmp_path / "data"), "--models", "900", "--trees", str(trees), "--out", str(out)]) == 0
    (row,) = json.loads((out / "error_map.json").read_text())
    gap = R ** 2 * (32 * math.sin(2 * math.pi / 64) - 8 * math.sin(2 * math.pi / 16)) * 0.5
    assert math.isclose(row["mesh_beyond_tree"], gap / mesh.volume, rel_tol=1e-6)
    assert row["tree_beyond_mesh"] < 1e-9
    assert math.isclose(row["rel_volume_error"], row["mesh_beyond_tree"] + row["tree_beyond_mesh"], rel_tol=1e-12)
    assert row["thin_share"] == 1.0 and row["pieces"] >= 1
    assert (out / "900.png").stat().st_size > 10_000


def test_a_missing_tree_is_bad_input(tmp_path, capsys):
    (tmp_path / "data" / "900").mkdir(parents=True)
    assert bench.main(["--data", str(tmp_path / "data"), "--models", "900", "--trees", str(tmp_path)]) == 2
    assert "no tree" in capsys.readouterr().err
