"""Boundary extraction (Du et al. 2021, 5): graph cut, then beam search.

The graph cut (5.1) labels the arrangement cells inside/outside by an s-t min cut on a
directed graph: a sample on patch ``inner -> outer`` charges ``lambda`` to ``s ->
inner`` and to ``outer -> t`` (the sample is missed unless the patch is on the
boundary), a patch costs its area on ``inner -> outer``, an orientation violation
costs infinity, and cells on the domain border must stay outside. scipy's max-flow
needs integer capacities: areas are scaled to about 10^5 units in total, ``lambda``
exceeds their sum (so one missed sample outweighs any area), and "infinity" exceeds
every finite cut.

The beam search (5.2) keeps the ``beam_width`` states of least energy (missed
samples, then area); a state's children mark for removal one of its *removable sets*:
an island (a sample-free connected component of the boundary on one halfspace), or
one boundary patch next to an island. The paper uses ``beam_width = 1``.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_array
from scipy.sparse.csgraph import breadth_first_order, maximum_flow

from ..errors import InputError
from .patches import PatchGraph, components

# Total of all patch capacities after scaling (integer max-flow units).
_AREA_UNITS = 100_000
# scipy's max-flow works in int32.
_INT32_MAX = np.iinfo(np.int32).max


@dataclass(frozen=True, eq=False)
class Extraction:
    """Result of a boundary extraction.

    Attributes
    ----------
    labels : (m,) bool
        Cells inside the solid.
    on_boundary : (P,) bool
        Patches on the extracted boundary.
    missing : int
        Samples whose patch is not on the boundary.
    area : float
        Boundary area (normal-corrected; a length in 2D).
    sample_connected : bool
        Every boundary component on every halfspace holds a sample (or is a junction).
    removed : frozenset of int
        Patches marked for removal in the returned state.
    cuts : int
        Graph cuts computed.
    steps : int
        States expanded by the beam search.
    """

    labels: np.ndarray
    on_boundary: np.ndarray
    missing: int
    area: float
    sample_connected: bool
    removed: frozenset
    cuts: int
    steps: int


@dataclass(frozen=True, eq=False)
class _CutModel:
    """The fixed part of the flow graph for one patch graph and one sample set."""

    rows: np.ndarray
    cols: np.ndarray
    caps: np.ndarray
    patch_units: np.ndarray
    lam: int
    infinity: int
    n_nodes: int
    matrix: tuple | None = None  # built on first use: (capacities, patch slots)


def _cut_model(graph: PatchGraph, sample_patch: np.ndarray) -> _CutModel:
    arr = graph.arrangement
    m = arr.n_cells
    s, t = m, m + 1
    total = float(graph.area.sum())
    scale = _AREA_UNITS / total if total > 0 else 1.0
    units = np.maximum(np.rint(graph.area * scale), 1).astype(np.int64)
    lam = int(units.sum()) + 1
    infinity = lam * (len(sample_patch) + 2)
    if infinity > _INT32_MAX // 4:
        raise InputError(f"too many samples for the integer max-flow: {len(sample_patch)}")
    border = np.nonzero(arr.cell_border)[0]
    rows = [graph.inner, graph.forbidden[:, 0], border, np.full(len(sample_patch), s), graph.outer[sample_patch]]
    cols = [graph.outer, graph.forbidden[:, 1], np.full(len(border), t), graph.inner[sample_patch], np.full(len(sample_patch), t)]
    caps = [units, np.full(len(graph.forbidden), infinity), np.full(len(border), infinity)]
    caps += [np.full(len(sample_patch), lam), np.full(len(sample_patch), lam)]
    return _CutModel(
        rows=np.concatenate(rows).astype(np.int64),
        cols=np.concatenate(cols).astype(np.int64),
        caps=np.concatenate(caps).astype(np.int64),
        patch_units=units,
        lam=lam,
        infinity=infinity,
        n_nodes=m + 2,
    )


def _flow_matrix(model: _CutModel):
    """The capacity matrix (CSR, int32) and the data index of every patch edge."""
    n = model.n_nodes
    cap = coo_array((model.caps, (model.rows, model.cols)), shape=(n, n)).tocsr()
    cap.sum_duplicates()
    cap.sort_indices()
    cap.data = np.minimum(cap.data, model.infinity).astype(np.int32)
    keys = np.repeat(np.arange(n, dtype=np.int64), np.diff(cap.indptr)) * n + cap.indices
    n_patches = len(model.patch_units)
    slot = np.searchsorted(keys, model.rows[:n_patches] * n + model.cols[:n_patches])
    return cap, slot


def _min_cut(model: _CutModel, removed: frozenset, warm: tuple | None = None):
    """Cells on the source side of a minimum cut (inside), ``(m,) bool``, and the residual
    capacities of the maximum flow found (CSR, int32).

    ``warm`` is ``(removed set, residual)`` of a cut whose removed set is a subset of
    ``removed``: marking more patches only raises capacities, so that flow stays
    feasible and is augmented instead of recomputed. The source side is the set of
    nodes the source reaches in the residual graph, the same for every maximum flow
    (the smallest minimum cut), so a warm start gives the labels of a cold one.
    """
    if model.matrix is None:
        object.__setattr__(model, "matrix", _flow_matrix(model))
    base, slot = model.matrix
    n = model.n_nodes
    if warm is None:
        start = base
        if removed:
            start = base.copy()
            start.data[slot[np.fromiter(removed, dtype=np.int64)]] = model.infinity
    else:
        warm_removed, start = warm
        extra = np.fromiter(removed - warm_removed, dtype=np.int64)
        if len(extra):
            raise_by = (model.infinity - model.patch_units[extra]).astype(np.int32)
            start = (start + coo_array((raise_by, (model.rows[extra], model.cols[extra])), shape=(n, n)).tocsr()).tocsr()
    flow = maximum_flow(start, n - 2, n - 1).flow
    residual = (start - flow).tocsr()
    residual.eliminate_zeros()
    reach = residual.copy()
    reach.data = (reach.data > 0).astype(np.int8)
    reach.eliminate_zeros()
    order = breadth_first_order(reach, n - 2, directed=True, return_predecessors=False)
    inside = np.zeros(n, dtype=bool)
    inside[order] = True
    return inside[: n - 2], residual


def boundary_of(graph: PatchGraph, labels: np.ndarray) -> np.ndarray:
    """``(P,) bool``: patches whose inner cell is inside and outer cell outside."""
    return labels[graph.inner] & ~labels[graph.outer]


def islands(graph: PatchGraph, on_boundary: np.ndarray, sample_patch, sample_halfspace) -> list[np.ndarray]:
    """Sample-free components of the boundary on each halfspace.

    A component made only of junction patches is not an island: it is where two
    boundaries cross inside one voxel, and belongs to the components it touches.

    Returns
    -------
    islands : list of (n_i,) int
        Patch ids of each island, sorted.
    """
    member_patch, member_halfspace, _ = graph.membership()
    comp, n = components(graph, on_boundary)
    if n == 0:
        return []
    ids = np.full(graph.candidates.shape, -1, dtype=np.int64)
    ids[member_patch, member_halfspace] = np.arange(len(member_patch))
    sampled = np.zeros(n, dtype=bool)
    sample_member = ids[np.asarray(sample_patch, dtype=np.int64), np.asarray(sample_halfspace, dtype=np.int64)]
    hit = comp[sample_member]
    sampled[hit[hit >= 0]] = True
    active = comp >= 0
    owned = np.zeros(n, dtype=bool)
    single = graph.owner[member_patch] == member_halfspace
    owned[comp[active & single]] = True
    result = []
    for c in np.nonzero(owned & ~sampled)[0]:
        result.append(np.unique(member_patch[comp == c]))
    return result


def _removable_sets(graph: PatchGraph, on_boundary: np.ndarray, island_list: list[np.ndarray]) -> list[frozenset]:
    """Each island, and each boundary patch next to an island (Proposition 5.1)."""
    edges = graph.patch_edges
    both = on_boundary[edges[:, 0]] & on_boundary[edges[:, 1]] if len(edges) else np.zeros(0, bool)
    edges = edges[both]
    sets: dict[frozenset, None] = {}
    owned = graph.owner >= 0  # junctions are voxel artifacts: never removed
    for island in island_list:
        own = [int(p) for p in island if owned[p]]
        if own:
            sets.setdefault(frozenset(own), None)
        in_island = np.zeros(graph.n_patches, dtype=bool)
        in_island[island] = True
        touching = np.concatenate(
            [edges[in_island[edges[:, 0]], 1], edges[in_island[edges[:, 1]], 0]]
        )
        for p in np.unique(touching):
            if not in_island[p] and owned[p]:
                sets.setdefault(frozenset([int(p)]), None)
    return list(sets)


def check_samples(graph: PatchGraph, sample_patch, sample_halfspace) -> tuple[np.ndarray, np.ndarray]:
    patch = np.asarray(sample_patch, dtype=np.int64).reshape(-1)
    halfspace = np.asarray(sample_halfspace, dtype=np.int64).reshape(-1)
    if len(patch) != len(halfspace):
        raise InputError(f"{len(patch)} sample patches but {len(halfspace)} sample halfspaces")
    if np.any((patch < 0) | (patch >= graph.n_patches)) or np.any((halfspace < 0) | (halfspace >= graph.n_halfspaces)):
        raise InputError("a sample's patch or halfspace index is out of range")
    if len(patch) and not np.all(graph.candidates[patch, halfspace]):
        bad = int(np.nonzero(~graph.candidates[patch, halfspace])[0][0])
        raise InputError(f"sample {bad}: patch {patch[bad]} does not lie on halfspace {halfspace[bad]}")
    return patch, halfspace


def extract(
    graph: PatchGraph,
    sample_patch,
    sample_halfspace,
    *,
    beam_width: int = 1,
    max_steps: int | None = None,
    start: frozenset = frozenset(),
    max_cuts: int | None = None,
) -> Extraction:
    """The BSH boundary of the sampled patches (Figure 9 of the paper, as a beam search).

    With ``beam_width = 1`` the children of a state are evaluated lazily: a child's
    energy can only grow as more patches are removed, so an energy computed at an
    earlier step is a lower bound, and a child is recomputed only when it is the
    smallest bound. The chosen child is the same as evaluating every child afresh.

    Parameters
    ----------
    graph : PatchGraph
    sample_patch, sample_halfspace : (S,) int
        Patch and halfspace of every sample.
    beam_width : int
        States kept per step (K; the paper uses 1).
    max_steps : int, optional
        States expanded at most; default the number of patches (the search depth bound).
    start : frozenset of int
        Patches marked for removal in the first state (the paper starts from none;
        sample generation warm-starts from the previous extraction).
    max_cuts : int, optional
        Graph cuts at most (sample generation's budget): the search stops at the state
        it was expanding when the budget ran out, within a step too (one step of a
        large arrangement can evaluate thousands of children). The search is
        deterministic, so a search that ends within the budget gives the same state as
        one without it.

    Returns
    -------
    Extraction
        The first sample-connected state, or the last state expanded if the search
        ran out.
    """
    if int(beam_width) != beam_width or beam_width < 1:
        raise InputError(f"beam width must be a positive integer, got {beam_width}")
    patch, halfspace = check_samples(graph, sample_patch, sample_halfspace)
    model = _cut_model(graph, patch)
    limit = graph.n_patches + 1 if max_steps is None else int(max_steps)
    counter = {"cuts": 0}

    # Residual capacities of the maximum flows of expanded states (removed set -> CSR):
    # a child's cut starts from its parent's flow. Children's own are not kept (a step
    # can evaluate thousands); one that is expanded in turn gets its flow again.
    residuals: dict[frozenset, object] = {}
    expanding: list = [None]

    def warm_start(removed: frozenset):
        parent = expanding[0]
        if parent is not None and parent in residuals and parent <= removed:
            return parent, residuals[parent]
        return None

    def state(removed: frozenset) -> _State:
        if max_cuts is not None and counter["cuts"] >= max_cuts and counter["cuts"]:
            raise _OutOfCuts
        counter["cuts"] += 1
        parent = warm_start(removed)
        labels, residual = _min_cut(model, removed, parent)
        if expanding[0] is None:
            residuals[removed] = residual
        on_b = boundary_of(graph, labels)
        cost = int(model.lam * np.count_nonzero(~on_b[patch]) + model.patch_units[on_b].sum())
        return _State((cost, tuple(sorted(removed))), removed, labels, on_b, None if parent is None else parent[0])

    start = frozenset(int(p) for p in start) - frozenset(int(p) for p in patch)
    current = state(start)
    steps = 0
    seen = {start}
    queue = [current]
    bounds: dict[frozenset, tuple] = {}  # removable set -> (key, removed set it was computed under, state)
    while queue:
        current = queue.pop(0)
        found = islands(graph, current.on_boundary, patch, halfspace)
        if not found or steps >= limit or (max_cuts is not None and counter["cuts"] >= max_cuts):
            break
        steps += 1
        if current.removed not in residuals:  # not counted: the search is the same without it
            warm = (current.parent, residuals[current.parent]) if current.parent in residuals else None
            residuals[current.removed] = _min_cut(model, current.removed, warm)[1]
        if beam_width == 1:  # the next state is a child of this one
            residuals = {current.removed: residuals[current.removed]}
        elif len(residuals) > 2 * beam_width + 1:
            for key in list(residuals)[: len(residuals) - 2 * beam_width - 1]:
                residuals.pop(key)
        expanding[0] = current.removed
        children = [extra for extra in _removable_sets(graph, current.on_boundary, found) if not extra <= current.removed]
        try:
            if beam_width == 1:
                queue = _lazy_best(children, current.removed, bounds, seen, state)
                continue
            for extra in children:
                child = current.removed | extra
                if child not in seen:
                    seen.add(child)
                    queue.append(state(child))
        except _OutOfCuts:  # the budget ran out within this step: its parent is the answer
            break
        queue.sort(key=lambda item: item.key)
        del queue[beam_width:]
    on_b = current.on_boundary
    missing = int(np.count_nonzero(~on_b[patch]))
    found = islands(graph, on_b, patch, halfspace)
    return Extraction(
        current.labels, on_b, missing, float(graph.area[on_b].sum()), not found, current.removed, counter["cuts"], steps
    )


class _OutOfCuts(Exception):
    """The graph-cut budget of an :func:`extract` call is spent."""


@dataclass(frozen=True, eq=False)
class _State:
    key: tuple
    removed: frozenset
    labels: np.ndarray
    on_boundary: np.ndarray
    parent: frozenset | None = None  # removed set of the cut this one was warm-started from


def _lazy_best(children, removed: frozenset, bounds: dict, seen: set, state) -> list:
    """The least-energy child of ``removed`` (a one-element list, or empty), lazily."""
    heap = []
    for order, extra in enumerate(children):
        child = removed | extra
        if child in seen and extra not in bounds:
            continue
        entry = bounds.get(extra)
        if entry is None:
            result = state(child)
            entry = (result.key, removed, result)
            bounds[extra] = entry
        heap.append((entry[0][0], order, extra))
    heapq.heapify(heap)
    while heap:
        _, order, extra = heapq.heappop(heap)
        key, under, result = bounds[extra]
        if under is removed:
            child = removed | extra
            if child in seen:
                continue
            seen.add(child)
            return [result]
        result = state(removed | extra)
        bounds[extra] = (result.key, removed, result)
        heapq.heappush(heap, (result.key[0], order, extra))
    return []


__all__ = ["Extraction", "boundary_of", "islands", "check_samples", "extract"]
