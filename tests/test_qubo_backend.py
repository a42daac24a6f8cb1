"""The QUBO synthesis backend: penalty rule, ground states, CEGIS with SAT fallback."""

from itertools import combinations

import dimod
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csgsynth.csg.evaluate import inside, leaf_count
from csgsynth.csg.solids import Box
from csgsynth.csg.tree import Difference, Leaf, Union
from csgsynth.encodings.qubo_synthesis import TermCover, candidate_terms, cover_program, cover_qubo, min_cover_cost
from csgsynth.encodings.template import Template, literals_from_problem, program_tree, program_values
from csgsynth.errors import InputError
from csgsynth.synth.backend import get_backend
from csgsynth.synth.brute import smallest_tree
from csgsynth.synth.cegis import cegis
from csgsynth.synth.qubo_backend import qubo_backend
from csgsynth.synth.testing import problem_from_tree


def box(lo, hi):
    return Leaf(Box.from_bounds(np.array(lo, float), np.array(hi, float)))


A = box((-1, -1, -1), (1, 1, 1))
B = box((0.5, -0.5, -1), (2.5, 1.5, 1))
D = box((-0.5, -0.5, 0.3), (0.5, 0.5, 1.3))


def brute_min_dnf(values, labels):
    """Least leaves of a union of intersections of columns fitting the labels, by enumeration.

    Independent of the prime-term enumeration: every conjunction of columns, then
    every subset of the negative-free ones.
    """
    c = values.shape[1]
    pos, neg = values[labels], values[~labels]
    conj = []
    for size in range(1, c + 1):
        for term in combinations(range(c), size):
            cols = list(term)
            if not neg[:, cols].all(axis=1).any() and pos[:, cols].all(axis=1).any():
                conj.append((size, pos[:, cols].all(axis=1)))
    best = None
    for k in range(1, len(conj) + 1):
        for subset in combinations(conj, k):
            if np.any([s[1] for s in subset], axis=0).all():
                cost = sum(s[0] for s in subset)
                best = cost if best is None else min(best, cost)
        if best is not None and best <= k:  # every further subset costs at least k + 1
            break
    return best


@st.composite
def covers(draw):
    """Tiny feasible weighted set covers whose Lucas QUBO has at most 16 variables."""
    r = draw(st.integers(1, 4))
    p = draw(st.integers(1, 3))
    bits = draw(st.lists(st.booleans(), min_size=r * p, max_size=r * p))
    cover = np.array(bits, bool).reshape(r, p)
    for e in range(p):  # every element in some set
        if not cover[:, e].any():
            cover[draw(st.integers(0, r - 1)), e] = True
    weights = np.array(draw(st.lists(st.integers(1, 4), min_size=r, max_size=r)), int)
    return cover, weights


@settings(max_examples=40, deadline=None)
@given(covers())
def test_penalty_rule_ground_states_are_minimum_covers(instance):
    cover, weights = instance
    terms = TermCover(tuple((k,) for k in range(len(weights))), cover, weights, True)
    qubo = cover_qubo(terms)
    assert len(qubo.bqm.variables) <= 16
    assert qubo.penalty > weights.max()  # the stated rule A > B * max w (B = 1)
    samples = dimod.ExactSolver().sample(qubo.bqm)
    optimum = min_cover_cost(terms)
    energies = samples.record.energy
    ground = energies.min()
    assert ground == pytest.approx(optimum)
    for sample, energy in samples.data(["sample", "energy"]):
        picked = qubo.decode(sample)
        cost = int(weights[picked].sum())
        # The objective part is exact and the penalty is never negative.
        assert energy >= cost - 1e-9
        is_cover = bool(cover[picked].any(axis=0).all())
        feasible = is_cover and abs(energy - cost) < 1e-9
        if not feasible:
            assert energy > optimum + 1e-9  # infeasible assignments are never ground states
        if abs(energy - ground) < 1e-9:
            assert is_cover and cost == optimum


@st.composite
def literal_tables(draw):
    """Small labelled literal tables (a consistent labelling: no row is both classes).

    Half of them are closed under complement, as halfspace literals are (then a
    cover always exists); the others are monotone, as solid literals are.
    """
    m = draw(st.integers(2, 7))
    c = draw(st.integers(2, 4))
    rows = draw(st.lists(st.lists(st.booleans(), min_size=c, max_size=c), min_size=m, max_size=m, unique_by=tuple))
    values = np.array(rows, bool)
    if c <= 3 and draw(st.booleans()):
        values = np.concatenate([values, ~values], axis=1)
    labels = np.array(draw(st.lists(st.booleans(), min_size=len(values), max_size=len(values))), bool)
    return values, labels


@settings(max_examples=40, deadline=None)
@given(literal_tables())
def test_ground_state_decodes_to_a_minimal_consistent_union_of_terms(table):
    values, labels = table
    terms = candidate_terms(values, labels, max_size=values.shape[1])
    for term, row in zip(terms.terms, terms.cover):
        inside_term = values[:, list(term)].all(axis=1)
        assert not inside_term[~labels].any() and np.array_equal(inside_term[labels], row) and row.any()
    truncated = candidate_terms(values, labels, max_size=values.shape[1], max_frontier=1)
    assert set(truncated.terms) <= set(terms.terms)
    assert not truncated.complete or set(truncated.terms) == set(terms.terms)
    expected = brute_min_dnf(values, labels) if labels.any() else None
    closed = values.shape[1] % 2 == 0 and np.array_equal(values[:, : values.shape[1] // 2], ~values[:, values.shape[1] // 2 :])
    if closed and labels.any():
        assert terms.feasible  # distinct rows: each positive's full term excludes every negative
    if not labels.any() or not terms.feasible:
        assert expected is None or not labels.any()
        return
    assert terms.complete
    qubo = cover_qubo(terms)
    if len(qubo.bqm.variables) > 18:
        return
    ground = dimod.ExactSolver().sample(qubo.bqm).first
    chosen = tuple(terms.terms[k] for k in qubo.decode(ground.sample))
    program = cover_program(chosen, values.shape[1])
    assert np.array_equal(program_values(values, program), labels)
    assert sum(len(t) for t in chosen) == expected


def test_ground_state_on_a_csg_problem_matches_the_smallest_tree():
    problem = problem_from_tree(Union(A, B), n=300, seed=3)
    lits = literals_from_problem(problem)
    solids = [j for j in range(len(lits.nodes)) if lits.surface_index[j] < 0]
    values = lits.values[:, solids]
    terms = candidate_terms(values, problem.labels, max_size=2)
    qubo = cover_qubo(terms)
    assert len(qubo.bqm.variables) <= 18
    ground = dimod.ExactSolver().sample(qubo.bqm).first
    chosen = tuple(terms.terms[k] for k in qubo.decode(ground.sample))
    tree = program_tree(tuple(lits.nodes[j] for j in solids), cover_program(chosen, len(solids)))
    assert np.array_equal(inside(tree, problem.points), problem.labels)
    brute = smallest_tree([lits.nodes[j] for j in solids], values, problem.labels, max_leaves=3)
    assert leaf_count(tree) == brute.leaves == 2


@pytest.mark.parametrize("tree", [Union(A, B), Difference(Union(A, B), D)], ids=["union", "difference"])
def test_cegis_with_qubo_backend_is_valid_and_as_small_as_sat(tree):
    problem = problem_from_tree(tree, n=3000, seed=1)
    lits = literals_from_problem(problem)
    log = []
    runs = {}
    for name, backend in (("sat", "sat"), ("qubo", qubo_backend(num_reads=16, num_sweeps=200, log=log))):
        r = cegis(lits.values, problem.labels, problem.counts, backend=backend, max_leaves=6, time_limit=60, seed=0)
        assert r.solved
        found = lits.nodes[r.literal] if r.program is None else program_tree(lits.nodes, r.program)
        assert np.array_equal(inside(found, problem.points), problem.labels)
        runs[name] = (r, leaf_count(found))
    assert runs["sat"][0].optimal
    # SAT's optimal size is a lower bound; the QUBO backend with SAT fallback reaches it.
    assert runs["qubo"][1] == runs["sat"][1]
    assert log and all(entry["iterations"] >= 1 for entry in log)


def test_synthesize_with_qubo_backend_gives_a_valid_tree_as_small_as_sat():
    from csgsynth.synth.run import synthesize

    problem = problem_from_tree(Difference(Union(A, B), D), n=2000, seed=4)
    results = {name: synthesize(problem, backend=name, volume_samples=0, seed=0) for name in ("sat", "qubo")}
    for result in results.values():
        assert np.array_equal(inside(result.tree, problem.points), problem.labels)
    assert results["qubo"].metrics["nodes"] == results["sat"].metrics["nodes"]


def test_fallback_to_sat_is_taken_and_recorded_when_no_union_of_terms_fits():
    # A - D over solids only: no solid's complement is a literal, so no union of
    # intersections of {A, D} fits; the QUBO proposal fails and SAT answers.
    problem = problem_from_tree(Difference(A, D), n=2000, seed=2)
    lits = literals_from_problem(problem)
    solids = [j for j in range(len(lits.nodes)) if lits.surface_index[j] < 0]
    log = []
    r = cegis(lits.values[:, solids], problem.labels, problem.counts,
              backend=qubo_backend(num_reads=8, num_sweeps=100, log=log), max_leaves=3, time_limit=30, seed=0)
    assert r.solved and r.leaves == 2 and r.optimal
    assert sum(entry["fallback"] for entry in log) >= 1
    log2 = []
    r2 = cegis(lits.values[:, solids], problem.labels, problem.counts,
               backend=qubo_backend(num_reads=8, num_sweeps=100, fallback=False, log=log2), max_leaves=3, time_limit=30, seed=0)
    assert not r2.solved and all(entry["fallback"] == 0 for entry in log2)


def test_registry_and_bad_input():
    assert get_backend("qubo").name == "qubo"
    assert not get_backend("qubo").proves_optimum
    with pytest.raises(InputError):
        cover_program((), 3)
    with pytest.raises(InputError):
        qubo_backend(num_reads=0).session(Template(3, 2))
    with pytest.raises(InputError):
        candidate_terms(np.zeros((3, 2), bool), np.zeros(2, bool))
    with pytest.raises(InputError):
        cover_qubo(TermCover(((0,),), np.array([[True, False]]), np.array([1]), True))
