"""Solid primitive candidates (InverseCSG 4.1.3): leaves that count as one node.

Every candidate is built only from surfaces already in the list (detected or
auxiliary), so its halfspaces are literals of the problem and its classification of
a CIT follows from the CIT's sign vector. The set is kept small by these rules:

- **Cuboid**: for every orthogonal frame of plane directions and every connected
  planar face patch on a plane ``P`` normal to one frame direction, the patch's extent
  along the other two directions must coincide with planes of the list (else no
  cuboid); along the normal the cuboid runs from ``P`` to the nearest parallel plane
  that carries faces facing back at ``P``: on the material side (an added block) and
  on the empty side (a pocket). So every cuboid has at least two opposite faces on
  the mesh, and one patch yields at most two cuboids per frame.
- **Capped cylinder / cone**: the lateral surface, capped by the nearest planes
  perpendicular to its axis (within the angle tolerance) at or beyond the ends of its
  face patch along the axis; none if a side has no such plane. One per lateral surface.
- **Sphere** (``Ball``) and **torus** (``Ring``): one per detected surface.
"""

from __future__ import annotations

import math

import numpy as np

from ..csg.solids import Ball, Box, CappedCone, Ring
from ..csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus
from .auxiliary import surface_directions, surface_faces


def _planes_along(surfaces, direction: np.ndarray, cos_limit: float):
    """``(index, signed offset along direction)`` of the planes parallel to ``direction``."""
    out = []
    for i, s in enumerate(surfaces):
        if isinstance(s, Plane):
            dot = float(np.asarray(s.normal) @ direction)
            if abs(dot) >= cos_limit:
                out.append((i, s.offset / dot))
    return out


def _patch_components(mesh, patch: np.ndarray) -> list[np.ndarray]:
    """Connected components (by shared edges) of a set of faces, each sorted."""
    import trimesh.graph

    if len(patch) == 0:
        return []
    adjacency = np.asarray(mesh.face_adjacency)
    inside = np.zeros(len(mesh.faces), dtype=bool)
    inside[patch] = True
    edges = adjacency[inside[adjacency].all(axis=1)]
    comps = trimesh.graph.connected_components(edges, nodes=patch, min_len=1)
    return sorted((np.sort(np.asarray(c, dtype=int)) for c in comps), key=lambda c: int(c[0]))


def _snap(values: np.ndarray, offsets: list[tuple[int, float]], tol: float):
    """The planes (``(index, offset)``) nearest to ``values.min()`` and ``values.max()``."""
    if not offsets:
        return None
    arr = np.array([o for _, o in offsets])
    ends = []
    for v in (values.min(), values.max()):
        j = int(np.argmin(np.abs(arr - v)))
        if abs(arr[j] - v) > tol:
            return None
        ends.append(offsets[j])
    return ends


def _box(frame: np.ndarray, lows: np.ndarray, highs: np.ndarray) -> Box | None:
    """The cuboid ``lows[i] <= frame[i] . x <= highs[i]``."""
    half = (highs - lows) / 2.0
    if np.any(half <= 0):
        return None
    center = np.linalg.solve(frame, (lows + highs) / 2.0)
    rows = np.linalg.inv((frame / half[:, None])).T
    return Box(tuple(center), tuple(map(tuple, rows)))


def cuboid_candidates(surfaces, mesh, patches, *, angle_tol: float, tol: float) -> list[Box]:
    """Cuboids by the rule in the module docstring, in a deterministic order."""
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces)
    normals = np.asarray(mesh.face_normals)
    dirs = surface_directions([s for s in surfaces if isinstance(s, Plane)], angle_tol)
    cos_limit = math.cos(angle_tol)
    sin_limit = math.sin(angle_tol)
    along = [_planes_along(surfaces, d, cos_limit) for d in dirs]
    boxes: dict[tuple, Box] = {}
    for a in range(len(dirs)):
        for b in range(a + 1, len(dirs)):
            if abs(float(dirs[a] @ dirs[b])) > sin_limit:
                continue
            for c in range(b + 1, len(dirs)):
                if abs(float(dirs[a] @ dirs[c])) > sin_limit or abs(float(dirs[b] @ dirs[c])) > sin_limit:
                    continue
                frame_ids = (a, b, c)
                frame = dirs[list(frame_ids)]
                for slot, d_id in enumerate(frame_ids):
                    others = [i for i in range(3) if i != slot]
                    for p_index, p_offset in along[d_id]:
                        for comp in _patch_components(mesh, patches[p_index]):
                            verts = vertices[np.unique(faces[comp])]
                            ends = [_snap(verts @ frame[o], along[frame_ids[o]], tol) for o in others]
                            if any(e is None for e in ends):
                                continue
                            facing = float(np.sign(normals[comp].sum(axis=0) @ frame[slot]))
                            if facing == 0:
                                continue
                            for far in _facing_planes(along[d_id], p_offset, facing, patches, normals, frame[slot]):
                                lows, highs = np.zeros(3), np.zeros(3)
                                lows[slot], highs[slot] = sorted((p_offset, far))
                                for o, e in zip(others, ends):
                                    lows[o], highs[o] = e[0][1], e[1][1]
                                box = _box(frame, lows, highs)
                                if box is not None:
                                    key = tuple(np.round(np.r_[box.center, np.ravel(box.axes)], 9))
                                    boxes.setdefault(key, box)
    return [boxes[k] for k in sorted(boxes)]


def _facing_planes(planes_along, offset: float, facing: float, patches, normals, direction):
    """Offsets of the nearest plane on each side of ``offset`` whose faces point back.

    ``facing`` is the sign of the patch normals along ``direction``; a plane faces
    back if its faces' normals sum to the opposite sign.
    """
    best = {}
    for index, other in planes_along:
        if other == offset or len(patches[index]) == 0:
            continue
        sign = float(np.sign(normals[patches[index]].sum(axis=0) @ direction))
        if sign != -facing:
            continue
        side = other > offset
        if side not in best or abs(other - offset) < abs(best[side] - offset):
            best[side] = other
    return [best[k] for k in sorted(best)]


def round_candidates(surfaces, mesh, patches, *, angle_tol: float, tol: float) -> list:
    """Capped cylinders and cones, balls and rings (module docstring)."""
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces)
    cos_limit = math.cos(angle_tol)
    out = []
    for surface, patch in zip(surfaces, patches):
        if isinstance(surface, Sphere):
            out.append(Ball(surface.center, surface.radius))
        elif isinstance(surface, Torus):
            out.append(Ring(surface.center, surface.axis, surface.major_radius, surface.minor_radius))
        elif isinstance(surface, (Cylinder, Cone)) and len(patch):
            axis = np.asarray(surface.axis)
            origin = np.asarray(surface.point if isinstance(surface, Cylinder) else surface.apex)
            s = (vertices[np.unique(faces[patch])] - origin) @ axis
            caps = [o - origin @ axis for _, o in _planes_along(surfaces, axis, cos_limit)]
            below = [c for c in caps if c <= s.min() + tol]
            above = [c for c in caps if c >= s.max() - tol]
            if not below or not above:
                continue
            lo, hi = max(below), min(above)
            if isinstance(surface, Cone):
                lo = max(lo, 0.0)
            if hi - lo <= tol:
                continue
            if isinstance(surface, Cylinder):
                out.append(CappedCone(tuple(origin + lo * axis), tuple(axis), hi - lo, surface.radius, surface.radius))
            else:
                slope = math.tan(surface.half_angle)
                out.append(CappedCone(tuple(origin + lo * axis), tuple(axis), hi - lo, lo * slope, hi * slope))
    return out


def solid_candidates(
    surfaces,
    mesh,
    *,
    patches=None,
    face_labels=None,
    angle_tol: float = math.radians(0.5),
    tol: float | None = None,
    max_solids: int = 512,
) -> tuple:
    """Solid primitive candidates from ``surfaces`` (rules in the module docstring).

    Parameters
    ----------
    surfaces : sequence of Surface
        Detected and auxiliary surfaces.
    mesh : trimesh.Trimesh
    patches : list of (p_i,) int, optional
        Mesh faces on each surface (``surface_faces``); computed if not given.
    face_labels : (F,) int, optional
        Detector labels for ``patches`` (auxiliary planes have no faces).
    angle_tol : float
        Radians for "parallel" and "perpendicular".
    tol : float, optional
        Length for snapping patch extents to planes; default 1e-3 of the diagonal.
    max_solids : int
        Cap on the number of candidates (round solids first, then cuboids in order).

    Returns
    -------
    solids : tuple of Solid
    """
    surfaces = list(surfaces)
    diag = float(np.linalg.norm(np.ptp(np.asarray(mesh.bounds, float), axis=0)))
    if tol is None:
        tol = 1e-3 * diag
    if patches is None:
        patches = surface_faces(surfaces, mesh, tol=tol, face_labels=face_labels)
    patches = list(patches) + [np.zeros(0, int)] * (len(surfaces) - len(patches))
    found = round_candidates(surfaces, mesh, patches, angle_tol=angle_tol, tol=tol)
    found += cuboid_candidates(surfaces, mesh, patches, angle_tol=angle_tol, tol=tol)
    return tuple(found[:max_solids])


__all__ = ["cuboid_candidates", "round_candidates", "solid_candidates"]
