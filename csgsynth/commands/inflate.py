"""``csgsynth inflate TREE -o OUT``: make a tree redundant (Friedrich et al. 6.1).

Applies the CSI, DNI, DLI, ALI and GRI operators with the settings of the paper's
data set 1 or 2 (or ``--iterations`` / ``--weights``); the solid is unchanged, so the
input's size bounds the inflated tree's minimum.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "inflate",
        help="add redundant nodes to a CSG tree without changing its solid",
        description="Inflate a CSG tree with the operators of Friedrich et al. 2020 (CSI DNI DLI ALI GRI).",
    )
    parser.add_argument("tree", help="CSG tree to read: .scad or .json")
    parser.add_argument("-o", "--output", required=True, help="file to write: .scad or .json")
    parser.add_argument("--data-set", choices=("1", "2"), default="1", help="the paper's settings (default 1)")
    parser.add_argument("--iterations", type=int, default=None, help="override N_iter")
    parser.add_argument(
        "--weights", type=float, nargs=5, default=None, metavar=("CSI", "DNI", "DLI", "ALI", "GRI"),
        help="override the operator probabilities",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--force", action="store_true", help="overwrite an existing output file")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from ..csg.treeio import TREE_FORMATS, read_tree, write_tree
    from ..errors import InputError
    from ..output import check_output_path
    from ..synth.inflate import DATA_SETS, inflate

    target = Path(args.output)
    if target.suffix.lower().lstrip(".") not in TREE_FORMATS:
        raise InputError(f"{target}: inflate writes .scad or .json, not {target.suffix or '(none)'!r}")
    check_output_path(target, args.force)
    settings = DATA_SETS[args.data_set]
    if args.iterations is not None:
        settings = dataclasses.replace(settings, iterations=args.iterations)
    if args.weights is not None:
        settings = dataclasses.replace(settings, weights=tuple(args.weights))
    tree = read_tree(args.tree)
    result = inflate(tree, settings, seed=args.seed)
    write_tree(result.tree, target, force=args.force)
    print(f"{args.tree}: {result.original_nodes} -> {result.nodes} nodes ({' '.join(result.operations)}) -> {target}")
    return 0
