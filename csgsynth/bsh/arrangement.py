"""A voxel arrangement of halfspace boundaries: cells and the faces between them.

The paper (Du et al. 2021, 7) polygonizes every halfspace and computes a mesh
arrangement (over 5 s for 17 halfspaces). We discretize instead: a rectilinear grid
of voxels over a box, each voxel labelled by the sign vector of its centre over the
surfaces (as for CITs); a *cell* is a 6-connected component of voxels sharing one sign
vector, and the arrangement's boundary patches are made of the voxel faces between
two cells. The grid is uniform except that every plane normal to an axis gets a voxel
edge exactly on it, so the arrangement of axis-aligned planes is exact, thin slabs
included (most CAD models are mostly such planes). Elsewhere cells smaller than a
voxel are lost, and a boundary is a staircase whose faces are within half a voxel of
the true surface; :mod:`csgsynth.bsh.patches` turns the faces into patches with
normal-corrected areas.

2D is the same code with ``dims=2``: a single layer of voxels (a slab of thickness 1
at z = 0), faces only along x and y, so a face's "area" is a length. Surfaces must then
be invariant along z (planes with ``normal[2] == 0``, cylinders along z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_array
from scipy.sparse.csgraph import connected_components

from ..csg.surfaces import Cylinder, Plane, Surface
from ..errors import InputError

# Voxel centres evaluated per batch, so (batch, k) floats stay small.
_CHUNK = 1 << 16
# Default grid size: about this many voxels per side of an equally big cube (see grid_for_box).
DEFAULT_RESOLUTION = 64
# Border of empty voxels kept around the solid's box on every side, in voxels.
PAD_VOXELS = 2
# Knots closer than this many voxels to the previous one are skipped: a slab that thin
# is left to the voxel approximation (its slivers of patches would cost more samples and
# graph cuts than its volume is worth; near-duplicate detected planes make most of them).
MIN_KNOT_GAP = 0.25
# Voxel centres this close to an axis-aligned cylinder (in voxels) are evaluated in
# full: elsewhere its value on one cross-section gives the same sign.
_TIE_BAND = 1e-6
# A plane is normal to an axis when its other normal components are below this.
_AXIS_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Grid:
    """A rectilinear grid of box voxels: uniform, with extra edges on axis-aligned planes.

    Attributes
    ----------
    edges : tuple of three (shape[a] + 1,) float arrays
        Increasing voxel edge coordinates along each axis (in 2D, z has the single
        layer ``-0.5 .. 0.5``).
    spacing : float
        The nominal voxel edge: the uniform spacing the edges fill gaps with; no
        voxel is longer than it along any axis.
    dims : int
        2 or 3: the axes along which faces (and the domain border) exist.
    knots : tuple of three tuples of float
        The edge coordinates placed on purpose (on axis-aligned planes), per axis;
        with the box, the resolution and ``dims`` they fix the grid.
    """

    edges: tuple[np.ndarray, np.ndarray, np.ndarray]
    spacing: float
    dims: int
    knots: tuple[tuple[float, ...], ...] = ((), (), ())

    @property
    def shape(self) -> tuple[int, int, int]:
        """Voxels per axis, length 3; ``shape[2] == 1`` when ``dims == 2``."""
        return tuple(len(e) - 1 for e in self.edges)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def mids(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Voxel centre coordinates along each axis."""
        return tuple((e[1:] + e[:-1]) / 2 for e in self.edges)

    @property
    def widths(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Voxel lengths along each axis."""
        return tuple(np.diff(e) for e in self.edges)

    def ijk(self, voxels) -> np.ndarray:
        """``(n, 3)`` integer coordinates of the flat voxel indices."""
        return np.stack(np.unravel_index(np.asarray(voxels), self.shape), axis=1).reshape(-1, 3)

    def centers(self, voxels: np.ndarray | None = None) -> np.ndarray:
        """``(n, 3)`` centres of the flat voxel indices ``voxels`` (default all)."""
        if voxels is None:
            voxels = np.arange(self.size)
        return self._centers_of(self.ijk(voxels))

    def _centers_of(self, ijk: np.ndarray) -> np.ndarray:
        mids = self.mids
        return np.stack([mids[a][ijk[:, a]] for a in range(3)], axis=1)

    def face_centers(self, lo: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """``(n, 3)`` centres of the faces between voxel ``lo`` and its next along ``axis``."""
        ijk = self.ijk(lo)
        out = self._centers_of(ijk)
        axis = np.broadcast_to(np.asarray(axis), (len(out),))
        for a in range(self.dims):
            rows = np.nonzero(axis == a)[0]
            out[rows, a] = self.edges[a][ijk[rows, a] + 1]
        return out

    def face_areas(self, lo: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """``(n,)`` areas of those faces (lengths in 2D: the slab has thickness 1)."""
        ijk = self.ijk(lo)
        axis = np.broadcast_to(np.asarray(axis), (len(ijk),))
        widths = self.widths
        w = np.stack([widths[a][ijk[:, a]] if a < self.dims else np.ones(len(ijk)) for a in range(3)], axis=1)
        w[np.arange(len(ijk)), axis] = 1.0
        return np.prod(w, axis=1)

    def volumes(self) -> np.ndarray:
        """``(N,)`` volume of every voxel (area in 2D), in flat index order."""
        widths = self.widths
        cells = np.ones(self.shape)
        for a in range(self.dims):
            cells = cells * _along(widths[a], a)
        return cells.ravel()

    def domain(self) -> np.ndarray:
        """``(2, 3)`` box the voxels fill."""
        return np.array([[e[0] for e in self.edges], [e[-1] for e in self.edges]], dtype=float)

    def voxel_of(self, points: np.ndarray) -> np.ndarray:
        """``(n,)`` flat index of the voxel holding each point, -1 outside the grid."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        ijk = np.stack([np.searchsorted(self.edges[a], pts[:, a], side="right") - 1 for a in range(3)], axis=1)
        if self.dims == 2:
            ijk[:, 2] = 0
        ok = np.all((ijk >= 0) & (ijk < np.asarray(self.shape)), axis=1)
        flat = np.full(len(pts), -1, dtype=np.int64)
        flat[ok] = np.ravel_multi_index(tuple(ijk[ok].T), self.shape)
        return flat

    def to_json(self) -> dict:
        return {"edges": [e.tolist() for e in self.edges], "spacing": self.spacing, "dims": self.dims}


def axis_plane_coordinates(surfaces, dims: int = 3) -> list[np.ndarray]:
    """Per axis, the sorted coordinates of the planes among ``surfaces`` normal to it."""
    out = []
    for a in range(3):
        coords = []
        if a < dims:
            for s in surfaces:
                if isinstance(s, Plane):
                    n = np.asarray(s.normal)
                    if abs(abs(n[a]) - 1.0) <= _AXIS_TOL and np.all(np.abs(np.delete(n, a)) <= _AXIS_TOL):
                        coords.append(s.offset / n[a])
        out.append(np.unique(np.asarray(coords, dtype=float)))
    return out


def as_knots(knots) -> tuple[tuple[float, ...], ...]:
    """``knots`` as three tuples of finite floats (x, y, z); InputError otherwise."""
    try:
        out = tuple(tuple(float(v) for v in axis) for axis in knots)
    except (TypeError, ValueError):
        out = None
    if out is None or len(out) != 3 or not all(np.all(np.isfinite(axis)) for axis in out):
        raise InputError(f"knots must be three lists of finite numbers (x, y, z), got {knots!r}")
    return out


def _fill(lo: float, hi: float, knots: np.ndarray, spacing: float) -> np.ndarray:
    """Edges from ``lo`` to ``hi`` through the knots inside, no gap above ``spacing``.

    A knot closer than ``MIN_KNOT_GAP * spacing`` to the previous edge kept is
    skipped (``knots`` sorted).
    """
    gap = MIN_KNOT_GAP * spacing
    stops = [lo]
    for k in knots[(knots > lo + gap) & (knots < hi - gap)]:
        if k - stops[-1] >= gap:
            stops.append(float(k))
    stops = np.asarray(stops + [hi])
    parts = [np.array([lo])]
    for a, b in zip(stops[:-1], stops[1:]):
        n = max(1, int(np.ceil((b - a) / spacing - 1e-9)))
        parts.append(np.linspace(a, b, n + 1)[1:])
    return np.concatenate(parts)


def grid_for_box(bbox, resolution: int = DEFAULT_RESOLUTION, dims: int = 3, surfaces=(), knots=None) -> Grid:
    """The grid over ``bbox``, padded by :data:`PAD_VOXELS` on every side.

    Parameters
    ----------
    bbox : (2, 3) float
        The box the solid lies in (min corner, max corner); z is ignored in 2D.
    resolution : int
        The uniform spacing gives about as many voxels as a cube of ``resolution``
        voxels per side (at least 8), spread over the box's shape: a cubic box gets
        ``resolution`` per side, a flat one finer voxels (at most ``4 * resolution``
        on its longest side).
    dims : int
        2 or 3.
    surfaces : sequence of Surface
        Every plane normal to an axis puts a voxel edge exactly on itself, so the
        cells of axis-aligned planes are exact however thin (a slab thinner than a
        voxel gets its own layer of voxels); the gaps between are filled uniformly.
    knots : sequence of three sequences of float, optional
        Edge coordinates per axis to use instead of those of ``surfaces`` (a BSH file
        stores its generator's, so a reader rebuilds the same grid).
    """
    box = np.asarray(bbox, dtype=float)
    if box.shape != (2, 3) or not np.all(np.isfinite(box)) or np.any(box[1, :dims] <= box[0, :dims]):
        raise InputError(f"the domain box must be a finite (2, 3) array with min < max, got {box.tolist()}")
    if dims not in (2, 3):
        raise InputError(f"dims must be 2 or 3, got {dims}")
    if int(resolution) != resolution or resolution < 8:
        raise InputError(f"resolution must be an integer >= 8, got {resolution}")
    extent = box[1, :dims] - box[0, :dims]
    # As many voxels as a cube of `resolution` per side would have, so a flat or thin
    # solid gets finer voxels; at most 4 * resolution along the longest side.
    by_count = float(np.prod(extent) ** (1.0 / dims)) / (int(resolution) - 2 * PAD_VOXELS)
    spacing = max(by_count, float(extent.max()) / (4 * int(resolution)))
    counts = np.ceil(extent / spacing - 1e-9).astype(int) + 2 * PAD_VOXELS
    mid = (box[0] + box[1]) / 2
    knots = axis_plane_coordinates(surfaces, dims) if knots is None else as_knots(knots)
    edges, used = [], []
    for a in range(3):
        values = np.unique(np.asarray(knots[a], dtype=float).reshape(-1))
        if a >= dims:
            used.append(())
            continue
        half = counts[a] * spacing / 2
        lo, hi = mid[a] - half, mid[a] + half
        edges.append(_fill(lo, hi, values, spacing))
        used.append(tuple(float(v) for v in values if lo < v < hi))
    if dims == 2:
        edges.append(np.array([-0.5, 0.5]))
    return Grid(edges=tuple(edges), spacing=spacing, dims=dims, knots=tuple(used))


def check_planar(surfaces) -> None:
    """InputError unless every surface is invariant along z (a 2D line or circle)."""
    for i, s in enumerate(surfaces):
        if isinstance(s, Plane) and abs(s.normal[2]) < 1e-9:
            continue
        if isinstance(s, Cylinder) and abs(abs(s.axis[2]) - 1.0) < 1e-9:
            continue
        raise InputError(
            f"surface {i} ({s.kind}) is not a 2D curve: in 2D use planes with normal z = 0 "
            "and cylinders along z"
        )


@dataclass(frozen=True, eq=False)
class Arrangement:
    """Cells of a voxel arrangement and the faces between different cells.

    Attributes
    ----------
    grid : Grid
    surfaces : tuple of Surface, length k
    voxel_cell : (N,) int
        Cell of every voxel.
    cell_signs : (m, k) bool
        Sign vector (inside each surface) of every cell.
    cell_voxels : (m,) int
        Voxels per cell.
    cell_border : (m,) bool
        Cells touching the border of the grid (they must stay outside the solid).
    face_lo, face_hi : (F,) int
        The two voxels of each face between different cells, ``face_hi = face_lo`` plus
        one step along ``face_axis``.
    face_axis : (F,) int
    """

    grid: Grid
    surfaces: tuple[Surface, ...]
    voxel_cell: np.ndarray
    cell_signs: np.ndarray
    cell_voxels: np.ndarray
    cell_border: np.ndarray
    face_lo: np.ndarray
    face_hi: np.ndarray
    face_axis: np.ndarray

    @property
    def n_cells(self) -> int:
        return len(self.cell_signs)

    @property
    def face_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """``(F,)`` cells on the low and the high side of every face."""
        return self.voxel_cell[self.face_lo], self.voxel_cell[self.face_hi]

    def face_centers(self, faces: np.ndarray | None = None) -> np.ndarray:
        """``(n, 3)`` centres of the faces (default all)."""
        sel = slice(None) if faces is None else faces
        return self.grid.face_centers(self.face_lo[sel], self.face_axis[sel])

    def face_areas(self, faces: np.ndarray | None = None) -> np.ndarray:
        """``(n,)`` areas of the faces (default all; lengths in 2D)."""
        sel = slice(None) if faces is None else faces
        return self.grid.face_areas(self.face_lo[sel], self.face_axis[sel])


def voxel_sign_rows(surfaces, grid: Grid) -> np.ndarray:
    """``(k, N) bool``: row j tells which voxel centres are inside surface j.

    The values are those of ``surface.f`` on the voxel centres, computed along the
    grid's structure: a plane's value is a sum of one term per axis, and a cylinder
    along an axis varies across it only, so it is evaluated on one slice of centres
    (centres within :data:`_TIE_BAND` voxels of it are evaluated in full, so rounding
    cannot flip a sign).
    """
    surfaces = list(surfaces)
    rows = np.empty((len(surfaces), grid.size), dtype=bool)
    mids = grid.mids
    full = []
    buffer = None
    for j, s in enumerate(surfaces):
        target = rows[j].reshape(grid.shape)
        if isinstance(s, Plane):
            # The terms of ``points @ normal`` in its order (a zero component adds 0), and
            # ``x - offset <= 0`` is ``x <= offset`` in floating point.
            terms = [s.normal[a] * _along(mids[a], a) for a in range(3) if s.normal[a] != 0.0]
            partial = terms[0]
            for term in terms[1:-1]:
                partial = partial + term
            if len(terms) == 1:
                target[...] = partial <= s.offset
                continue
            if buffer is None:
                buffer = np.empty(grid.shape)
            value = np.add(partial, terms[-1], out=buffer if len(terms) == 3 else None)  # 3 terms: full shape
            np.less_equal(value, s.offset, out=target)
        elif isinstance(s, Cylinder) and s.axis.count(0.0) == 2 and grid.dims == 3:
            axis = next(a for a in range(3) if s.axis[a] != 0.0)
            across = [a for a in range(3) if a != axis]
            section = np.meshgrid(mids[across[0]], mids[across[1]], indexing="ij")
            points = np.full((section[0].size, 3), s.point[axis])
            points[:, across[0]] = section[0].ravel()
            points[:, across[1]] = section[1].ravel()
            value = s.f(points).reshape(len(mids[across[0]]), len(mids[across[1]]))
            value = np.expand_dims(value, axis)
            target[...] = value <= 0.0
            near = np.nonzero(np.broadcast_to(np.abs(value) <= _TIE_BAND * grid.spacing, grid.shape).ravel())[0]
            if len(near):
                rows[j, near] = s.f(grid.centers(near)) <= 0.0
        else:
            full.append(j)
    if full:
        for start in range(0, grid.size, _CHUNK):
            stop = min(start + _CHUNK, grid.size)
            centers = grid.centers(np.arange(start, stop))
            for j in full:
                rows[j, start:stop] = surfaces[j].f(centers) <= 0.0
    return rows


def _along(values: np.ndarray, axis: int) -> np.ndarray:
    """``values`` shaped to broadcast along ``axis`` of the voxel array."""
    shape = [1, 1, 1]
    shape[axis] = -1
    return values.reshape(shape)


def voxel_signs(surfaces, grid: Grid, rows: np.ndarray | None = None) -> np.ndarray:
    """``(N, k) bool``: each voxel centre inside each surface's halfspace.

    ``rows`` is a precomputed :func:`voxel_sign_rows` (its transpose is returned).
    """
    if rows is None:
        rows = voxel_sign_rows(surfaces, grid)
    return np.ascontiguousarray(rows.T)


def _axis_pairs(shape: tuple[int, ...], axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of every pair of voxels adjacent along ``axis``."""
    index = np.arange(int(np.prod(shape))).reshape(shape)
    lo = [slice(None)] * 3
    hi = [slice(None)] * 3
    lo[axis] = slice(0, -1)
    hi[axis] = slice(1, None)
    return index[tuple(lo)].ravel(), index[tuple(hi)].ravel()


def _pack_rows(rows: np.ndarray) -> np.ndarray:
    """``(ceil(k / 8), N) uint8``: eight sign rows per byte row (``packbits(rows, axis=0)``,
    which is far slower on rows this long)."""
    k, n = rows.shape
    packed = np.zeros(((k + 7) // 8, n), dtype=np.uint8)
    bits = np.empty(n, dtype=np.uint8)
    for j in range(k):
        np.left_shift(rows[j].view(np.uint8), 7 - j % 8, out=bits)
        np.bitwise_or(packed[j // 8], bits, out=packed[j // 8])
    return packed


def build_arrangement(surfaces, grid: Grid, rows: np.ndarray | None = None) -> Arrangement:
    """The voxel arrangement of ``surfaces`` on ``grid``.

    Parameters
    ----------
    surfaces : sequence of Surface, length k
    grid : Grid
    rows : (k, N) bool, optional
        Precomputed :func:`voxel_sign_rows`.

    Returns
    -------
    Arrangement
        Cells are numbered in the order of their first voxel, so the result is
        deterministic.
    """
    surfaces = tuple(surfaces)
    if grid.dims == 2:
        check_planar(surfaces)
    if rows is None:
        rows = voxel_sign_rows(surfaces, grid)
    n = grid.size
    # Two neighbours share a cell when their packed sign vectors agree byte for byte.
    packed = _pack_rows(rows).reshape((-1,) + grid.shape)
    pairs = [_axis_pairs(grid.shape, a) for a in range(grid.dims)]
    r, c = [], []
    for a, (lo, hi) in enumerate(pairs):
        first_part = [slice(None)] * 4
        second_part = [slice(None)] * 4
        first_part[a + 1] = slice(0, -1)
        second_part[a + 1] = slice(1, None)
        same = np.all(packed[tuple(first_part)] == packed[tuple(second_part)], axis=0).ravel()
        r.append(lo[same])
        c.append(hi[same])
    r = np.concatenate(r)
    c = np.concatenate(c)
    graph = coo_array((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n, n)).tocsr()
    _, component = connected_components(graph, directed=False)
    # Renumber cells by first voxel: independent of scipy's internal order.
    _, first, voxel_cell = np.unique(component, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    voxel_cell = rank[voxel_cell.ravel()]
    first = first[order]
    cell_voxels = np.bincount(voxel_cell, minlength=len(first))
    border = np.zeros(grid.shape, dtype=bool)
    for a in range(grid.dims):
        idx = [slice(None)] * 3
        idx[a] = 0
        border[tuple(idx)] = True
        idx[a] = -1
        border[tuple(idx)] = True
    cell_border = np.zeros(len(first), dtype=bool)
    cell_border[voxel_cell[border.ravel()]] = True
    face_lo, face_hi, face_axis = [], [], []
    for a, (lo, hi) in enumerate(pairs):
        diff = voxel_cell[lo] != voxel_cell[hi]
        face_lo.append(lo[diff])
        face_hi.append(hi[diff])
        face_axis.append(np.full(int(diff.sum()), a, dtype=np.int8))
    return Arrangement(
        grid=grid,
        surfaces=surfaces,
        voxel_cell=voxel_cell,
        cell_signs=np.ascontiguousarray(rows[:, first].T),
        cell_voxels=cell_voxels,
        cell_border=cell_border,
        face_lo=np.concatenate(face_lo),
        face_hi=np.concatenate(face_hi),
        face_axis=np.concatenate(face_axis),
    )


__all__ = [
    "DEFAULT_RESOLUTION",
    "PAD_VOXELS",
    "Grid",
    "grid_for_box",
    "axis_plane_coordinates",
    "as_knots",
    "check_planar",
    "Arrangement",
    "voxel_sign_rows",
    "voxel_signs",
    "build_arrangement",
]
