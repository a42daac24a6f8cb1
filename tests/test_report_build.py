"""``csgsynth report``: tables computed from the result files, plots, an HTML page with views."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from csgsynth.bench.store import ResultStore
from csgsynth.csg import Ball, Box, Leaf
from csgsynth.csg.serialize import dumps

CHROMIUM = shutil.which("chromium")


def _results(tmp_path):
    results = tmp_path / "results"
    (results / "trees").mkdir(parents=True)
    store = ResultStore(results / "inversecsg.jsonl")
    trees = {"m1": Leaf(Box.cube([2, 2, 2], center=True)) - Leaf(Ball((1, 1, 1), 1.0)),
             "m2": Leaf(Ball((0, 0, 0), 1.0))}
    nodes = {"m1": 3, "m2": 1}
    for i, (model, tree) in enumerate(trees.items()):
        (results / "trees" / f"{model}.json").write_text(dumps(tree))
        store.append({"model": model, "status": "ok", "nodes": nodes[model], "inversecsg_nodes": 5 + 4 * i,
                      "valid": True, "rel_volume_error": 0.001 * (i + 1), "hausdorff_rel": 0.01,
                      "seconds": 2.0 + i, "timing": {"total": 2.0 + i}, "tree_path": f"trees/{model}.json"})
    store.append({"model": "m3", "status": "timeout", "error": "killed after 5 s"})
    (results / "bsh.json").write_text(json.dumps({"rows": [
        {"model": "m1", "halfspaces": 7, "components": 2, "patches": 9, "samples": 3, "iou": 0.995, "seconds": 1.5}]}))
    return results


def test_report_tables_plots_and_page(tmp_path):
    results = _results(tmp_path)
    out = tmp_path / "report"
    proc = subprocess.run([sys.executable, "-m", "csgsynth.cli", "report", str(results), "-o", str(out),
                           "--published", str(tmp_path / "none.json")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    md = (out / "report.md").read_text()
    assert "Mean nodes: ours 2.0, InverseCSG 7.0" in md  # (3 + 1) / 2 and (5 + 9) / 2
    assert "| m3 | timeout |" in md
    assert "| m1 | 7 | 2 | 9 | 3 | 0.995 | 1.5 |" in md
    for name in ("nodes.png", "runtime.png", "error.png"):
        assert (out / name).stat().st_size > 1000
    page = (out / "report.html").read_text()
    assert page.count("<canvas") == 2 and "difference()" in page  # one view per tree, with its SCAD
    again = subprocess.run([sys.executable, "-m", "csgsynth.cli", "report", str(results), "-o", str(out)],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 2 and "--force" in again.stderr
    if CHROMIUM:
        log = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                              "--disable-component-update", "--disable-sync", "--no-first-run",
                              f"--user-data-dir={tmp_path / 'profile'}", "--enable-logging=stderr", "--v=0",
                              "--dump-dom", (out / "report.html").as_uri()], capture_output=True, text=True, timeout=120)
        assert [line for line in log.stderr.splitlines() if ":CONSOLE" in line] == []


def test_report_without_results_is_a_clear_error(tmp_path):
    (tmp_path / "empty").mkdir()
    proc = subprocess.run([sys.executable, "-m", "csgsynth.cli", "report", str(tmp_path / "empty"), "-o",
                           str(tmp_path / "r")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "no benchmark results" in proc.stderr and "Traceback" not in proc.stderr


def test_minimizer_time_plot_comes_from_the_per_run_records(tmp_path):
    """minimizers.json holds aggregates only; the time-vs-size plot reads the per-run
    JSONL records (a torn last line is skipped) and plots one point per run."""
    from csgsynth.report.build import build_report, load_inputs

    results = tmp_path / "results"
    results.mkdir()
    (results / "minimizers.json").write_text(json.dumps({"shipped": {"qm": {"trees": 2}}}))
    lines = [json.dumps({"minimizer": m, "nodes_in": n, "timing": {"total": t}})
             for m, n, t in (("qm", 7, 0.01), ("ga", 91, 2.5), ("qm", 30, 0.2))]
    (results / "minimizers.shipped.jsonl").write_text("\n".join(lines) + '\n{"minimizer": "qm", "nodes')
    runs = load_inputs(results, None).minimizers["runs"]
    assert sorted((r["minimizer"], r["size"], r["seconds"]) for r in runs) == [("ga", 91, 2.5), ("qm", 7, 0.01), ("qm", 30, 0.2)]
    written = build_report(results, tmp_path / "out", html=False)
    png = tmp_path / "out" / "minimizer_time.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", written
