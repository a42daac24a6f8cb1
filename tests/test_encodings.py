"""SAT and SMT encodings agree with brute force on the minimal tree size."""

import numpy as np
import pytest

from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.surfaces import Plane
from csgsynth.csg.tree import Difference, Intersection, Leaf, Union
from csgsynth.encodings.template import Template, literals_from_problem, program_tree, program_values
from csgsynth.encodings import sat
from csgsynth.errors import InputError
from csgsynth.synth.brute import smallest_tree
from csgsynth.synth.cegis import cegis


def _random_problem(seed, n_planes=5, leaves=6, samples=40, min_leaves=1):
    """Random planes, a random tree of ``leaves`` literals, samples labelled by it.

    Draws again until the brute-force minimum has at least ``min_leaves`` leaves.
    """
    rng = np.random.default_rng(seed)
    while True:
        nodes, points, labels = _draw(rng, n_planes, leaves, samples)
        if labels.any() and not labels.all():
            values = np.stack([inside(n, points) for n in nodes], axis=1)
            brute = smallest_tree(nodes, values, labels, max_leaves=leaves)
            if brute.leaves >= min_leaves:
                return nodes, points, values, labels, brute


def _draw(rng, n_planes, leaves, samples):
    planes = [Plane(tuple(rng.normal(size=3)), float(rng.normal() * 0.3)) for _ in range(n_planes)]
    nodes = [Leaf(p) for p in planes] + [Leaf(p.flipped()) for p in planes]
    parts = [nodes[i] for i in rng.integers(0, len(nodes), leaves)]
    while len(parts) > 1:
        a = parts.pop(rng.integers(len(parts)))
        b = parts.pop(rng.integers(len(parts)))
        parts.append([Union, Intersection, Difference][rng.integers(3)](a, b))
    points = rng.uniform(-1, 1, (samples, 3))
    return tuple(nodes), points, inside(parts[0], points)


@pytest.mark.parametrize("seed", range(12))
def test_sat_smt_and_brute_force_agree_on_minimal_size(seed):
    nodes, points, values, labels, brute = _random_problem(seed, min_leaves=3 + seed % 3)
    assert np.array_equal(inside(brute.tree, points), labels)
    for backend in ("sat", "smt"):
        result = cegis(values, labels, backend=backend, max_leaves=6, time_limit=60, seed=seed)
        assert result.solved and result.optimal
        assert result.leaves == brute.leaves, backend
        if result.program is not None:
            assert np.array_equal(program_values(values, result.program), labels)
            tree = program_tree(nodes, result.program)
            assert node_count(tree) == 2 * result.leaves - 1


def test_decoded_tree_classifies_the_problem_points():
    from csgsynth.csg.solids import Ball, Box
    from csgsynth.synth.testing import problem_from_tree

    tree = Leaf(Box.cube([2, 2, 2], center=True)) - Leaf(Ball((1, 1, 1), 0.8))
    problem = problem_from_tree(tree, n=5000, seed=3, extra_solids=[Ball((-1, 0, 0), 0.5)])
    literals = literals_from_problem(problem)
    result = cegis(literals.values, problem.labels, problem.counts, backend="sat", max_leaves=4)
    assert result.solved and result.leaves == 2
    found = program_tree(literals.nodes, result.program)
    assert np.array_equal(inside(found, problem.points), problem.labels)


def test_unsat_below_the_minimum_is_proven_by_the_raw_encoding():
    nodes, points, values, labels, brute = _random_problem(7, min_leaves=4)
    smaller = Template(values.shape[1], brute.leaves - 1)
    session = sat.SatSession(smaller)
    for p in range(len(labels)):
        session.add_sample(p, values[p], bool(labels[p]))
    assert session.solve(60) is False


def test_template_rejects_bad_sizes():
    with pytest.raises(InputError):
        Template(3, 1)
    with pytest.raises(InputError):
        smallest_tree((), np.zeros((2, 1), bool), np.zeros(2, bool))


def _reference_sample_clauses(template, pool, key, row, label):
    """The sample block written out clause by clause from its definition (slow, obvious)."""
    clauses = []
    c = template.n_literals
    for i in range(template.steps):
        v = pool.id(("val", key, i))
        ins = {slot: pool.id(("in", key, i, slot)) for slot in ("a", "b")}
        for slot, x in ins.items():
            for j in template.arguments(i):
                s = pool.id(("arg", i, slot, j))
                if j < c:
                    clauses.append([-s, x] if row[j] else [-s, -x])
                else:
                    w = pool.id(("val", key, j - c))
                    clauses += [[-s, -w, x], [-s, w, -x]]
        a, b = ins["a"], ins["b"]
        u, t, d, r = (pool.id(("op", i, name)) for name in ("union", "intersection", "difference", "reverse_difference"))
        clauses += [[-u, -v, a, b], [-u, v, -a], [-u, v, -b]]
        clauses += [[-t, -v, a], [-t, -v, b], [-t, v, -a, -b]]
        clauses += [[-d, -v, a], [-d, -v, -b], [-d, v, -a, b]]
        clauses += [[-r, -v, b], [-r, -v, -a], [-r, v, -b, a]]
    root = pool.id(("val", key, template.steps - 1))
    clauses.append([root] if label else [-root])
    return clauses


@pytest.mark.parametrize("leaves,literals", [(2, 1), (3, 4), (6, 9)])
def test_sample_clauses_match_the_definition_with_the_same_numbering(leaves, literals):
    rng = np.random.default_rng(leaves)
    template = Template(literals, leaves)
    _, fast_pool = sat.structure_cnf(template)
    _, slow_pool = sat.structure_cnf(template)
    ids = sat._StructureIds(template, fast_pool)
    for key in range(5):
        row = rng.random(literals) < 0.5
        label = bool(key % 2)
        fast = sat.sample_clauses(template, fast_pool, key, row, label, ids)
        assert fast == _reference_sample_clauses(template, slow_pool, key, row, label)
        assert fast_pool.top == slow_pool.top
    assert sat.sample_cnf(template, fast_pool, "x", row, True).clauses == _reference_sample_clauses(template, slow_pool, "x", row, True)


def test_sessions_over_one_template_share_its_structure_and_stay_independent():
    """Two sessions over the same template get the cached structure (the same clauses,
    the same pool), each numbers its own samples' variables from where that pool ends,
    as the pool itself would, and neither sees the other's samples: the shared pool
    is left as it was, and each session decodes a program exact on its own samples."""
    nodes, points, values, labels, brute = _random_problem(11, min_leaves=3)
    template = Template(values.shape[1], brute.leaves)
    first, second = sat.SatSession(template), sat.SatSession(template)
    assert first.pool is second.pool
    top = first.pool.top
    _, reference_pool = sat.structure_cnf(template)
    half = len(labels) // 2
    for p in range(half):
        first.add_sample(p, values[p], bool(labels[p]))
    # the session's block is the definition's, numbered as a private pool would number it
    fresh = sat.SatSession(template)
    assert sat._sample_block(template, fresh._new_id, "k", values[0], True, fresh._ids) == \
        _reference_sample_clauses(template, reference_pool, "k", values[0], True)
    fresh.close()
    flipped = ~labels  # the second session is asked for the complement: it must not see the first's samples
    for p in range(len(labels)):
        second.add_sample(p, values[p], bool(flipped[p]))
    assert first.pool.top == top
    assert first.solve(60) is True and second.solve(60) is True
    got_first = program_values(values, first.program())
    got_second = program_values(values, second.program())
    assert np.array_equal(got_first[:half], labels[:half])
    assert np.array_equal(got_second, flipped)
    first.close()
    second.close()
