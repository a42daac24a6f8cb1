"""A BSH extracted to a solid: point classification, a CSG tree and a voxel mesh.

:func:`extract_bsh` builds the voxel arrangement of the sampled halfspaces (a
halfspace without samples cannot bound a sample-connected shape, so it is left out),
maps every sample to the patch under it and runs the beam search.

The result is a set of inside cells. Three views of it:

- :meth:`BshSolid.inside` classifies points exactly up to the grid
  (:func:`classify_points`): a point takes the label of the cell with its own sign
  vector in its voxel or the voxels around (or elsewhere, if those cells agree).
- :meth:`BshSolid.cell_tree` is the union of the inside cells' intersection terms
  (``csgsynth.synth.naive.cit_term``): exact surfaces, exact whenever no sign vector
  has both an inside and an outside cell (BSH shapes need not be describable by CSG
  on their halfspaces; ``ambiguous_terms`` counts the sign vectors that are not).
- :meth:`BshSolid.voxel_mesh` is the closed staircase mesh of the inside voxels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry.cit import sign_keys, sign_matrix
from .arrangement import Arrangement, build_arrangement, grid_for_box
from .extract import Extraction, extract
from .format import Bsh
from .patches import PatchGraph, build_patches


@dataclass(frozen=True, eq=False)
class BshSolid:
    """The solid of an extracted BSH.

    Attributes
    ----------
    graph : PatchGraph
    labels : (m,) bool
        Inside cells.
    extraction : Extraction, optional
    """

    graph: PatchGraph
    labels: np.ndarray
    extraction: Extraction | None = None

    @property
    def arrangement(self) -> Arrangement:
        return self.graph.arrangement

    def inside(self, points) -> np.ndarray:
        """``(n,) bool``: points in the solid (``(n, 3)`` points; z ignored in 2D)."""
        return classify_points(self.arrangement, self.labels, points)

    def domain(self) -> np.ndarray:
        """``(2, 3)`` box of the voxel grid (z from -0.5 to 0.5 in 2D)."""
        return self.arrangement.grid.domain()

    def inside_cells(self) -> np.ndarray:
        return np.nonzero(self.labels)[0]

    def ambiguous_terms(self) -> int:
        """Sign vectors held by both an inside and an outside cell."""
        keys = sign_keys(self.arrangement.cell_signs)
        inside = set(keys[self.labels].tolist())
        outside = set(keys[~self.labels].tolist())
        return len(inside & outside)

    def cell_tree(self):
        """The union of the inside cells' intersection terms (a csgsynth tree)."""
        from ..csg.tree import Union
        from ..synth.naive import cit_term

        arr = self.arrangement
        keys = sign_keys(arr.cell_signs).tolist()
        rows: dict[bytes, np.ndarray] = {}
        for c in self.inside_cells():
            rows.setdefault(keys[c], arr.cell_signs[c])
        return Union(*(cit_term(arr.surfaces, rows[k]) for k in sorted(rows)))

    def voxel_mesh(self):
        """The closed staircase mesh (trimesh.Trimesh) of the inside voxels.

        In 2D the slab is extruded to ``-0.5 <= z <= 0.5``.
        """
        import trimesh

        grid = self.arrangement.grid
        occupied = self.labels[self.arrangement.voxel_cell].reshape(grid.shape)
        padded = np.pad(occupied, 1)
        corner_shape = tuple(s + 1 for s in padded.shape)
        quads = []
        for a in range(3):
            lo = [slice(None)] * 3
            hi = [slice(None)] * 3
            lo[a] = slice(0, -1)
            hi[a] = slice(1, None)
            p_lo, p_hi = padded[tuple(lo)], padded[tuple(hi)]
            for outward, mask in ((1, p_lo & ~p_hi), (-1, ~p_lo & p_hi)):
                ijk = np.stack(np.nonzero(mask), axis=1)
                ijk[:, a] += 1  # the face plane's corner index
                b, c = (a + 1) % 3, (a + 2) % 3
                corners = []
                for db, dc in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    q = ijk.copy()
                    q[:, b] += db
                    q[:, c] += dc
                    corners.append(np.ravel_multi_index(tuple(q.T), corner_shape))
                quad = np.stack(corners, axis=1)
                quads.append(quad if outward > 0 else quad[:, ::-1])
        quads = np.concatenate(quads) if quads else np.zeros((0, 4), dtype=np.int64)
        used, inverse = np.unique(quads, return_inverse=True)
        quads = inverse.reshape(-1, 4)
        ijk = np.stack(np.unravel_index(used, corner_shape), axis=1).astype(float)
        # Corner (1, 1, 1) of the padded lattice is the low corner of voxel (0, 0, 0);
        # corners of the padding itself are never used by a face.
        corner = ijk.astype(np.int64) - 1
        vertices = np.stack(
            [grid.edges[a][np.clip(corner[:, a], 0, len(grid.edges[a]) - 1)] for a in range(3)], axis=1
        )
        triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
        return trimesh.Trimesh(vertices=vertices, faces=triangles, process=False)


def classify_points(arr: Arrangement, labels: np.ndarray, points, signs: np.ndarray | None = None) -> np.ndarray:
    """``(n,) bool``: the label of the cell of every point, exact up to the grid.

    A point takes the label of the cell with its own sign vector in its voxel or the
    voxels around (nearest first). When none has it (a region thinner than a voxel,
    such as a shell between close surfaces, where no voxel centre around falls), the
    label of the cells with its sign vector elsewhere if they agree (what
    :meth:`BshSolid.cell_tree` says), else the label of its voxel's cell. Points
    outside the grid are outside.

    Parameters
    ----------
    arr : Arrangement
    labels : (m,) bool
        Inside cells.
    points : (n, 3) float
        z is ignored in 2D.
    signs : (n, k) bool, optional
        ``sign_matrix(arr.surfaces, points)``, when the caller has it.
    """
    grid = arr.grid
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {pts.shape}")
    if grid.dims == 2:
        pts = pts.copy()
        pts[:, 2] = 0.0
    voxel = grid.voxel_of(pts)
    result = np.zeros(len(pts), dtype=bool)
    ok = voxel >= 0
    if signs is None:
        signs = sign_matrix(arr.surfaces, pts[ok]) if arr.surfaces else np.zeros((int(ok.sum()), 0), bool)
    else:
        signs = np.asarray(signs, dtype=bool).reshape(len(pts), len(arr.surfaces))[ok]
    cell = arr.voxel_cell[voxel[ok]]
    label = labels[cell]
    unresolved = ~np.all(arr.cell_signs[cell] == signs, axis=1)
    ijk = np.stack(np.unravel_index(voxel[ok], grid.shape), axis=1)
    reach = [(-1, 0, 1)] * grid.dims + [(0,)] * (3 - grid.dims)
    offsets = np.array(np.meshgrid(*reach, indexing="ij")).reshape(3, -1).T
    for off in offsets[np.argsort(np.abs(offsets).sum(axis=1), kind="stable")]:
        if not unresolved.any():
            break
        rows = np.nonzero(unresolved)[0]
        near = ijk[rows] + off
        inside_grid = np.all((near >= 0) & (near < np.asarray(grid.shape)), axis=1)
        rows, near = rows[inside_grid], near[inside_grid]
        other = arr.voxel_cell[np.ravel_multi_index(tuple(near.T), grid.shape)]
        same = np.all(arr.cell_signs[other] == signs[rows], axis=1)
        label[rows[same]] = labels[other[same]]
        unresolved[rows[same]] = False
    if unresolved.any():
        rows = np.nonzero(unresolved)[0]
        known, inside = _labels_by_sign_vector(arr, labels, signs[rows])
        label[rows[known]] = inside[known]
    result[ok] = label
    return result


def _labels_by_sign_vector(arr: Arrangement, labels: np.ndarray, signs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(n,) bool`` twice: whether the cells with each sign vector agree on a label, and it.

    False where no cell has the sign vector, or cells with it are both inside and
    outside (``BshSolid.ambiguous_terms``).
    """
    cell_keys = sign_keys(arr.cell_signs)
    keys, group = np.unique(cell_keys, return_inverse=True)
    group = group.ravel()
    has_inside = np.zeros(len(keys), dtype=bool)
    has_outside = np.zeros(len(keys), dtype=bool)
    has_inside[group[labels]] = True
    has_outside[group[~labels]] = True
    wanted = sign_keys(signs)
    at = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
    known = (keys[at] == wanted) & (has_inside[at] != has_outside[at])
    return known, has_inside[at]


@dataclass(frozen=True, eq=False)
class SampledGraph:
    """The patch graph of a BSH with its samples located on patches.

    Attributes
    ----------
    graph : PatchGraph
        Over the distinct surfaces of the sampled halfspaces; one oriented halfspace
        per distinct (surface, orientation).
    halfspace_of : dict
        BSH halfspace index -> oriented halfspace of the graph.
    sample_patch, sample_halfspace : (S,) int
    """

    graph: PatchGraph
    halfspace_of: dict
    sample_patch: np.ndarray
    sample_halfspace: np.ndarray


def oriented_halfspaces(bsh: Bsh) -> tuple[list, np.ndarray, np.ndarray, dict]:
    """Distinct surfaces and oriented halfspaces of the sampled halfspaces of ``bsh``.

    Returns
    -------
    surfaces : list of Surface
    column, sense : (H,) int
    halfspace_of : dict
        BSH halfspace index -> oriented halfspace index.
    """
    surfaces: dict = {}
    oriented: dict = {}
    halfspace_of = {}
    for index, orientation in bsh.orientations().items():
        col = surfaces.setdefault(bsh.halfspaces[index], len(surfaces))
        halfspace_of[index] = oriented.setdefault((col, orientation), len(oriented))
    keys = list(oriented)
    column = np.array([k[0] for k in keys], dtype=np.int64)
    sense = np.array([k[1] for k in keys], dtype=np.int64)
    return list(surfaces), column, sense, halfspace_of


def locate_samples(graph: PatchGraph, points: np.ndarray, halfspaces: np.ndarray) -> np.ndarray:
    """``(S,) int``: the patch under every sample: its halfspace's nearest face.

    InputError when a halfspace has no face in the arrangement (its boundary misses
    the domain, or lies within one voxel of others).
    """
    arr = graph.arrangement
    patches = np.empty(len(points), dtype=np.int64)
    for h in np.unique(halfspaces):
        rows = np.nonzero(halfspaces == h)[0]
        faces, face_patch = graph.halfspace_faces(int(h))
        if not len(faces):
            raise InputError(
                f"halfspace {arr.surfaces[graph.halfspace_column[h]].kind} of sample {int(rows[0])} has no patch in "
                "the arrangement (its boundary misses the domain, or the grid is too coarse to resolve it)"
            )
        patches[rows] = face_patch[graph.nearest_faces(int(h), points[rows])]
    return patches


def sampled_graph(bsh: Bsh) -> SampledGraph:
    """Arrangement, patches and sample locations of ``bsh``."""
    surfaces, column, sense, halfspace_of = oriented_halfspaces(bsh)
    grid = grid_for_box(bsh.bbox, bsh.resolution, bsh.dims, surfaces, knots=bsh.knots)
    arr = build_arrangement(surfaces, grid)
    graph = build_patches(arr, column, sense)
    points = np.array([s.point for s in bsh.samples], dtype=float).reshape(-1, 3)
    halfspace = np.array([halfspace_of[s.halfspace] for s in bsh.samples], dtype=np.int64)
    return SampledGraph(graph, halfspace_of, locate_samples(graph, points, halfspace), halfspace)


def extract_bsh(bsh: Bsh, *, beam_width: int = 1) -> BshSolid:
    """Extract the solid of ``bsh`` (graph cut and beam search on its voxel arrangement)."""
    sg = sampled_graph(bsh)
    result = extract(sg.graph, sg.sample_patch, sg.sample_halfspace, beam_width=beam_width)
    return BshSolid(sg.graph, result.labels, result)


__all__ = ["BshSolid", "classify_points", "SampledGraph", "oriented_halfspaces", "locate_samples", "sampled_graph", "extract_bsh"]
