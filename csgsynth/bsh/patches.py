"""Boundary patches of a voxel arrangement for a set of oriented halfspaces.

An *oriented halfspace* is a surface (a column of the arrangement) with a sense:
``+1`` when the solid lies on the surface's inside (``f <= 0``) next to it, ``-1``
when it lies outside (a hole). Two adjacent cells ``a, b`` differ on a fixed set of
surfaces ``D``; the solid may have ``a`` inside and ``b`` outside exactly when some
oriented halfspace on a surface of ``D`` has ``a`` on its inside. Otherwise the pair
is an orientation violation (Du et al. 2021, Eq. 4: infinite cost).

A *patch* is one allowed direction of one cell pair: ``inner -> outer`` with the
faces between them and the halfspaces it may belong to (its candidates). Almost
every patch has one candidate. A patch between cells that differ on several surfaces
is a *junction*: the voxel faces where boundaries cross within one voxel, so the
staircase cannot tell which sheet they lie on. A junction belongs to each of its
candidates (possibly none) for connectivity, is never forbidden, never needs a
sample and is never removed by the beam search: exactly, such cells touch along a
curve only.

Areas: a staircase over a surface with unit normal ``n`` has ``|n_k|`` times the
surface's area in faces of axis ``k``, so weighting each face by ``|n_k|`` (from the
difference of ``f`` across the face) makes the sum unbiased; the remaining error is
the staircase's (a few percent at 64 voxels per side on curved surfaces, measured in
``tests/test_bsh_arrangement.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_array
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import InputError
from .arrangement import Arrangement

# Relative (and absolute) slack on the k-d tree's nearest distance within which face
# centres are compared exactly, so ties break as a full scan breaks them.
_NEAR_SLACK = 1e-9
# Nearest-face queries per halfspace answered by a scan before building its k-d tree.
_SCANS = 8


@dataclass(frozen=True, eq=False)
class PatchGraph:
    """Patches and their adjacency for one arrangement and a set of oriented halfspaces.

    Attributes
    ----------
    arrangement : Arrangement
    halfspace_column : (H,) int
        Arrangement surface of each oriented halfspace.
    halfspace_sense : (H,) int
        +1 (solid inside the surface) or -1 (solid outside).
    inner, outer : (P,) int
        Cells on the solid side and on the empty side of each patch.
    area : (P,) float
        Normal-corrected area (a length in 2D).
    candidates : (P, H) bool
        The halfspaces each patch may belong to.
    owner : (P,) int
        The one candidate of a patch, -1 for a junction.
    forbidden : (Q, 2) int
        Directed cell pairs ``(a, b)`` where ``a`` inside and ``b`` outside violates
        every orientation.
    face_patch : (F, 2) int
        Patch of every face with its low voxel inside (column 0) or its high voxel
        inside (column 1); -1 where that direction is forbidden.
    patch_edges : (E, 2) int
        Patches whose faces share a voxel edge (each pair once, ``p < q``).
    face_edges : (G, 2) int
        Faces that share a voxel edge.
    """

    arrangement: Arrangement
    halfspace_column: np.ndarray
    halfspace_sense: np.ndarray
    inner: np.ndarray
    outer: np.ndarray
    area: np.ndarray
    candidates: np.ndarray
    owner: np.ndarray
    forbidden: np.ndarray
    face_patch: np.ndarray
    patch_edges: np.ndarray
    face_edges: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n_patches(self) -> int:
        return len(self.inner)

    @property
    def n_halfspaces(self) -> int:
        return len(self.halfspace_column)

    def membership(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Patch-halfspace memberships and their adjacency.

        Returns
        -------
        member_patch, member_halfspace : (M,) int
            One entry per (patch, candidate halfspace).
        member_edges : (L, 2) int
            Memberships of the same halfspace on edge-adjacent patches.
        """
        if "membership" not in self._cache:
            member_patch, member_halfspace = np.nonzero(self.candidates)
            ids = np.full(self.candidates.shape, -1, dtype=np.int64)
            ids[member_patch, member_halfspace] = np.arange(len(member_patch))
            p = self.patch_edges[:, 0] if len(self.patch_edges) else np.zeros(0, np.int64)
            q = self.patch_edges[:, 1] if len(self.patch_edges) else np.zeros(0, np.int64)
            # Each edge once per membership of its first patch, kept where the second
            # patch has that halfspace too (the order of nonzero(candidates[p] & ...)).
            edge, first = _expand_members(self.candidates, p, member_patch)
            second = ids[q[edge], member_halfspace[first]]
            keep = second >= 0
            edges = np.stack([first[keep], second[keep]], axis=1)
            self._cache["membership"] = (member_patch, member_halfspace, edges.reshape(-1, 2))
        return self._cache["membership"]

    def halfspace_faces(self, halfspace: int) -> tuple[np.ndarray, np.ndarray]:
        """Faces on ``halfspace``'s surface and the patch each belongs to for it.

        Returns
        -------
        faces : (f,) int
        patches : (f,) int
        """
        faces, patches, bounds = self._halfspace_faces()
        lo, hi = bounds[int(halfspace)], bounds[int(halfspace) + 1]
        return faces[lo:hi], patches[lo:hi]

    def halfspace_face_centers(self, halfspace: int) -> np.ndarray:
        """``(f, 3)`` centres of :meth:`halfspace_faces` (cached: sample placement asks often)."""
        if "centers" not in self._cache:
            self._cache["centers"] = self.arrangement.face_centers(self._halfspace_faces()[0])
        bounds = self._halfspace_faces()[2]
        return self._cache["centers"][bounds[int(halfspace)] : bounds[int(halfspace) + 1]]

    def nearest_faces(self, halfspace: int, points: np.ndarray) -> np.ndarray:
        """``(n,) int``: index into :meth:`halfspace_faces` of the face centre nearest
        each point (the first of equally near ones, as ``argmin`` over all of them).

        The first few queries on a halfspace scan its centres; later ones use a k-d
        tree of them (cached) for the two nearest, and where those are about as near,
        compare every centre about as near by the squared distances a scan computes.
        """
        centers = self.halfspace_face_centers(halfspace)
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        asked = self._cache.setdefault(("asked", int(halfspace)), [0])
        asked[0] += len(points)
        if asked[0] <= _SCANS or len(centers) < 2:
            out = np.empty(len(points), dtype=np.int64)
            for r, point in enumerate(points):
                d = centers - point
                out[r] = int(np.argmin(np.einsum("ij,ij->i", d, d)))
            return out
        key = ("kdtree", int(halfspace))
        if key not in self._cache:
            self._cache[key] = cKDTree(centers)
        tree = self._cache[key]
        dist, index = tree.query(points, k=2)
        out = index[:, 0].astype(np.int64)
        reach = dist[:, 0] * (1.0 + _NEAR_SLACK) + _NEAR_SLACK
        for r in np.nonzero(dist[:, 1] <= reach)[0]:
            rows = np.sort(np.asarray(tree.query_ball_point(points[r], reach[r]), dtype=np.int64))
            d = centers[rows] - points[r]
            out[r] = rows[int(np.argmin(np.einsum("ij,ij->i", d, d)))]
        return out

    def _halfspace_faces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every (halfspace, face, patch) of :meth:`halfspace_faces` at once.

        Returns faces and patches sorted by halfspace, then face, and the ``(H + 1,)``
        bounds of each halfspace's run. A face lies on a halfspace in one direction at
        most (the halfspace's inside is one of its two cells), so the runs are the
        faces in increasing order.
        """
        if "faces" not in self._cache:
            hs, faces, patches = [], [], []
            member_patch, member_halfspace, _ = self.membership()
            for column in range(2):
                patch = self.face_patch[:, column]
                face = np.nonzero(patch >= 0)[0]
                row, member = _expand_members(self.candidates, patch[face], member_patch)
                hs.append(member_halfspace[member])
                faces.append(face[row])
                patches.append(patch[face[row]])
            hs, faces, patches = np.concatenate(hs), np.concatenate(faces), np.concatenate(patches)
            order = np.argsort(hs * len(self.face_patch) + faces, kind="stable")
            bounds = np.searchsorted(hs[order], np.arange(self.n_halfspaces + 1))
            self._cache["faces"] = (faces[order], patches[order], bounds)
        return self._cache["faces"]


def _candidates(arr: Arrangement, a: np.ndarray, b: np.ndarray, column: np.ndarray, sense: np.ndarray) -> np.ndarray:
    """``(u, H) bool``: oriented halfspaces that allow cell ``a`` inside and ``b`` outside."""
    sa = arr.cell_signs[a][:, column]
    sb = arr.cell_signs[b][:, column]
    inside_a = sa == (sense > 0)[None, :]
    return (sa != sb) & inside_a


def _edge_blocks(arr: Arrangement, face_slots: np.ndarray, slot_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of ids on the faces around every voxel edge.

    ``face_slots`` maps (axis, low voxel) to a face index or -1; ``slot_ids`` maps a face
    to the ids it carries (columns; -1 for none). Returns the id pairs sharing an edge
    and the face pairs sharing an edge.
    """
    grid = arr.grid
    shape = grid.shape
    slots = [np.asarray(face_slots[a]).reshape(shape) for a in range(grid.dims)]
    face_pairs = []
    for a in range(grid.dims):
        for b in range(a + 1, grid.dims):
            # The four faces around the edge along the third axis at each voxel's corner:
            # axis-a faces at the voxel and its b-neighbour, axis-b faces at the voxel and
            # its a-neighbour (voxels in C order).
            around = []
            for axis, shift in ((a, None), (a, b), (b, None), (b, a)):
                view = [slice(None)] * 3
                view[a] = slice(0, -1)
                view[b] = slice(0, -1)
                if shift is not None:
                    view[shift] = slice(1, None)
                around.append(slots[axis][tuple(view)].ravel())
            present = [f >= 0 for f in around]
            for i in range(4):
                for j in range(i + 1, 4):
                    ok = present[i] & present[j]
                    face_pairs.append(np.stack([around[i][ok], around[j][ok]], axis=1))
    faces = np.concatenate(face_pairs) if face_pairs else np.zeros((0, 2), dtype=np.int64)
    fi, fj = faces[:, 0], faces[:, 1]
    id_pairs = []
    for ci in range(slot_ids.shape[1]):
        for cj in range(slot_ids.shape[1]):
            pi, pj = slot_ids[fi, ci], slot_ids[fj, cj]
            good = (pi >= 0) & (pj >= 0) & (pi != pj)
            pi, pj = pi[good], pj[good]
            id_pairs.append(np.stack([np.minimum(pi, pj), np.maximum(pi, pj)], axis=1))
    ids = _unique_pairs(np.concatenate(id_pairs)) if id_pairs else np.zeros((0, 2), dtype=np.int64)
    return ids.reshape(-1, 2), faces.reshape(-1, 2)


def _unique_pairs(pairs: np.ndarray) -> np.ndarray:
    """``np.unique(pairs, axis=0)`` for non-negative int pairs, through one 1D key per pair."""
    if not len(pairs):
        return pairs.reshape(0, 2)
    base = int(pairs.max()) + 1
    keys = _unique_ints(pairs[:, 0].astype(np.int64) * base + pairs[:, 1])
    return np.stack([keys // base, keys % base], axis=1)


def _expand_members(candidates: np.ndarray, patches: np.ndarray, member_patch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero(candidates[patches])`` without the dense ``(n, H)`` rows.

    ``member_patch`` is ``np.nonzero(candidates)[0]`` (sorted by patch, then halfspace).
    Returns, for every candidate of every listed patch in that order, the index into
    ``patches`` and the membership (an index into ``member_patch``).
    """
    count = np.bincount(member_patch, minlength=len(candidates))
    start = np.cumsum(count) - count
    per = count[patches]
    row = np.repeat(np.arange(len(patches)), per)
    offset = np.arange(len(row)) - np.repeat(np.cumsum(per) - per, per)
    return row, start[patches[row]] + offset


def _unique_ints(values: np.ndarray) -> np.ndarray:
    """Sorted distinct values of an integer array (by sorting: numpy's hash-based
    ``unique`` is far slower on millions of mostly distinct values)."""
    ordered = np.sort(values)
    keep = np.ones(len(ordered), dtype=bool)
    keep[1:] = ordered[1:] != ordered[:-1]
    return ordered[keep]


def build_patches(arr: Arrangement, halfspace_column, halfspace_sense) -> PatchGraph:
    """The patch graph of ``arr`` for oriented halfspaces.

    Parameters
    ----------
    arr : Arrangement
    halfspace_column : (H,) int
        Arrangement surface of each oriented halfspace.
    halfspace_sense : (H,) int
        +1 or -1.

    Returns
    -------
    PatchGraph
    """
    column = np.asarray(halfspace_column, dtype=np.int64).reshape(-1)
    sense = np.asarray(halfspace_sense, dtype=np.int64).reshape(-1)
    if len(column) != len(sense) or np.any((column < 0) | (column >= len(arr.surfaces))):
        raise InputError(f"halfspace columns {column.tolist()} do not index the {len(arr.surfaces)} surfaces")
    if np.any(np.abs(sense) != 1):
        raise InputError(f"halfspace senses must be +1 or -1, got {sense.tolist()}")
    lo_cell, hi_cell = arr.face_cells
    n_cells = np.int64(arr.n_cells)
    pair_key = np.minimum(lo_cell, hi_cell).astype(np.int64) * n_cells + np.maximum(lo_cell, hi_cell)
    pairs, face_pair = np.unique(pair_key, return_inverse=True)
    face_pair = face_pair.ravel()
    a, b = pairs // n_cells, pairs % n_cells
    cand_ab = _candidates(arr, a, b, column, sense)  # a inside, b outside
    cand_ba = _candidates(arr, b, a, column, sense)
    # Cells that differ on several surfaces meet where those boundaries cross inside a
    # voxel; exactly they touch along a curve only, so neither direction is forbidden.
    crossing = np.count_nonzero(arr.cell_signs[a] != arr.cell_signs[b], axis=1) > 1
    allowed_ab = cand_ab.any(axis=1) | crossing
    allowed_ba = cand_ba.any(axis=1) | crossing
    # Patch ids: direction a->b of every allowed pair first, then b->a.
    id_ab = np.full(len(pairs), -1, dtype=np.int64)
    id_ba = np.full(len(pairs), -1, dtype=np.int64)
    n_ab = int(allowed_ab.sum())
    id_ab[allowed_ab] = np.arange(n_ab)
    id_ba[allowed_ba] = n_ab + np.arange(int(allowed_ba.sum()))
    inner = np.concatenate([a[allowed_ab], b[allowed_ba]])
    outer = np.concatenate([b[allowed_ab], a[allowed_ba]])
    candidates = np.concatenate([cand_ab[allowed_ab], cand_ba[allowed_ba]])
    owner = np.where(candidates.sum(axis=1) == 1, np.argmax(candidates, axis=1), -1)
    forbidden = np.concatenate(
        [np.stack([a[~allowed_ab], b[~allowed_ab]], axis=1), np.stack([b[~allowed_ba], a[~allowed_ba]], axis=1)]
    )
    # Column 0: the face's low voxel inside; its cell is a when lo_cell == a.
    lo_is_a = lo_cell == a[face_pair]
    face_patch = np.stack(
        [
            np.where(lo_is_a, id_ab[face_pair], id_ba[face_pair]),
            np.where(lo_is_a, id_ba[face_pair], id_ab[face_pair]),
        ],
        axis=1,
    )
    area = _patch_areas(arr, face_patch, candidates, column, len(inner))
    face_slots = []
    for axis in range(arr.grid.dims):
        slots = np.full(arr.grid.size, -1, dtype=np.int64)
        on_axis = np.nonzero(arr.face_axis == axis)[0]
        slots[arr.face_lo[on_axis]] = on_axis
        face_slots.append(slots)
    patch_edges, face_edges = _edge_blocks(arr, face_slots, face_patch)
    return PatchGraph(
        arrangement=arr,
        halfspace_column=column,
        halfspace_sense=sense,
        inner=inner,
        outer=outer,
        area=area,
        candidates=candidates,
        owner=owner,
        forbidden=forbidden.reshape(-1, 2),
        face_patch=face_patch,
        patch_edges=patch_edges,
        face_edges=face_edges,
    )


def _patch_areas(arr: Arrangement, face_patch: np.ndarray, candidates: np.ndarray, column: np.ndarray, n: int) -> np.ndarray:
    """Normal-corrected area of every patch: each face weighted by ``|n . axis|``.

    The normal is that of the candidate surface nearest the face centre; ``f`` is a
    distance for every surface kind, so ``(f(hi) - f(lo))`` over the distance between the
    two voxel centres is the normal's component along the face's axis.
    """
    grid = arr.grid
    area = np.zeros(n)
    member_patch, member_halfspace = np.nonzero(candidates)
    for side in range(2):
        patch = face_patch[:, side]
        faces = np.nonzero(patch >= 0)[0]
        if not len(faces):
            continue
        centers = arr.face_centers(faces)
        best = np.full(len(faces), -1, dtype=np.int64)
        best_dist = np.full(len(faces), np.inf)
        lo_pts = grid.centers(arr.face_lo[faces])
        hi_pts = grid.centers(arr.face_hi[faces])
        weight = np.ones(len(faces))
        steps = np.abs(hi_pts - lo_pts).sum(axis=1)  # the two centres differ along the face's axis only
        # (face, candidate) pairs grouped by candidate, faces in increasing order in each.
        row_of, member = _expand_members(candidates, patch[faces], member_patch)
        h_of = member_halfspace[member]
        order = np.argsort(h_of, kind="stable")
        row_of, h_of = row_of[order], h_of[order]
        starts = np.flatnonzero(np.diff(h_of, prepend=-1))
        for h, rows in zip(h_of[starts], np.split(row_of, starts[1:])):
            surface = arr.surfaces[column[h]]
            dist = np.abs(surface.f(centers[rows]))
            closer = dist < best_dist[rows]
            rows = rows[closer]
            best[rows] = h
            best_dist[rows] = dist[closer]
            slope = np.abs(surface.f(hi_pts[rows]) - surface.f(lo_pts[rows])) / steps[rows]
            weight[rows] = np.clip(slope, 0.0, 1.0)
        np.add.at(area, patch[faces], weight * arr.face_areas(faces))
    return area


def components(graph: PatchGraph, on_boundary: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Connected components of the boundary on each halfspace (``b ∩ b_i`` in the paper).

    Parameters
    ----------
    graph : PatchGraph
    on_boundary : (P,) bool
        Patches on the boundary.

    Returns
    -------
    member_component : (M,) int
        Component of every membership, -1 for memberships whose patch is off the boundary.
    n_components : int
    """
    member_patch, _, member_edges = graph.membership()
    active = on_boundary[member_patch]
    m = len(member_patch)
    if len(member_edges):
        keep = active[member_edges[:, 0]] & active[member_edges[:, 1]]
        e = member_edges[keep]
    else:
        e = np.zeros((0, 2), dtype=np.int64)
    adj = coo_array((np.ones(len(e), dtype=np.int8), (e[:, 0], e[:, 1])), shape=(m, m)).tocsr()
    _, label = connected_components(adj, directed=False)
    label = np.where(active, label, -1)
    _, compact = np.unique(label, return_inverse=True)
    compact = compact.ravel() - (1 if np.any(~active) else 0)
    return np.where(active, compact, -1), int(compact.max() + 1) if np.any(active) else 0


__all__ = ["PatchGraph", "build_patches", "components"]
