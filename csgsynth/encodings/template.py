"""Tree templates shared by the SAT and SMT encodings.

A template of ``L`` leaves is a straight-line program of ``L - 1`` binary steps:
step ``i`` computes ``op(a, b)`` where ``a < b`` are argument ids, an argument being a
literal (ids ``0 .. c-1``) or an earlier step (id ``c + j`` for step ``j < i``). Every
step except the last is used exactly once, so the program is a tree; the last step is
the root. With ``L`` leaves the tree has ``2L - 1`` nodes by ``node_count``: every
literal counts one (a solid primitive, a halfspace, or a halfspace's complement).

Operators: union, intersection, ``a - b`` and ``b - a`` (both orders, so the argument
order can be fixed to ``a < b`` without losing trees). Literals are closed under
complement for surfaces (both sides of each surface are literals), so a complement of
a compound subtree is never needed except over solids, which ``difference`` covers.

Symmetry breaking (all three keep at least one tree of every function and size):
``a < b`` (commutativity, no identical siblings); a union (intersection) step may not
have two union (intersection) step arguments, so associative chains are left-deep; and
steps are numbered in reversed breadth-first order, i.e. the parent index of step
``j`` is non-decreasing in ``j``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..csg.evaluate import inside
from ..csg.tree import Difference, Intersection, Leaf, Node, Union
from ..errors import InputError
from ..problem import Problem
from ..synth.naive import literal

OPERATORS = ("union", "intersection", "difference", "reverse_difference")
COMMUTATIVE_CHAINS = ("union", "intersection")


@dataclass(frozen=True, eq=False)
class Literals:
    """The leaf choices of a template and their values at the problem's CITs.

    Attributes
    ----------
    nodes : tuple of Node, length c
        Leaf trees, each counting one node (solid leaves, halfspaces, complements).
    values : (m, c) bool
        ``values[p, j]``: CIT representative ``p`` lies in literal ``j``.
    surface_index : (c,) int
        Surface column of a halfspace literal, -1 for a solid.
    """

    nodes: tuple[Node, ...]
    values: np.ndarray
    surface_index: np.ndarray

    def __post_init__(self):
        if self.values.ndim != 2 or self.values.shape[1] != len(self.nodes):
            raise InputError(f"literal values must be (m, {len(self.nodes)}), got {self.values.shape}")

    def subset(self, columns) -> "Literals":
        cols = np.asarray(columns, dtype=int)
        return Literals(tuple(self.nodes[j] for j in cols), self.values[:, cols], self.surface_index[cols])


def literals_from_problem(problem: Problem) -> Literals:
    """Every solid candidate and both halfspaces of every surface, as literals.

    Solids come first (so that ties in deduplication keep the one-leaf solid over an
    equivalent halfspace). A solid's value at a CIT is read from the sign matrix when
    all its halfspaces are problem surfaces (then it is constant on the CIT), else it
    is evaluated at the representative point.

    Returns
    -------
    Literals
        Constant columns are dropped and duplicate columns are kept once.
    """
    column = {s: j for j, s in enumerate(problem.surfaces)}
    signs = np.asarray(problem.signs, dtype=bool)
    nodes: list[Node] = []
    cols: list[np.ndarray] = []
    surface_index: list[int] = []
    for solid in problem.solids:
        halves = solid.halfspaces()
        if all(h in column for h in halves):
            value = np.all(signs[:, [column[h] for h in halves]], axis=1)
        else:
            value = solid.inside(problem.points)
        nodes.append(Leaf(solid))
        cols.append(value)
        surface_index.append(-1)
    for j, surface in enumerate(problem.surfaces):
        for side in (True, False):
            node = literal(surface, side)
            nodes.append(node)
            # The flipped plane is closed too: evaluate it, so a point on the plane gets
            # the value the tree will give it.
            cols.append(signs[:, j] if side else inside(node, problem.points))
            surface_index.append(j)
    values = np.stack(cols, axis=1) if cols else np.zeros((len(signs), 0), bool)
    keep = distinct_columns(values, np.ones(len(values), bool))
    return Literals(tuple(nodes), values, np.asarray(surface_index, int)).subset(keep)


def distinct_columns(values: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Indices of the first of each group of columns equal on ``rows``, non-constant ones.

    Parameters
    ----------
    values : (m, c) bool
    rows : (m,) bool
        The constrained rows.

    Returns
    -------
    columns : (c',) int, increasing
    """
    sub = np.asarray(values, bool)[np.asarray(rows, bool)]
    if sub.shape[0] == 0:
        return np.zeros(0, int)
    varying = sub.any(axis=0) & ~sub.all(axis=0)
    packed = np.packbits(sub.T, axis=1)
    seen: set[bytes] = set()
    keep = []
    for j in range(sub.shape[1]):
        key = packed[j].tobytes()
        if varying[j] and key not in seen:
            seen.add(key)
            keep.append(j)
    return np.asarray(keep, int)


@dataclass(frozen=True)
class Template:
    """A straight-line tree template of ``leaves`` leaves over ``n_literals`` literals.

    ``complements`` lists pairs ``(j, k)``, ``j < k``, of literals that are each
    other's complement on the constrained samples. Two more symmetry cuts use them:
    no step combines a complementary pair (the result is a constant or a copy of an
    argument, so a smaller tree exists), and no difference subtracts a literal that
    has a complement (``a - l`` is ``a ∩ ¬l``). Both keep every minimal tree's
    function reachable, which is all iterative deepening needs.
    """

    n_literals: int
    leaves: int
    complements: tuple[tuple[int, int], ...] = ()

    def __post_init__(self):
        if self.leaves < 2:
            raise InputError(f"a template needs at least 2 leaves, got {self.leaves}")
        if self.n_literals < 1:
            raise InputError("a template needs at least one literal")

    @property
    def steps(self) -> int:
        return self.leaves - 1

    @property
    def nodes(self) -> int:
        return 2 * self.leaves - 1

    def complement_of(self) -> dict[int, int]:
        out: dict[int, int] = {}
        for j, k in self.complements:
            out[j], out[k] = k, j
        return out

    def arguments(self, step: int) -> range:
        """Argument ids available to ``step``: every literal and every earlier step."""
        return range(self.n_literals + step)

    def step_id(self, step: int) -> int:
        return self.n_literals + step


@dataclass(frozen=True)
class Step:
    """One decoded step: ``op(a, b)`` over argument ids."""

    op: str
    a: int
    b: int


def complement_pairs(values: np.ndarray) -> tuple[tuple[int, int], ...]:
    """Pairs ``(j, k)``, ``j < k``, of columns of ``values`` that are complements, ``(m, c) bool``."""
    vals = np.asarray(values, bool)
    keys: dict[bytes, int] = {}
    pairs = []
    for j in range(vals.shape[1]):
        twin = keys.get(np.packbits(~vals[:, j]).tobytes())
        if twin is not None:
            pairs.append((twin, j))
        keys.setdefault(np.packbits(vals[:, j]).tobytes(), j)
    return tuple(pairs)


def program_values(literal_values: np.ndarray, program: tuple[Step, ...]) -> np.ndarray:
    """Evaluate a decoded program on the rows of ``literal_values``.

    Parameters
    ----------
    literal_values : (m, c) bool
    program : tuple of Step

    Returns
    -------
    inside : (m,) bool
        The last step's value.
    """
    c = literal_values.shape[1]
    vals: list[np.ndarray] = []

    def arg(i: int) -> np.ndarray:
        return literal_values[:, i] if i < c else vals[i - c]

    for step in program:
        a, b = arg(step.a), arg(step.b)
        if step.op == "union":
            vals.append(a | b)
        elif step.op == "intersection":
            vals.append(a & b)
        elif step.op == "difference":
            vals.append(a & ~b)
        elif step.op == "reverse_difference":
            vals.append(b & ~a)
        else:
            raise InputError(f"unknown operator {step.op!r}")
    return vals[-1]


def program_tree(nodes: tuple[Node, ...], program: tuple[Step, ...]) -> Node:
    """The CSG tree of a decoded program over the literal ``nodes``."""
    c = len(nodes)
    built: list[Node] = []

    def arg(i: int) -> Node:
        return nodes[i] if i < c else built[i - c]

    for step in program:
        a, b = arg(step.a), arg(step.b)
        if step.op == "union":
            built.append(Union(a, b))
        elif step.op == "intersection":
            built.append(Intersection(a, b))
        elif step.op == "difference":
            built.append(Difference(a, b))
        else:
            built.append(Difference(b, a))
    return built[-1]


__all__ = [
    "OPERATORS",
    "Literals",
    "literals_from_problem",
    "distinct_columns",
    "Template",
    "Step",
    "complement_pairs",
    "program_values",
    "program_tree",
]
