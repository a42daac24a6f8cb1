"""``csgsynth convert IN OUT``: a CSG tree from one file format to another.

Reads ``.scad`` or ``.json``; writes ``.scad``, ``.json`` or a mesh (``.stl``, ``.obj``,
``.off``, ``.ply``, ``.3mf``). The output path is checked before reading, an existing
file is replaced only with ``--force``, and the write is atomic.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "convert",
        help="convert a CSG tree between .scad, .json and mesh formats",
        description=(
            "Convert a CSG tree (.scad, .json) into .scad, .json or a mesh (.stl .obj .off .ply .3mf). "
            "SCAD and JSON round-trip exactly through csgsynth."
        ),
    )
    parser.add_argument("source", help="CSG tree to read: .scad or .json")
    parser.add_argument("target", help="file to write: .scad, .json, .stl, .obj, .off, .ply or .3mf")
    parser.add_argument("--force", action="store_true", help="overwrite an existing output file")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..csg.evaluate import node_count
    from ..csg.treeio import MESH_FORMATS, TREE_FORMATS, read_tree, write_tree
    from ..errors import InputError
    from ..output import check_output_path

    target = Path(args.target)
    if target.suffix.lower().lstrip(".") not in TREE_FORMATS + MESH_FORMATS:
        expected = ", ".join(f".{f}" for f in TREE_FORMATS + MESH_FORMATS)
        raise InputError(f"{target}: unknown output extension {target.suffix or '(none)'!r} (expected one of {expected})")
    check_output_path(target, args.force)
    tree = read_tree(args.source)
    write_tree(tree, target, force=args.force)
    print(f"{args.source} -> {target} ({node_count(tree)} nodes)")
    return 0
