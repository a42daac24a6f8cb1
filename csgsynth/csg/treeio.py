"""Reading and writing CSG tree files, by extension.

Readable: ``.scad`` (OpenSCAD) and ``.json`` (csgsynth tree JSON). Writable: the same,
and the mesh formats ``.stl``, ``.obj``, ``.off``, ``.ply``, ``.3mf`` (the tree meshed
by :func:`csgsynth.csg.mesh.to_trimesh`). Outputs are written atomically and never
over an existing file unless ``force`` is true.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import CsgsynthError, InputError
from .tree import Node

TREE_FORMATS = ("scad", "json")
MESH_FORMATS = ("stl", "obj", "off", "ply", "3mf")


def _format(path: Path, known: tuple[str, ...], what: str) -> str:
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in known:
        expected = ", ".join(f".{f}" for f in known)
        raise InputError(f"{path}: cannot {what} {path.suffix or 'a file without extension'!r} (expected one of {expected})")
    return fmt


def read_text(path: str | Path) -> str:
    """The UTF-8 text of an input file; InputError naming the file if it cannot be read."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"no such file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path}: {exc}") from None


def read_tree(path: str | Path) -> Node:
    """The CSG tree stored in ``path`` (``.scad`` or ``.json``)."""
    path = Path(path)
    fmt = _format(path, TREE_FORMATS, "read a CSG tree from")
    if fmt == "scad":
        from .scad import read_scad

        return read_scad(path)
    from .serialize import loads

    text = read_text(path)
    try:
        return loads(text)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def write_tree(tree: Node, path: str | Path, *, force: bool = False, bound=None) -> Path:
    """Write ``tree`` to ``path``: ``.scad``, ``.json``, or a mesh (``.stl .obj .off .ply .3mf``).

    Parameters
    ----------
    tree : Node
    path : str or Path
    force : bool
        Replace an existing file.
    bound : (2, 3) float, optional
        Passed to the SCAD writer (the region OpenSCAD must reproduce) and the mesher.

    Returns
    -------
    path : Path
    """
    from ..output import atomic_output, check_output_path, write_text

    path = Path(path)
    fmt = _format(path, TREE_FORMATS + MESH_FORMATS, "write a CSG tree as")
    check_output_path(path, force)
    if fmt == "scad":
        from .scad_writer import write_scad

        return write_text(path, write_scad(tree, bound=bound), force)
    if fmt == "json":
        from .serialize import dumps

        return write_text(path, dumps(tree), force)
    from .mesh import to_trimesh

    mesh = to_trimesh(tree, bound=bound)
    if len(mesh.faces) == 0:
        raise InputError(f"{path}: the tree is empty (zero volume); there is no mesh to write")
    with atomic_output(path, force) as tmp:
        try:
            mesh.export(str(tmp), file_type=fmt)
        except ModuleNotFoundError as exc:  # trimesh's exporters import their packages lazily
            raise CsgsynthError(f"writing .{fmt} needs an optional package: {exc}") from None
    return path


__all__ = ["read_text", "read_tree", "write_tree", "TREE_FORMATS", "MESH_FORMATS"]
