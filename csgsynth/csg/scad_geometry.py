"""OpenSCAD 2021.01's transform matrices and low-resolution round primitives.

Pure functions of numbers: ``rotate``, ``mirror`` and ``multmatrix`` as matrices, with
OpenSCAD's exact ``sin_degrees``/``cos_degrees`` (so quarter turns are exact), and the
prisms and polyhedra OpenSCAD draws for a ``cylinder`` or ``sphere`` with a small
``$fn``, vertex for vertex.
"""

from __future__ import annotations

import numpy as np

from .scad_values import cos_degrees, sin_degrees
from .solids import Polytope


def translation(v) -> np.ndarray:
    """``(4, 4)`` translation by ``v``."""
    m = np.eye(4)
    m[:3, 3] = v
    return m


def linear(lin: np.ndarray) -> np.ndarray:
    """``(4, 4)`` affine matrix of the ``(3, 3)`` linear map ``lin``."""
    m = np.eye(4)
    m[:3, :3] = lin
    return m


def rotation_xyz(angles_deg) -> np.ndarray:
    """OpenSCAD's ``rotate([x, y, z])``: ``Rz @ Ry @ Rx``, ``(3, 3)`` float."""
    ax, ay, az = (float(a) for a in angles_deg)
    sx, cx = sin_degrees(ax), cos_degrees(ax)
    sy, cy = sin_degrees(ay), cos_degrees(ay)
    sz, cz = sin_degrees(az), cos_degrees(az)
    return np.array([
        [cy * cz, cz * sx * sy - cx * sz, cx * cz * sy + sx * sz],
        [cy * sz, cx * cz + sx * sy * sz, -cz * sx + cx * sy * sz],
        [-sy, cy * sx, cx * cy],
    ])


def rotation_axis(angle_deg: float, axis) -> np.ndarray:
    """OpenSCAD's ``rotate(a, v)``: ``a`` degrees about the unit axis ``v``, ``(3, 3)``."""
    u = np.asarray(axis, float)
    u = u / np.linalg.norm(u)
    s, c = sin_degrees(angle_deg), cos_degrees(angle_deg)
    cross = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return c * np.eye(3) + s * cross + (1.0 - c) * np.outer(u, u)


def mirror_matrix(normal) -> np.ndarray:
    """OpenSCAD's ``mirror(v)``: reflection across the plane through 0 with normal ``v``."""
    n = np.asarray(normal, float)
    length = float(np.linalg.norm(n))
    if length == 0.0:
        return np.eye(3)
    n = n / length
    return np.eye(3) - 2.0 * np.outer(n, n)


def circle_points(radius: float, fragments: int) -> np.ndarray:
    """OpenSCAD's polygon for a circle: ``(fragments, 2)`` points at ``360 i / n`` degrees."""
    angles = [360.0 * i / fragments for i in range(fragments)]
    return np.array([[radius * cos_degrees(a), radius * sin_degrees(a)] for a in angles])


def polygonal_cylinder(h: float, r1: float, r2: float, center: bool, fragments: int) -> Polytope:
    """The prism / pyramid / frustum OpenSCAD draws for ``cylinder($fn = fragments)``."""
    z1, z2 = (-h / 2.0, h / 2.0) if center else (0.0, h)
    rings = []
    for r, z in ((r1, z1), (r2, z2)):
        if r > 0:
            ring = circle_points(r, fragments)
            rings.append(np.column_stack([ring, np.full(fragments, z)]))
        else:
            rings.append(np.array([[0.0, 0.0, z]]))
    return Polytope.hull(np.vstack(rings))


def polygonal_sphere(r: float, fragments: int) -> Polytope:
    """The polyhedron OpenSCAD draws for ``sphere(r, $fn = fragments)``."""
    rings = (fragments + 1) // 2
    points = []
    for i in range(rings):
        phi = 180.0 * (i + 0.5) / rings
        ring = circle_points(r * sin_degrees(phi), fragments)
        points.append(np.column_stack([ring, np.full(fragments, r * cos_degrees(phi))]))
    return Polytope.hull(np.vstack(points))


__all__ = [
    "translation",
    "linear",
    "rotation_xyz",
    "rotation_axis",
    "mirror_matrix",
    "circle_points",
    "polygonal_cylinder",
    "polygonal_sphere",
]
