"""Determinism: the same input and seed give byte-identical outputs, across ``--jobs``.

``csgsynth synthesize`` runs three times on a small three-segment model (twice with
``--jobs 1``, once with ``--jobs 2``) and must write the same SCAD bytes each time; the
tree must also be right (it agrees with the input program on random points). The
budgets (``--timeout``, ``--attempt-time``) are far above what the model needs, so no
time limit is hit even on a loaded machine (a run that hits one may legitimately
differ). ``csgsynth detect`` runs twice and must write the same problem JSON bytes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from csgsynth.csg.evaluate import bounds, inside
from csgsynth.csg.treeio import read_tree

ROOT = Path(__file__).resolve().parents[1]

MODEL = """\
difference() {
  cube([4, 3, 2], center = true);
  translate([1, 0, 0]) cube([1, 1, 3], center = true);
  cylinder(h = 3, r = 0.6, center = true, $fn = 8);
}
"""


def run_cli(*args) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [sys.executable, "-m", "csgsynth.cli", *map(str, args)],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    return proc


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("determinism") / "part.scad"
    path.write_text(MODEL)
    return path


@pytest.fixture(scope="module")
def synthesized(model) -> dict[str, bytes]:
    outputs = {}
    for name, jobs in (("first", 1), ("second", 1), ("parallel", 2)):
        out = model.parent / f"{name}.scad"
        run_cli("synthesize", model, "-o", out, "--seed", 7, "--jobs", jobs, "--timeout", 300,
                "--attempt-time", 120, "--volume-samples", 0)
        outputs[name] = out.read_bytes()
    return outputs


def test_synthesize_is_byte_identical_across_runs(synthesized):
    assert synthesized["first"] == synthesized["second"]


def test_synthesize_is_byte_identical_across_jobs(synthesized):
    assert synthesized["first"] == synthesized["parallel"]


def test_synthesized_tree_is_the_model(model, synthesized, tmp_path):
    # Guards the two tests above against agreeing on a wrong (e.g. empty) answer.
    out = tmp_path / "result.scad"
    out.write_bytes(synthesized["first"])
    expected, found = read_tree(model), read_tree(out)
    box = bounds(expected)
    points = np.random.default_rng(11).uniform(box[0] - 0.3, box[1] + 0.3, (20_000, 3))
    truth = inside(expected, points)
    assert truth.any() and not truth.all()
    assert np.mean(inside(found, points) != truth) < 0.005


def test_detect_is_byte_identical(model):
    texts = []
    for name in ("a", "b"):
        out = model.parent / f"problem-{name}.json"
        run_cli("detect", model, "-o", out, "--seed", 5, "--quiet")
        texts.append(out.read_bytes())
    assert texts[0] == texts[1]
    problem = json.loads(texts[0])
    assert problem["kind"] == "csgsynth.problem" and any(problem["labels"])


def test_conflict_budgets_make_the_tree_independent_of_solver_speed(monkeypatch):
    """With the default conflict budgets, a solver slowed down 50-fold (as on a loaded
    machine) must give the same tree; wall-clock budgets alone would not."""
    import time as _time

    from csgsynth.csg.serialize import dumps
    from csgsynth.encodings import sat
    from csgsynth.synth.run import synthesize
    from csgsynth.synth.testing import problem_from_tree

    from csgsynth.csg.scad import parse_scad

    problem = problem_from_tree(parse_scad(MODEL), n=20_000, seed=3)
    fast = synthesize(problem, seed=0, volume_samples=0)
    original = sat.SatSession.solve

    def slow(self, time_limit, conflicts=None):
        begin = _time.monotonic()
        answer = original(self, time_limit, conflicts)
        _time.sleep(min(49 * (_time.monotonic() - begin), 0.05))
        return answer

    monkeypatch.setattr(sat.SatSession, "solve", slow)
    slowed = synthesize(problem, seed=0, volume_samples=0)
    assert dumps(slowed.tree) == dumps(fast.tree)
    assert np.array_equal(inside(fast.tree, problem.points), problem.labels)
