"""Proven lower bounds on the node count of any tree that fits a problem.

Divide and conquer proves each part's tree minimal over the part's literals; this
module asks the question of the whole problem at once: is there *any* tree with
fewer leaves, over every solid the problem's surfaces bound, that classifies every
CIT as labelled? The leaf vocabulary (:func:`solid_vocabulary`) is what our trees
and InverseCSG's trees count as one node:

* both sides of every surface, and every solid candidate of the problem (spheres,
  tori, capped cones, ...);
* every box bounded by the problem's planes: for every frame of up to three mutually
  orthogonal plane directions, an interval per direction whose ends are planes of
  that direction or open (a cube whose far faces lie outside the model, as both
  InverseCSG and :mod:`.contract` write it);
* every capped cylinder: a cylinder surface with planes perpendicular to its axis as
  caps, either cap open.

CEGIS (:func:`~csgsynth.synth.cegis.cegis`) then deepens from two leaves: an UNSAT
answer on a subset of the CITs is UNSAT on all of them, so every leaf count it
refutes is a proof that no tree of binary union / intersection / difference over the
vocabulary with that many leaves (``2L - 1`` nodes) fits the problem. A tree that
*is* found at a size below a given tree's is a smaller valid tree over the CITs,
returned with its leaves gathered into solids.

The bound is over this vocabulary: a leaf bounded by surfaces the front end did not
detect, or a parallelepiped of non-orthogonal planes, is outside it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..csg.surfaces import Cylinder, Plane
from ..csg.tree import Intersection, Leaf, Node
from ..encodings.template import literals_from_problem, program_tree
from ..errors import InputError
from ..problem import Problem
from .cegis import cegis
from .contract import ORTHOGONAL_TOL, PARALLEL_TOL

MAX_COLUMNS = 20_000  # distinct vocabulary columns beyond which the bound is not attempted


@dataclass(frozen=True)
class Vocabulary:
    """Leaf choices and their values at the CITs (distinct, non-constant columns)."""

    nodes: tuple[Node, ...]
    values: np.ndarray  # (m, c) bool


@dataclass(frozen=True)
class LowerBound:
    """Outcome of :func:`node_lower_bound`.

    Attributes
    ----------
    leaves : int
        Every fitting tree over the vocabulary has at least this many leaves.
    nodes : int
        ``2 * leaves - 1``: the node bound.
    status : str
        ``"proven"`` (every size below ``max_leaves + 1`` refuted), ``"found"`` (a tree
        of ``found_leaves`` leaves fits: the bound is then exact), or ``"timeout"``.
    found : Node or None
        The fitting tree found, leaves gathered into solids.
    columns : int
        Vocabulary size.
    samples : int
        CIT representatives CEGIS constrained.
    seconds : float
    refuted : dict of int to float
        Leaf count -> seconds into the search when it was refuted.
    """

    leaves: int
    status: str
    found: Node | None
    found_leaves: int
    columns: int
    samples: int
    seconds: float
    refuted: dict = field(default_factory=dict)

    @property
    def nodes(self) -> int:
        return 2 * self.leaves - 1

    def to_json(self) -> dict:
        return {"lower_leaves": self.leaves, "lower_nodes": self.nodes, "status": self.status,
                "found_leaves": self.found_leaves or None, "columns": self.columns, "samples": self.samples,
                "seconds": round(self.seconds, 3)}


def _directions(problem: Problem, signs: np.ndarray):
    """Plane directions, each with its planes as ``(below, above, t, j)``: the CIT values
    of ``d . x <= t`` and ``d . x >= t``, the position ``t`` along the unit direction
    ``d`` and the surface's index ``j``."""
    directions: list[tuple[np.ndarray, list]] = []
    for j, surface in enumerate(problem.surfaces):
        if not isinstance(surface, Plane):
            continue
        n = np.asarray(surface.normal)
        for d, members in directions:
            cos = float(n @ d)
            if abs(cos) >= 1 - PARALLEL_TOL:
                break
        else:
            d, members, cos = n, [], 1.0
            directions.append((d, members))
        inside = signs[:, j]
        members.append((inside, ~inside, surface.offset, j) if cos > 0 else (~inside, inside, -surface.offset, j))
    return directions


def _intervals(members) -> list[tuple[np.ndarray, tuple]]:
    """Every interval of one direction (ends: its planes or open) with the planes used."""
    out = [(None, ())]
    for a, (below, above, t, _) in enumerate(members):
        out.append((below, ((a, "below"),)))
        out.append((above, ((a, "above"),)))
        for b, (_, above_b, t_b, _) in enumerate(members):
            if t_b < t:
                out.append((below & above_b, ((a, "below"), (b, "above"))))
    return out


def _frames(directions) -> list[tuple[int, ...]]:
    """Maximal groups of up to three mutually orthogonal directions."""
    k = len(directions)
    orth = [[abs(float(directions[a][0] @ directions[b][0])) <= ORTHOGONAL_TOL for b in range(k)] for a in range(k)]
    groups = {(a,) for a in range(k)}
    for a in range(k):
        for b in range(a + 1, k):
            if orth[a][b]:
                groups.add((a, b))
                groups.update((a, b, c) for c in range(b + 1, k) if orth[a][c] and orth[b][c])
    return sorted(g for g in groups if not any(set(g) < set(h) for h in groups))


def solid_vocabulary(problem: Problem, *, max_columns: int = MAX_COLUMNS) -> Vocabulary:
    """The problem's literals, boxes and capped cylinders (module docstring), as
    distinct non-constant CIT columns, each with a node that stands for it.

    Raises
    ------
    InputError
        When more than ``max_columns`` distinct columns arise.
    """
    signs = np.asarray(problem.signs, bool)
    m = len(signs)
    directions = _directions(problem, signs)

    def halfspace(d_index: int, member: int, side: str) -> Node:
        d, members = directions[d_index]
        surface = problem.surfaces[members[member][3]]
        along_d = float(np.asarray(surface.normal) @ d) > 0  # the surface's inside is d . x <= t
        return Leaf(surface if along_d == (side == "below") else surface.flipped())

    seen: dict[bytes, int] = {}
    nodes: list[Node] = []
    columns: list[np.ndarray] = []

    def add(column: np.ndarray, make) -> None:
        if column.all() or not column.any():
            return
        key = np.packbits(column).tobytes()
        if key in seen:
            return
        if len(columns) >= max_columns:
            raise InputError(f"the solid vocabulary has more than {max_columns} distinct columns")
        seen[key] = len(columns)
        columns.append(column)
        nodes.append(make())

    literals = literals_from_problem(problem)
    for j, node in enumerate(literals.nodes):
        add(literals.values[:, j], lambda node=node: node)
    every = np.ones(m, bool)
    for frame in _frames(directions):
        partial: list[tuple[np.ndarray, tuple]] = [(every, ())]
        for d_index in frame:
            grown: dict[bytes, tuple[np.ndarray, tuple]] = {}
            for column, used in partial:
                for interval, ends in _intervals(directions[d_index][1]):
                    value = column if interval is None else column & interval
                    grown.setdefault(np.packbits(value).tobytes(), (value, used + tuple((d_index, *e) for e in ends)))
                if len(grown) > max_columns:  # checked as it grows: the product can be huge
                    raise InputError(f"the solid vocabulary has more than {max_columns} distinct columns")
            partial = list(grown.values())
        for column, used in partial:
            add(column, lambda used=used: _conjunction([halfspace(*u) for u in used]))
    for j, surface in enumerate(problem.surfaces):
        if not isinstance(surface, Cylinder):
            continue
        axis = np.asarray(surface.axis)
        for d_index, (d, members) in enumerate(directions):
            if abs(float(axis @ d)) < 1 - PARALLEL_TOL:
                continue
            for interval, ends in _intervals(members):
                column = signs[:, j] if interval is None else signs[:, j] & interval
                add(column, lambda ends=ends, d_index=d_index, j=j: _conjunction(
                    [Leaf(problem.surfaces[j])] + [halfspace(d_index, *e) for e in ends]))
    values = np.stack(columns, axis=1) if columns else np.zeros((m, 0), bool)
    return Vocabulary(tuple(nodes), values)


def _conjunction(leaves: list[Node]) -> Node:
    return leaves[0] if len(leaves) == 1 else Intersection(*leaves)


def node_lower_bound(problem: Problem, max_leaves: int, *, time_limit: float = 600.0, seed: int = 0,
                     vocabulary: Vocabulary | None = None) -> LowerBound:
    """Refute leaf counts ``2, 3, ...`` up to ``max_leaves`` over the solid vocabulary.

    ``max_leaves``: typically one less than a known tree's leaves (then ``"proven"``
    means that tree is minimal over the vocabulary). On ``time_limit`` the bound
    proven so far is returned (status ``"timeout"``).
    """
    start = time.monotonic()
    if max_leaves < 1:
        raise InputError(f"max_leaves must be at least 1, got {max_leaves}")
    vocab = solid_vocabulary(problem) if vocabulary is None else vocabulary
    labels = np.asarray(problem.labels, bool)
    if not labels.any() or labels.all():
        raise InputError("a lower bound needs both positive and negative CITs")
    result = cegis(vocab.values, labels, np.asarray(problem.counts, float), max_leaves=max_leaves,
                   time_limit=time_limit, seed=seed)
    found = None
    if result.solved:
        from .contract import contract_solids

        tree = vocab.nodes[result.literal] if result.program is None else program_tree(vocab.nodes, result.program)
        found = contract_solids(tree, problem.bbox)
        status, lower = "found", result.leaves
    elif result.status == "too_large":
        status, lower = "proven", result.proven_lower
    else:
        status, lower = "timeout", result.proven_lower
    refuted = {leaves: seconds for leaves, _, answer, seconds in result.log if answer is False}
    return LowerBound(lower, status, found, result.leaves, vocab.values.shape[1], result.samples,
                      time.monotonic() - start, refuted)
