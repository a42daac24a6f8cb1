"""Checking that a triangle mesh bounds a solid, and the few safe repairs.

:func:`validate_mesh` names the first problem it finds (a non-finite vertex with its
index, a face index out of range, absurd coordinates, fewer than 4 faces, open or
non-manifold edges with their counts, a non-orientable surface, zero volume) or
returns a clean copy: exactly coincident vertices merged, faces that repeat a vertex
removed, winding made consistent, shells oriented outward and cavities inward by
their nesting (generalized winding numbers). Every repair is reported with a
:class:`MeshRepairWarning`.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import trimesh

from ..errors import InputError

# Coordinates beyond this overflow volume and area sums; smaller models underflow.
MAX_COORDINATE = 1e30
MIN_DIAGONAL = 1e-30
# A model smaller than this fraction of its distance from the origin is refused:
# float64 would resolve its vertices only to ~2e-7 of its size, or worse.
MIN_RELATIVE_EXTENT = 1e-9
# Volume below this fraction of the bounding-box diagonal cubed counts as zero.
ZERO_VOLUME = 1e-12


class MeshRepairWarning(UserWarning):
    """A mesh was repaired while loading (e.g. inverted winding flipped)."""


def validate_mesh(mesh: trimesh.Trimesh, name: str = "mesh") -> trimesh.Trimesh:
    """Check that a triangle mesh bounds a solid; return a cleaned copy.

    Exactly coincident vertices are merged (STL stores each face's corners apart),
    faces that then repeat a vertex are dropped, unused vertices removed, winding made
    consistent and every shell oriented outward (a cavity inward). The input mesh is
    not modified.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    name : str
        Used in messages (usually the file name).

    Returns
    -------
    mesh : trimesh.Trimesh
        ``vertices (n, 3) float``, ``faces (m, 3) int``: closed, edge-manifold,
        consistently wound, positive volume.

    Raises
    ------
    InputError
        Naming the first problem found: non-finite vertex (with its index), face index
        out of range, absurd coordinates, fewer than 4 faces, open edges (count),
        non-manifold edges (count), non-orientable surface, zero volume.
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"{name}: not a triangle mesh (vertices {vertices.shape}, faces {faces.shape})")
    if len(faces) == 0:
        raise InputError(f"{name}: the mesh has no faces")
    if not np.issubdtype(faces.dtype, np.integer):
        raise InputError(f"{name}: face indices are not integers (dtype {faces.dtype})")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        first = int(np.argmax(bad))
        raise InputError(
            f"{name}: vertex {first} is not finite ({_fmt_point(vertices[first])}); "
            f"{int(bad.sum())} of {len(vertices)} vertices are not finite"
        )
    out_of_range = (faces < 0) | (faces >= len(vertices))
    if out_of_range.any():
        face = int(np.argmax(out_of_range.any(axis=1)))
        raise InputError(
            f"{name}: face {face} references vertex {int(faces[face][out_of_range[face]][0])} "
            f"but the mesh has {len(vertices)} vertices"
        )
    vertices, faces = _drop_unused(vertices, faces.astype(np.int64))
    _check_coordinates(vertices, name)

    vertices, faces = _merge_coincident(vertices, faces)
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    if repeated.any():
        faces = faces[~repeated]
        warnings.warn(
            f"{name}: removed {int(repeated.sum())} degenerate faces (a vertex repeated)",
            MeshRepairWarning,
            stacklevel=2,
        )
        vertices, faces = _drop_unused(vertices, faces)
    if len(faces) < 4:
        raise InputError(f"{name}: only {len(faces)} faces; a closed mesh needs at least 4")

    edges = _edge_groups(faces, len(vertices))
    _check_edges(edges[1], name)
    faces = _orient(vertices, faces, edges, name)

    tri = vertices[faces]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 2
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    slivers = int((area <= (diagonal * 1e-12) ** 2).sum())
    if slivers:
        warnings.warn(
            f"{name}: {slivers} faces have zero area (kept: removing them would open the mesh)",
            MeshRepairWarning,
            stacklevel=2,
        )
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)


def _fmt_point(point: np.ndarray) -> str:
    return ", ".join(f"{c:g}" for c in point)


def _check_coordinates(vertices: np.ndarray, name: str) -> None:
    largest = float(np.abs(vertices).max())
    if largest > MAX_COORDINATE:
        index = int(np.argmax(np.abs(vertices).max(axis=1)))
        raise InputError(
            f"{name}: vertex {index} has coordinate {largest:g}, beyond the supported {MAX_COORDINATE:g}"
        )
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    if diagonal < MIN_DIAGONAL:
        raise InputError(f"{name}: the model is too small to compute with (bounding-box diagonal {diagonal:g})")
    if diagonal < MIN_RELATIVE_EXTENT * largest:
        raise InputError(
            f"{name}: the model (size {diagonal:g}) is too far from the origin ({largest:g}) "
            "for float64 to resolve its vertices; translate it nearer the origin"
        )


def _drop_unused(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Keep only referenced vertices, renumbering ``faces``."""
    used, renumbered = np.unique(faces, return_inverse=True)
    return vertices[used], renumbered.reshape(faces.shape)


def _merge_coincident(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices with bit-identical coordinates (no tolerance: gaps stay gaps)."""
    # +0.0 turns -0.0 into 0.0 so the two zeros merge.
    unique, inverse = np.unique(vertices + 0.0, axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)[faces]


def _edge_groups(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undirected edges and their uses.

    Parameters
    ----------
    faces : (m, 3) int
    n_vertices : int

    Returns
    -------
    edge_of_use : (3m,) int
        Index of the undirected edge of each directed face edge (face-major order).
    counts : (e,) int
        Uses of each undirected edge.
    forward : (3m,) bool
        Whether the directed edge runs from the smaller to the larger vertex index.
    """
    start, end = faces.reshape(-1), np.roll(faces, -1, axis=1).reshape(-1)
    forward = start < end
    key = np.minimum(start, end) * np.int64(n_vertices) + np.maximum(start, end)
    _, edge_of_use, counts = np.unique(key, return_inverse=True, return_counts=True)
    return edge_of_use, counts, forward


def _check_edges(counts: np.ndarray, name: str) -> None:
    open_edges = int((counts == 1).sum())
    if open_edges:
        raise InputError(
            f"{name}: the mesh is open: {open_edges} boundary edges (used by one face); it must be closed"
        )
    non_manifold = int((counts > 2).sum())
    if non_manifold:
        raise InputError(f"{name}: {non_manifold} non-manifold edges (shared by more than two faces)")


def _orient(vertices: np.ndarray, faces: np.ndarray, edges: tuple, name: str) -> np.ndarray:
    """Consistent winding per shell, then shells outward and cavities inward.

    ``edges`` is :func:`_edge_groups` of ``faces``; every edge has exactly two uses.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(faces)
    edge_of_use, _, forward = edges
    order = np.argsort(edge_of_use, kind="stable")
    first, second = order[0::2], order[1::2]
    face_a, face_b = first // 3, second // 3
    # Two faces agree when they run their shared edge in opposite directions.
    flip_needed = forward[first] == forward[second]
    # Double cover: node f is "f as stored", node f + m is "f flipped".
    rows = np.concatenate([face_a, face_a + m])
    cols = np.concatenate([np.where(flip_needed, face_b + m, face_b), np.where(flip_needed, face_b, face_b + m)])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(2 * m, 2 * m))
    _, cover = connected_components(graph, directed=False)
    if (cover[:m] == cover[m:]).any():
        raise InputError(f"{name}: the surface is not orientable (like a Moebius strip or a Klein bottle)")
    adjacency = coo_matrix((np.ones(len(face_a)), (face_a, face_b)), shape=(m, m))
    n_shells, shell = connected_components(adjacency, directed=False)
    representative = np.zeros(n_shells, dtype=np.int64)
    representative[shell[::-1]] = np.arange(m)[::-1]  # first face of each shell
    flip = cover[:m] != cover[representative[shell]]
    # Keep each shell's majority winding: the minority is what was wrong.
    minority = np.bincount(shell, weights=flip, minlength=n_shells) > np.bincount(shell, minlength=n_shells) / 2
    flip ^= minority[shell]
    if flip.any():
        warnings.warn(
            f"{name}: {int(flip.sum())} faces were wound against their neighbours; re-oriented",
            MeshRepairWarning,
            stacklevel=3,
        )
    faces = np.where(flip[:, None], faces[:, ::-1], faces)

    volumes = _shell_volumes(vertices, faces, shell, n_shells)
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    flat = np.abs(volumes) <= ZERO_VOLUME * diagonal**3
    if flat.any():
        what = "the mesh has" if n_shells == 1 else f"{int(flat.sum())} of its {n_shells} shells have"
        raise InputError(f"{name}: {what} zero volume (a flat or collapsed surface)")
    depth = _nesting_depth(vertices, faces, shell, n_shells)
    wrong = (volumes < 0) != (depth % 2 == 1)
    if wrong.any():
        if n_shells == 1:
            note = "the faces pointed inward (negative volume); flipped the winding"
        else:
            note = f"{int(wrong.sum())} of {n_shells} shells were inside out; flipped their winding"
        warnings.warn(f"{name}: {note}", MeshRepairWarning, stacklevel=3)
        faces = np.where(wrong[shell][:, None], faces[:, ::-1], faces)
    volume = _shell_volumes(vertices, faces, shell, n_shells).sum()
    if volume <= ZERO_VOLUME * diagonal**3:
        raise InputError(f"{name}: the mesh encloses no volume ({volume:g}): cavities cancel its shells")
    return faces


def _shell_volumes(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, n_shells: int) -> np.ndarray:
    """Signed volume of each shell, ``(s,) float`` (divergence theorem about the centroid)."""
    center = vertices.mean(axis=0)
    tri = vertices[faces] - center
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    return np.bincount(shell, weights=signed, minlength=n_shells)


def _nesting_depth(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, n_shells: int) -> np.ndarray:
    """How many other shells enclose each shell, ``(s,) int`` (winding numbers)."""
    depth = np.zeros(n_shells, dtype=np.int64)
    if n_shells == 1:
        return depth
    probe = vertices[faces[np.unique(shell, return_index=True)[1], 0]]  # one vertex per shell
    lo = np.full((n_shells, 3), np.inf)
    hi = np.full((n_shells, 3), -np.inf)
    corners = vertices[faces]
    np.minimum.at(lo, shell, corners.min(axis=1))
    np.maximum.at(hi, shell, corners.max(axis=1))
    for outer in range(n_shells):
        candidates = np.flatnonzero(((probe >= lo[outer]) & (probe <= hi[outer])).all(axis=1))
        candidates = candidates[candidates != outer]
        if len(candidates):
            winding = _winding_numbers(corners[shell == outer], probe[candidates])
            depth[candidates[np.abs(winding) > 0.5]] += 1
    return depth


def _winding_numbers(triangles: np.ndarray, points: np.ndarray, chunk: int = 2_000_000) -> np.ndarray:
    """Generalized winding number of closed ``triangles (t, 3, 3)`` at ``points (p, 3)``.

    Sums signed solid angles (van Oosterom & Strackee); returns ``(p,) float``, an
    integer for points off the surface.
    """
    total = np.zeros(len(points))
    step = max(1, chunk // max(len(triangles), 1))
    for start in range(0, len(points), step):
        rel = triangles[None, :, :, :] - points[start : start + step, None, None, :]
        a, b, c = rel[:, :, 0], rel[:, :, 1], rel[:, :, 2]
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        numerator = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
        denominator = (
            la * lb * lc
            + np.einsum("ptk,ptk->pt", a, b) * lc
            + np.einsum("ptk,ptk->pt", a, c) * lb
            + np.einsum("ptk,ptk->pt", b, c) * la
        )
        total[start : start + step] = 2.0 * np.arctan2(numerator, denominator).sum(axis=1) / (4.0 * math.pi)
    return total


__all__ = ["MeshRepairWarning", "validate_mesh"]
