"""benchmarks/robustness.py: one noisy benchmark model gives a valid tree and a full record."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import robustness as bench  # noqa: E402

MODEL = bench.DEFAULT_DATA / "011"


@pytest.mark.skipif(not (MODEL / "csg_high_res.off").exists(), reason="the InverseCSG benchmark is not under ../shared")
def test_noisy_model_gives_a_valid_tree_and_a_full_record():
    record = bench.run_variant(MODEL, "noise1", seed=0, timeout=10.0, volume_samples=20_000)
    assert record["model"] == "011" and record["variant"] == "noise1"
    assert record["valid"] and record["cit_errors"] == 0 and record["volume_errors"] == 0
    assert record["volume_samples"] > 0 and record["nodes"] > 0 and record["surfaces"] > 0
    assert record["rel_volume_error"] is not None and 0 <= record["rel_volume_error"] < 2
    assert record["hausdorff_rel"] is not None and 0 <= record["hausdorff_rel"] < 1
    for key in ("seconds", "fallback_segments", "timed_out", "peak_rss_mb"):
        assert key in record
    assert "011" in bench.markdown_table([record])


def test_largest_surfaces_keeps_the_surfaces_of_most_area_and_renumbers_their_faces():
    from types import SimpleNamespace

    import trimesh

    mesh = trimesh.creation.box()
    order = np.argsort(-np.asarray(mesh.area_faces), kind="stable")
    labels = np.full(len(mesh.faces), -1)
    labels[order[:6]] = 2  # surface 2 holds the most area, then 0, then 1 (one face)
    labels[order[6:10]] = 0
    labels[order[10]] = 1
    detection = SimpleNamespace(surfaces=("a", "b", "c"), face_labels=labels)
    given = bench.largest_surfaces(detection, mesh, 2)
    assert given.surfaces == ("a", "c")
    expected = np.where(labels == 2, 1, np.where(labels == 0, 0, -1))
    assert np.array_equal(given.face_labels, expected)
    assert bench.largest_surfaces(detection, mesh, None).surfaces == ("a", "b", "c")
