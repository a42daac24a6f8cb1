"""Sample generation (Du et al. 2021, 6.2, Figure 12): a CSG tree to a BSH.

1. Voxelize the tree's surfaces, label the cells by the tree, and keep the oriented
   halfspaces the target boundary lies on (the others, e.g. separating halfspaces,
   are dropped); the target is relabelled on the arrangement of those alone.
   A region of the solid (or of its complement) that no voxel centre falls in may
   have no cell, and then no extraction gets it right: seeded Monte Carlo points
   measure the volume the target gets wrong, and while it exceeds
   :data:`MAX_LOST_FRACTION` of the solid's volume the grid gets knots (voxel edges,
   recorded in the BSH file's domain) that split the voxels of the largest such
   regions so a part is centred in each (:mod:`~csgsynth.bsh.refine`). A tree under
   the threshold keeps the grid it had without the check.
2. Put one sample on every connected component of the target boundary on each
   halfspace, at the face farthest (along the boundary) from the component's rim: a
   discrete stand-in for the paper's geodesic centre that keeps the sample well
   inside its patch.
3. Extract; while the extracted boundary differs from the target, add a sample on
   the largest sample-free target patch the extraction misses (Proposition 6.1 and
   B.1: such a patch exists, so the loop ends).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.sparse import coo_array
from scipy.sparse.csgraph import dijkstra

from ..csg.evaluate import bounds as tree_bounds
from ..csg.evaluate import SignEvaluator
from ..csg.evaluate import surfaces as tree_surfaces
from ..errors import InputError
from .arrangement import DEFAULT_RESOLUTION, Arrangement, Grid, build_arrangement, grid_for_box, voxel_sign_rows
from .extract import Extraction, boundary_of, extract
from .format import BOUNDARY_TOLERANCE, Bsh, Sample
from .patches import PatchGraph, build_patches, components
from .refine import Probe, lost_points, probe, probe_size, refined_knots
from .solid import BshSolid, extract_bsh, locate_samples

# Margin added around the tree's bounds, as a fraction of its longest side.
BOX_MARGIN = 0.03
_CHUNK = 1 << 16
# Graph cuts spent adding one sample per iteration before adding one per missed patch.
DEFAULT_CUT_BUDGET = 400
# ... but no more than this many patch-cuts (graph cuts times patches: 400 cuts up to
# 10,000 patches, 66 on model 068's 60,000), and at least MIN_CUT_BUDGET cuts.
CUT_WORK = 4_000_000
MIN_CUT_BUDGET = 20
# After this many budgets, every sample-free target patch gets a sample at once.
DENSE_FACTOR = 4
# Generations at most: a rerun drops the halfspaces the previous one could not sample.
_ROUNDS = 3
# Faces tried per component or patch before giving up on placing its sample.
_TRIES = 8
# Lost volume (step 1), as a fraction of the solid's, above which the grid is refined:
# an IoU of 0.99 allows 1%, half of it is left to the extraction.
MAX_LOST_FRACTION = 0.005
# Refinements at most (each rebuilds the grid; one that does not lower the loss ends them).
REFINE_ROUNDS = 3


@dataclass(frozen=True, eq=False)
class Generation:
    """A BSH made from a tree, with the counts of the paper's Table 1.

    Attributes
    ----------
    bsh : Bsh
    solid : BshSolid
        The final extraction.
    target : (m,) bool
        The tree's labels of the BSH arrangement's cells.
    components : int
        Connected components of the target boundary on each halfspace (lower bound).
    patches : int
        Patches on the target boundary, junctions not counted (upper bound).
    reproduced : bool
        The extraction's boundary equals the target's.
    iterations : int
        Extractions run.
    violations : int
        Target boundary patches that break orientation (never reproducible; 0 for a
        tree whose halfspaces each bound it from one side).
    impure_voxels : int
        Voxels whose tree label differs from their cell's majority after dropping the
        halfspaces that do not bound the shape.
    lost_fraction : float or None
        Monte Carlo estimate of the volume the target gets wrong on the final grid, as a
        fraction of the solid's volume (None: not measured).
    refinements : int
        Times knots were added to the grid to lower it.
    """

    bsh: Bsh
    solid: BshSolid
    target: np.ndarray
    components: int
    patches: int
    reproduced: bool
    iterations: int
    violations: int
    impure_voxels: int
    lost_fraction: float | None = None
    refinements: int = 0


def _boundary_halfspaces(arr, labels: np.ndarray) -> list[tuple[int, int]]:
    """Oriented halfspaces ``(column, sense)`` the labelled cells' boundary lies on.

    A face between cells that differ on one surface names it; a face where several
    surfaces cross within one voxel adds one only if none of them is already named.
    """
    lo, hi = arr.face_cells
    on = labels[lo] != labels[hi]
    inner = np.where(labels[lo], lo, hi)[on]
    outer = np.where(labels[lo], hi, lo)[on]
    differ = arr.cell_signs[inner] != arr.cell_signs[outer]
    sense = np.where(arr.cell_signs[inner], 1, -1)
    single = differ.sum(axis=1) == 1
    chosen = {(int(c), int(sense[f, c])) for f, c in zip(*np.nonzero(differ & single[:, None]))}
    for f in np.nonzero(~single)[0]:
        cols = np.nonzero(differ[f])[0]
        if not any((int(c), int(sense[f, c])) in chosen for c in cols):
            chosen.add((int(cols[0]), int(sense[f, cols[0]])))
    return sorted(chosen)


def _owning_halfspaces(arr, labels: np.ndarray, column: np.ndarray, sense: np.ndarray) -> list[int]:
    """Oriented halfspaces that are the only candidate of some boundary face of ``labels``.

    These are the halfspaces with a component on the boundary (the owners of its
    patches, as :func:`~csgsynth.bsh.patches.build_patches` finds them); computed from
    the cells alone, without the patch graph.
    """
    lo, hi = arr.face_cells
    on = labels[lo] != labels[hi]
    inner = np.where(labels[lo], lo, hi)[on]
    outer = np.where(labels[lo], hi, lo)[on]
    pairs = np.unique(inner.astype(np.int64) * arr.n_cells + outer)
    inner, outer = pairs // arr.n_cells, pairs % arr.n_cells
    sa = arr.cell_signs[inner][:, column]
    sb = arr.cell_signs[outer][:, column]
    candidates = (sa != sb) & (sa == (sense > 0)[None, :])
    single = candidates.sum(axis=1) == 1
    return sorted(set(np.argmax(candidates[single], axis=1).tolist()))


def _on_boundary_faces(graph: PatchGraph, labels: np.ndarray) -> np.ndarray:
    """``(F,) int``: the boundary patch of every face for ``labels``, -1 off the boundary."""
    lo, hi = graph.arrangement.face_cells
    out = np.full(len(lo), -1, dtype=np.int64)
    lo_in = labels[lo] & ~labels[hi]
    hi_in = labels[hi] & ~labels[lo]
    out[lo_in] = graph.face_patch[lo_in, 0]
    out[hi_in] = graph.face_patch[hi_in, 1]
    return out


def _interior_order(graph: PatchGraph, group: np.ndarray) -> np.ndarray:
    """``(F,) float``: each grouped face's distance along the boundary to its group's rim.

    ``group`` gives every face a group id (-1 for faces outside any group). The rim of
    a group is its faces next to a face of another group or of none; a group without
    rim (a closed surface) measures from its face nearest its centroid, negated, so
    that face comes first.
    """
    arr = graph.arrangement
    n = len(group)
    e = graph.face_edges
    centers = arr.face_centers()
    in_group = group >= 0
    f, g = e[:, 0], e[:, 1]
    same = in_group[f] & (group[f] == group[g])
    rim = np.zeros(n, dtype=bool)
    cross = ~same
    rim[f[cross & in_group[f]]] = True
    rim[g[cross & in_group[g]]] = True
    length = np.linalg.norm(centers[f[same]] - centers[g[same]], axis=1)
    adj = coo_array((length, (f[same], g[same])), shape=(n, n)).tocsr()
    sources = np.nonzero(rim & in_group)[0]
    dist = np.full(n, np.inf)
    if len(sources):
        dist = dijkstra(adj, directed=False, indices=sources, min_only=True)
    for c in np.unique(group[in_group & ~np.isfinite(dist)]):
        rows = np.nonzero(group == c)[0]
        mid = centers[rows].mean(axis=0)
        dist[rows] = -np.linalg.norm(centers[rows] - mid, axis=1)
    dist[~in_group] = -np.inf
    return dist


def _grouped(group: np.ndarray):
    """A function from a group id to ``np.nonzero(group == id)[0]``, sorting ``group`` once."""
    order = np.argsort(group, kind="stable")
    ordered = group[order]

    def members(value) -> np.ndarray:
        lo, hi = np.searchsorted(ordered, [value, value + 1])
        return order[lo:hi]

    return members


class _Placer:
    """Sample points on faces, checked to land on the intended patch."""

    def __init__(self, graph: PatchGraph, box: np.ndarray, dims: int):
        self.graph = graph
        self.box = box
        self.dims = dims
        diag = float(np.linalg.norm(box[1, :dims] - box[0, :dims]))
        self.tol = 0.5 * BOUNDARY_TOLERANCE * diag

    def place(self, faces: np.ndarray, score: np.ndarray, patch_of_face: np.ndarray, halfspace: int):
        """The first face (by decreasing score) whose projected point maps back to its patch."""
        arr = self.graph.arrangement
        surface = arr.surfaces[self.graph.halfspace_column[halfspace]]
        for face in faces[np.argsort(-score[faces], kind="stable")][:_TRIES]:
            point = surface.project(arr.face_centers(np.array([face])))[0]
            if self.dims == 2:
                point[2] = 0.0
            if abs(float(surface.f(point[None])[0])) > self.tol:
                continue
            if np.any(point[: self.dims] < self.box[0, : self.dims]) or np.any(point[: self.dims] > self.box[1, : self.dims]):
                continue
            patch = int(locate_samples(self.graph, point[None], np.array([halfspace]))[0])
            if patch == patch_of_face[face]:
                return point, patch
        return None


def _target(arr: Arrangement, truth: np.ndarray) -> np.ndarray:
    """``(m,) bool``: the cells most of whose voxels the tree holds, border cells out."""
    votes = np.bincount(arr.voxel_cell, weights=truth, minlength=arr.n_cells)
    return (votes * 2 > arr.cell_voxels) & ~arr.cell_border


@dataclass(frozen=True, eq=False)
class _Setup:
    """A grid with the tree's signs and labels on it, and the arrangement of the
    halfspaces its boundary lies on (``arrangement`` is over ``columns`` of ``rows``)."""

    grid: Grid
    rows: np.ndarray
    truth: np.ndarray
    oriented: list
    columns: list
    arrangement: Arrangement


def _setup(labels: SignEvaluator, surfaces, box, resolution: int, dims: int, knots=None) -> _Setup:
    """Step 1 on the grid of ``box`` (with ``knots``, or on the axis-aligned planes).

    ``labels`` is the tree on the sign rows of ``surfaces``, its distinct surfaces: the
    voxel centres are labelled from the signs computed on the grid, not from points.
    """
    grid = grid_for_box(box, resolution, dims, surfaces, knots=knots)
    rows = voxel_sign_rows(surfaces, grid)
    truth = labels(rows, _CHUNK)
    full = build_arrangement(surfaces, grid, rows)
    full_labels = np.bincount(full.voxel_cell, weights=truth, minlength=full.n_cells) * 2 > full.cell_voxels
    oriented = _boundary_halfspaces(full, full_labels)
    columns = sorted({c for c, _ in oriented})
    arr = build_arrangement([surfaces[c] for c in columns], grid, rows[columns])
    return _Setup(grid, rows, truth, oriented, columns, arr)


def _lost(setup: _Setup, sample: Probe) -> np.ndarray:
    """``(n,) bool``: the probe points the target of ``setup`` gets wrong."""
    return lost_points(setup.arrangement, _target(setup.arrangement, setup.truth), setup.columns, sample)


def _generate(oriented, surfaces, grid, all_rows, truth, box, resolution, dims, beam_width, max_iterations,
              cut_budget, last, arrangement=None):
    """Samples for the oriented halfspaces ``oriented`` (``(column, sense)`` into ``surfaces``).

    ``arrangement``, when given, is that of the surfaces of ``oriented`` on ``grid``.
    Returns ``(Generation, oriented)``, or ``(None, sampled)`` when some halfspaces got
    no sample and ``last`` is false: ``sampled`` are those that did.
    """
    columns = sorted({c for c, _ in oriented})
    new_col = {c: i for i, c in enumerate(columns)}
    kept = [surfaces[c] for c in columns]
    arr = build_arrangement(kept, grid, all_rows[columns]) if arrangement is None else arrangement
    column = np.array([new_col[c] for c, _ in oriented], dtype=np.int64)
    sense = np.array([s for _, s in oriented], dtype=np.int64)
    target = _target(arr, truth)
    owning = _owning_halfspaces(arr, target, column, sense)
    if len(owning) < len(oriented) and not last:
        # A halfspace that owns no face of the target boundary has no component, so no
        # sample: drop it before building the patch graph (see step 2).
        return None, [oriented[h] for h in owning]
    graph = build_patches(arr, column, sense)
    impure = int(np.count_nonzero(truth != target[arr.voxel_cell]))
    target_b = boundary_of(graph, target)
    forbidden = graph.forbidden
    violations = int(np.count_nonzero(target[forbidden[:, 0]] & ~target[forbidden[:, 1]])) if len(forbidden) else 0

    placer = _Placer(graph, box, dims)
    face_patch = _on_boundary_faces(graph, target)
    member_patch, member_halfspace, _ = graph.membership()
    member_comp, _ = components(graph, target_b)
    points: list[np.ndarray] = []
    sample_patch: list[int] = []
    sample_hs: list[int] = []

    # 2. one sample per component, at its most interior owned face.
    owned_face = face_patch >= 0
    owned_face[owned_face] = graph.owner[face_patch[owned_face]] >= 0
    ids = np.full(graph.candidates.shape, -1, dtype=np.int64)
    ids[member_patch, member_halfspace] = np.arange(len(member_patch))
    face_comp = np.full(len(face_patch), -1, dtype=np.int64)
    face_comp[owned_face] = member_comp[ids[face_patch[owned_face], graph.owner[face_patch[owned_face]]]]
    depth = _interior_order(graph, face_comp)
    n_components = 0
    faces_of_comp = _grouped(face_comp)
    for c in np.unique(face_comp[face_comp >= 0]):
        faces = faces_of_comp(c)
        n_components += 1
        h = int(graph.owner[face_patch[faces[0]]])
        placed = placer.place(faces, depth, face_patch, h)
        if placed is not None:
            points.append(placed[0])
            sample_patch.append(placed[1])
            sample_hs.append(h)

    if cut_budget is not None:  # a cut costs about its graph's size: bound the work, not the count
        cut_budget = max(MIN_CUT_BUDGET, min(int(cut_budget), CUT_WORK // max(graph.n_patches, 1)))
    if len(set(sample_hs)) < graph.n_halfspaces and not last:
        # A halfspace none of whose components takes a sample (all of them junctions, or
        # too thin to place one) is dropped now, before any graph cut is spent on it.
        return None, [oriented[h] for h in sorted(set(sample_hs))]

    # 3. add samples on the largest missed sample-free patch until reproduced.
    patch_depth = _interior_order(graph, np.where(owned_face, face_patch, -1))
    limit = int(target_b.sum()) + 1 if max_iterations is None else int(max_iterations)
    iterations = 0
    tried: set[int] = set()
    faces_of_patch = _grouped(face_patch)
    warm: frozenset = frozenset()
    cuts = 0
    while True:
        iterations += 1
        result = extract(graph, np.array(sample_patch, dtype=np.int64), np.array(sample_hs, dtype=np.int64), beam_width=beam_width, start=warm, max_cuts=cut_budget)
        cuts += result.cuts
        reproduced = bool(np.array_equal(result.on_boundary, target_b))
        if reproduced and warm:
            # The warm start only saves time: the answer is the search from scratch.
            warm = frozenset()
            continue
        if reproduced or iterations >= limit:
            break
        warm = result.removed
        dense = cut_budget is not None and cuts > DENSE_FACTOR * cut_budget
        # Dense: every sample-free target patch gets one (Proposition 4.1: that suffices).
        missed = target_b & (graph.owner >= 0) & (dense | ~result.on_boundary)
        missed[np.array(sample_patch, dtype=np.int64)] = False
        missed[list(tried)] = False
        if dense:
            warm = frozenset()
        if not missed.any():
            if warm:
                warm = frozenset()
                continue
            break
        batch = cut_budget is not None and cuts >= cut_budget
        added = 0
        order = np.argsort(-np.where(missed, graph.area, -np.inf), kind="stable")
        for p in order[: int(missed.sum())]:
            tried.add(int(p))
            faces = faces_of_patch(p)
            placed = placer.place(faces, patch_depth, face_patch, int(graph.owner[p]))
            if placed is not None:
                points.append(placed[0])
                sample_patch.append(placed[1])
                sample_hs.append(int(graph.owner[p]))
                added += 1
                if not batch:
                    break
        if not added:
            break

    # Keep the sampled halfspaces only: the file's arrangement is built from them. When
    # some got no sample, their cells merge there, so the whole generation is redone on
    # the sampled ones: what was checked is then what a reader extracts.
    used = sorted(set(sample_hs))
    if len(used) < graph.n_halfspaces and not last:
        return None, [oriented[h] for h in used]
    index_of = {h: i for i, h in enumerate(used)}
    halfspaces = tuple(arr.surfaces[graph.halfspace_column[h]] for h in used)
    samples = tuple(
        Sample(tuple(float(x) for x in p), index_of[h], int(graph.halfspace_sense[h])) for p, h in zip(points, sample_hs)
    )
    bsh = Bsh(halfspaces=halfspaces, samples=samples, bbox=box, resolution=resolution, dims=dims, knots=grid.knots)
    return Generation(
        bsh=bsh,
        solid=BshSolid(graph, result.labels, result) if len(used) == graph.n_halfspaces else extract_bsh(bsh, beam_width=beam_width),
        target=target,
        components=n_components,
        patches=int(np.count_nonzero(target_b & (graph.owner >= 0))),
        reproduced=reproduced,
        iterations=iterations,
        violations=violations,
        impure_voxels=impure,
    ), oriented


def bsh_from_tree(
    tree,
    *,
    resolution: int = DEFAULT_RESOLUTION,
    dims: int = 3,
    bbox=None,
    beam_width: int = 1,
    max_iterations: int | None = None,
    cut_budget: int | None = DEFAULT_CUT_BUDGET,
    max_lost_fraction: float | None = MAX_LOST_FRACTION,
) -> Generation:
    """Generate a BSH whose extraction reproduces ``tree`` on the voxel arrangement.

    Parameters
    ----------
    tree : Node
    resolution : int
        Grid size: about ``resolution ** dims`` voxels (see ``arrangement.grid_for_box``).
    dims : int
        3, or 2 for a tree of z-invariant halfspaces (lines and circles in z = 0).
    bbox : (2, 3) float, optional
        Domain; default the tree's bounds plus :data:`BOX_MARGIN`.
    beam_width : int
        K of the beam search.
    max_iterations : int, optional
        Extractions at most; default the number of target patches plus one.
    cut_budget : int or None
        Graph cuts the paper's one-sample-per-iteration loop may spend (fewer on a large
        patch graph: at most :data:`CUT_WORK` divided by its patches); after that
        every iteration adds a sample to *every* missed sample-free patch (more
        samples, far fewer extractions), and after ``DENSE_FACTOR`` budgets every
        sample-free target patch gets one. None: no budget (the paper's algorithm).
    max_lost_fraction : float or None
        Refine the grid while the volume its cells cannot represent, estimated on
        uniform points in the domain seeded with ``refine.LOST_SEED`` (about
        ``refine.LOST_INSIDE`` of them in the solid, see ``refine.probe_size``),
        exceeds this fraction of the solid's volume: each refinement adds knots that
        split the voxels of the worst lost points so that a part is centred on
        each (``refine.refined_knots``; other voxels keep their edges), at most
        :data:`REFINE_ROUNDS` times, and is kept only if it lowers the estimate. The
        resolution is unchanged; the knots are in the BSH's domain. A tree under the
        threshold gets the unrefined grid (knots on its axis-aligned planes). None:
        no estimate, no refinement.

    Returns
    -------
    Generation
    """
    if bbox is None:
        box = tree_bounds(tree)
        if box is None or not np.all(np.isfinite(box)):
            raise InputError("the tree is unbounded (or empty): pass a domain box")
        box = np.asarray(box, dtype=float)
        margin = BOX_MARGIN * float((box[1, :dims] - box[0, :dims]).max())
        box = box + np.array([[-margin], [margin]])
        if dims == 2:
            box[:, 2] = 0.0
    else:
        box = np.asarray(bbox, dtype=float)
    if max_lost_fraction is not None and not float(max_lost_fraction) >= 0.0:
        raise InputError(f"max_lost_fraction must be a fraction >= 0 or None, got {max_lost_fraction!r}")
    surfaces = tree_surfaces(tree)
    labels = SignEvaluator(tree, surfaces)
    setup = _setup(labels, surfaces, box, resolution, dims)
    fraction, refinements = None, 0
    if max_lost_fraction is not None:
        share = float(setup.grid.volumes() @ setup.truth) / float(np.prod(box[1, :dims] - box[0, :dims]))
        sample = probe(labels, surfaces, box, dims,
                       n=probe_size(share))
        lost = _lost(setup, sample)
        fraction = sample.fraction(lost)
        for _ in range(REFINE_ROUNDS):
            if fraction <= max_lost_fraction:
                break
            knots = refined_knots(setup.grid, surfaces, sample.points[lost], sample.signs[lost])
            if knots == setup.grid.knots:
                break
            refined = _setup(labels, surfaces, box, resolution, dims, knots=knots)
            refined_lost = _lost(refined, sample)
            if sample.fraction(refined_lost) >= fraction:
                break
            setup, lost, fraction = refined, refined_lost, sample.fraction(refined_lost)
            refinements += 1
    oriented = setup.oriented
    for round_ in range(_ROUNDS):
        generation, oriented = _generate(oriented, surfaces, setup.grid, setup.rows, setup.truth, box, resolution,
                                         dims, beam_width, max_iterations, cut_budget, last=round_ == _ROUNDS - 1,
                                         arrangement=setup.arrangement if round_ == 0 else None)
        if generation is not None:
            return replace(generation, lost_fraction=fraction, refinements=refinements)
    raise AssertionError("unreachable: the last round returns")  # pragma: no cover


__all__ = ["BOX_MARGIN", "MAX_LOST_FRACTION", "REFINE_ROUNDS", "Generation", "bsh_from_tree"]
