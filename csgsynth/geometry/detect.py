"""Surface primitive detection, the entry point of the geometry front end (InverseCSG 4.1.1).

``detect_surfaces`` samples the mesh surface, runs efficient RANSAC several times at
different local-sampling scales, pools and merges the candidates, labels the mesh
facets by the selection energy (:mod:`selection`), refits every used primitive on the
vertices and centroids of its facets (a tessellation puts its vertices on the true
surface, so this recovers exact parameters from clean meshes), merges near-identical
results once more and orients planes outward.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import trimesh

from ..csg.surfaces import Plane, Surface
from ..errors import InputError
from .ransac import Candidate, SampleGraph, ransac
from .ransac_fit import refit, to_surface
from .sampling import SurfaceSamples, bbox_diagonal, facet_allowance, fitted_normals, sample_surface
from .selection import group_similar, select
from .tolerances import KINDS, Tolerances

DEFAULT_RUNS = 3
# Under noise, facets whose size (sqrt(2 * area)) exceeds this many noise levels keep their normal.
_RELIABLE_FACET = 8.0


@dataclass(frozen=True)
class Detection:
    """Detected surface primitives of a mesh.

    Attributes
    ----------
    surfaces : tuple of Surface
        Planes are oriented: their outside (+normal) is the mesh's outside.
    face_labels : (F,) int
        Index into ``surfaces`` per mesh face, -1 for faces no primitive explains.
    samples : SurfaceSamples
        The surface samples RANSAC ran on.
    timings : dict of str to float
        Seconds per step: ``sample``, ``ransac``, ``select``, ``refit``, ``total``.
    stats : dict
        Counts: samples, candidates per run, merged candidates, surfaces per kind,
        unassigned area fraction, selection energy.
    """

    surfaces: tuple[Surface, ...]
    face_labels: np.ndarray
    samples: SurfaceSamples
    timings: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)


def detect_surfaces(mesh: trimesh.Trimesh, *, seed=0, tolerances: Tolerances = Tolerances(),
                    runs: int = DEFAULT_RUNS, kinds=KINDS) -> Detection:
    """Detect the planes, spheres, cylinders, cones and tori that make up ``mesh``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed, outward-oriented triangle mesh.
    seed : int or numpy.random.Generator
        Every random step (sampling, RANSAC runs, ICM order) derives from it.
    tolerances : Tolerances
    runs : int
        Number of RANSAC runs whose candidates are pooled (scales cycle through
        ``tolerances.scales``).
    kinds : sequence of str
        Primitive kinds to look for (a subset of ``KINDS``).

    Returns
    -------
    Detection
    """
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"detect_surfaces needs a trimesh.Trimesh, got {type(mesh).__name__}")
    runs = int(runs)
    if runs < 1:
        raise InputError(f"runs must be at least 1, got {runs}")
    kinds = tuple(kinds)
    unknown = [k for k in kinds if k not in KINDS]
    if unknown or not kinds:
        raise InputError(f"unknown primitive kinds {unknown!r} (known: {', '.join(KINDS)})")
    rng = np.random.default_rng(seed)
    child = rng.integers(0, 2**63 - 1, size=runs + 2)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    diag = bbox_diagonal(mesh)

    samples = sample_surface(mesh, spacing=tolerances.spacing, seed=int(child[0]))
    if tolerances.noise > 0:
        # Noise: facet normals and dihedral angles mean nothing; fitted normals are
        # smooth, so faceted round surfaces need no allowance either.
        # A facet much larger than the noise keeps a reliable normal of its own.
        own = np.asarray(mesh.face_normals, dtype=float)
        reliable = np.sqrt(2.0 * np.asarray(mesh.area_faces)) >= _RELIABLE_FACET * tolerances.noise * diag
        normals = fitted_normals(samples.points, samples.points, samples.normals)
        keep = reliable[samples.faces]
        normals[keep] = samples.normals[keep]
        samples = SurfaceSamples(samples.points, normals, samples.faces)
        allowance = np.zeros(len(mesh.faces))
        centroids = np.asarray(mesh.triangles_center, dtype=float)
        face_normals = fitted_normals(samples.points, centroids, own)
        face_normals[reliable] = own[reliable]
        # Fitted normals blend across edges: only reliable facets take the normal test.
        face_normals[~reliable] = np.nan
    else:
        allowance = facet_allowance(mesh, math.radians(tolerances.facet_angle))
        face_normals = np.asarray(mesh.face_normals, dtype=float)
    graph = SampleGraph.build(samples.points, tolerances.connect * tolerances.spacing * diag)
    timings["sample"] = time.perf_counter() - start

    tick = time.perf_counter()
    pool: list[Candidate] = []
    per_run = []
    for r in range(runs):
        found = ransac(samples.points, samples.normals, allowance[samples.faces], diag=diag, tolerances=tolerances, graph=graph,
                       seed=int(child[r + 1]), scale=tolerances.scales[r % len(tolerances.scales)],
                       run=r, kinds=kinds)
        per_run.append(len(found))
        pool.extend(found)
    merged = _merge_candidates(pool, diag, tolerances)
    timings["ransac"] = time.perf_counter() - tick

    tick = time.perf_counter()
    selection = select(mesh, merged, samples.points, allowance, face_normals, diag=diag, tolerances=tolerances, seed=int(child[-1]))
    timings["select"] = time.perf_counter() - tick

    tick = time.perf_counter()
    surfaces, labels = _finish(mesh, [merged[i] for i in selection.chosen], selection.labels, diag, tolerances)
    timings["refit"] = time.perf_counter() - tick
    timings["total"] = time.perf_counter() - start

    area = np.asarray(mesh.area_faces, dtype=float)
    stats = {
        "samples": len(samples),
        "faces": int(len(mesh.faces)),
        "candidates_per_run": per_run,
        "candidates": len(pool),
        "merged_candidates": len(merged),
        "surfaces": len(surfaces),
        "per_kind": {k: v for k, v in sorted(Counter(s.kind for s in surfaces).items())},
        "unassigned_area": float(area[labels < 0].sum() / area.sum()),
        "energy": selection.energy,
    }
    return Detection(tuple(surfaces), labels, samples, timings, stats)


def _merge_candidates(pool: list[Candidate], diag: float, tolerances: Tolerances) -> list[Candidate]:
    """Pool near-identical candidates: keep the best-supported row, unite the inliers."""
    if not pool:
        return []
    group = group_similar([to_surface(c.kind, c.params) for c in pool], diag=diag, tolerances=tolerances)
    merged = []
    for g in np.unique(group):
        members = [pool[i] for i in np.flatnonzero(group == g)]
        best = max(members, key=lambda c: c.inliers.size)
        inliers = np.unique(np.concatenate([c.inliers for c in members]))
        merged.append(Candidate(best.kind, best.params, inliers, best.run))
    return merged


def _finish(mesh, chosen: list[Candidate], labels: np.ndarray, diag: float, tolerances: Tolerances):
    """Refit the chosen primitives on their facets, merge equal results, orient planes."""
    tri = np.asarray(mesh.triangles, dtype=float)
    face_normals = np.asarray(mesh.face_normals, dtype=float)
    area = np.asarray(mesh.area_faces, dtype=float)
    faces_of = [np.flatnonzero(labels == i) for i in range(len(chosen))]
    rows = []
    for cand, faces in zip(chosen, faces_of):
        # Vertices of a tessellation lie on the true surface; centroids do not.
        verts = np.unique(tri[faces].reshape(-1, 3), axis=0)
        rows.append(refit(cand.kind, cand.params, verts, np.zeros_like(verts)))
    surfaces = [to_surface(c.kind, row) for c, row in zip(chosen, rows)]
    group = group_similar(surfaces, diag=diag, tolerances=tolerances)
    keep = np.unique(group)
    index = np.full(len(surfaces), -1, dtype=np.int64)
    index[keep] = np.arange(keep.size)
    out_labels = np.where(labels >= 0, index[group][np.maximum(labels, 0)], -1)
    out = []
    for k, g in enumerate(keep):
        surface = surfaces[g]
        if isinstance(surface, Plane):
            mine = out_labels == k
            outward = (area[mine, None] * face_normals[mine]).sum(axis=0)
            if float(np.dot(outward, surface.normal)) < 0:
                surface = surface.flipped()
        out.append(surface)
    return out, out_labels


__all__ = ["Detection", "detect_surfaces", "DEFAULT_RUNS"]
