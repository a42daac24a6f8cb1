"""Seeded efficient RANSAC (Schnabel et al. 2007) for five primitive kinds.

One run repeats: draw a batch of seeds among the remaining samples, complete each to a
minimal set from the seed's grid cell at a random level of a cell hierarchy (local
sampling, so small primitives are found among large ones), fit every kind
(:mod:`ransac_fit`), drop fits whose own minimal set fails the inlier test, estimate
each fit's score on a random subset of the remaining samples, and evaluate the best few
on all of them: the score is the size of the largest connected component of the
inliers (distance *and* normal test) in the sample proximity graph. The best candidate
is accepted if it has at least ``min_points`` samples; it is refitted by least squares
on that component, its inliers are removed and the loop goes on until several batches
in a row find nothing. InverseCSG (section 4.1.1) runs RANSAC several times at
different scales and pools the candidates for the selection step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .ransac_fit import FITS, MIN_HALF_ANGLE, MINIMAL_POINTS, refit, residuals, size_of
from .tolerances import KINDS, Tolerances

# Seeds per batch, candidates evaluated on all samples per batch, failed batches to stop.
_SEEDS = 32
_FINALISTS = 3
_PATIENCE = 6
# Remaining samples used to estimate a candidate's score.
_SUBSET = 2500
# Random draws per seed when completing its minimal set inside its cell.
_DRAWS = 16
# Samples used by the least-squares refit of an accepted candidate.
_REFIT_POINTS = 800
# Smallest major / minor radius of a torus.
_TORUS_ASPECT = 0.5
# Kinds in order of preference: the earlier kind wins a near-tie (1% per step). Mostly
# by number of parameters, but a cylinder before a sphere: a narrow band around a
# sphere's equator fits a short cylinder (a disc's rim) just as well, and in CAD
# models it is nearly always the cylinder.
COMPLEXITY = {"plane": 0, "cylinder": 1, "sphere": 2, "cone": 3, "torus": 4}
# Samples used to polish a round finalist before its connectivity test.
_POLISH_POINTS = 300
_POLISH_EVALUATIONS = 8


@dataclass(frozen=True)
class Candidate:
    """A primitive found by RANSAC.

    Attributes
    ----------
    kind : str
    params : (p,) float
        Parameter row (see :mod:`ransac_fit`).
    inliers : (k,) int
        Indices of the samples it explained when it was accepted.
    run : int
        The RANSAC run that found it.
    """

    kind: str
    params: np.ndarray
    inliers: np.ndarray
    run: int


@dataclass(frozen=True)
class SampleGraph:
    """Proximity graph of surface samples: pairs closer than the connection radius.

    Attributes
    ----------
    adjacency : (n, n) scipy.sparse.csr_matrix of int8
        Symmetric.
    """

    adjacency: csr_matrix

    @classmethod
    def build(cls, points: np.ndarray, radius: float) -> "SampleGraph":
        """The graph of ``points`` (n, 3) joining pairs within ``radius``."""
        pairs = cKDTree(points).query_pairs(radius, output_type="ndarray").reshape(-1, 2)
        n = points.shape[0]
        rows = np.concatenate([pairs[:, 0], pairs[:, 1]])
        cols = np.concatenate([pairs[:, 1], pairs[:, 0]])
        adj = csr_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(n, n))
        return cls(adj)

    def largest_component(self, members: np.ndarray) -> np.ndarray:
        """The largest connected subset of the samples ``members`` ((k,) int, sorted).

        Returns
        -------
        component : (c,) int
            Sample indices, sorted.
        """
        idx = np.asarray(members, dtype=np.int64)
        if idx.size <= 1:
            return idx
        sub = self.adjacency[idx][:, idx]
        _, labels = connected_components(sub, directed=False)
        counts = np.bincount(labels)
        return idx[labels == int(np.argmax(counts))]


def inlier_mask(kind: str, params: np.ndarray, points: np.ndarray, normals: np.ndarray,
                allowance: np.ndarray, *, diag: float, tolerances: Tolerances) -> np.ndarray:
    """``(B, m) bool``: samples within distance and normal tolerance of each candidate.

    Round kinds get the tessellation allowance of each sample's facet: ``allowance``
    more normal deviation and the sagitta ``radius * (1 - cos allowance)`` more
    distance (see :mod:`tolerances`).

    Parameters
    ----------
    kind : str
    params : (B, p) float
    points, normals : (m, 3) float
    allowance : (m,) float
        Radians per sample (``sampling.facet_allowance`` of its facet).
    """
    dist, cos, radius = residuals(kind, params, points, normals)
    if kind == "plane":
        limit = tolerances.distance(kind, diag)
        return (dist <= limit) & (cos >= math.cos(tolerances.angle(kind)))
    limit = tolerances.distance(kind, diag, size_of(kind, params, radius)) + radius * (1.0 - np.cos(allowance))
    return (dist <= limit) & (cos >= np.cos(tolerances.angle(kind) + allowance))


def _plausible(kind: str, params: np.ndarray, diag: float, tolerances: Tolerances) -> np.ndarray:
    """``(B,) bool``: radii within ``max_radius`` (a huge sphere or cylinder is a plane),
    cones no narrower than ``MIN_HALF_ANGLE`` (a narrower one is a cylinder)."""
    limit = tolerances.max_radius * diag
    if kind == "plane":
        return np.ones(params.shape[0], dtype=bool)
    if kind == "sphere":
        radius = params[:, 3]
    elif kind == "cylinder":
        radius = params[:, 6]
    elif kind == "torus":
        radius = params[:, 6] + params[:, 7]
        # A torus whose major radius is small next to its minor one is a sphere.
        ok_shape = params[:, 6] >= _TORUS_ASPECT * params[:, 7]
    else:
        radius = np.zeros(params.shape[0])
    ok = np.all(np.isfinite(params), axis=1) & (radius <= limit)
    if kind == "torus":
        ok &= ok_shape
    if kind == "cone":
        ok &= params[:, 6] >= MIN_HALF_ANGLE  # refits of tessellated cylinders drift towards 0
    if kind in ("sphere", "cylinder", "torus", "cone"):
        ok &= np.linalg.norm(params[:, :3], axis=1) < 10 * limit
    return ok


class _CellIndex:
    """Samples grouped by grid cell at several levels (Schnabel's octree, flattened)."""

    def __init__(self, points: np.ndarray, sizes: list[float], rng: np.random.Generator):
        self.levels = []
        lo = points.min(axis=0)
        for size in sizes:
            shift = rng.random(3) * size
            keys = np.floor((points - lo + shift) / size).astype(np.int64)
            keys -= keys.min(axis=0)
            dims = keys.max(axis=0) + 1
            flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
            order = np.argsort(flat, kind="stable")
            sorted_keys = flat[order]
            starts = np.searchsorted(sorted_keys, sorted_keys, side="left")
            ends = np.searchsorted(sorted_keys, sorted_keys, side="right")
            start_of = np.empty_like(starts)
            count_of = np.empty_like(starts)
            start_of[order] = starts
            count_of[order] = ends - starts
            self.levels.append((order, start_of, count_of))

    def minimal_sets(self, seeds: np.ndarray, remaining: np.ndarray, rng: np.random.Generator, size: int):
        """``(B, size)`` sample indices: each seed and ``size - 1`` remaining cell mates
        at a random level; rows that cannot be completed are dropped."""
        level = rng.integers(0, len(self.levels), size=seeds.size)
        out = np.full((seeds.size, size), -1, dtype=np.int64)
        out[:, 0] = seeds
        for lv, (order, start_of, count_of) in enumerate(self.levels):
            rows = np.flatnonzero(level == lv)
            if rows.size == 0:
                continue
            s = seeds[rows]
            draws = start_of[s][:, None] + (rng.random((rows.size, _DRAWS)) * count_of[s][:, None]).astype(np.int64)
            mates = order[draws]
            ok = remaining[mates] & (mates != s[:, None])
            # Drop repeated draws so that a minimal set has distinct samples.
            srt = np.sort(np.where(ok, mates, -1 - np.arange(_DRAWS)[None, :]), axis=1)
            dup = np.zeros_like(ok)
            dup[:, 1:] = srt[:, 1:] == srt[:, :-1]
            uniq = np.where(dup, -1, srt)
            uniq = np.where(uniq >= 0, uniq, -1)
            ranks = np.argsort(uniq < 0, axis=1, kind="stable")
            picked = np.take_along_axis(uniq, ranks, axis=1)[:, : size - 1]
            out[rows, 1:] = picked
        return out[np.all(out >= 0, axis=1)]


def ransac(points: np.ndarray, normals: np.ndarray, allowance: np.ndarray, *, diag: float, tolerances: Tolerances,
           graph: SampleGraph, seed, scale: float, run: int = 0, kinds=KINDS,
           deadline: float | None = None) -> list[Candidate]:
    """One efficient-RANSAC run on surface samples.

    Parameters
    ----------
    points, normals : (n, 3) float
        Surface samples and unit normals.
    allowance : (n,) float
        Tessellation allowance of each sample, radians (see ``inlier_mask``).
    diag : float
        Bounding-box diagonal (tolerances are relative to it).
    tolerances : Tolerances
    graph : SampleGraph
        Proximity graph of ``points`` for the connectivity test.
    seed : int or numpy.random.Generator
    scale : float
        Largest local-sampling cell / diagonal; levels halve down to a few spacings.
    run : int
        Stored in the candidates.
    kinds : sequence of str
    deadline : float, optional
        ``time.time()`` after which the run stops once it has found a candidate (noisy
        input can keep a run going for minutes: 160 at 2% noise, 250 s).

    Returns
    -------
    candidates : list of Candidate
        In order of acceptance.
    """
    rng = np.random.default_rng(seed)
    n = points.shape[0]
    remaining = np.ones(n, dtype=bool)
    sizes = [scale * diag]
    while sizes[-1] / 2 > 4 * tolerances.spacing * diag:
        sizes.append(sizes[-1] / 2)
    cells = _CellIndex(points, sizes, rng)
    set_size = max(MINIMAL_POINTS[k] for k in kinds)
    found: list[Candidate] = []
    noise = tolerances.noise
    fails = 0
    while fails < _PATIENCE:
        if deadline is not None and found and time.time() >= deadline:
            break
        rem_idx = np.flatnonzero(remaining)
        if rem_idx.size < tolerances.min_points:
            break
        seeds = rem_idx[rng.integers(0, rem_idx.size, size=_SEEDS)]
        sets = cells.minimal_sets(seeds, remaining, rng, set_size)
        if sets.shape[0] == 0:
            fails += 1
            continue
        subset = rem_idx if rem_idx.size <= _SUBSET else rem_idx[rng.integers(0, rem_idx.size, size=_SUBSET)]
        finalists = []  # (estimated score, kind, params row)
        for kind in kinds:
            k = MINIMAL_POINTS[kind]
            params, valid = FITS[kind](points[sets[:, :k]], normals[sets[:, :k]])
            valid &= _plausible(kind, params, diag, tolerances)
            if not np.any(valid):
                continue
            params = params[valid]
            own = sets[valid][:, :k]
            flat = own.reshape(-1)
            mask = inlier_mask(kind, params, points[flat], normals[flat], allowance[flat],
                               diag=diag, tolerances=tolerances)
            b = np.arange(params.shape[0])
            consistent = mask.reshape(params.shape[0], params.shape[0], k)[b, b].all(axis=1)
            params = params[consistent]
            if params.shape[0] == 0:
                continue
            counts = inlier_mask(kind, params, points[subset], normals[subset], allowance[subset],
                                 diag=diag, tolerances=tolerances).sum(axis=1)
            for i in np.argsort(-counts, kind="stable")[:_FINALISTS]:
                finalists.append((int(counts[i]), kind, params[i]))
        finalists.sort(key=lambda item: -item[0])
        full = []  # (inliers among the remaining samples, kind, row)
        for estimate, kind, row in finalists[:_FINALISTS]:
            if estimate < 0.5 * finalists[0][0]:
                break
            members = _inliers(kind, row, points, normals, allowance, rem_idx, diag, tolerances)
            if kind != "plane" and members.size >= tolerances.min_points:
                # Minimal fits of round kinds from faceted input are rough: refine first.
                polished = refit(kind, row, points[members], normals[members], max_points=_POLISH_POINTS,
                                 evaluations=_POLISH_EVALUATIONS)
                if _plausible(kind, polished[None], diag, tolerances)[0]:
                    more = _inliers(kind, polished, points, normals, allowance, rem_idx, diag, tolerances)
                    if more.size > members.size:
                        members, row = more, polished
            full.append((members, kind, row))
        full.sort(key=lambda item: -item[0].size)
        best = None
        for members, kind, row in full:
            if best is not None and _merit(kind, members.size, noise) <= _merit(best[0], best[2].size, noise):
                continue  # a component is never larger than its inlier set
            if members.size < tolerances.min_points:
                break
            component = graph.largest_component(members)
            if best is None or _merit(kind, component.size, noise) > _merit(best[0], best[2].size, noise):
                best = (kind, row, component)
        if best is None or best[2].size < tolerances.min_points:
            fails += 1
            continue
        kind, row, component = best
        refitted = refit(kind, row, points[component], normals[component], max_points=_REFIT_POINTS,
                         evaluations=30)
        if _plausible(kind, refitted[None], diag, tolerances)[0]:
            again = graph.largest_component(_inliers(kind, refitted, points, normals, allowance, rem_idx, diag, tolerances))
            if again.size >= component.size:
                row, component = refitted, again
        remaining[component] = False
        found.append(Candidate(kind, row, component, run))
        fails = 0
    return found


def _merit(kind: str, size: int, noise: float) -> float:
    """Component size, less 1% per complexity step (plus 10x the noise level: under
    noise a kind with more parameters fits more of it, an information-criterion
    argument)."""
    return size * (1.0 - min(0.01 + 10.0 * noise, 0.2) * COMPLEXITY[kind])


def _inliers(kind, row, points, normals, allowance, rem_idx, diag, tolerances):
    """Remaining samples within tolerance of one candidate, ``(k,) int``."""
    mask = inlier_mask(kind, row[None], points[rem_idx], normals[rem_idx], allowance[rem_idx],
                       diag=diag, tolerances=tolerances)[0]
    return rem_idx[mask]


__all__ = ["Candidate", "SampleGraph", "ransac", "inlier_mask"]
