"""Algorithm 3 of InverseCSG: divide and conquer over HAC segments.

A *part* is a set of positive CITs; its tree must contain the part's positives and
exclude *every* negative CIT (Theorem 6.1); other parts' positives are don't-cares,
so the union of the part trees is valid. The first part is all positives; a part
whose CEGIS attempt fails in its time budget is split in two (groups of whole HAC
segments first, then halves of one segment's CITs, along the principal axis); a
single CIT, or an exhausted deadline, falls back to Algorithm 1. Attempts run in
parallel processes, or as tasks on a Dask cluster (``DivideOptions.scheduler``); each
is deterministic given its inputs and the results are combined in part order, so
neither ``jobs`` nor where the parts run changes the answer (unless a time limit
strikes, which depends on the machine).

Literal restriction (to keep encodings small, since each extra literal and leaf
makes the UNSAT proofs dearer): a part's encoding sees the solid candidates whose
value varies over the part's positives and the negatives *near* it (inside the
part's bounding box grown by half its diagonal; a literal constant there separates
nothing there), plus halfspace literals added surface by surface, greedily, until no
negative anywhere has the same literal values as a positive of the part. That makes
the part describable over its literals (so a tree exists and Algorithm 1 over them
is valid), while leaving out the many surfaces that only matter elsewhere. CEGIS
still checks every negative. The price: a part's tree is minimal over its literal
set, not over all literals, and ``optimal`` in a record means exactly that.
"""

from __future__ import annotations

import dataclasses
import threading
import time
import uuid
import warnings
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from ..csg.evaluate import leaf_count, node_count
from ..csg.solids import Box
from ..csg.tree import EMPTY, Difference, Intersection, Leaf, Node, Union
from ..encodings.template import Literals, distinct_columns, program_tree
from ..errors import InputError
from ..problem import Problem
from .cegis import cegis
from .naive import naive_tree


@dataclass(frozen=True)
class DivideOptions:
    """Parameters of divide and conquer.

    Attributes
    ----------
    backend : str
        ``"sat"`` or ``"smt"``.
    jobs : int
        Worker processes (1: in this process); unused with ``scheduler``.
    attempt_time : float
        Seconds one CEGIS attempt on one (sub)segment may take before it is split.
    size_time : float or None
        Seconds per leaf count inside an attempt before the next size is tried (best
        effort; the part is then not marked optimal). None: exact deepening.
    max_leaves : int
        Largest template tried (the paper's Sketch setup allows 32 nodes, 16 leaves).
    deadline : float or None
        Wall-clock time (``time.time()``) after which unfinished parts fall back; on a
        Dask cluster a part still unfinished ``attempt_time`` seconds after it is
        abandoned and falls back.
    seed : int
    neighbourhood : float
        Growth of a segment's box, in units of its diagonal, when choosing literals.
    attempt_conflicts, size_conflicts : int or None
        Effort budgets of one attempt and of one leaf count in SAT conflicts
        (``sat`` backend): with them the parts' trees do not depend on the machine's
        speed or load, and ``attempt_time`` / ``size_time`` are only safety nets.
    max_part : int
        A part with more positive CITs than this is split without a CEGIS attempt
        (such attempts almost always run out of budget: measured on model 145, every
        attempt on a part of more than 44 positives failed, and on model 068 the
        greedy covers of the big parts cost more than all the solving).
    scheduler : str or None
        Address of a Dask scheduler (``tcp://host:port``): the parts run as tasks on
        its cluster, the shared state scattered to every worker once. If it cannot be
        reached within 30 s, or has no workers, the parts run here as without it (with
        a warning). ``deadline`` is read on the workers' clocks, which must agree with
        this one (one host, or synchronized clocks).
    """

    backend: str = "sat"
    jobs: int = 1
    attempt_time: float = 20.0
    size_time: float | None = 5.0
    max_leaves: int = 16
    deadline: float | None = None
    seed: int = 0
    neighbourhood: float = 0.5
    max_part: int = 48
    attempt_conflicts: int | None = None
    size_conflicts: int | None = None
    scheduler: str | None = None


@dataclass(frozen=True)
class SegmentRecord:
    """What happened to one (sub)segment.

    ``path`` names it: the HAC id, then ``.0`` / ``.1`` per split. ``status`` is
    ``solved``, ``fallback`` (Algorithm 1: budget gone, single CIT that failed, or
    worker crash; ``reason`` says which) or ``split``. ``used``: the part's tree is
    in the final union (a split part is used when its own greedy Algorithm-1 cover
    is smaller than the union of its halves' trees). ``worker``: the address of the
    Dask worker that made the attempt (empty when it ran in this process or a local
    process pool, or fell back here after a crash).
    """

    segment: int
    path: str
    positives: int
    literals: int
    status: str
    leaves: int
    optimal: bool
    proven_lower: int
    samples: int
    rounds: int
    seconds: float
    reason: str = ""
    used: bool = False
    worker: str = ""

    def to_json(self) -> dict:
        return asdict(self)


# The shared state of a run (literal matrix, problem, options) is sent to each worker
# once, not once per part. Thread-local: a Dask worker with several threads may run
# parts of different models at the same time.
_LOCAL = threading.local()

# Seconds to wait for the Dask scheduler, or for its workers (as the benchmark runner's client).
_CONNECT_TIMEOUT = 30.0


def _state() -> dict:
    return _LOCAL.state


def _init_worker(state: dict | None) -> None:
    """Install ``state`` for this thread's attempts (None: remove it)."""
    _LOCAL.state = state


def segment_groups(problem: Problem) -> dict[int, np.ndarray]:
    """Positive CIT indices per HAC segment id; unsegmented positives form segment 0."""
    positives = problem.positive
    ids = np.asarray(problem.segments)[positives]
    if np.all(ids < 0):
        return {0: positives} if len(positives) else {}
    groups = {int(s): positives[ids == s] for s in np.unique(ids[ids >= 0])}
    loose = positives[ids < 0]
    if len(loose):
        groups[int(max(groups) + 1)] = loose
    return groups


def divide_and_conquer(problem: Problem, literals: Literals, options: DivideOptions = DivideOptions()) -> tuple[Node, list[SegmentRecord]]:
    """Algorithm 3: try all positives at once, split what fails, union the parts' trees.

    A part is a set of positive CITs. The first attempt covers every positive; a part
    that fails is split into two groups of whole HAC segments (by the principal axis
    of the segments' centres), and a part within one segment into two halves of its
    CITs; one CIT, or an exhausted deadline, falls back to Algorithm 1. Attempts run
    in ``options.jobs`` processes, or on the Dask cluster of ``options.scheduler``;
    results are collected in part order, so the tree does not depend on where the
    parts ran.

    Returns
    -------
    tree : Node
    records : list of SegmentRecord
        One per attempted or fallen-back part, ordered by path.
    """
    if options.jobs < 1:
        raise InputError(f"jobs must be at least 1, got {options.jobs}")
    groups = segment_groups(problem)
    segment_of = -np.ones(len(problem.points), int)
    for sid, members in groups.items():
        segment_of[members] = sid
    state = {
        "values": literals.values,
        "nodes": literals.nodes,
        "surface_index": literals.surface_index,
        "labels": np.asarray(problem.labels, bool),
        "counts": np.asarray(problem.counts, float),
        "points": np.asarray(problem.points, float),
        "segment_of": segment_of,
        "problem": problem,
        "options": options,
    }
    if not groups:
        return EMPTY, []
    root = np.sort(np.concatenate(list(groups.values())))
    done: dict[str, tuple[Node, SegmentRecord]] = {}
    records: list[SegmentRecord] = []
    _init_worker(state)
    try:
        if options.scheduler:
            _run_on_dask(state, root, options, done, records)
        else:
            _run_here(state, root, options, done, records)
        tree, used = _assemble("0", done)
    finally:
        _init_worker(None)
    records = [dataclasses.replace(r, used=r.path in used) for r in sorted(records, key=lambda r: _path_key(r.path))]
    return tree, records


def greedy_cover(problem: Problem, literals: Literals) -> Node:
    """Algorithm 1 with short terms over all positive CITs at once (no CEGIS).

    The cover that divide and conquer falls back to when no time is left, as a tree
    of its own: the optimization pass often shrinks it as far as the union of CEGIS
    part trees, in a fraction of the time (see ``synthesize``'s ``greedy_path``).
    """
    positives = np.asarray(problem.positive, int)
    if not len(positives):
        return EMPTY
    previous = getattr(_LOCAL, "state", None)
    _init_worker({"values": literals.values, "nodes": literals.nodes,
                  "labels": np.asarray(problem.labels, bool), "problem": problem})
    try:
        return _algorithm1(positives, np.zeros(0, int))
    finally:
        _init_worker(previous)


def complement_cover(problem: Problem, literals: Literals) -> Node:
    """The sampled box minus Algorithm 1's cover of all *negative* CITs.

    The same greedy cover with the labels swapped: each term intersects literals true
    at one uncovered negative CIT until it excludes every positive. A part with many
    holes and pockets (most of the benchmark's machined parts) is often described
    by far fewer terms from outside than from inside (model 133: 975 raw nodes
    against 1325, 106 after the optimization pass against 167). Valid on every CIT
    by construction, like :func:`greedy_cover`.
    """
    if np.all(problem.labels):
        return sampled_box(problem)
    return box_minus(problem, greedy_cover(swapped_problem(problem, segmented=False), literals))


def swapped_problem(problem: Problem, *, segmented: bool = True) -> Problem:
    """``problem`` with inside and outside swapped: its positives are the negative CITs.

    With ``segmented``, those are split into HAC segments as the front end splits the
    positives (its ``max_segment_size`` and ``segment_distance``, from the problem's
    meta when it has them), so that divide and conquer can cover the negatives part
    by part; the box minus that cover is then a tree of the original problem.
    """
    from ..geometry.segment import segment_positive_cits

    swapped = dataclasses.replace(problem, labels=~np.asarray(problem.labels, bool),
                                  segments=-np.ones(len(problem.labels), int))
    if not segmented:
        return swapped
    front = (problem.meta or {}).get("options") or {}
    segments = segment_positive_cits(swapped, max_size=int(front.get("max_segment_size", 24)),
                                     distance=str(front.get("segment_distance", "hamming")))
    return dataclasses.replace(swapped, segments=segments)


def sampled_box(problem: Problem) -> Node:
    """The problem's sampled box as one leaf."""
    return Leaf(Box.from_bounds(problem.bbox[0], problem.bbox[1]))


def box_minus(problem: Problem, cover: Node) -> Node:
    """The problem's sampled box minus ``cover``."""
    return Difference(sampled_box(problem), cover)


def _assemble(path: str, done: dict) -> tuple[Node, set[str]]:
    """The smaller of a split part's own greedy cover and the union of its halves' trees.

    The union is pruned on the part's constrained CITs first: a half's tree need not
    cover what its sibling covers, which the halves, solved apart, could not know.
    """
    tree, record, part = done[path]
    if record.status != "split":
        return tree, {path}
    halves = [_assemble(child, done) for child in (f"{path}.0", f"{path}.1") if child in done]
    if tree is None:  # a huge part: the union of its halves, unpruned (the optimization pass prunes)
        return Union(*(t for t, _ in halves)), set().union(*(u for _, u in halves))
    union = _pruned(Union(*(t for t, _ in halves)), np.concatenate([part, np.flatnonzero(~_state()["labels"])]))
    if node_count(tree) <= node_count(union):
        return tree, {path}
    return union, set().union(*(u for _, u in halves))


def _path_key(path: str) -> tuple[int, ...]:
    return tuple(int(x) for x in path.split("."))


def _run_here(state, root, options, done, records) -> None:
    """The parts in this process (``jobs == 1``) or in a local pool of ``jobs`` processes."""
    if options.jobs == 1:
        queue = [("0", root)]
        while queue:
            path, part = queue.pop(0)
            queue += _settle(path, part, _attempt(path, part), done, records)
        return
    pool = ProcessPoolExecutor(max_workers=options.jobs, initializer=_init_worker, initargs=(state,))
    try:  # no give-up time: local attempts are bounded by the deadline themselves
        _run_parallel(lambda path, part: pool.submit(_attempt, path, part), root, options, done, records)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_on_dask(state, root, options, done, records) -> None:
    """The parts as tasks on the Dask cluster of ``options.scheduler``.

    The state is scattered to every worker once (``broadcast``) and each part task
    receives it as an argument (:func:`_attempt_on_worker`), so a part ships only its
    CIT indices. A scheduler that cannot be reached, or a cluster without workers,
    leaves the parts to :func:`_run_here`: the answer is the same, only slower.
    """
    from distributed import Client

    try:
        client = Client(options.scheduler, timeout=_CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        warnings.warn(f"cannot reach the Dask scheduler at {options.scheduler} ({exc}); the parts run here",
                      RuntimeWarning, stacklevel=3)
        return _run_here(state, root, options, done, records)
    with client:
        try:
            [shared] = client.scatter([state], broadcast=True, hash=False, timeout=_CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            warnings.warn(f"cannot place the parts' state on the cluster of {options.scheduler} ({exc}); "
                          "the parts run here", RuntimeWarning, stacklevel=3)
            return _run_here(state, root, options, done, records)
        pool = client.get_executor(pure=False)

        def submit(path: str, part: np.ndarray) -> Future:
            return pool.submit(_attempt_on_worker, shared, path, part, key=f"csgsynth-part-{path}-{uuid.uuid4().hex}")

        give_up = None if options.deadline is None else options.deadline + options.attempt_time
        gave_up = _run_parallel(submit, root, options, done, records, give_up=give_up)
        pool.shutdown(wait=not gave_up)  # without waiting: cancel what was given up


def _attempt_on_worker(state: dict, path: str, positives: np.ndarray):
    """A Dask part task: :func:`_attempt` on the scattered ``state``; the record names the worker."""
    from distributed import get_worker

    _init_worker(state)
    try:
        kind, tree, record = _attempt(path, positives)
    finally:
        _init_worker(None)
    return kind, tree, dataclasses.replace(record, worker=get_worker().address)


def _run_parallel(submit: Callable[[str, np.ndarray], Future], root, options, done, records,
                  give_up: float | None = None) -> bool:
    """Attempt the parts through ``submit(path, part)``, splitting failures, until all are settled.

    ``submit`` returns a ``concurrent.futures.Future`` of :func:`_attempt`'s outcome,
    from a local process pool or a Dask cluster alike. Outcomes are settled in part
    order within each batch, and the tree is assembled by path, so the answer does not
    depend on which part finishes first. A part is never lost: one whose future fails
    (a dead process, a Dask task that raised, a lost worker, a cancelled future) or
    that cannot be submitted falls back to Algorithm 1 here, with the reason recorded;
    and a part still unfinished at ``give_up`` (wall-clock time; the Dask path passes
    ``attempt_time`` seconds after the deadline, since a busy cluster may not have
    started it) falls back here as it would on starting late. A local pool passes
    None: its attempts are bounded by the deadline themselves.

    Returns
    -------
    gave_up : bool
        Whether unfinished parts were abandoned after the deadline (their futures are
        cancelled; a process already running one still finishes it).
    """
    pending: dict[Future, tuple[str, np.ndarray]] = {}

    def launch(path: str, part: np.ndarray) -> None:
        try:
            pending[submit(path, part)] = (path, part)
        except Exception as exc:  # noqa: BLE001 - a broken pool or a closed client: fall back, do not lose it
            why = (f"worker pool broken ({exc})" if isinstance(exc, BrokenProcessPool)
                   else f"part not submitted: {type(exc).__name__}: {exc}")
            _settle(path, part, _crash_outcome(path, part, why), done, records)

    def in_order(futures) -> list[Future]:
        return sorted(futures, key=lambda f: _path_key(pending[f][0]))

    launch("0", root)
    while pending:
        timeout = None if give_up is None else max(0.0, give_up - time.time())
        finished, _ = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
        if not finished:
            for future in in_order(pending):
                future.cancel()
                path, part = pending.pop(future)
                _settle(path, part, _crash_outcome(path, part, "time budget exhausted: the part did not finish"),
                        done, records)
            return True
        for future in in_order(finished):
            path, part = pending.pop(future)
            try:
                outcome = future.result()
            except BrokenProcessPool as exc:
                outcome = _crash_outcome(path, part, f"worker process died ({exc})")
            except Exception as exc:  # noqa: BLE001 - a failed part must not lose the others
                outcome = _crash_outcome(path, part, f"worker failed: {type(exc).__name__}: {exc}")
            for child_path, child in _settle(path, part, outcome, done, records):
                launch(child_path, child)
    return False


def _crash_outcome(path: str, part: np.ndarray, reason: str):
    tree = _algorithm1(part, np.zeros(0, int))
    return ("fallback", tree, _unattempted(path, part, "fallback", reason, 0.0, len(_state()["problem"].surfaces)))


def _unattempted(path: str, part: np.ndarray, status: str, reason: str, seconds: float, literals: int = 0) -> SegmentRecord:
    """The record of a part no CEGIS ran on (zero solver statistics)."""
    return SegmentRecord(_part_segment(part), path, len(part), literals, status, 0, False, 0, 0, 0, seconds, reason)


def _part_segment(part: np.ndarray) -> int:
    ids = np.unique(_state()["segment_of"][part])
    return int(ids[0]) if len(ids) == 1 else -1


def _settle(path, part, outcome, done, records) -> list[tuple[str, np.ndarray]]:
    """Record an attempt's outcome; return the sub-parts to attempt next."""
    kind, tree, record = outcome
    records.append(record)
    done[path] = (tree, record, part)
    if kind in ("solved", "fallback"):
        return []
    return [(f"{path}.{k}", half) for k, half in enumerate(split_part(_state()["points"], _state()["segment_of"], part))]


def _attempt(path: str, positives: np.ndarray):
    """One CEGIS attempt on a part: ``("solved" | "fallback" | "split", tree, record)``."""
    options: DivideOptions = _state()["options"]
    values, labels = _state()["values"], _state()["labels"]
    start = time.monotonic()
    negatives = np.flatnonzero(~labels)
    remaining = np.inf if options.deadline is None else options.deadline - time.time()
    if remaining <= 0.05:  # no literal selection either: Algorithm 1 at once
        record = _unattempted(path, positives, "fallback", "time budget exhausted", time.monotonic() - start)
        return ("fallback", _algorithm1(positives, np.zeros(0, int)), record)
    if len(positives) > options.max_part:
        # Beyond what one template covers in budget: split at once, without even the
        # greedy cover (whose cost grows with positives x negatives); the union of
        # the halves' trees stands for the part.
        record = _unattempted(path, positives, "split",
                              f"not attempted: {len(positives)} positive CITs (> max_part {options.max_part})",
                              time.monotonic() - start)
        return ("split", None, record)
    columns = relevant_columns(values, _state()["points"], positives, negatives, _state()["surface_index"], options.neighbourhood, _state()["counts"])
    base = dict(segment=_part_segment(positives), path=path, positives=len(positives), literals=len(columns))
    # The greedy cover is valid and cheap; CEGIS only looks for strictly smaller trees.
    rows = np.concatenate([positives, negatives])
    greedy = _pruned(_algorithm1(positives, columns), rows)
    bound = max(1, min(options.max_leaves, leaf_count(greedy) - 1))
    limit = min(options.attempt_time, remaining)
    result = cegis(values[np.ix_(rows, columns)], labels[rows], _state()["counts"][rows], backend=options.backend,
                   max_leaves=bound, time_limit=limit, seed=options.seed,
                   size_time=None if options.size_time is None else min(options.size_time, limit),
                   conflicts=options.attempt_conflicts, size_conflicts=options.size_conflicts)
    stats = dict(leaves=result.leaves, optimal=result.optimal, proven_lower=result.proven_lower,
                 samples=result.samples, rounds=result.rounds, seconds=time.monotonic() - start)
    if result.solved:
        nodes = tuple(_state()["nodes"][j] for j in columns)
        tree = nodes[result.literal] if result.program is None else program_tree(nodes, result.program)
        return ("solved", tree, SegmentRecord(**base, status="solved", **stats))
    if result.status == "too_large" and result.proven_lower > bound:
        # Every smaller size is UNSAT: the greedy cover is minimal over these literals.
        stats.update(leaves=leaf_count(greedy), optimal=True)
        return ("solved", greedy, SegmentRecord(**base, status="solved", **stats, reason="greedy cover, proven minimal"))
    if len(positives) == 1 or (options.deadline is not None and time.time() >= options.deadline):
        why = "single CIT" if len(positives) == 1 else "time budget exhausted"
        record = SegmentRecord(**base, status="fallback", **stats, reason=f"{why}, cegis {result.status}")
        return ("fallback", greedy, record)
    # Split; the greedy cover stays the answer if the halves do no better.
    return ("split", greedy, SegmentRecord(**base, status="split", **stats, reason=f"cegis {result.status}"))


def _pruned(tree: Node, rows: np.ndarray) -> Node:
    """``tree`` with what the part's constrained CITs do not need removed (section 7)."""
    from .simplify import normalize, prune

    points, labels = _state()["points"][rows], _state()["labels"][rows]
    return normalize(prune(tree, points, labels))


def relevant_columns(values, points, positives, negatives, surface_index, neighbourhood: float, counts=None) -> np.ndarray:
    """Literal columns for one part (see the module docstring for why this is enough).

    The solid literals varying near the part, then halfspace literals chosen greedily
    (both sides of one surface at a time) until no negative shares a positive's
    values: the fewest literals that make the part describable, which keeps the
    encoding small; the tree is minimal over this set.

    Parameters
    ----------
    values : (m, c) bool
    points : (m, 3) float
    positives, negatives : (p,), (q,) int
    surface_index : (c,) int
    neighbourhood : float
    counts : (m,) float, optional
        Volume weights of the clashes the greedy choice removes first.

    Returns
    -------
    columns : (c',) int, increasing
    """
    m = len(values)
    lo, hi = points[positives].min(axis=0), points[positives].max(axis=0)
    grow = neighbourhood * float(np.linalg.norm(hi - lo)) + 1e-9
    near = negatives[np.all((points[negatives] >= lo - grow) & (points[negatives] <= hi + grow), axis=1)]
    local = np.zeros(m, bool)
    local[positives] = True
    local[near] = True
    varying = distinct_columns(values, local)
    constrained = np.zeros(m, bool)
    constrained[positives] = True
    constrained[negatives] = True
    # Deduplicate on every constrained row, so no two kept columns are interchangeable there.
    kept = varying[distinct_columns(values[:, varying], constrained)] if len(varying) else varying
    weights = np.ones(m) if counts is None else np.asarray(counts, float)
    solids = [int(j) for j in kept if surface_index[j] < 0]
    chosen = _greedy_surfaces(values, positives, negatives, solids, kept, surface_index, weights)
    if chosen is None:  # the kept set cannot separate: fall back to every halfspace literal
        chosen = _greedy_surfaces(values, positives, negatives, solids, np.flatnonzero(surface_index >= 0), surface_index, weights)
    if chosen is None:  # nothing separates some pair (impossible for distinct CITs): use all
        chosen = [int(j) for j in np.flatnonzero(surface_index >= 0)]
    return np.asarray(sorted(set(solids) | set(chosen)), int)


def _clash(groups: np.ndarray, column: np.ndarray | None, labels: np.ndarray, weights: np.ndarray) -> float:
    """Weighted (positive, negative) pairs in the same group after splitting by ``column``.

    ``groups`` are compact ids of rows with equal values on the columns chosen so far.
    The product weight strictly drops whenever a column separates any pair, so the
    greedy choice never stalls while a separating surface exists.
    """
    key = groups * 2 + (0 if column is None else column.astype(int))
    size = 2 * (int(groups.max()) + 1) if len(groups) else 0
    pos = np.bincount(key, weights=weights * labels, minlength=size)
    neg = np.bincount(key, weights=weights * ~labels, minlength=size)
    return float((pos * neg).sum())


def _greedy_surfaces(values, positives, negatives, solids, pool, surface_index, weights):
    """Halfspace literal columns added surface by surface until nothing clashes (None if stuck)."""
    rows = np.concatenate([positives, negatives])
    labels = np.r_[np.ones(len(positives), bool), np.zeros(len(negatives), bool)]
    w = np.asarray(weights, float)[rows]
    by_surface: dict[int, list[int]] = {}
    for j in pool:
        if surface_index[j] >= 0:
            by_surface.setdefault(int(surface_index[j]), []).append(int(j))
    groups = np.zeros(len(rows), int)
    for j in solids:
        groups = np.unique(groups * 2 + values[rows, j], return_inverse=True)[1].ravel()
    clash = _clash(groups, None, labels, w)
    chosen: list[int] = []
    while clash > 0:
        best = None
        for surface, members in by_surface.items():
            score = _clash(groups, values[rows, members[0]], labels, w)
            if best is None or score < best[0]:
                best = (score, surface)
        if best is None or best[0] >= clash:
            return None
        members = by_surface.pop(best[1])
        groups = np.unique(groups * 2 + values[rows, members[0]], return_inverse=True)[1].ravel()
        chosen += members
        clash = best[0]
    return chosen


def split_part(points: np.ndarray, segment_of: np.ndarray, positives: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two groups of whole HAC segments, or two halves of a single segment's CITs.

    Both split at the median (by CIT count) along the principal axis of the points
    (segment centres for a multi-segment part); deterministic.
    """
    ids = segment_of[positives]
    segments = np.unique(ids)
    if len(segments) > 1:
        centres = np.array([points[positives[ids == s]].mean(axis=0) for s in segments])
        sizes = np.array([np.sum(ids == s) for s in segments])
        order = _principal_order(centres, segments)
        cumulative = np.cumsum(sizes[order])
        cut = int(np.clip(np.searchsorted(cumulative, cumulative[-1] / 2.0), 0, len(order) - 2)) + 1
        first = np.isin(ids, segments[order[:cut]])
        return np.sort(positives[first]), np.sort(positives[~first])
    order = _principal_order(points[positives], positives)
    half = len(order) // 2
    return np.sort(positives[order[:half]]), np.sort(positives[order[half:]])


def _principal_order(pts: np.ndarray, tiebreak: np.ndarray) -> np.ndarray:
    """Order of ``pts`` along their principal axis (sign fixed), ties by ``tiebreak``."""
    if len(pts) < 2:
        return np.arange(len(pts))
    pts = np.asarray(pts, float)
    centered = pts - pts.mean(axis=0)
    _, _, vt = np.linalg.svd(centered, full_matrices=False)
    axis = vt[0] * np.sign(vt[0][np.argmax(np.abs(vt[0]))])
    return np.lexsort((tiebreak, centered @ axis))


def _algorithm1(positives: np.ndarray, columns: np.ndarray) -> Node:
    """Algorithm 1 with short terms: a union of intersections of literals.

    Each term is the intersection of literals true at one uncovered positive CIT,
    chosen greedily (the part's literals first) until it excludes every negative;
    a term is valid by construction (a CIT's own literals exclude every other CIT)
    and it may cover further positives, which then need no term of their own.
    """
    values, labels, nodes = _state()["values"], _state()["labels"], _state()["nodes"]
    negatives = np.flatnonzero(~labels)
    # Every literal may serve (deduplication may have kept a solid for a halfspace's column).
    preferred = set(int(j) for j in columns)
    order = np.array(sorted(range(values.shape[1]), key=lambda j: (j not in preferred, j)), int)
    covered = np.zeros(len(positives), bool)
    terms: list[Node] = []
    # Negatives each literal excludes: the first greedy choice of every term (the
    # costly one, over all negatives), counted once for all terms.
    excluded_by = len(negatives) - np.count_nonzero(values[negatives], axis=0)
    for i, p in enumerate(positives):
        if covered[i]:
            continue
        candidates = order[values[p, order]]
        left = negatives
        chosen: list[int] = []
        while len(left):
            if chosen:
                excluded = (~values[np.ix_(left, candidates)]).sum(axis=0)
            else:
                excluded = excluded_by[candidates]
            best = int(np.argmax(excluded))  # first maximum: the part's literals win ties
            if excluded[best] == 0:  # cannot happen for distinct CITs; keep the full term
                return naive_tree(_state()["problem"], positives)
            chosen.append(int(candidates[best]))
            left = left[values[left, candidates[best]]]
        terms.append(nodes[chosen[0]] if len(chosen) == 1 else Intersection(*(nodes[j] for j in chosen)))
        covered |= np.all(values[np.ix_(positives, chosen)], axis=1) if chosen else True
    return terms[0] if len(terms) == 1 else Union(*terms)


__all__ = ["DivideOptions", "SegmentRecord", "segment_groups", "divide_and_conquer", "box_minus", "complement_cover", "greedy_cover", "relevant_columns", "sampled_box", "split_part", "swapped_problem"]
