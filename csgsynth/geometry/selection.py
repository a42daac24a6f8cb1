"""Primitive selection: label mesh facets by detected primitive (InverseCSG 4.1.1).

The energy of a labelling ``l`` of the facets (label -1: unassigned) is

    E(l) = sum_i U_i(l_i) + smoothness * sum_(i,j) len_ij / L * [l_i != l_j]
           + label_cost * #{labels used}

* ``U_i(p) = a_i / A * (mean over the facet's test points of (e_d / tol)^2
  + (e_a / tol_angle)^2)`` for a primitive ``p`` that holds every test point
  (centroid, vertices, edge midpoints) of facet ``i`` within its tolerance and agrees
  with its normal at the centroid; other pairs are infeasible. ``a_i / A`` is the area
  fraction; ``e_d`` and ``e_a`` are the distance and normal deviation in excess of the
  tessellation allowance (sagitta and ``facet_angle``, see :mod:`tolerances`), which
  is free: a faceted round surface explains its facets as well as the facet planes.
* ``U_i(-1) = label_cost + 3 a_i / A``: more than any feasible label, so a primitive
  that alone explains a facet is always worth its label cost (coverage first).
* The label cost of a kind grows by 10% (plus 25 times the noise level) per step of
  ``plane < cylinder < sphere < cone < torus`` (``ransac.COMPLEXITY``), so of two
  primitives that explain the same facets (a sphere and a degenerate torus, a disc's
  rim and a sphere's equator) the simpler one is kept.
* The Potts term runs over mesh edges weighted by their length over the total edge
  length ``L``; the label cost is what makes one cylinder win over the 12 to 60 facet
  planes of a tessellated cylinder, and drops duplicates from the pooled RANSAC runs.

Minimisation: the energy is a facility-location problem with a Potts term. We add
labels greedily by energy decrease (the classic greedy for label costs, which is what
alpha-expansion with label costs also starts from), then alternate ICM sweeps (each
facet takes its best label given its neighbours; never increases E) with a
label-removal pass that deletes any label whose facets can be taken over by other
used labels for less than its cost. Each step only lowers E, so the result is a local
minimum under add, remove and single-facet moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from ..csg.surfaces import Surface
from .ransac import COMPLEXITY
from .ransac_fit import residuals, size_of, surface_row
from .tolerances import Tolerances

# Unassigned facets cost this many times their area fraction (above any feasible label).
_UNASSIGNED_AREA = 3.0
_ICM_SWEEPS = 6


@dataclass(frozen=True)
class Selection:
    """A labelling of the mesh facets by candidates.

    Attributes
    ----------
    chosen : (k,) int
        Indices of the used candidates, in order of first use.
    labels : (F,) int
        Index into ``chosen`` per facet, -1 for unassigned facets.
    energy : float
    """

    chosen: np.ndarray
    labels: np.ndarray
    energy: float


def same_surface(a: Surface, b: Surface, *, diag: float, angle: float = 1.0,
                 offset: float = 0.002, radius: float = 0.01) -> bool:
    """Whether two surfaces are near-identical (see :func:`similarity`)."""
    return bool(similarity([a, b], diag=diag, angle=angle, offset=offset, radius=radius)[0, 1])


def similarity(surfaces, *, diag: float, angle: float = 1.0, offset: float = 0.002,
               radius: float = 0.01) -> np.ndarray:
    """Pairwise near-identity of surfaces.

    Two surfaces of one kind are near-identical when their normals or axes differ by
    less than ``angle`` degrees (unoriented, except a cone's axis), their positions
    (plane offsets, centres, apexes, the distance of one axis line from the other's
    point) by less than ``offset * diag``, and their radii (or half-angles) by less
    than the fraction ``radius``.

    Parameters
    ----------
    surfaces : sequence of Surface, length k
    diag : float

    Returns
    -------
    similar : (k, k) bool
        Symmetric, true on the diagonal.
    """
    k = len(surfaces)
    out = np.eye(k, dtype=bool)
    cos_limit = math.cos(math.radians(angle))
    off = offset * diag
    kinds = np.array([s.kind for s in surfaces])

    def rel(x):
        big = np.maximum(np.abs(x[:, None]), np.abs(x[None, :]))
        return np.abs(x[:, None] - x[None, :]) <= radius * big

    def close(points):
        return np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2) <= off

    for kind in np.unique(kinds):
        idx = np.flatnonzero(kinds == kind)
        row = np.array([surface_row(surfaces[i]) for i in idx])
        if kind == "plane":
            c = row[:, :3] @ row[:, :3].T
            d = row[:, 3]
            sim = (np.abs(c) >= cos_limit) & (np.abs(d[:, None] - np.sign(c) * d[None, :]) <= off)
        elif kind == "sphere":
            sim = close(row[:, :3]) & rel(row[:, 3])
        elif kind == "cylinder":
            axis = row[:, 3:6]
            c = axis @ axis.T
            diff = row[None, :, :3] - row[:, None, :3]  # [i, j] = p_j - p_i
            along = np.einsum("ijk,ik->ij", diff, axis)
            gap = np.linalg.norm(diff - along[..., None] * axis[:, None, :], axis=2)
            sim = (np.abs(c) >= cos_limit) & rel(row[:, 6]) & (np.maximum(gap, gap.T) <= off)
        elif kind == "cone":
            axis = row[:, 3:6]
            sim = (axis @ axis.T >= cos_limit) & rel(row[:, 6]) & close(row[:, :3])
        else:
            axis = row[:, 3:6]
            sim = (np.abs(axis @ axis.T) >= cos_limit) & rel(row[:, 6]) & rel(row[:, 7]) & close(row[:, :3])
        out[np.ix_(idx, idx)] = sim
    return out


def group_similar(surfaces, *, diag: float, tolerances: Tolerances) -> np.ndarray:
    """Groups of near-identical surfaces: connected components of :func:`similarity`
    with the merge thresholds of ``tolerances`` (widened under noise: angle by 2
    degrees, offset by 1% of the diagonal and radius by 2% per 1% of noise).

    Parameters
    ----------
    surfaces : sequence of Surface, length k

    Returns
    -------
    group : (k,) int
        The smallest index in each surface's group.
    """
    if len(surfaces) == 0:
        return np.empty(0, dtype=np.int64)
    # Under noise, refits of one surface scatter by about the noise level.
    noise = tolerances.noise
    sim = similarity(surfaces, diag=diag, angle=tolerances.merge_angle + 200.0 * noise,
                     offset=tolerances.merge_offset + noise, radius=tolerances.merge_radius + 2.0 * noise)
    _, labels = connected_components(csr_matrix(sim), directed=False)
    first = np.full(labels.max() + 1, len(surfaces), dtype=np.int64)
    np.minimum.at(first, labels, np.arange(len(surfaces)))
    return first[labels]


@dataclass(frozen=True)
class FacetPairs:
    """Feasible (candidate, facet) pairs with their unary costs.

    Attributes
    ----------
    label, face : (p,) int
    unary : (p,) float
    """

    label: np.ndarray
    face: np.ndarray
    unary: np.ndarray


def facet_test_points(mesh: trimesh.Trimesh) -> np.ndarray:
    """``(F, 7, 3)``: centroid, 3 vertices and 3 edge midpoints of each facet."""
    tri = np.asarray(mesh.triangles, dtype=float)
    mids = 0.5 * (tri + tri[:, [1, 2, 0]])
    return np.concatenate([tri.mean(axis=1, keepdims=True), tri, mids], axis=1)


def facet_pairs(mesh: trimesh.Trimesh, candidates, points: np.ndarray, allowance: np.ndarray,
                normals: np.ndarray, *, diag: float, tolerances: Tolerances) -> FacetPairs:
    """Feasible pairs and unary costs of every candidate near its inliers.

    A candidate is tested on the facets whose centroid lies in the bounding box of its
    inlier samples grown by the connection radius.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    candidates : sequence of Candidate
    points : (n, 3) float
        The samples the candidates' ``inliers`` index.
    allowance : (F,) float
        Tessellation allowance per facet, radians (``sampling.facet_allowance``).
    normals : (F, 3) float
        Facet normals (the mesh's, or local fits under noise); NaN rows skip the
        normal test.
    """
    test = facet_test_points(mesh)
    centroids = test[:, 0]
    area = np.asarray(mesh.area_faces, dtype=float)
    weight = area / area.sum()
    grow = tolerances.connect * tolerances.spacing * diag
    labels, faces, unary = [], [], []
    for c, cand in enumerate(candidates):
        pts = points[cand.inliers]
        lo = pts.min(axis=0) - grow
        hi = pts.max(axis=0) + grow
        near = np.flatnonzero(np.all((centroids >= lo) & (centroids <= hi), axis=1))
        if near.size == 0:
            continue
        row = cand.params[None]
        flat = test[near].reshape(-1, 3)
        dist, _, rad = residuals(cand.kind, row, flat)
        base = np.broadcast_to(tolerances.distance(cand.kind, diag, size_of(cand.kind, row, rad)), dist.shape)
        dist = dist[0].reshape(near.size, 7)
        rad = rad[0].reshape(near.size, 7)
        base = base[0].reshape(near.size, 7)
        free = np.zeros(near.size) if cand.kind == "plane" else allowance[near]
        # The tessellation allowance is free: only the excess over it is penalised.
        ratio = np.maximum(dist - rad * (1.0 - np.cos(free))[:, None], 0.0) / base
        _, cos, _ = residuals(cand.kind, row, centroids[near], normals[near])
        angle = np.arccos(np.clip(cos[0], -1.0, 1.0))
        angle_ratio = np.maximum(angle - free, 0.0) / tolerances.angle(cand.kind)
        # Facets without a reliable normal (NaN, under noise) take the distance test alone.
        angle_ratio = np.where(np.isfinite(angle_ratio), angle_ratio, 0.0)
        ok = np.all(ratio <= 1.0, axis=1) & (angle_ratio <= 1.0)
        if not np.any(ok):
            continue
        err = (ratio[ok] ** 2).mean(axis=1) + angle_ratio[ok] ** 2
        labels.append(np.full(int(ok.sum()), c, dtype=np.int64))
        faces.append(near[ok])
        unary.append(weight[near[ok]] * err)
    if not labels:
        empty = np.empty(0, dtype=np.int64)
        return FacetPairs(empty, empty, np.empty(0))
    return FacetPairs(np.concatenate(labels), np.concatenate(faces), np.concatenate(unary))


class _Potts:
    """Facet adjacency with edge lengths normalised by the total edge length."""

    def __init__(self, mesh: trimesh.Trimesh, weight: float):
        adj = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
        edges = np.asarray(mesh.face_adjacency_edges, dtype=np.int64).reshape(-1, 2)
        verts = np.asarray(mesh.vertices, dtype=float)
        length = np.linalg.norm(verts[edges[:, 0]] - verts[edges[:, 1]], axis=1) if len(edges) else np.empty(0)
        total = float(length.sum()) or 1.0
        self.a = adj[:, 0]
        self.b = adj[:, 1]
        self.w = weight * length / total
        nf = len(mesh.faces)
        self.incident = np.bincount(self.a, self.w, nf) + np.bincount(self.b, self.w, nf)

    def energy(self, labels: np.ndarray) -> float:
        return float(self.w[labels[self.a] != labels[self.b]].sum())

    def agreement(self, labels: np.ndarray, face: np.ndarray, label: np.ndarray) -> np.ndarray:
        """Edge weight between ``face[p]`` and neighbours labelled ``label[p]``, per pair."""
        nf = labels.shape[0]
        keys = np.concatenate([self.a * (nf + 1) + (labels[self.b] + 1), self.b * (nf + 1) + (labels[self.a] + 1)])
        wts = np.concatenate([self.w, self.w])
        uniq, inv = np.unique(keys, return_inverse=True)
        sums = np.bincount(inv, wts)
        query = face * (nf + 1) + (label + 1)
        pos = np.searchsorted(uniq, query)
        pos = np.minimum(pos, max(uniq.size - 1, 0))
        hit = uniq.size > 0
        return np.where(hit & (uniq[pos] == query), sums[pos] if uniq.size else 0.0, 0.0)


def select(mesh: trimesh.Trimesh, candidates, points: np.ndarray, allowance: np.ndarray,
           normals: np.ndarray, *, diag: float, tolerances: Tolerances, seed) -> Selection:
    """Label the facets of ``mesh`` by a sparse subset of ``candidates``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    candidates : sequence of Candidate
    points : (n, 3) float
        Samples indexed by the candidates' inliers.
    allowance : (F,) float
        Tessellation allowance per facet, radians.
    normals : (F, 3) float
        Facet normals.
    diag : float
    tolerances : Tolerances
    seed : int or numpy.random.Generator
        Orders the ICM sweeps.

    Returns
    -------
    Selection
    """
    rng = np.random.default_rng(seed)
    nf = len(mesh.faces)
    area = np.asarray(mesh.area_faces, dtype=float)
    weight = area / area.sum()
    beta = tolerances.label_cost
    unassigned = beta + _UNASSIGNED_AREA * weight
    pairs = facet_pairs(mesh, candidates, points, allowance, normals, diag=diag, tolerances=tolerances)
    potts = _Potts(mesh, tolerances.smoothness)
    k = len(candidates)
    labels = np.full(nf, -1, dtype=np.int64)
    current = unassigned.copy()
    active = np.zeros(k, dtype=bool)
    # Greedy addition by energy decrease (Potts ignored: it only breaks near-ties).
    # Label cost grows 10% per parameter step (plane < sphere < ... < torus): of two
    # primitives that explain the same facets, the simpler one is kept.
    # Under noise a round primitive can bend over two faces of a polyhedron; the per
    # step increase grows with the noise so that it costs more than the planes it replaces.
    step = 0.1 + 25.0 * tolerances.noise
    cost = beta * (1.0 + step * np.array([COMPLEXITY[c.kind] for c in candidates], dtype=float))
    while pairs.label.size:
        gain = np.bincount(pairs.label, np.maximum(current[pairs.face] - pairs.unary, 0.0), k) - cost
        gain[active] = -np.inf
        best = int(np.argmax(gain))
        if gain[best] <= 0:
            break
        active[best] = True
        mine = pairs.label == best
        take = pairs.face[mine][pairs.unary[mine] < current[pairs.face[mine]]]
        current[take] = pairs.unary[mine][pairs.unary[mine] < current[pairs.face[mine]]]
        labels[take] = best
    order = np.argsort(pairs.face, kind="stable")
    by_face = FacetPairs(pairs.label[order], pairs.face[order], pairs.unary[order])
    for _ in range(3):
        labels = _icm(labels, by_face, active, unassigned, potts, rng)
        changed = _remove_labels(labels, by_face, active, unassigned, cost, weight)
        labels = _icm(labels, by_face, active, unassigned, potts, rng)
        if not changed:
            break
    used = np.unique(labels[labels >= 0])
    remap = np.full(k + 1, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    out = np.where(labels >= 0, remap[labels], -1)
    return Selection(used, out, _energy(labels, by_face, unassigned, potts, cost))


def _unary_of(labels, by_face, unassigned):
    u = unassigned.copy()
    hit = labels[by_face.face] == by_face.label
    u[by_face.face[hit]] = by_face.unary[hit]
    return u


def _energy(labels, by_face, unassigned, potts, cost) -> float:
    used = np.unique(labels[labels >= 0])
    return float(_unary_of(labels, by_face, unassigned).sum() + potts.energy(labels) + cost[used].sum())


def _icm(labels, by_face, active, unassigned, potts, rng):
    """ICM sweeps over random halves of the facets among the active labels."""
    keep = active[by_face.label]
    face = by_face.face[keep]
    label = by_face.label[keep]
    unary = by_face.unary[keep]
    nf = labels.shape[0]
    for _ in range(_ICM_SWEEPS):
        cost = unary + potts.incident[face] - potts.agreement(labels, face, label)
        none_cost = unassigned + potts.incident - potts.agreement(labels, np.arange(nf), np.full(nf, -1))
        best_cost = none_cost.copy()
        best_label = np.full(nf, -1, dtype=np.int64)
        order = np.lexsort((cost, face))
        first = np.ones(order.size, dtype=bool)
        first[1:] = face[order][1:] != face[order][:-1]
        f = face[order][first]
        c = cost[order][first]
        better = c < best_cost[f]
        best_cost[f[better]] = c[better]
        best_label[f[better]] = label[order][first][better]
        own_cost = np.where(labels < 0, none_cost, np.inf)
        own = labels >= 0
        if np.any(own):
            mine = labels[face] == label
            own_cost[face[mine]] = cost[mine]
        movable = (best_cost < own_cost - 1e-15) & (rng.random(nf) < 0.5)
        if not np.any(movable):
            break
        labels = np.where(movable, best_label, labels)
    return labels


def _remove_labels(labels, by_face, active, unassigned, cost, weight) -> bool:
    """Drop labels whose facets other active labels take over for less than their cost.

    Mutates ``labels`` and ``active``; returns whether anything was removed.
    """
    changed = False
    unary_now = _unary_of(labels, by_face, unassigned)
    area_of = np.bincount(labels[labels >= 0], weight[labels >= 0], active.size)
    for lab in np.flatnonzero(active)[np.argsort(area_of[active], kind="stable")]:
        faces = np.flatnonzero(labels == lab)
        if faces.size == 0:
            active[lab] = False
            changed = True
            continue
        lo = np.searchsorted(by_face.face, faces[0])
        hi = np.searchsorted(by_face.face, faces[-1], side="right")
        face, label, unary = by_face.face[lo:hi], by_face.label[lo:hi], by_face.unary[lo:hi]
        pos = np.searchsorted(faces, face)
        pos = np.minimum(pos, faces.size - 1)
        sel = (faces[pos] == face) & active[label] & (label != lab)
        alt_cost = unassigned[faces].copy()
        alt_label = np.full(faces.size, -1, dtype=np.int64)
        if np.any(sel):
            p, l, u = pos[sel], label[sel], unary[sel]
            order = np.lexsort((u, p))
            first = np.ones(order.size, dtype=bool)
            first[1:] = p[order][1:] != p[order][:-1]
            p, l, u = p[order][first], l[order][first], u[order][first]
            better = u < alt_cost[p]
            alt_cost[p[better]] = u[better]
            alt_label[p[better]] = l[better]
        if float((alt_cost - unary_now[faces]).sum()) < cost[lab]:
            labels[faces] = alt_label
            unary_now[faces] = alt_cost
            active[lab] = False
            changed = True
    return changed


__all__ = ["Selection", "FacetPairs", "same_surface", "similarity", "group_similar", "facet_pairs",
           "facet_test_points", "select"]
