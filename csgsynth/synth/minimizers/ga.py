"""Genetic algorithm over CSG trees (Friedrich et al. 5.3.2, operators of Fayolle & Pasko 2016).

A creature is a binary tree over the atoms' literals with union, intersection and
difference nodes, held in prefix order as a tuple of ints (linear GP): literal
``2 * atom`` (the atom) or ``2 * atom + 1`` (its complement), operators ``UNION``,
``INTERSECTION``, ``DIFFERENCE`` (negative). A subtree is a contiguous slice, so
crossover and mutation are slice splices. Fitness, as in the paper::

    f = alpha * f_geo + beta * f_prox + gamma * f_size

``f_geo`` = fraction of positive minterms inside + fraction of negative minterms
outside; ``f_prox`` = P_rec / nodes with P_rec counting, per operator, whether its
operands overlap (on the sampled minterms); ``f_size`` = the size gain normalized over
the current population, ``(max - size) / (max - min)`` (the paper's formula reads
``#rem - #c`` over the population's size range). Evaluation is bit-parallel: every
atom is a Python integer whose bits are the minterms, so a whole tree is evaluated on
all minterms with one integer operation per node.

The population starts from copies of an input tree (here the greedy prime cover,
which is valid) and random trees no larger than it. The result is the smallest tree
seen that classifies every minterm correctly (ties: higher proximity), so it is
never worse than the input tree.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np

from ...csg.tree import Difference, Intersection, Node, Union
from ...errors import InputError
from ...problem import Problem
from . import Capabilities, Deadline, make_result, register, trivial_tree
from .cover import greedy_cover, prime_chart
from .implicants import ABSENT, atom_literal, literal_table


@dataclass(frozen=True)
class GaSettings:
    """The paper's settings (section 6.3.2) are the defaults."""

    population: int = 150
    mutation: float = 0.3
    crossover: float = 0.4
    tournament: int = 2
    alpha: float = 50.0
    beta: float = 1.0
    gamma: float = 10.0
    max_iterations: int = 1000
    stall_iterations: int = 500
    # Children larger than this multiple of the input tree are discarded (bloat control).
    max_size_factor: float = 2.0
    elites: int = 2


@dataclass(frozen=True, eq=False)
class GaOutcome:
    """What a run found.

    Attributes
    ----------
    smallest_valid, largest_valid : tuple or None
        Smallest / largest creature (within the size cap) that classified every
        minterm correctly (None when no creature did: possible only without a
        valid seed).
    iterations : int
    best_fitness : float
    timed_out : bool
    population : tuple of tuple
        The last generation (to continue a run from, e.g. after new minterms).
    """

    smallest_valid: tuple | None
    largest_valid: tuple | None
    iterations: int
    best_fitness: float
    timed_out: bool
    population: tuple = ()


UNION, INTERSECTION, DIFFERENCE = -1, -2, -3


class Scorer:
    """Bit-parallel evaluation of creatures on the minterms.

    Tokens ``2 * j`` and ``2 * j + 1`` are atom ``j`` and its complement (a
    complemented solid costs two nodes as a leaf). :meth:`over_literals` builds a
    scorer whose tokens are plain literal columns instead (one token, one node each).

    Parameters
    ----------
    columns : (n, a) bool
        Atom values on the minterms (positive and negative together).
    labels : (n,) bool
    solid_atoms : (a,) bool
        Complemented solids cost two nodes as a leaf.
    """

    def __init__(self, columns: np.ndarray, labels: np.ndarray, solid_atoms: np.ndarray):
        n = len(labels)
        full = (1 << n) - 1
        literal_bits, literal_size = [], []
        for j in range(columns.shape[1]):
            bits = _bits(columns[:, j])
            literal_bits += [bits, full & ~bits]
            literal_size += [1, 2 if solid_atoms[j] else 1]
        self._setup(literal_bits, literal_size, labels)

    @classmethod
    def over_literals(cls, columns: np.ndarray, labels: np.ndarray) -> "Scorer":
        """A scorer whose token ``j`` is column ``j`` of ``columns`` ``(n, c) bool``, one node."""
        scorer = cls.__new__(cls)
        values = np.asarray(columns, bool)
        scorer._setup([_bits(values[:, j]) for j in range(values.shape[1])], [1] * values.shape[1], labels)
        return scorer

    def _setup(self, literal_bits: list[int], literal_size: list[int], labels: np.ndarray) -> None:
        self.full = (1 << len(labels)) - 1
        self.literal_bits = literal_bits
        self.literal_size = literal_size
        # What evaluate pushes for a leaf token, built once.
        self._leaf_values = [(bits, size, 1) for bits, size in zip(literal_bits, literal_size)]
        self.positive = _bits(labels)
        self.negative = self.full & ~self.positive
        self.n_positive = max(self.positive.bit_count(), 1)
        self.n_negative = max(self.negative.bit_count(), 1)

    @property
    def n_tokens(self) -> int:
        """Leaf tokens a creature may use (``0 .. n_tokens - 1``)."""
        return len(self.literal_bits)

    def evaluate(self, creature: tuple) -> tuple[int, int, int]:
        """``(bits, size, P_rec)`` of a creature."""
        # The GA's hot loop: one integer operation per node besides the overlap test,
        # which intersection and difference reuse (``a & ~b == a ^ (a & b)``).
        stack: list[tuple[int, int, int]] = []
        push, pop = stack.append, stack.pop
        leaf_values = self._leaf_values
        for token in reversed(creature):
            if token >= 0:
                push(leaf_values[token])
                continue
            lb, ls, lp = pop()
            rb, rs, rp = pop()
            overlap = lb & rb
            if token == UNION:
                bits = lb | rb
            elif token == INTERSECTION:
                bits = overlap
            else:
                bits = lb ^ overlap
            push((bits, ls + rs + 1, lp + rp + 1 if overlap else lp + rp))
        return stack[0]

    def geometry(self, bits: int) -> float:
        inside = (bits & self.positive).bit_count() / self.n_positive
        outside = (~bits & self.negative).bit_count() / self.n_negative
        return inside + outside

    def exact(self, bits: int) -> bool:
        return bits & self.full == self.positive


def _bits(column) -> int:
    """A ``(n,) bool`` column as an integer whose bit ``i`` is ``column[i]``."""
    return int.from_bytes(np.packbits(np.asarray(column, bool), bitorder="little").tobytes(), "little")


def subtree_end(creature: tuple, start: int) -> int:
    """End (exclusive) of the subtree that starts at ``start``."""
    need, i = 1, start
    while need:
        need += 1 if creature[i] < 0 else -1
        i += 1
    return i


def uniform_below(rng: random.Random):
    """``below(n)``: a uniform int in ``0 .. n - 1`` (n >= 1) drawn from ``rng``.

    The draw of CPython's ``rng.randrange(n)`` (the fewest random bits that hold
    ``n - 1``, redrawn while too large), written out because the GA makes millions of
    them and ``randrange``'s argument checks cost most of each; it also pins the
    stream of draws, which ``random`` does not promise across Python versions.
    """
    getrandbits = rng.getrandbits

    def below(n: int) -> int:
        k = n.bit_length()
        r = getrandbits(k)
        while r >= n:
            r = getrandbits(k)
        return r

    return below


_OPERATORS = (UNION, INTERSECTION, DIFFERENCE)


def random_tree(rng: random.Random, n_tokens: int, leaves: int) -> tuple:
    """A random creature with ``leaves`` leaves drawn from tokens ``0 .. n_tokens - 1``."""
    return _random_tree(uniform_below(rng), n_tokens, leaves)


def _random_tree(below, n_tokens: int, leaves: int) -> tuple:
    # Prefix order, depth first: a node draws its split and operator, then its left
    # subtree is drawn whole before its right one.
    creature: list[int] = []
    pending = [leaves]
    while pending:
        count = pending.pop()
        if count <= 1:
            creature.append(below(n_tokens))
        else:
            split = 1 + below(count - 1)
            creature.append(_OPERATORS[below(3)])
            pending.append(count - split)
            pending.append(split)
    return tuple(creature)


def splice(creature: tuple, start: int, graft: tuple) -> tuple:
    """``creature`` with the subtree at ``start`` replaced by ``graft``."""
    return creature[:start] + graft + creature[subtree_end(creature, start):]


def evolve(
    scorer: Scorer,
    n_atoms: int | None,
    seeds: list[tuple],
    settings: GaSettings,
    rng: np.random.Generator,
    deadline: Deadline,
    *,
    cap: int | None = None,
    max_leaves: int | None = None,
    stop_when_valid: bool = False,
) -> GaOutcome:
    """Run the GA from ``seeds`` and return what it found.

    Half the first generation is ``seeds`` (cycled), the rest random trees. By
    default the seeds are valid input trees and fix the size limits: ``cap`` (nodes
    of a child) is ``max_size_factor`` times the largest seed, random trees have at
    most as many leaves as it. Pass ``cap`` and ``max_leaves`` to set them instead
    (then the seeds may be any creatures, or none); ``stop_when_valid`` ends the run
    at the first generation in which a creature classifies every minterm.

    ``n_atoms``: atoms of a two-token-per-atom scorer, checked against it (None for
    any scorer; the tokens are ``scorer.n_tokens``). The many scalar draws of
    selection and variation use a :class:`random.Random` seeded from ``rng``
    (numpy's scalar draws cost microseconds each).
    """
    if n_atoms is not None and 2 * n_atoms != scorer.n_tokens:
        raise InputError(f"{n_atoms} atoms do not match a scorer of {scorer.n_tokens} tokens")
    if (cap is None or max_leaves is None) and not seeds:
        raise InputError("evolve needs seed creatures, or an explicit cap and max_leaves")
    rng = random.Random(int(rng.integers(2**63)))
    below = uniform_below(rng)
    n_tokens = scorer.n_tokens
    if cap is None or max_leaves is None:
        seed_size = max(scorer.evaluate(s)[1] for s in seeds)
        cap = max(int(settings.max_size_factor * seed_size), 3) if cap is None else cap
        max_leaves = max((seed_size + 1) // 2, 1) if max_leaves is None else max_leaves
    population = [seeds[i % len(seeds)] for i in range(settings.population // 2)] if seeds else []
    while len(population) < settings.population:
        population.append(_random_tree(below, n_tokens, 1 + below(max_leaves)))
    cache: dict[tuple, tuple[float, int, float, bool]] = {}
    smallest = largest = None
    smallest_key = largest_key = None

    def score(creature):
        nonlocal smallest, largest, smallest_key, largest_key
        hit = cache.get(creature)
        if hit is None:
            bits, size, prox = scorer.evaluate(creature)
            hit = (scorer.geometry(bits), size, prox / size, scorer.exact(bits))
            cache[creature] = hit
            if hit[3]:
                key = (size, -hit[2])
                if smallest_key is None or key < smallest_key:
                    smallest, smallest_key = creature, key
                key = (-size, -hit[2])
                if size <= cap and (largest_key is None or key < largest_key):
                    largest, largest_key = creature, key
        return hit

    for creature in seeds:  # the valid inputs are in the archive even if time runs out at once
        score(creature)
    best_fitness, stall, iteration, timed_out = -np.inf, 0, 0, False
    small = max(max_leaves // 2, 1)
    # Loop invariants as locals: the variation loop below runs ~10^5 times a run.
    uniform, target, rounds = rng.random, settings.population, range(settings.tournament - 1)
    crossover, mutation = settings.crossover, settings.mutation
    stats = None  # the population's scores, carried along with it after the first generation
    for iteration in range(1, settings.max_iterations + 1):
        if deadline.expired():
            timed_out = True
            break
        if stats is None:
            stats = [score(t) for t in population]
        if stop_when_valid and smallest is not None:
            break
        terms = np.array(stats, float).reshape(len(stats), 4)  # f_geo, size, f_prox, exact
        sizes = terms[:, 1]
        span = sizes.max() - sizes.min()
        size_score = (sizes.max() - sizes) / span if span > 0 else np.zeros(len(sizes))
        fitness_array = settings.alpha * terms[:, 0] + settings.beta * terms[:, 2] + settings.gamma * size_score
        top = float(fitness_array.max())
        if top > best_fitness + 1e-12:
            best_fitness, stall = top, 0
        else:
            stall += 1
            if stall >= settings.stall_iterations:
                break
        fitness = fitness_array.tolist()
        order = np.argsort(-fitness_array, kind="stable")
        children = [population[i] for i in order[: settings.elites]]
        child_stats = [stats[i] for i in order[: settings.elites]]
        count = len(population)

        def pick():
            best = below(count)
            for _ in rounds:
                other = below(count)
                if fitness[other] > fitness[best]:
                    best = other
            return population[best]

        while len(children) < target:
            child = pick()
            if uniform() < crossover:
                donor = pick()
                at = below(len(donor))
                child = splice(child, below(len(child)), donor[at:subtree_end(donor, at)])
            if uniform() < mutation:
                child = splice(child, below(len(child)), _random_tree(below, n_tokens, 1 + below(small)))
            if len(child) <= cap:
                hit = score(child)
                if hit[1] <= cap:
                    children.append(child)
                    child_stats.append(hit)
        population, stats = children, child_stats
    return GaOutcome(smallest, largest, iteration, float(best_fitness), timed_out, tuple(population))


def cube_creature(cube: np.ndarray, solid_atoms: np.ndarray) -> tuple:
    """A DNF term as a creature; complemented solids are subtracted."""
    cared = np.flatnonzero(cube != ABSENT)
    plain = [2 * int(j) + (0 if cube[j] == 1 else 1) for j in cared if not (solid_atoms[j] and cube[j] == 0)]
    minus = [2 * int(j) for j in cared if solid_atoms[j] and cube[j] == 0]
    if not plain:
        plain, minus = [minus[0] + 1], minus[1:]
    creature: tuple = (plain[0],)
    for token in plain[1:]:
        creature = (INTERSECTION,) + creature + (token,)
    for token in minus:
        creature = (DIFFERENCE,) + creature + (token,)
    return creature


def union_creature(parts: list[tuple]) -> tuple:
    creature = parts[0]
    for part in parts[1:]:
        creature = (UNION,) + creature + part
    return creature


def creature_tree(creature: tuple, atoms) -> Node:
    """A creature as a CSG tree."""
    stack: list[Node] = []
    build = {UNION: Union, INTERSECTION: Intersection, DIFFERENCE: Difference}
    for token in reversed(creature):
        if token >= 0:
            stack.append(atom_literal(atoms[token // 2], token % 2 == 0))
        else:
            left = stack.pop()
            right = stack.pop()
            stack.append(build[token](left, right))
    return stack[0]


class GeneticAlgorithm:
    name = "ga"
    capabilities = Capabilities(exact=False, time_limit=True, weights=True)

    def __init__(self, settings: GaSettings = GaSettings()):
        self.settings = settings

    def minimize(self, problem: Problem, *, seed: int = 0, time_limit: float | None = None):
        deadline = Deadline(time_limit)
        table = literal_table(problem)
        trivial = trivial_tree(table)
        if trivial is not None:
            return make_result(trivial, optimal=True, timed_out=False, timing={"total": deadline.elapsed()})
        solid = table.solid_atoms
        chart = prime_chart(table, max_cubes=0)  # greedy primes only: the GA's valid input tree
        start_cubes = chart.primes[greedy_cover(chart.cover, chart.weights)]
        start = union_creature([cube_creature(c, solid) for c in start_cubes])
        columns = np.concatenate([table.on, table.off])
        labels = np.r_[np.ones(len(table.on), bool), np.zeros(len(table.off), bool)]
        scorer = Scorer(columns, labels, solid)
        setup = deadline.elapsed()
        outcome = evolve(scorer, len(table.atoms), [start], self.settings, np.random.default_rng(seed), deadline)
        return make_result(
            creature_tree(outcome.smallest_valid, table.atoms),
            optimal=False,
            timed_out=outcome.timed_out,
            timing={"setup": setup, "evolve": deadline.elapsed() - setup, "total": deadline.elapsed()},
            iterations=outcome.iterations,
            start_nodes=scorer.evaluate(start)[1],
        )


register(GeneticAlgorithm())

__all__ = [
    "GaSettings",
    "GaOutcome",
    "Scorer",
    "evolve",
    "UNION",
    "INTERSECTION",
    "DIFFERENCE",
    "subtree_end",
    "splice",
    "random_tree",
    "cube_creature",
    "creature_tree",
    "union_creature",
    "GeneticAlgorithm",
]
