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

from ..errors import InputError
from .arrangement import Arrangement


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
            p, q = self.patch_edges.T if len(self.patch_edges) else (np.zeros(0, int), np.zeros(0, int))
            shared_edge, shared_hs = np.nonzero(self.candidates[p] & self.candidates[q])
            edges = np.stack([ids[p[shared_edge], shared_hs], ids[q[shared_edge], shared_hs]], axis=1)
            self._cache["membership"] = (member_patch, member_halfspace, edges.reshape(-1, 2))
        return self._cache["membership"]

    def halfspace_faces(self, halfspace: int) -> tuple[np.ndarray, np.ndarray]:
        """Faces on ``halfspace``'s surface and the patch each belongs to for it.

        Returns
        -------
        faces : (f,) int
        patches : (f,) int
        """
        key = ("faces", int(halfspace))
        if key not in self._cache:
            both = self.face_patch
            faces, side = [], []
            for column in range(2):
                patch = both[:, column]
                ok = patch >= 0
                ok[ok] = self.candidates[patch[ok], halfspace]
                faces.append(np.nonzero(ok)[0])
                side.append(patch[ok])
            faces_all = np.concatenate(faces)
            patches_all = np.concatenate(side)
            order = np.argsort(faces_all, kind="stable")
            self._cache[key] = (faces_all[order], patches_all[order])
        return self._cache[key]

    def halfspace_face_centers(self, halfspace: int) -> np.ndarray:
        """``(f, 3)`` centres of :meth:`halfspace_faces` (cached: sample placement asks often)."""
        key = ("centers", int(halfspace))
        if key not in self._cache:
            self._cache[key] = self.arrangement.face_centers(self.halfspace_faces(halfspace)[0])
        return self._cache[key]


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
    index = np.arange(grid.size).reshape(shape)
    id_pairs, face_pairs = [], []
    for a in range(grid.dims):
        for b in range(a + 1, grid.dims):
            base = [slice(None)] * 3
            base[a] = slice(0, -1)
            base[b] = slice(0, -1)
            v = index[tuple(base)].ravel()
            step_a = int(np.prod(shape[a + 1:]))
            step_b = int(np.prod(shape[b + 1:]))
            around = np.stack(
                [face_slots[a][v], face_slots[a][v + step_b], face_slots[b][v], face_slots[b][v + step_a]], axis=1
            )
            keep = (around >= 0).sum(axis=1) >= 2
            around = around[keep]
            for i in range(4):
                for j in range(i + 1, 4):
                    ok = (around[:, i] >= 0) & (around[:, j] >= 0)
                    fi, fj = around[ok, i], around[ok, j]
                    face_pairs.append(np.stack([fi, fj], axis=1))
                    for ci in range(slot_ids.shape[1]):
                        for cj in range(slot_ids.shape[1]):
                            pi, pj = slot_ids[fi, ci], slot_ids[fj, cj]
                            good = (pi >= 0) & (pj >= 0) & (pi != pj)
                            id_pairs.append(np.stack([pi[good], pj[good]], axis=1))
    ids = np.concatenate(id_pairs) if id_pairs else np.zeros((0, 2), dtype=np.int64)
    faces = np.concatenate(face_pairs) if face_pairs else np.zeros((0, 2), dtype=np.int64)
    ids = _unique_pairs(np.sort(ids, axis=1))
    return ids.reshape(-1, 2), faces.reshape(-1, 2)


def _unique_pairs(pairs: np.ndarray) -> np.ndarray:
    """``np.unique(pairs, axis=0)`` for non-negative int pairs, through one 1D key per pair."""
    if not len(pairs):
        return pairs.reshape(0, 2)
    base = int(pairs.max()) + 1
    keys = np.unique(pairs[:, 0].astype(np.int64) * base + pairs[:, 1])
    return np.stack([keys // base, keys % base], axis=1)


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
    pair_key = np.stack([np.minimum(lo_cell, hi_cell), np.maximum(lo_cell, hi_cell)], axis=1)
    pairs, face_pair = np.unique(pair_key, axis=0, return_inverse=True)
    face_pair = face_pair.ravel()
    a, b = pairs[:, 0], pairs[:, 1]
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
    for side in range(2):
        patch = face_patch[:, side]
        faces = np.nonzero(patch >= 0)[0]
        if not len(faces):
            continue
        cand = candidates[patch[faces]]
        centers = arr.face_centers(faces)
        best = np.full(len(faces), -1, dtype=np.int64)
        best_dist = np.full(len(faces), np.inf)
        lo_pts = grid.centers(arr.face_lo[faces])
        hi_pts = grid.centers(arr.face_hi[faces])
        weight = np.ones(len(faces))
        steps = np.abs(hi_pts - lo_pts).sum(axis=1)  # the two centres differ along the face's axis only
        for h in np.unique(np.nonzero(cand)[1]):
            rows = np.nonzero(cand[:, h])[0]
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
