"""Term merging: a local search over the union terms of a finished tree.

Divide and conquer proves each part's tree minimal for *that part*, but the union of
part optima is not the optimum of the whole: two neighbouring parts may share one
long beam, or a pair of blocks and the slot between them may be one block minus
another (InverseCSG's model 096: ``(A ∪ B) − C`` where our parts needed five leaves).
``merge_terms`` revisits every union of the finished tree, largest first: for every
connected group of two or three neighbouring terms (:func:`_adjacency`) it asks CEGIS
for one term with fewer leaves than the group that covers what only the group covered
and nothing it must not, and keeps the first that makes the whole tree smaller. What
the other terms cover is a don't-care, so the new term may overlap it. Before the
unions, :func:`resynthesize` re-solves every small inner node (a difference, an
intersection, a union) as a whole with one leaf fewer, in :data:`SUBTREE_SHARE` of
the attempts (and of the time to a deadline; model 150: a 9-node intersection became
7 nodes).

The effort is counted in solver attempts (``max_tries``), each bounded by SAT
conflicts, so where the search stops does not depend on the machine's speed or load;
a wall-clock ``deadline`` (the caller's ``--timeout``) can stop it earlier.

The literals are the problem's (solids and halfspaces), the terms' own leaves, and
every box among them *extended* to the outermost parallel plane of the problem along
one or both directions of an axis: a beam that runs through the whole part is one
leaf, as InverseCSG writes it (its cubes reaching ±18.1), but ends on the model's
own outer plane rather than far outside it, so the tree's solid stays where the
mesh is.

What a union must be, and where, comes from the tree around it (:func:`context`): in
the complement form, the box minus a union, the union must hold the negatives inside
the box and no positive; under an intersection with the sampled box (the clip of an
unbounded tree) it matters only inside the box. Every accepted merge keeps every CIT's
label (checked on all of them) and strictly lowers
:func:`~csgsynth.csg.evaluate.node_count`.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from ..csg.evaluate import inside, leaf_count, node_count
from ..csg.solids import Box
from ..csg.surfaces import Plane
from ..csg.tree import EMPTY, EVERYTHING, Complement, Leaf, Node, Union, walk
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
# Subtree re-synthesis: inner nodes of 2 to SUBTREE_LEAVES leaves, in at most
# SUBTREE_SHARE of the attempts and of the time (the rest goes to the unions). Larger subtrees ran out of
# budget in every attempt measured (148, 130: 10 to 16 leaves, 8000 conflicts).
SUBTREE_LEAVES = 10
SUBTREE_SHARE = 0.5
# Subtrees of at most this many leaves also get plane_boxes proposals (on larger ones
# they made CEGIS slower and gained nothing measured: 056 2.8 -> 13.2 s).
PROPOSAL_LEAVES = 4
PARALLEL_COS = 1.0 - 1e-9


@dataclass
class MergeReport:
    """What :func:`merge_terms` did: attempts, subtrees re-solved and merges kept (node counts
    before / after each), the tree's nodes before / after."""

    tried: int = 0
    merged: list = field(default_factory=list)
    subtrees: list = field(default_factory=list)
    before: int = 0
    after: int = 0
    seconds: float = 0.0
    stopped: str = ""

    def to_json(self) -> dict:
        return {"tried": self.tried, "merged": self.merged, "subtrees": self.subtrees,
                "before": self.before, "after": self.after,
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
    frame, lows, highs = _frame(box)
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
            out.append(_framed_box(frame, new_lows, new_highs))
    return list(dict.fromkeys(out))


def _frame(box: Box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(frame, lows, highs)``: the unit face normals of ``box`` (rows) and its extent
    along each, ``lows[i] <= frame[i] . x <= highs[i]``."""
    w = np.linalg.inv(np.asarray(box.axes, float).T)
    norms = np.linalg.norm(w, axis=1)
    centre = w @ np.asarray(box.center, float)
    return w / norms[:, None], (centre - 1.0) / norms, (centre + 1.0) / norms


def _framed_box(frame: np.ndarray, lows, highs) -> Box:
    """The box ``lows <= frame @ x <= highs``."""
    lows, highs = np.asarray(lows, float), np.asarray(highs, float)
    half = (highs - lows) / 2.0
    centre = np.linalg.solve(frame, (lows + highs) / 2.0)
    return Box(tuple(centre), tuple(map(tuple, np.linalg.inv(frame / half[:, None]).T)))


def plane_boxes(problem: Problem, must: np.ndarray, forbid: np.ndarray, *, limit: int = 8,
                positions: int = 10) -> list[Box]:
    """Boxes bounded by the problem's planes that hold the most of ``must`` and none of
    ``forbid``, and the most of ``forbid`` and none of ``must``: at most ``limit`` of each
    per frame.

    In every frame of the problem's box candidates, each face of such a box lies on a
    problem plane parallel to it: per axis, the planes across the extent of the points
    concerned and the nearest one beyond it on either side (at most ``positions``,
    evenly chosen, the outer ones kept), every pair of them as the two faces, all axes
    combined (the volumes counted by matrix products). The front end's box candidates
    take three pairs of planes around one face patch each; these are the blocks a
    union term or a subtracted part of a smaller tree would be, whatever planes they
    span (models 127, 147 and 155: a box cut by a plane is one such box; 142: a
    7-node subtree became 5 nodes with one).
    """
    rows = np.flatnonzero(must | forbid)
    planes = [s for s in problem.surfaces if isinstance(s, Plane)]
    if not planes or not must.any() or not forbid.any():
        return []
    points = np.asarray(problem.points, float)[rows]
    counts = np.asarray(problem.counts, float)[rows]
    want, avoid = must[rows], forbid[rows]
    normals = np.array([p.normal for p in planes], float)
    offsets = np.array([p.offset for p in planes], float)
    frames = {}
    for solid in problem.solids:
        if isinstance(solid, Box):
            frame = _frame(solid)[0]
            frames.setdefault(tuple(np.round(np.abs(frame), 6).ravel()), frame)
    out: list[Box] = []
    for frame in frames.values():
        pairs, slabs = [], []
        for i in range(3):
            dots = normals @ frame[i]
            parallel = np.abs(dots) >= PARALLEL_COS
            along = np.unique(np.round(offsets[parallel] / dots[parallel], 9))
            coord = points @ frame[i]
            lo, hi = coord.min(), coord.max()
            chosen = list(along[(along >= lo) & (along <= hi)])
            below, above = along[along < lo], along[along > hi]
            chosen = ([below.max()] if len(below) else []) + chosen + ([above.min()] if len(above) else [])
            if len(chosen) > positions:
                chosen = [chosen[k] for k in np.unique(np.round(np.linspace(0, len(chosen) - 1, positions)).astype(int))]
            axis_pairs = [(a, b) for k, a in enumerate(chosen) for b in chosen[k + 1:]]
            if not axis_pairs:
                break
            pairs.append(axis_pairs)
            slabs.append(np.array([(coord >= a) & (coord <= b) for a, b in axis_pairs], np.float32))
        if len(slabs) < 3:
            continue
        nx, ny, nz = (len(p) for p in pairs)
        for keep, other in ((want, avoid), (avoid, want)):
            held = np.empty((nx, ny, nz), np.float32)
            for i in range(nx):
                xy = slabs[0][i] * slabs[1]  # (ny, points)
                held[i] = (xy * (counts * keep).astype(np.float32)) @ slabs[2].T
                held[i][(xy * other.astype(np.float32)) @ slabs[2].T > 0] = 0.0
            seen: set = set()
            for flat in np.argsort(held, axis=None, kind="stable")[::-1]:
                if held.flat[flat] <= 0 or len(seen) >= limit:
                    break
                i, j, k = np.unravel_index(int(flat), held.shape)
                pattern = (slabs[0][i] * slabs[1][j] * slabs[2][k]).astype(bool).tobytes()
                if pattern in seen:
                    continue  # the same block on the points that matter
                seen.add(pattern)
                (x0, x1), (y0, y1), (z0, z1) = pairs[0][i], pairs[1][j], pairs[2][k]
                out.append(_framed_box(frame, (x0, y0, z0), (x1, y1, z1)))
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


def merge_terms(tree: Node, problem: Problem, *, deadline: float | None = None, max_tries: int | None = None,
                seed: int = 0, conflicts: int = GROUP_CONFLICTS, groups=(2, 3),
                subtrees: bool = True) -> tuple[Node, MergeReport]:
    """``tree`` with groups of adjacent union terms replaced by smaller single terms.

    Parameters
    ----------
    tree : Node
        Valid on every CIT of ``problem``.
    problem : Problem
    deadline : float, optional
        ``time.time()`` after which no new group is tried.
    max_tries : int, optional
        Solver attempts after which no new group is tried (``report.stopped`` is then
        ``"tries"``); default no limit.
    seed : int
        Seeds CEGIS's sample order.
    conflicts : int
        SAT conflicts per group attempt.
    groups : sequence of int
        Group sizes, tried in this order; after a merge the search starts over.
    subtrees : bool
        First re-solve the small inner nodes as wholes (:func:`resynthesize`), in
        :data:`SUBTREE_SHARE` of ``max_tries`` and of the time to ``deadline``.

    Returns
    -------
    tree : Node
        Equal to ``tree`` on every CIT, never more nodes.
    report : MergeReport
    """
    start = time.monotonic()
    report = MergeReport(before=node_count(tree), after=node_count(tree))
    pool = _literal_pool(tree, problem)
    share = None if deadline is None else time.time() + SUBTREE_SHARE * max(deadline - time.time(), 0.0)
    tries_share = None if max_tries is None else int(SUBTREE_SHARE * max_tries)
    current = tree
    if subtrees:
        current = resynthesize(tree, problem, report, deadline=share, seed=seed, conflicts=conflicts, pool=pool,
                               max_tries=tries_share)
    for union in unions_by_size(current):
        if _spent(report, deadline, max_tries):
            break
        if not any(n is union for n in walk(current)):
            continue  # an earlier merge replaced the part of the tree it was in
        current = _merge_union(current, union, problem, report, deadline=deadline, seed=seed,
                               conflicts=conflicts, groups=groups, pool=pool, max_tries=max_tries)
    report.after = node_count(current)
    report.seconds = time.monotonic() - start
    return current, report


def _exhausted(report: MergeReport, deadline: float | None, max_tries: int | None) -> str:
    """Why the budget is used up (``"tries"`` or ``"deadline"``), or ``""`` if it is not."""
    if max_tries is not None and report.tried >= max_tries:
        return "tries"
    if deadline is not None and time.time() >= deadline:
        return "deadline"
    return ""


def _spent(report: MergeReport, deadline: float | None, max_tries: int | None) -> bool:
    """Whether the stage's budget is used up; says why in ``report.stopped``."""
    reason = _exhausted(report, deadline, max_tries)
    if reason:
        report.stopped = reason
    return bool(reason)


def resynthesize(tree: Node, problem: Problem, report: MergeReport, *, deadline=None, seed: int = 0,
                 conflicts: int = GROUP_CONFLICTS, max_leaves: int = SUBTREE_LEAVES, pool=None,
                 proposals: bool = True, max_tries: int | None = None) -> Node:
    """``tree`` with inner nodes replaced by smaller subtrees that fit their context.

    Every distinct inner node of 2 to ``max_leaves`` leaves (largest first) is asked of
    CEGIS anew, with one leaf fewer, over the literal pool: it must hold the points
    where its value decides the tree's and is wanted inside (:func:`context`), and none
    where it is wanted outside. A difference or an intersection is re-solved as a whole
    here, where the union pass only sees groups of union terms. Kept only when every
    CIT keeps its label and the tree gets smaller; the search starts over after each.
    With ``proposals``, each attempt on a subtree of at most :data:`PROPOSAL_LEAVES`
    leaves also gets the :func:`plane_boxes` of its context (127, 147, 155: an
    intersection of a box and a plane became one box). It stops at ``deadline`` or
    once ``report.tried`` reaches ``max_tries``.
    """
    points = np.asarray(problem.points, float)
    labels = np.asarray(problem.labels, bool)
    counts = np.asarray(problem.counts, float)
    nodes, values = _literal_pool(tree, problem) if pool is None else pool
    failed: set = set()
    while True:
        inner = [n for n in dict.fromkeys(walk(tree)) if not isinstance(n, Leaf) and n not in failed
                 and 2 <= leaf_count(n) <= max_leaves and not (isinstance(n, Complement) and isinstance(n.child, Leaf))]
        found = None
        for node in sorted(inner, key=node_count, reverse=True):
            if _exhausted(report, deadline, max_tries):
                return tree  # its share is over; not the whole stage's budget
            failed.add(node)
            target, care = context(tree, node, points, labels)
            must, forbid = care & target, care & ~target
            if not must.any():
                continue
            leaves = leaf_count(node)
            here, known = list(nodes), values
            if proposals and leaves <= PROPOSAL_LEAVES:
                boxes = [Leaf(b) for b in plane_boxes(problem, must, forbid)]
                if boxes:
                    here += boxes
                    known = np.concatenate([values, np.stack([inside(b, points) for b in boxes], axis=1)], axis=1)
            new = _solve(here, known, must, forbid, counts, leaves - 1, report,
                         deadline=deadline, seed=seed, conflicts=conflicts)
            if new is None:
                continue
            candidate = _replaced(tree, node, new)
            if node_count(candidate) < node_count(tree) and np.array_equal(inside(candidate, points), labels):
                report.subtrees.append([node_count(node), node_count(new)])
                found = candidate
                break
        if found is None:
            return tree
        tree = found


def _solve(nodes, values: np.ndarray, must: np.ndarray, forbid: np.ndarray, counts: np.ndarray, max_leaves: int,
           report: MergeReport, *, deadline, seed: int, conflicts: int) -> Node | None:
    """One attempt: a tree of at most ``max_leaves`` literals of ``nodes`` that holds
    every ``must`` point and no ``forbid`` point (CEGIS over the distinct literal
    columns on them), or None."""
    rows = must | forbid
    columns = distinct_columns(values, rows)
    if not len(columns):
        return None
    report.tried += 1
    rows = np.flatnonzero(rows)
    limit = GROUP_TIME if deadline is None else max(0.0, min(GROUP_TIME, deadline - time.time()))
    result = cegis(values[np.ix_(rows, columns)], must[rows], counts[rows], max_leaves=max_leaves,
                   time_limit=limit, seed=seed, conflicts=conflicts, size_conflicts=conflicts // 2)
    if not result.solved:
        return None
    chosen = tuple(nodes[j] for j in columns)
    return chosen[result.literal] if result.program is None else program_tree(chosen, result.program)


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
                 groups, pool, max_tries=None) -> Node:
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
                if _spent(report, deadline, max_tries):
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
                new = _solve(nodes, values, must, forbid, counts, max_leaves, report,
                             deadline=deadline, seed=seed, conflicts=conflicts)
                if new is None:
                    continue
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


__all__ = ["MergeReport", "box_extensions", "merge_terms", "plane_boxes", "resynthesize"]
