"""Exact evaluation of CSG trees on points, and the tree metrics.

``inside`` is analytic: a cylinder is round whatever its meshing hint says. It walks
the DAG once, memoized per node and per surface, so a subtree or a plane shared by
many leaves is evaluated once.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from ..errors import InputError
from .solids import Solid
from .surfaces import Plane, Surface
from .tree import Complement, Difference, Intersection, Leaf, Node, Union, walk


def _as_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {pts.shape}")
    return pts


# Points per evaluation chunk: keeps the per-surface value rows in cache and bounds the
# memory of a call to O(chunk * surfaces) whatever the number of points.
_CHUNK = 1 << 15


def inside(tree: Node, points) -> np.ndarray:
    """Which points lie in the closed solid of ``tree``.

    Parameters
    ----------
    tree : Node
    points : (n, 3) float

    Returns
    -------
    inside : (n,) bool
    """
    pts = _as_points(points)
    nodes = list(walk(tree))
    surfaces = _distinct_surfaces(nodes)
    row, solid_rows = _rows(nodes, surfaces)
    result = np.empty(pts.shape[0], dtype=bool)
    for start in range(0, pts.shape[0], _CHUNK):
        chunk = pts[start : start + _CHUNK]
        result[start : start + len(chunk)] = _evaluate_signs(nodes, row, _surface_signs(surfaces, chunk), solid_rows)
    return result


def _surface_signs(surfaces: list[Surface], pts: np.ndarray) -> np.ndarray:
    """``(k, n) bool``: row j tells which points are inside surface j (rows contiguous)."""
    signs = np.empty((len(surfaces), pts.shape[0]), dtype=bool)
    planes = [j for j, s in enumerate(surfaces) if isinstance(s, Plane)]
    if planes:
        normals = np.array([surfaces[j].normal for j in planes])
        offsets = np.array([surfaces[j].offset for j in planes])
        signs[planes] = normals @ pts.T <= offsets[:, None]
    for j, s in enumerate(surfaces):
        if not isinstance(s, Plane):
            signs[j] = s.f(pts) <= 0.0
    return signs


def _rows(nodes: list[Node], surfaces: Sequence[Surface]) -> tuple[dict, dict]:
    """The row of every surface, and the rows of every solid leaf's halfspaces (by node id)."""
    row = {s: j for j, s in enumerate(surfaces)}
    solid_rows = {id(node): [row[h] for h in node.primitive.halfspaces()]
                  for node in nodes if isinstance(node, Leaf) and not isinstance(node.primitive, Surface)}
    return row, solid_rows


class SignEvaluator:
    """A tree's labels from precomputed surface signs, for callers that know the signs
    cheaper than from the points (e.g. on a grid) or label many point sets.

    ``evaluator(signs)``: row ``j`` of ``signs`` (``(k, n) bool``) tells which points
    lie inside ``surfaces[j]``; every surface of the tree must be listed. The tree's
    nodes and each solid's halfspace rows are looked up once, here.
    """

    def __init__(self, tree: Node, surfaces: Sequence[Surface]):
        self.nodes = list(walk(tree))
        listed = set(surfaces)
        missing = [s for s in _distinct_surfaces(self.nodes) if s not in listed]
        if missing:
            raise InputError(f"{len(missing)} surfaces of the tree have no sign row (first: {missing[0]!r})")
        self.row, self.solid_rows = _rows(self.nodes, surfaces)

    def __call__(self, signs: np.ndarray, chunk: int = _CHUNK) -> np.ndarray:
        signs = np.asarray(signs, dtype=bool)
        out = np.empty(signs.shape[1], dtype=bool)
        for start in range(0, signs.shape[1], chunk):
            out[start : start + chunk] = _evaluate_signs(self.nodes, self.row, signs[:, start : start + chunk], self.solid_rows)
        return out


def _evaluate_signs(nodes: list[Node], row: dict, signs: np.ndarray, solid_rows: dict) -> np.ndarray:
    """The value of ``nodes[-1]`` (``nodes`` children first) from the surfaces' sign rows
    (``row`` and ``solid_rows`` from :func:`_rows`)."""
    memo: dict[int, np.ndarray] = {}
    n = signs.shape[1]
    for node in nodes:
        if isinstance(node, Leaf):
            prim = node.primitive
            if isinstance(prim, Surface):
                result = signs[row[prim]]
            else:
                rows = solid_rows[id(node)]
                result = signs[rows[0]].copy()
                for j in rows[1:]:
                    result &= signs[j]
        else:
            kids = [memo[id(c)] for c in node.children]
            if isinstance(node, Complement):
                result = ~kids[0]
            elif isinstance(node, Union):
                result = np.logical_or.reduce(kids) if kids else np.zeros(n, bool)
            elif isinstance(node, Intersection):
                result = np.logical_and.reduce(kids) if kids else np.ones(n, bool)
            elif isinstance(node, Difference):
                result = kids[0].copy()
                for k in kids[1:]:
                    result &= ~k
            else:  # pragma: no cover - every node type is handled above
                raise TypeError(f"unknown node type {type(node).__name__}")
        memo[id(node)] = result
    return memo[id(nodes[-1])]


def _distinct_surfaces(nodes: Iterable[Node]) -> list[Surface]:
    seen: dict[Surface, None] = {}
    for node in nodes:
        if isinstance(node, Leaf):
            prim = node.primitive
            for s in (prim,) if isinstance(prim, Surface) else prim.halfspaces():
                seen.setdefault(s, None)
    return list(seen)


def node_count(tree: Node) -> int:
    """Number of nodes by the project's rule (DESIGN.md, "Metrics").

    Leaves plus boolean operators; an n-ary operator with ``c`` children counts
    ``c - 1``; transforms are not nodes (they are baked in); a solid primitive is one
    leaf. A complement counts one, except directly over a halfspace leaf, where the
    pair is just the opposite halfspace (one leaf). Shared subtrees count every time
    they occur, as they would in the written program.
    """
    memo: dict[int, int] = {}
    for node in walk(tree):
        memo[id(node)] = _own_count(node, [memo[id(c)] for c in node.children])
    return memo[id(tree)]


def _own_count(node: Node, child_counts: list[int]) -> int:
    """``node_count`` of ``node`` given its children's (the counting rule, in one place)."""
    if isinstance(node, Leaf):
        return 1
    if isinstance(node, Complement):
        child = node.child
        halfspace = isinstance(child, Leaf) and isinstance(child.primitive, Surface)
        return child_counts[0] + (0 if halfspace else 1)
    return sum(child_counts) + max(len(child_counts) - 1, 0)


class NodeCounter:
    """:func:`node_count` with one memo over many calls (trees that share subtrees).

    Passes that compare many candidates built from the same children (contraction,
    factoring) would otherwise walk those children again for every candidate.
    """

    def __init__(self):
        self.memo: dict[Node, int] = {}

    def __call__(self, tree: Node) -> int:
        memo = self.memo
        stack = [tree]
        while stack:
            node = stack[-1]
            if node in memo:
                stack.pop()
                continue
            missing = [c for c in node.children if c not in memo]
            if missing:
                stack.extend(missing)
                continue
            stack.pop()
            memo[node] = _own_count(node, [memo[c] for c in node.children])
        return memo[tree]


def leaf_count(tree: Node) -> int:
    """Number of leaf occurrences in the tree (shared leaves counted each time)."""
    memo: dict[int, int] = {}
    for node in walk(tree):
        memo[id(node)] = 1 if isinstance(node, Leaf) else sum(memo[id(c)] for c in node.children)
    return memo[id(tree)]


def primitives(tree: Node) -> list:
    """The distinct leaf primitives (surfaces and solids), in first-seen order."""
    return list(dict.fromkeys(n.primitive for n in walk(tree) if isinstance(n, Leaf)))


def surfaces(tree: Node) -> list[Surface]:
    """The distinct surfaces of the tree, solids expanded into their halfspaces."""
    return _distinct_surfaces(walk(tree))


def depth(tree: Node) -> int:
    memo: dict[int, int] = {}
    for node in walk(tree):
        memo[id(node)] = 1 + max((memo[id(c)] for c in node.children), default=0)
    return memo[id(tree)]


def bounds(tree: Node) -> np.ndarray | None:
    """A conservative ``(2, 3)`` bounding box of the solid, or None if it is unbounded.

    Unions take the hull of their children, intersections and differences the
    intersection / the first child's box; a bare halfspace or complement is unbounded.
    """
    memo: dict[int, np.ndarray | None] = {}
    for node in walk(tree):
        if isinstance(node, Leaf):
            box = node.primitive.bounds() if isinstance(node.primitive, Solid) else _surface_bounds(node.primitive)
        elif isinstance(node, Complement):
            box = None
        elif isinstance(node, Union):
            kids = [memo[id(c)] for c in node.children]
            if not kids:
                box = np.array([[np.inf] * 3, [-np.inf] * 3])
            elif any(k is None for k in kids):
                box = None
            else:
                box = np.array([np.min([k[0] for k in kids], axis=0), np.max([k[1] for k in kids], axis=0)])
        elif isinstance(node, Intersection):
            kids = [memo[id(c)] for c in node.children if memo[id(c)] is not None]
            box = (
                np.array([np.max([k[0] for k in kids], axis=0), np.min([k[1] for k in kids], axis=0)])
                if kids
                else None
            )
        else:
            box = memo[id(node.children[0])]
        memo[id(node)] = box
    return memo[id(tree)]


def _surface_bounds(surface: Surface) -> np.ndarray | None:
    from .surfaces import Sphere, Torus

    if isinstance(surface, Sphere):
        c = np.asarray(surface.center)
        return np.array([c - surface.radius, c + surface.radius])
    if isinstance(surface, Torus):
        a = np.asarray(surface.axis)
        r = surface.major_radius + surface.minor_radius
        half = r * np.sqrt(np.maximum(1 - a * a, 0)) + surface.minor_radius * np.abs(a)
        c = np.asarray(surface.center)
        return np.array([c - half, c + half])
    return None


__all__ = [
    "inside",
    "SignEvaluator",
    "node_count",
    "leaf_count",
    "primitives",
    "surfaces",
    "depth",
    "bounds",
]
