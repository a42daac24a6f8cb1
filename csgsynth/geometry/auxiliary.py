"""Auxiliary planes (InverseCSG 4.1.2): the hidden planes a describable tree needs.

Detection finds only visible surfaces; a cuboid half buried in another solid has a
face nowhere on the mesh. Following Shapiro and Vossler, candidate planes are placed
at *anchors* and made parallel to the *directions* of the detected surfaces:

- directions: the detected planes' normals and the axes of cylinders, cones and tori
  (plus x, y, z for the bounding box);
- anchors: the mesh's extent along every direction (bounding-box planes), the
  offsets along every direction where much mesh area faces it (planes a detector
  missed, e.g. under noise), sphere
  centres (and their tangent planes), torus centre planes, cylinder and cone axis
  extents (where their faces end along the axis), planes through an axis and tangent
  to a cylinder for every perpendicular direction, and the ends of every planar face
  patch along the directions in its plane.

A candidate is added only if it lowers the CIT impurity: greedily, the candidate that
most reduces the number of samples disagreeing with their CIT's majority label is
added, until no candidate removes at least ``min_gain`` samples; then the best pair
of candidates is added if together they remove ``2 * min_gain`` (a cell that only two
planes at once split off), and the greedy goes on.

*Slot planes* (:func:`slot_planes`, optional) are added without that test: where a
plane is tangent to a cylinder, as the sides of an arm ending in a boss of its width,
of a tab with a rounded end or of a slot are, the plane through the cylinder's axis
perpendicular to it, which is where the straight part ends. Where the arm ends inside
a boss (a union) no sample's label depends on that plane, so the impurity test never
asks for it, yet a tree needs it to write the arm as one box from axis to axis (130:
29 -> 17 nodes).
"""

from __future__ import annotations

import math

import numpy as np

from ..csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus, canonical_axis
from .cit import group_signs, sign_matrix


def surface_faces(surfaces, mesh, *, tol: float, face_labels=None, angle: float = 0.45) -> list[np.ndarray]:
    """The mesh faces lying on each surface (its *patch*).

    Parameters
    ----------
    surfaces : sequence of Surface, length k
    mesh : trimesh.Trimesh
    tol : float
        Distance (length units) within which a face's three vertices must lie.
    face_labels : (F,) int, optional
        A detector's face-to-surface labels (-1 for none); used instead of distances.
    angle : float
        Largest angle (radians) between a face normal and the surface normal.

    Returns
    -------
    patches : list of (p_i,) int
        Face indices per surface, sorted.
    """
    if face_labels is not None:
        labels = np.asarray(face_labels, dtype=int)
        return [np.flatnonzero(labels == i) for i in range(len(surfaces))]
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces)
    normals = np.asarray(mesh.face_normals)
    centers = vertices[faces].mean(axis=1)
    cos_limit = math.cos(angle)
    patches = []
    for surface in surfaces:
        near = np.abs(surface.f(vertices)) <= tol
        candidates = np.flatnonzero(near[faces].all(axis=1))
        if len(candidates) and not isinstance(surface, Plane):
            grad = _gradient(surface, centers[candidates], tol)
            candidates = candidates[np.abs(np.einsum("ij,ij->i", grad, normals[candidates])) >= cos_limit]
        elif len(candidates):
            dots = np.abs(normals[candidates] @ np.asarray(surface.normal))
            candidates = candidates[dots >= cos_limit]
        patches.append(candidates)
    return patches


def _gradient(surface, points: np.ndarray, h: float) -> np.ndarray:
    """Unit gradient of ``surface.f`` at ``points`` by central differences."""
    grad = np.empty_like(points)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        grad[:, axis] = surface.f(points + step) - surface.f(points - step)
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    return grad / np.where(norm > 0, norm, 1.0)


def surface_directions(surfaces, angle_tol: float) -> np.ndarray:
    """Distinct undirected directions of the surfaces, ``(d, 3)`` unit, canonical sign.

    Plane normals and the axes of cylinders, cones and tori, in surface order; two
    directions within ``angle_tol`` radians count as one (the first is kept).
    """
    found: list[np.ndarray] = []
    cos_limit = math.cos(angle_tol)
    for surface in surfaces:
        if isinstance(surface, Plane):
            raw = surface.normal
        elif isinstance(surface, (Cylinder, Cone, Torus)):
            raw = surface.axis
        else:
            continue
        d = np.asarray(canonical_axis(tuple(raw)))
        if all(abs(float(d @ e)) < cos_limit for e in found):
            found.append(d)
    return np.array(found).reshape(-1, 3)


def support_offsets(mesh, direction: np.ndarray, *, angle: float, bins: int = 400, share: float = 0.002) -> list[float]:
    """Offsets along ``direction`` where much mesh area faces that direction.

    The area of faces whose normal is within ``angle`` of +-``direction`` is binned
    by the faces' offset; a bin holding at least ``share`` of the mesh area and no
    less than its neighbours is a peak, and its area-weighted mean offset is
    returned. These are the planes a detector missed (under noise, say): their faces
    are there even if no primitive was fitted to them.
    """
    normals = np.asarray(mesh.face_normals)
    facing = np.abs(normals @ direction) >= math.cos(angle)
    if not facing.any():
        return []
    area = np.asarray(mesh.area_faces)[facing]
    proj = np.asarray(mesh.triangles_center)[facing] @ direction
    lo, hi = float(proj.min()), float(proj.max())
    if hi - lo <= 0:
        return [lo]
    index = np.minimum(((proj - lo) / (hi - lo) * bins).astype(int), bins - 1)
    weight = np.bincount(index, weights=area, minlength=bins)
    moment = np.bincount(index, weights=area * proj, minlength=bins)
    padded = np.r_[0.0, weight, 0.0]
    peaks = np.flatnonzero((weight >= share * float(mesh.area)) & (weight >= padded[:-2]) & (weight >= padded[2:]))
    return [float(moment[i] / weight[i]) for i in peaks]


def anchor_planes(surfaces, mesh, patches, *, angle_tol: float) -> list[Plane]:
    """Candidate auxiliary planes at the anchors of ``surfaces`` (module docstring).

    Parameters
    ----------
    surfaces : sequence of Surface
    mesh : trimesh.Trimesh
    patches : list of (p_i,) int
        ``surface_faces`` of each surface.
    angle_tol : float
        Radians; directions closer than this are merged, and "perpendicular" means
        within this of 90 degrees.

    Returns
    -------
    planes : list of Plane
        Oriented along the canonical direction, in generation order (may repeat).
    """
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces)
    dirs = surface_directions(surfaces, angle_tol)
    box_dirs = np.concatenate([dirs, np.eye(3)]) if len(dirs) else np.eye(3)
    sin_limit = math.sin(angle_tol)
    out: list[Plane] = []

    def add(direction, offset):
        out.append(Plane(tuple(direction), float(offset)))

    def perpendicular(axis):
        return [d for d in dirs if abs(float(d @ axis)) <= sin_limit]

    for d in box_dirs:
        proj = vertices @ d
        add(d, proj.min())
        add(d, proj.max())
        for offset in support_offsets(mesh, d, angle=math.radians(20.0)):
            add(d, offset)
    for surface, patch in zip(surfaces, patches):
        patch_vertices = vertices[np.unique(faces[patch])] if len(patch) else np.zeros((0, 3))
        if isinstance(surface, Sphere):
            c = np.asarray(surface.center)
            for d in dirs:
                for shift in (-surface.radius, 0.0, surface.radius):
                    add(d, c @ d + shift)
        elif isinstance(surface, Torus):
            c, a = np.asarray(surface.center), np.asarray(canonical_axis(surface.axis))
            for shift in (-surface.minor_radius, 0.0, surface.minor_radius):
                add(a, c @ a + shift)
            for d in perpendicular(a):
                add(d, c @ d)
        elif isinstance(surface, (Cylinder, Cone)):
            a = np.asarray(canonical_axis(surface.axis))
            origin = np.asarray(surface.point if isinstance(surface, Cylinder) else surface.apex)
            if len(patch_vertices):
                s = patch_vertices @ a
                add(a, s.min())
                add(a, s.max())
            if isinstance(surface, Cone):
                add(a, origin @ a)
            for d in perpendicular(a):
                add(d, origin @ d)
                if isinstance(surface, Cylinder):
                    add(d, origin @ d - surface.radius)
                    add(d, origin @ d + surface.radius)
        elif isinstance(surface, Plane) and len(patch_vertices):
            for d in perpendicular(np.asarray(surface.normal)):
                proj = patch_vertices @ d
                add(d, proj.min())
                add(d, proj.max())
    return out


def distinct_planes(planes, existing, *, angle_tol: float, offset_tol: float) -> list[Plane]:
    """``planes`` without repeats and without planes equal to one of ``existing``.

    Two planes are equal when their normals agree up to sign within ``angle_tol`` and
    their (sign-matched) offsets within ``offset_tol``; the first of equals is kept.
    """
    kept: list[Plane] = []
    reference = [s for s in existing if isinstance(s, Plane)]
    normals = np.zeros((len(reference) + len(planes), 3))
    offsets = np.zeros(len(reference) + len(planes))
    for i, p in enumerate(reference):
        normals[i], offsets[i] = p.normal, p.offset
    count = len(reference)
    cos_limit = math.cos(angle_tol)
    for plane in planes:
        n = np.asarray(plane.normal)
        dots = normals[:count] @ n
        same = (np.abs(dots) >= cos_limit) & (np.abs(plane.offset - np.sign(dots) * offsets[:count]) <= offset_tol)
        if not same.any():
            kept.append(plane)
            normals[count], offsets[count] = n, plane.offset
            count += 1
    return kept


def slot_planes(surfaces, *, tol: float, angle_tol: float = math.radians(0.5),
                offset_tol: float = 0.0) -> list[Plane]:
    """Planes through cylinder axes where a plane of ``surfaces`` is tangent to the cylinder.

    For every cylinder and every plane parallel to its axis whose distance from the
    axis is the radius within ``tol``, the plane through the axis perpendicular to
    that plane, when its normal is already a plane normal of ``surfaces`` (a direction
    the part has faces in; a tangent to a round face at an odd angle gives none).

    Parameters
    ----------
    surfaces : sequence of Surface
    tol : float
        Length within which a plane counts as tangent.
    angle_tol : float
        Radians, for "parallel" and "the same direction".
    offset_tol : float
        Planes within this of one of ``surfaces`` (or of an earlier slot plane) are
        dropped (:func:`distinct_planes`).

    Returns
    -------
    planes : list of Plane
        Oriented along the canonical direction, in surface order.
    """
    planes = [s for s in surfaces if isinstance(s, Plane)]
    if not planes:
        return []
    normals = np.array([p.normal for p in planes], dtype=float)
    offsets = np.array([p.offset for p in planes], dtype=float)
    sin_limit, cos_limit = math.sin(angle_tol), math.cos(angle_tol)
    out: list[Plane] = []
    for cylinder in surfaces:
        if not isinstance(cylinder, Cylinder):
            continue
        axis = np.asarray(canonical_axis(cylinder.axis))
        origin = np.asarray(cylinder.point, dtype=float)
        parallel = np.abs(normals @ axis) <= sin_limit
        tangent = parallel & (np.abs(np.abs(normals @ origin - offsets) - cylinder.radius) <= tol)
        for n in normals[tangent]:
            d = np.cross(axis, n)
            d = np.asarray(canonical_axis(tuple(d / np.linalg.norm(d))))
            if np.any(np.abs(normals @ d) >= cos_limit):
                out.append(Plane(tuple(d), float(origin @ d)))
    return distinct_planes(out, surfaces, angle_tol=angle_tol, offset_tol=offset_tol)


def misclassified(groups: np.ndarray, labels: np.ndarray) -> int:
    """Samples disagreeing with their group's majority label."""
    m = int(groups.max()) + 1 if len(groups) else 0
    total = np.bincount(groups, minlength=m)
    positive = np.bincount(groups, weights=labels.astype(float), minlength=m)
    return int(np.minimum(positive, total - positive).sum())


def _group_sums(values: np.ndarray, groups: np.ndarray, m: int) -> np.ndarray:
    """``(m, c)`` column sums of ``values`` (n, c) per group id in ``groups`` (n,)."""
    out = np.zeros((m, values.shape[1]), dtype=np.int64)
    if not len(groups):
        return out
    order = np.argsort(groups, kind="stable")
    ids, starts = np.unique(groups[order], return_index=True)
    out[ids] = np.add.reduceat(values[order], starts, axis=0, dtype=np.int64)
    return out


def select_by_impurity(
    candidates,
    groups: np.ndarray,
    points: np.ndarray,
    labels: np.ndarray,
    *,
    max_planes: int,
    min_gain: int,
    max_memory: int,
    seed: int,
    max_rows: int = 20_000,
    pair_pool: int = 48,
    uniform: np.ndarray | None = None,
    pair_min_volume: float = 0.002,
) -> list[int]:
    """Greedy choice of candidate planes that split impure CITs into pure ones.

    Parameters
    ----------
    candidates : sequence of Plane, length c
    groups : (n,) int
        CIT of every sample under the current surfaces.
    points : (n, 3) float
    labels : (n,) bool
    max_planes : int
    min_gain : int
        A plane is added only if it lowers the misclassified count by this many.
    max_memory : int
        Bytes for the candidates' sign matrix on the impure samples.
    seed : int
        Seeds the subsample of impure samples when there are more than fit.
    max_rows : int
        Most impure samples used to score the candidates.
    pair_pool : int
        When no single candidate gains ``min_gain``, pairs among this many candidates
        (those of largest Gini gain) are tried; the best pair is added if it gains
        ``2 * min_gain`` samples and corrects at least ``pair_min_volume`` of the
        solid's volume. 0 turns pairs off.
    uniform : (n,) bool, optional
        Which samples are volume-uniform (the rest, e.g. near-surface samples, are
        denser and say nothing of volume); without it no pair is added.
    pair_min_volume : float
        Fraction of the solid's volume (its uniform inside samples) a pair must
        correct: two more planes cost the trees literals (041's pair corrected 0.08%
        of its volume for 6 more nodes, 081's 0.07% for 18) where 107's four corner
        cells, 0.8% of its volume, need them.

    Returns
    -------
    chosen : list of int
        Indices into ``candidates``, in the order they were added.
    """
    labels = np.asarray(labels, dtype=bool)
    if not len(candidates) or not len(points):
        return []
    total = np.bincount(groups)
    positive = np.bincount(groups, weights=labels.astype(float))
    rows = np.flatnonzero((np.minimum(positive, total - positive) > 0)[groups])
    impure_rows = len(rows)
    cap = min(max(int(max_memory) // (4 * len(candidates)), 1000), max_rows)
    if len(rows) > cap:
        rows = np.sort(np.random.default_rng(seed).choice(rows, cap, replace=False))
    if not len(rows):
        return []
    # The volume unit of a pair's correction: uniform inside samples, scaled to the subsample.
    if uniform is None:
        pair_pool = 0
        sub_uniform = np.zeros(len(rows), dtype=bool)
        unit = 1.0
    else:
        uniform = np.asarray(uniform, dtype=bool)
        sub_uniform = uniform[rows]
        unit = max(float(np.count_nonzero(uniform & labels)), 1.0) * len(rows) / max(impure_rows, 1)
    cand_signs = sign_matrix(candidates, points[rows], max_memory=max_memory).astype(np.uint8)
    sub_labels = labels[rows]
    sub_groups = groups[rows]
    chosen: list[int] = []
    available = np.ones(len(candidates), dtype=bool)
    for _ in range(max_planes):
        # Only samples of impure groups can gain; pure groups stay pure when split.
        _, local, tot = np.unique(sub_groups, return_inverse=True, return_counts=True)
        local = local.ravel()
        pos = np.bincount(local, weights=sub_labels.astype(float), minlength=len(tot))
        impure = np.minimum(pos, tot - pos) > 0
        keep = impure[local]
        if not keep.any():
            break
        if not keep.all():
            cand_signs, sub_labels, sub_groups = cand_signs[keep], sub_labels[keep], sub_groups[keep]
            sub_uniform = sub_uniform[keep]
            continue
        tot1 = _group_sums(cand_signs, local, len(tot))
        pos1 = _group_sums(cand_signs[sub_labels], local[sub_labels], len(tot))
        tot0 = tot[:, None] - tot1
        pos0 = pos[:, None] - pos1
        current = float(np.minimum(pos, tot - pos).sum())
        after = (np.minimum(pos1, tot1 - pos1) + np.minimum(pos0, tot0 - pos0)).sum(axis=0)
        gain = np.where(available, current - after, -np.inf)
        best = int(np.argmax(gain))
        if gain[best] >= min_gain:
            picks = [best]
        else:
            # No single plane helps: a cell may need two at once (a corner cell beside
            # a cylinder tangent to two planes shares its sign vector with the far
            # side of both; only the two planes through the axis together split it).
            pair = _best_pair(cand_signs, local, sub_labels, tot, pos, tot1, pos1, current, available, pair_pool)
            if pair is None or pair[2] < 2 * min_gain or len(chosen) + 2 > max_planes:
                break
            split = local * 4 + cand_signs[:, pair[0]] * 2 + cand_signs[:, pair[1]]
            corrected = _uniform_misclassified(local, sub_labels, sub_uniform) - _uniform_misclassified(split, sub_labels, sub_uniform)
            if corrected < pair_min_volume * unit:
                break
            picks = [pair[0], pair[1]]
        for pick in picks:
            chosen.append(pick)
            available[pick] = False
            _, sub_groups = np.unique(sub_groups * 2 + cand_signs[:, pick], return_inverse=True)
            sub_groups = sub_groups.ravel()
    return chosen


def _uniform_misclassified(groups: np.ndarray, labels: np.ndarray, uniform: np.ndarray) -> int:
    """Uniform samples disagreeing with their group's majority label (ties inside)."""
    _, inverse, counts = np.unique(groups, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    positive = np.bincount(inverse, weights=labels.astype(float), minlength=len(counts))
    majority = positive * 2 >= counts
    return int(np.count_nonzero(uniform & (labels != majority[inverse])))


def _best_pair(cand_signs, local, labels, tot, pos, tot1, pos1, current: float, available, pool: int):
    """The two candidates that together most lower the misclassified count.

    Only the ``pool`` available candidates of largest Gini gain over the impure groups
    are paired: a plane that lowers no misclassified count by itself can still make
    a group purer (a corner's far side becomes one pure cell), and one that cuts no
    impure group cannot help. ``tot1``, ``pos1`` (samples and positives of each group
    inside each candidate) and ``current`` (the misclassified count) are the greedy
    step's.

    Returns
    -------
    (i, j, gain) or None
    """
    if pool < 2 or not available.any():
        return None

    def gini(p, t):
        return np.divide(2.0 * p * (t - p), t, out=np.zeros_like(p, dtype=float), where=t > 0)

    tot1, pos1 = tot1.astype(float), pos1.astype(float)
    t, p = tot[:, None].astype(float), pos[:, None].astype(float)
    score = (gini(p, t) - gini(pos1, tot1) - gini(p - pos1, t - tot1)).sum(axis=0)
    score = np.where(available, score, -1.0)
    top = np.argsort(-score, kind="stable")[:pool]
    top = top[score[top] > 1e-9]
    if len(top) < 2:
        return None
    best = None
    sub = cand_signs[:, top]
    sub_positive = sub[labels]
    weights = labels.astype(float)
    m = 2 * len(tot)
    for a in range(len(top) - 1):
        keys = local * 2 + sub[:, a]
        t = np.bincount(keys, minlength=m)
        p = np.bincount(keys, weights=weights, minlength=m)
        t1 = _group_sums(sub[:, a + 1:], keys, m)
        p1 = _group_sums(sub_positive[:, a + 1:], keys[labels], m)
        after = (np.minimum(p1, t1 - p1) + np.minimum(p[:, None] - p1, (t - p)[:, None] - (t1 - p1))).sum(axis=0)
        gains = current - after
        b = int(np.argmax(gains))
        if best is None or gains[b] > best[2]:
            best = (int(top[a]), int(top[a + 1 + b]), float(gains[b]))
    return best


def auxiliary_planes(
    surfaces,
    mesh,
    *,
    points,
    labels,
    signs=None,
    patches=None,
    face_labels=None,
    max_planes: int = 64,
    min_gain: int = 4,
    angle_tol: float = math.radians(0.5),
    offset_tol: float | None = None,
    max_memory: int = 1 << 30,
    max_candidates: int = 2000,
    seed: int = 0,
    uniform=None,
) -> tuple[Plane, ...]:
    """Auxiliary planes that make ``surfaces`` describe the mesh (module docstring).

    Parameters
    ----------
    surfaces : sequence of Surface
        The detected surfaces.
    mesh : trimesh.Trimesh
    points : (n, 3) float
        Volume samples.
    labels : (n,) bool
        Their inside/outside labels.
    signs : (n, k) bool, optional
        ``sign_matrix(surfaces, points)`` if already computed.
    patches : list of (p_i,) int, optional
        ``surface_faces`` of each surface (computed if not given).
    face_labels : (F,) int, optional
        The detector's face labels, used to compute ``patches``.
    max_planes, min_gain : int
        At most ``max_planes`` are added, each removing ``min_gain`` misclassified
        samples or more.
    angle_tol : float
        Radians, for "parallel" and "the same direction".
    offset_tol : float, optional
        Length under which two parallel planes are the same; default 1e-4 of the
        bounding-box diagonal.
    max_memory : int
        Bytes for the candidate evaluation.
    max_candidates : int
        Most candidates scored (the first in generation order: bounding box,
        then anchors in surface order).
    seed : int
    uniform : (n,) bool, optional
        Which samples are volume-uniform; pairs of planes are tried only with it
        (:func:`select_by_impurity`).

    Returns
    -------
    planes : tuple of Plane
        In the order they were chosen.
    """
    surfaces = list(surfaces)
    pts = np.asarray(points, dtype=float)
    lab = np.asarray(labels, dtype=bool)
    diag = float(np.linalg.norm(np.ptp(np.asarray(mesh.bounds, float), axis=0)))
    if offset_tol is None:
        offset_tol = 1e-4 * diag
    if patches is None:
        patches = surface_faces(surfaces, mesh, tol=1e-3 * diag, face_labels=face_labels)
    candidates = distinct_planes(
        anchor_planes(surfaces, mesh, patches, angle_tol=angle_tol),
        surfaces,
        angle_tol=angle_tol,
        offset_tol=offset_tol,
    )[:max_candidates]
    if signs is None:
        signs = sign_matrix(surfaces, pts, max_memory=max_memory)
    _, groups, _ = group_signs(signs)
    chosen = select_by_impurity(
        candidates, groups, pts, lab, max_planes=max_planes, min_gain=min_gain, max_memory=max_memory, seed=seed,
        uniform=uniform,
    )
    return tuple(candidates[i] for i in chosen)


__all__ = [
    "support_offsets",
    "surface_faces",
    "surface_directions",
    "anchor_planes",
    "distinct_planes",
    "slot_planes",
    "misclassified",
    "select_by_impurity",
    "auxiliary_planes",
]
