"""Clips absorbed: an intersection with a box pushed into the solids under it.

A tree over halfspaces is unbounded until it is clipped, and the synthesized trees
are clipped to the sampled box (``Intersection(box, tree)``, two nodes) wherever some
term reaches outside it: an infinite cylinder, a box whose far face lies beyond the
model. InverseCSG's trees carry the same clip. Often every term can take the clip
itself at no cost: a box of the clip's frame is cut to a smaller box, a cylinder
along one of its axes gets the clip's faces as caps, a plane of its frame becomes
the clip cut by that plane, and a solid already inside needs nothing; a difference
passes the clip to its first operand, an intersection to any one operand, a union to
all of them. Then the clip and its intersection node go (model 130: the box around a
union of ten terms, two of them infinite cylinders). The same frame arithmetic cuts a
cuboid by a cuboid of its frame that spans it on two axes and reaches past one end on
the third: the difference is one cuboid (068, 039: slabs cut off blocks).

Every rewrite here is exact, not only at the samples: the new tree is the same solid
as the old one everywhere (up to the rounding of the recomputed faces, and solids
that poke out of the clip by at most ``tol`` of its diagonal, which are taken as
inside).
"""

from __future__ import annotations

import numpy as np

from ..csg.evaluate import NodeCounter, bounds
from ..csg.solids import Ball, Box, CappedCone, Ring
from ..csg.surfaces import Cylinder, Plane, Sphere, Torus
from ..csg.tree import Difference, Intersection, Leaf, Node, Union, walk
from .contract import PARALLEL_TOL, _frame

TOL = 1e-9  # of the clip's diagonal: how far a solid may poke out and still count as inside


class _Clip:
    """A cuboid clip in its own frame: unit axes (rows), lower and upper extents."""

    def __init__(self, box: Box, tol: float = TOL):
        self.box = box
        self.units, self.lo, self.hi = _frame(box)
        self.tol = tol * float(np.linalg.norm(self.hi - self.lo))

    def axis_of(self, direction) -> tuple[int, float] | None:
        """``(k, sign)`` when ``direction`` is parallel to axis ``k`` (sign of the cosine)."""
        cos = self.units @ np.asarray(direction, float)
        k = int(np.argmax(np.abs(cos)))
        return (k, float(np.sign(cos[k]))) if abs(cos[k]) >= 1 - PARALLEL_TOL else None

    def holds(self, lo: np.ndarray, hi: np.ndarray) -> bool:
        """Extents ``lo``/``hi`` along the clip's axes lie inside the clip."""
        return bool(np.all(lo >= self.lo - self.tol) and np.all(hi <= self.hi + self.tol))

    def box_of(self, lo: np.ndarray, hi: np.ndarray) -> Box | None:
        """The cuboid of the clip's frame with these extents (None when flat or empty)."""
        if np.any(hi - lo <= self.tol):
            return None
        return Box(tuple(self.units.T @ ((lo + hi) / 2.0)), tuple(map(tuple, self.units * ((hi - lo) / 2.0)[:, None])))


def _disc_extents(centre: np.ndarray, normal: np.ndarray, radius: float, units: np.ndarray):
    """Exact extents along ``units`` of a disc."""
    cos = units @ normal
    half = radius * np.sqrt(np.maximum(1.0 - cos * cos, 0.0))
    mid = units @ centre
    return mid - half, mid + half


def _extents(prim, clip: _Clip) -> tuple[np.ndarray, np.ndarray] | None:
    """Extents of a bounded primitive along the clip's axes (exact for boxes, cylinders,
    cones, spheres and tori; the corners of the axis-aligned bounds otherwise), or None."""
    u = clip.units
    if isinstance(prim, Box):
        t = np.asarray(prim.vertices()) @ u.T
        return t.min(axis=0), t.max(axis=0)
    if isinstance(prim, CappedCone):
        a = np.asarray(prim.axis)
        ends = [_disc_extents(np.asarray(prim.base), a, prim.r1, u), _disc_extents(prim.top, a, prim.r2, u)]
        return np.minimum(ends[0][0], ends[1][0]), np.maximum(ends[0][1], ends[1][1])
    if isinstance(prim, (Ball, Sphere)):
        mid = u @ np.asarray(prim.center)
        return mid - prim.radius, mid + prim.radius
    if isinstance(prim, (Ring, Torus)):
        lo, hi = _disc_extents(np.asarray(prim.center), np.asarray(prim.axis), prim.major_radius, u)
        return lo - prim.minor_radius, hi + prim.minor_radius
    return _bounds_extents(bounds(Leaf(prim)), clip)


def _bounds_extents(box, clip: _Clip) -> tuple[np.ndarray, np.ndarray] | None:
    """Extents along the clip's axes of an axis-aligned ``(2, 3)`` box (None if unbounded)."""
    if box is None or not np.all(np.isfinite(box)):
        return None
    corners = np.array([[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    t = corners @ clip.units.T
    return t.min(axis=0), t.max(axis=0)


def _clipped_leaf(leaf: Leaf, clip: _Clip) -> Node | None:
    prim = leaf.primitive
    if isinstance(prim, Plane):
        along = clip.axis_of(prim.normal)
        if along is None:
            return None
        k, sign = along
        lo, hi = clip.lo.copy(), clip.hi.copy()
        if sign > 0:  # normal . x <= offset along +axis k
            hi[k] = min(hi[k], prim.offset)
        else:
            lo[k] = max(lo[k], -prim.offset)
        box = clip.box_of(lo, hi)
        return None if box is None else Leaf(box)
    if isinstance(prim, Cylinder):
        along = clip.axis_of(prim.axis)
        if along is None:
            return None
        solid = _cylinder_between(np.asarray(prim.point), np.asarray(prim.axis), prim.radius, along[0], clip)
        return None if solid is None else _inside_or_none(Leaf(solid), clip)
    extents = _extents(prim, clip)
    if extents is not None and clip.holds(*extents):
        return leaf
    if isinstance(prim, Box) and prim.is_cuboid(1e-9):
        units, lo, hi = _frame(prim)
        match = np.abs(clip.units @ units.T)
        if np.all(match.max(axis=1) >= 1 - PARALLEL_TOL):  # the clip's frame: cut it to a box
            box = clip.box_of(np.maximum(extents[0], clip.lo), np.minimum(extents[1], clip.hi))
            return None if box is None else Leaf(box)
        return None
    if isinstance(prim, CappedCone) and prim.r1 == prim.r2:
        along = clip.axis_of(prim.axis)
        if along is None:
            return None
        k, a = along[0], np.asarray(prim.axis)
        ends = sorted(float(clip.units[k] @ p) for p in (np.asarray(prim.base), prim.top))
        solid = _cylinder_between(np.asarray(prim.base), a, prim.r1, k, clip, ends)
        return None if solid is None else _inside_or_none(Leaf(solid), clip)
    return None


def _cylinder_between(point: np.ndarray, axis: np.ndarray, radius: float, k: int, clip: _Clip,
                      ends: list[float] | None = None) -> CappedCone | None:
    """The cylinder through ``point`` along ``axis`` (clip axis ``k``) between the clip's
    faces on that axis, or between ``ends`` (coordinates along it) where tighter."""
    lo, hi = clip.lo[k], clip.hi[k]
    if ends is not None:
        lo, hi = max(lo, ends[0]), min(hi, ends[1])
    if hi - lo <= clip.tol:
        return None
    u = clip.units[k]
    a = axis if float(axis @ u) > 0 else -axis
    base = point + (lo - float(point @ u)) / float(a @ u) * a
    return CappedCone(tuple(base), tuple(a), (hi - lo) / float(a @ u), radius, radius)


def _inside_or_none(node: Node, clip: _Clip) -> Node | None:
    extents = _extents(node.primitive, clip)
    return node if extents is not None and clip.holds(*extents) else None


def clipped(node: Node, clip: _Clip, count: NodeCounter) -> Node | None:
    """``node ∩ clip`` with no more nodes than ``node``, or None (module docstring)."""
    if isinstance(node, Leaf):
        return _clipped_leaf(node, clip)
    if isinstance(node, Union):
        kids = [clipped(c, clip, count) for c in node.children]
        return None if any(k is None for k in kids) else Union(*kids)
    if isinstance(node, Difference):
        first, *rest = node.children
        kept = clipped(first, clip, count)
        return None if kept is None else Difference(kept, *rest)
    if isinstance(node, Intersection):
        kids = list(node.children)
        for i in sorted(range(len(kids)), key=lambda j: count(kids[j])):
            new = clipped(kids[i], clip, count)
            if new is not None:
                return Intersection(*kids[:i], new, *kids[i + 1:])
        extents = _bounds_extents(bounds(node), clip)
        if extents is not None and clip.holds(*extents):
            return node
    return None  # a complement, a constant, or nothing took the clip


def absorb_clips(tree: Node) -> Node:
    """``tree`` with every intersection of a cuboid leaf and other operands rewritten
    as those operands with one of them taking the cuboid (:func:`clipped`), where
    that saves nodes, and every cuboid minus a cuboid of its frame that leaves a
    cuboid written as that cuboid (:func:`_cut`). Bottom-up; the result is the same
    solid."""
    count = NodeCounter()
    out: dict[int, Node] = {}
    for node in walk(tree):
        kids = [out[id(c)] for c in node.children]
        new = node if all(k is c for k, c in zip(kids, node.children)) else type(node)(*kids)
        if isinstance(node, Intersection):
            new = _absorbed(new, count)
        elif isinstance(node, Difference):
            new = _cut_difference(new)
        out[id(node)] = new
    return out[id(tree)]


def _cut_difference(node: Difference) -> Node:
    first, *rest = node.children
    if not (isinstance(first, Leaf) and isinstance(first.primitive, Box) and first.primitive.is_cuboid(1e-9)):
        return node
    box, kept = first.primitive, []
    for r in rest:
        cut = _cut(box, r.primitive) if isinstance(r, Leaf) and isinstance(r.primitive, Box) else None
        if cut is None:
            kept.append(r)
        else:
            box = cut
    if len(kept) == len(rest):
        return node
    return Difference(Leaf(box), *kept) if kept else Leaf(box)


def _cut(box: Box, cutter: Box) -> Box | None:
    """``box − cutter`` when ``cutter`` is a cuboid of ``box``'s frame that spans it on two
    axes and reaches past one end on the third (the rest is a cuboid), else None."""
    if not cutter.is_cuboid(1e-9):
        return None
    clip = _Clip(box)
    units, lo, hi = _frame(cutter)
    if not np.all(np.abs(clip.units @ units.T).max(axis=1) >= 1 - PARALLEL_TOL):
        return None
    c_lo, c_hi = _extents(cutter, clip)
    spans = (c_lo <= clip.lo + clip.tol) & (c_hi >= clip.hi - clip.tol)
    if spans.sum() != 2:
        return None
    k = int(np.flatnonzero(~spans)[0])
    new_lo, new_hi = clip.lo.copy(), clip.hi.copy()
    if c_lo[k] <= clip.lo[k] + clip.tol < c_hi[k]:
        new_lo[k] = c_hi[k]
    elif c_lo[k] < clip.hi[k] - clip.tol <= c_hi[k]:
        new_hi[k] = c_lo[k]
    else:
        return None  # a slot through the middle, or nothing cut
    return clip.box_of(new_lo, new_hi)


def _absorbed(node: Intersection, count: NodeCounter) -> Node:
    kids = list(node.children)
    for i, kid in enumerate(kids):
        if not (isinstance(kid, Leaf) and isinstance(kid.primitive, Box) and kid.primitive.is_cuboid(1e-9)):
            continue
        clip = _Clip(kid.primitive)
        others = kids[:i] + kids[i + 1:]
        for j in sorted(range(len(others)), key=lambda j: count(others[j])):
            if isinstance(others[j], Leaf) and isinstance(others[j].primitive, Box):
                continue  # box ∩ box is the contraction's
            new = clipped(others[j], clip, count)
            if new is None:
                continue
            rest = others[:j] + [new] + others[j + 1:]
            candidate = rest[0] if len(rest) == 1 else Intersection(*rest)
            if count(candidate) < count(node):
                return candidate
    return node
