"""Grid refinement where the voxel arrangement cannot represent the solid.

A cell exists only where a voxel centre has its sign vector, so a region of the solid
(or of its complement) thinner than a voxel between crossing surfaces, such as the
corner two planes make where a cylinder passes close to their edge, may have no cell
at all. A point there takes the label of its voxel's cell
(:func:`~csgsynth.bsh.solid.classify_points`; a sign vector some cell elsewhere has,
as on a thin shell, takes that cell's label): no sampling can recover it. Planes
normal to an axis are exact (their voxel edges are knots, see
:func:`~csgsynth.bsh.arrangement.grid_for_box`); the losses are where curved or
oblique surfaces cross.

:func:`probe` draws seeded uniform points in the domain and labels them by the tree;
:func:`lost_points` finds those a labelling of the arrangement's cells gets wrong
(classified as the extracted solid will be); :func:`refined_knots` splits the voxels
holding most of them so that a part is centred on one, which creates its missing
cell; the voxels not split keep their edges. The knots are stored in the BSH file's
domain, so a reader rebuilds the same grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.cit import sign_matrix
from .arrangement import MIN_KNOT_GAP, Arrangement, Grid
from .solid import classify_points

# Seeded uniform points in the domain that measure the lost volume: enough for about
# LOST_INSIDE of them inside the solid (the solid's share of the domain is known from
# the voxels), so a loss of 0.5% is some 10 points (a loss of 1% shows 10 or fewer 1
# time in 100); no fewer than LOST_MIN_POINTS, no more than LOST_MAX_POINTS (a small
# solid in a large box).
LOST_INSIDE = 2048
LOST_MIN_POINTS = 1 << 12
LOST_MAX_POINTS = 1 << 15
LOST_SEED = 0
# Voxels (those holding the most mislabelled points) given a centred voxel per refinement.
REFINE_VOXELS = 8
# Float temporaries of the probe's sign matrix stay below this (bytes).
_PROBE_MEMORY = 1 << 26


@dataclass(frozen=True, eq=False)
class Probe:
    """Points labelled by the tree.

    Attributes
    ----------
    points : (n, 3) float
    signs : (n, k) bool
        Inside each of the tree's surfaces.
    truth : (n,) bool
        Inside the tree.
    """

    points: np.ndarray
    signs: np.ndarray
    truth: np.ndarray

    def fraction(self, lost: np.ndarray) -> float:
        """The lost points as a fraction of the points inside the tree (0 when none is)."""
        return float(np.count_nonzero(lost)) / max(int(np.count_nonzero(self.truth)), 1)


def probe_size(share: float) -> int:
    """Probe points for a solid filling ``share`` of the domain (see :data:`LOST_INSIDE`)."""
    wanted = LOST_INSIDE / max(float(share), LOST_INSIDE / LOST_MAX_POINTS)
    return int(np.clip(np.ceil(wanted), LOST_MIN_POINTS, LOST_MAX_POINTS))


def probe(labels, surfaces, box, dims: int = 3, n: int = LOST_MIN_POINTS, seed: int = LOST_SEED) -> Probe:
    """``n`` uniform points in ``box`` (z = box's in 2D), seeded, labelled by the tree.

    Parameters
    ----------
    labels : callable
        ``(k, n) bool -> (n,) bool``: the tree's label of points from their sign rows
        on ``surfaces`` (e.g. ``csg.evaluate.SignEvaluator(tree, surfaces)``).
    surfaces : sequence of Surface, length k
        The tree's distinct surfaces (``csg.evaluate.surfaces``).
    box : (2, 3) float
    dims : int
    n, seed : int
    """
    box = np.asarray(box, dtype=float)
    points = np.random.default_rng(seed).uniform(box[0], box[1], size=(int(n), 3))
    if dims == 2:
        points[:, 2] = 0.0
    signs = sign_matrix(surfaces, points, max_memory=_PROBE_MEMORY)
    return Probe(points, signs, np.asarray(labels(np.ascontiguousarray(signs.T)), dtype=bool))


def lost_points(arr: Arrangement, labels: np.ndarray, columns, sample: Probe) -> np.ndarray:
    """``(n,) bool``: the probe points that the cell labels ``labels`` get wrong.

    ``arr`` is the arrangement of the tree's surfaces ``columns`` (indices into the
    surfaces the probe was made with).
    """
    signs = sample.signs[:, np.asarray(columns, dtype=np.int64)]
    return classify_points(arr, labels, sample.points, signs=signs) != sample.truth


def refined_knots(grid: Grid, surfaces, points: np.ndarray, signs: np.ndarray, voxels: int = REFINE_VOXELS):
    """The grid's knots plus those that split voxels so a part is centred on lost points.

    Parameters
    ----------
    grid : Grid
    surfaces : sequence of Surface, length k
        The tree's surfaces (those the probe was made with: a lost point may differ
        from its voxel's centre only on a surface the arrangement dropped).
    points : (n, 3) float
        Lost points (:func:`lost_points`).
    signs : (n, k) bool
        Their signs on ``surfaces``.
    voxels : int
        The voxels holding most lost points (ties: the lower index) each get one
        point, the one nearest the mean of their lost points, as a voxel centre.

    Returns
    -------
    tuple of three tuples of float
        Sorted knots per axis. A point's voxel is split only along the axes where the
        point's coordinate is needed to keep its sign vector (:func:`_needed_axes`;
        elsewhere the voxel's centre coordinate will do), by :func:`_split_knots`; both
        edges of the split voxel become knots, so every other edge stays where it was
        (up to rounding: the grid refills the gaps between knots evenly). A voxel
        layer already split for another point is left alone.
    """
    knots = [set(axis) for axis in grid.knots]
    voxel = grid.voxel_of(points)
    held = voxel >= 0
    values, counts = np.unique(voxel[held], return_counts=True)
    # A hair over the grid's own minimum gap, so rounding cannot make it skip a knot.
    gap = MIN_KNOT_GAP * grid.spacing * (1 + 1e-6)
    split: list[set] = [set(), set(), set()]
    for v in values[np.lexsort((values, -counts))][: int(voxels)]:
        rows = np.nonzero(voxel == v)[0]
        own = points[rows]
        pick = rows[int(np.argmin(np.linalg.norm(own - own.mean(axis=0), axis=1)))]
        point = points[pick]
        ijk = grid.ijk([v])[0]
        centre = grid.centers(np.array([v]))[0]
        for a in _needed_axes(surfaces, point, signs[pick], centre, grid.dims):
            if ijk[a] in split[a]:
                continue
            lo, hi = float(grid.edges[a][ijk[a]]), float(grid.edges[a][ijk[a] + 1])
            inner = _split_knots(float(point[a]), lo, hi, gap)
            if inner:
                knots[a].update([lo, hi, *inner])
                split[a].add(ijk[a])
    return tuple(tuple(sorted(axis)) for axis in knots)


def _needed_axes(surfaces, point: np.ndarray, signs: np.ndarray, centre: np.ndarray, dims: int) -> list[int]:
    """Axes along which a voxel centre must take ``point``'s coordinate to keep its signs.

    Greedy, axis by axis: an axis is dropped when the point with that coordinate (and
    those dropped before) moved to ``centre``'s keeps the sign vector ``signs``.
    """
    need = list(range(dims))
    for a in range(dims):
        trial = [b for b in need if b != a]
        moved = centre.copy()
        moved[trial] = point[trial]
        if np.array_equal(sign_matrix(surfaces, moved[None])[0], signs):
            need = trial
    return need


def _split_knots(x: float, lo: float, hi: float, gap: float) -> list[float]:
    """Inner knots splitting the edge interval ``lo .. hi`` so a part is centred on ``x``.

    Every part is at least ``gap`` long (shorter knots would be skipped by the grid):
    one knot mirroring an end about ``x`` (the part next to that end is centred on
    it), or two knots ``gap / 2`` either side of ``x``; of those that fit, the one
    whose part centre is nearest ``x`` (a mirrored knot is clamped to fit). Empty when
    the interval is shorter than ``2 * gap``.
    """
    if hi - lo < 2 * gap:
        return []
    options = []
    for end in (lo, hi):
        knot = float(np.clip(2 * x - end, lo + gap, hi - gap))
        options.append((abs((end + knot) / 2 - x), 1, [knot]))
    if x - gap / 2 - lo >= gap and hi - x - gap / 2 >= gap:
        options.append((0.0, 2, [x - gap / 2, x + gap / 2]))
    return min(options, key=lambda o: (o[0], o[1]))[2]


__all__ = [
    "LOST_INSIDE",
    "LOST_MIN_POINTS",
    "LOST_MAX_POINTS",
    "LOST_SEED",
    "REFINE_VOXELS",
    "Probe",
    "probe_size",
    "probe",
    "lost_points",
    "refined_knots",
]
