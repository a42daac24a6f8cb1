"""Problem JSON round trip, and safe output writing."""

import json

import numpy as np
import pytest

from csgsynth.csg import Ball, Box, Leaf, inside, surfaces
from csgsynth.errors import InputError
from csgsynth.geometry.cit import cits_from_samples
from csgsynth.output import atomic_output, write_text
from csgsynth.problem import Problem


def _problem():
    tree = Leaf(Box.cube([2, 2, 2], center=True)) - Leaf(Ball((1, 1, 1), 1.0))
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1.5, 1.5, (5000, 3))
    surf = tuple(surfaces(tree))
    c = cits_from_samples(surf, pts, inside(tree, pts))
    m = len(c.points)
    return Problem(surf, (tree.children[0].primitive,), c.points, c.signs, c.labels, c.counts, c.impurity,
                   np.where(c.labels, 0, -1), np.array([[-1.5] * 3, [1.5] * 3]), {"seed": 0})


def test_problem_round_trip_is_exact_and_byte_stable(tmp_path):
    problem = _problem()
    path = tmp_path / "p.json"
    problem.save(path)
    again = Problem.load(path)
    for name in ("points", "signs", "labels", "counts", "impurity", "segments", "bbox"):
        np.testing.assert_array_equal(getattr(again, name), getattr(problem, name))
    assert again.surfaces == problem.surfaces and again.solids == problem.solids
    again.save(tmp_path / "q.json")
    assert (tmp_path / "q.json").read_bytes() == path.read_bytes()


@pytest.mark.parametrize("mutate,message", [
    (lambda d: d.update(kind="csgsynth.tree"), "not a csgsynth problem"),
    (lambda d: d.update(version=99), "unsupported problem version"),
    (lambda d: d.pop("labels"), "malformed"),
    (lambda d: d["surfaces"][0].update(kind="blob"), "unknown surface kind"),
])
def test_problem_json_errors_name_the_problem(tmp_path, mutate, message):
    data = _problem().to_json()
    mutate(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=message):
        Problem.load(path)


def test_atomic_output_never_leaves_partial_files(tmp_path):
    target = tmp_path / "out.txt"
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash mid-write")
    assert list(tmp_path.iterdir()) == []
    write_text(target, "first")
    with pytest.raises(InputError, match="--force"):
        write_text(target, "second")
    assert target.read_text() == "first"
    write_text(target, "second", force=True)
    assert target.read_text() == "second"
    with pytest.raises(InputError, match="directory does not exist"):
        write_text(tmp_path / "missing" / "x.txt", "x")


def test_outputs_get_the_usual_file_mode(tmp_path):
    import os
    import stat

    old = os.umask(0o022)
    try:
        write_text(tmp_path / "m.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "m.txt").stat().st_mode) == 0o644
