"""CSG trees as JSON: ``{"kind": "csgsynth.tree", "version": 1, "nodes": [...], "root": i}``.

The tree is stored as a DAG: ``nodes`` lists every distinct node once, children
before parents, and operators refer to their children by index, so a shared subtree
is stored once. A node is one of

* ``{"kind": "leaf", "primitive": {"kind": "plane", "normal": [...], "offset": ...}}``
  (a primitive is its ``kind`` plus its ``params()``: any surface or solid kind);
* ``{"kind": "complement" | "union" | "intersection" | "difference", "children": [i, ...]}``.

Loading checks every field and raises :class:`~csgsynth.errors.InputError` naming
what is wrong and where (``nodes[3].primitive.radius``). The round trip is exact:
floats are written with ``repr`` and the same hash-consed tree comes back.
"""

from __future__ import annotations

import json
import math

from ..errors import InputError
from .solids import SOLID_KINDS, Solid, solid_from_params
from .surfaces import SURFACE_KINDS, Surface, surface_from_params
from .tree import OPERATORS, Difference, Leaf, Node, walk

FORMAT_KIND = "csgsynth.tree"
FORMAT_VERSION = 1


def tree_to_json(tree: Node) -> dict:
    """The JSON document (plain dicts, lists, numbers) of ``tree``."""
    if not isinstance(tree, Node):
        raise InputError(f"tree_to_json takes a tree node, got {type(tree).__name__}")
    index: dict[int, int] = {}
    nodes = []
    for node in walk(tree):
        if isinstance(node, Leaf):
            prim = node.primitive
            nodes.append({"kind": "leaf", "primitive": {"kind": prim.kind, **prim.params()}})
        else:
            nodes.append({"kind": node.kind, "children": [index[id(c)] for c in node.children]})
        index[id(node)] = len(nodes) - 1
    return {"kind": FORMAT_KIND, "version": FORMAT_VERSION, "nodes": nodes, "root": index[id(tree)]}


def tree_from_json(data) -> Node:
    """The tree of a JSON document made by :func:`tree_to_json`.

    Raises
    ------
    InputError
        Wrong ``kind``, unsupported ``version``, a missing or malformed field, an
        unknown node or primitive kind, a non-finite number, a child index that does
        not refer to an earlier node.
    """
    if not isinstance(data, dict):
        raise InputError(f"a csgsynth tree document must be a JSON object, got {type(data).__name__}")
    if data.get("kind") != FORMAT_KIND:
        raise InputError(f"not a csgsynth tree: kind is {data.get('kind')!r}, expected {FORMAT_KIND!r}")
    version = data.get("version")
    if version != FORMAT_VERSION:
        raise InputError(f"unsupported csgsynth tree version {version!r} (this csgsynth reads {FORMAT_VERSION})")
    nodes_data = _field(data, "nodes", list, "tree")
    root = _field(data, "root", int, "tree")
    built: list[Node] = []
    for i, entry in enumerate(nodes_data):
        built.append(_node(entry, built, f"nodes[{i}]"))
    if not 0 <= root < len(built):
        raise InputError(f"tree root {root} is not a node index (the tree has {len(built)} nodes)")
    return built[root]


def _field(obj: dict, name: str, kind: type, where: str):
    if name not in obj:
        raise InputError(f"{where}: missing field {name!r}")
    value = obj[name]
    if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
        raise InputError(f"{where}.{name} must be an integer, got {value!r}")
    if kind is not int and not isinstance(value, kind):
        raise InputError(f"{where}.{name} must be a {kind.__name__}, got {type(value).__name__}")
    return value


def _node(entry, built: list[Node], where: str) -> Node:
    if not isinstance(entry, dict):
        raise InputError(f"{where} must be an object, got {type(entry).__name__}")
    kind = _field(entry, "kind", str, where)
    if kind == "leaf":
        return Leaf(_primitive(_field(entry, "primitive", dict, where), f"{where}.primitive"))
    cls = OPERATORS.get(kind)
    if cls is None:
        raise InputError(f"{where}: unknown node kind {kind!r} (known: leaf, {', '.join(OPERATORS)})")
    children = _field(entry, "children", list, where)
    kids = []
    for j, child in enumerate(children):
        if isinstance(child, bool) or not isinstance(child, int) or not 0 <= child < len(built):
            raise InputError(f"{where}.children[{j}] = {child!r} is not the index of an earlier node")
        kids.append(built[child])
    if cls is Difference and not kids:
        raise InputError(f"{where}: a difference needs at least one child")
    try:
        return cls(*kids)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def _primitive(data: dict, where: str) -> Surface | Solid:
    kind = _field(data, "kind", str, where)
    params = {k: v for k, v in data.items() if k != "kind"}
    _check_finite(params, where)
    try:
        if kind in SURFACE_KINDS:
            return surface_from_params(kind, params)
        if kind in SOLID_KINDS:
            return solid_from_params(kind, params)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: bad {kind} parameters: {exc}") from None
    known = ", ".join([*SURFACE_KINDS, *SOLID_KINDS])
    raise InputError(f"{where}: unknown primitive kind {kind!r} (known: {known})")


def _check_finite(value, where: str) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _check_finite(item, f"{where}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _check_finite(item, f"{where}[{i}]")
    elif isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"{where} is {value}, expected a finite number")
    elif value is not None and not isinstance(value, (int, float, str, bool)):
        raise InputError(f"{where} has an unexpected value {value!r}")


def dumps(tree: Node, *, indent: int | None = 1) -> str:
    """The JSON text of ``tree``: deterministic, floats exact (``repr``)."""
    return json.dumps(tree_to_json(tree), indent=indent, sort_keys=True, allow_nan=False) + "\n"


def _reject_constant(name: str):
    raise InputError(f"csgsynth tree JSON contains {name}, expected a finite number")


def loads(text: str) -> Node:
    """The tree of the JSON text ``text``; InputError on malformed JSON or content."""
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc}") from None
    return tree_from_json(data)


__all__ = ["tree_to_json", "tree_from_json", "dumps", "loads", "FORMAT_KIND", "FORMAT_VERSION"]
