"""Term merging: a local search over the union terms of a finished tree.

Divide and conquer proves each part's tree minimal for *that part*, but the union of
part optima is not the optimum of the whole: two neighbouring parts may share one
long beam, or a pair of blocks and the slot between them may be one block minus
another (InverseCSG's model 096: ``(A ∪ B) − C`` where our parts needed five leaves).
``merge_terms`` revisits every union of the finished tree, largest first: for every
connected group of two or three neighbouring terms (:func:`_adjacency`) it asks CEGIS
for one term with fewer leaves than the group that covers what only the group covered
and nothing it must not, and keeps the first that makes the whole tree smaller. What
the other terms cover is a don't-care, so the new term may overlap it.

The literals are the problem's (solids and halfspaces), the terms' own leaves, and
every box among them *extended* to the outermost parallel plane of the problem along
one or both directions of an axis: a beam that runs through the whole part is one
leaf, as InverseCSG writes it (its cubes reaching ±18.1), but ends on the model's
own outer plane rather than far outside it, so the tree's solid stays where the
mesh is.

What a union must be, and where, comes from the tree around it (:func:`context`): in
the complement form, the box minus a union, the union must hold the negatives inside
the box and no positive; under an intersection with the sampled box (the clip of an
unbounded tree) it matters only inside the box. Every accepted merge keeps every CIT's label (checked on all of them) and strictly
lowers :func:`~csgsynth.csg.evaluate.node_count`.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from ..csg.evaluate import inside, node_count
from ..csg.solids import Box
from ..csg.surfaces import Plane
from ..csg.tree import EMPTY, EVERYTHING, Leaf, Node, Union, walk
from ..encodings.template import distinct_columns, literals_from_problem, program_tree
from ..problem import Problem
from .cegis import cegis

# SAT conflicts per group attempt (half of it per leaf count): small groups are small
# templates, and an attempt that needs more is rarely the one that pays.
GROUP_CONFLICTS = 4000
# Terms touch when the boxes of the CIT points they alone cover are at most this
# fraction of the problem's diagonal apart.
TOUCH = 0.1
# Wall-clock safety net per group attempt (seconds).
GROUP_TIME = 5.0
PARALLEL_COS = 1.0 - 1e-9


@dataclass
class MergeReport:
    """What :func:`merge_terms` did: groups tried, merges kept, nodes before / after."""

    tried: int = 0
    merged: list = field(default_factory=list)
    before: int = 0
    after: int = 0
    seconds: float = 0.0
    stopped: str = ""

    def to_json(self) -> dict:
        return {"tried": self.tried, "merged": self.merged, "before": self.before, "after": self.after,
                "seconds": round(self.seconds, 3), "stopped": self.stopped}


def box_extensions(box: Box, planes) -> list[Box]:
    """``box`` with one or both faces of an axis moved out to the outermost parallel plane.

    Parameters
    ----------
    box : Box
    planes : sequence of Plane
        The problem's planes; only those parallel to a face count.

    Returns
    -------
    list of Box
        At most nine boxes (per axis: the far face moved, the near one, both), each
        strictly larger than ``box`` and bounded by planes of ``planes``.
    """
    rows = np.asarray(box.axes, float)
    w = np.linalg.inv(rows.T)
    centre = np.asarray(box.center, float)
    norms = np.linalg.norm(w, axis=1)
    frame = w / norms[:, None]
    lows = (w @ centre - 1.0) / norms
    highs = (w @ centre + 1.0) / norms
    normals = np.array([p.normal for p in planes], float).reshape(-1, 3)
    offsets = np.array([p.offset for p in planes], float)
    out = []
    for i in range(3):
        dots = normals @ frame[i]
        parallel = np.abs(dots) >= PARALLEL_COS
        if not parallel.any():
            continue
        along = offsets[parallel] / dots[parallel]  # the plane is frame[i] . x = along
        low, high = min(float(along.min()), lows[i]), max(float(along.max()), highs[i])
        for lo, hi in ((lows[i], high), (low, highs[i]), (low, high)):
            if lo == lows[i] and hi == highs[i]:
                continue
            new_lows, new_highs = lows.copy(), highs.copy()
            new_lows[i], new_highs[i] = lo, hi
            half = (new_highs - new_lows) / 2.0
            new_centre = np.linalg.solve(frame, (new_lows + new_highs) / 2.0)
            axes = np.linalg.inv(frame / half[:, None]).T
            out.append(Box(tuple(new_centre), tuple(map(tuple, axes))))
    return list(dict.fromkeys(out))


def _flat_union(node: Node) -> list[Node]:
    if isinstance(node, Union):
        return [t for child in node.children for t in _flat_union(child)]
    return [node]


def _replaced(tree: Node, old: Node, new: Node) -> Node:
    """``tree`` with every occurrence of ``old`` replaced by ``new``."""
    memo: dict[int, Node] = {}
    for node in walk(tree):
        if node is old:
            memo[id(node)] = new
        elif isinstance(node, Leaf):
            memo[id(node)] = node
        else:
            memo[id(node)] = type(node)(*(memo[id(c)] for c in node.children))
    return memo[id(tree)]


def unions_by_size(tree: Node) -> list[Node]:
    """The distinct union nodes of ``tree`` with at least two terms, largest first."""
    seen = [n for n in dict.fromkeys(walk(tree)) if isinstance(n, Union) and len(_flat_union(n)) >= 2]
    return sorted(seen, key=node_count, reverse=True)


def context(tree: Node, node: Node, points: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(target, care)``: where the value of ``node`` decides the tree's value at a
    point (``care``), the value it must have there for the tree to be ``labels``.

    The tree is evaluated with ``node`` replaced by the empty set and by everything;
    where the two agree, ``node`` is a don't-care.
    """
    low = inside(_replaced(tree, node, EMPTY), points)
    high = inside(_replaced(tree, node, EVERYTHING), points)
    care = low != high
    return care & (high == labels), care


def merge_terms(tree: Node, problem: Problem, *, deadline: float | None = None, seed: int = 0,
                conflicts: int = GROUP_CONFLICTS, groups=(2, 3)) -> tuple[Node, MergeReport]:
    """``tree`` with groups of adjacent union terms replaced by smaller single terms.

    Parameters
    ----------
    tree : Node
        Valid on every CIT of ``problem``.
    problem : Problem
    deadline : float, optional
        ``time.time()`` after which no new group is tried.
    seed : int
        Seeds CEGIS's sample order.
    conflicts : int
        SAT conflicts per group attempt.
    groups : sequence of int
        Group sizes, tried in this order; after a merge the search starts over.

    Returns
    -------
    tree : Node
        Equal to ``tree`` on every CIT, never more nodes.
    report : MergeReport
    """
    start = time.monotonic()
    report = MergeReport(before=node_count(tree), after=node_count(tree))
    pool = _literal_pool(tree, problem)
    current = tree
    for union in unions_by_size(tree):
        if deadline is not None and time.time() >= deadline:
            report.stopped = "deadline"
            break
        if not any(n is union for n in walk(current)):
            continue  # an earlier merge replaced the part of the tree it was in
        current = _merge_union(current, union, problem, report, deadline=deadline, seed=seed,
                               conflicts=conflicts, groups=groups, pool=pool)
    report.after = node_count(current)
    report.seconds = time.monotonic() - start
    return current, report


def _literal_pool(tree: Node, problem: Problem):
    """``(nodes, values)``: the problem's literals, the tree's leaves and the extended boxes."""
    points = np.asarray(problem.points, float)
    literals = literals_from_problem(problem)
    planes = [s for s in problem.surfaces if isinstance(s, Plane)]
    extra: list[Node] = [n for n in walk(tree) if isinstance(n, Leaf)]
    boxes = [n.primitive for n in (*literals.nodes, *extra) if isinstance(n, Leaf) and isinstance(n.primitive, Box)]
    for box in dict.fromkeys(boxes):
        extra.extend(Leaf(b) for b in box_extensions(box, planes))
    known = set(literals.nodes)
    extra = [n for n in dict.fromkeys(extra) if n not in known]
    if not extra:
        return list(literals.nodes), literals.values
    values = np.concatenate([literals.values, np.stack([inside(n, points) for n in extra], axis=1)], axis=1)
    return list(literals.nodes) + extra, values


def _merge_union(tree: Node, union: Node, problem: Problem, report: MergeReport, *, deadline, seed, conflicts,
                 groups, pool) -> Node:
    """``tree`` with groups of ``union``'s terms merged (module docstring)."""
    points = np.asarray(problem.points, float)
    labels = np.asarray(problem.labels, bool)
    counts = np.asarray(problem.counts, float)
    nodes, values = pool
    target, care = context(tree, union, points, labels)
    box = np.asarray(problem.bbox, float)
    grow = TOUCH * float(np.linalg.norm(box[1] - box[0]))
    must_cover = care & target
    forbid = care & ~target
    terms = _flat_union(union)
    cover = np.stack([inside(t, points) for t in terms], axis=1)
    failed: set = set()
    while len(terms) >= 2:
        adjacent = _adjacency(points, cover & must_cover[:, None], forbid, counts, grow)
        found = None
        for size in groups:
            for combo in itertools.combinations(range(len(terms)), size):
                if deadline is not None and time.time() >= deadline:
                    report.stopped = "deadline"
                    return tree
                key = frozenset(terms[k] for k in combo)
                if key in failed or not _connected(adjacent, combo):
                    continue
                failed.add(key)
                old = sum(node_count(terms[k]) for k in combo) + size - 1
                max_leaves = old // 2  # 2 L - 1 < old
                others = [k for k in range(len(terms)) if k not in combo]
                must = must_cover & cover[:, list(combo)].any(axis=1) & ~cover[:, others].any(axis=1)
                if max_leaves < 1 or not must.any():
                    continue
                rows = must | forbid
                columns = distinct_columns(values, rows)
                if not len(columns):
                    continue
                report.tried += 1
                rows = np.flatnonzero(rows)
                limit = GROUP_TIME if deadline is None else max(0.0, min(GROUP_TIME, deadline - time.time()))
                result = cegis(values[np.ix_(rows, columns)], must[rows], counts[rows], max_leaves=max_leaves,
                               time_limit=limit, seed=seed, conflicts=conflicts, size_conflicts=conflicts // 2)
                if not result.solved:
                    continue
                chosen = tuple(nodes[j] for j in columns)
                new = chosen[result.literal] if result.program is None else program_tree(chosen, result.program)
                new_terms = [terms[k] for k in others] + [new]
                new_union = Union(*new_terms)
                candidate = _replaced(tree, union, new_union)
                if node_count(candidate) >= node_count(tree) or not np.array_equal(inside(candidate, points), labels):
                    continue
                report.merged.append([[node_count(terms[k]) for k in combo], node_count(new)])
                found = (candidate, new_union, new_terms, others, new)
                break
            if found is not None:
                break
        if found is None:
            break
        tree, union, terms, others, new = found
        cover = np.concatenate([cover[:, others], inside(new, points)[:, None]], axis=1)
    return tree


def _adjacency(points: np.ndarray, covered: np.ndarray, forbid: np.ndarray, weights: np.ndarray,
               grow: float) -> np.ndarray:
    """Pairs of terms worth merging: the boxes around what each covers alone are at most
    ``grow`` apart; or the box around both holds at least as much volume (CIT counts)
    that must be covered as volume that must not.

    ``covered[:, k]``: the points term ``k`` covers that must be covered. A term
    covering nothing alone is everyone's neighbour. Two arms of one bar on either side
    of a crossing bar are neighbours; two blocks at opposite ends of a part are not.
    """
    alone = covered & (covered.sum(axis=1) == 1)[:, None]
    wanted = covered.any(axis=1)
    n = covered.shape[1]
    lows = np.full((n, 3), np.inf)
    highs = np.full((n, 3), -np.inf)
    empty = np.zeros(n, bool)
    for k in range(n):
        mine = points[alone[:, k]]
        if len(mine):
            lows[k], highs[k] = mine.min(axis=0), mine.max(axis=0)
        else:
            empty[k] = True
    adjacent = np.zeros((n, n), bool)
    for a, b in itertools.combinations(range(n), 2):
        if empty[a] or empty[b]:
            adjacent[a, b] = adjacent[b, a] = True
            continue
        if np.all(lows[a] - grow <= highs[b]) and np.all(lows[b] - grow <= highs[a]):
            adjacent[a, b] = adjacent[b, a] = True
            continue
        lo, hi = np.minimum(lows[a], lows[b]), np.maximum(highs[a], highs[b])
        hull = np.all((points >= lo) & (points <= hi), axis=1)
        adjacent[a, b] = adjacent[b, a] = weights[hull & forbid].sum() <= weights[hull & wanted].sum()
    return adjacent


def _connected(adjacent: np.ndarray, combo) -> bool:
    """The group is connected in the adjacency graph."""
    combo = list(combo)
    seen = {combo[0]}
    frontier = [combo[0]]
    while frontier:
        a = frontier.pop()
        for b in combo:
            if b not in seen and adjacent[a, b]:
                seen.add(b)
                frontier.append(b)
    return len(seen) == len(combo)


__all__ = ["MergeReport", "box_extensions", "merge_terms"]
