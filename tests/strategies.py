"""Hypothesis strategies for csgsynth's CSG data model, shared by every test module.

``tests/conftest.py`` puts this folder on ``sys.path``, so a test writes::

    from strategies import trees, primitives, surfaces, solids

Scale: coordinates lie in about ``[-5, 5]``, sizes and radii in about ``[0.2, 3]``, so
every generated solid fits in :data:`WORLD` (``[-10, 10]^3``), a box tests can sample.

Values
    ``coordinates()`` a float in ``[-5, 5]``; ``points3()`` a 3-tuple of them;
    ``unit_vectors()`` a unit 3-tuple; ``rotations(mirrored=False)`` a ``(3, 3)``
    orthogonal matrix, ``det = +1`` (or either sign with ``mirrored=True``);
    ``fragment_hints()`` None or an int in ``[3, 64]``.
Halfspaces (:class:`Surface`)
    ``planes() spheres() cylinders() cones() tori()`` and ``surfaces()`` (any of the
    five kinds).
Solid primitives (:class:`Solid`)
    ``boxes(kind="any" | "axis" | "rotated" | "mirrored" | "sheared")``,
    ``capped_cones()`` (cylinders, frusta, cones with an apex), ``balls()``,
    ``rings()`` (tori with ``R > r``), ``polytopes()`` (hulls of random points), and
    ``solids()`` (any of them; transformed by rotations, mirrors and shears).
Trees
    ``primitives()`` any surface or solid; ``leaves(halfspaces=True, solids=True)``
    ``Leaf`` nodes; ``trees(max_leaves=8, halfspaces=True, solids=True,
    complements=True, max_children=4)`` random trees with n-ary ``Union``,
    ``Intersection``, ``Difference`` (2..``max_children`` children) and
    ``Complement`` nodes. Shared subtrees arise when Hypothesis draws equal leaves.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from csgsynth.errors import InputError
from csgsynth.csg.solids import Ball, Box, CappedCone, Polytope, Ring
from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus
from csgsynth.csg.tree import Complement, Difference, Intersection, Leaf, Union

WORLD = np.array([[-10.0, -10.0, -10.0], [10.0, 10.0, 10.0]])


def coordinates(bound: float = 5.0) -> st.SearchStrategy[float]:
    return st.floats(-bound, bound, allow_nan=False, allow_infinity=False)


def lengths(low: float = 0.2, high: float = 3.0) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


def points3(bound: float = 5.0) -> st.SearchStrategy[tuple[float, float, float]]:
    return st.tuples(coordinates(bound), coordinates(bound), coordinates(bound))


def unit_vectors() -> st.SearchStrategy[tuple[float, float, float]]:
    """Unit vectors, with the axis directions (and their negatives) drawn often."""
    axes = st.sampled_from([(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0),
                            (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)])
    general = points3(1.0).filter(lambda v: np.linalg.norm(v) > 0.1).map(
        lambda v: tuple(float(x) for x in np.asarray(v) / np.linalg.norm(v))
    )
    return st.one_of(axes, general)


def _orthonormal(v: np.ndarray) -> np.ndarray:
    q, r = np.linalg.qr(v.reshape(3, 3))
    q = q * np.sign(np.diag(r))  # a unique Q
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def rotations(mirrored: bool = False) -> st.SearchStrategy[np.ndarray]:
    """``(3, 3)`` rotation matrices (orthogonal, det +1; either sign if ``mirrored``)."""
    base = st.lists(coordinates(1.0), min_size=9, max_size=9).map(np.asarray).filter(
        lambda v: abs(np.linalg.det(v.reshape(3, 3))) > 0.05
    ).map(_orthonormal)
    if not mirrored:
        return base
    return st.tuples(base, st.booleans()).map(lambda t: t[0] @ np.diag([1.0, 1.0, -1.0]) if t[1] else t[0])


def fragment_hints() -> st.SearchStrategy[int | None]:
    return st.one_of(st.none(), st.integers(3, 64))


# ------------------------------------------------------------------------------ halfspaces
def planes() -> st.SearchStrategy[Plane]:
    return st.builds(Plane, unit_vectors(), coordinates(4.0))


def spheres() -> st.SearchStrategy[Sphere]:
    return st.builds(Sphere, points3(4.0), lengths())


def cylinders() -> st.SearchStrategy[Cylinder]:
    return st.builds(Cylinder, points3(4.0), unit_vectors(), lengths())


def cones() -> st.SearchStrategy[Cone]:
    return st.builds(Cone, points3(4.0), unit_vectors(), st.floats(0.1, 1.4))


def tori() -> st.SearchStrategy[Torus]:
    return st.builds(
        lambda c, a, major, ratio: Torus(c, a, major, major * ratio),
        points3(4.0), unit_vectors(), lengths(0.5, 3.0), st.floats(0.1, 0.8),
    )


def surfaces() -> st.SearchStrategy:
    """A halfspace of any of the five surface kinds."""
    return st.one_of(planes(), spheres(), cylinders(), cones(), tori())


# ------------------------------------------------------------------------- solid primitives
def _box(center, half, frame: np.ndarray) -> Box:
    axes = (frame @ np.diag(half)).T  # rows are the half-edge vectors
    return Box(center, tuple(map(tuple, axes)))


def _sheared(center, half, frame, shear) -> Box:
    lin = frame @ (np.eye(3) + np.triu(np.asarray(shear).reshape(3, 3), 1)) @ np.diag(half)
    return Box(center, tuple(map(tuple, lin.T)))


def boxes(kind: str = "any") -> st.SearchStrategy[Box]:
    """Boxes: ``"axis"``-aligned, ``"rotated"``, ``"mirrored"`` (left-handed frame),
    ``"sheared"`` (a parallelepiped), or ``"any"`` of these."""
    half = st.tuples(lengths(0.1, 1.5), lengths(0.1, 1.5), lengths(0.1, 1.5))
    center = points3(4.0)
    options = {
        "axis": st.builds(_box, center, half, st.just(np.eye(3))),
        "rotated": st.builds(_box, center, half, rotations()),
        "mirrored": st.builds(_box, center, half, rotations().map(lambda r: r @ np.diag([-1.0, 1.0, 1.0]))),
        "sheared": st.builds(_sheared, center, half, rotations(mirrored=True),
                             st.lists(st.floats(-0.8, 0.8), min_size=9, max_size=9)),
    }
    if kind == "any":
        return st.one_of(*options.values())
    return options[kind]


def capped_cones() -> st.SearchStrategy[CappedCone]:
    """Cylinders (r1 = r2), frusta, and cones with an apex (one radius 0)."""
    radii = st.one_of(
        lengths().map(lambda r: (r, r)),
        st.tuples(lengths(), lengths()),
        st.tuples(lengths(), st.just(0.0)),
        st.tuples(st.just(0.0), lengths()),
    )
    return st.builds(
        lambda base, axis, h, rr, hint: CappedCone(base, axis, h, rr[0], rr[1], hint),
        points3(4.0), unit_vectors(), lengths(), radii, fragment_hints(),
    )


def balls() -> st.SearchStrategy[Ball]:
    return st.builds(Ball, points3(4.0), lengths(), fragment_hints())


def rings() -> st.SearchStrategy[Ring]:
    return st.builds(
        lambda c, a, major, ratio, hint, minor_hint: Ring(c, a, major, major * ratio, hint, minor_hint),
        points3(4.0), unit_vectors(), lengths(0.5, 2.5), st.floats(0.1, 0.8), fragment_hints(), fragment_hints(),
    )


def _hull_or_none(center, offsets) -> Polytope | None:
    try:
        return Polytope.hull(np.asarray(center) + np.asarray(offsets))
    except InputError:
        return None


def polytopes() -> st.SearchStrategy[Polytope]:
    """Convex hulls of 5..10 random points around a center (volume checked)."""
    offsets = st.lists(st.tuples(coordinates(1.5), coordinates(1.5), coordinates(1.5)), min_size=5, max_size=10)
    return st.builds(_hull_or_none, points3(4.0), offsets).filter(
        lambda p: p is not None and float(np.prod(np.ptp(np.asarray(p.vertices), axis=0))) > 1e-2
    )


def solids() -> st.SearchStrategy:
    """A solid primitive of any kind, in any position (boxes also mirrored / sheared)."""
    return st.one_of(boxes(), capped_cones(), balls(), rings(), polytopes())


def primitives() -> st.SearchStrategy:
    """Any leaf primitive: a halfspace or a solid."""
    return st.one_of(surfaces(), solids())


# ------------------------------------------------------------------------------------ trees
_any_solid = solids  # the strategy, under a name the keyword arguments below do not shadow


def leaves(halfspaces: bool = True, solids: bool = True) -> st.SearchStrategy[Leaf]:
    kinds = []
    if halfspaces:
        kinds.append(surfaces())
    if solids:
        kinds.append(_any_solid())
    if not kinds:
        raise ValueError("leaves needs halfspaces or solids")
    return st.one_of(*kinds).map(Leaf)


def trees(
    max_leaves: int = 8,
    *,
    halfspaces: bool = True,
    solids: bool = True,
    complements: bool = True,
    max_children: int = 4,
) -> st.SearchStrategy:
    """Random CSG trees with n-ary union/intersection/difference and complements."""
    base = leaves(halfspaces, solids)

    def extend(children):
        kids = st.lists(children, min_size=2, max_size=max_children)
        options = [
            kids.map(lambda k: Union(*k)),
            kids.map(lambda k: Intersection(*k)),
            kids.map(lambda k: Difference(*k)),
        ]
        if complements:
            options.append(children.map(Complement))
        return st.one_of(*options)

    return st.recursive(base, extend, max_leaves=max_leaves)


__all__ = [
    "WORLD",
    "coordinates", "lengths", "points3", "unit_vectors", "rotations", "fragment_hints",
    "planes", "spheres", "cylinders", "cones", "tori", "surfaces",
    "boxes", "capped_cones", "balls", "rings", "polytopes", "solids",
    "primitives", "leaves", "trees",
]
