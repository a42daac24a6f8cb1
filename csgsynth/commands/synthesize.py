"""``csgsynth synthesize MODEL -o OUT``: a compact CSG tree for a mesh, SCAD model or problem.

MODEL is a mesh (``.off .stl .obj .ply``), a CSG tree (``.scad``, ``.json``; it is
meshed and treated as an input mesh) or a saved problem (``.json`` of kind
``csgsynth.problem``). OUT is ``.scad``, ``.json`` or a mesh format, or ``.bsh.json``
for the boundary-sampled halfspaces of the tree (:mod:`csgsynth.bsh`; ``--bsh PATH``
writes that as well as a tree), so mesh -> CSG -> BSH is one command. The tree goes
through the optimization pipeline of Friedrich et al. with ``--minimizer`` (default
``setcover-sat``; ``none`` skips it), and its planes are gathered into box and
capped-cylinder leaves (``--plane-leaves`` keeps one leaf per plane) before any
output. Progress goes to stderr; a summary (nodes, primitives, validity, time per
stage) to stdout. Every output path is
checked before any work, and written atomically (existing files only with ``--force``).
Exit status 1 when a BSH was written that does not reproduce the tree on its grid.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .detect import NOISE_HELP, RESIDUAL_CHOICES, RESIDUAL_HELP, SLOT_HELP, frontend_options, noise_level

BSH_SUFFIX = ".bsh.json"


def register(subparsers) -> None:
    from ..synth.backend import backend_names  # names only: no solver is imported

    parser = subparsers.add_parser(
        "synthesize",
        help="synthesize a compact CSG tree for a mesh or model",
        description="Detect primitives, build CITs, synthesize per segment (CEGIS with SAT, SMT, QUBO or GA), "
                    "simplify, optimize (Friedrich et al.), validate; write the tree and/or its BSH.",
    )
    parser.add_argument("model", help="mesh (.off .stl .obj .ply), tree (.scad .json), problem (.json) "
                        "or point cloud (.xyz .pcd, .ply without faces; the [scan] extra)")
    parser.add_argument("-o", "--output", required=True,
                        help="tree to write: .scad, .json, .stl, .obj, .off, .ply, .3mf; or .bsh.json for its BSH")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random step (default 0)")
    parser.add_argument("--timeout", type=float, default=None,
                        help="wall budget in seconds for front end, synthesis and simplification; unfinished "
                             "segments fall back to Algorithm 1 (validation, if any, runs after)")
    parser.add_argument("--backend", choices=backend_names(), default="sat",
                        help="CEGIS solver: sat (CaDiCaL), smt (z3), qubo (simulated annealing, SAT fallback), "
                             "ga (genetic algorithm; no optimality proofs) (default sat)")
    parser.add_argument("--minimizer", default="setcover-sat",
                        help="remaining-solid minimizer of the optimization pipeline run on the synthesized tree "
                             "(see `csgsynth backends`; default setcover-sat; none: skip the pipeline)")
    parser.add_argument("--plane-leaves", action="store_true",
                        help="keep one leaf per plane halfspace (default: planes are gathered into box and capped-"
                             "cylinder leaves, as InverseCSG's cubes and cylinders; the solid is the same)")
    parser.add_argument("--no-greedy-path", action="store_true",
                        help="CEGIS over the positives only (default: Algorithm 1's greedy covers of all positives "
                             "and of all negatives, and a CEGIS cover of the negatives, each subtracted from the box, "
                             "are tried too, and the smallest tree kept)")
    parser.add_argument("--no-complement-path", action="store_true",
                        help="cover the positives only (no box minus a greedy or CEGIS cover of the negatives)")
    parser.add_argument("--no-merge", action="store_true",
                        help="keep the chosen tree's union terms as they are (default: groups of two or three "
                             "adjacent terms are merged into smaller single terms where CEGIS finds one)")
    parser.add_argument("--bsh", default=None, metavar="PATH",
                        help="also write the BSH (boundary-sampled halfspaces) of the tree here (.json)")
    parser.add_argument("--bsh-resolution", type=int, default=64,
                        help="BSH grid of about RESOLUTION**3 voxels (default 64)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes for the segments (default 1)")
    parser.add_argument("--attempt-time", type=float, default=None,
                        help="seconds per CEGIS attempt before a split (default 2; a 20 s safety net when "
                             "--attempt-conflicts applies)")
    parser.add_argument("--attempt-conflicts", type=int, default=20_000,
                        help="effort per CEGIS attempt in SAT conflicts (sat backend; default 20000, half of it "
                             "per leaf count): the tree then does not depend on the machine's speed; 0: use "
                             "wall-clock budgets")
    parser.add_argument("--noise", type=noise_level, default=None, metavar="FRACTION", help=NOISE_HELP)
    parser.add_argument("--residual-surfaces", choices=tuple(RESIDUAL_CHOICES), default=None, help=RESIDUAL_HELP)
    parser.add_argument("--slot-planes", action="store_true", help=SLOT_HELP)
    parser.add_argument("--restarts", type=int, default=0,
                        help="on a problem of at most --restart-max-segments HAC segments, whole runs again with "
                             "seeds SEED+1 ... SEED+N (front end too), keeping the smallest valid tree; with --jobs > 1 "
                             "side by side (default 0)")
    parser.add_argument("--restart-max-segments", type=int, default=10,
                        help="largest problem, in HAC segments, that --restarts applies to (default 10)")
    parser.add_argument("--volume-samples", type=int, default=1_000_000, help="validation samples (0: skip)")
    parser.add_argument("--report", default=None, help="also write the result's metrics as JSON here")
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..csg.treeio import MESH_FORMATS, TREE_FORMATS, write_tree
    from ..errors import InputError
    from ..output import check_output_path, write_text
    from ..synth.run import synthesize

    target = Path(args.output)
    bsh_target = target if target.name.lower().endswith(BSH_SUFFIX) else None
    tree_target = target if bsh_target is None else None
    if bsh_target is None and target.suffix.lower().lstrip(".") not in TREE_FORMATS + MESH_FORMATS:
        expected = ", ".join([f".{f}" for f in TREE_FORMATS + MESH_FORMATS] + [BSH_SUFFIX])
        raise InputError(f"{target}: unknown output extension {target.suffix or '(none)'!r} (expected one of {expected})")
    if args.bsh is not None:
        if bsh_target is not None:
            raise InputError(f"{target} is already the BSH output; --bsh names a second one (drop one of them)")
        if Path(args.bsh).suffix.lower() != ".json":
            raise InputError(f"--bsh {args.bsh}: a BSH file is JSON (use e.g. {Path(args.bsh).stem}{BSH_SUFFIX})")
        bsh_target = Path(args.bsh)
    outputs = [p for p in (tree_target, bsh_target, args.report and Path(args.report)) if p]
    if len({p.resolve() for p in outputs}) < len(outputs):
        raise InputError(f"two outputs name the same file: {', '.join(map(str, outputs))}")
    for path in outputs:
        check_output_path(path, args.force)
    minimizer = _minimizer(args.minimizer)
    options = frontend_options(args.noise, args.residual_surfaces, args.slot_planes)
    if bsh_target is not None and args.bsh_resolution < 8:
        raise InputError(f"--bsh-resolution must be at least 8, got {args.bsh_resolution}")
    if not Path(args.model).exists():
        raise InputError(f"model not found: {args.model}")
    start = time.perf_counter()

    def progress(stage: str, message: str) -> None:
        print(f"[{time.perf_counter() - start:7.1f}s] {stage}: {message}", file=sys.stderr, flush=True)

    result = synthesize(args.model, seed=args.seed, timeout=args.timeout, backend=args.backend, jobs=args.jobs,
                        attempt_time=args.attempt_time, minimizer=minimizer,
                        attempt_conflicts=args.attempt_conflicts or None,
                        size_conflicts=(args.attempt_conflicts // 2) or None, solid_leaves=not args.plane_leaves,
                        volume_samples=args.volume_samples, greedy_path=not args.no_greedy_path,
                        complement_path=not args.no_complement_path, merge=not args.no_merge,
                        frontend_options=options, progress=progress, restarts=args.restarts,
                        restart_max_segments=args.restart_max_segments)
    generation = None
    if bsh_target is not None:
        from ..bsh.generate import bsh_from_tree

        progress("bsh", f"boundary samples of the {result.metrics['nodes']}-node tree")
        generation = bsh_from_tree(result.tree, resolution=args.bsh_resolution)
    # Everything is computed before the first file is written.
    if tree_target is not None:
        write_tree(result.tree, tree_target, force=args.force, bound=result.problem.bbox)
    if generation is not None:
        generation.bsh.save(bsh_target, force=args.force)
    if args.report:
        write_text(args.report, json.dumps(result.to_json(), indent=1, default=str) + "\n", force=args.force)
    print(result.summary())
    if generation is not None:
        grid = "x".join(map(str, generation.solid.arrangement.grid.shape))
        print(f"bsh {len(generation.bsh.halfspaces)} halfspaces, {len(generation.bsh.samples)} samples, "
              f"{'reproduces' if generation.reproduced else 'does NOT reproduce'} the tree on a {grid} grid")
    for path in (tree_target, bsh_target):
        if path is not None:
            print(f"wrote {path}")
    return 0 if generation is None or generation.reproduced else 1


def _minimizer(name: str) -> str | None:
    """The minimizer to run (None for ``none``); InputError when unknown or missing here."""
    from ..errors import InputError
    from ..synth.minimizers import availability, get_minimizer

    if name.lower() == "none":
        return None
    get_minimizer(name)
    ok, why = availability(name)
    if not ok:
        raise InputError(f"minimizer {name!r} cannot run here: {why}")
    return name
