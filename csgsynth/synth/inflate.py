"""The inflation generator of Friedrich et al. (6.1): redundant trees from minimal ones.

Each iteration picks one operator (with probability proportional to its weight) and
applies it at a random position of the tree:

``CSI``  copied subtree insertion: ``X -> X ∪ X`` or ``X -> X ∩ X``;
``DNI``  double negation insertion: ``X -> ~~X``;
``DLI``  distributive law: ``A ∩ (B ∪ C) -> (A ∩ B) ∪ (A ∩ C)`` or
         ``A ∪ (B ∩ C) -> (A ∪ B) ∩ (A ∪ C)`` at a random node of that form;
``ALI``  absorption law: ``X -> X ∪ (X ∩ B)`` or ``X -> X ∩ (X ∪ B)``, ``B`` a random
         subtree of the tree;
``GRI``  GA-based redundancy insertion: the GA of :mod:`.minimizers.ga` run with
         negative size and proximity weights on a random subtree over at most
         ``gri_max_atoms`` primitives, scored on the *full* truth table of those
         primitives, so the bigger subtree it returns is the same Boolean function
         and the same solid.

Every operator keeps the solid exactly, so the inflated tree has the same label at
every point and its minimum is at most the input's size. Data set 1 of the paper is
``DATA_SET_1`` (10 iterations, all operators equally likely), data set 2 is
``DATA_SET_2`` (20 iterations of GRI only).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..csg.evaluate import node_count, primitives
from ..csg.surfaces import Surface
from ..csg.tree import Complement, Difference, Intersection, Leaf, Node, Union
from ..errors import InputError
from .minimizers import Deadline
from .pipeline import occurrences
from .minimizers.ga import INTERSECTION, UNION, GaSettings, Scorer, creature_tree, evolve

OPERATORS = ("CSI", "DNI", "DLI", "ALI", "GRI")


@dataclass(frozen=True)
class InflationSettings:
    """``(N_iter, P_CSI, P_DNI, P_DLI, P_ALI, P_GRI)`` of the paper, plus GRI's budget."""

    iterations: int = 10
    weights: tuple[float, float, float, float, float] = (1.0, 1.0, 1.0, 1.0, 1.0)
    gri_max_atoms: int = 6
    gri_settings: GaSettings = GaSettings(
        population=40, alpha=50.0, beta=-1.0, gamma=-10.0, max_iterations=30, stall_iterations=15, max_size_factor=1.5
    )

    def __post_init__(self):
        w = np.asarray(self.weights, float)
        if w.shape != (5,) or np.any(w < 0) or w.sum() <= 0:
            raise InputError(f"inflation weights must be 5 non-negative numbers, not all zero, got {self.weights}")
        if self.iterations < 0:
            raise InputError(f"inflation iterations must be >= 0, got {self.iterations}")


DATA_SET_1 = InflationSettings(iterations=10, weights=(1.0, 1.0, 1.0, 1.0, 1.0))
DATA_SET_2 = InflationSettings(iterations=20, weights=(0.0, 0.0, 0.0, 0.0, 1.0))
DATA_SETS = {"1": DATA_SET_1, "2": DATA_SET_2}


@dataclass(frozen=True, eq=False)
class Inflation:
    """An inflated tree and what was done.

    Attributes
    ----------
    tree : Node
    original_nodes, nodes : int
    operations : tuple of str
        The operator applied at each iteration (``"-"`` when none applied).
    """

    tree: Node
    original_nodes: int
    nodes: int
    operations: tuple


def replace_path(tree: Node, path: tuple, new: Node) -> Node:
    """``tree`` with the subtree at ``path`` replaced (no simplification)."""
    if not path:
        return new
    kids = list(tree.children)
    kids[path[0]] = replace_path(kids[path[0]], path[1:], new)
    return type(tree)(*kids)


def _copied_subtree(tree, rng, settings):
    node, path = _pick(occurrences(tree), rng)
    op = Union if rng.random() < 0.5 else Intersection
    return replace_path(tree, path, op(node, node))


def _double_negation(tree, rng, settings):
    node, path = _pick(occurrences(tree), rng)
    return replace_path(tree, path, Complement(Complement(node)))


def _distributive(tree, rng, settings):
    sites = []
    for node, path in occurrences(tree):
        if isinstance(node, (Union, Intersection)) and len(node.children) >= 2:
            inner = Intersection if isinstance(node, Union) else Union
            sites += [(node, path, k) for k, c in enumerate(node.children) if isinstance(c, inner) and c.children]
    if not sites:
        return None
    node, path, k = sites[int(rng.integers(len(sites)))]
    outer, inner = type(node), type(node.children[k])
    others = [c for i, c in enumerate(node.children) if i != k]
    a = others[0] if len(others) == 1 else outer(*others)
    return replace_path(tree, path, inner(*(outer(a, c) for c in node.children[k].children)))


def _absorption(tree, rng, settings):
    nodes = occurrences(tree)
    node, path = _pick(nodes, rng)
    other, _ = _pick(nodes, rng)
    new = Union(node, Intersection(node, other)) if rng.random() < 0.5 else Intersection(node, Union(node, other))
    return replace_path(tree, path, new)


def _ga_redundancy(tree, rng, settings):
    sites = [(n, p) for n, p in occurrences(tree) if n.children and len(primitives(n)) <= settings.gri_max_atoms]
    if not sites:
        return None
    node, path = _pick(sites, rng)
    atoms = primitives(node)
    index = {a: i for i, a in enumerate(atoms)}
    seed_creature = node_creature(node, index)
    # The full truth table of the subtree's primitives: equality there is equality as sets.
    table = np.array(list(itertools.product((False, True), repeat=len(atoms))), dtype=bool).reshape(-1, len(atoms))
    solid = np.array([not isinstance(a, Surface) for a in atoms], bool)
    probe = Scorer(table, np.zeros(len(table), bool), solid)
    bits = probe.evaluate(seed_creature)[0]
    labels = np.array([(bits >> i) & 1 == 1 for i in range(len(table))], dtype=bool)
    scorer = Scorer(table, labels, solid)
    outcome = evolve(scorer, len(atoms), [seed_creature], settings.gri_settings, rng, Deadline(None))
    bigger = creature_tree(outcome.largest_valid, atoms)
    if node_count(bigger) <= node_count(node):
        return None
    return replace_path(tree, path, bigger)


def node_creature(node: Node, index: dict, negate: bool = False) -> tuple:
    """A tree as a GA creature over ``index``'d primitives (complements pushed to leaves)."""
    if isinstance(node, Leaf):
        return (2 * index[node.primitive] + (1 if negate else 0),)
    if isinstance(node, Complement):
        return node_creature(node.child, index, not negate)
    kids = node.children
    if isinstance(node, Difference):
        # a - b - c = a ∩ ~b ∩ ~c; its complement is ~a ∪ b ∪ c.
        parts = [node_creature(kids[0], index, negate)] + [node_creature(k, index, not negate) for k in kids[1:]]
        op = UNION if negate else INTERSECTION
    else:
        if not kids:
            raise InputError("cannot inflate a tree with an empty union or intersection inside")
        op = UNION if isinstance(node, Union) != negate else INTERSECTION
        parts = [node_creature(k, index, negate) for k in kids]
    creature = parts[0]
    for part in parts[1:]:
        creature = (op,) + creature + part
    return creature


def _pick(items, rng):
    return items[int(rng.integers(len(items)))]


_APPLY = {"CSI": _copied_subtree, "DNI": _double_negation, "DLI": _distributive, "ALI": _absorption, "GRI": _ga_redundancy}


def inflate(tree: Node, settings: InflationSettings = DATA_SET_1, *, seed: int = 0) -> Inflation:
    """Make ``tree`` redundant with the paper's operators; the solid is unchanged.

    Parameters
    ----------
    tree : Node
    settings : InflationSettings
        ``DATA_SET_1`` or ``DATA_SET_2`` for the paper's data sets.
    seed : int

    Returns
    -------
    Inflation
    """
    rng = np.random.default_rng(seed)
    weights = np.asarray(settings.weights, float)
    probabilities = weights / weights.sum()
    applied = []
    current = tree
    for _ in range(settings.iterations):
        # Try the drawn operator first, then the others, until one applies here.
        first = int(rng.choice(len(OPERATORS), p=probabilities))
        order = [first] + [int(i) for i in rng.permutation(len(OPERATORS)) if i != first and weights[i] > 0]
        for i in order:
            result = _APPLY[OPERATORS[i]](current, rng, settings)
            if result is not None:
                current = result
                applied.append(OPERATORS[i])
                break
        else:
            applied.append("-")
    return Inflation(current, node_count(tree), node_count(current), tuple(applied))


__all__ = [
    "OPERATORS",
    "InflationSettings",
    "DATA_SET_1",
    "DATA_SET_2",
    "DATA_SETS",
    "Inflation",
    "replace_path",
    "node_creature",
    "inflate",
]
