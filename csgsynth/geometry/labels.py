"""Robust inside/outside labels of points with respect to a closed triangle mesh.

Two exact routes, combined:

- **rays** (embree through trimesh/embreex): from every point a ray is cast forward
  and one backward along a fixed direction; the parity of the hit counts is the
  label when both rays agree. It is fast (about 10x the winding number here) but a
  ray through an edge or a vertex can count a hit twice or not at all.
- **winding number** (Jacobson et al. 2013, libigl's ``fast_winding_number``),
  thresholded at 1/2: robust everywhere, slower. It labels every point whose two
  rays disagree, and every point when embree is missing.

trimesh's own ``contains`` re-casts disagreeing rays in an unseeded random
direction; this module stays deterministic. Points are processed in chunks so peak
memory is bounded whatever their number.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

# Points per libigl call: large enough to amortise its tree build, small enough that a
# chunk's temporaries stay a few megabytes.
LABEL_CHUNK = 100_000


def winding_numbers(mesh, points, *, chunk: int = LABEL_CHUNK) -> np.ndarray:
    """Generalized winding number of ``mesh`` at ``points``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Triangle mesh; closed and consistently oriented for a meaningful result.
    points : (n, 3) float
    chunk : int
        Points per call of the libigl kernel.

    Returns
    -------
    winding : (n,) float
        About 1 inside, 0 outside (2 inside a doubly covered region).
    """
    import igl

    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {pts.shape}")
    faces = np.ascontiguousarray(np.asarray(mesh.faces), dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise InputError(f"mesh must have triangle faces (F, 3), got {faces.shape}")
    vertices = np.ascontiguousarray(np.asarray(mesh.vertices), dtype=float)
    if len(pts) == 0:
        return np.zeros(0)
    step = max(int(chunk), 1)
    parts = [
        igl.fast_winding_number(vertices, faces, np.ascontiguousarray(pts[i : i + step]))
        for i in range(0, len(pts), step)
    ]
    return np.concatenate(parts)


# A direction with no simple relation to the axes, so rays seldom run along CAD edges.
RAY_DIRECTION = np.array([0.4395064455, 0.617598629942, 0.652231566745])


def ray_parity(mesh, points, *, chunk: int = LABEL_CHUNK) -> tuple[np.ndarray, np.ndarray]:
    """Ray-parity labels and where they are trustworthy.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    points : (n, 3) float

    Returns
    -------
    inside : (n,) bool
        Odd number of hits on the forward ray.
    agree : (n,) bool
        The forward and backward rays give the same parity.
    """
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    pts = np.asarray(points, dtype=float)
    intersector = RayMeshIntersector(mesh)
    inside = np.zeros(len(pts), dtype=bool)
    agree = np.ones(len(pts), dtype=bool)
    lo, hi = np.asarray(mesh.bounds, dtype=float)
    in_box = np.flatnonzero(np.all((pts >= lo) & (pts <= hi), axis=1))
    step = max(int(chunk), 1)
    for start in range(0, len(in_box), step):
        rows = in_box[start : start + step]
        m = len(rows)
        origins = np.concatenate([pts[rows], pts[rows]])
        directions = np.concatenate([np.tile(RAY_DIRECTION, (m, 1)), np.tile(-RAY_DIRECTION, (m, 1))])
        _, ray_index = intersector.intersects_id(origins, directions, multiple_hits=True)
        hits = np.bincount(ray_index, minlength=2 * m).reshape(2, m) % 2 == 1
        inside[rows] = hits[0]
        agree[rows] = hits[0] == hits[1]
    return inside, agree


def has_embree() -> bool:
    """True when trimesh can cast rays with embree (the ``embreex`` package)."""
    try:
        import embreex  # noqa: F401
    except ImportError:
        return False
    return True


def label_points(mesh, points, *, method: str = "auto", chunk: int = LABEL_CHUNK) -> np.ndarray:
    """Which ``points`` lie inside the closed ``mesh``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    points : (n, 3) float
    method : {"auto", "rays", "winding"}
        ``"rays"``: embree ray parity, the winding number where the two rays
        disagree; ``"winding"``: the winding number for every point; ``"auto"``:
        rays if embree is installed.
    chunk : int
        Points per kernel call (memory bound).

    Returns
    -------
    inside : (n,) bool
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {pts.shape}")
    if method not in ("auto", "rays", "winding"):
        raise InputError(f"label method must be 'auto', 'rays' or 'winding', got {method!r}")
    if method == "winding" or (method == "auto" and not has_embree()):
        return winding_numbers(mesh, pts, chunk=chunk) > 0.5
    inside, agree = ray_parity(mesh, pts, chunk=chunk)
    doubtful = np.flatnonzero(~agree)
    if len(doubtful):
        inside[doubtful] = winding_numbers(mesh, pts[doubtful], chunk=chunk) > 0.5
    return inside


__all__ = ["LABEL_CHUNK", "RAY_DIRECTION", "winding_numbers", "ray_parity", "has_embree", "label_points"]
