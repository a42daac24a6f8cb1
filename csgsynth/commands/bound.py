"""``csgsynth bound MODEL [--tree TREE]``: a proven lower bound on the node count.

Builds the model's problem as ``synthesize`` does (or reads a saved one) and refutes
leaf counts from two upward over every box, capped cylinder, solid candidate and
halfspace its surfaces bound (:func:`csgsynth.synth.bound.node_lower_bound`). With
``--tree`` (a tree of the same model, e.g. ``synthesize``'s output), up to one leaf
less than it: "minimal" then means no smaller tree over that vocabulary classifies
every CIT as labelled.
"""

from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bound",
        help="a proven lower bound on the nodes of any tree that fits a model's CITs",
        description=__doc__.splitlines()[0].split(": ", 1)[1],
    )
    parser.add_argument("model", help="mesh, tree, saved problem or point cloud, as for `synthesize`")
    parser.add_argument("--tree", help="a tree of the model (.scad/.json): bound up to one leaf less than it")
    parser.add_argument("--max-leaves", type=int, default=None,
                        help="refute leaf counts up to this one (default: the tree's leaves minus one, else 8)")
    parser.add_argument("--time", type=float, default=600.0, help="seconds of solving (default 600)")
    parser.add_argument("--seed", type=int, default=0, help="front-end seed (the problem synthesize builds)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..csg.evaluate import inside, leaf_count, node_count
    from ..errors import InputError
    from ..synth.bound import node_lower_bound, solid_vocabulary
    from ..synth.run import load_input

    if not args.time > 0:
        raise InputError(f"--time must be positive, got {args.time}")
    tree = None
    if args.tree:
        from ..csg.treeio import read_tree

        tree = read_tree(args.tree)
    problem, _, _, _ = load_input(args.model, seed=args.seed,
                                  progress=lambda stage, message: print(f"[{stage}] {message}", file=sys.stderr))
    if tree is not None:
        wrong = int(np.sum(inside(tree, problem.points) != problem.labels))
        print(f"{args.tree}: {node_count(tree)} nodes, {leaf_count(tree)} leaves, "
              f"{wrong} of {len(problem.labels)} CITs misclassified")
    max_leaves = args.max_leaves
    if max_leaves is None:
        max_leaves = node_count(tree) // 2 if tree is not None else 8
    if max_leaves < 1:
        raise InputError(f"--max-leaves must be at least 1, got {max_leaves}")
    vocab = solid_vocabulary(problem)
    print(f"vocabulary: {vocab.values.shape[1]} distinct leaf columns over {len(problem.labels)} CITs", file=sys.stderr)
    bound = node_lower_bound(problem, max_leaves, time_limit=args.time, seed=args.seed, vocabulary=vocab)
    if bound.status == "found":
        print(f"a tree of {bound.found_leaves} leaves ({node_count(bound.found)} nodes) fits every CIT; "
              f"none with fewer leaves ({bound.seconds:.1f} s)")
    else:
        why = "proven" if bound.status == "proven" else f"time limit reached ({args.time:g} s); proven so far"
        print(f"every tree over the vocabulary that fits the CITs has at least {bound.leaves} leaves, "
              f"{bound.nodes} nodes: {why} ({bound.seconds:.1f} s)")
        if tree is not None and bound.status == "proven" and bound.nodes >= node_count(tree):
            print(f"{args.tree} is minimal over the vocabulary")
    return 0
