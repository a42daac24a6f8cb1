"""``csgsynth minimize TREE -o OUT``: the Friedrich et al. optimization pipeline on a tree.

Reads ``.scad`` or ``.json``, samples the tree's halfspaces, removes redundant nodes,
factors out dominant halfspaces, minimizes the remaining solid with ``--minimizer``
and writes the smaller tree (``.scad``, ``.json`` or a mesh). The output path is
checked before any work; the labels of every sample are unchanged.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "minimize",
        help="shrink a CSG tree (redundancy removal, dominant halfspaces, remaining-solid minimizer)",
        description="Optimize a CSG tree with the pipeline of Friedrich et al. 2020; see `csgsynth backends`.",
    )
    parser.add_argument("tree", help="CSG tree to read: .scad or .json")
    parser.add_argument("-o", "--output", required=True, help="file to write: .scad, .json or a mesh")
    parser.add_argument("--minimizer", default="setcover-sat", help="remaining-solid minimizer (default: setcover-sat)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=None, help="seconds for the minimizer (best so far after)")
    parser.add_argument("--samples", type=int, default=20_000, help="volume samples (default 20000)")
    parser.add_argument("--sampling", choices=("uniform", "hierarchical"), default="uniform")
    parser.add_argument("--redundancy", choices=("cit", "hierarchical", "none"), default="cit")
    parser.add_argument("--force", action="store_true", help="overwrite an existing output file")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..csg.treeio import MESH_FORMATS, TREE_FORMATS, read_tree, write_tree
    from ..errors import InputError
    from ..output import check_output_path
    from ..synth.minimizers import availability, get_minimizer
    from ..synth.pipeline import optimize_tree

    target = Path(args.output)
    if target.suffix.lower().lstrip(".") not in TREE_FORMATS + MESH_FORMATS:
        expected = ", ".join(f".{f}" for f in TREE_FORMATS + MESH_FORMATS)
        raise InputError(f"{target}: unknown output extension {target.suffix or '(none)'!r} (expected one of {expected})")
    check_output_path(target, args.force)
    get_minimizer(args.minimizer)
    ok, why = availability(args.minimizer)
    if not ok:
        raise InputError(f"minimizer {args.minimizer!r} is not available here: {why}")
    if args.samples < 1:
        raise InputError(f"--samples must be positive, got {args.samples}")
    if args.time_limit is not None and not args.time_limit > 0:
        raise InputError(f"--time-limit must be positive, got {args.time_limit}")
    tree = read_tree(args.tree)
    result = optimize_tree(
        tree,
        minimizer=args.minimizer,
        redundancy=args.redundancy,
        sampling=args.sampling,
        samples=args.samples,
        seed=args.seed,
        time_limit=args.time_limit,
    )
    write_tree(result.tree, target, force=args.force)
    timing = " ".join(f"{k}={v:.3f}s" for k, v in result.timing.items())
    print(
        f"{args.tree}: {result.input_nodes} -> {result.nodes} nodes ({result.chosen}; "
        f"{len(result.decomposition.chain)} dominant halfspaces; valid on {len(result.problem.labels)} CITs: "
        f"{'yes' if result.valid else 'NO'}) -> {target}",
    )
    print(f"timing: {timing}", file=sys.stderr)
    return 0 if result.valid else 1
