"""``csgsynth synthesize MODEL -o OUT``: a compact CSG tree for a mesh, SCAD model or problem.

MODEL is a mesh (``.off .stl .obj .ply``), a CSG tree (``.scad``, ``.json``; it is
meshed and treated as an input mesh) or a saved problem (``.json`` of kind
``csgsynth.problem``). OUT is ``.scad``, ``.json`` or a mesh format. Progress goes to
stderr; a summary (nodes, primitives, validity, time per stage) to stdout. The output
path is checked before any work, and written atomically.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "synthesize",
        help="synthesize a compact CSG tree for a mesh or model",
        description="Detect primitives, build CITs, synthesize per segment (CEGIS with SAT/SMT), simplify, validate.",
    )
    parser.add_argument("model", help="mesh (.off .stl .obj .ply), tree (.scad .json) or problem (.json)")
    parser.add_argument("-o", "--output", required=True, help="tree to write: .scad, .json, .stl, .obj, .off, .ply, .3mf")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random step (default 0)")
    parser.add_argument("--timeout", type=float, default=None,
                        help="wall budget in seconds for front end, synthesis and simplification; unfinished "
                             "segments fall back to Algorithm 1 (validation, if any, runs after)")
    parser.add_argument("--backend", choices=("sat", "smt", "qubo"), default="sat", help="solver backend (default sat)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes for the segments (default 1)")
    parser.add_argument("--attempt-time", type=float, default=8.0, help="seconds per CEGIS attempt before a split")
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
    if target.suffix.lower().lstrip(".") not in TREE_FORMATS + MESH_FORMATS:
        expected = ", ".join(f".{f}" for f in TREE_FORMATS + MESH_FORMATS)
        raise InputError(f"{target}: unknown output extension {target.suffix or '(none)'!r} (expected one of {expected})")
    check_output_path(target, args.force)
    if args.report:
        check_output_path(args.report, args.force)
    if not Path(args.model).exists():
        raise InputError(f"model not found: {args.model}")
    start = time.perf_counter()

    def progress(stage: str, message: str) -> None:
        print(f"[{time.perf_counter() - start:7.1f}s] {stage}: {message}", file=sys.stderr, flush=True)

    result = synthesize(args.model, seed=args.seed, timeout=args.timeout, backend=args.backend, jobs=args.jobs,
                        attempt_time=args.attempt_time, volume_samples=args.volume_samples, progress=progress)
    write_tree(result.tree, target, force=args.force, bound=result.problem.bbox)
    if args.report:
        write_text(args.report, json.dumps(result.to_json(), indent=1, default=str) + "\n", force=args.force)
    print(result.summary())
    print(f"wrote {target}")
    return 0
