"""Plane halfspaces gathered into box and capped-cylinder leaves.

A synthesized tree is written over halfspace literals, one leaf per plane; InverseCSG
writes the same regions with solid leaves, a ``cube`` for up to six planes (its
slabs and halfspaces are cubes whose far faces lie outside the model, at ±18.1 in its
files) and a ``cylinder`` for a lateral surface and its caps. This pass does the
same to our trees, so that their node counts mean the same thing:

* in an intersection, a cylinder literal takes the planes perpendicular to its axis
  as caps (a ``CappedCone``), and the remaining planes are grouped into boxes:
  directions orthogonal to each other (within ``ORTHOGONAL_TOL``, the detector's
  own regularization tolerance), at most three per box, one plane per side of a
  direction;
* in a union, the same applies to the complements (``h1 ∪ h2 = ¬(¬h1 ∩ ¬h2)``), and
  boxes of one frame that meet along one axis with equal other extents (or nest)
  become one box.

Common children are then factored out of unions of intersections (and dually,
:func:`~csgsynth.synth.simplify.factor`), and the planes gathered again.

A side no plane bounds is closed far outside the model (beyond ``bbox`` by
``margin`` of its diagonal), so inside that region every new leaf is *exactly* the
intersection of the planes it replaces: a box is built as the parallelepiped of
those very planes, not a cuboid re-fitted to them. Planes with the same normal in one
intersection are reduced to the tightest first (the others are implied). Nothing is
changed where it would not save nodes.
"""

from __future__ import annotations

import math

import numpy as np

from ..csg.evaluate import NodeCounter, node_count
from ..csg.solids import Box, CappedCone
from ..csg.surfaces import Cylinder, Plane
from ..csg.tree import Complement, Difference, Intersection, Leaf, Node, Union, walk
from .simplify import factor, normalize

ORTHOGONAL_TOL = math.sin(math.radians(0.5))  # |cos| between directions one box may take
PARALLEL_TOL = 1e-12  # 1 - |cos| below which two normals are one direction


def contract_solids(tree: Node, bbox, *, margin: float = 0.1) -> Node:
    """``tree`` with groups of plane halfspaces replaced by box / capped-cylinder leaves.

    Parameters
    ----------
    tree : Node
    bbox : (2, 3) float
        The region where the tree must keep its value (the problem's sampled box).
    margin : float
        Far faces lie this fraction of the box diagonal outside ``bbox``.

    Returns
    -------
    Node
        Equal to ``tree`` at every point of ``bbox`` grown by ``margin`` (up to
        floating-point rounding of the recomputed faces), and never more nodes.
    """
    box = np.asarray(bbox, float).reshape(2, 3)
    grow = margin * float(np.linalg.norm(box[1] - box[0]))
    corners = np.array([[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    region = _Region(corners, grow)
    best = tree
    current = tree
    for _ in range(2):  # factoring can make planes of one frame siblings: gather again
        current = factor(_gather_tree(current, region))
        if node_count(current) >= node_count(best):
            break
        best = current
    return best


def _gather_tree(tree: Node, region: "_Region") -> Node:
    """One bottom-up gathering pass over the negation normal form, normalized."""
    nnf = _nnf(tree, True, {})
    out: dict[int, Node] = {}
    count = NodeCounter()
    for node in walk(nnf):
        kids = [out[id(c)] for c in node.children]
        if isinstance(node, Intersection):
            out[id(node)] = _contract(kids, region, count, union=False)
        elif isinstance(node, Union):
            out[id(node)] = _contract(kids, region, count, union=True)
        else:
            out[id(node)] = node
    return normalize(out[id(nnf)])


class _Region:
    """Corners of the model box and the distance far faces keep outside it."""

    def __init__(self, corners: np.ndarray, grow: float):
        self.corners = corners
        self.grow = grow

    def far(self, direction: np.ndarray) -> tuple[float, float]:
        """``(lo, hi)`` of ``direction . x`` just beyond the region on both sides."""
        t = self.corners @ direction
        return float(t.min() - self.grow), float(t.max() + self.grow)


def _nnf(node: Node, positive: bool, memo: dict) -> Node:
    """Negation normal form: unions and intersections of (complemented) leaves."""
    key = (id(node), positive)
    if key in memo:
        return memo[key]
    if isinstance(node, Leaf):
        if positive:
            result = node
        elif isinstance(node.primitive, Plane):
            result = Leaf(node.primitive.flipped())
        else:
            result = Complement(node)
    elif isinstance(node, Complement):
        result = _nnf(node.child, not positive, memo)
    elif isinstance(node, Difference):
        first, *rest = node.children  # A - B - C = A ∩ ¬B ∩ ¬C; its complement ¬A ∪ B ∪ C
        kind = Intersection if positive else Union
        result = kind(_nnf(first, positive, memo), *(_nnf(c, not positive, memo) for c in rest))
    elif isinstance(node, (Union, Intersection)):
        kind = type(node) if positive else (Intersection if isinstance(node, Union) else Union)
        result = kind(*(_nnf(c, positive, memo) for c in node.children))
    else:  # EMPTY / EVERYTHING and any other constant node
        result = node if positive else Complement(node)
    memo[key] = result
    return result


def _contract(kids: list[Node], region: _Region, count: NodeCounter, *, union: bool) -> Node:
    """One intersection (or, on complements, one union) with its planes gathered.

    Box and capped-cylinder leaves already there are taken apart into their surfaces
    too, so that one box can take the planes (or the other box) of its frame; that
    version is kept only when it has fewer nodes.
    """
    kind = Union if union else Intersection
    flat: list[Node] = []
    for kid in kids:
        flat.extend(kid.children if isinstance(kid, kind) else [kid])
    if not flat:  # EMPTY (an empty union) or EVERYTHING (an empty intersection)
        return kind()
    best = None
    for open_solids in (False, True):
        candidate = _gathered(flat, region, union=union, open_solids=open_solids)
        if best is None or count(candidate) < count(best):
            best = candidate
    if union and isinstance(best, Union):
        best = _merged_boxes(best, region)
    return best


def _merged_boxes(node: Union, region: _Region) -> Node:
    """Boxes of one union that share a frame and two extents, and meet on the third, as one.

    The joins are those, in the same order, of a scan that starts over from the first
    pair after every join (each time the first joinable pair ``(i, j)``, ``i < j``, in
    lexicographic order), without starting over: after a join at ``(i, j)`` only pairs
    with the new box ``i`` can have become joinable, so the next first pair is
    ``(k, i)`` for the least such ``k < i``, else one ``(i, m)``. Candidates come from
    :func:`_maybe_joined` (all boxes at once, with slack), each confirmed by
    :func:`_joined` (before: 29,782 scalar tests, 4.7 s, in one optimization pass over
    139's greedy cover).
    """
    boxes = [c for c in node.children if isinstance(c, Leaf) and isinstance(c.primitive, Box) and c.primitive.is_cuboid(1e-9)]
    if len(boxes) < 2:
        return node
    scale = 1e-9 * region.grow
    merged = [b.primitive for b in boxes]
    frames = [_frame(b) for b in merged]
    units = np.array([f[0] for f in frames])
    lows = np.array([f[1] for f in frames])
    highs = np.array([f[2] for f in frames])

    def first(i: int, others: np.ndarray, i_first: bool) -> tuple[int, Box] | None:
        """The first of ``others`` that joins with box ``i`` (as ``_joined(i, o)`` or
        ``_joined(o, i)``), and the joined box."""
        if not len(others):
            return None
        a, b = (np.full(len(others), i), others) if i_first else (others, np.full(len(others), i))
        for k in others[_maybe_joined(units[a], lows[a], highs[a], units[b], lows[b], highs[b], scale)]:
            pair = (merged[i], merged[k]) if i_first else (merged[k], merged[i])
            joined = _joined(*pair, scale)
            if joined is not None:
                return int(k), joined
        return None

    i = 0
    while i < len(merged) - 1:
        found = first(i, np.arange(i + 1, len(merged)), True)
        if found is None:
            i += 1
            continue
        j, merged[i] = found
        del merged[j]
        units, lows, highs = (np.delete(x, j, axis=0) for x in (units, lows, highs))
        units[i], lows[i], highs[i] = _frame(merged[i])
        earlier = first(i, np.arange(i), False)
        if earlier is not None:
            i = earlier[0]  # the scan from it finds (it, i) first: its pairs before i were not joinable
    if len(merged) == len(boxes):
        return node
    taken = set(boxes)
    rest = [c for c in node.children if c not in taken]
    children = rest + [Leaf(b) for b in merged]
    return Union(*children) if len(children) > 1 else children[0]


def _maybe_joined(ua, lo_a, hi_a, ub, lo_b, hi_b, tol: float) -> np.ndarray:
    """Per pair (rows of the stacked frames), False where :func:`_joined` is surely None.

    The same tests on all pairs at once, with slack (a hundredfold ``PARALLEL_TOL``,
    twice ``tol`` and some rounding), so that a pair it rejects :func:`_joined` would
    reject too; the pairs it keeps are confirmed by :func:`_joined` itself.
    """
    parallel = 1 - 100 * PARALLEL_TOL - 1e-12
    match = np.abs(np.einsum("nik,njk->nij", ua, ub))
    ok = np.all(match.max(axis=2) >= parallel, axis=1)
    order = match.argmax(axis=2)
    rows = np.arange(len(ua))[:, None]
    sign = np.sign(np.einsum("nik,nik->ni", ua, ub[rows, order]))
    lo_o, hi_o = lo_b[rows, order], hi_b[rows, order]
    lo_b, hi_b = np.where(sign > 0, lo_o, -hi_o), np.where(sign > 0, hi_o, -lo_o)
    span = np.maximum(np.abs(np.c_[lo_a, hi_a, lo_b, hi_b]).max(axis=1, keepdims=True), 1.0)
    slack = 2 * tol + 1e-9 * span
    inside = np.all(lo_a <= lo_b + slack, axis=1) & np.all(hi_b <= hi_a + slack, axis=1)
    outside = np.all(lo_b <= lo_a + slack, axis=1) & np.all(hi_a <= hi_b + slack, axis=1)
    equal = (np.abs(lo_a - lo_b) <= slack) & (np.abs(hi_a - hi_b) <= slack)
    touch = ~((lo_b > hi_a + slack) | (lo_a > hi_b + slack))
    # Two extents equal and the third overlapping or touching (the order of a different
    # argmax on ties is not followed here: such a pair is kept, and _joined decides).
    ties = (match >= parallel).sum(axis=2).max(axis=1) > 1
    extents = (equal.sum(axis=1) >= 2) & np.all(equal | touch, axis=1)
    return ok & (inside | outside | extents | ties)


def _frame(box: Box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(unit axes as rows, lower, upper)`` of a cuboid along its own axes."""
    axes = np.asarray(box.axes)
    half = np.linalg.norm(axes, axis=1)
    units = axes / half[:, None]
    centre = units @ np.asarray(box.center)
    return units, centre - half, centre + half


def _joined(a: Box, b: Box, tol: float) -> Box | None:
    """The union of two cuboids when it is one cuboid (same frame; one inside the other,
    or two extents equal and the third overlapping or touching), else None."""
    ua, lo_a, hi_a = _frame(a)
    ub, lo_b, hi_b = _frame(b)
    match = np.abs(ua @ ub.T)
    if not np.all(match.max(axis=1) >= 1 - PARALLEL_TOL):
        return None
    order = match.argmax(axis=1)
    sign = np.sign(np.einsum("ij,ij->i", ua, ub[order]))
    lo_b, hi_b = np.where(sign > 0, lo_b[order], -hi_b[order]), np.where(sign > 0, hi_b[order], -lo_b[order])
    if np.all(lo_a <= lo_b + tol) and np.all(hi_b <= hi_a + tol):
        return a  # b inside a
    if np.all(lo_b <= lo_a + tol) and np.all(hi_a <= hi_b + tol):
        return b
    equal = (np.abs(lo_a - lo_b) <= tol) & (np.abs(hi_a - hi_b) <= tol)
    if equal.sum() != 2:
        return None
    k = int(np.flatnonzero(~equal)[0])
    if lo_b[k] > hi_a[k] + tol or lo_a[k] > hi_b[k] + tol:
        return None  # a gap between them
    lo, hi = lo_a.copy(), hi_a.copy()
    lo[k], hi[k] = min(lo_a[k], lo_b[k]), max(hi_a[k], hi_b[k])
    centre = ua.T @ ((lo + hi) / 2.0)
    return Box(tuple(centre), tuple(map(tuple, ua * ((hi - lo) / 2.0)[:, None])))


def _gathered(flat: list[Node], region: _Region, *, union: bool, open_solids: bool) -> Node:
    kind = Union if union else Intersection
    planes: list[tuple[int, Plane]] = []
    cylinders: list[tuple[int, Cylinder]] = []
    kept: list[Node] = []
    for kid in flat:
        surfaces = _literals(kid, union, open_solids)
        if surfaces is None:
            kept.append(kid)
            continue
        for surface in surfaces:
            target = planes if isinstance(surface, Plane) else cylinders
            target.append((len(planes) + len(cylinders), surface))
    if len(planes) + len(cylinders) < 2 or not planes:
        return kind(*flat) if len(flat) > 1 else flat[0]
    capped, groups, singles = _gather(planes, cylinders)
    solids, free = [], list(singles)
    open_cylinders = {i for i, _ in cylinders}
    for i, cylinder, caps in capped:
        solid = _capped(cylinder, caps, region)
        if solid is None:  # the caps leave nothing; the tree keeps them as they are
            free += caps
            continue
        solids.append(solid)
        open_cylinders.discard(i)
    for group in groups:
        box = _box(group, region)
        if box is None:  # the planes leave nothing (or a sheet): not a solid; left as they are
            free += group
            continue
        solids.append(box)
    children = list(kept)
    children += [Complement(Leaf(x)) if union else Leaf(x) for x in solids]
    children += [_written(p, union) for _, p in sorted(free, key=lambda item: item[0])]
    children += [_written(c, union) for i, c in cylinders if i in open_cylinders]
    return kind(*children) if len(children) > 1 else children[0]


def _written(surface, union: bool) -> Node:
    """The child for one ungathered surface (its complement's complement in a union)."""
    if isinstance(surface, Plane):
        return Leaf(surface.flipped() if union else surface)
    return Complement(Leaf(surface)) if union else Leaf(surface)


def _gather(planes: list[tuple[int, Plane]], cylinders: list[tuple[int, Cylinder]]):
    """Which planes go where, by direction only: ``(capped, groups, singles)``.

    ``capped``: ``(i, cylinder, caps)`` for each cylinder that takes one or two caps
    (planes along its axis); ``groups``: lists of two or more planes for one box;
    ``singles``: the planes left as they are. Planes implied by a tighter one with
    the same normal are in none of them.
    """
    free = _tightest(planes)
    capped = []
    for i, cylinder in cylinders:
        axis = np.asarray(cylinder.axis)
        top = [(j, p) for j, p in free if np.dot(p.normal, axis) >= 1 - PARALLEL_TOL]
        bottom = [(j, p) for j, p in free if np.dot(p.normal, axis) <= -1 + PARALLEL_TOL]
        caps = top[:1] + bottom[:1]
        if caps:
            capped.append((i, cylinder, caps))
            used = {j for j, _ in caps}
            free = [(j, p) for j, p in free if j not in used]
    groups = [g for g in _box_groups(free) if len(g) > 1]
    grouped = {j for g in groups for j, _ in g}
    return capped, groups, [(j, p) for j, p in free if j not in grouped]


def plane_frames(atoms) -> np.ndarray:
    """``(a,) int``: a frame id per plane atom (-1 for other atoms).

    Plane directions (a normal up to sign) are grouped first-fit, most-used first,
    into frames of at most three mutually orthogonal directions: the boxes planes of
    one frame can share.
    """
    frames = -np.ones(len(atoms), int)
    directions: list[tuple[np.ndarray, list[int]]] = []
    for j, atom in enumerate(atoms):
        if not isinstance(atom, Plane):
            continue
        n = np.asarray(atom.normal)
        for d, members in directions:
            if abs(float(n @ d)) >= 1 - PARALLEL_TOL:
                members.append(j)
                break
        else:
            directions.append((n, [j]))
    for k, group in enumerate(_orthogonal_groups(directions)):
        for i in group:
            frames[directions[i][1]] = k
    return frames


def _orthogonal_groups(directions: list[tuple[np.ndarray, list]]) -> list[list[int]]:
    """Indices of ``directions`` grouped first-fit, most members first, into groups of at
    most three mutually orthogonal directions (within ``ORTHOGONAL_TOL``)."""
    order = sorted(range(len(directions)), key=lambda i: -len(directions[i][1]))  # stable: first seen first
    groups: list[list[int]] = []
    for i in order:
        d = directions[i][0]
        for group in groups:
            if len(group) < 3 and all(abs(float(d @ directions[k][0])) <= ORTHOGONAL_TOL for k in group):
                group.append(i)
                break
        else:
            groups.append([i])
    return groups


def _capped(cylinder: Cylinder, caps: list[tuple[int, Plane]], region: _Region) -> CappedCone | None:
    """The capped cylinder of a lateral surface and its caps (far caps elsewhere); None if empty."""
    axis = np.asarray(cylinder.axis)
    lo, hi = region.far(axis)
    for _, p in caps:
        along = float(np.dot(p.normal, axis))
        if along > 0:
            hi = p.offset / along
        else:
            lo = p.offset / along
    if hi <= lo:
        return None
    point = np.asarray(cylinder.point)
    base = point + (lo - float(point @ axis)) * axis
    return CappedCone(tuple(base), tuple(axis), hi - lo, cylinder.radius, cylinder.radius)


def _literals(node: Node, union: bool, open_solids: bool):
    """The planes and cylinders a child intersects (in a union: its complement's), or None.

    With ``open_solids``, a cuboid stands for its six planes and a capped cylinder for
    its lateral surface and caps.
    """
    if union:
        if isinstance(node, Leaf) and isinstance(node.primitive, Plane):
            return [node.primitive.flipped()]
        if not (isinstance(node, Complement) and isinstance(node.child, Leaf)):
            return None
        prim = node.child.primitive
    elif isinstance(node, Leaf):
        prim = node.primitive
    else:
        return None
    if isinstance(prim, Cylinder) or (isinstance(prim, Plane) and not union):
        return [prim]
    if open_solids and isinstance(prim, Box) and prim.is_cuboid(1e-9):
        return list(prim.halfspaces())
    if open_solids and isinstance(prim, CappedCone) and prim.r1 == prim.r2:
        return [prim.lateral(), *prim.caps()]
    return None


def _tightest(planes: list[tuple[int, Plane]]) -> list[tuple[int, Plane]]:
    """Of planes with one normal, the smallest offset (the others are implied by it)."""
    kept: list[tuple[int, Plane]] = []
    for i, p in planes:
        for k, (j, q) in enumerate(kept):
            if np.dot(p.normal, q.normal) >= 1 - PARALLEL_TOL and np.allclose(p.normal, q.normal, rtol=0, atol=1e-12):
                if p.offset < q.offset:
                    kept[k] = (i, p)
                break
        else:
            kept.append((i, p))
    return kept


def _box_groups(planes: list[tuple[int, Plane]]) -> list[list[tuple[int, Plane]]]:
    """Planes grouped into boxes: directions pairwise orthogonal, two sides each, three at most."""
    directions: list[tuple[np.ndarray, list[tuple[int, Plane]]]] = []
    for i, p in planes:
        n = np.asarray(p.normal)
        for d, members in directions:
            if abs(float(n @ d)) >= 1 - PARALLEL_TOL and len(members) < 2 and np.sign(n @ d) != np.sign(np.asarray(members[0][1].normal) @ d):
                members.append((i, p))
                break
        else:
            directions.append((n, [(i, p)]))
    return [[m for i in group for m in directions[i][1]] for group in _orthogonal_groups(directions)]


def _box(group: list[tuple[int, Plane]], region: _Region) -> Box | None:
    """The parallelepiped whose faces are exactly ``group``'s planes, far faces elsewhere.

    None when two opposite planes leave no volume between them.
    """
    rows: list[np.ndarray] = []
    bounds: list[list[float]] = []
    for _, p in group:
        n = np.asarray(p.normal)
        for k, d in enumerate(rows):
            if abs(float(n @ d)) >= 1 - PARALLEL_TOL:
                side = float(np.sign(n @ d))
                bounds[k][0 if side < 0 else 1] = side * p.offset
                break
        else:
            lo, hi = region.far(n)
            rows.append(n)
            bounds.append([lo, p.offset])
    while len(rows) < 3:  # complete the frame with directions orthogonal to the ones given
        if len(rows) == 1:
            helper = np.eye(3)[int(np.argmin(np.abs(rows[0])))]
            extra = np.cross(rows[0], helper)
        else:
            extra = np.cross(rows[0], rows[1])
        extra /= np.linalg.norm(extra)
        rows.append(extra)
        bounds.append(list(region.far(extra)))
    normals = np.array(rows)
    lo, hi = np.array(bounds).T
    if np.any(hi - lo <= 1e-9 * region.grow):
        return None
    inverse = np.linalg.inv(normals)
    center = inverse @ ((lo + hi) / 2.0)
    axes = (inverse * ((hi - lo) / 2.0)).T  # row i: half-extent i times column i of inv(N)
    return Box(tuple(center), tuple(map(tuple, axes)))


__all__ = ["contract_solids", "plane_frames", "ORTHOGONAL_TOL"]
