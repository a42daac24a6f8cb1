"""``csgsynth info MODEL``: what a mesh or a CSG tree file holds.

For a mesh: faces, vertices, shells, volume, area, bounding box, and whether it is a
closed solid (a mesh that is not is refused with the reason). For a SCAD/JSON tree:
nodes, leaves, depth, primitives by kind, and the same figures for its meshed solid.
A compact table by default, ``--json`` for machines.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections import Counter

import numpy as np


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "info",
        help="describe a mesh (.off .stl .obj .ply) or a CSG tree (.scad .json)",
        description="Describe a mesh or a CSG tree: size, volume, bounding box; nodes and primitives for trees.",
    )
    parser.add_argument("model", help="mesh (.off, .stl, .obj, .ply) or CSG tree (.scad, .json)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    parser.add_argument(
        "--min-fragments", type=positive_int, default=None, metavar="N",
        help="mesh a tree's round primitives with at least N fragments per circle",
    )
    parser.add_argument(
        "--max-faces", type=positive_int, default=None, metavar="N",
        help="refuse meshes with more faces (default 2,000,000)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..geometry.io import DEFAULT_MAX_FACES, load_model

    notes_on_stderr()
    model = load_model(args.model, max_faces=args.max_faces or DEFAULT_MAX_FACES, min_fragments=args.min_fragments)
    facts = describe(model)
    if args.json:
        print(json.dumps(facts, indent=2))
    else:
        print(format_table(facts))
    return 0


def describe(model) -> dict:
    """Facts about a loaded model as plain JSON data.

    Parameters
    ----------
    model : csgsynth.geometry.io.Model

    Returns
    -------
    facts : dict
        ``path``, ``kind`` ("mesh" or "tree"), ``mesh`` (faces, vertices, shells,
        volume, area, bbox ``{"min", "max", "size"}``, closed), and for trees ``tree``
        (nodes, leaves, depth, primitives by kind, surfaces).
    """
    mesh = model.mesh
    lo, hi = np.asarray(mesh.bounds, dtype=float)
    facts = {
        "path": str(model.path),
        "kind": "mesh" if model.tree is None else "tree",
        "mesh": {
            "faces": int(len(mesh.faces)),
            "vertices": int(len(mesh.vertices)),
            "shells": int(mesh.body_count),
            "volume": float(mesh.volume),
            "area": float(mesh.area),
            "bbox": {"min": lo.tolist(), "max": hi.tolist(), "size": (hi - lo).tolist()},
            "closed": bool(mesh.is_watertight and mesh.is_winding_consistent),
            "euler_number": int(mesh.euler_number),
        },
    }
    if model.tree is not None:
        from ..csg.evaluate import depth, leaf_count, node_count, primitives, surfaces

        tree = model.tree
        kinds = Counter(p.kind for p in primitives(tree))
        facts["tree"] = {
            "nodes": node_count(tree),
            "leaves": leaf_count(tree),
            "depth": depth(tree),
            "primitives": dict(sorted(kinds.items())),
            "surfaces": len(surfaces(tree)),
        }
    return facts


def format_table(facts: dict) -> str:
    """The facts of :func:`describe` as a compact two-column table."""
    mesh = facts["mesh"]
    rows = [("model", f"{facts['path']} ({facts['kind']})")]
    if "tree" in facts:
        tree = facts["tree"]
        kinds = ", ".join(f"{n} {k}" for k, n in tree["primitives"].items()) or "none"
        rows += [
            ("nodes", f"{tree['nodes']} ({tree['leaves']} leaves, depth {tree['depth']})"),
            ("primitives", f"{sum(tree['primitives'].values())} distinct: {kinds}"),
            ("surfaces", str(tree["surfaces"])),
        ]
    size = mesh["bbox"]["size"]
    rows += [
        ("volume", f"{mesh['volume']:.6g}" + (" (meshed)" if "tree" in facts else "")),
        ("area", f"{mesh['area']:.6g}"),
        ("bbox", f"{_vec(mesh['bbox']['min'])} .. {_vec(mesh['bbox']['max'])}"),
        ("size", " x ".join(f"{s:.6g}" for s in size)),
        ("mesh", f"{mesh['faces']} faces, {mesh['vertices']} vertices, {mesh['shells']} shell(s), "
                 f"euler {mesh['euler_number']}"),
        ("closed", "yes" if mesh["closed"] else "no"),
    ]
    width = max(len(key) for key, _ in rows)
    return "\n".join(f"{key:<{width}}  {value}" for key, value in rows)


def notes_on_stderr() -> None:
    """Show warnings (repairs while loading, ...) as one ``csgsynth: note:`` line each."""

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"csgsynth: note: {' '.join(str(message).split())}", file=sys.stderr)

    warnings.showwarning = show


def _vec(values) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value
