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
from .ransac_fit import MIN_HALF_ANGLE, refit, to_surface
from .sampling import SurfaceSamples, bbox_diagonal, facet_allowance, fitted_normals, sample_surface
from .auxiliary import surface_faces
from .selection import group_similar, select
from .tolerances import DEFAULT_RESIDUAL, KINDS, RESIDUAL_KINDS, Tolerances

DEFAULT_RUNS = 3
# The residual pass's fits must pass through a clean patch's vertices to this fraction
# of the diagonal (a tessellation puts them on the true surface; files round them).
_RESIDUAL_TOL = 2e-4
# ... and carry at least this share of the mesh area: single facets of tessellated
# round surfaces the selection left out carry about 1e-5 each (150), zero-area
# slivers nothing; the surfaces it is for, 0.05% (162's ring) to 0.08% (160's holes).
_RESIDUAL_MIN_AREA = 1e-4
# A concave cylinder patch spanning less than this arc (degrees) about its axis is a
# fillet between two faces (131's and 153's, 60 degrees), not a hole (081's, 350) or a
# boss (147's, convex): left to the CITs' majority labels, as RANSAC left it, since
# modelling it costs a tree several nodes for a sliver of volume.
_RESIDUAL_FILLET_ARC = 180.0
# Under noise, facets whose least height exceeds this many noise levels keep their normal.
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
                    runs: int = DEFAULT_RUNS, kinds=KINDS, residual=DEFAULT_RESIDUAL,
                    deadline: float | None = None, cutoff: float | None = None) -> Detection:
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
    residual : bool or sequence of str
        On a clean mesh (``tolerances.noise == 0``), also fit the face patches the
        selection left unlabelled with these kinds (of ``RESIDUAL_KINDS``; True: both,
        False: none; default cylinders, :data:`DEFAULT_RESIDUAL`) (:func:`residual_surfaces`);
        they come last.
    deadline : float, optional
        ``time.time()`` after which no further RANSAC run starts (the first always
        runs); ``stats["runs"]`` says how many ran. For ``synthesize``'s ``timeout``.
    cutoff : float, optional
        ``time.time()`` after which a running RANSAC run, the first too, stops once it
        has found a candidate (noisy input can keep one going for minutes: 160 at 2%
        noise, 250 s). ``stats["deadline_reached"]``: either was reached.

    Returns
    -------
    Detection
    """
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"detect_surfaces needs a trimesh.Trimesh, got {type(mesh).__name__}")
    runs = int(runs)
    if runs < 1:
        raise InputError(f"runs must be at least 1, got {runs}")
    residual = residual_kinds(residual)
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
        # A facet much larger than the noise keeps a reliable normal of its own. Its
        # size is its least height (twice the area over the longest edge): a long
        # sliver of a CAD tessellation tilts by up to 90 degrees under noise far
        # below its length (145 at 0.25%: 194 large slivers of one plane, 83 to 90
        # degrees off it).
        own = np.asarray(mesh.face_normals, dtype=float)
        tri = np.asarray(mesh.triangles, dtype=float)
        longest = np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2).max(axis=1)
        height = 2.0 * np.asarray(mesh.area_faces) / np.maximum(longest, np.finfo(float).tiny)
        reliable = height >= _RELIABLE_FACET * tolerances.noise * diag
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
        if r and deadline is not None and time.time() >= deadline:
            break
        found = ransac(samples.points, samples.normals, allowance[samples.faces], diag=diag, tolerances=tolerances, graph=graph,
                       seed=int(child[r + 1]), scale=tolerances.scales[r % len(tolerances.scales)],
                       run=r, kinds=kinds, deadline=cutoff)
        per_run.append(len(found))
        pool.extend(found)
    merged = _merge_candidates(pool, diag, tolerances)
    timings["ransac"] = time.perf_counter() - tick

    tick = time.perf_counter()
    selection = select(mesh, merged, samples.points, allowance, face_normals, diag=diag, tolerances=tolerances, seed=int(child[-1]))
    timings["select"] = time.perf_counter() - tick

    tick = time.perf_counter()
    surfaces, labels = _finish(mesh, [merged[i] for i in selection.chosen], selection.labels, diag, tolerances)
    added = 0
    if residual and tolerances.noise == 0:
        surfaces, labels, added = residual_surfaces(mesh, surfaces, labels, diag, tolerances, kinds=residual)
    timings["refit"] = time.perf_counter() - tick
    timings["total"] = time.perf_counter() - start

    area = np.asarray(mesh.area_faces, dtype=float)
    stats = {
        "samples": len(samples),
        "faces": int(len(mesh.faces)),
        "runs": len(per_run),
        "deadline_reached": any(t is not None and time.time() >= t for t in (deadline, cutoff)),
        "candidates_per_run": per_run,
        "candidates": len(pool),
        "merged_candidates": len(merged),
        "surfaces": len(surfaces),
        "residual_surfaces": added,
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
        row = refit(cand.kind, cand.params, verts, np.zeros_like(verts))
        if cand.kind == "cone" and row[6] < MIN_HALF_ANGLE:
            row = cand.params  # the refit drifted into a cylinder: keep the candidate's cone
        rows.append(row)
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


def residual_kinds(residual) -> tuple[str, ...]:
    """The kinds the residual pass fits, from True (all), False/None (none) or kinds."""
    if residual is True:
        return RESIDUAL_KINDS
    if residual is False or residual is None:
        return ()
    if isinstance(residual, str):
        residual = (residual,)
    kinds = tuple(dict.fromkeys(residual))
    unknown = [k for k in kinds if k not in RESIDUAL_KINDS]
    if unknown:
        raise InputError(f"the residual pass fits {' and '.join(RESIDUAL_KINDS)}, not {', '.join(map(repr, unknown))}")
    return tuple(k for k in RESIDUAL_KINDS if k in kinds)


def residual_surfaces(mesh, surfaces, labels: np.ndarray, diag: float, tolerances: Tolerances,
                      kinds=RESIDUAL_KINDS):
    """Planes and cylinders fitted to the connected patches of faces no selected
    primitive explains, on clean meshes.

    RANSAC needs ``min_points`` samples on a surface and the selection a label cost's
    worth of facets, so a surface showing only a sliver of area (a pin's base ring
    left visible by a sphere's tessellation, 162; a small cross hole, 160) ends up
    unlabeled. Facets of a known round surface (vertices on it, normals following it)
    are labelled with it first, and a patch that bends smoothly into a round surface
    all round its rim is taken for facets of it and left. A clean tessellation puts a patch's vertices on its surface, so
    each patch of unlabeled faces (connected across edges no sharper than
    ``facet_angle``) is fitted directly: a plane when its face
    normals agree within the plane angle, else a cylinder when they are all
    perpendicular to one axis. A fit is kept when every vertex of the patch lies
    within ``_RESIDUAL_TOL`` of the diagonal; its faces are labelled with it (an
    existing near-identical surface is reused). Only fits of ``kinds`` are kept (a
    plane-like patch is not tried as a cylinder), and a concave cylinder patch spanning
    under ``_RESIDUAL_FILLET_ARC`` about its axis (a fillet) is left unlabelled.

    Returns
    -------
    surfaces : list of Surface
    labels : (F,) int
    added : int
        Surfaces added.
    """
    import trimesh.graph

    labels = np.asarray(labels, dtype=np.int64).copy()
    surfaces = list(surfaces)
    free = labels < 0
    loose = np.flatnonzero(free)
    if not len(loose):
        return surfaces, labels, 0
    adjacency = np.asarray(mesh.face_adjacency)
    angles = np.asarray(mesh.face_adjacency_angles)
    # Patches meet at sharp edges (a cap and its cylinder): join across smooth ones only.
    smooth = angles <= math.radians(tolerances.facet_angle)
    edges = adjacency[free[adjacency].all(axis=1) & smooth]
    components = trimesh.graph.connected_components(edges, nodes=loose, min_len=1)
    components = sorted((np.sort(np.asarray(c, dtype=int)) for c in components), key=lambda c: int(c[0]))
    tri = np.asarray(mesh.triangles, dtype=float)
    face_normals = np.asarray(mesh.face_normals, dtype=float)
    area = np.asarray(mesh.area_faces, dtype=float)
    tight = _RESIDUAL_TOL * diag
    # Facets of a tessellated round surface the selection left out are that surface's,
    # not planes of their own: a facet whose vertices lie on a known round surface and
    # whose normal follows it is labelled with it.
    rounds = [i for i, s in enumerate(surfaces) if not isinstance(s, Plane)]
    on_round = np.full(len(labels), -1, dtype=np.int64)
    if rounds:
        angle = math.radians(tolerances.round_angle + tolerances.facet_angle)
        for i, patch in zip(rounds, surface_faces([surfaces[i] for i in rounds], mesh, tol=tight, angle=angle)):
            patch = patch[(labels[patch] < 0) & (on_round[patch] < 0)]
            on_round[patch] = i
    labels[on_round >= 0] = on_round[on_round >= 0]
    added = 0
    least = _RESIDUAL_MIN_AREA * float(area.sum())
    for comp in components:
        comp = comp[labels[comp] < 0]
        if not len(comp) or area[comp].sum() < least:
            continue
        mine = np.zeros(len(labels), dtype=bool)
        mine[comp] = True
        rim = mine[adjacency].sum(axis=1) == 1
        if rim.any():
            outside = np.where(mine[adjacency[rim, 0]], adjacency[rim, 1], adjacency[rim, 0])
            bends = angles[rim]
            is_round = np.array([k >= 0 and not isinstance(surfaces[k], Plane) for k in labels[outside]], dtype=bool)
            if np.all((bends > math.radians(0.5)) & (bends <= math.radians(tolerances.facet_angle)) & is_round):
                continue  # facets of a round tessellation, bending smoothly into it all round
        found = _patch_fit(tri[comp].reshape(-1, 3), face_normals[comp], area[comp], tight, tolerances)
        if found is None or found.kind not in kinds:
            continue
        if found.kind == "cylinder" and _is_fillet(found, tri[comp], face_normals[comp]):
            continue
        if isinstance(found, Plane):
            outward = (area[comp, None] * face_normals[comp]).sum(axis=0)
            if float(np.dot(outward, found.normal)) < 0:
                found = found.flipped()
        same = group_similar([*surfaces, found], diag=diag, tolerances=tolerances)
        index = int(same[-1])
        if index == len(surfaces):
            surfaces.append(found)
            added += 1
        labels[comp] = index
    return surfaces, labels, added


def _perpendicular(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``axis`` to a right-handed frame."""
    e1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _is_fillet(cylinder, triangles: np.ndarray, normals: np.ndarray) -> bool:
    """Whether a cylinder patch is concave (its outward normals face the axis) and
    spans less than ``_RESIDUAL_FILLET_ARC`` about it."""
    point, axis = np.asarray(cylinder.point), np.asarray(cylinder.axis)
    centres = triangles.mean(axis=1) - point
    radial = centres - np.outer(centres @ axis, axis)
    radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-300)
    if float(np.einsum("ij,ij->i", radial, normals).mean()) >= 0:
        return False  # convex: a boss or a rounded edge of material
    vertices = triangles.reshape(-1, 3) - point
    e1, e2 = _perpendicular(axis)
    theta = np.sort(np.arctan2(vertices @ e2, vertices @ e1))
    gaps = np.diff(np.r_[theta, theta[0] + 2 * math.pi])
    return math.degrees(2 * math.pi - float(gaps.max())) < _RESIDUAL_FILLET_ARC


def _patch_fit(points: np.ndarray, normals: np.ndarray, area: np.ndarray, tol: float, tolerances: Tolerances):
    """A plane or a cylinder within ``tol`` of every point of a patch, or None."""
    mean = (area[:, None] * normals).sum(axis=0)
    if np.linalg.norm(mean) > 0:
        n = mean / np.linalg.norm(mean)
        if np.all(normals @ n >= math.cos(tolerances.angle("plane"))):
            row = refit("plane", np.r_[n, float(points.mean(axis=0) @ n)], points, np.tile(n, (len(points), 1)))
            surface = to_surface("plane", row)
            if np.max(np.abs(surface.f(points))) <= tol:
                return surface
            return None
    if len(normals) < 4:
        return None
    # Cylinder: the normals span a plane; the axis is their least direction.
    _, sv, vt = np.linalg.svd(normals, full_matrices=False)
    axis = vt[-1]
    if np.max(np.abs(normals @ axis)) > math.sin(tolerances.angle("cylinder")) or sv[1] < 0.3 * sv[0]:
        return None
    e1, e2 = _perpendicular(axis)
    uv = np.c_[points @ e1, points @ e2]
    # Algebraic circle fit: u^2 + v^2 = a u + b v + c.
    design = np.c_[uv, np.ones(len(uv))]
    (a, b, c), *_ = np.linalg.lstsq(design, (uv ** 2).sum(axis=1), rcond=None)
    radius2 = c + (a * a + b * b) / 4.0
    if not radius2 > 0:
        return None
    centre = (a / 2.0) * e1 + (b / 2.0) * e2
    row = refit("cylinder", np.r_[centre, axis, math.sqrt(radius2)], points, np.zeros_like(points))
    surface = to_surface("cylinder", row)
    if np.max(np.abs(surface.f(points))) <= tol:
        return surface
    return None


__all__ = ["Detection", "detect_surfaces", "residual_kinds", "residual_surfaces", "DEFAULT_RESIDUAL", "DEFAULT_RUNS",
           "RESIDUAL_KINDS"]
