"""Conformance of every registered minimizer against the brute-force oracle.

Tiny problems are sampled from random trees over a few primitives; every minimizer
must give every CIT its label, the exact ones must reach brute force's node count,
and the DNF heuristics can never beat it. Also: prime implicants against a direct
enumeration, and the DNF node-cost formula against ``node_count``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from csgsynth.csg.evaluate import node_count
from csgsynth.csg.solids import Ball, Box
from csgsynth.csg.surfaces import Plane, Sphere
from csgsynth.csg.tree import Complement, Difference, Intersection, Leaf, Union
from csgsynth.synth.minimizers import (
    MinimizerResult,
    available_minimizers,
    get_minimizer,
    is_valid,
    registered_minimizers,
)
from csgsynth.synth.minimizers.brute import MAX_ATOMS, MAX_POSITIVE
from csgsynth.synth.minimizers.implicants import (
    LiteralTable,
    contains_any,
    coverage,
    cube_weights,
    dnf_nodes,
    dnf_tree,
    is_implicant,
    literal_table,
    prime_implicants,
)
from csgsynth.synth.tree_sampling import sample_tree

DNF_HEURISTICS = {"espresso", "setcover-qubo"}


def _random_tree(rng: np.random.Generator, leaves: int):
    pool = [
        Leaf(Box.from_bounds(rng.uniform(-2, 0, 3), rng.uniform(0.5, 2.5, 3))),
        Leaf(Box.from_bounds(rng.uniform(-2, 0, 3), rng.uniform(0.5, 2.5, 3))),
        Leaf(Ball(tuple(rng.uniform(-1, 1, 3)), float(rng.uniform(0.8, 1.8)))),
        Leaf(Plane(tuple(rng.normal(size=3)), float(rng.uniform(-0.5, 0.5)))),
        Leaf(Sphere(tuple(rng.uniform(-1, 1, 3)), float(rng.uniform(0.5, 1.5)))),
    ]
    nodes = [pool[int(i)] for i in rng.choice(len(pool), size=leaves, replace=False)]
    while len(nodes) > 1:
        a, b = nodes.pop(int(rng.integers(len(nodes)))), nodes.pop(int(rng.integers(len(nodes))))
        op = rng.integers(4)
        nodes.append([Union(a, b), Intersection(a, b), Difference(a, b), Union(a, Complement(b))][op])
    return nodes[0]


def _tiny_problems(count: int):
    rng = np.random.default_rng(7)
    out = []
    while len(out) < count:
        tree = _random_tree(rng, int(rng.integers(2, 5)))
        try:
            problem = sample_tree(tree, samples=3000, seed=len(out))
        except Exception:
            continue
        table = literal_table(problem)
        if 0 < len(table.on) <= MAX_POSITIVE and len(table.atoms) <= MAX_ATOMS and len(table.off):
            out.append(problem)
    return out


TINY = _tiny_problems(8)


@pytest.fixture(scope="module")
def oracle():
    brute = get_minimizer("brute")
    return [brute.minimize(p).nodes for p in TINY]


@pytest.mark.parametrize("name", registered_minimizers())
def test_minimizer_conformance(name, oracle):
    if name not in available_minimizers():
        pytest.skip(f"{name} is not available here")
    minimizer = get_minimizer(name)
    for problem, best in zip(TINY, oracle):
        result = minimizer.minimize(problem, seed=3, time_limit=30.0)
        assert isinstance(result, MinimizerResult)
        assert is_valid(result.tree, problem), name
        assert result.nodes == node_count(result.tree)
        assert "total" in result.info["timing"]
        if minimizer.capabilities.exact:
            assert result.optimal and result.nodes == best, (name, result.nodes, best)
        if name in DNF_HEURISTICS:
            assert result.nodes >= best


@pytest.mark.parametrize("name", registered_minimizers())
def test_time_limit_still_valid(name):
    if name not in available_minimizers() or name == "brute":
        pytest.skip("brute force has no time limit and refuses big problems")
    rng = np.random.default_rng(11)
    boxes = [Leaf(Box.from_bounds(c, c + rng.uniform(0.5, 2.0, 3))) for c in rng.uniform(-3, 3, (7, 3))]
    balls = [Leaf(Ball(tuple(c), 0.9)) for c in rng.uniform(-3, 3, (4, 3))]
    tree = Difference(Union(*boxes[:4], Intersection(boxes[4], balls[0])), Intersection(balls[1], boxes[5]), balls[2])
    tree = Union(tree, Intersection(Union(boxes[6], balls[3]), Complement(balls[0])))
    problem = sample_tree(tree, samples=4000, seed=1)
    result = get_minimizer(name).minimize(problem, seed=0, time_limit=0.02)
    assert is_valid(result.tree, problem)


def _table(on, off) -> LiteralTable:
    a = on.shape[1]
    return LiteralTable(atoms=tuple(Plane((1.0, 0.0, 0.0), float(i)) for i in range(a)), on=on, off=off)


def test_prime_implicants_match_enumeration():
    rng = np.random.default_rng(5)
    for _ in range(20):
        a = int(rng.integers(2, 6))
        minterms = np.array(list(itertools.product((False, True), repeat=a)))
        role = rng.integers(3, size=len(minterms))  # 0 off, 1 on, 2 don't care
        if not (role == 1).any() or not (role == 0).any():
            continue
        table = _table(minterms[role == 1], minterms[role == 0])
        cubes = np.array(list(itertools.product((-1, 0, 1), repeat=a)), dtype=np.int8)
        implicant = is_implicant(cubes, table)
        touches_on = np.array([any(all(c[j] < 0 or c[j] == m[j] for j in range(a)) for m in table.on) for c in cubes])

        def prime(c):
            drops = [c.copy() for j in range(a) if c[j] >= 0]
            for d, j in zip(drops, [j for j in range(a) if c[j] >= 0]):
                d[j] = -1
            return not any(is_implicant(np.array([d]), table)[0] for d in drops)

        expected = {tuple(c) for c, ok, on in zip(cubes, implicant, touches_on) if ok and on and prime(c)}
        found = {tuple(c) for c in prime_implicants(table)}
        assert found == expected


def test_dnf_cost_is_node_count():
    rng = np.random.default_rng(2)
    atoms = (
        Plane((1.0, 0.0, 0.0), 0.0),
        Sphere((0.0, 0.0, 0.0), 1.0),
        Box.from_bounds([0, 0, 0], [1, 1, 1]),
        Ball((1.0, 1.0, 1.0), 0.5),
    )
    table = LiteralTable(atoms=atoms, on=np.zeros((1, 4), bool), off=np.zeros((1, 4), bool))
    for _ in range(200):
        cubes = rng.integers(-1, 2, size=(int(rng.integers(1, 4)), 4)).astype(np.int8)
        cubes = cubes[(cubes >= 0).any(axis=1)]
        if len(cubes) == 0:
            continue
        assert node_count(dnf_tree(cubes, atoms)) == dnf_nodes(cube_weights(cubes, table))


def test_espresso_is_stopped_at_its_time_limit_and_stays_valid():
    """pyeda's Espresso runs in C; under a limit it runs in a child that is killed,
    and the answer is then the (valid) on-set; with time to spare it is Espresso's own."""
    if "espresso" not in available_minimizers():
        pytest.skip("pyeda is not installed")
    import time as _time

    from csgsynth.synth.minimizers import espresso as module

    rng = np.random.default_rng(4)
    on = rng.integers(0, 2, (40, 12)).astype(bool)
    off = rng.integers(0, 2, (60, 12)).astype(bool)
    off = off[~(off[:, None, :] == on[None, :, :]).all(axis=2).any(axis=1)]
    assert np.array_equal(module.espresso_cubes_within(on, off, 30.0), module.espresso_cubes(on, off))
    start = _time.monotonic()
    assert module.espresso_cubes_within(on, off, 0.0) is None
    assert _time.monotonic() - start < 5.0
    problem = _problem_for_espresso()
    result = get_minimizer("espresso").minimize(problem, seed=0, time_limit=1e-6)
    assert result.timed_out and is_valid(result.tree, problem)


def _problem_for_espresso():
    rng = np.random.default_rng(12)
    boxes = [Leaf(Box.from_bounds(c, c + rng.uniform(0.5, 2.0, 3))) for c in rng.uniform(-3, 3, (5, 3))]
    return sample_tree(Union(Difference(boxes[0], boxes[1]), Intersection(boxes[2], boxes[3]), boxes[4]), samples=3000, seed=2)


def test_espresso_runs_in_process_only_when_small_with_time_to_spare(monkeypatch):
    """A small problem with ample time left runs Espresso without the guarding child
    (and gives the child's cover); under a short limit the child still runs and the
    limit still stops it."""
    if "espresso" not in available_minimizers():
        pytest.skip("pyeda is not installed")
    import time as _time

    from csgsynth.synth.minimizers import espresso as module

    problem = _problem_for_espresso()
    table = literal_table(problem)
    short = 0.9 * module.IN_PROCESS_SECONDS  # too little to run unguarded, ample for the child
    assert module.runs_in_process(table.on, table.off, None)
    assert module.runs_in_process(table.on, table.off, module.IN_PROCESS_SECONDS)
    assert not module.runs_in_process(table.on, table.off, short)
    many = np.zeros((module.IN_PROCESS_CELLS + 1, 1), bool)
    assert not module.runs_in_process(many, many[:0], 1e9)

    guarded_calls = []
    real_within = module.espresso_cubes_within

    def guarded(on, off, seconds):
        guarded_calls.append(seconds)
        return real_within(on, off, seconds)

    monkeypatch.setattr(module, "espresso_cubes_within", guarded)
    in_child = get_minimizer("espresso").minimize(problem, seed=0, time_limit=short)
    assert len(guarded_calls) == 1 and guarded_calls[0] <= short
    assert not in_child.timed_out
    stopped = get_minimizer("espresso").minimize(problem, seed=0, time_limit=1e-6)
    assert len(guarded_calls) == 2 and stopped.timed_out and is_valid(stopped.tree, problem)

    def no_child(on, off, seconds):
        raise AssertionError("a small problem with time to spare forked the guarding child")

    monkeypatch.setattr(module, "espresso_cubes_within", no_child)
    start = _time.monotonic()
    in_process = get_minimizer("espresso").minimize(problem, seed=0, time_limit=30.0)
    assert _time.monotonic() - start < module.IN_PROCESS_SECONDS
    assert not in_process.timed_out and is_valid(in_process.tree, problem)
    assert in_process.tree == in_child.tree


def test_literal_table_rows_are_numpys_unique_over_rows():
    """The literal table deduplicates rows with ``group_signs``: its first rows and
    their order are ``np.unique(axis=0)``'s."""
    from csgsynth.geometry.cit import group_signs

    rng = np.random.default_rng(8)
    for n, a in [(0, 3), (4, 0), (1, 1), (40, 7), (60, 64), (30, 130)]:
        rows = rng.random((n, a)) < 0.5
        rows = np.concatenate([rows, rows[::2], rows[:3]])  # repeated rows, first seen early
        first = group_signs(rows)[0]
        distinct = rows[first]
        expected, expected_first = np.unique(rows, axis=0, return_index=True)
        assert np.array_equal(distinct, expected) and np.array_equal(first, expected_first), (n, a)
        assert len(distinct) == len({tuple(r) for r in rows})


def test_containment_over_several_words_of_minterms_and_blocks(monkeypatch):
    """Cube-minterm containment, packed 64 minterms a word and split into blocks of
    cubes, agrees with its definition (every literal of the cube holds)."""
    from csgsynth.synth.minimizers import implicants

    rng = np.random.default_rng(6)
    cubes = rng.integers(0, 2, (300, 70)).astype(np.int8)
    cubes[rng.random(cubes.shape) < 0.94] = -1
    minterms = rng.random((150, 70)) < 0.5
    expected = ((cubes[:, None, :] < 0) | (cubes[:, None, :] == minterms[None, :, :])).all(axis=2)
    assert expected.any(axis=1).any() and not expected.any(axis=1).all()
    for block in (implicants._BLOCK, 64):  # 64 bytes: blocks of two cubes
        monkeypatch.setattr(implicants, "_BLOCK", block)
        assert np.array_equal(coverage(cubes, minterms), expected)
        assert np.array_equal(contains_any(cubes, minterms), expected.any(axis=1))
    assert coverage(cubes, minterms[:0]).shape == (300, 0) and not contains_any(cubes, minterms[:0]).any()


def test_ga_integer_draws_are_randrange():
    """The GA draws integers as ``random.Random.randrange`` did before it was spelled
    out, so a seed still gives the same creatures."""
    import random

    from csgsynth.synth.minimizers.ga import uniform_below

    below, reference = uniform_below(random.Random(9)), random.Random(9)
    bounds = [1, 2, 3, 5, 7, 64, 65, 1000, 2**40 + 3] * 40
    assert [below(n) for n in bounds] == [reference.randrange(n) for n in bounds]
