"""Canonical intersection terms (InverseCSG 4.2).

Volume samples are grouped by their sign vector over all surfaces; each distinct sign
vector is one CIT, represented by one of its samples and labelled by the majority of
its samples' labels. A CIT whose samples disagree is *impure*: a sign of a missing
surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..csg.surfaces import evaluate_surfaces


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


def sign_matrix(surfaces, points) -> np.ndarray:
    """``(n, k) bool``: ``points`` inside each surface's halfspace (``f <= 0``)."""
    return evaluate_surfaces(list(surfaces), points) <= 0.0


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
    packed = np.packbits(signs, axis=1) if signs.shape[1] else np.zeros((len(pts), 1), np.uint8)
    keys = np.ascontiguousarray(packed).view(np.dtype((np.void, packed.shape[1]))).ravel()
    _, first, inverse, counts = np.unique(keys, return_index=True, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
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


__all__ = ["Cits", "sign_matrix", "cits_from_samples"]
