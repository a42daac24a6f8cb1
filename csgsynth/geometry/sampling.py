"""Seeded samples on a mesh surface (with normals) and in a bounding box.

Densities are stated relative to the bounding-box diagonal so that the same settings
fit models of any size: ``spacing`` is the mean distance between neighbouring surface
samples divided by the diagonal, i.e. ``n = area / (spacing * diag)**2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..errors import InputError

# Largest normal deviation on a facet curved both ways, per unit dihedral angle.
_DIAGONAL = math.sqrt(0.5)
# Never make more surface samples than this (about 50 MB of arrays).
MAX_SURFACE_SAMPLES = 2_000_000


@dataclass(frozen=True)
class SurfaceSamples:
    """Points on a mesh surface.

    Attributes
    ----------
    points : (n, 3) float
    normals : (n, 3) float
        Unit outward normals (the facet normal, or a local fit under noise).
    faces : (n,) int
        Index of the mesh face each sample lies on.
    """

    points: np.ndarray
    normals: np.ndarray
    faces: np.ndarray

    def __len__(self) -> int:
        return int(self.points.shape[0])


def bbox_diagonal(mesh: trimesh.Trimesh) -> float:
    """Length of the axis-aligned bounding-box diagonal of ``mesh``; InputError if zero."""
    bounds = np.asarray(mesh.bounds, dtype=float)
    diag = float(np.linalg.norm(bounds[1] - bounds[0]))
    if not math.isfinite(diag) or diag <= 0:
        raise InputError(f"the mesh has a degenerate bounding box {bounds.tolist()}")
    return diag


def sample_surface(mesh: trimesh.Trimesh, *, spacing: float, seed) -> SurfaceSamples:
    """Area-weighted uniform samples on ``mesh`` with their facet normals.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A triangle mesh with outward winding.
    spacing : float
        Mean distance between samples / bounding-box diagonal, in (0, 0.2].
    seed : int or numpy.random.Generator
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    SurfaceSamples
        ``n = ceil(area / (spacing * diag)**2)`` samples.
    """
    spacing = float(spacing)
    if not (0 < spacing <= 0.2):
        raise InputError(f"spacing must be in (0, 0.2], got {spacing}")
    if len(mesh.faces) == 0:
        raise InputError("the mesh has no faces")
    rng = np.random.default_rng(seed)
    diag = bbox_diagonal(mesh)
    areas = np.asarray(mesh.area_faces, dtype=float)
    total = float(areas.sum())
    if not total > 0:
        raise InputError("the mesh has zero surface area")
    count = int(math.ceil(total / (spacing * diag) ** 2))
    if count > MAX_SURFACE_SAMPLES:
        raise InputError(
            f"spacing {spacing} asks for {count} surface samples (more than {MAX_SURFACE_SAMPLES})"
        )
    faces = rng.choice(len(areas), size=count, p=areas / total)
    # Uniform barycentric coordinates: fold the unit square onto the triangle.
    uv = rng.random((count, 2))
    flip = uv.sum(axis=1) > 1.0
    uv[flip] = 1.0 - uv[flip]
    tri = np.asarray(mesh.triangles, dtype=float)[faces]
    points = tri[:, 0] + uv[:, :1] * (tri[:, 1] - tri[:, 0]) + uv[:, 1:] * (tri[:, 2] - tri[:, 0])
    normals = np.asarray(mesh.face_normals, dtype=float)[faces]
    return SurfaceSamples(points, normals, faces.astype(np.int64))


def facet_allowance(mesh: trimesh.Trimesh, limit: float) -> np.ndarray:
    """Per facet, the normal deviation its tessellation may hide, in radians.

    A round surface cut into flat facets whose normals turn by ``delta`` between
    neighbours has facet normals up to ``delta / 2`` off the true normal along one
    direction, ``delta / sqrt(2)`` at the corner of a facet curved both ways (a
    sphere's quads). So a facet's allowance is ``delta / sqrt(2)``, at most ``limit``,
    for its largest dihedral angle ``delta`` to a neighbour that turns by at most
    ``2 * limit`` (sharper edges are features, not tessellation); 0 for facets with
    only sharp or flat neighbours.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    limit : float
        Largest allowance, radians.

    Returns
    -------
    allowance : (F,) float
    """
    adjacency = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    angles = np.asarray(mesh.face_adjacency_angles, dtype=float)
    half = np.where(angles <= 2.0 * limit, np.minimum(_DIAGONAL * angles, limit), 0.0)
    out = np.zeros(len(mesh.faces))
    np.maximum.at(out, adjacency[:, 0], half)
    np.maximum.at(out, adjacency[:, 1], half)
    return out


def fitted_normals(cloud: np.ndarray, query: np.ndarray, orient: np.ndarray, *, neighbours: int = 160,
                   chunk: int = 4096) -> np.ndarray:
    """Normals of local plane fits to a point cloud, oriented like rough normals.

    Under vertex noise a facet normal is meaningless; the smallest principal direction
    of the ``neighbours`` cloud points nearest to a query point is a robust estimate.

    Parameters
    ----------
    cloud : (n, 3) float
        Surface samples.
    query : (m, 3) float
        Where to estimate normals (e.g. the samples themselves, or facet centroids).
    orient : (m, 3) float
        Rough outward normals at ``query``; each fit is flipped to agree with it.
    neighbours : int
        Cloud points per fit.
    chunk : int
        Query points fitted at a time (bounds memory to ``chunk * neighbours * 3`` floats).

    Returns
    -------
    normals : (m, 3) float
    """
    tree = cKDTree(cloud)
    k = min(len(cloud), int(neighbours))
    out = np.empty((len(query), 3))
    for start in range(0, len(query), chunk):
        stop = min(start + chunk, len(query))
        _, idx = tree.query(query[start:stop], k=k)
        nbr = cloud[idx.reshape(stop - start, k)]
        d = nbr - nbr.mean(axis=1, keepdims=True)
        cov = np.einsum("nki,nkj->nij", d, d)
        _, vecs = np.linalg.eigh(cov)
        out[start:stop] = vecs[:, :, 0]
    sign = np.sign(np.einsum("ij,ij->i", out, orient))
    sign[sign == 0] = 1.0
    return out * sign[:, None]


def sample_volume(bbox, n: int, *, seed) -> np.ndarray:
    """Stratified uniform samples in an axis-aligned box.

    The box is cut into about ``n`` equal cells; cells are visited in a seeded random
    order and one uniform point is drawn in each, so the samples cover the box evenly.

    Parameters
    ----------
    bbox : (2, 3) float
        Lower and upper corner.
    n : int
        Number of samples.
    seed : int or numpy.random.Generator

    Returns
    -------
    points : (n, 3) float
    """
    box = np.asarray(bbox, dtype=float)
    if box.shape != (2, 3) or not np.all(np.isfinite(box)):
        raise InputError(f"bbox must be a finite (2, 3) array, got shape {box.shape}")
    extent = box[1] - box[0]
    if np.any(extent <= 0):
        raise InputError(f"bbox must have positive extent, got {box.tolist()}")
    n = int(n)
    if n < 0:
        raise InputError(f"the number of volume samples must be non-negative, got {n}")
    rng = np.random.default_rng(seed)
    if n == 0:
        return np.empty((0, 3))
    # Cells proportional to the box's shape, at least n of them.
    per = (n / float(np.prod(extent))) ** (1.0 / 3.0)
    cells = np.maximum(1, np.ceil(extent * per)).astype(int)
    while int(np.prod(cells)) < n:
        cells[int(np.argmin(cells / extent))] += 1
    total = int(np.prod(cells))
    chosen = rng.permutation(total)[:n]
    ijk = np.stack(np.unravel_index(chosen, tuple(cells)), axis=1).astype(float)
    return box[0] + (ijk + rng.random((n, 3))) / cells * extent


__all__ = ["SurfaceSamples", "sample_surface", "sample_volume", "bbox_diagonal", "facet_allowance", "fitted_normals"]
