"""`csgsynth synthesize`: --backend (incl. ga), --minimizer, and end-to-end BSH output."""

import json
from pathlib import Path

import numpy as np
import pytest

from csgsynth.bsh.format import Bsh
from csgsynth.bsh.solid import extract_bsh
from csgsynth.cli import main
from csgsynth.csg.evaluate import bounds, inside
from csgsynth.csg.solids import Box
from csgsynth.csg.tree import Leaf
from csgsynth.csg.treeio import read_tree
from csgsynth.synth import backend as backend_registry
from csgsynth.synth.testing import problem_from_tree

PLATE = Path(__file__).resolve().parent / "fixtures" / "plate.scad"


def _iou(tree, solid, n=100_000, seed=0):
    box = bounds(tree)
    pts = np.random.default_rng(seed).uniform(box[0], box[1], size=(n, 3))
    a, b = inside(tree, pts), solid.inside(pts)
    return np.count_nonzero(a & b) / np.count_nonzero(a | b)


@pytest.fixture(scope="module")
def plate_outputs(tmp_path_factory):
    """The plate synthesized once with a tree and a BSH output, once with the BSH as -o."""
    folder = tmp_path_factory.mktemp("plate")
    both = main(["synthesize", str(PLATE), "-o", str(folder / "tree.json"), "--bsh", str(folder / "both.bsh.json"),
                 "--volume-samples", "50000", "--report", str(folder / "report.json")])
    alone = main(["synthesize", str(PLATE), "-o", str(folder / "alone.bsh.json"), "--volume-samples", "0"])
    return folder, both, alone


def test_bsh_output_is_valid_json_whose_extraction_matches_the_tree(plate_outputs):
    folder, both, alone = plate_outputs
    assert both == 0 and alone == 0
    tree = read_tree(folder / "tree.json")
    report = json.loads((folder / "report.json").read_text())
    assert report["metrics"]["valid"] and report["metrics"]["cit_errors"] == 0
    data = json.loads((folder / "both.bsh.json").read_text())
    assert data["kind"] == "csgsynth.bsh" and data["samples"]
    solid = extract_bsh(Bsh.load(folder / "both.bsh.json"))
    assert _iou(tree, solid) >= 0.99
    # -o shape.bsh.json writes the same BSH (and no tree): the run is seeded.
    assert (folder / "alone.bsh.json").read_text() == (folder / "both.bsh.json").read_text()
    assert not any(p.suffix == ".tmp" for p in folder.iterdir())


def test_existing_outputs_are_kept_without_force(plate_outputs, capsys):
    folder, _, _ = plate_outputs
    before = (folder / "alone.bsh.json").read_bytes()
    assert main(["synthesize", str(PLATE), "-o", str(folder / "alone.bsh.json")]) == 2
    assert (folder / "alone.bsh.json").read_bytes() == before
    # One existing output stops the run before any work: the new tree is not written either.
    assert main(["synthesize", str(PLATE), "-o", str(folder / "new.json"), "--bsh", str(folder / "alone.bsh.json")]) == 2
    assert not (folder / "new.json").exists()
    assert (folder / "alone.bsh.json").read_bytes() == before
    assert "output exists" in capsys.readouterr().err


@pytest.mark.parametrize("output, extra, message", [
    ("out.bsh.json", ["--minimizer", "nope"], "unknown minimizer"),
    ("out.json", ["--bsh", "shape.scad"], "BSH file is JSON"),
    ("out.bsh.json", ["--bsh", "second.bsh.json"], "already the BSH output"),
    ("out.bsh.json", ["--bsh-resolution", "4"], "at least 8"),
    ("out.json", ["--bsh", "out.json"], "same file"),
    ("out.txt", [], "unknown output extension"),
], ids=["minimizer", "bsh-suffix", "two-bsh", "resolution", "same-file", "extension"])
def test_bad_options_are_exit_2_before_any_work(tmp_path, capsys, output, extra, message):
    extra = [str(tmp_path / e) if "." in e else e for e in extra]
    assert main(["synthesize", str(PLATE), "-o", str(tmp_path / output), *extra]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_backend_and_minimizer_reach_synthesize(tmp_path):
    truth = Leaf(Box.from_bounds((0, 0, 0), (2, 1, 1))) - Leaf(Box.from_bounds((0.5, 0.2, 0.5), (1.5, 0.8, 2)))
    problem = problem_from_tree(truth, n=3000, seed=1)
    source = tmp_path / "problem.json"
    problem.save(source)
    for backend, minimizer, expected in (("ga", "none", None), ("sat", "setcover-sat", "setcover-sat")):
        out, report = tmp_path / f"{backend}.json", tmp_path / f"{backend}.report.json"
        assert main(["synthesize", str(source), "-o", str(out), "--backend", backend, "--minimizer", minimizer,
                     "--report", str(report)]) == 0
        options = json.loads(report.read_text())["info"]["options"]
        assert options["backend"] == backend and options["minimizer"] == expected
        assert np.array_equal(inside(read_tree(out), problem.points), problem.labels)


def test_cli_backend_choices_are_the_registry(capsys):
    names = backend_registry.backend_names()
    for name in names:
        assert backend_registry.get_backend(name).name == name
    assert set(backend_registry.BACKENDS) == set(names)
    with pytest.raises(SystemExit):
        main(["synthesize", "--help"])
    assert "{" + ",".join(names) + "}" in capsys.readouterr().out


def test_no_greedy_path_reaches_synthesize(tmp_path):
    truth = Leaf(Box.from_bounds((0, 0, 0), (2, 1, 1))) - Leaf(Box.from_bounds((0.5, 0.2, 0.5), (1.5, 0.8, 2)))
    problem = problem_from_tree(truth, n=3000, seed=1)
    source = tmp_path / "problem.json"
    problem.save(source)
    for flag, expected, complement in (([], True, True), (["--no-greedy-path"], False, False),
                                       (["--no-complement-path"], True, False)):
        out, report = tmp_path / f"{flag}.json", tmp_path / f"{flag}.report.json"
        assert main(["synthesize", str(source), "-o", str(out), "--report", str(report), *flag]) == 0
        data = json.loads(report.read_text())
        assert data["info"]["options"]["greedy_path"] is expected
        assert data["info"]["options"]["complement_path"] is complement
        assert (data["metrics"]["greedy_nodes"] is not None) is expected
        assert (data["metrics"]["complement_nodes"] is not None) is complement
        assert np.array_equal(inside(read_tree(out), problem.points), problem.labels)


def test_no_merge_reaches_synthesize(tmp_path):
    truth = Leaf(Box.from_bounds((0, 0, 0), (2, 1, 1))) - Leaf(Box.from_bounds((0.5, 0.2, 0.5), (1.5, 0.8, 2)))
    problem = problem_from_tree(truth, n=3000, seed=1)
    source = tmp_path / "problem.json"
    problem.save(source)
    for flag, merge in (([], True), (["--no-merge"], False)):
        out, report = tmp_path / f"{flag}.json", tmp_path / f"{flag}.report.json"
        assert main(["synthesize", str(source), "-o", str(out), "--report", str(report), *flag]) == 0
        data = json.loads(report.read_text())
        assert data["info"]["options"]["merge"] is merge
        assert bool(data["info"]["merge"]) is merge  # the merge record exists only when it ran
        assert data["metrics"]["nodes"] <= data["metrics"]["nodes_before_merge"]
        assert np.array_equal(inside(read_tree(out), problem.points), problem.labels)
