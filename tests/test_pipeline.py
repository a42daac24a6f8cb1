"""The optimization pipeline: redundancy removal, dominant halfspaces, reassembly, CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csgsynth.cli import main
from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.solids import Ball, Box
from csgsynth.csg.surfaces import Plane
from csgsynth.csg.tree import Complement, Difference, Intersection, Leaf, Union
from csgsynth.synth.inflate import DATA_SET_1, inflate
from csgsynth.synth.pipeline import assemble, dominant_halfspaces, optimize_tree, remove_redundancy
from csgsynth.synth.tree_sampling import hierarchical_samples, sample_tree

from strategies import trees

DATA = Path(__file__).resolve().parents[1].parent / "shared/benchmarks/inversecsg"

A = Leaf(Box.from_bounds([0, 0, 0], [4, 4, 1]))
B = Leaf(Box.from_bounds([1, 1, 0], [3, 3, 3]))
C = Leaf(Ball((2.0, 2.0, 3.0), 1.2))
H = Leaf(Ball((0.0, 0.0, 0.5), 0.8))
CUT = Leaf(Plane((0.0, 0.0, 1.0), 2.5))
MODEL = Intersection(Difference(Union(A, B, C), H), CUT)


@settings(max_examples=30)
@given(trees(max_leaves=6, halfspaces=False, solids=True), st.integers(0, 1000))
def test_redundancy_removal_keeps_labels_and_never_grows(tree, seed):
    problem = sample_tree(tree, samples=1500, seed=seed)
    reduced = remove_redundancy(tree, problem.points)
    assert np.array_equal(inside(reduced, problem.points), problem.labels)
    assert node_count(reduced) <= node_count(tree)


def test_redundancy_removal_undoes_copies_and_negations():
    tree = Union(Intersection(MODEL, MODEL), Complement(Complement(Intersection(A, Union(A, B)))))
    problem = sample_tree(tree, samples=4000, seed=0)
    reduced = remove_redundancy(tree, problem.points)
    assert node_count(reduced) <= node_count(MODEL)
    assert np.array_equal(inside(reduced, problem.points), problem.labels)


def test_hierarchical_samples_are_coarse_to_fine():
    box = np.array([[0.0, 0, 0], [1, 1, 1]])
    pts = hierarchical_samples(box, 0.2)
    assert np.allclose(pts[0], [0.5, 0.5, 0.5])
    assert len(pts) == 1 + 8 + 64  # levels with cells 1, 1/2, 1/4 (> 0.2)


def test_dominant_halfspaces_solve_a_union_minus_a_hole():
    tree = Difference(Union(A, B), H)
    problem = sample_tree(tree, samples=4000, seed=2)
    dec = dominant_halfspaces(problem)
    labels = problem.labels[dec.remaining]
    assert labels.all() or not labels.any()
    from csgsynth.csg.tree import EMPTY, EVERYTHING

    rebuilt = assemble(EVERYTHING if labels.all() and len(labels) else EMPTY, dec)
    assert np.array_equal(inside(rebuilt, problem.points), problem.labels)
    assert node_count(rebuilt) <= node_count(tree)


@pytest.mark.parametrize("minimizer", ["setcover-sat", "espresso", "qm", "setcover-qubo", "ga"])
def test_pipeline_recovers_inflated_model(minimizer):
    inflated = inflate(MODEL, DATA_SET_1, seed=4).tree
    result = optimize_tree(inflated, minimizer=minimizer, samples=6000, seed=1)
    assert result.valid
    assert np.array_equal(inside(result.tree, result.problem.points), inside(inflated, result.problem.points))
    assert result.nodes <= node_count(inflated)
    if minimizer == "setcover-sat":
        assert result.nodes <= node_count(MODEL)


@pytest.mark.parametrize("redundancy", ["cit", "hierarchical", "none"])
@pytest.mark.parametrize("sampling", ["uniform", "hierarchical"])
def test_pipeline_variants_are_valid(redundancy, sampling):
    result = optimize_tree(MODEL, redundancy=redundancy, sampling=sampling, samples=30000, seed=0)
    assert result.valid and result.nodes <= node_count(MODEL)


def test_minimize_command(tmp_path):
    from csgsynth.csg.scad import read_scad
    from csgsynth.csg.scad_writer import write_scad

    src = tmp_path / "in.scad"
    src.write_text(write_scad(inflate(MODEL, DATA_SET_1, seed=1).tree))
    out = tmp_path / "out.scad"
    assert main(["minimize", str(src), "-o", str(out), "--samples", "4000"]) == 0
    tree = read_scad(out)
    pts = np.random.default_rng(0).uniform(-1, 5, (4000, 3))
    agree = inside(tree, pts) == inside(MODEL, pts)
    assert agree.mean() > 0.99  # equal on every sample; unsampled slivers may differ
    assert main(["minimize", str(src), "-o", str(out)]) == 2  # exists, no --force
    assert main(["minimize", str(src), "-o", str(tmp_path / "x.scad"), "--minimizer", "nope"]) == 2
    assert main(["inflate", str(src), "-o", str(tmp_path / "big.json"), "--seed", "2"]) == 0


@pytest.mark.benchmark_data
def test_shipped_tree_is_reduced_without_changing_labels():
    path = DATA / "096" / "sketch_final.scad"
    if not path.exists():
        pytest.skip("benchmark data not present")
    from csgsynth.csg.scad import read_scad

    tree = read_scad(path)
    result = optimize_tree(tree, samples=20000, seed=0)
    assert result.valid and result.nodes <= node_count(tree)


def test_backends_lists_every_minimizer(capsys):
    from csgsynth.synth.minimizers import registered_minimizers

    assert main(["backends"]) == 0
    listing = capsys.readouterr().out
    for name in registered_minimizers():
        assert any(line.split()[1:2] == [name] and line.split()[2] in ("yes", "no") for line in listing.splitlines()[2:])
