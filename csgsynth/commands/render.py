"""``csgsynth render TREE -o OUT``: mesh a CSG tree (.scad, .json) into a mesh file.

The output path is checked before any work (its directory must exist; an existing
file is replaced only with ``--force``) and written atomically, so a failed run
leaves nothing behind.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError
from .info import positive_int, notes_on_stderr

# Mesh formats render writes (trimesh exporters).
OUTPUT_FORMATS = ("stl", "obj", "off", "ply")
INPUT_FORMATS = ("scad", "json")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "render",
        help="mesh a CSG tree (.scad, .json) into .stl/.obj/.off/.ply",
        description="Mesh a CSG tree with manifold3d's exact booleans and write a closed triangle mesh.",
    )
    parser.add_argument("tree", help="CSG tree: OpenSCAD program (.scad) or csgsynth JSON (.json)")
    parser.add_argument("-o", "--output", required=True, help="output mesh: .stl, .obj, .off or .ply")
    parser.add_argument(
        "--min-fragments", type=positive_int, default=None, metavar="N",
        help="use at least N fragments per circle (a finer mesh of the same tree)",
    )
    parser.add_argument("--force", action="store_true", help="overwrite an existing output file")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..output import atomic_output, check_output_path

    notes_on_stderr()
    out = Path(args.output)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in OUTPUT_FORMATS:
        known = ", ".join(f".{f}" for f in OUTPUT_FORMATS)
        raise InputError(f"{out}: unknown output extension {out.suffix or '(none)'!r} (expected one of {known})")
    check_output_path(out, args.force)
    source = Path(args.tree)
    if source.suffix.lower().lstrip(".") not in INPUT_FORMATS:
        raise InputError(f"{source}: render takes a CSG tree (.scad or .json), not {source.suffix or 'a file without extension'!r}")

    from ..csg.mesh import to_trimesh
    from ..csg.treeio import read_tree

    tree = read_tree(source)
    mesh = to_trimesh(tree, min_fragments=args.min_fragments)
    if len(mesh.faces) == 0:
        raise InputError(f"{source}: the tree is empty (zero volume); nothing to render")
    with atomic_output(out, args.force) as tmp:
        mesh.export(str(tmp), file_type=fmt)
    print(
        f"csgsynth: wrote {out}: {len(mesh.faces)} faces, volume {float(mesh.volume):.6g}",
        file=sys.stderr,
    )
    return 0
