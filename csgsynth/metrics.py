"""How close one solid is to another: the metrics named in DESIGN.md.

``rel_volume_error`` is exact (manifold3d booleans); ``mc_rel_volume_error`` is its
Monte Carlo cross-check, evaluating trees with the analytic ``inside`` and meshes
by the winding number along vertical rays (exact, see ``mesh_contains``). ``hausdorff_rel`` samples both surfaces.

A solid argument is a CSG tree (a :class:`~csgsynth.csg.tree.Node`), a
``trimesh.Trimesh`` (closed) or a ``manifold3d.Manifold``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import manifold3d
import numpy as np

from .csg.evaluate import bounds as tree_bounds
from .csg.evaluate import inside, node_count
from .csg.mesh import manifold_from_arrays, manifold_to_trimesh, to_manifold
from .csg.tree import Node
from .errors import CsgsynthError, InputError


@dataclass(frozen=True)
class Estimate:
    """A Monte Carlo estimate with its standard error."""

    value: float
    stderr: float


def as_manifold(solid, **mesh_opts) -> manifold3d.Manifold:
    """``solid`` (tree, trimesh or Manifold) as a Manifold; ``mesh_opts`` go to
    :func:`~csgsynth.csg.mesh.to_manifold` for a tree."""
    if isinstance(solid, manifold3d.Manifold):
        return solid
    if isinstance(solid, Node):
        return to_manifold(solid, **mesh_opts)
    if hasattr(solid, "vertices") and hasattr(solid, "faces"):
        return manifold_from_arrays(solid.vertices, solid.faces, "input mesh")
    raise InputError(f"expected a CSG tree, a trimesh or a Manifold, got {type(solid).__name__}")


def as_trimesh(solid, **mesh_opts):
    """``solid`` (tree, trimesh or Manifold) as a ``trimesh.Trimesh``."""
    if hasattr(solid, "vertices") and hasattr(solid, "faces") and not isinstance(solid, Node):
        return solid
    return manifold_to_trimesh(as_manifold(solid, **mesh_opts))


def rel_volume_error(a, b, **mesh_opts) -> float:
    """``vol(a xor b) / vol(b)``, exact up to the meshing of round primitives.

    Parameters
    ----------
    a, b : Node, trimesh.Trimesh or manifold3d.Manifold
        ``b`` is the reference (the input shape).
    **mesh_opts
        Passed to :func:`~csgsynth.csg.mesh.to_manifold` for trees.

    Returns
    -------
    error : float
        0 for identical solids; 2 for disjoint solids of equal volume.
    """
    ma, mb = as_manifold(a, **mesh_opts), as_manifold(b, **mesh_opts)
    reference = mb.volume()
    if reference <= 0:
        raise InputError(f"the reference solid has no volume ({reference})")
    xor = manifold3d.Manifold.batch_boolean([ma - mb, mb - ma], manifold3d.OpType.Add)
    if xor.status() != manifold3d.Error.NoError:
        raise CsgsynthError(f"manifold3d failed on the symmetric difference: {xor.status().name}")
    return float(xor.volume() / reference)


def hausdorff_rel(a, b, n: int = 20000, seed: int = 0, **mesh_opts) -> float:
    """Symmetric Hausdorff distance between the surfaces, over ``b``'s bbox diagonal.

    Both surfaces are sampled with ``n`` area-uniform points; each sample's distance
    is to the nearest sample of the other surface, so the estimate is biased upwards
    by about the sample spacing.

    Parameters
    ----------
    a, b : Node, trimesh.Trimesh or manifold3d.Manifold
    n : int
        Samples per surface.
    seed : int

    Returns
    -------
    distance : float
    """
    from scipy.spatial import cKDTree
    import trimesh

    if n < 1:
        raise InputError(f"n must be positive, got {n}")
    ta, tb = as_trimesh(a, **mesh_opts), as_trimesh(b, **mesh_opts)
    if len(ta.faces) == 0 or len(tb.faces) == 0:
        raise InputError("hausdorff_rel needs two non-empty surfaces")
    rng = np.random.default_rng(seed)
    pa, _ = trimesh.sample.sample_surface(ta, n, seed=rng)
    pb, _ = trimesh.sample.sample_surface(tb, n, seed=rng)
    d_ab = cKDTree(pb).query(pa)[0].max()
    d_ba = cKDTree(pa).query(pb)[0].max()
    diagonal = float(np.linalg.norm(np.ptp(tb.bounds, axis=0)))
    return float(max(d_ab, d_ba) / diagonal)


CANDIDATE_CHUNK = 4_000_000  # (face, point) pairs tested at once in mesh_contains


def mesh_contains(mesh, points) -> np.ndarray:
    """Points inside a closed triangle mesh: the winding number along a vertical ray.

    Every face above a point whose projection onto the xy-plane covers it is a
    crossing of the ray ``point + t * z``, counted +1 where the ray leaves the solid
    (outward normal up) and -1 where it enters; the sum is the winding number. It is
    exact in double precision and, unlike parity or first-hit ray casting (trimesh
    with embree), it is unaffected by coincident opposite faces (zero-thickness
    sheets, which manifold3d leaves where a subtracted solid shares a face with the
    solid it is cut from) and by hits closer together than a ray re-cast offset.
    Points whose ray meets an edge exactly form a set of measure zero.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Closed and outward-oriented (vertices ``(v, 3)``, faces ``(f, 3)``).
    points : (n, 3) float

    Returns
    -------
    inside : (n,) bool
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {pts.shape}")
    tri = np.asarray(mesh.vertices, dtype=float)[np.asarray(mesh.faces, dtype=np.int64)]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    area2 = _cross2(b[:, :2] - a[:, :2], c[:, :2] - a[:, :2])
    keep = area2 != 0.0  # vertical faces are crossed only on a set of measure zero
    tri, area2 = tri[keep], area2[keep]
    winding = np.zeros(len(pts))
    if len(pts) == 0 or len(tri) == 0:
        return winding > 0.5
    # Bucket the points in an xy grid; each face tests the points of the grid cells
    # its xy projection meets (row by row, so long thin faces test few cells).
    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    cells = max(1, int(math.sqrt(len(pts))))  # about one point per cell
    size = np.maximum((hi - lo) / cells, 1e-300)
    cell_xy = np.clip(((pts[:, :2] - lo) / size).astype(np.int64), 0, cells - 1)
    cell_of_point = cell_xy[:, 0] * cells + cell_xy[:, 1]
    order = np.argsort(cell_of_point, kind="stable")
    count = np.bincount(cell_of_point, minlength=cells * cells)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    useful = np.all(tri[:, :, :2].max(axis=1) >= lo, axis=1) & np.all(tri[:, :, :2].min(axis=1) <= hi, axis=1)
    useful &= tri[:, :, 2].max(axis=1) >= pts[:, 2].min()  # a face below every point is never crossed
    coef, z_top, sign = _affine_coefficients(tri, area2), tri[:, :, 2].max(axis=1), np.sign(area2)
    face_rows, row, x_first, x_last = _rasterize(tri, np.flatnonzero(useful), lo, size, cells)
    n_cells = x_last - x_first + 1
    pair_face = np.repeat(face_rows, n_cells)
    pair_x = np.arange(len(pair_face)) - np.repeat(np.cumsum(n_cells) - n_cells, n_cells) + np.repeat(x_first, n_cells)
    pair_cell = pair_x * cells + np.repeat(row, n_cells)
    pair_count = count[pair_cell]
    nonempty = pair_count > 0
    pair_face, pair_cell, pair_count = pair_face[nonempty], pair_cell[nonempty], pair_count[nonempty]
    splits = np.searchsorted(np.cumsum(pair_count), np.arange(CANDIDATE_CHUNK, pair_count.sum(), CANDIDATE_CHUNK))
    for chunk in np.split(np.arange(len(pair_face)), splits):
        if len(chunk) == 0:
            continue
        counts = pair_count[chunk]
        face = np.repeat(pair_face[chunk], counts)
        offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        point = order[np.repeat(start[pair_cell[chunk]], counts) + offsets]
        _add_crossings(winding, coef, z_top, sign, face, pts, point)
    return winding > 0.5


def _rasterize(tri, faces, lo, size, cells):
    """Grid cells met by the xy projections of ``tri[faces]``, as runs along x.

    Returns ``(face, row, x_first, x_last)``: for each face and grid row (a strip of
    constant y index), the first and last x index of the cells the face meets there.
    """
    y_first = np.clip(np.floor((tri[faces, :, 1].min(axis=1) - lo[1]) / size[1]).astype(np.int64), 0, cells - 1)
    y_last = np.clip(np.floor((tri[faces, :, 1].max(axis=1) - lo[1]) / size[1]).astype(np.int64), 0, cells - 1)
    n_rows = y_last - y_first + 1
    face = np.repeat(faces, n_rows)
    row = np.arange(len(face)) - np.repeat(np.cumsum(n_rows) - n_rows, n_rows) + np.repeat(y_first, n_rows)
    y0 = lo[1] + row * size[1]
    y1 = y0 + size[1]
    # The strip's first and last rows reach to infinity: faces there may overhang the grid.
    y0 = np.where(row == 0, -np.inf, y0)
    y1 = np.where(row == cells - 1, np.inf, y1)
    x_min = np.full(len(face), np.inf)
    x_max = np.full(len(face), -np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        p, q = tri[face, i, :2], tri[face, j, :2]
        dy = q[:, 1] - p[:, 1]
        flat = dy == 0
        safe = np.where(flat, 1.0, dy)
        t0 = np.where(flat, 0.0, (y0 - p[:, 1]) / safe)
        t1 = np.where(flat, 1.0, (y1 - p[:, 1]) / safe)
        t_lo, t_hi = np.minimum(t0, t1), np.maximum(t0, t1)
        meets = np.where(flat, (p[:, 1] >= y0) & (p[:, 1] <= y1), (t_hi >= 0.0) & (t_lo <= 1.0))
        t_lo, t_hi = np.clip(t_lo, 0.0, 1.0), np.clip(t_hi, 0.0, 1.0)
        for t in (t_lo, t_hi):
            x = p[:, 0] + t * (q[:, 0] - p[:, 0])
            x_min = np.where(meets, np.minimum(x_min, x), x_min)
            x_max = np.where(meets, np.maximum(x_max, x), x_max)
    met = x_min <= x_max
    x_first = np.clip(np.floor((x_min[met] - lo[0]) / size[0]).astype(np.int64), 0, cells - 1)
    x_last = np.clip(np.floor((x_max[met] - lo[0]) / size[0]).astype(np.int64), 0, cells - 1)
    return face[met], row[met], x_first, x_last


def _cross2(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _affine_coefficients(tri: np.ndarray, area2: np.ndarray) -> np.ndarray:
    """``(f, 9)``: per face, barycentrics ``w0``, ``w1`` and the height ``z`` of its plane
    as affine functions ``c0 x + c1 y + c2`` of the xy position."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    coef = np.empty((len(tri), 9))
    # w0 = cross2(b - p, c - p) / area2, linear in p = (x, y); w1 likewise with (c, a).
    for k, (u, v) in enumerate(((b, c), (c, a))):
        coef[:, 3 * k] = (u[:, 1] - v[:, 1]) / area2
        coef[:, 3 * k + 1] = (v[:, 0] - u[:, 0]) / area2
        coef[:, 3 * k + 2] = (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]) / area2
    w2 = np.stack([-coef[:, 0] - coef[:, 3], -coef[:, 1] - coef[:, 4], 1.0 - coef[:, 2] - coef[:, 5]], axis=1)
    for j in range(3):
        coef[:, 6 + j] = coef[:, j] * a[:, 2] + coef[:, 3 + j] * b[:, 2] + w2[:, j] * c[:, 2]
    return coef


def _add_crossings(winding, coef, z_top, sign, face, pts, point) -> None:
    """Add ``sign[face]`` to ``winding[point]`` where the face lies above the point and
    covers it in xy."""
    above = z_top[face] > pts[point, 2]
    face, point = face[above], point[above]
    c = coef[face]
    x, y, z = pts[point, 0], pts[point, 1], pts[point, 2]
    w0 = c[:, 0] * x + c[:, 1] * y + c[:, 2]
    w1 = c[:, 3] * x + c[:, 4] * y + c[:, 5]
    hit = (w0 >= 0) & (w1 >= 0) & (w0 + w1 <= 1) & (c[:, 6] * x + c[:, 7] * y + c[:, 8] > z)
    winding += np.bincount(point[hit], weights=sign[face[hit]], minlength=len(winding))


def mc_volume(tree: Node, n: int, seed: int, bound=None) -> Estimate:
    """Monte Carlo volume of ``tree`` with the analytic ``inside``.

    Parameters
    ----------
    tree : Node
    n : int
        Number of uniform samples in the box.
    seed : int
    bound : (2, 3) float, optional
        Sampling box; the tree's bounds if not given.

    Returns
    -------
    volume : Estimate
    """
    box = _box(bound if bound is not None else tree_bounds(tree), "tree")
    points = _uniform(box, n, seed)
    return _fraction_estimate(inside(tree, points), box)


def mc_rel_volume_error(a, mesh_b, n: int, seed: int) -> Estimate:
    """Monte Carlo ``vol(a xor b) / vol(b)``, the cross-check of :func:`rel_volume_error`.

    Parameters
    ----------
    a : Node or trimesh.Trimesh
        A tree is evaluated with the analytic ``inside``, a mesh by :func:`mesh_contains`.
    mesh_b : trimesh.Trimesh
        The closed reference mesh.
    n : int
        Uniform samples in the common bounding box.
    seed : int

    Returns
    -------
    error : Estimate
    """
    box_a = tree_bounds(a) if isinstance(a, Node) else np.asarray(a.bounds, dtype=float)
    if box_a is None:
        raise InputError("the first solid is unbounded")
    box_b = np.asarray(mesh_b.bounds, dtype=float)
    box = _box(np.array([np.minimum(box_a[0], box_b[0]), np.maximum(box_a[1], box_b[1])]), "solids")
    points = _uniform(box, n, seed)
    in_a = inside(a, points) if isinstance(a, Node) else mesh_contains(a, points)
    in_b = mesh_contains(mesh_b, points)
    reference = abs(float(mesh_b.volume))
    if reference <= 0:
        raise InputError("the reference mesh has no volume")
    xor = _fraction_estimate(in_a != in_b, box)
    return Estimate(xor.value / reference, xor.stderr / reference)


def _box(box, what: str) -> np.ndarray:
    if box is None:
        raise InputError(f"the {what} is unbounded: pass bound=")
    box = np.asarray(box, dtype=float)
    if box.shape != (2, 3) or not np.all(np.isfinite(box)) or np.any(box[1] <= box[0]):
        raise InputError(f"sampling box must be a finite (2, 3) [min, max] box, got {box.tolist()}")
    return box


def _uniform(box: np.ndarray, n: int, seed: int) -> np.ndarray:
    if n < 1:
        raise InputError(f"n must be positive, got {n}")
    return np.random.default_rng(seed).uniform(box[0], box[1], size=(int(n), 3))


def _fraction_estimate(hits: np.ndarray, box: np.ndarray) -> Estimate:
    box_volume = float(np.prod(box[1] - box[0]))
    p = float(np.mean(hits))
    return Estimate(p * box_volume, box_volume * math.sqrt(p * (1.0 - p) / len(hits)))


__all__ = [
    "Estimate",
    "node_count",
    "as_manifold",
    "as_trimesh",
    "rel_volume_error",
    "hausdorff_rel",
    "mesh_contains",
    "mc_volume",
    "mc_rel_volume_error",
]
