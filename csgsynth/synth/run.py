"""``synthesize``: a model in, a compact valid CSG tree out (InverseCSG sections 4-7).

Stages: the geometry front end (a mesh or SCAD model to a :class:`Problem`), divide
and conquer with CEGIS per part (Algorithms 2-3, Algorithm 1 where a part fails or the
time runs out), simplification, the optimization pipeline of Friedrich et al., plane
halfspaces gathered into box and capped-cylinder leaves (:mod:`.contract`), and
validation on the CIT representatives and on seeded volume samples.
"""

from __future__ import annotations

import dataclasses
import json
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np

from ..csg.evaluate import bounds, inside, leaf_count, node_count
from ..csg.tree import Intersection, Node
from ..errors import InputError
from ..geometry.cit import match_signs, sign_matrix
from ..problem import PROBLEM_KIND, Problem
from .divide import (DivideOptions, box_minus, complement_cover, divide_and_conquer, greedy_cover, sampled_box,
                     segment_groups, swapped_problem)
from .naive import naive_tree
from .result import Result
from .simplify import normalize, simplify

# Fewest HAC segments for which ``synthesize`` sends the parts to a Dask scheduler it is
# given. In benchmarks/results/inversecsg.jobs1.jsonl the 17 models with fewer segments
# spent a median 2.0 s in synthesis (few parts, often one), the 33 others a median 30 s:
# only the latter have enough parts to gain from idle workers.
DASK_MIN_SEGMENTS = 10

# The greedy path's optimization pass: at most this many seconds, and at most this share
# of ``timeout`` (taken from the synthesis share; a small cover's pass ends long before
# it). Measured with a 60 s pass (session 5): the greedy cover of all positives,
# optimized, beat the CEGIS path's tree on 153 (293 against 435 nodes), 068 (466
# against 627), 133, 143, 129, 144 and 152 (91 against 119, in 1.6 s against 57 s); it
# lost on 123 (285 against 197), 039, 056 and 148. With a 24 s pass 068's cover only
# came down to 724: the big covers need the time.
GREEDY_PASS_TIME = 60.0
GREEDY_PASS_SHARE = 0.4
# With the complement path, the share of divide and conquer's time (to the deadline)
# that the first side gets. Half and half cost time-bound models on the first side
# (039: 159 nodes with all the time, 171 with half).
MAIN_SIDE_SHARE = 0.75
# Rounds of the optimization pass on the contracted tree (each kept only if it shrinks).
REPASS_ROUNDS = 2
# Share of ``timeout`` after which the detector starts no further RANSAC run (of its
# three; 139 with --timeout 5 spent 12 s in the front end with all three).
FRONTEND_SHARE = 0.25
# Share of ``timeout`` after which a RANSAC run in progress, the first too, stops (noisy
# meshes kept the first run going for minutes: robustness.py's 2% rows took up to 251 s
# at --timeout 60, and 160 at 2% spent 262 s in detection in the front-end benchmark).
FRONTEND_CUTOFF_SHARE = 0.5
# Term merging on the kept tree: at most this many solver attempts (each bounded by SAT
# conflicts, so the tree does not depend on the machine), within ``timeout`` when one is
# given, and none when less than MERGE_MIN_TIME of it is left. 139 at seed 0 merged at
# attempts 50, 110, 236, 267 and 308 and found nothing more in its 333 (141 -> 131 nodes,
# 63 s); 146 merged at 183 and 203 of 1548 (151 -> 145). A 12 s wall limit before this
# stopped 139 after one merge and made trees depend on the machine's speed.
MERGE_TRIES = 400
MERGE_MIN_TIME = 0.5


def load_input(model, *, seed: int = 0, frontend_options=None, progress=None, deadline: float | None = None,
               cutoff: float | None = None):
    """``(problem, mesh or None, front-end timings, front-end stats)`` for any accepted model.

    Parameters
    ----------
    model : Problem, trimesh.Trimesh, or path
        A path may name a saved problem (``.json`` of kind ``csgsynth.problem``), a
        mesh (``.off .stl .obj .ply``), a tree (``.scad``, tree ``.json``) or a point
        cloud (``.xyz .pcd``, a ``.ply`` without faces; the ``[scan]`` extra): its
        Poisson surface is the mesh (:mod:`csgsynth.geometry.pointcloud`).
    """
    if isinstance(model, Problem):
        return model, None, {}, {}
    mesh = None
    if isinstance(model, (str, Path)):
        path = Path(model)
        if path.suffix.lower() == ".json" and path.is_file():
            try:
                kind = json.loads(path.read_text()).get("kind")
            except (json.JSONDecodeError, AttributeError):
                kind = None
            if kind == PROBLEM_KIND:
                return Problem.load(path), None, {}, {}
        from ..geometry.pointcloud import is_point_cloud_file

        if is_point_cloud_file(path):
            from ..geometry.pointcloud import read_point_cloud, scan_options, scan_surface

            mesh = scan_surface(*read_point_cloud(path), progress=progress).mesh
            frontend_options = scan_options(frontend_options)
        else:
            from ..geometry.io import load_model

            mesh = load_model(path).mesh
    elif hasattr(model, "vertices") and hasattr(model, "faces"):
        mesh = model
    else:
        raise InputError(f"cannot synthesize from a {type(model).__name__}; pass a path, a trimesh or a Problem")
    from ..geometry.frontend import FrontendOptions, build_problem

    front = build_problem(mesh, seed=seed, options=frontend_options or FrontendOptions(), progress=progress,
                          deadline=deadline, cutoff=cutoff)
    return front.problem, mesh, dict(front.timings), dict(front.stats)


# Restarts (``synthesize(restarts=...)``) run only on problems with at most this many
# HAC segments of the positives: the small ones, whose whole run takes seconds. Which
# surfaces RANSAC keeps depends on the seed, and which seed wins is not predictable;
# reseeding synthesis alone (the same problem) left 130 at 29 with every seed. A
# restart costs about as much as the first run, so three of them make a small model
# about four times as slow. The whole benchmark with three restarts on problems of up
# to 15 segments (benchmarks/results/restarts/, session 19: 22 models restarted, 7
# trees smaller, e.g. 130 29 -> 21, 169 23 -> 21, 148 61 -> 55, 011 15 -> 11, 067
# 17 -> 9) took 37.7 min against 29.1 min without, over the 30-minute budget: off by
# default.
RESTART_MAX_SEGMENTS = 10


def synthesize(
    model,
    *,
    seed: int = 0,
    timeout: float | None = None,
    backend: str = "sat",
    jobs: int = 1,
    attempt_time: float | None = None,
    size_time: float | None = 2.0,
    max_leaves: int = 16,
    minimizer: str | None = "setcover-sat",
    attempt_conflicts: int | None = 20_000,
    size_conflicts: int | None = 10_000,
    solid_leaves: bool = True,
    volume_samples: int = 1_000_000,
    frontend_options=None,
    progress=None,
    scheduler: str | None = None,
    scheduler_min_segments: int = DASK_MIN_SEGMENTS,
    greedy_path: bool = True,
    complement_path: bool = True,
    merge: bool = True,
    restarts: int = 0,
    restart_max_segments: int = RESTART_MAX_SEGMENTS,
) -> Result:
    """Synthesize a compact CSG tree for ``model``.

    Parameters
    ----------
    model : path, trimesh.Trimesh or Problem
        Any input :func:`load_input` accepts (mesh, tree, saved problem or point cloud).
    seed : int
        Seeds the front end, the CEGIS sample choice and the validation samples.
    timeout : float, optional
        Wall budget in seconds for the front end (no RANSAC run starts after
        :data:`FRONTEND_SHARE` of it), synthesis, simplification and
        the optimization pass (which gets the last 40%, at most 60 s, and at least
        3 s); on expiry unfinished parts fall back to Algorithm 1 (the result
        says which) and the best valid tree is returned. Validation runs after it.
    backend : {"sat", "smt", "qubo", "ga"}
    jobs : int
        Worker processes for the parts (when they do not go to ``scheduler``).
    attempt_time, size_time, max_leaves
        See :class:`~csgsynth.synth.divide.DivideOptions`. ``attempt_time`` defaults
        to 2 s, or to a 20 s safety net when a conflict budget applies.
    attempt_conflicts, size_conflicts : int or None
        Effort per CEGIS attempt and per leaf count in SAT conflicts (backends with
        ``conflict_budget``, i.e. ``sat``): the default, so that the same seed gives
        the same tree on any machine under any load, unless ``timeout`` strikes.
        None: wall-clock budgets (``attempt_time``, ``size_time``) instead.
    minimizer : str or None
        Remaining-solid minimizer of the optimization pipeline of Friedrich et al.
        (:func:`~csgsynth.synth.pipeline.optimize_tree`) run on the simplified tree;
        its result is kept only when it is smaller and keeps every CIT's label.
        None (or ``"none"``) skips it.
    solid_leaves : bool
        Gather plane halfspaces into box and capped-cylinder leaves, as InverseCSG's
        cubes and cylinders (:func:`~csgsynth.synth.contract.contract_solids`; the
        tree is unchanged inside the sampled box). False keeps one leaf per plane.
    volume_samples : int
        Seeded uniform samples for validation against the mesh (0 to skip).
    frontend_options : FrontendOptions, optional
    progress : callable ``(stage, message)``, optional
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:port``). When the problem has at
        least ``scheduler_min_segments`` HAC segments (known only after the front end),
        its parts run as tasks on that cluster
        (:attr:`~csgsynth.synth.divide.DivideOptions.scheduler`); the tree is the same
        as without it. ``info["options"]["scheduler"]`` is the address the parts were
        sent to (None for a smaller problem) and ``metrics["cluster_parts"]`` counts
        the attempts made on the cluster.
    scheduler_min_segments : int
        See ``scheduler`` (default :data:`DASK_MIN_SEGMENTS`).
    greedy_path : bool
        Also put Algorithm 1's greedy cover of all positives (no CEGIS) through
        simplification, the optimization pass (at most :data:`GREEDY_PASS_TIME` s and
        :data:`GREEDY_PASS_SHARE` of ``timeout``, taken from the synthesis share, and
        never past ``timeout``) and the
        contraction, before divide and conquer, and return the smallest tree (the
        CEGIS one on a tie; see ``complement_path``). ``metrics["path"]`` says which won,
        ``metrics["cegis_nodes"]`` and ``metrics["greedy_nodes"]`` what each gave; the
        segment records and ``nodes_before_*`` describe the winner's path (the greedy
        path has no segments).
    complement_path : bool
        With ``greedy_path``, also work from outside: the sampled box minus
        Algorithm 1's greedy cover of all *negatives*
        (:func:`~csgsynth.synth.divide.complement_cover`) through the same stages as
        the greedy cover (path ``"complement"``), and divide and conquer over HAC
        segments of the negatives, the box minus their union
        (:func:`~csgsynth.synth.divide.swapped_problem`, path ``"complement-cegis"``).
        The side whose greedy cover came out smaller divides and conquers first, with
        :data:`MAIN_SIDE_SHARE` of the time left before the deadline. The smallest tree is kept, ties
        in the order cegis, complement-cegis, greedy, complement;
        ``metrics["complement_nodes"]`` and ``metrics["complement_cegis_nodes"]`` say
        what the two gave. Machined parts with pockets and holes are often far
        smaller from outside (model 133: 91 nodes against 190 for CEGIS over the
        positives).
    merge : bool
        Then re-solve the kept tree's small subtrees with one leaf fewer and merge
        groups of two or three adjacent union terms into single smaller terms
        (:func:`~csgsynth.synth.merge.merge_terms`; at most
        :data:`MERGE_TRIES` solver attempts, within ``timeout``): the union of part optima is not the
        optimum of the whole (model 096: 23 -> 19 nodes). ``metrics["nodes_before_merge"]``
        and ``info["merge"]`` say what it did.
    restarts : int
        Whole runs again (front end included, when ``model`` is a mesh) with seeds
        ``seed + 1`` ... ``seed + restarts``, when the first run's problem has at most
        ``restart_max_segments`` HAC segments of the positives; the smallest tree that
        is valid (every CIT of its own problem, and the volume samples, checked for
        the kept run only) is returned, the first run's on a tie. Both the surfaces
        RANSAC finds and the search's path through them depend on the seed, and on a
        small problem another seed's whole run often ends smaller (model 169: 23, 25,
        27 and 21 nodes with seeds 0-3). The same ``seed`` gives the same tree. Within
        ``timeout``, a restart starts only while at least the first run's time is
        left (``info["restarts"]["skipped"]`` says why any did not run). With
        ``jobs`` > 1 the restarts run side by side, in up to ``jobs`` processes of one
        job each (the parts of one run are then not spread out; the trees are the same).
        ``metrics["restarts"]`` counts the restarts run, ``metrics["restart_seed"]``
        is the kept run's seed and ``metrics["restart_nodes"]`` every run's node count.
    restart_max_segments : int
        See ``restarts`` (default :data:`RESTART_MAX_SEGMENTS`).

    Returns
    -------
    Result
    """
    if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)) or restarts < 0:
        raise InputError(f"restarts must be a number of runs, 0 or more, got {restarts!r}")
    if restart_max_segments < 1:
        raise InputError(f"restart_max_segments must be at least 1, got {restart_max_segments}")
    wall_start = time.time()
    report = progress or (lambda stage, message: None)
    common = dict(backend=backend, jobs=jobs, attempt_time=attempt_time, size_time=size_time, max_leaves=max_leaves,
                  minimizer=minimizer, attempt_conflicts=attempt_conflicts, size_conflicts=size_conflicts,
                  solid_leaves=solid_leaves, frontend_options=frontend_options, progress=progress,
                  scheduler=scheduler, scheduler_min_segments=scheduler_min_segments, greedy_path=greedy_path,
                  complement_path=complement_path, merge=merge)
    first, mesh = _synthesize_once(model, seed=seed, timeout=timeout, volume_samples=volume_samples, **common)
    if not restarts:
        return first
    first_seconds = time.time() - wall_start
    runs = [first]
    segments = len({int(v) for v in first.problem.segments if v >= 0}) or 1
    skipped = ""
    if segments > restart_max_segments:
        skipped = f"{segments} HAC segments: restarts only on problems of at most {restart_max_segments}"
    todo = [] if skipped else list(range(1, restarts + 1))
    workers = min(jobs, len(todo))
    pool = None
    if workers > 1:  # side by side, one process each (a small problem has few parts to share out)
        pool = ProcessPoolExecutor(max_workers=workers)
        common = {**common, "jobs": 1, "progress": None}
    pending: dict = {}
    finished: dict[int, Result] = {}
    try:
        while todo or pending:
            while todo and len(pending) < max(workers, 1):
                i = todo[0]
                left = None if timeout is None else timeout - (time.time() - wall_start)
                if left is not None and left < first_seconds:
                    skipped = (f"restarts {i}-{restarts} not run: {left:.0f} s of the timeout left, "
                               f"the first run took {first_seconds:.0f} s")
                    todo = []
                    break
                todo.pop(0)
                report("restart", f"run {i + 1} of {restarts + 1}, seed {seed + i} (smallest so far "
                                  f"{min(r.metrics['nodes'] for r in [*runs, *finished.values()])} nodes)")
                if pool is None:
                    finished[i] = _restart_run(model, seed + i, left, common)
                    report("restart", f"seed {seed + i}: {finished[i].metrics['nodes']} nodes")
                else:
                    pending[pool.submit(_restart_run, model, seed + i, left, common)] = i
            if pending:
                done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                for future in done:
                    i = pending.pop(future)
                    finished[i] = future.result()
                    report("restart", f"seed {seed + i}: {finished[i].metrics['nodes']} nodes")
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    runs += [finished[i] for i in sorted(finished)]  # seeds seed+1 ... in order: a skip stops all later ones
    chosen, kept = first, 0
    clock = time.perf_counter()
    for i in sorted(range(1, len(runs)), key=lambda i: (runs[i].metrics["nodes"], i)):
        run = runs[i]
        if run.metrics["nodes"] >= first.metrics["nodes"] and first.metrics["valid"]:
            break
        if run.metrics["cit_errors"]:
            continue
        metrics = dict(run.metrics)
        if mesh is not None and volume_samples > 0:
            errors, checked, mesh_errors = volume_check(run.tree, run.problem, mesh, volume_samples, seed + i)
            metrics.update(volume_errors=errors, volume_samples=checked, volume_mesh_disagreements=mesh_errors,
                           valid=errors == 0)
            if errors:
                report("restart", f"seed {seed + i}: {errors} volume samples misclassified; not kept")
                continue
        chosen, kept = dataclasses.replace(run, metrics=metrics), i
        break
    seconds = time.time() - wall_start
    nodes = [r.metrics["nodes"] for r in runs]
    if kept:
        report("restart", f"seed {seed + kept}'s tree is the smallest ({nodes[kept]} against {nodes[0]} nodes): kept")
    timing = {**chosen.info.get("timing", {}), "restarts": seconds - first_seconds, "total": seconds}
    if kept:
        timing["validate"] = timing.get("validate", 0.0) + time.perf_counter() - clock
    restart_info = {"seeds": [seed + i for i in range(len(runs))], "nodes": nodes,
                    "cit_valid": [r.metrics["cit_errors"] == 0 for r in runs], "kept_seed": seed + kept,
                    "skipped": skipped, "max_segments": restart_max_segments}
    options = {**chosen.info.get("options", {}), "seed": seed, "restarts": restarts,
               "restart_max_segments": restart_max_segments}
    return dataclasses.replace(
        chosen, metrics={**chosen.metrics, "restarts": len(runs) - 1, "restart_seed": seed + kept, "restart_nodes": nodes},
        info={**chosen.info, "timing": timing, "options": options, "restarts": restart_info})


def _restart_run(model, seed: int, timeout: float | None, common: dict) -> Result:
    """One restart: a whole run with ``seed``, without volume samples (only the kept run's
    are checked); module level, so a process pool can run it."""
    return _synthesize_once(model, seed=seed, timeout=timeout, volume_samples=0, **common)[0]


def _synthesize_once(model, *, seed, timeout, volume_samples, backend, jobs, attempt_time, size_time, max_leaves,
                     minimizer, attempt_conflicts, size_conflicts, solid_leaves, frontend_options, progress, scheduler,
                     scheduler_min_segments, greedy_path, complement_path, merge) -> tuple[Result, object]:
    """One run of :func:`synthesize` (no restarts): the result, and the mesh the front end
    saw (None when ``model`` is a problem). The parameters, and their defaults, are
    :func:`synthesize`'s.
    """
    start = time.perf_counter()
    wall_start = time.time()
    report = progress or (lambda stage, message: None)
    if timeout is not None and not timeout > 0:
        raise InputError(f"timeout must be positive, got {timeout}")
    if jobs < 1:
        raise InputError(f"jobs must be at least 1, got {jobs}")
    if scheduler_min_segments < 1:
        raise InputError(f"scheduler_min_segments must be at least 1, got {scheduler_min_segments}")
    for name, value in (("attempt_conflicts", attempt_conflicts), ("size_conflicts", size_conflicts)):
        if value is not None and value < 1:
            raise InputError(f"{name} must be a positive number of conflicts, got {value}")
    # The detector starts no further RANSAC run after FRONTEND_SHARE of the timeout and
    # stops the one in progress at FRONTEND_CUTOFF_SHARE.
    front_deadline = None if timeout is None else wall_start + FRONTEND_SHARE * timeout
    front_cutoff = None if timeout is None else wall_start + FRONTEND_CUTOFF_SHARE * timeout
    problem, mesh, timing, stats = load_input(model, seed=seed, frontend_options=frontend_options, progress=report,
                                              deadline=front_deadline, cutoff=front_cutoff)
    timing = {k: float(v) for k, v in timing.items() if k != "total"}
    # Keep 40% of the budget (at most 60 s) for simplification and the optimization pass:
    # on big models the pass gains more per second than CEGIS (model 068: 2617 -> 1355
    # nodes with 5 s for it, -> 931 with 30 s).
    deadline = None if timeout is None else wall_start + timeout - min(0.4 * timeout, 60.0)
    from ..encodings.template import literals_from_problem
    from .backend import get_backend

    effort = attempt_conflicts is not None and get_backend(backend).conflict_budget
    if not effort:
        attempt_conflicts = size_conflicts = None
    if attempt_time is None:
        attempt_time = 20.0 if effort else 2.0

    clock = time.perf_counter()
    literals = literals_from_problem(problem)
    timing["literals"] = time.perf_counter() - clock
    greedy = complement = None
    raws: dict[str, Node] = {}
    if greedy_path:
        clock = time.perf_counter()
        report("greedy", "Algorithm 1 cover of all positives, simplified and optimized")
        share = GREEDY_PASS_TIME if timeout is None else float(np.clip(GREEDY_PASS_SHARE * timeout, 1.0, GREEDY_PASS_TIME))

        def greedy_budget() -> float:  # the pass's share, but never past the timeout (at least 1 s)
            return share if timeout is None else float(np.clip(wall_start + timeout - time.time(), 1.0, share))

        raws["greedy"] = greedy_cover(problem, literals)
        greedy = _finish(raws["greedy"], problem, minimizer, seed, greedy_budget, solid_leaves)
        report("greedy", f"{greedy.nodes} nodes")
        if complement_path:
            report("greedy", "the box minus Algorithm 1's cover of all negatives, simplified and optimized")
            raws["complement"] = complement_cover(problem, literals)
            complement = _finish(raws["complement"], problem, minimizer, seed, greedy_budget, solid_leaves)
            report("greedy", f"{complement.nodes} nodes")
        timing["greedy"] = time.perf_counter() - clock
    clock = time.perf_counter()
    report("synth", f"{len(problem.positive)} positive / {len(problem.negative)} negative CITs, {len(literals.nodes)} literals")
    if scheduler and len(segment_groups(problem)) < scheduler_min_segments:
        scheduler = None  # too few parts to gain from the cluster
    options = DivideOptions(backend=backend, jobs=jobs, attempt_time=attempt_time, size_time=size_time,
                            max_leaves=max_leaves, deadline=deadline, seed=seed,
                            attempt_conflicts=attempt_conflicts, size_conflicts=size_conflicts,
                            scheduler=scheduler)
    # Divide and conquer over the positives ("cegis") and, with the complement path,
    # over the negatives ("complement-cegis": the box minus their cover). The side
    # whose greedy cover came out smaller (the positives' on a tie) goes first and gets
    # MAIN_SIDE_SHARE of the time left before the deadline, the other side the rest
    # (and whatever the first left).
    sides = ["cegis"]
    if complement is not None and len(problem.negative):
        sides = ["complement-cegis", "cegis"] if complement.nodes < greedy.nodes else ["cegis", "complement-cegis"]
    window = None if deadline is None else time.time()
    paths: dict[str, _Finished] = {}
    side_records: dict[str, tuple] = {}
    side_segments: dict[str, int] = {}
    for i, side in enumerate(sides):
        stop = deadline
        if deadline is not None and i + 1 < len(sides):
            stop = window + MAIN_SIDE_SHARE * max(deadline - window, 0.0)
        target = problem if side == "cegis" else swapped_problem(problem)
        raw, side_records[side] = divide_and_conquer(target, literals, dataclasses.replace(options, deadline=stop))
        side_segments[side] = len({int(v) for v in target.segments if v >= 0}) or 1
        fallback = "greedy"
        if side != "cegis":
            raw, fallback = box_minus(problem, raw), "complement"
        if fallback in raws and raw is raws[fallback]:
            # No CEGIS part made it in (no time was left): the same tree as that path's.
            report("simplify", f"divide and conquer gave the {fallback} cover itself: that path's result")
            paths[side] = greedy if fallback == "greedy" else complement
            continue
        if not np.array_equal(inside(raw, problem.points), problem.labels):  # pragma: no cover - a bug guard
            bad = [r.path for r in side_records[side] if r.status != "split"]
            report("synth", f"the union of part trees misclassifies CITs (parts {bad}); using Algorithm 1")
            raw = naive_tree(problem)

        def budget() -> float:  # what is left of the timeout when the optimization pass starts
            return 60.0 if timeout is None else float(np.clip(wall_start + timeout - time.time(), 3.0, 60.0))

        side_timing: dict = {}
        paths[side] = _finish(raw, problem, minimizer, seed, budget, solid_leaves, report=report, timing=side_timing)
        for key, value in side_timing.items():
            timing[key] = timing.get(key, 0.0) + value
    timing["synth"] = time.perf_counter() - clock - sum(timing.get(k, 0.0) for k in ("simplify", "optimize", "contract"))
    cegis = paths["cegis"]
    path, chosen = "cegis", cegis
    for name, other in (("complement-cegis", paths.get("complement-cegis")), ("greedy", greedy), ("complement", complement)):
        if other is not None and other.nodes < chosen.nodes:
            report("greedy", f"the {name} path's tree is smaller ({other.nodes} against {chosen.nodes} nodes): kept")
            path, chosen = name, other
    records = side_records.get(path, side_records["cegis"])
    if path not in side_records:
        records = [dataclasses.replace(r, used=False) for r in records]  # no part tree is in it
    tree, counts, optimization = chosen.tree, chosen.counts, chosen.optimization
    before_merge = node_count(tree)
    merge_info: dict = {}
    left = None if timeout is None else wall_start + timeout - time.time()
    if merge and (left is None or left > MERGE_MIN_TIME):
        from .merge import merge_terms

        clock = time.perf_counter()
        within = "" if left is None else f", within {left:.0f} s"
        report("merge", f"{before_merge} nodes; merging adjacent union terms (at most {MERGE_TRIES} attempts{within})")
        merged, merge_report = merge_terms(tree, problem, deadline=None if left is None else time.time() + left,
                                           max_tries=MERGE_TRIES, seed=seed)
        if merge_report.after < before_merge:
            if solid_leaves:
                merged = _contracted(merged, problem)
            report("merge", f"{before_merge} -> {node_count(merged)} nodes")
            tree = merged
        merge_info = {**merge_report.to_json(), "after": node_count(tree)}
        timing["merge"] = time.perf_counter() - clock
    before_fold = node_count(tree)
    folded = normalize(tree, fold_complements=True)  # the finished tree's compound complements
    if node_count(folded) < before_fold and np.array_equal(inside(folded, problem.points), problem.labels):
        report("simplify", f"{before_fold} -> {node_count(folded)} nodes: complements folded into differences")
        tree = folded
    clock = time.perf_counter()
    cit_errors = int(np.sum(inside(tree, problem.points) != problem.labels))
    volume_errors, checked, mesh_errors = (0, 0, 0)
    if mesh is not None and volume_samples > 0:
        report("validate", f"{volume_samples} volume samples")
        volume_errors, checked, mesh_errors = volume_check(tree, problem, mesh, volume_samples, seed)
    timing["validate"] = time.perf_counter() - clock
    timing["total"] = time.perf_counter() - start
    used = [r for r in records if r.used]
    metrics = {
        "nodes": node_count(tree),
        "primitives": leaf_count(tree),
        "path": path,
        "cegis_nodes": cegis.nodes,
        "complement_cegis_nodes": paths["complement-cegis"].nodes if "complement-cegis" in paths else None,
        "greedy_nodes": None if greedy is None else greedy.nodes,
        "complement_nodes": None if complement is None else complement.nodes,
        "nodes_before_simplify": counts[0],
        "nodes_before_optimize": counts[1],
        "nodes_before_contract": counts[2],
        "nodes_before_merge": before_merge,
        "nodes_before_fold": before_fold,
        "valid": cit_errors == 0 and volume_errors == 0,
        "cit_errors": cit_errors,
        "volume_samples": checked,
        "volume_errors": volume_errors,
        "volume_mesh_disagreements": mesh_errors,
        "segments": side_segments.get(path, side_segments["cegis"]),
        "parts": len(used),
        "optimal_segments": sum(r.optimal for r in used),
        "fallback_segments": sum(r.status == "fallback" for r in used),
        # Parts whose CEGIS attempt failed and whose own greedy cover beat the union of
        # their halves' trees: Algorithm-1 style covers too, counted apart.
        "greedy_parts": sum(r.status == "split" for r in used),
        "timed_out": any("time budget" in r.reason for r in records),
        "cluster_parts": sum(bool(r.worker) for r in records),
    }
    info = {"timing": timing, "frontend": stats,
            "options": {"seed": seed, "timeout": timeout, "backend": backend, "jobs": jobs,
                        "attempt_time": attempt_time, "size_time": size_time, "max_leaves": max_leaves,
                        "attempt_conflicts": attempt_conflicts, "size_conflicts": size_conflicts,
                        "minimizer": minimizer, "solid_leaves": solid_leaves, "scheduler": scheduler,
                        "greedy_path": greedy_path, "complement_path": greedy_path and complement_path,
                        "merge": merge},
            "optimization": optimization, "merge": merge_info}
    return Result(tree, problem, metrics, info, tuple(records)), mesh


# Above this many nodes the optimization pass compares trees by their plain node count:
# gathering a tree of n nodes costs about n / 3000 s (model 153's 10^4-node candidates
# took longer than the pass's whole budget).
GATHERED_COST_NODES = 6000


def optimize_result(tree: Node, problem: Problem, minimizer: str, *, seed: int = 0, rounds: int = 2,
                    samples: int = 20_000, time_limit: float = 30.0, solid_leaves: bool = False) -> tuple[Node, dict]:
    """``tree`` through the optimization pipeline, while that shrinks it and keeps every label.

    The tree's own halfspaces are sampled (``samples`` uniform points) together with
    the problem's CIT representatives, so every CIT of the problem is a CIT sample of
    the pipeline and the optimized tree keeps its label. A round whose result is not
    smaller, or (a bug guard) loses a label, ends the loop. With ``solid_leaves``,
    "smaller" is counted after planes are gathered into solids (:mod:`.contract`) for
    trees of at most ``GATHERED_COST_NODES`` nodes, and the minimizers cost their
    terms the same way.

    Returns
    -------
    tree : Node
    info : dict
        Node counts per round (gathered, with ``solid_leaves``), the minimizer, seconds.
    """
    from .contract import contract_solids
    from .pipeline import optimize_tree
    from .tree_sampling import sample_tree

    def cost(t: Node) -> int:
        nodes = node_count(t)
        if not solid_leaves or nodes > GATHERED_COST_NODES:
            return nodes  # an upper bound of the gathered count, for trees too big to gather often
        return node_count(contract_solids(t, problem.bbox))

    start = time.perf_counter()
    history = [cost(tree)]
    for round_ in range(rounds):
        left = time_limit - (time.perf_counter() - start)
        if round_ and left < 0.5 * time_limit:
            break  # a second round only while most of the budget is left
        try:
            sampled = sample_tree(tree, samples=samples, seed=seed + round_, extra_points=problem.points)
            if solid_leaves:
                sampled = dataclasses.replace(sampled, meta={**sampled.meta, "solid_leaves": True})
            out = optimize_tree(tree, minimizer=minimizer, seed=seed + round_, time_limit=max(0.5 * left, 1.0),
                                problem=sampled, cost=cost)
        except InputError:
            break
        candidate = _bounded(out.tree, problem)
        if cost(candidate) >= history[-1] or not np.array_equal(inside(candidate, problem.points), problem.labels):
            break
        tree = candidate
        history.append(cost(tree))
    return tree, {"minimizer": minimizer, "nodes": history, "seconds": time.perf_counter() - start}


@dataclasses.dataclass(frozen=True, eq=False)
class _Finished:
    """A raw tree after simplification, the optimization pass and contraction."""

    tree: Node
    counts: tuple[int, int, int]  # nodes before simplification, optimization, contraction
    optimization: dict

    @property
    def nodes(self) -> int:
        return node_count(self.tree)


def _finish(raw: Node, problem: Problem, minimizer, seed: int, budget, solid_leaves: bool, *,
            report=lambda stage, message: None, timing: dict | None = None) -> _Finished:
    """``raw`` (valid on every CIT) simplified, optimized and contracted: the last stages
    of ``synthesize``, for the CEGIS tree and for the greedy path's cover.

    ``budget()`` is the optimization pass's time limit, asked for when the pass starts.
    ``timing`` (optional) gets the seconds of ``simplify``, ``optimize`` and ``contract``.
    """
    timing = {} if timing is None else timing
    clock = time.perf_counter()
    report("simplify", f"{node_count(raw)} nodes before simplification")
    tree = _bounded(simplify(raw, problem.points, problem.labels, solids=problem.solids), problem)
    if not np.array_equal(inside(tree, problem.points), problem.labels):  # pragma: no cover - a bug guard
        report("simplify", "simplified tree lost a label; using Algorithm 1")
        tree = _bounded(naive_tree(problem), problem)
    timing["simplify"] = time.perf_counter() - clock
    clock = time.perf_counter()
    simplified = node_count(tree)
    optimization: dict = {}
    limit = 0.0
    if minimizer not in (None, "none"):
        report("optimize", f"{simplified} nodes; optimization pipeline with {minimizer}")
        limit = budget()
        tree, optimization = optimize_result(tree, problem, minimizer, seed=seed, time_limit=limit,
                                             solid_leaves=solid_leaves)
    timing["optimize"] = time.perf_counter() - clock
    clock = time.perf_counter()
    optimized = node_count(tree)
    if solid_leaves:
        report("contract", f"{optimized} nodes; planes into box and cylinder leaves")
        tree = _contracted(tree, problem)
    timing["contract"] = time.perf_counter() - clock
    if solid_leaves and minimizer not in (None, "none"):
        # The pass again, on the contracted tree, in what is left of its budget: its
        # box and cylinder leaves are new halfspace groupings the pass can exploit
        # (148: 67 -> 63 nodes, 144: 28 -> 25).
        clock = time.perf_counter()
        for _ in range(REPASS_ROUNDS):
            left = limit - timing["optimize"] - timing["contract"] - (time.perf_counter() - clock)
            if left < 1.0:
                break
            candidate, again = optimize_result(tree, problem, minimizer, seed=seed, time_limit=left, solid_leaves=True)
            candidate = _contracted(candidate, problem)
            if node_count(candidate) >= node_count(tree):
                break
            report("optimize", f"{node_count(tree)} -> {node_count(candidate)} nodes: the pass again on the contracted tree")
            optimization = {**optimization, "repass": [*optimization.get("repass", []), again["nodes"]]}
            tree = candidate
        timing["optimize"] += time.perf_counter() - clock
    return _Finished(tree, (node_count(raw), simplified, optimized), optimization)


# Rounds of clip absorption and contraction after the first contraction: each
# absorbed clip can leave planes and boxes of one frame side by side for the next
# contraction (081: 87 -> 85 -> 83 nodes).
CLIP_ROUNDS = 4


def _contracted(tree: Node, problem: Problem) -> Node:
    """``tree`` with its planes gathered into solid leaves and its clips absorbed
    (:func:`~csgsynth.synth.clip.absorb_clips`), if that is smaller and keeps every
    CIT's label."""
    from .clip import absorb_clips
    from .contract import contract_solids

    candidate = _bounded(contract_solids(tree, problem.bbox), problem)
    for _ in range(CLIP_ROUNDS):
        absorbed = absorb_clips(candidate)
        if node_count(absorbed) >= node_count(candidate):
            break
        again = _bounded(contract_solids(absorbed, problem.bbox), problem)
        candidate = again if node_count(again) < node_count(absorbed) else absorbed
    if node_count(candidate) < node_count(tree) and np.array_equal(inside(candidate, problem.points), problem.labels):
        return candidate
    return tree


def _bounded(tree: Node, problem: Problem) -> Node:
    """``tree`` clipped to the sampled box when it is unbounded (the clip is a node)."""
    box = bounds(tree)
    if box is not None and np.all(np.isfinite(box)):
        return tree
    return Intersection(sampled_box(problem), tree)


def volume_check(tree: Node, problem: Problem, mesh, n: int, seed: int, mesh_samples: int = 200_000) -> tuple[int, int, int]:
    """Seeded volume samples in pure CITs that the tree classifies against their label.

    Returns
    -------
    errors, checked, mesh_errors : int
        ``errors``: samples whose tree value differs from the label of their (pure)
        CIT; ``checked``: samples in pure CITs; ``mesh_errors``: of the first
        ``mesh_samples`` of those, samples whose tree value differs from the mesh's
        own inside test (nonzero where a CIT the front end saw as pure is not: a
        sampling limit of the front end, which no tree over these surfaces can fix;
        a diagnostic, so a subset: the winding numbers cost most of the check; with
        ``mesh_samples=0`` no mesh is needed and ``mesh_errors`` is 0).
    """
    from ..geometry.labels import label_points

    rng = np.random.default_rng([seed, 7])
    points = rng.uniform(problem.bbox[0], problem.bbox[1], (int(n), 3))
    index = match_signs(np.asarray(problem.signs, bool), sign_matrix(problem.surfaces, points))
    keep = index >= 0
    keep[keep] = np.asarray(problem.impurity)[index[keep]] == 0
    cit = index[keep]
    pts = points[keep]
    values = inside(tree, pts)
    errors = int(np.sum(values != np.asarray(problem.labels)[cit]))
    few = slice(0, int(mesh_samples))
    mesh_errors = int(np.sum(values[few] != label_points(mesh, pts[few]))) if mesh_samples > 0 else 0
    return errors, int(keep.sum()), mesh_errors


__all__ = ["DASK_MIN_SEGMENTS", "RESTART_MAX_SEGMENTS", "synthesize", "load_input", "optimize_result", "volume_check"]
