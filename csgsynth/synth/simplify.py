"""Post-processing (InverseCSG 7.1) plus sample-driven pruning (Friedrich et al.).

Steps, each of which keeps every sample's label and never grows ``node_count``:

1. ``merge_similar``: near-equal primitives (same kind, parameters within a relative
   tolerance) become one (kept only if no sample changes its label).
2. ``recognize_solids``: an intersection containing every halfspace of a candidate
   solid (six box planes, a cylinder and its two caps, ...) takes the solid leaf.
3. ``normalize``: flatten nested unions / intersections / differences, drop duplicate
   children (idempotence), absorption ``A ∪ (A ∩ B) = A``, double complement, De
   Morgan where it saves the complement node, ``A ∩ ¬B = A − B``.
4. ``prune``: remove any child whose removal keeps every sample's label, top-down with
   don't-care sets (a union's child only matters where its siblings are all outside).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..csg.evaluate import NodeCounter, inside, node_count
from ..csg.solids import Solid
from ..csg.surfaces import Surface
from ..csg.tree import EMPTY, EVERYTHING, Complement, Difference, Intersection, Leaf, Node, Union, walk
from ..errors import InputError


def simplify(tree: Node, points=None, labels=None, *, solids: Sequence[Solid] = (), merge_tol: float = 1e-6) -> Node:
    """Simplify ``tree``; with samples, also prune what the samples do not need.

    Parameters
    ----------
    tree : Node
    points : (n, 3) float, optional
        Samples whose labels must be kept (default: ``inside(tree, points)``).
    labels : (n,) bool, optional
    solids : sequence of Solid
        Candidates for ``recognize_solids``.
    merge_tol : float
        Relative parameter distance below which primitives are merged.

    Returns
    -------
    tree : Node
        ``node_count`` never above the input's.
    """
    if points is None:
        pts, lab = np.zeros((0, 3)), np.zeros(0, bool)
    else:
        pts = np.asarray(points, float)
        lab = inside(tree, pts) if labels is None else np.asarray(labels, bool)
        if lab.shape != (len(pts),):
            raise InputError(f"labels must have shape ({len(pts)},), got {lab.shape}")
    best = tree
    current = merge_similar(tree, merge_tol)
    if len(pts) and not np.array_equal(inside(current, pts), lab):
        current = tree
    current = normalize(recognize_solids(current, solids))
    if len(pts) and np.array_equal(inside(current, pts), lab):
        current = normalize(prune(current, pts, lab))
        if not np.array_equal(inside(current, pts), lab):  # pragma: no cover - guarded by construction
            return best
    return current if node_count(current) <= node_count(best) else best


# ---------------------------------------------------------------- rebuilding


def _rebuild(tree: Node, leaf_map) -> Node:
    """``tree`` with every leaf replaced by ``leaf_map(leaf)`` (children first)."""
    memo: dict[int, Node] = {}
    for node in walk(tree):
        if isinstance(node, Leaf):
            memo[id(node)] = leaf_map(node)
        else:
            memo[id(node)] = type(node)(*(memo[id(c)] for c in node.children))
    return memo[id(tree)]


def merge_similar(tree: Node, tol: float = 1e-6) -> Node:
    """Replace each primitive by the first earlier one of its kind within ``tol``."""
    kept: list = []
    replace: dict = {}
    for node in walk(tree):
        if not isinstance(node, Leaf):
            continue
        prim = node.primitive
        vector = _param_vector(prim)
        for other, other_vector in kept:
            if type(other) is type(prim) and len(other_vector) == len(vector):
                scale = max(1.0, float(np.max(np.abs(vector))) if len(vector) else 1.0)
                if np.max(np.abs(vector - other_vector), initial=0.0) <= tol * scale:
                    replace[prim] = other
                    break
        else:
            kept.append((prim, vector))
    if not replace:
        return tree
    return _rebuild(tree, lambda leaf: Leaf(replace.get(leaf.primitive, leaf.primitive)))


def _param_vector(prim) -> np.ndarray:
    values: list[float] = []

    def add(value) -> None:
        if isinstance(value, dict):
            for item in value.values():
                add(item)
        elif isinstance(value, (list, tuple)):
            for item in value:
                add(item)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            values.append(float(value))

    add(prim.params())
    return np.asarray(values, float)


def recognize_solids(tree: Node, solids: Sequence[Solid]) -> Node:
    """Intersections holding all of a solid's halfspaces take the solid leaf instead."""
    if not solids:
        return tree
    candidates = [(s, frozenset(Leaf(h) for h in s.halfspaces())) for s in solids]
    memo: dict[int, Node] = {}
    for node in walk(tree):
        kids = tuple(memo[id(c)] for c in node.children)
        if isinstance(node, Intersection):
            children = list(dict.fromkeys(_flat(Intersection, kids)))
            present = set(children)
            for solid, halves in sorted(candidates, key=lambda item: -len(item[1])):
                if len(halves) > 1 and halves <= present:
                    children = [c for c in children if c not in halves] + [Leaf(solid)]
                    present = set(children)
            memo[id(node)] = children[0] if len(children) == 1 else Intersection(*children)
        elif isinstance(node, Leaf):
            memo[id(node)] = node
        else:
            memo[id(node)] = type(node)(*kids)
    return memo[id(tree)]


# ---------------------------------------------------------------- set identities


def _flat(kind, children) -> list[Node]:
    out: list[Node] = []
    for child in children:
        if isinstance(child, kind):
            out.extend(child.children)
        else:
            out.append(child)
    return out


def _is_halfspace_leaf(node: Node) -> bool:
    return isinstance(node, Leaf) and isinstance(node.primitive, Surface)


def _is_compound_complement(node: Node) -> bool:
    """A complement of anything but a halfspace leaf (whose complement is a leaf too)."""
    return isinstance(node, Complement) and not _is_halfspace_leaf(node.child)


def normalize(tree: Node, *, fold_complements: bool = False) -> Node:
    """Apply the label-free set identities bottom-up (see the module docstring).

    ``fold_complements``: also write ``X ∪ ¬A`` as ``¬(A − X)`` and ``A − ¬P`` as
    ``A ∩ P`` (:func:`_union_of_complements`), one node fewer wherever an intersection
    then takes the complement as a subtrahend. Meant for a finished tree: the passes
    between do better on the unfolded form (in the benchmark, folding inside the
    pipeline moved as many models up as down).
    """
    memo: dict[int, Node] = {}
    for node in walk(tree):
        kids = [memo[id(c)] for c in node.children]
        memo[id(node)] = _normalize_node(node, kids, fold_complements)
    result = memo[id(tree)]
    return result if node_count(result) <= node_count(tree) else tree


def _normalize_node(node: Node, kids: list[Node], fold: bool = False) -> Node:
    if isinstance(node, Leaf):
        return node
    if isinstance(node, Complement):
        child = kids[0]
        if isinstance(child, Complement):
            return child.child
        if child is EMPTY:
            return EVERYTHING
        if child is EVERYTHING:
            return EMPTY
        if isinstance(child, Leaf):
            from .naive import literal

            prim = child.primitive
            return literal(prim, False) if isinstance(prim, Surface) else Complement(child)
        return Complement(child)
    if isinstance(node, (Union, Intersection)):
        kind = type(node)
        other = Intersection if kind is Union else Union
        absorbing = EVERYTHING if kind is Union else EMPTY
        children = [c for c in dict.fromkeys(_flat(kind, kids)) if c is not (EMPTY if kind is Union else EVERYTHING)]
        if any(c is absorbing for c in children):
            return absorbing
        # Absorption: A ∪ (A ∩ B) = A, A ∩ (A ∪ B) = A.
        present = set(children)
        children = [c for c in children if not (isinstance(c, other) and any(g in present for g in c.children))]
        if not children:
            return kind()
        if len(children) == 1:
            return children[0]
        if kind is Intersection:
            return _intersection_with_complements(children)
        return _union_of_complements(children, fold)
    if isinstance(node, Difference):
        first = kids[0]
        rest = [c for c in dict.fromkeys(_flat(Union, kids[1:])) if c is not EMPTY]
        if isinstance(first, Difference):  # (A - B) - C = A - B - C
            rest = list(dict.fromkeys(list(first.children[1:]) + rest))
            first = first.children[0]
        if first is EMPTY or any(c is EVERYTHING for c in rest) or first in rest:
            return EMPTY
        if not rest:
            return first
        kept = [c for c in rest if not _is_compound_complement(c)]
        if fold and len(kept) < len(rest):  # A - ¬P = A ∩ P, one node fewer
            taken = [c.child for c in rest if c not in kept]
            first = _normalize_node(Intersection(first, *taken), [first, *taken], fold)
            return Difference(first, *kept) if kept else first
        return Difference(first, *rest)
    raise TypeError(f"unknown node type {type(node).__name__}")  # pragma: no cover


def _intersection_with_complements(children: list[Node]) -> Node:
    """``A ∩ ¬B ∩ ¬C`` as ``A − B − C`` (no complement nodes) when some child is plain."""
    negated = [c.child for c in children if _is_compound_complement(c)]
    plain = [c for c in children if not _is_compound_complement(c)]
    if not negated:
        return Intersection(*children)
    if plain:
        first = plain[0] if len(plain) == 1 else Intersection(*plain)
        return Difference(first, *negated)
    if len(negated) > 1:  # De Morgan: ¬A ∩ ¬B = ¬(A ∪ B) saves complement nodes
        return Complement(Union(*negated))
    return Intersection(*children)


def _union_of_complements(children: list[Node], fold: bool = False) -> Node:
    """De Morgan ``¬A ∪ ¬B = ¬(A ∩ B)`` when at least two children are compound
    complements; with ``fold`` also ``X ∪ ¬A = ¬(A − X)``, one complement node for all
    the compound complements among the children. Never more nodes; the complement of
    a difference is then free wherever an intersection or a difference takes it as an
    operand (``B ∩ (X ∪ ¬A) = B − (A − X)``, one node fewer)."""
    negated = [c.child for c in children if _is_compound_complement(c)]
    if not negated or (len(negated) < 2 and not fold):
        return Union(*children)
    rest = [c for c in children if not _is_compound_complement(c)]
    inner = negated[0] if len(negated) == 1 else Intersection(*negated)
    if not rest:
        return Complement(inner) if len(negated) > 1 else Union(*children)
    return Complement(Difference(inner, *rest))


# ---------------------------------------------------------------- factoring


def factor(tree: Node) -> Node:
    """Common children taken out of unions of intersections, and dually.

    ``(A ∩ B) ∪ (A ∩ C) ∪ D = (A ∩ (B ∪ C)) ∪ D``, and ``(A ∪ B) ∩ (A ∪ C) = A ∪ (B ∩ C)``:
    greedily the child shared by most terms first, recursively inside the new inner
    operator; an exact identity (no samples needed), applied where it lowers
    ``node_count``. Differences are seen as intersections with complements.
    """
    memo: dict[int, Node] = {}
    count = NodeCounter()
    for node in walk(tree):
        kids = [memo[id(c)] for c in node.children]
        if isinstance(node, (Union, Intersection)):
            rebuilt = type(node)(*kids)
            factored = _factor(type(node), kids)
            memo[id(node)] = factored if count(factored) < count(rebuilt) else rebuilt
        elif isinstance(node, Leaf):
            memo[id(node)] = node
        else:
            memo[id(node)] = type(node)(*kids)
    result = normalize(memo[id(tree)])
    return result if node_count(result) < node_count(tree) else tree


def _terms(kind, children: list[Node]) -> list[list[Node]]:
    """Each child of a ``kind`` node as the list of its factors (children of the dual operator)."""
    other = Intersection if kind is Union else Union
    terms = []
    for child in children:
        if isinstance(child, other):
            terms.append(list(dict.fromkeys(child.children)))
        elif kind is Union and isinstance(child, Difference):
            terms.append([child.children[0], *(Complement(c) for c in child.children[1:])])
        else:
            terms.append([child])
    return terms


def _factor(kind, children: list[Node]) -> Node:
    other = Intersection if kind is Union else Union
    terms = _terms(kind, _flat(kind, children))
    while True:
        counts: dict[Node, int] = {}
        for term in terms:
            for factor_ in term:
                counts[factor_] = counts.get(factor_, 0) + 1
        shared = [f for f, count in counts.items() if count > 1]
        if not shared:
            break
        common = max(shared, key=lambda f: counts[f])  # first of the most shared: deterministic
        having = [t for t in terms if common in t]
        rest = [t for t in terms if common not in t]
        if any(len(t) == 1 for t in having):  # absorption: A ∪ (A ∩ B) = A
            merged = [common]
        else:
            inner = [_term_node(other, [f for f in t if f != common]) for t in having]
            merged = [common, _factor(kind, inner)]
        terms = rest + [merged]
    nodes = [_term_node(other, t) for t in terms]
    return nodes[0] if len(nodes) == 1 else kind(*nodes)


def _term_node(kind, factors: list[Node]) -> Node:
    return factors[0] if len(factors) == 1 else kind(*factors)


# ---------------------------------------------------------------- pruning


class _Values:
    """Node values at fixed points, memoized per (hash-consed) node."""

    def __init__(self, points: np.ndarray):
        self.points = points
        self.memo: dict[Node, np.ndarray] = {}

    def __call__(self, node: Node) -> np.ndarray:
        value = self.memo.get(node)
        if value is None:
            value = inside(node, self.points)
            self.memo[node] = value
        return value


def prune(tree: Node, points, labels) -> Node:
    """Remove every child whose removal keeps all ``labels`` at ``points`` (greedy, top-down).

    Parameters
    ----------
    tree : Node
    points : (n, 3) float
    labels : (n,) bool
        Must equal ``inside(tree, points)`` on the samples that matter.

    Returns
    -------
    tree : Node
        Same labels at ``points``; never more nodes.
    """
    pts = np.asarray(points, float)
    lab = np.asarray(labels, bool)
    values = _Values(pts)
    care = np.ones(len(pts), bool)
    if not np.array_equal(values(tree), lab):
        raise InputError("prune needs labels equal to the tree's own values at the points")
    return _prune(tree, care, lab, values)


def _prune(node: Node, care: np.ndarray, required: np.ndarray, values: _Values) -> Node:
    # Invariant: values(node) == required wherever care holds.
    if isinstance(node, Leaf):
        return node
    if isinstance(node, Complement):
        child = _prune(node.child, care, ~required, values)
        return Complement(child)
    if isinstance(node, (Union, Intersection)):
        union = isinstance(node, Union)
        children = sorted(node.children, key=lambda c: -node_count(c))
        kept = list(children)
        # Drop children the others can do without, biggest first.
        for child in children:
            others = [c for c in kept if c is not child]
            combined = _combine(union, others, values, len(care))
            if np.array_equal(combined[care], required[care]):
                kept = others
        result: list[Node] = []
        for i, child in enumerate(kept):
            siblings = result + kept[i + 1:]
            combined = _combine(union, siblings, values, len(care))
            child_care = care & (~combined if union else combined)
            if child_care.any():  # else the siblings decide every constrained sample
                result.append(_prune(child, child_care, required, values))
        if not result:
            return type(node)()
        return result[0] if len(result) == 1 else type(node)(*result)
    if isinstance(node, Difference):
        first, rest = node.children[0], list(node.children[1:])
        kept = sorted(rest, key=lambda c: -node_count(c))
        for child in list(kept):
            others = [c for c in kept if c is not child]
            value = values(first) & ~_combine(True, others, values, len(care))
            if np.array_equal(value[care], required[care]):
                kept = others
        first_care = care & ~_combine(True, kept, values, len(care))
        if not first_care.any():  # everything constrained is subtracted: the difference is empty there
            return EMPTY
        new_first = _prune(first, first_care, required, values)
        result: list[Node] = []
        for i, child in enumerate(kept):
            siblings = result + kept[i + 1:]
            child_care = care & values(new_first) & ~_combine(True, siblings, values, len(care))
            if child_care.any():
                result.append(_prune(child, child_care, ~required, values))
        return new_first if not result else Difference(new_first, *result)
    raise TypeError(f"unknown node type {type(node).__name__}")  # pragma: no cover


def _combine(union: bool, nodes: list[Node], values: _Values, n: int) -> np.ndarray:
    if not nodes:
        return np.zeros(n, bool) if union else np.ones(n, bool)
    out = values(nodes[0]).copy()
    for node in nodes[1:]:
        if union:
            out |= values(node)
        else:
            out &= values(node)
    return out


__all__ = ["simplify", "merge_similar", "recognize_solids", "normalize", "factor", "prune"]
