"""Canonical intersection terms (InverseCSG 4.2).

Volume samples are grouped by their sign vector over all surfaces; each distinct sign
vector is one CIT, represented by one of its samples and labelled by the majority of
its samples' labels. A CIT whose samples disagree is *impure*: a sign of a missing
surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..csg.surfaces import Plane
from ..errors import InputError


@dataclass(frozen=True, eq=False)
class Cits:
    """CITs of a set of volume samples.

    Attributes
    ----------
    points : (m, 3) float
        Representative sample of each CIT (the one closest to the CIT's sample mean).
    signs : (m, k) bool
        Sign vector (inside each surface's halfspace) of each CIT.
    labels : (m,) bool
        Majority label; ties count as inside.
    counts : (m,) int
        Samples per CIT.
    impurity : (m,) float
        Fraction of samples disagreeing with the label.
    sample_cit : (n,) int
        CIT index of every input sample.
    """

    points: np.ndarray
    signs: np.ndarray
    labels: np.ndarray
    counts: np.ndarray
    impurity: np.ndarray
    sample_cit: np.ndarray


def sign_matrix(surfaces, points, *, max_memory: int | None = None) -> np.ndarray:
    """``(n, k) bool``: ``points`` inside each surface's halfspace (``f <= 0``).

    Planes are tested all at once as one matrix product; with ``max_memory`` (bytes)
    rows are processed in chunks whose float temporaries stay within that budget
    (only the bool result is ``n * k`` bytes).
    """
    surfaces = list(surfaces)
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {pts.shape}")
    k = len(surfaces)
    out = np.empty((len(pts), k), dtype=bool)
    planes = [i for i, s in enumerate(surfaces) if isinstance(s, Plane)]
    others = [i for i, s in enumerate(surfaces) if not isinstance(s, Plane)]
    normals = np.array([surfaces[i].normal for i in planes]).reshape(-1, 3)
    offsets = np.array([surfaces[i].offset for i in planes])
    rows = len(pts) if max_memory is None else max(1024, int(max_memory) // (8 * (k + 8) * 4))
    for start in range(0, len(pts), max(rows, 1)):
        chunk = pts[start : start + rows]
        if planes:
            out[start : start + rows, planes] = chunk @ normals.T <= offsets
        for i in others:
            out[start : start + rows, i] = surfaces[i].f(chunk) <= 0.0
    return out


def sign_keys(signs: np.ndarray) -> np.ndarray:
    """``(n,)`` one sortable fixed-size byte key per row of an ``(n, k)`` bool matrix
    (rows equal iff keys equal; keys ordered like the packed bytes; k = 0 allowed)."""
    signs = np.asarray(signs, dtype=bool)
    packed = np.packbits(signs, axis=1) if signs.shape[1] else np.zeros((len(signs), 1), np.uint8)
    return np.ascontiguousarray(packed).view(np.dtype((np.void, packed.shape[1]))).ravel()


def match_signs(table: np.ndarray, signs: np.ndarray) -> np.ndarray:
    """``(n,) int``: the row of ``table`` (distinct sign vectors, e.g. the CITs') equal
    to each row of ``signs``, or -1 where none is."""
    keys = sign_keys(table)
    wanted = sign_keys(signs)
    if not len(keys):
        return np.full(len(wanted), -1, dtype=np.int64)
    order = np.argsort(keys)
    at = np.clip(np.searchsorted(keys[order], wanted), 0, len(keys) - 1)
    return np.where(keys[order][at] == wanted, order[at], -1).astype(np.int64)


def group_signs(signs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group the rows of a sign matrix.

    Parameters
    ----------
    signs : (n, k) bool

    Returns
    -------
    first : (m,) int
        Index of the first row of each distinct sign vector, groups in byte order.
    inverse : (n,) int
        Group of every row.
    counts : (m,) int
        Rows per group.
    """
    _, first, inverse, counts = np.unique(sign_keys(signs), return_index=True, return_inverse=True, return_counts=True)
    return first, inverse.ravel(), counts


def cits_from_samples(surfaces, points, labels, signs: np.ndarray | None = None) -> Cits:
    """Group labelled volume samples into CITs.

    Parameters
    ----------
    surfaces : sequence of Surface, length k
    points : (n, 3) float
    labels : (n,) bool
        Inside/outside label of each sample.
    signs : (n, k) bool, optional
        Precomputed ``sign_matrix(surfaces, points)``.

    Returns
    -------
    Cits
        Ordered by the sign vectors' byte order, so the result is deterministic.
    """
    pts = np.asarray(points, dtype=float)
    lab = np.asarray(labels, dtype=bool)
    if signs is None:
        signs = sign_matrix(surfaces, pts)
    first, inverse, counts = group_signs(signs)
    m = len(first)
    positives = np.bincount(inverse, weights=lab.astype(float), minlength=m)
    cit_labels = positives * 2 >= counts
    agree = np.where(cit_labels, positives, counts - positives)
    impurity = 1.0 - agree / counts
    # Representative: the sample nearest its CIT's centroid, so it sits well inside the cell.
    centroid = np.zeros((m, 3))
    np.add.at(centroid, inverse, pts)
    centroid /= counts[:, None]
    dist = np.einsum("ij,ij->i", pts - centroid[inverse], pts - centroid[inverse])
    order = np.lexsort((dist, inverse))
    is_first = np.r_[True, inverse[order][1:] != inverse[order][:-1]]
    reps = order[is_first]
    return Cits(
        points=pts[reps],
        signs=signs[reps],
        labels=cit_labels,
        counts=counts.astype(int),
        impurity=impurity,
        sample_cit=inverse.astype(int),
    )





@dataclass(frozen=True, eq=False)
class VolumeSamples:
    """Labelled samples of the CIT domain.

    Attributes
    ----------
    points : (n, 3) float
    labels : (n,) bool
        Inside the mesh.
    uniform : (n,) bool
        True for the stratified samples of the box (volume-proportional), False for
        the near-surface samples added so thin features get CITs.
    bbox : (2, 3) float
        The sampled box.
    """

    points: np.ndarray
    labels: np.ndarray
    uniform: np.ndarray
    bbox: np.ndarray


def sampling_box(mesh, margin: float) -> np.ndarray:
    """``(2, 3)`` the mesh's bounding box enlarged by ``margin`` times its diagonal."""
    bounds = np.asarray(mesh.bounds, dtype=float)
    pad = float(margin) * float(np.linalg.norm(bounds[1] - bounds[0]))
    return np.array([bounds[0] - pad, bounds[1] + pad])


def stratified_box_samples(bbox, cell: float, rng: np.random.Generator, max_points: int) -> np.ndarray:
    """One uniform sample in each cubic cell of a grid over ``bbox``.

    Parameters
    ----------
    bbox : (2, 3) float
    cell : float
        Cell edge length; grown if the grid would exceed ``max_points``.
    rng : numpy.random.Generator
    max_points : int

    Returns
    -------
    points : (n, 3) float
        Stratified (jittered-grid) samples, in grid order.
    """
    box = np.asarray(bbox, dtype=float)
    extent = np.maximum(box[1] - box[0], 1e-12)
    cell = float(cell)
    while True:
        shape = np.maximum(np.ceil(extent / cell).astype(int), 1)
        if int(np.prod(shape)) <= max_points:
            break
        cell *= (np.prod(shape) / max_points) ** (1.0 / 3.0) * 1.01
    step = extent / shape
    grid = np.stack(np.meshgrid(*(np.arange(s) for s in shape), indexing="ij"), axis=-1).reshape(-1, 3)
    return box[0] + (grid + rng.random(grid.shape)) * step


def near_surface_samples(mesh, count: int, jitter: tuple[float, float], rng: np.random.Generator) -> np.ndarray:
    """Surface samples pushed off the surface along the face normal, both ways.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    count : int
        Surface samples (area-uniform); the result has ``2 * count`` points.
    jitter : (float, float)
        Smallest and largest offset (length units); each offset is uniform in between.
    rng : numpy.random.Generator

    Returns
    -------
    points : (2 * count, 3) float
        First the points offset inward (against the normal), then outward.
    """
    import trimesh.sample

    if count <= 0:
        return np.zeros((0, 3))
    seed = int(rng.integers(2**63 - 1))
    points, faces = trimesh.sample.sample_surface(mesh, int(count), seed=seed)
    normals = np.asarray(mesh.face_normals)[faces]
    lo, hi = float(jitter[0]), float(jitter[1])
    offsets = lo + (hi - lo) * rng.random((2, len(points)))
    inward = points - normals * offsets[0][:, None]
    outward = points + normals * offsets[1][:, None]
    return np.concatenate([inward, outward])


def volume_samples(
    mesh,
    labeler,
    *,
    margin: float,
    cell: float,
    surface_spacing: float,
    jitter: tuple[float, float],
    max_points: int,
    seed: int,
) -> VolumeSamples:
    """Stratified box samples plus near-surface samples, labelled by ``labeler``.

    Lengths (``cell``, ``surface_spacing``, ``jitter``) are fractions of the mesh's
    bounding-box diagonal, so the sample count does not depend on the model's units.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    labeler : callable ``(points (n, 3)) -> (n,) bool``
        Inside test of the target shape (e.g. ``label_points`` bound to the mesh).
    margin : float
        Box enlargement, fraction of the diagonal.
    cell : float
        Stratification cell edge, fraction of the diagonal.
    surface_spacing : float
        Mean spacing of the near-surface samples, fraction of the diagonal.
    jitter : (float, float)
        Range of the normal offsets of near-surface samples, fraction of the diagonal.
    max_points : int
        Upper bound on the number of samples (a memory budget): the box gets at most
        half, the surface the rest.
    seed : int

    Returns
    -------
    VolumeSamples
    """
    rng = np.random.default_rng(seed)
    bbox = sampling_box(mesh, margin)
    diag = float(np.linalg.norm(np.ptp(np.asarray(mesh.bounds, float), axis=0)))
    box_points = stratified_box_samples(bbox, cell * diag, rng, max(max_points // 2, 1))
    wanted = int(np.ceil(float(mesh.area) / (surface_spacing * diag) ** 2))
    count = min(wanted, max((max_points - len(box_points)) // 2, 0))
    surf_points = near_surface_samples(mesh, count, (jitter[0] * diag, jitter[1] * diag), rng)
    # Near-surface samples pushed out of the box are dropped: the domain is the box.
    keep = np.all((surf_points >= bbox[0]) & (surf_points <= bbox[1]), axis=1)
    points = np.concatenate([box_points, surf_points[keep]])
    uniform = np.zeros(len(points), dtype=bool)
    uniform[: len(box_points)] = True
    labels = np.asarray(labeler(points), dtype=bool)
    return VolumeSamples(points=points, labels=labels, uniform=uniform, bbox=bbox)


def unseen_cell_samples(
    surfaces,
    signs: np.ndarray,
    bbox,
    *,
    count: int,
    rounds: int,
    min_share: float,
    seed,
    max_memory: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Uniform samples of the box in cells (sign vectors) that ``signs`` has not got.

    The arrangement of many surfaces has cells smaller than the sampling's resolution;
    a cell no sample reached is in no CIT, so no tree is asked to classify it (and
    Algorithm 1 leaves it out). Each round draws ``count`` uniform points, computes
    their sign vectors only (no inside test) and keeps those in cells not seen yet;
    rounds stop once a round's new-cell share (an estimate of the unsampled volume
    fraction) is below ``min_share``, or after ``rounds``.

    Parameters
    ----------
    surfaces : sequence of Surface, length k
    signs : (n, k) bool
        Sign vectors already sampled.
    bbox : (2, 3) float
    count, rounds : int
    min_share : float
    seed : int or sequence of int
        Seeds ``numpy.random.default_rng``.
    max_memory : int, optional
        As in :func:`sign_matrix`.

    Returns
    -------
    points : (p, 3) float
    signs : (p, k) bool
        The new samples and their sign vectors, in the order drawn.
    """
    surfaces = list(surfaces)
    box = np.asarray(bbox, dtype=float)
    rng = np.random.default_rng(seed)
    k = len(surfaces)
    signs = np.asarray(signs, dtype=bool).reshape(-1, k)
    table = signs[group_signs(signs)[0]]
    found_points, found_signs = [np.zeros((0, 3))], [np.zeros((0, k), dtype=bool)]
    for _ in range(max(int(rounds), 0)):
        if count <= 0:
            break
        pts = box[0] + rng.random((int(count), 3)) * (box[1] - box[0])
        s = sign_matrix(surfaces, pts, max_memory=max_memory)
        new = match_signs(table, s) < 0  # -1 for every row when the table is empty
        if new.any():
            found_points.append(pts[new])
            found_signs.append(s[new])
            both = np.concatenate([table, s[new]])
            table = both[group_signs(both)[0]]
        if new.mean() < min_share:
            break
    return np.concatenate(found_points), np.concatenate(found_signs)


def impure_volume_fraction(cits: Cits, uniform: np.ndarray, threshold: float = 0.0) -> float:
    """Fraction of the box volume in impure CITs, measured with the uniform samples.

    Parameters
    ----------
    cits : Cits
    uniform : (n,) bool
        Which of the samples behind ``cits`` are volume-uniform.
    threshold : float
        A CIT counts as impure when its impurity exceeds this.
    """
    uniform = np.asarray(uniform, dtype=bool)
    total = int(uniform.sum())
    if total == 0:
        return 0.0
    impure = cits.impurity > threshold
    return float(np.count_nonzero(impure[cits.sample_cit[uniform]]) / total)


__all__ = [
    "Cits",
    "VolumeSamples",
    "sign_matrix",
    "group_signs",
    "sign_keys",
    "cits_from_samples",
    "sampling_box",
    "stratified_box_samples",
    "near_surface_samples",
    "volume_samples",
    "unseen_cell_samples",
    "impure_volume_fraction",
]
