"""benchmarks/scan.py on a model folder of our own: the row's errors are measured, and
bad requests exit 2."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import scan as bench  # noqa: E402
from mesh_cases import benchmark_folder  # noqa: E402
from csgsynth.csg.solids import Box  # noqa: E402
from csgsynth.csg.tree import Leaf  # noqa: E402

HAS_OPEN3D = __import__("importlib").util.find_spec("open3d") is not None
STEP = Leaf(Box.from_bounds([0, 0, 0], [4, 2, 1])) | Leaf(Box.from_bounds([0, 0, 0], [2, 2, 2]))


@pytest.mark.scan
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
def test_a_scan_row_of_a_stepped_block(tmp_path):
    data = benchmark_folder(tmp_path, "901", STEP)
    out = tmp_path / "scan.json"
    assert bench.main(["--data", str(data), "--models", "901", "--points", "4000", "--seeds", "0",
                       "--synthesize", "30", "--out", str(out)]) == 0
    (row,) = json.loads(out.read_text())["rows"]
    assert row["model"] == "901" and row["points"] == 4000
    assert row["inward_normals"] == 0
    # a block of two boxes: its 8 planes (a rounded inner edge may add a cylinder), and
    # the scan's problem and tree within 3% of it
    assert row["surfaces"].get("plane", 0) >= 8
    assert row["algorithm1_error"] <= 0.03 and row["valid"] and row["tree_error"] <= 0.03
    assert 0 < row["poisson_error"] <= 0.03 and 0 < row["point_label_error"] <= 0.03


def test_an_unknown_model_exits_2(tmp_path, capsys):
    assert bench.main(["--data", str(tmp_path), "--models", "nope", "--out", str(tmp_path / "x.json")]) == 2
    assert not (tmp_path / "x.json").exists()
    assert "nope" in capsys.readouterr().err or not HAS_OPEN3D
