"""benchmarks/backends.py: the per-segment optimum agreement, totals and table (no solver run)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import backends as bench  # noqa: E402


def _record(path, status, leaves, optimal, seconds):
    return {"path": path, "status": status, "leaves": leaves, "optimal": optimal, "seconds": seconds}


def test_optimum_agreement_counts_only_sat_proven_parts_matched_by_path():
    sat = [_record("0", "split", 0, False, 0.1), _record("0.0", "solved", 4, True, 1.0),
           _record("0.1", "solved", 5, True, 2.0), _record("0.2", "solved", 3, False, 5.0),
           _record("0.3", "solved", 2, True, 1.0)]
    other = [_record("0", "split", 0, False, 0.1), _record("0.0", "solved", 4, False, 3.0),  # reached
             _record("0.1", "solved", 6, False, 1.0),  # larger: not reached
             _record("0.2", "solved", 3, False, 9.0)]  # SAT did not prove this one; 0.3 missing
    a = bench.optimum_agreement(sat, other)
    assert a["known_optimal"] == 2 and a["reached"] == 1
    assert a["sat_seconds"] == pytest.approx(3.0) and a["seconds"] == pytest.approx(4.0)
    assert a["time_ratio"] == pytest.approx(4.0 / 3.0)
    assert bench.optimum_agreement(sat, [_record("0.0", "split", 0, False, 1.0)])["reached"] == 0


def _entry(kind, nodes, valid, fallback, seconds, cpu, **extra):
    return {"kind": kind, "nodes": nodes, "valid": valid, "fallback_segments": fallback, "greedy_kept": 0,
            "seconds": seconds, "cpu_seconds": cpu, **extra}


def test_totals_and_table_show_invalid_trees_and_fallbacks():
    rows = [
        {"model": "001", "methods": {"sat": _entry("backend", 9, True, 0, 1.0, 1.0),
                                     "ga": _entry("backend", 13, False, 2, 4.0, 3.0),
                                     "sat+qm": _entry("minimizer", 7, True, 0, 0.5, 0.5, total_seconds=1.5)}},
        {"model": "002", "methods": {"sat": _entry("backend", 5, True, 1, 2.0, 2.0),
                                     "ga": _entry("backend", 5, True, 0, 1.0, 1.0),
                                     "sat+qm": {"kind": "minimizer", "error": "boom"}}},
    ]
    total = bench.totals(rows)
    assert total["sat"]["nodes"] == 14 and total["sat"]["valid"] == 2 and total["sat"]["fallback_segments"] == 1
    assert total["ga"]["valid"] == 1 and total["ga"]["models_with_fallback"] == 1
    assert total["sat+qm"]["models"] == 1 and total["sat+qm"]["errors"] == 1
    assert total["sat+qm"]["seconds"] == pytest.approx(1.5)
    assert total["sat+qm"]["cpu_seconds"] == pytest.approx(1.0 + 0.5)  # SAT synthesis + the pipeline
    args = type("Args", (), {"argv": ["--models", "001", "002"]})()
    text = bench.markdown(rows, total, args)
    line = next(x for x in text.splitlines() if x.startswith("| 001 |"))
    assert "13 / 4.0 ✗ f2" in line and "7 / 1.5" in line
    assert "error" in next(x for x in text.splitlines() if x.startswith("| 002 |"))
    assert bench.method_order(rows) == ["sat", "ga", "sat+qm"]


@pytest.mark.parametrize("name", ["rows.jsonl", "rows.jsonl.gz"])
def test_results_file_appends_resume_and_the_last_line_of_a_model_counts(tmp_path, name):
    """Each append is one more line (one more gzip member for .gz); read_rows sees every
    model once, its last line, sorted by model."""
    import json

    path = tmp_path / name
    for row in ({"model": "096", "nodes": 21}, {"model": "011", "nodes": 17}, {"model": "096", "nodes": 19}):
        with bench.open_results(path, "a") as handle:
            handle.write(json.dumps(row) + "\n")
    assert bench.read_rows(path) == [{"model": "011", "nodes": 17}, {"model": "096", "nodes": 19}]
    assert (path.read_bytes()[:2] == b"\x1f\x8b") == name.endswith(".gz")
