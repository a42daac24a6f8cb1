"""Solid primitives: bounded leaves expressed as intersections of surface halfspaces.

A solid primitive is one leaf of a CSG tree (it counts as one node), but its inside
is the intersection of a few halfspaces (``solid.halfspaces()``), which is how the
synthesis stages see it. Transforms are baked into the parameters: a solid is
geometry in world coordinates, not a scene-graph node.

``fragments`` on round solids is only a meshing hint (OpenSCAD's ``$fn/$fa/$fs``
resolved to a polygon count); ``inside`` is always analytic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import InputError
from .surfaces import (
    Cone,
    Cylinder,
    Plane,
    Sphere,
    Surface,
    Torus,
    Vec3,
    _similarity_scale,
    as_positive,
    as_unit,
    as_vec3,
)

Mat3 = tuple[Vec3, Vec3, Vec3]


def _fragments(value) -> int | None:
    if value is None:
        return None
    n = int(value)
    if n < 3:
        raise InputError(f"fragments must be at least 3, got {value}")
    return n


def _disc_extent(axis: np.ndarray, radius: float) -> np.ndarray:
    """Half extents per coordinate of a disc of ``radius`` normal to unit ``axis``."""
    return radius * np.sqrt(np.maximum(1.0 - axis * axis, 0.0))


@dataclass(frozen=True)
class Solid:
    """Base class of solid primitives (frozen dataclasses)."""

    kind: ClassVar[str] = "solid"

    def halfspaces(self) -> tuple[Surface, ...]:
        """The surfaces whose halfspaces intersect to this solid."""
        raise NotImplementedError

    def inside(self, points) -> np.ndarray:
        """``(n,) bool``: points in the closed solid."""
        pts = np.asarray(points, dtype=float)
        result = np.ones(pts.shape[0], dtype=bool)
        for surface in self.halfspaces():
            result &= surface.f(pts) <= 0.0
        return result

    def params(self) -> dict:
        raise NotImplementedError

    def transformed(self, matrix: np.ndarray) -> "Solid":
        raise NotImplementedError

    def bounds(self) -> np.ndarray:
        """Axis-aligned bounding box, ``(2, 3)`` float: ``[min, max]``."""
        raise NotImplementedError


@dataclass(frozen=True)
class Box(Solid):
    """Parallelepiped ``center + axes.T @ u`` for ``u`` in ``[-1, 1]^3``.

    ``axes`` holds the three half-edge vectors as rows; for a cuboid they are
    orthogonal and their lengths are half the side lengths.
    """

    center: Vec3
    axes: Mat3
    kind: ClassVar[str] = "box"

    def __post_init__(self):
        object.__setattr__(self, "center", as_vec3(self.center, "box center"))
        rows = np.asarray(self.axes, dtype=float)
        if rows.shape != (3, 3) or not np.all(np.isfinite(rows)):
            raise InputError(f"box axes must be a finite 3x3 matrix, got {rows.tolist()}")
        if abs(np.linalg.det(rows)) < 1e-15:
            raise InputError("box has zero volume (a side length is zero)")
        object.__setattr__(self, "axes", tuple(tuple(float(v) for v in row) for row in rows))

    @classmethod
    def cube(cls, size, center: bool = False) -> "Box":
        """OpenSCAD ``cube(size, center)`` in its own frame."""
        s = np.asarray(as_vec3(np.broadcast_to(np.asarray(size, dtype=float), (3,)), "cube size"))
        if np.any(s <= 0):
            raise InputError(f"cube size must be positive, got {s.tolist()}")
        c = np.zeros(3) if center else s / 2.0
        return cls(tuple(c), tuple(map(tuple, np.diag(s / 2.0))))

    @classmethod
    def from_bounds(cls, lo, hi) -> "Box":
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return cls(tuple((lo + hi) / 2.0), tuple(map(tuple, np.diag((hi - lo) / 2.0))))

    def halfspaces(self) -> tuple[Plane, ...]:
        rows = np.asarray(self.axes)
        c = np.asarray(self.center)
        # u = inv(rows.T) (x - c); face i is u_i = +-1, with normal along row i of inv(rows.T).
        w = np.linalg.inv(rows.T)
        planes = []
        for i in range(3):
            planes.append(Plane(tuple(w[i]), 1.0 + float(w[i] @ c)))
            planes.append(Plane(tuple(-w[i]), 1.0 - float(w[i] @ c)))
        return tuple(planes)

    def vertices(self) -> np.ndarray:
        """``(8, 3)`` corners."""
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        return np.asarray(self.center) + signs @ np.asarray(self.axes)

    def is_cuboid(self, tol: float = 1e-9) -> bool:
        rows = np.asarray(self.axes)
        gram = rows @ rows.T
        return bool(np.all(np.abs(gram - np.diag(np.diag(gram))) <= tol * np.max(np.diag(gram))))

    def params(self) -> dict:
        return {"center": list(self.center), "axes": [list(r) for r in self.axes]}

    def transformed(self, matrix: np.ndarray) -> "Box":
        m = np.asarray(matrix, dtype=float)
        if abs(np.linalg.det(m[:3, :3])) < 1e-15:
            raise InputError("a singular transform (zero scale) cannot be applied to a cube")
        center = m[:3, :3] @ np.asarray(self.center) + m[:3, 3]
        axes = (m[:3, :3] @ np.asarray(self.axes).T).T
        return Box(tuple(center), tuple(map(tuple, axes)))

    def bounds(self) -> np.ndarray:
        half = np.abs(np.asarray(self.axes)).sum(axis=0)
        c = np.asarray(self.center)
        return np.array([c - half, c + half])


@dataclass(frozen=True)
class CappedCone(Solid):
    """Capped cylinder (``r1 == r2``) or cone frustum: radius ``r1`` at ``base``,
    ``r2`` at ``base + height * axis``; OpenSCAD's ``cylinder(h, r1, r2)``."""

    base: Vec3
    axis: Vec3
    height: float
    r1: float
    r2: float
    fragments: int | None = None
    kind: ClassVar[str] = "capped_cone"

    def __post_init__(self):
        object.__setattr__(self, "base", as_vec3(self.base, "cylinder base"))
        object.__setattr__(self, "axis", as_unit(self.axis, "cylinder axis"))
        object.__setattr__(self, "height", as_positive(self.height, "cylinder height"))
        r1, r2 = float(self.r1), float(self.r2)
        if not (math.isfinite(r1) and math.isfinite(r2)) or r1 < 0 or r2 < 0 or max(r1, r2) <= 0:
            raise InputError(f"cylinder radii must be >= 0 and not both 0, got r1={r1}, r2={r2}")
        object.__setattr__(self, "r1", r1)
        object.__setattr__(self, "r2", r2)
        object.__setattr__(self, "fragments", _fragments(self.fragments))

    @property
    def top(self) -> np.ndarray:
        return np.asarray(self.base) + self.height * np.asarray(self.axis)

    def lateral(self) -> Surface:
        """The lateral surface: a Cylinder if ``r1 == r2``, else a Cone."""
        a = np.asarray(self.axis)
        b = np.asarray(self.base)
        r1, r2, h = self.r1, self.r2, self.height
        if math.isclose(r1, r2, rel_tol=1e-12, abs_tol=1e-15):
            return Cylinder(self.base, self.axis, r1)
        angle = math.atan(abs(r1 - r2) / h)
        if r2 < r1:
            apex = b + a * h * r1 / (r1 - r2)
            return Cone(tuple(apex), tuple(-a), angle)
        apex = b - a * h * r1 / (r2 - r1)
        return Cone(tuple(apex), tuple(a), angle)

    def caps(self) -> tuple[Plane, Plane]:
        a = np.asarray(self.axis)
        return Plane.through(self.base, -a), Plane.through(self.top, a)

    def halfspaces(self) -> tuple[Surface, ...]:
        return (self.lateral(), *self.caps())

    def params(self) -> dict:
        return {
            "base": list(self.base),
            "axis": list(self.axis),
            "height": self.height,
            "r1": self.r1,
            "r2": self.r2,
            "fragments": self.fragments,
        }

    def transformed(self, matrix: np.ndarray) -> "CappedCone":
        m = np.asarray(matrix, dtype=float)
        s = _similarity_scale(m, "cylinder")
        axis = m[:3, :3] @ np.asarray(self.axis)
        base = m[:3, :3] @ np.asarray(self.base) + m[:3, 3]
        return CappedCone(tuple(base), tuple(axis), self.height * s, self.r1 * s, self.r2 * s, self.fragments)

    def bounds(self) -> np.ndarray:
        a = np.asarray(self.axis)
        ends = [(np.asarray(self.base), self.r1), (self.top, self.r2)]
        lo = np.min([p - _disc_extent(a, r) for p, r in ends], axis=0)
        hi = np.max([p + _disc_extent(a, r) for p, r in ends], axis=0)
        return np.array([lo, hi])


@dataclass(frozen=True)
class Ball(Solid):
    """Solid sphere; OpenSCAD's ``sphere(r)``."""

    center: Vec3
    radius: float
    fragments: int | None = None
    kind: ClassVar[str] = "ball"

    def __post_init__(self):
        object.__setattr__(self, "center", as_vec3(self.center, "sphere center"))
        object.__setattr__(self, "radius", as_positive(self.radius, "sphere radius"))
        object.__setattr__(self, "fragments", _fragments(self.fragments))

    def halfspaces(self) -> tuple[Surface, ...]:
        return (Sphere(self.center, self.radius),)

    def params(self) -> dict:
        return {"center": list(self.center), "radius": self.radius, "fragments": self.fragments}

    def transformed(self, matrix: np.ndarray) -> "Ball":
        m = np.asarray(matrix, dtype=float)
        s = _similarity_scale(m, "sphere")
        return Ball(tuple(m[:3, :3] @ np.asarray(self.center) + m[:3, 3]), self.radius * s, self.fragments)

    def bounds(self) -> np.ndarray:
        c = np.asarray(self.center)
        return np.array([c - self.radius, c + self.radius])


@dataclass(frozen=True)
class Ring(Solid):
    """Solid torus; OpenSCAD's ``rotate_extrude() translate([R, 0]) circle(r)``.

    ``fragments`` is the hint around the axis, ``minor_fragments`` around the tube.
    """

    center: Vec3
    axis: Vec3
    major_radius: float
    minor_radius: float
    fragments: int | None = None
    minor_fragments: int | None = None
    kind: ClassVar[str] = "ring"

    def __post_init__(self):
        t = Torus(self.center, self.axis, self.major_radius, self.minor_radius)
        object.__setattr__(self, "center", t.center)
        object.__setattr__(self, "axis", as_unit(self.axis, "torus axis"))
        object.__setattr__(self, "major_radius", t.major_radius)
        object.__setattr__(self, "minor_radius", t.minor_radius)
        object.__setattr__(self, "fragments", _fragments(self.fragments))
        object.__setattr__(self, "minor_fragments", _fragments(self.minor_fragments))

    def halfspaces(self) -> tuple[Surface, ...]:
        return (Torus(self.center, self.axis, self.major_radius, self.minor_radius),)

    def params(self) -> dict:
        return {
            "center": list(self.center),
            "axis": list(self.axis),
            "major_radius": self.major_radius,
            "minor_radius": self.minor_radius,
            "fragments": self.fragments,
            "minor_fragments": self.minor_fragments,
        }

    def transformed(self, matrix: np.ndarray) -> "Ring":
        m = np.asarray(matrix, dtype=float)
        s = _similarity_scale(m, "torus")
        return Ring(
            tuple(m[:3, :3] @ np.asarray(self.center) + m[:3, 3]),
            tuple(m[:3, :3] @ np.asarray(self.axis)),
            self.major_radius * s,
            self.minor_radius * s,
            self.fragments,
            self.minor_fragments,
        )

    def bounds(self) -> np.ndarray:
        a = np.asarray(self.axis)
        half = _disc_extent(a, self.major_radius + self.minor_radius) + self.minor_radius * np.abs(a)
        c = np.asarray(self.center)
        return np.array([c - half, c + half])


@dataclass(frozen=True)
class Polytope(Solid):
    """Convex polytope: the intersection of ``planes``, with its ``vertices``.

    OpenSCAD's low-resolution round primitives (``cylinder($fn=6)``, a hex nut, or a
    ``sphere($fn=8)``) are polytopes, so they are represented as planes, not as round
    solids.
    """

    planes: tuple[Plane, ...]
    vertices: tuple[Vec3, ...]
    kind: ClassVar[str] = "polytope"

    def __post_init__(self):
        planes = tuple(p if isinstance(p, Plane) else Plane(**p) for p in self.planes)
        if len(planes) < 4:
            raise InputError(f"a polytope needs at least 4 planes, got {len(planes)}")
        verts = tuple(as_vec3(v, "polytope vertex") for v in self.vertices)
        if len(verts) < 4:
            raise InputError(f"a polytope needs at least 4 vertices, got {len(verts)}")
        object.__setattr__(self, "planes", planes)
        object.__setattr__(self, "vertices", verts)

    @classmethod
    def hull(cls, points) -> "Polytope":
        """Convex hull of ``points`` ``(n, 3)`` as a polytope (coplanar facets merged)."""
        from scipy.spatial import ConvexHull, QhullError

        pts = np.asarray(points, dtype=float)
        try:
            hull = ConvexHull(pts)
        except QhullError as exc:
            raise InputError(f"polytope has no volume: {str(exc).splitlines()[0]}") from None
        planes: dict[tuple, Plane] = {}
        scale = float(np.max(np.ptp(pts, axis=0)))
        for eq in hull.equations:
            plane = Plane(tuple(eq[:3]), float(-eq[3]))
            key = tuple(np.round(np.r_[plane.normal, plane.offset / scale], 9))
            planes.setdefault(key, plane)
        verts = pts[hull.vertices]
        return cls(tuple(planes[k] for k in sorted(planes)), tuple(map(tuple, verts)))

    def halfspaces(self) -> tuple[Surface, ...]:
        return self.planes

    def params(self) -> dict:
        return {
            "planes": [p.params() for p in self.planes],
            "vertices": [list(v) for v in self.vertices],
        }

    def transformed(self, matrix: np.ndarray) -> "Polytope":
        m = np.asarray(matrix, dtype=float)
        verts = np.asarray(self.vertices) @ m[:3, :3].T + m[:3, 3]
        return Polytope(tuple(p.transformed(m) for p in self.planes), tuple(map(tuple, verts)))

    def bounds(self) -> np.ndarray:
        v = np.asarray(self.vertices)
        return np.array([v.min(axis=0), v.max(axis=0)])


SOLID_KINDS: dict[str, type[Solid]] = {
    cls.kind: cls for cls in (Box, CappedCone, Ball, Ring, Polytope)
}


def solid_from_params(kind: str, params: dict) -> Solid:
    """Inverse of ``solid.params()``; InputError for an unknown kind or bad fields."""
    cls = SOLID_KINDS.get(kind)
    if cls is None:
        raise InputError(f"unknown solid kind {kind!r} (known: {', '.join(SOLID_KINDS)})")
    try:
        return cls(**params)
    except TypeError as exc:
        raise InputError(f"bad parameters for solid kind {kind!r}: {exc}") from None


__all__ = [
    "Solid",
    "Box",
    "CappedCone",
    "Ball",
    "Ring",
    "Polytope",
    "SOLID_KINDS",
    "solid_from_params",
]
