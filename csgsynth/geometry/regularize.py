"""Direction regularization of detected surfaces: parallel means exactly parallel.

RANSAC refits each primitive on its own inliers, so the two walls of a slot, a cap
and the cylinder it closes, or two faces of a block come out a few 1e-5 radians
apart. The CSG tree does not care, but the solid candidates do: a cuboid has exactly
parallel opposite faces, a capped cylinder has caps exactly perpendicular to its
axis, so a candidate built from slightly skewed planes has faces that are *not* the
problem's surfaces, and it cuts thin slivers through CITs that the sign matrix cannot
see (the tree is then right on every CIT representative and wrong on some volume
samples).

:func:`regularize` clusters the directions of all surfaces (plane normals, the axes
of cylinders, cones and tori) within the angle tolerance, heaviest (largest patch
area) first, replaces each by its cluster's area-weighted mean direction (snapped to
a coordinate axis when that is within the tolerance too), and refits the position
that the new direction leaves free: a plane's offset by its patch's area-weighted
mean, a cylinder's axis line through its patch's axial centre. Counts and order of
the surfaces are unchanged (so detector face labels stay valid); planes that end up
equal are merged by the caller's usual deduplication of sign columns.
"""

from __future__ import annotations

import math

import numpy as np

from ..csg.surfaces import Cone, Cylinder, Plane, Torus

_AXES = np.eye(3)


def _direction(surface) -> np.ndarray | None:
    if isinstance(surface, Plane):
        return np.asarray(surface.normal, float)
    if isinstance(surface, (Cylinder, Cone, Torus)):
        return np.asarray(surface.axis, float)
    return None


def direction_clusters(directions: list[np.ndarray], weights: np.ndarray, angle_tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Greedy clusters of undirected unit ``directions``, heaviest first.

    Returns
    -------
    labels : (n,) int
        Cluster of each direction.
    means : (c, 3) float
        Unit area-weighted mean direction per cluster, snapped to a coordinate axis
        when within ``angle_tol`` of one.
    """
    cos_limit = math.cos(angle_tol)
    order = np.lexsort((np.arange(len(directions)), -np.asarray(weights, float)))
    seeds: list[np.ndarray] = []
    labels = -np.ones(len(directions), int)
    for i in order:
        d = directions[i]
        for c, s in enumerate(seeds):
            if abs(float(d @ s)) >= cos_limit:
                labels[i] = c
                break
        else:
            labels[i] = len(seeds)
            seeds.append(d)
    means = np.zeros((len(seeds), 3))
    for c, s in enumerate(seeds):
        members = np.flatnonzero(labels == c)
        acc = np.zeros(3)
        for i in members:
            d = directions[i]
            acc += max(float(weights[i]), 1e-12) * (d if float(d @ s) >= 0 else -d)
        mean = acc / np.linalg.norm(acc)
        close = np.abs(_AXES @ mean) >= cos_limit
        if close.any():
            axis = int(np.argmax(np.abs(_AXES @ mean)))
            mean = np.sign(mean[axis]) * _AXES[axis]
        means[c] = mean
    return labels, means


def regularize(surfaces, mesh, patches, *, angle_tol: float) -> tuple:
    """Surfaces with directions equal within each cluster (module docstring).

    Parameters
    ----------
    surfaces : sequence of Surface
    mesh : trimesh.Trimesh
    patches : list of (p_i,) int
        Mesh faces per surface (``auxiliary.surface_faces``); empty for none.
    angle_tol : float
        Radians within which two directions count as one.

    Returns
    -------
    tuple of Surface
        Same length and order as ``surfaces``.
    """
    surfaces = list(surfaces)
    area = np.asarray(mesh.area_faces, float)
    centers = np.asarray(mesh.triangles_center, float)
    index = [i for i, s in enumerate(surfaces) if _direction(s) is not None]
    if not index:
        return tuple(surfaces)
    dirs = [_direction(surfaces[i]) for i in index]
    weights = np.array([float(area[patches[i]].sum()) if len(patches[i]) else 0.0 for i in index])
    labels, means = direction_clusters(dirs, weights, angle_tol)
    out = list(surfaces)
    for slot, i in enumerate(index):
        s, d = surfaces[i], dirs[slot]
        new = means[labels[slot]]
        new = new if float(new @ d) >= 0 else -new
        if np.array_equal(new, d):
            continue
        patch = np.asarray(patches[i], int)
        w = area[patch]
        centroid = (w @ centers[patch]) / w.sum() if len(patch) and w.sum() > 0 else None
        if isinstance(s, Plane):
            if centroid is not None:
                offset = float(w @ (centers[patch] @ new)) / float(w.sum())
            else:
                offset = float(new @ (s.offset * np.asarray(s.normal)))
            out[i] = Plane(tuple(new), offset)
        elif isinstance(s, Cylinder):
            point = np.asarray(s.point, float)
            if centroid is not None:
                point = point + float((centroid - point) @ d) * d
            out[i] = Cylinder(tuple(point), tuple(new), s.radius)
        elif isinstance(s, Cone):
            out[i] = Cone(s.apex, tuple(new), s.half_angle)
        elif isinstance(s, Torus):
            out[i] = Torus(s.center, tuple(new), s.major_radius, s.minor_radius)
    return tuple(out)


__all__ = ["direction_clusters", "regularize"]
