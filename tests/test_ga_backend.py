"""The GA synthesis backend: valid CEGIS answers, determinism, no UNSAT claims, fallback."""

import random

import numpy as np
import pytest

from csgsynth.csg.evaluate import inside, leaf_count
from csgsynth.csg.solids import Ball, Box
from csgsynth.csg.tree import Difference, Intersection, Leaf, Union
from csgsynth.encodings.template import Template, literals_from_problem, program_tree, program_values
from csgsynth.errors import InputError, SolverError
from csgsynth.synth import backend as backends
from csgsynth.synth.backend import get_backend
from csgsynth.synth.cegis import cegis
from csgsynth.synth.ga_backend import GaSession, creature_program, ga_backend
from csgsynth.synth.minimizers.ga import GaSettings, Scorer, random_tree
from csgsynth.synth.testing import problem_from_tree


def random_problem(seed: int):
    """Two or three random boxes and a ball combined by random operators, sampled."""
    rng = np.random.default_rng(seed)

    def box():
        lo = rng.uniform(-2, 1, 3)
        return Leaf(Box.from_bounds(lo, lo + rng.uniform(0.6, 2.0, 3)))

    parts = [box() for _ in range(int(rng.integers(2, 4)))] + [Leaf(Ball(tuple(rng.uniform(-1, 1, 3)), float(rng.uniform(0.4, 1.0))))]
    tree = parts[0]
    for part in parts[1:]:
        op = (Union, Intersection, Difference)[int(rng.integers(3))]
        candidate = op(tree, part)
        labels = inside(candidate, rng.uniform(-3, 3, (2000, 3)))
        tree = candidate if labels.any() else Union(tree, part)  # keep it non-empty
    return tree, problem_from_tree(tree, n=2500, seed=seed)


def _cegis_tree(problem, backend, seed=0, max_leaves=8):
    lits = literals_from_problem(problem)
    result = cegis(lits.values, problem.labels, problem.counts, backend=backend, max_leaves=max_leaves,
                   time_limit=120, seed=seed)
    if not result.solved:
        return result, None
    tree = lits.nodes[result.literal] if result.program is None else program_tree(lits.nodes, result.program)
    return result, tree


@pytest.mark.parametrize("seed", range(6))
def test_ga_cegis_tree_gives_every_constrained_sample_its_label(seed):
    truth, problem = random_problem(seed)
    log = []
    result, tree = _cegis_tree(problem, ga_backend(log=log), max_leaves=leaf_count(truth) + 2)
    assert result.solved, result
    assert np.array_equal(inside(tree, problem.points), problem.labels)
    assert leaf_count(tree) <= result.leaves
    # Never more leaves than the largest template tried, and no optimum claimed beyond 2 leaves.
    assert result.optimal == (result.leaves <= 2)
    assert log and sum(entry["found"] for entry in log) >= 1


def test_same_seed_same_tree_and_other_seeds_are_valid_too():
    _, problem = random_problem(11)
    first = _cegis_tree(problem, "ga", seed=3)[1]
    again = _cegis_tree(problem, "ga", seed=3)[1]
    assert first is not None and first is again  # hash-consed trees: identical
    for seed in (4, 5):
        other = _cegis_tree(problem, "ga", seed=seed)[1]
        assert other is not None and np.array_equal(inside(other, problem.points), problem.labels)


def test_creature_program_computes_what_the_scorer_computes():
    rng = np.random.default_rng(0)
    draw = random.Random(0)
    for _ in range(200):
        m, c = int(rng.integers(1, 30)), int(rng.integers(1, 7))
        values = rng.random((m, c)) < 0.5
        labels = rng.random(m) < 0.5
        scorer = Scorer.over_literals(values, labels)
        creature = random_tree(draw, c, draw.randint(1, 6))
        bits, size, _ = scorer.evaluate(creature)
        program = creature_program(creature, c)
        expected = np.array([(bits >> i) & 1 == 1 for i in range(m)], bool)
        assert np.array_equal(program_values(values, program), expected)
        # A tree of k leaves is k - 1 steps (a lone literal: one step l ∪ l) and 2k - 1 nodes.
        assert size == (1 if len(creature) == 1 else 2 * len(program) + 1)
        assert all(s.a <= s.b for s in program)
    with pytest.raises(InputError):
        creature_program((5,), 3)


def _parity(c=3):
    """Odd parity of ``c`` literal columns on every row: needs more than 2 leaves."""
    values = np.array([[(r >> j) & 1 == 1 for j in range(c)] for r in range(2**c)], bool)
    return values, values.sum(axis=1) % 2 == 1


def test_ga_never_claims_unsat_where_sat_proves_it():
    values, labels = _parity()
    sat = cegis(values, labels, backend="sat", max_leaves=2, time_limit=30)
    assert sat.status == "too_large" and sat.proven_lower == 3  # SAT proves 2 leaves impossible
    log = []
    ga = cegis(values, labels, backend=ga_backend(log=log), max_leaves=2, time_limit=30)
    assert ga.status == "too_large" and ga.proven_lower == 2 and not ga.optimal
    assert log and all(entry["found"] == 0 and entry["unknown"] == entry["solves"] >= 1 for entry in log)
    session = GaSession(Template(3, 2))
    for key, (row, label) in enumerate(zip(values, labels)):
        session.add_sample(key, row, bool(label))
    assert session.solve(5.0) is None
    with pytest.raises(SolverError):
        session.program()


def test_synthesize_with_ga_backend_is_valid():
    from csgsynth.synth.run import synthesize

    truth, problem = random_problem(2)
    result = synthesize(problem, backend="ga", volume_samples=0, seed=0)
    assert result.metrics["valid"] and result.metrics["cit_errors"] == 0
    assert np.array_equal(inside(result.tree, problem.points), problem.labels)
    assert result.info["options"]["backend"] == "ga"


def test_a_ga_that_finds_nothing_leaves_algorithm_1_in_place(monkeypatch):
    from csgsynth.synth.run import synthesize

    truth, problem = random_problem(2)
    assert leaf_count(truth) >= 3  # so CEGIS runs at all (the greedy cover has more than 2 leaves)
    log = []
    crippled = ga_backend(settings=GaSettings(population=2, max_iterations=1, stall_iterations=1, elites=1), log=log)
    monkeypatch.setitem(backends.BACKENDS, "ga", crippled)
    result = synthesize(problem, backend="ga", volume_samples=0, seed=0, attempt_time=2, minimizer=None)
    assert np.array_equal(inside(result.tree, problem.points), problem.labels)
    assert log and sum(entry["found"] for entry in log) == 0
    used = [r for r in result.segments if r.used]
    # Every part in the tree is an Algorithm-1 cover: of a failed part (split, its
    # greedy cover smaller than its halves'), a fallback, or proven minimal by size.
    assert used and all(r.status in ("split", "fallback") or r.reason.startswith("greedy cover") for r in used)
    assert any(r.status in ("split", "fallback") for r in used)


def test_registry_and_bad_input():
    backend = get_backend("ga")
    assert backend.name == "ga" and not backend.proves_optimum
    with pytest.raises(InputError):
        ga_backend(settings=GaSettings(population=1)).session(Template(3, 2))
    with pytest.raises(InputError):
        GaSession(Template(3, 2)).add_sample(0, np.zeros(4, bool), True)
