"""Immutable, hash-consed CSG trees.

Every node is interned: building the same subtree twice returns the same object, so
equality is identity, hashing is O(1), and walks can memoize on the node itself
(as PySMT does for formulas). A tree is geometry only: transforms are baked into
the primitives of its leaves.

Node types
----------
``Leaf(primitive)``
    A halfspace (a :class:`~csgsynth.csg.surfaces.Surface`, inside ``f <= 0``) or a
    solid primitive (a :class:`~csgsynth.csg.solids.Solid`).
``Complement(child)``
    Everything not in ``child``.
``Union(*children)``, ``Intersection(*children)``
    n-ary; ``Union()`` is the empty set and ``Intersection()`` all of space.
``Difference(first, *rest)``
    ``first`` minus every one of ``rest`` (OpenSCAD's n-ary ``difference``).
"""

from __future__ import annotations

import weakref
from typing import Iterator, Union as _TypingUnion

from ..errors import InputError
from .solids import Solid
from .surfaces import Surface

Primitive = _TypingUnion[Surface, Solid]

# The intern table: a cache whose only effect is sharing; values die with their users.
_INTERN: "weakref.WeakValueDictionary[tuple, Node]" = weakref.WeakValueDictionary()


class Node:
    """Base class of tree nodes; construct the subclasses, never this one."""

    __slots__ = ("_key", "_hash", "children", "__weakref__")
    kind: str = "node"

    def __new__(cls, *args):
        key = (cls, cls._canonical(args))
        node = _INTERN.get(key)
        if node is None:
            node = object.__new__(cls)
            object.__setattr__(node, "_key", key)
            object.__setattr__(node, "_hash", hash(key))
            node._init(key[1])
            _INTERN[key] = node
        return node

    @classmethod
    def _canonical(cls, args: tuple) -> tuple:
        for child in args:
            if not isinstance(child, Node):
                raise InputError(f"{cls.__name__} takes tree nodes, got {type(child).__name__}")
        return tuple(args)

    def _init(self, payload: tuple) -> None:
        object.__setattr__(self, "children", payload)

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is immutable")

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other) -> bool:
        return self is other

    def __reduce__(self):
        # Pickling rebuilds through the constructor so the copy is interned too.
        return (type(self), self._key[1])

    # Operators for building trees by hand: a | b, a & b, a - b, ~a.
    def __or__(self, other: "Node") -> "Node":
        return Union(self, other)

    def __and__(self, other: "Node") -> "Node":
        return Intersection(self, other)

    def __sub__(self, other: "Node") -> "Node":
        return Difference(self, other)

    def __invert__(self) -> "Node":
        return Complement(self)

    def __repr__(self) -> str:
        inner = ", ".join(repr(c) for c in self.children)
        return f"{type(self).__name__}({inner})"


class Leaf(Node):
    """A halfspace or solid primitive."""

    __slots__ = ("primitive",)
    kind = "leaf"

    @classmethod
    def _canonical(cls, args: tuple) -> tuple:
        if len(args) != 1 or not isinstance(args[0], (Surface, Solid)):
            raise InputError(f"Leaf takes one Surface or Solid, got {args!r}")
        return (args[0],)

    def _init(self, payload: tuple) -> None:
        object.__setattr__(self, "primitive", payload[0])
        object.__setattr__(self, "children", ())

    def __repr__(self) -> str:
        return f"Leaf({self.primitive!r})"


class Complement(Node):
    __slots__ = ()
    kind = "complement"

    @classmethod
    def _canonical(cls, args: tuple) -> tuple:
        if len(args) != 1:
            raise InputError(f"Complement takes one child, got {len(args)}")
        return super()._canonical(args)

    @property
    def child(self) -> Node:
        return self.children[0]


class Union(Node):
    __slots__ = ()
    kind = "union"


class Intersection(Node):
    __slots__ = ()
    kind = "intersection"


class Difference(Node):
    __slots__ = ()
    kind = "difference"

    @classmethod
    def _canonical(cls, args: tuple) -> tuple:
        if len(args) < 1:
            raise InputError("Difference needs at least one child")
        return super()._canonical(args)


EMPTY = Union()
EVERYTHING = Intersection()

OPERATORS: dict[str, type[Node]] = {c.kind: c for c in (Complement, Union, Intersection, Difference)}


def leaf(primitive: Primitive) -> Leaf:
    """Shorthand for ``Leaf(primitive)``."""
    return Leaf(primitive)


def walk(tree: Node) -> Iterator[Node]:
    """Every distinct node of the DAG once, children before parents."""
    seen: set[int] = set()
    stack: list[tuple[Node, bool]] = [(tree, False)]
    while stack:
        node, expanded = stack.pop()
        if id(node) in seen:
            continue
        if expanded:
            seen.add(id(node))
            yield node
        else:
            stack.append((node, True))
            for child in reversed(node.children):
                if id(child) not in seen:
                    stack.append((child, False))


__all__ = [
    "Node",
    "Leaf",
    "Complement",
    "Union",
    "Intersection",
    "Difference",
    "EMPTY",
    "EVERYTHING",
    "OPERATORS",
    "Primitive",
    "leaf",
    "walk",
]
