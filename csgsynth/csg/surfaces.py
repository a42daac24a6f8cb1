"""Implicit surfaces: the halfspaces every CSG tree is built from.

Each surface is a frozen, hashable value with an implicit function ``f`` that is
negative inside, zero on the surface and positive outside; its *halfspace* is
``{x : f(x) <= 0}``. For every kind, ``f`` is the exact signed Euclidean distance
(except the cone, where it is the distance to the lateral surface near it), so
tolerances can be stated in length units.

Surfaces are stored in a canonical form (unit normals and axes, a cylinder's axis
point closest to the origin, an axis direction with a positive leading component),
so two surfaces that describe the same set compare equal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import InputError

Vec3 = tuple[float, float, float]

# Relative slack under which a vector counts as already unit (or a point as already on
# its canonical spot): normalizing twice must give the same floats as normalizing once.
_UNIT_SLACK = 8 * np.finfo(float).eps


def as_vec3(value, name: str) -> Vec3:
    """Return ``value`` as a tuple of three finite floats, or raise InputError."""
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,):
        raise InputError(f"{name} must have 3 components, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def as_unit(value, name: str) -> Vec3:
    """Return ``value`` normalised to unit length, or raise InputError if it is zero."""
    v = np.asarray(as_vec3(value, name))
    norm = float(np.linalg.norm(v))
    if norm < 1e-12:
        raise InputError(f"{name} must be non-zero, got {v.tolist()}")
    if abs(norm - 1.0) > _UNIT_SLACK:  # leave unit vectors as they are: canonical forms must be idempotent
        v = v / norm
    return (float(v[0]), float(v[1]), float(v[2]))


def canonical_axis(axis: Vec3) -> Vec3:
    """Flip an undirected axis so that its first non-negligible component is positive."""
    for c in axis:
        if abs(c) > 1e-12:
            return axis if c > 0 else (-axis[0], -axis[1], -axis[2])
    return axis


def as_positive(value, name: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"{name} must be a positive finite number, got {value}")
    return value


def _points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {pts.shape}")
    return pts


def _axial(points: np.ndarray, origin: Vec3, axis: Vec3) -> tuple[np.ndarray, np.ndarray]:
    """Axial coordinate and radial distance of ``points`` about a line."""
    d = points - np.asarray(origin)
    s = d @ np.asarray(axis)
    radial_sq = np.einsum("ij,ij->i", d, d) - s * s
    return s, np.sqrt(np.maximum(radial_sq, 0.0))


@dataclass(frozen=True)
class Surface:
    """Base class of the implicit surfaces; subclasses are frozen dataclasses."""

    kind: ClassVar[str] = "surface"

    def f(self, points) -> np.ndarray:
        """Implicit function.

        Parameters
        ----------
        points : (n, 3) float

        Returns
        -------
        values : (n,) float
            Negative inside the halfspace, positive outside.
        """
        raise NotImplementedError

    def inside(self, points) -> np.ndarray:
        """``(n,) bool``: the points in the closed halfspace ``f <= 0``."""
        return self.f(points) <= 0.0

    def params(self) -> dict:
        """The parameters as plain JSON data; ``from_params(kind, params)`` inverts it."""
        raise NotImplementedError

    def transformed(self, matrix: np.ndarray) -> "Surface":
        """The image of this surface under a 4x4 affine ``matrix``.

        Round surfaces accept only similarities (rotation, reflection, uniform scale,
        translation); planes accept any invertible affine map.
        """
        raise NotImplementedError


def _similarity_scale(matrix: np.ndarray, what: str) -> float:
    """Uniform scale factor of the linear part of ``matrix``; InputError if not a similarity."""
    lin = np.asarray(matrix, dtype=float)[:3, :3]
    gram = lin.T @ lin
    scale_sq = float(np.trace(gram) / 3.0)
    if scale_sq <= 1e-24 or not np.allclose(gram, scale_sq * np.eye(3), rtol=1e-6, atol=1e-9 * scale_sq):
        raise InputError(
            f"a non-uniform scale or shear of a {what} is not supported "
            "(its image is not a circular surface)"
        )
    return math.sqrt(scale_sq)


def _apply_point(matrix: np.ndarray, p: Vec3) -> np.ndarray:
    return matrix[:3, :3] @ np.asarray(p) + matrix[:3, 3]


@dataclass(frozen=True)
class Plane(Surface):
    """Halfspace ``normal . x <= offset`` with a unit ``normal``."""

    normal: Vec3
    offset: float
    kind: ClassVar[str] = "plane"

    def __post_init__(self):
        raw = np.asarray(as_vec3(self.normal, "plane normal"))
        norm = float(np.linalg.norm(raw))
        if norm < 1e-12:
            raise InputError("plane normal must be non-zero")
        offset = float(self.offset)
        if not math.isfinite(offset):
            raise InputError(f"plane offset must be finite, got {offset}")
        if abs(norm - 1.0) <= _UNIT_SLACK:  # already unit: keep it, so re-canonicalizing is exact
            norm = 1.0
        unit = raw / norm
        object.__setattr__(self, "normal", (float(unit[0]), float(unit[1]), float(unit[2])))
        object.__setattr__(self, "offset", offset / norm)

    @classmethod
    def through(cls, point, normal) -> "Plane":
        """The plane through ``point`` whose outside lies along ``normal``."""
        n = np.asarray(as_unit(normal, "plane normal"))
        return cls(tuple(n), float(n @ np.asarray(as_vec3(point, "point"))))

    def f(self, points) -> np.ndarray:
        return _points(points) @ np.asarray(self.normal) - self.offset

    def flipped(self) -> "Plane":
        """The complementary halfspace (the same plane, opposite side)."""
        n = self.normal
        return Plane((-n[0], -n[1], -n[2]), -self.offset)

    def params(self) -> dict:
        return {"normal": list(self.normal), "offset": self.offset}

    def transformed(self, matrix: np.ndarray) -> "Plane":
        m = np.asarray(matrix, dtype=float)
        lin = m[:3, :3]
        if abs(np.linalg.det(lin)) < 1e-15:
            raise InputError("a singular transform (zero scale) cannot be applied")
        n = np.asarray(self.normal)
        point = _apply_point(m, tuple(n * self.offset))
        normal = np.linalg.solve(lin.T, n)  # normals transform by the inverse transpose
        return Plane.through(point, normal)

    def project(self, points) -> np.ndarray:
        """Closest points on the plane, ``(n, 3)``."""
        pts = _points(points)
        return pts - np.outer(self.f(pts), np.asarray(self.normal))


@dataclass(frozen=True)
class Sphere(Surface):
    """Ball ``|x - center| <= radius``."""

    center: Vec3
    radius: float
    kind: ClassVar[str] = "sphere"

    def __post_init__(self):
        object.__setattr__(self, "center", as_vec3(self.center, "sphere center"))
        object.__setattr__(self, "radius", as_positive(self.radius, "sphere radius"))

    def f(self, points) -> np.ndarray:
        d = _points(points) - np.asarray(self.center)
        return np.sqrt(np.einsum("ij,ij->i", d, d)) - self.radius

    def params(self) -> dict:
        return {"center": list(self.center), "radius": self.radius}

    def transformed(self, matrix: np.ndarray) -> "Sphere":
        m = np.asarray(matrix, dtype=float)
        s = _similarity_scale(m, "sphere")
        return Sphere(tuple(_apply_point(m, self.center)), self.radius * s)

    def project(self, points) -> np.ndarray:
        pts = _points(points)
        d = pts - np.asarray(self.center)
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        norm[norm == 0] = 1.0
        return np.asarray(self.center) + d / norm * self.radius


@dataclass(frozen=True)
class Cylinder(Surface):
    """Infinite solid cylinder: points within ``radius`` of the line ``point + t * axis``."""

    point: Vec3
    axis: Vec3
    radius: float
    kind: ClassVar[str] = "cylinder"

    def __post_init__(self):
        axis = canonical_axis(as_unit(self.axis, "cylinder axis"))
        p = np.asarray(as_vec3(self.point, "cylinder point"))
        a = np.asarray(axis)
        along = float(p @ a)
        if abs(along) > 1e-12 * max(float(np.linalg.norm(p)), 1.0):  # keep an already closest point exactly
            p = p - along * a  # the axis point closest to the origin
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "point", (float(p[0]), float(p[1]), float(p[2])))
        object.__setattr__(self, "radius", as_positive(self.radius, "cylinder radius"))

    def f(self, points) -> np.ndarray:
        _, radial = _axial(_points(points), self.point, self.axis)
        return radial - self.radius

    def params(self) -> dict:
        return {"point": list(self.point), "axis": list(self.axis), "radius": self.radius}

    def transformed(self, matrix: np.ndarray) -> "Cylinder":
        m = np.asarray(matrix, dtype=float)
        s = _similarity_scale(m, "cylinder")
        return Cylinder(tuple(_apply_point(m, self.point)), tuple(m[:3, :3] @ np.asarray(self.axis)), self.radius * s)

    def project(self, points) -> np.ndarray:
        pts = _points(points)
        a = np.asarray(self.axis)
        d = pts - np.asarray(self.point)
        foot = np.asarray(self.point) + np.outer(d @ a, a)
        r = pts - foot
        norm = np.linalg.norm(r, axis=1, keepdims=True)
        norm[norm == 0] = 1.0
        return foot + r / norm * self.radius


@dataclass(frozen=True)
class Cone(Surface):
    """Solid infinite cone (one nappe) with ``apex``, unit ``axis`` into the nappe and
    ``half_angle`` in radians, ``0 < half_angle < pi/2``.

    ``f = rho * cos(a) - s * sin(a)`` with ``s`` the axial and ``rho`` the radial
    coordinate: the exact distance to the lateral surface for points whose closest
    surface point is not the apex.
    """

    apex: Vec3
    axis: Vec3
    half_angle: float
    kind: ClassVar[str] = "cone"

    def __post_init__(self):
        object.__setattr__(self, "apex", as_vec3(self.apex, "cone apex"))
        object.__setattr__(self, "axis", as_unit(self.axis, "cone axis"))
        angle = float(self.half_angle)
        if not (0.0 < angle < math.pi / 2):
            raise InputError(f"cone half angle must be in (0, pi/2), got {angle}")
        object.__setattr__(self, "half_angle", angle)

    def f(self, points) -> np.ndarray:
        s, radial = _axial(_points(points), self.apex, self.axis)
        return radial * math.cos(self.half_angle) - s * math.sin(self.half_angle)

    def radius_at(self, s: float) -> float:
        """Radius of the cone at axial distance ``s`` from the apex."""
        return s * math.tan(self.half_angle)

    def params(self) -> dict:
        return {"apex": list(self.apex), "axis": list(self.axis), "half_angle": self.half_angle}

    def transformed(self, matrix: np.ndarray) -> "Cone":
        m = np.asarray(matrix, dtype=float)
        _similarity_scale(m, "cone")
        return Cone(tuple(_apply_point(m, self.apex)), tuple(m[:3, :3] @ np.asarray(self.axis)), self.half_angle)

    def project(self, points) -> np.ndarray:
        pts = _points(points)
        a = np.asarray(self.axis)
        d = pts - np.asarray(self.apex)
        s = d @ a
        radial_vec = d - np.outer(s, a)
        rho = np.linalg.norm(radial_vec, axis=1)
        safe = np.where(rho > 0, rho, 1.0)
        u = radial_vec / safe[:, None]
        u[rho == 0] = _any_perpendicular(a)
        ca, sa = math.cos(self.half_angle), math.sin(self.half_angle)
        t = np.maximum(s * ca + rho * sa, 0.0)  # distance along the generator line
        return np.asarray(self.apex) + t[:, None] * (ca * a + sa * u)


def _any_perpendicular(a: np.ndarray) -> np.ndarray:
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = np.cross(a, helper)
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class Torus(Surface):
    """Solid torus: points within ``minor_radius`` of the circle of ``major_radius``
    about ``axis`` through ``center``."""

    center: Vec3
    axis: Vec3
    major_radius: float
    minor_radius: float
    kind: ClassVar[str] = "torus"

    def __post_init__(self):
        object.__setattr__(self, "center", as_vec3(self.center, "torus center"))
        object.__setattr__(self, "axis", canonical_axis(as_unit(self.axis, "torus axis")))
        object.__setattr__(self, "major_radius", as_positive(self.major_radius, "torus major radius"))
        object.__setattr__(self, "minor_radius", as_positive(self.minor_radius, "torus minor radius"))

    def f(self, points) -> np.ndarray:
        s, radial = _axial(_points(points), self.center, self.axis)
        return np.hypot(radial - self.major_radius, s) - self.minor_radius

    def params(self) -> dict:
        return {
            "center": list(self.center),
            "axis": list(self.axis),
            "major_radius": self.major_radius,
            "minor_radius": self.minor_radius,
        }

    def transformed(self, matrix: np.ndarray) -> "Torus":
        m = np.asarray(matrix, dtype=float)
        s = _similarity_scale(m, "torus")
        return Torus(
            tuple(_apply_point(m, self.center)),
            tuple(m[:3, :3] @ np.asarray(self.axis)),
            self.major_radius * s,
            self.minor_radius * s,
        )

    def project(self, points) -> np.ndarray:
        pts = _points(points)
        a = np.asarray(self.axis)
        c = np.asarray(self.center)
        d = pts - c
        s = d @ a
        radial_vec = d - np.outer(s, a)
        rho = np.linalg.norm(radial_vec, axis=1)
        safe = np.where(rho > 0, rho, 1.0)
        u = radial_vec / safe[:, None]
        u[rho == 0] = _any_perpendicular(a)
        ring = c + u * self.major_radius
        r = pts - ring
        norm = np.linalg.norm(r, axis=1, keepdims=True)
        norm[norm == 0] = 1.0
        return ring + r / norm * self.minor_radius


SURFACE_KINDS: dict[str, type[Surface]] = {
    cls.kind: cls for cls in (Plane, Sphere, Cylinder, Cone, Torus)
}


def surface_from_params(kind: str, params: dict) -> Surface:
    """Inverse of ``surface.params()``; InputError for an unknown kind or bad fields."""
    cls = SURFACE_KINDS.get(kind)
    if cls is None:
        raise InputError(f"unknown surface kind {kind!r} (known: {', '.join(SURFACE_KINDS)})")
    try:
        return cls(**params)
    except TypeError as exc:
        raise InputError(f"bad parameters for surface kind {kind!r}: {exc}") from None


def evaluate_surfaces(surfaces, points) -> np.ndarray:
    """Implicit values of many surfaces at once.

    Parameters
    ----------
    surfaces : sequence of Surface, length k
    points : (n, 3) float

    Returns
    -------
    values : (n, k) float
    """
    pts = _points(points)
    out = np.empty((pts.shape[0], len(surfaces)))
    planes = [i for i, s in enumerate(surfaces) if isinstance(s, Plane)]
    if planes:
        normals = np.array([surfaces[i].normal for i in planes])
        offsets = np.array([surfaces[i].offset for i in planes])
        out[:, planes] = pts @ normals.T - offsets
    for i, s in enumerate(surfaces):
        if not isinstance(s, Plane):
            out[:, i] = s.f(pts)
    return out


__all__ = [
    "Surface",
    "Plane",
    "Sphere",
    "Cylinder",
    "Cone",
    "Torus",
    "SURFACE_KINDS",
    "surface_from_params",
    "evaluate_surfaces",
    "as_vec3",
    "as_unit",
]
