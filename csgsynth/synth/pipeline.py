"""The CSG tree optimization pipeline of Friedrich et al. 2020 (their Fig. 1).

1. Sample the tree's halfspaces into CITs labelled by the tree
   (:mod:`csgsynth.synth.tree_sampling`).
2. Redundancy removal (5.1): replace a node by the empty set, by all of space, or by
   one of its children whenever that keeps the label of every sample; fold the
   constants away and cancel double complements; repeat until nothing applies. The
   samples are either the CIT representatives (the paper's CIT-based variant) or the
   octree cell centers of the domain (its hierarchical variant).
3. Dominant halfspace decomposition (5.2): an atom whose inside holds only positive
   CITs is unioned out, one whose outside holds only negative CITs is intersected out
   (and the same for complements), recursively, each time dropping the CITs that the
   atom decides; what is left is the remaining solid.
4. The remaining solid goes to a registered minimizer, and also, as a second
   candidate, to redundancy removal of the tree restricted to the remaining CITs
   (the paper's Φ_rem); the smaller one is kept.
5. Reassembly with the dominant halfspaces, a final redundancy removal, and the
   result is the smaller of that and the step-2 tree (so the pipeline never grows
   a tree).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..csg.evaluate import inside, node_count
from ..csg.solids import Solid
from ..csg.tree import EMPTY, EVERYTHING, Complement, Difference, Intersection, Leaf, Node, Union
from ..errors import InputError
from ..problem import Problem
from .minimizers import MinimizerResult, get_minimizer
from .minimizers.implicants import atom_columns, atom_literal, problem_atoms
from .tree_sampling import hierarchical_samples, restrict, sample_tree

REDUNDANCY_VARIANTS = ("cit", "hierarchical", "none")


# --- folding constructors -------------------------------------------------------------


def make_union(children) -> Node:
    kids = [c for c in children if c is not EMPTY]
    if any(c is EVERYTHING for c in kids):
        return EVERYTHING
    return EMPTY if not kids else kids[0] if len(kids) == 1 else Union(*kids)


def make_intersection(children) -> Node:
    kids = [c for c in children if c is not EVERYTHING]
    if any(c is EMPTY for c in kids):
        return EMPTY
    return EVERYTHING if not kids else kids[0] if len(kids) == 1 else Intersection(*kids)


def make_complement(child: Node) -> Node:
    if child is EMPTY:
        return EVERYTHING
    if child is EVERYTHING:
        return EMPTY
    if isinstance(child, Complement):
        return child.child
    return Complement(child)


def make_difference(first: Node, rest) -> Node:
    rest = [c for c in rest if c is not EMPTY]
    if first is EMPTY or any(c is EVERYTHING for c in rest):
        return EMPTY
    if not rest:
        return first
    if first is EVERYTHING:
        return make_complement(make_union(rest))
    return Difference(first, *rest)


def rebuild(node: Node, children) -> Node:
    """``node``'s operator over new ``children``, with constants folded."""
    if isinstance(node, Union):
        return make_union(children)
    if isinstance(node, Intersection):
        return make_intersection(children)
    if isinstance(node, Complement):
        return make_complement(children[0])
    if isinstance(node, Difference):
        return make_difference(children[0], children[1:])
    return node


def fold(tree: Node) -> Node:
    """Fold empty/full constants and double complements everywhere."""
    memo: dict[int, Node] = {}

    def go(node: Node) -> Node:
        if id(node) not in memo:
            memo[id(node)] = node if isinstance(node, Leaf) else rebuild(node, [go(c) for c in node.children])
        return memo[id(node)]

    return go(tree)


# --- redundancy removal -----------------------------------------------------------------


def occurrences(tree: Node) -> list[tuple[Node, tuple]]:
    """Every ``(subtree, path)`` in preorder; a shared subtree appears once per use."""
    out, stack = [], [(tree, ())]
    while stack:
        node, path = stack.pop()
        out.append((node, path))
        for k in range(len(node.children) - 1, -1, -1):
            stack.append((node.children[k], path + (k,)))
    return out


def _pack(mask: np.ndarray) -> np.ndarray:
    """``(m,) bool`` as ``(ceil(m / 64),) uint64`` bits (padding bits zero)."""
    packed = np.packbits(np.asarray(mask, bool), bitorder="little")
    packed = np.concatenate([packed, np.zeros((-len(packed)) % 8, np.uint8)])
    return packed.view(np.uint64)


class _PackedValues:
    """Inside-bits of nodes on fixed points, cached per (hash-consed) node.

    Bits beyond the last point are garbage; every test masks them with a
    sensitivity, whose padding is zero.
    """

    def __init__(self, points: np.ndarray):
        self.points = points
        self.words = (len(points) + 63) // 64
        self.cache: dict[Node, np.ndarray] = {}

    def __call__(self, node: Node) -> np.ndarray:
        hit = self.cache.get(node)
        if hit is not None:
            return hit
        stack = [node]
        while stack:  # children first, without recursion (trees can be deep)
            top = stack[-1]
            missing = [c for c in top.children if c not in self.cache]
            if missing:
                stack.extend(missing)
                continue
            stack.pop()
            if top in self.cache:
                continue
            self.cache[top] = self._combine(top)
        return self.cache[node]

    def _combine(self, node: Node) -> np.ndarray:
        if isinstance(node, Leaf):
            return _pack(inside(node, self.points))
        kids = [self.cache[c] for c in node.children]
        zeros = np.zeros(self.words, np.uint64)
        if isinstance(node, Union):
            return np.bitwise_or.reduce(kids) if kids else zeros
        if isinstance(node, Intersection):
            return np.bitwise_and.reduce(kids) if kids else ~zeros
        if isinstance(node, Complement):
            return ~kids[0]
        rest = np.bitwise_or.reduce(kids[1:]) if len(kids) > 1 else zeros
        return kids[0] & ~rest


def _child_sensitivity(node: Node, sens: np.ndarray, values: _PackedValues) -> list[np.ndarray]:
    """Where each child's value decides the root, given where ``node``'s does."""
    kids = [values(c) for c in node.children]
    n = len(kids)
    zeros = np.zeros_like(sens)
    if isinstance(node, Complement):
        return [sens]
    if isinstance(node, (Union, Intersection)):
        is_union = isinstance(node, Union)
        combine = np.bitwise_or if is_union else np.bitwise_and
        neutral = zeros if is_union else ~zeros
        prefix = [neutral]
        for k in kids[:-1]:
            prefix.append(combine(prefix[-1], k))
        suffix = [neutral]
        for k in reversed(kids[1:]):
            suffix.append(combine(suffix[-1], k))
        suffix.reverse()
        others = [combine(prefix[i], suffix[i]) for i in range(n)]
        return [sens & ~o if is_union else sens & o for o in others]
    # Difference: first minus the union of the rest.
    rest = kids[1:]
    prefix = [zeros]
    for k in rest[:-1]:
        prefix.append(prefix[-1] | k)
    suffix = [zeros]
    for k in reversed(rest[1:]):
        suffix.append(suffix[-1] | k)
    suffix.reverse()
    any_rest = np.bitwise_or.reduce(rest) if rest else zeros
    out = [sens & ~any_rest]
    out += [sens & kids[0] & ~(prefix[i] | suffix[i]) for i in range(len(rest))]
    return out


def _replace(tree: Node, path: tuple, new: Node) -> Node:
    if not path:
        return new
    kids = list(tree.children)
    kids[path[0]] = _replace(kids[path[0]], path[1:], new)
    return rebuild(tree, kids)


def _first_redundant(tree: Node, care: np.ndarray, values: _PackedValues):
    """The first node in preorder that a constant or one of its children can replace."""
    stack = [(tree, (), care)]
    while stack:
        node, path, s = stack.pop()
        if node is EMPTY or node is EVERYTHING:
            continue
        v = values(node)
        if not (v & s).any():
            return path, EMPTY
        if not (~v & s).any():
            return path, EVERYTHING
        for child in node.children:
            if not ((values(child) ^ v) & s).any():
                return path, child
        if node.children:
            sens = _child_sensitivity(node, s, values)
            for k in range(len(node.children) - 1, -1, -1):
                stack.append((node.children[k], path + (k,), sens[k]))
    return None


def remove_redundancy(tree: Node, points, care: np.ndarray | None = None) -> Node:
    """Drop every node whose removal keeps the label of every (cared-for) point.

    A node is replaced by the empty set, by all of space, or by one of its children
    when that leaves the root's value unchanged wherever the node decides the root
    (its sensitivity, propagated top-down); constants are folded after each change.
    Values are bit-packed and cached per hash-consed node, so a change re-evaluates
    only the nodes on its path.

    Parameters
    ----------
    tree : Node
    points : (m, 3) float
        The samples (CIT representatives or octree cell centers).
    care : (m,) bool, optional
        Only these points must keep their label (default: all).

    Returns
    -------
    tree : Node
        No larger than the input, with the same label at every cared-for point.
    """
    pts = np.asarray(points, dtype=float)
    care_mask = np.ones(len(pts), bool) if care is None else np.asarray(care, bool)
    values = _PackedValues(pts)
    care_bits = _pack(care_mask)
    current = fold(tree)
    while True:
        found = _first_redundant(current, care_bits, values)
        if found is None:
            return current
        path, new = found
        candidate = _replace(current, path, new)
        if node_count(candidate) >= node_count(current):
            return current  # cannot happen (every replacement shrinks); never loop on it
        current = candidate


# --- dominant halfspace decomposition ---------------------------------------------------


@dataclass(frozen=True, eq=False)
class Decomposition:
    """Dominant halfspaces and the remaining solid.

    Attributes
    ----------
    chain : tuple of (str, int, bool)
        ``(operation, atom index, positive)`` in discovery order; operation is
        ``"union"`` or ``"intersection"``; the atom indexes ``atoms``.
    atoms : tuple
        The problem's atoms.
    remaining : (m,) bool
        CITs the remaining solid still has to classify.
    """

    chain: tuple
    atoms: tuple
    remaining: np.ndarray


def dominant_halfspaces(problem: Problem) -> Decomposition:
    """Recursive dominant-halfspace decomposition on the problem's CITs (5.2)."""
    atoms = problem_atoms(problem)
    columns = atom_columns(problem, atoms)
    labels = np.asarray(problem.labels, bool)
    active = np.ones(len(labels), bool)
    chain: list[tuple[str, int, bool]] = []
    used = np.zeros(len(atoms), bool)
    changed = True
    while changed and (active & labels).any() and (active & ~labels).any():
        changed = False
        for j in range(len(atoms)):
            if used[j]:
                continue
            col = columns[:, j]
            for positive in (True, False):
                side = col if positive else ~col
                here = active & side
                away = active & ~side
                if here.any() and not (here & ~labels).any():
                    chain.append(("union", j, positive))
                elif away.any() and not (away & labels).any():
                    chain.append(("intersection", j, positive))
                else:
                    continue
                active = away if chain[-1][0] == "union" else here
                used[j] = changed = True
                break
            if not ((active & labels).any() and (active & ~labels).any()):
                break
    return Decomposition(tuple(chain), tuple(atoms), active)


def assemble(remaining: Node, decomposition: Decomposition) -> Node:
    """Put the dominant halfspaces back around the remaining solid (eq. 2).

    The last atom found is applied first. Consecutive atoms of the same operation
    commute, so each run is applied at once: a union of literals, or an intersection
    of the plain literals minus the complemented solids (a subtraction is one node
    cheaper than a complemented solid). Around a constant remaining solid the first
    single atom may join either kind of run (``∅ ∪ d = W ∩ d``), and it joins the next.
    """
    groups: list[list[tuple[str, int, bool]]] = []
    for step in reversed(decomposition.chain):
        if groups and groups[-1][0][0] == step[0]:
            groups[-1].append(step)
        else:
            groups.append([step])
    tree = remaining
    if (tree is EMPTY or tree is EVERYTHING) and len(groups) > 1 and len(groups[0]) == 1:
        tree = EVERYTHING if groups[1][0][0] == "intersection" else EMPTY
        groups[1] = [(groups[1][0][0], groups[0][0][1], groups[0][0][2])] + groups[1]
        groups = groups[1:]
    for group in groups:
        atoms = [(decomposition.atoms[j], positive) for _, j, positive in group]
        if group[0][0] == "union":
            kids = list(tree.children) if isinstance(tree, Union) else [tree]
            tree = make_union(kids + [atom_literal(a, p) for a, p in atoms])
            continue
        plain = [atom_literal(a, p) for a, p in atoms if p or not isinstance(a, Solid)]
        minus = [Leaf(a) for a, p in atoms if not p and isinstance(a, Solid)]
        kids = list(tree.children) if isinstance(tree, Intersection) else [tree]
        base = make_intersection(kids + plain)
        if isinstance(base, Difference) and minus:
            base, minus = base.children[0], list(base.children[1:]) + minus
        tree = make_difference(base, minus)
    return tree


def remaining_problem(problem: Problem, decomposition: Decomposition) -> Problem:
    """The CITs the remaining solid must classify, over the atoms not used up."""
    spec = problem.meta.get("atoms")
    used = {j for _, j, _ in decomposition.chain}
    if spec is None:
        n_surfaces = len(problem.surfaces)
        spec = {"surfaces": list(range(n_surfaces)), "solids": list(range(len(problem.solids)))}
    order = [("surfaces", i) for i in spec["surfaces"]] + [("solids", i) for i in spec["solids"]]
    kept = {"surfaces": [], "solids": []}
    for j, (kind, i) in enumerate(order):
        if j not in used:
            kept[kind].append(i)
    return restrict(problem, decomposition.remaining, kept)


# --- the pipeline -----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """What :func:`optimize_tree` did.

    Attributes
    ----------
    tree : Node
        The optimized tree (same label as the input on every sample).
    input_nodes, nodes : int
        ``node_count`` before and after.
    problem : Problem
        The sampled CITs of the input tree.
    decomposition : Decomposition
    remaining : Problem
        The remaining solid's CITs.
    minimizer : MinimizerResult or None
        None when the remaining solid was empty or everything.
    candidates : dict
        Node count of each candidate (``"redundancy"``, ``"minimizer"``,
        ``"phi_rem"``, ``"assembled"``).
    chosen : str
        Which candidate became ``tree``.
    valid : bool
        Every CIT representative keeps its label.
    timing : dict
        Seconds per stage and ``"total"``.
    """

    tree: Node
    input_nodes: int
    nodes: int
    problem: Problem
    decomposition: Decomposition
    remaining: Problem
    minimizer: MinimizerResult | None
    candidates: dict
    chosen: str
    valid: bool
    timing: dict = field(default_factory=dict)


def optimize_tree(
    tree: Node,
    *,
    minimizer: str = "setcover-sat",
    redundancy: str = "cit",
    sampling: str = "uniform",
    samples: int = 20_000,
    seed: int = 0,
    time_limit: float | None = None,
    problem: Problem | None = None,
    cost=None,
) -> PipelineResult:
    """Run the whole pipeline on ``tree``.

    Parameters
    ----------
    tree : Node
    minimizer : str
        Registered remaining-solid minimizer.
    redundancy : {"cit", "hierarchical", "none"}
        Samples used by redundancy removal (the paper's two variants) or none.
    sampling : {"uniform", "hierarchical"}
        How the CITs are sampled (:func:`~.tree_sampling.sample_tree`).
    samples : int
    seed : int
    time_limit : float, optional
        Seconds for the minimizer (the rest of the pipeline is polynomial).
    problem : Problem, optional
        Pre-sampled CITs of ``tree`` (skips sampling).
    cost : callable ``Node -> int``, optional
        What the candidates are compared by (default ``node_count``; synthesis passes
        the node count after planes are gathered into solids).
    """
    cost = node_count if cost is None else cost
    if redundancy not in REDUNDANCY_VARIANTS:
        raise InputError(f"unknown redundancy variant {redundancy!r}; use one of {', '.join(REDUNDANCY_VARIANTS)}")
    solver = get_minimizer(minimizer)
    timing: dict[str, float] = {}
    clock = time.monotonic()
    start = clock

    def lap(name: str) -> None:
        nonlocal clock
        now = time.monotonic()
        timing[name] = now - clock
        clock = now

    if problem is None:
        problem = sample_tree(tree, strategy=sampling, samples=samples, seed=seed)
    lap("sample")
    if redundancy == "hierarchical":
        # The octree centers, plus the CITs so that the result stays valid on the problem.
        octree = hierarchical_samples(problem.bbox, float(np.max(problem.bbox[1] - problem.bbox[0])) / 32)
        check_points = np.concatenate([octree, problem.points])
    else:
        check_points = problem.points
    reduced = remove_redundancy(tree, check_points) if redundancy != "none" else fold(tree)
    lap("redundancy")
    decomposition = dominant_halfspaces(problem)
    rest = remaining_problem(problem, decomposition)
    lap("decompose")
    candidates = {"input": node_count(tree), "redundancy": node_count(reduced)}
    result = None
    labels_rest = np.asarray(rest.labels, bool)
    if not labels_rest.any():
        remaining_tree = EMPTY
    elif labels_rest.all():
        remaining_tree = EVERYTHING
    else:
        result = solver.minimize(rest, seed=seed, time_limit=time_limit)
        remaining_tree = result.tree
        candidates["minimizer"] = result.nodes
        phi_rem = remove_redundancy(reduced, problem.points, care=decomposition.remaining)
        candidates["phi_rem"] = node_count(phi_rem)
        if cost(phi_rem) < cost(result.tree):
            remaining_tree = phi_rem
    lap("remaining")
    assembled = remove_redundancy(assemble(remaining_tree, decomposition), problem.points)
    candidates["assembled"] = node_count(assembled)
    final, chosen = (assembled, "assembled") if cost(assembled) <= cost(reduced) else (reduced, "redundancy")
    lap("reassemble")
    timing["total"] = time.monotonic() - start
    valid = bool(np.array_equal(inside(final, problem.points), np.asarray(problem.labels, bool)))
    return PipelineResult(
        tree=final,
        input_nodes=node_count(tree),
        nodes=node_count(final),
        problem=problem,
        decomposition=decomposition,
        remaining=rest,
        minimizer=result,
        candidates=candidates,
        chosen=chosen,
        valid=valid,
        timing=timing,
    )


__all__ = [
    "REDUNDANCY_VARIANTS",
    "make_union",
    "make_intersection",
    "make_complement",
    "make_difference",
    "fold",
    "occurrences",
    "remove_redundancy",
    "Decomposition",
    "dominant_halfspaces",
    "assemble",
    "remaining_problem",
    "PipelineResult",
    "optimize_tree",
]
