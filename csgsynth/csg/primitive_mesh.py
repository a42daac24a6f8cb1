"""Triangle meshes of solid primitives, in OpenSCAD 2021.01's vertex layout.

Each function returns ``(vertices (v, 3) float, faces (f, 3) int)``: a closed,
outward-oriented triangle mesh. The round primitives put their vertices exactly where
OpenSCAD 2021.01 puts them for the same fragment count, so a mesh of a SCAD program
agrees with OpenSCAD's render of it:

- circle: ``n`` points at ``360 * i / n`` degrees from the local +x axis
  (``generate_circle`` in ``primitives.cc``);
- cylinder / frustum: the circle of ``r1`` at ``z = 0`` and of ``r2`` at ``z = h``
  (an apex point where a radius is 0);
- sphere: ``(n + 1) // 2`` rings, ring ``i`` at polar angle ``180 * (i + 0.5) / rings``
  with ``n`` points each;
- torus (``rotate_extrude`` of a circle): profile points at ``360 * i / m`` around
  the tube centre ``(R, 0)``; slices at ``-90 + 360 * j / n`` degrees in OpenSCAD's
  ``fill_ring`` convention ``(x sin a, x cos a)``, i.e. at ``180 - 360 * j / n``
  degrees from +x (``rotatePolygon`` in ``GeometryEvaluator.cc``, 2021.01).

The solids in :mod:`csgsynth.csg.solids` store their geometry in world coordinates
without the rotation about their axis, so a round solid's local frame is the minimal
rotation taking +z to its axis (:func:`axis_frame`). That is OpenSCAD's own frame for
an unrotated primitive and for one rotation about a coordinate axis; for composite
rotations the polygon may be turned about its axis relative to OpenSCAD's.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .solids import Ball, Box, CappedCone, Ring

Mesh = tuple[np.ndarray, np.ndarray]


def circle_points(radius: float, fragments: int) -> np.ndarray:
    """OpenSCAD's circle polygon.

    Parameters
    ----------
    radius : float
    fragments : int
        At least 3.

    Returns
    -------
    points : (fragments, 2) float
        Counter-clockwise, the first on the +x axis.
    """
    n = _check_fragments(fragments)
    phi = np.radians(360.0 * np.arange(n) / n)
    return radius * np.column_stack([np.cos(phi), np.sin(phi)])


def frustum_mesh(r1: float, r2: float, height: float, fragments: int) -> Mesh:
    """Cylinder or cone frustum from ``z = 0`` (radius ``r1``) to ``z = height`` (``r2``).

    Returns
    -------
    vertices : (v, 3) float
    faces : (f, 3) int
    """
    n = _check_fragments(fragments)
    rings, caps = [], []
    for radius, z in ((r1, 0.0), (r2, float(height))):
        if radius > 0:
            ring = np.column_stack([circle_points(radius, n), np.full(n, z)])
        else:
            ring = np.array([[0.0, 0.0, z]])
        rings.append(ring)
    vertices = np.vstack(rings)
    bottom = np.arange(len(rings[0]))
    top = len(rings[0]) + np.arange(len(rings[1]))
    faces = [_band(bottom, top, n)]
    if len(bottom) > 1:
        caps.append(_fan(bottom[::-1]))
    if len(top) > 1:
        caps.append(_fan(top))
    return _outward(vertices, np.vstack(faces + caps))


def sphere_mesh(radius: float, fragments: int) -> Mesh:
    """OpenSCAD's polyhedral sphere centred at the origin.

    Returns
    -------
    vertices : (v, 3) float
    faces : (f, 3) int
    """
    n = _check_fragments(fragments)
    rings = (n + 1) // 2
    phi = np.radians(180.0 * (np.arange(rings) + 0.5) / rings)
    circle = circle_points(1.0, n)
    vertices = np.vstack(
        [np.column_stack([radius * math.sin(p) * circle, np.full(n, radius * math.cos(p))]) for p in phi]
    )
    index = np.arange(rings * n).reshape(rings, n)
    faces = [_fan(index[0]), _fan(index[-1][::-1])]  # ring 0 is the top
    faces += [_band(index[i + 1], index[i], n) for i in range(rings - 1)]
    return _outward(vertices, np.vstack(faces))


def torus_mesh(major_radius: float, minor_radius: float, fragments: int, minor_fragments: int) -> Mesh:
    """OpenSCAD's ``rotate_extrude($fn=fragments) translate([R, 0]) circle(r, $fn=minor)``.

    Returns
    -------
    vertices : (fragments * minor_fragments, 3) float
    faces : (2 * fragments * minor_fragments, 3) int
    """
    n = _check_fragments(fragments)
    m = _check_fragments(minor_fragments)
    if minor_radius >= major_radius:
        raise InputError(
            f"torus minor radius {minor_radius} must be less than its major radius {major_radius} "
            "(the tube would cross the axis)"
        )
    profile = circle_points(minor_radius, m) + np.array([major_radius, 0.0])
    theta = np.radians(180.0 - 360.0 * np.arange(n) / n)
    radial = profile[:, 0]
    vertices = np.column_stack(
        [
            np.outer(np.cos(theta), radial).ravel(),
            np.outer(np.sin(theta), radial).ravel(),
            np.tile(profile[:, 1], n),
        ]
    )
    index = np.arange(n * m).reshape(n, m)
    faces = [_band(index[j], index[(j + 1) % n], m) for j in range(n)]
    return _outward(vertices, np.vstack(faces))


def box_mesh(box: Box) -> Mesh:
    """The parallelepiped in world coordinates.

    Returns
    -------
    vertices : (8, 3) float
    faces : (12, 3) int
    """
    vertices = box.vertices()  # index = 4 i + 2 j + k for signs (i, j, k) of the axes
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    return _outward(vertices, faces)


def axis_frame(axis) -> np.ndarray:
    """The minimal rotation taking +z to ``axis``.

    Parameters
    ----------
    axis : (3,) float
        Unit vector.

    Returns
    -------
    rotation : (3, 3) float
        Orthonormal, ``rotation @ [0, 0, 1] == axis``.
    """
    a = np.asarray(axis, dtype=float)
    c = float(a[2])
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])  # OpenSCAD's rotate([180, 0, 0])
    k = np.array([-a[1], a[0], 0.0])  # z x a
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + cross + cross @ cross / (1.0 + c)


def solid_mesh(solid, fragments: int, minor_fragments: int | None = None) -> Mesh:
    """A round solid or box in world coordinates.

    Parameters
    ----------
    solid : Box, CappedCone, Ball or Ring
    fragments : int
        Polygon count of the circles (around the axis for a Ring).
    minor_fragments : int, optional
        Polygon count of a Ring's tube; ``fragments`` if not given.

    Returns
    -------
    vertices : (v, 3) float
    faces : (f, 3) int
    """
    if isinstance(solid, Box):
        return box_mesh(solid)
    if isinstance(solid, CappedCone):
        vertices, faces = frustum_mesh(solid.r1, solid.r2, solid.height, fragments)
        return vertices @ axis_frame(solid.axis).T + np.asarray(solid.base), faces
    if isinstance(solid, Ball):
        vertices, faces = sphere_mesh(solid.radius, fragments)
        return vertices + np.asarray(solid.center), faces
    if isinstance(solid, Ring):
        minor = fragments if minor_fragments is None else minor_fragments
        vertices, faces = torus_mesh(solid.major_radius, solid.minor_radius, fragments, minor)
        return vertices @ axis_frame(solid.axis).T + np.asarray(solid.center), faces
    raise InputError(f"no explicit mesh for solid kind {type(solid).__name__}")


def _check_fragments(fragments) -> int:
    n = int(fragments)
    if n < 3:
        raise InputError(f"a circle needs at least 3 fragments, got {fragments}")
    return n


def _fan(loop: np.ndarray) -> np.ndarray:
    """Triangles of the convex polygon ``loop``, counter-clockwise seen from outside."""
    return np.column_stack([np.full(len(loop) - 2, loop[0]), loop[1:-1], loop[2:]])


def _band(lower: np.ndarray, upper: np.ndarray, n: int) -> np.ndarray:
    """Triangles joining two closed loops of ``n`` points (either may be one apex)."""
    i = np.arange(n)
    j = (i + 1) % n
    lo_i, lo_j = lower[i % len(lower)], lower[j % len(lower)]
    up_i, up_j = upper[i % len(upper)], upper[j % len(upper)]
    tris = []
    if len(lower) > 1:
        tris.append(np.column_stack([lo_i, lo_j, up_i]))
    if len(upper) > 1:
        tris.append(np.column_stack([up_i, lo_j, up_j]))
    return np.vstack(tris)


def _outward(vertices: np.ndarray, faces: np.ndarray) -> Mesh:
    """Flip all faces if the mesh is inside out (negative signed volume)."""
    tri = vertices[faces]
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()
    if signed < 0:
        faces = faces[:, ::-1]
    return vertices, np.ascontiguousarray(faces, dtype=np.int64)


__all__ = [
    "circle_points",
    "frustum_mesh",
    "sphere_mesh",
    "torus_mesh",
    "box_mesh",
    "axis_frame",
    "solid_mesh",
]
