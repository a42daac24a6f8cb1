"""OpenSCAD programs in and out: the public facade of the SCAD reader and writer.

Reading is three stages: :mod:`~csgsynth.csg.scad_lexer` (tokens),
:mod:`~csgsynth.csg.scad_parser` (a recursive-descent parser to a syntax tree) and
:mod:`~csgsynth.csg.scad_eval` (the syntax tree to a CSG tree, transforms baked into
the primitives; with :mod:`~csgsynth.csg.scad_values` for expressions,
:mod:`~csgsynth.csg.scad_modules` for the built-in modules and
:mod:`~csgsynth.csg.scad_geometry` for OpenSCAD's matrices and polygonal primitives).
Writing is :mod:`~csgsynth.csg.scad_writer`. Every problem with the
input is a :class:`~csgsynth.errors.ScadError` carrying ``line:column``; a construct
outside the supported subset (``hull``, ``linear_extrude``, ...) is also an
:class:`~csgsynth.errors.UnsupportedError`.
"""

from __future__ import annotations

from pathlib import Path

from .scad_eval import MAX_INSTANTIATIONS, evaluate_program
from .scad_parser import parse_program
from .scad_writer import write_scad
from .tree import Node


def parse_scad(text: str, path: str | None = None) -> Node:
    """The CSG tree of the OpenSCAD program ``text``.

    Parameters
    ----------
    text : str
        OpenSCAD source.
    path : str, optional
        The file it came from, named in error messages.

    Returns
    -------
    tree : Node
    """
    # A program without loops instantiates fewer modules than it has characters.
    budget = MAX_INSTANTIATIONS + len(text)
    return evaluate_program(parse_program(text, path), path, max_instantiations=budget)


def read_scad(path: str | Path) -> Node:
    """The CSG tree of the OpenSCAD file at ``path``."""
    from .treeio import read_text

    return parse_scad(read_text(path), str(Path(path)))


__all__ = ["parse_scad", "read_scad", "write_scad"]
