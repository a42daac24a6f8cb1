"""HAC segmentation of the positive CITs (InverseCSG section 6, Algorithm 3).

Theorem 6.1 lets synthesis cover any partition of P+ segment by segment; the paper
found hierarchical agglomerative clustering the best partition method. We cluster
the positive CITs by the **Hamming distance of their sign vectors**, average linkage:
the number of surfaces separating two CITs. It is what the paper's argument ("points
of the same CSG subtree are similar") asks for in the problem's own terms: CITs
inside one primitive differ only in the few surfaces that cut through it, while two
pieces that are close in space but separated by a thin wall or slot differ in the
wall's surfaces; and it needs no length scale. Euclidean distance between the
representatives is available as ``distance="euclidean"``.

The size cap is applied on the dendrogram: a cluster with more than ``max_size``
CITs is replaced by its two children, recursively, so every segment is a dendrogram
cluster of at most ``max_size`` positive CITs. Everything is deterministic:
scipy's linkage on a fixed input order, and children visited in dendrogram order.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import linkage
from scipy.spatial.distance import pdist

from ..errors import InputError

# Above this many positives the condensed distance matrix (8 p^2 / 2 bytes) is built
# per spatial block instead of at once.
MAX_HAC_POINTS = 2000


def _hac_segments(features: np.ndarray, metric: str, max_size: int) -> np.ndarray:
    """Segment ids of rows of ``features``: dendrogram clusters of <= ``max_size``."""
    p = len(features)
    if p <= max_size:
        return np.zeros(p, dtype=int)
    tree = linkage(pdist(features, metric=metric), method="average")
    sizes = np.r_[np.ones(p, dtype=int), tree[:, 3].astype(int)]
    members: list[np.ndarray] = []
    stack = [2 * p - 2]
    while stack:
        node = stack.pop()
        if sizes[node] <= max_size:
            members.append(node)
            continue
        left, right = (int(x) for x in tree[node - p, :2])
        stack.extend((right, left))  # left is popped first: dendrogram order
    out = np.empty(p, dtype=int)
    for seg, node in enumerate(members):
        out[_leaves(tree, p, node)] = seg
    return out


def _leaves(tree: np.ndarray, p: int, node: int) -> list[int]:
    found, stack = [], [node]
    while stack:
        n = stack.pop()
        if n < p:
            found.append(n)
        else:
            stack.extend(int(x) for x in tree[n - p, :2])
    return found


def _spatial_blocks(points: np.ndarray, limit: int) -> list[np.ndarray]:
    """Split row indices by median cuts along the widest axis until blocks <= limit."""
    blocks, stack = [], [np.arange(len(points))]
    while stack:
        rows = stack.pop()
        if len(rows) <= limit:
            blocks.append(rows)
            continue
        axis = int(np.argmax(np.ptp(points[rows], axis=0)))
        order = rows[np.argsort(points[rows, axis], kind="stable")]
        half = len(order) // 2
        stack.extend((np.sort(order[half:]), np.sort(order[:half])))
    return blocks


def segment_positive_cits(problem_or_arrays, *, max_size: int = 24, seed: int = 0, distance: str = "hamming") -> np.ndarray:
    """HAC segment of every positive CIT; -1 for negatives.

    Parameters
    ----------
    problem_or_arrays : Problem or (points (m, 3), signs (m, k), labels (m,))
    max_size : int
        Most positive CITs per segment.
    seed : int
        Accepted for the front end's uniform signature; the clustering is
        deterministic and does not use randomness.
    distance : {"hamming", "euclidean"}
        Sign-vector Hamming distance (default) or distance between representatives.

    Returns
    -------
    segments : (m,) int
        Segment ids ``0..s-1`` for positives, numbered in dendrogram order.
    """
    if isinstance(problem_or_arrays, tuple):
        points, signs, labels = problem_or_arrays
    else:
        points, signs, labels = problem_or_arrays.points, problem_or_arrays.signs, problem_or_arrays.labels
    if max_size < 1:
        raise InputError(f"max_size must be at least 1, got {max_size}")
    if distance not in ("hamming", "euclidean"):
        raise InputError(f"distance must be 'hamming' or 'euclidean', got {distance!r}")
    points = np.asarray(points, dtype=float)
    signs = np.asarray(signs, dtype=bool)
    positive = np.flatnonzero(np.asarray(labels, dtype=bool))
    segments = -np.ones(len(points), dtype=int)
    next_id = 0
    for block in _spatial_blocks(points[positive], MAX_HAC_POINTS):
        rows = positive[block]
        features = signs[rows] if distance == "hamming" else points[rows]
        local = _hac_segments(features, distance, max_size)
        segments[rows] = local + next_id
        next_id += int(local.max()) + 1 if len(local) else 0
    return segments


__all__ = ["segment_positive_cits", "MAX_HAC_POINTS"]
