"""benchmarks/lower_bound.py on a model folder of our own: the row says what was proven."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import lower_bound as bench  # noqa: E402
from mesh_cases import benchmark_folder  # noqa: E402
from csgsynth.csg.serialize import dumps  # noqa: E402
from csgsynth.csg.solids import Box, CappedCone  # noqa: E402
from csgsynth.csg.tree import Leaf  # noqa: E402

PLATE = Leaf(Box.from_bounds([0, 0, 0], [4, 2, 0.5])) - Leaf(CappedCone((1, 1, -1), (0, 0, 1), 3, 0.3, 0.3))
# A "published" tree with a redundant clip: 5 nodes, its shape our 3-node plate's.
CLIPPED = f"""intersection() {{
  translate([-1, -1, -1]) cube([6, 4, 2.5]);
  difference() {{ cube([4, 2, 0.5]); translate([1, 1, -1]) cylinder(h = 3, r = 0.3, $fn = 64); }}
}}
"""


def test_the_row_refutes_the_smaller_counts_and_keeps_other_rows(tmp_path):
    data = benchmark_folder(tmp_path, "900", PLATE, CLIPPED)
    trees = tmp_path / "trees"
    trees.mkdir()
    # Our "tree" here is a deliberately padded one (7 nodes), so that the bound has
    # sizes to refute and InverseCSG's 5 is below ours.
    padded = PLATE - Leaf(CappedCone((3, 1, -1), (0, 0, 1), 3, 0.01, 0.01)) - Leaf(Box.from_bounds([9, 9, 9], [10, 10, 10]))
    (trees / "900.json").write_text(dumps(padded))
    out = tmp_path / "lower_bound.json"
    out.write_text(json.dumps({"models": [{"model": "899", "status": "kept"}]}))
    assert bench.main(["--data", str(data), "--trees", str(trees), "--out", str(out), "--time", "120"]) == 0
    rows = {r["model"]: r for r in json.loads(out.read_text())["models"]}
    assert rows["899"] == {"model": "899", "status": "kept"}
    row = rows["900"]
    assert row["ours"] == 7 and row["inversecsg"] == 5
    # The plate is one box minus one cylinder: 2 leaves fit, 1 does not.
    assert row["status"] == "smaller tree found" and row["lower_nodes"] == 3
    assert row["found_nodes"] == 3 and row["found_cit_errors"] == 0
    assert row["inversecsg_refuted"] is False
    assert bench.main(["--data", str(tmp_path / "missing")]) == 2
