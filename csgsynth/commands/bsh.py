"""``csgsynth bsh TREE -o shape.bsh.json`` and ``csgsynth bsh-extract shape.bsh.json -o out.stl``."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError
from ..output import atomic_output, check_output_path

MESH_SUFFIXES = (".stl", ".off", ".ply", ".obj")


def register(subparsers) -> None:
    make = subparsers.add_parser("bsh", help="convert a CSG tree (.scad/.json) to boundary-sampled halfspaces")
    make.add_argument("tree", help="input tree: OpenSCAD (.scad) or csgsynth tree JSON (.json)")
    make.add_argument("-o", "--output", required=True, help="output BSH JSON (e.g. shape.bsh.json)")
    make.add_argument("--resolution", type=int, default=64, help="grid of about RESOLUTION**3 voxels (default 64)")
    make.add_argument("--beam", type=int, default=1, help="beam width K of the extraction (the paper: 1)")
    make.add_argument("--dims", type=int, choices=(2, 3), default=3, help="2 for a tree of lines and circles")
    make.add_argument("--force", action="store_true", help="overwrite the output")
    make.set_defaults(func=run_bsh)

    extract = subparsers.add_parser("bsh-extract", help="extract the solid of a BSH JSON file")
    extract.add_argument("bsh", help="input BSH JSON")
    extract.add_argument("-o", "--output", required=True, help="output: mesh (.stl/.off/.ply/.obj) or tree (.scad/.json)")
    extract.add_argument("--beam", type=int, default=1, help="beam width K (the paper: 1)")
    extract.add_argument(
        "--mesher",
        choices=("auto", "csg", "voxel"),
        default="auto",
        help="mesh the union of cell terms with manifold3d (csg), the inside voxels (voxel), "
        "or csg when that tree is exact and voxel otherwise (auto)",
    )
    extract.add_argument("--force", action="store_true", help="overwrite the output")
    extract.set_defaults(func=run_extract)


def _read_tree(path: str):
    try:
        from ..csg.treeio import read_tree
    except ImportError:  # the generic reader is not there yet: SCAD only
        if Path(path).suffix.lower() != ".scad":
            raise InputError(f"cannot read {path}: only .scad trees are supported here") from None
        from ..csg.scad import read_scad as read_tree
    return read_tree(path)


def run_bsh(args) -> int:
    from ..bsh.generate import bsh_from_tree

    check_output_path(args.output, args.force)
    tree = _read_tree(args.tree)
    gen = bsh_from_tree(tree, resolution=args.resolution, dims=args.dims, beam_width=args.beam)
    gen.bsh.save(args.output, force=args.force)
    print(
        f"{args.output}: {len(gen.bsh.halfspaces)} halfspaces, {len(gen.bsh.samples)} samples "
        f"(components {gen.components}, patches {gen.patches}), "
        f"{'reproduced' if gen.reproduced else 'NOT reproduced'} on a {'x'.join(map(str, gen.solid.arrangement.grid.shape))} grid",
        file=sys.stderr,
    )
    return 0 if gen.reproduced else 1


def run_extract(args) -> int:
    from ..bsh.format import Bsh
    from ..bsh.solid import extract_bsh

    out = check_output_path(args.output, args.force)
    suffix = out.suffix.lower()
    if suffix not in MESH_SUFFIXES + (".scad", ".json"):
        raise InputError(f"unknown output type {suffix!r}: use one of {', '.join(MESH_SUFFIXES + ('.scad', '.json'))}")
    solid = extract_bsh(Bsh.load(args.bsh), beam_width=args.beam)
    ext = solid.extraction
    ambiguous = solid.ambiguous_terms()
    print(
        f"{args.bsh}: {int(solid.labels.sum())} of {solid.arrangement.n_cells} cells inside, "
        f"{ext.missing} samples missed, sample-connected: {ext.sample_connected}, "
        f"{ext.cuts} graph cuts, {ext.steps} search steps",
        file=sys.stderr,
    )
    if suffix in (".scad", ".json"):
        if ambiguous:
            print(f"warning: {ambiguous} sign vectors hold both inside and outside cells: the tree is not exact", file=sys.stderr)
        _write_tree(solid.cell_tree(), out, args.force)
        return 0
    mesher = args.mesher
    if mesher == "auto":
        mesher = "voxel" if ambiguous else "csg"
    if mesher == "csg":
        from ..csg.mesh import to_trimesh

        mesh = to_trimesh(solid.cell_tree(), bound=solid.domain())
    else:
        mesh = solid.voxel_mesh()
    print(f"mesher: {mesher}", file=sys.stderr)
    with atomic_output(out, args.force) as tmp:
        mesh.export(str(tmp), file_type=suffix[1:])
    return 0


def _write_tree(tree, out: Path, force: bool) -> None:
    from ..csg.treeio import write_tree

    write_tree(tree, out, force=force)
