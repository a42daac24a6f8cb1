"""The SCAD reader on the InverseCSG benchmark: every shipped program parses, the node
counts of the 50 ``sketch_final.scad`` trees equal the independent published counts,
and the trees survive a write/read round trip."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from csgsynth.csg.evaluate import bounds, inside, node_count, surfaces
from csgsynth.csg.scad import parse_scad, read_scad, write_scad
from csgsynth.csg.surfaces import evaluate_surfaces

DATA = Path(__file__).resolve().parents[1].parent / "shared/benchmarks/inversecsg"
PUBLISHED = DATA.parent / "published.json"

pytestmark = [
    pytest.mark.benchmark_data,
    pytest.mark.skipif(not DATA.is_dir(), reason=f"benchmark data not found at {DATA}"),
]

CSG_FILES = sorted(DATA.glob("*/csg.scad")) if DATA.is_dir() else []
SKETCH_FILES = sorted(DATA.glob("*/sketch_final.scad")) if DATA.is_dir() else []


def _name(path: Path) -> str:
    return path.parent.name


def test_the_benchmark_has_the_files_the_reader_must_handle():
    assert len(CSG_FILES) == 35
    assert len(SKETCH_FILES) == 50


@pytest.mark.parametrize("path", CSG_FILES + SKETCH_FILES, ids=lambda p: f"{_name(p)}/{p.name}")
def test_every_program_parses_and_round_trips(path):
    tree = read_scad(path)
    back = parse_scad(write_scad(tree))
    assert node_count(back) == node_count(tree)
    box = bounds(tree)
    points = np.random.default_rng(7).uniform(box[0] - 0.5, box[1] + 0.5, size=(4000, 3))
    scale = float(np.max(box[1] - box[0]))
    away = np.all(np.abs(evaluate_surfaces(surfaces(tree), points)) > 1e-6 * scale, axis=1)
    np.testing.assert_array_equal(inside(back, points[away]), inside(tree, points[away]))


def test_sketch_final_node_counts_equal_the_published_counts():
    published = json.loads(PUBLISHED.read_text())["inversecsg_2018"]["sketch_final_nodes"]
    ours = {_name(p): node_count(read_scad(p)) for p in SKETCH_FILES}
    theirs = {model: entry["nodes"] for model, entry in published.items()}
    assert ours == theirs
    assert 115 < np.mean(list(ours.values())) < 130


def test_tori_of_the_benchmark_are_rings_with_their_fragments():
    from csgsynth.csg.evaluate import primitives
    from csgsynth.csg.solids import Ring

    for model in ("167", "168", "169"):
        rings = [p for p in primitives(read_scad(DATA / model / "sketch_final.scad")) if isinstance(p, Ring)]
        assert rings and all(r.fragments == 12 and r.minor_fragments == 12 for r in rings)
