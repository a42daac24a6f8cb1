"""Literals, cubes and prime implicants of a remaining solid (Friedrich et al. 5.3.1).

The *atoms* of a problem are its primitives seen as Boolean variables over the CITs:
a surface's halfspace or a solid primitive (one leaf each). A *literal* is an atom or
its complement, a *cube* an intersection of literals. The sampled CITs are the
minterms: positive CITs the on-set, negative CITs the off-set; every sign vector that
no sample hit is a don't-care. So an implicant is a cube that contains no negative
CIT, and prime implicants are taken over the *sampled* CITs.

A cube over ``a`` atoms is an ``(a,) int8`` row: 1 = the atom, 0 = its complement,
-1 = the atom does not occur. Arrays of cubes are ``(n, a) int8``.

Node cost of a cube as a tree (the project's ``node_count``): ``2 * literals - 1``,
plus one when every literal is a complemented solid (the term is then written
``~(s1 | s2 ...)``); a complemented solid inside a term is written as a difference,
so it costs no more than any other literal. A union of ``t`` terms costs the sum
of the terms plus ``t - 1``, so ``cube_weights`` (the term cost plus one) add up to
the DNF's node count plus one, which is what the set-cover minimizers minimize.

A problem whose ``meta["solid_leaves"]`` is true will have its planes gathered into
box and capped-cylinder leaves afterwards (:mod:`csgsynth.synth.contract`); its
cubes are then costed by an estimate of the leaves they will have (one per frame of
orthogonal plane directions they touch), so the cover prefers terms that become few
solids.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ...csg.solids import Solid
from ...csg.surfaces import Surface
from ...csg.tree import EMPTY, EVERYTHING, Complement, Difference, Intersection, Leaf, Node, Union
from ...errors import InputError
from ...geometry.cit import group_signs
from ...problem import Problem
from ..naive import literal as surface_literal

ABSENT = -1
# Bytes of packed minterm rows per block of cubes in containment tests (memory bound).
_BLOCK = 4_000_000


@dataclass(frozen=True, eq=False)
class LiteralTable:
    """The atoms of a problem and its sampled minterms over them.

    Attributes
    ----------
    atoms : tuple of Surface or Solid, length a
        Atoms that take both values on the CITs, distinct as columns.
    on : (p, a) bool
        Distinct positive minterms (positive CITs over the atoms).
    off : (q, a) bool
        Distinct negative minterms.
    solid_leaves : bool
        Cost cubes by their leaves after planes are gathered into solids.
    """

    atoms: tuple
    on: np.ndarray
    off: np.ndarray
    solid_leaves: bool = False

    @property
    def solid_atoms(self) -> np.ndarray:
        """``(a,) bool``: which atoms are solid primitives."""
        return np.array([isinstance(atom, Solid) for atom in self.atoms], dtype=bool)


def problem_atoms(problem: Problem) -> list:
    """The primitives of ``problem`` that may appear as leaves.

    ``problem.meta["atoms"] = {"surfaces": [i, ...], "solids": [j, ...]}`` names them
    (a problem sampled from a tree uses the tree's own leaves); without it every
    surface and every solid candidate is an atom.
    """
    spec = problem.meta.get("atoms")
    if spec is None:
        return list(problem.surfaces) + list(problem.solids)
    try:
        return [problem.surfaces[i] for i in spec["surfaces"]] + [problem.solids[j] for j in spec["solids"]]
    except (KeyError, IndexError, TypeError) as exc:
        raise InputError(f"problem meta 'atoms' is malformed: {spec!r} ({exc})") from None


def atom_columns(problem: Problem, atoms) -> np.ndarray:
    """``(m, a) bool``: each CIT representative inside each atom.

    Surfaces read the problem's sign matrix; a solid is the intersection of its
    halfspaces' columns (evaluated on the representatives if a halfspace is missing).
    """
    index = {s: i for i, s in enumerate(problem.surfaces)}
    columns = np.empty((len(problem.points), len(atoms)), dtype=bool)
    for j, atom in enumerate(atoms):
        halfspaces = atom.halfspaces() if isinstance(atom, Solid) else ()  # new surfaces each call: once
        if isinstance(atom, Surface) and atom in index:
            columns[:, j] = problem.signs[:, index[atom]]
        elif isinstance(atom, Solid) and all(s in index for s in halfspaces):
            columns[:, j] = np.all(problem.signs[:, [index[s] for s in halfspaces]], axis=1)
        else:
            columns[:, j] = atom.inside(problem.points)
    return columns


def literal_table(problem: Problem) -> LiteralTable:
    """The literal table of ``problem``: constant and duplicate atoms dropped.

    Raises
    ------
    InputError
        If a positive and a negative CIT have the same value on every atom (the
        atoms cannot describe the labels).
    """
    atoms = problem_atoms(problem)
    columns = atom_columns(problem, atoms)
    varying = columns.any(axis=0) & ~columns.all(axis=0)
    first = group_signs(columns.T)[0]
    keep = np.zeros(len(atoms), dtype=bool)
    keep[first] = True
    keep &= varying
    kept = np.flatnonzero(keep)
    columns = columns[:, kept]
    labels = np.asarray(problem.labels, dtype=bool)
    on, off = _distinct(columns[labels]), _distinct(columns[~labels])
    if len(on) and len(off):
        clash = coverage(on.astype(np.int8), off)
        if clash.any():
            i, k = np.argwhere(clash)[0]
            raise InputError(
                f"the problem's atoms cannot describe its labels: a positive and a negative CIT agree on all "
                f"{len(kept)} atoms (positive minterm {on[i].astype(int).tolist()})"
            )
    return LiteralTable(atoms=tuple(atoms[i] for i in kept), on=on, off=off,
                        solid_leaves=bool(problem.meta.get("solid_leaves", False)))


def _distinct(rows: np.ndarray) -> np.ndarray:
    """The distinct rows of an ``(n, a) bool`` array, in lexicographic order (False first)."""
    return rows[group_signs(rows)[0]]


def _packed(rows: np.ndarray) -> np.ndarray:
    """``(k, w) uint64``: each ``(q,)`` bool row as bits, column ``i`` at bit ``i % 64`` of word ``i // 64``."""
    k, q = rows.shape
    packed = np.zeros((k, 8 * max(-(-q // 64), 1)), np.uint8)
    packed[:, : -(-q // 8)] = np.packbits(rows, axis=1, bitorder="little")
    return packed.view("<u8")


def _contained_bits(cubes: np.ndarray, minterms: np.ndarray) -> np.ndarray:
    """``(n, w) uint64``: the minterms each cube contains, packed as by :func:`_packed`.

    Per atom, the minterms where it is false, true, or anything (``ABSENT``, index -1)
    are one packed row each, so a cube's minterms are the AND over its atoms of the
    row its value picks: exact integer logic, 64 minterms an operation, and no BLAS
    product (a float product's threads, competing for the cores with other work,
    slowed prime generation several-fold).
    """
    columns = np.asarray(minterms, dtype=bool).T
    everything = np.ones_like(columns)
    by_value = np.stack([_packed(~columns), _packed(columns), _packed(everything)], axis=1)  # (a, 3, w)
    bits = np.repeat(_packed(np.ones((1, len(minterms)), bool)), len(cubes), axis=0)
    for j in range(columns.shape[0]):
        bits &= by_value[j][cubes[:, j]]
    return bits


def _unpacked(bits: np.ndarray, q: int) -> np.ndarray:
    """``(n, q) bool`` from ``(n, w)`` packed rows."""
    return np.unpackbits(bits.view(np.uint8), axis=1, count=q, bitorder="little").view(bool)


def _block_rows(minterms: np.ndarray) -> int:
    """Cubes per block so that a block's packed minterm rows stay within ``_BLOCK`` bytes."""
    return max(1, _BLOCK // (8 * max(-(-len(minterms) // 64), 1)))


def contains_any(cubes: np.ndarray, minterms: np.ndarray) -> np.ndarray:
    """``(n,) bool``: which cubes contain at least one of ``minterms``.

    Parameters
    ----------
    cubes : (n, a) int8
    minterms : (q, a) bool
    """
    n = len(cubes)
    result = np.zeros(n, dtype=bool)
    if n == 0 or len(minterms) == 0:
        return result
    step = _block_rows(minterms)
    for start in range(0, n, step):
        result[start : start + step] = _contained_bits(cubes[start : start + step], minterms).any(axis=1)
    return result


def coverage(cubes: np.ndarray, minterms: np.ndarray) -> np.ndarray:
    """``(n, q) bool``: ``coverage[i, j]`` iff cube ``i`` contains minterm ``j``."""
    result = np.zeros((len(cubes), len(minterms)), dtype=bool)
    if len(minterms) == 0:
        return result
    step = _block_rows(minterms)
    for start in range(0, len(cubes), step):
        result[start : start + step] = _unpacked(_contained_bits(cubes[start : start + step], minterms), len(minterms))
    return result


def is_implicant(cubes: np.ndarray, table: LiteralTable) -> np.ndarray:
    """``(n,) bool``: cubes that contain no negative minterm."""
    return ~contains_any(cubes, table.off)


class PrimeBudgetExceeded(Exception):
    """Prime generation hit its cube budget or deadline; ``primes`` holds those found."""

    def __init__(self, primes: np.ndarray, visited: int):
        super().__init__(f"prime implicant generation stopped after {visited} cubes")
        self.primes = primes
        self.visited = visited


def prime_implicants(table: LiteralTable, *, max_cubes: int = 200_000, deadline: float | None = None) -> np.ndarray:
    """Every prime implicant that contains a positive minterm.

    A set-enumeration search from the empty cube by literal count: a cube is extended
    (by a literal of a positive minterm it contains, on a later atom) only while it
    still contains a negative minterm; an implicant whose every one-literal drop
    contains a negative minterm is prime. Don't-cares are the unsampled sign vectors,
    so short primes are found first and cheaply.

    Parameters
    ----------
    table : LiteralTable
    max_cubes : int
        Budget of cubes visited.
    deadline : float, optional
        ``time.monotonic()`` value after which to stop.

    Returns
    -------
    primes : (r, a) int8

    Raises
    ------
    PrimeBudgetExceeded
        With the primes found so far, when the budget or the deadline runs out.
    """
    a = table.on.shape[1]
    if len(table.on) == 0:
        return np.zeros((0, a), np.int8)
    level = np.full((1, a), ABSENT, dtype=np.int8)
    last = np.array([-1])  # highest atom index used by each cube (set-enumeration order)
    found: list[np.ndarray] = []
    visited = 1
    while len(level):
        implicant = is_implicant(level, table)
        prime = implicant.copy()
        rows, cols = np.nonzero((level != ABSENT) & implicant[:, None])
        if len(rows):
            drops = level[rows].copy()
            drops[np.arange(len(rows)), cols] = ABSENT
            prime[rows[is_implicant(drops, table)]] = False
        found.append(level[prime])
        grow = level[~implicant]
        grow_last = last[~implicant]
        if len(grow) == 0:
            break
        has_true, has_false = _extension_literals(grow, table.on)
        later = np.arange(a)[None, :] > grow_last[:, None]
        free = (grow == ABSENT) & later
        rows_t, cols_t = np.nonzero(has_true & free)
        rows_f, cols_f = np.nonzero(has_false & free)
        rows = np.concatenate([rows_t, rows_f])
        cols = np.concatenate([cols_t, cols_f])
        values = np.concatenate([np.ones(len(rows_t), np.int8), np.zeros(len(rows_f), np.int8)])
        level = grow[rows].copy()
        level[np.arange(len(rows)), cols] = values
        last = cols
        visited += len(level)
        out_of_time = deadline is not None and time.monotonic() > deadline
        if visited > max_cubes or out_of_time:
            raise PrimeBudgetExceeded(_stack(found, a), visited)
    return _stack(found, a)


def _extension_literals(cubes: np.ndarray, on: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(n, a) bool`` twice: some positive minterm in the cube has the atom true / false."""
    has_true = np.zeros(cubes.shape, dtype=bool)
    has_false = np.zeros(cubes.shape, dtype=bool)
    if len(on) == 0:
        return has_true, has_false
    on_true = _packed(on.T)
    on_false = _packed(~on.T)
    step = _block_rows(on)
    for start in range(0, len(cubes), step):
        covered = _contained_bits(cubes[start : start + step], on)
        for j in range(on.shape[1]):
            has_true[start : start + step, j] = (covered & on_true[j]).any(axis=1)
            has_false[start : start + step, j] = (covered & on_false[j]).any(axis=1)
    return has_true, has_false


def _stack(parts: list[np.ndarray], a: int) -> np.ndarray:
    return np.concatenate(parts, axis=0) if parts else np.zeros((0, a), np.int8)


def expand_minterms(table: LiteralTable, order: np.ndarray | None = None, *, deadline: float | None = None) -> np.ndarray:
    """One prime per positive minterm by dropping literals greedily (the paper's way).

    Parameters
    ----------
    table : LiteralTable
    order : (a,) int, optional
        Order in which literals are tried; default atom order.
    deadline : float, optional
        ``time.monotonic()`` value after which no more literals are dropped: the
        cubes are then implicants that cover every positive minterm, not all prime.

    Returns
    -------
    primes : (r, a) int8
        Distinct primes (implicants, past the deadline); together they cover every
        positive minterm.
    """
    # Minterms whose cubes have become equal stay equal (the drops depend on the cube
    # only), so the cubes are kept as a set: the work shrinks as they merge.
    cubes = np.unique(table.on.astype(np.int8), axis=0) if len(table.on) else table.on.astype(np.int8)
    for j in range(table.on.shape[1]) if order is None else order:
        if deadline is not None and time.monotonic() > deadline:
            break
        has = np.flatnonzero(cubes[:, j] != ABSENT)
        if len(has) == 0:
            continue
        trial = cubes[has]
        trial[:, j] = ABSENT
        ok = is_implicant(trial, table)
        if ok.any():
            cubes[has[ok]] = trial[ok]
            cubes = np.unique(cubes, axis=0)
    return cubes


def cube_weights(cubes: np.ndarray, table: LiteralTable) -> np.ndarray:
    """``(n,) int``: node cost of each cube as a DNF term, plus one (see module doc)."""
    literals = _gathered_literals(cubes, table) if table.solid_leaves else (cubes != ABSENT).sum(axis=1)
    negated_solids = ((cubes == 0) & table.solid_atoms[None, :]).sum(axis=1)
    only_negated_solids = (literals > 0) & (negated_solids == literals)
    return 2 * literals + only_negated_solids.astype(int)


def _gathered_literals(cubes: np.ndarray, table: LiteralTable) -> np.ndarray:
    """``(n,) int``: leaves of each cube once its planes are gathered into boxes.

    A cost estimate, vectorized for the tens of thousands of primes of a chart: the
    plane atoms are split once into frames of mutually orthogonal directions
    (:func:`~csgsynth.synth.contract.plane_frames`), and a cube's planes cost one leaf
    per frame they touch; every other literal costs one (caps a cylinder would take
    are not discounted).
    """
    from ..contract import plane_frames

    frames = plane_frames(table.atoms)
    present = cubes != ABSENT
    plane = frames >= 0
    counts = (present & ~plane[None, :]).sum(axis=1)
    if plane.any():
        onehot = np.zeros((len(frames), int(frames.max()) + 1), np.float32)
        onehot[np.flatnonzero(plane), frames[plane]] = 1.0
        for start in range(0, len(cubes), 8192):
            block = present[start:start + 8192].astype(np.float32) @ onehot
            counts[start:start + 8192] += (block > 0).sum(axis=1)
    return counts


def dnf_nodes(weights) -> int:
    """Node count of the union of terms with these ``cube_weights``."""
    return max(int(np.sum(weights)) - 1, 0)


def atom_literal(atom, positive: bool) -> Node:
    """An atom or its complement as a tree node (a flipped plane is one leaf)."""
    if isinstance(atom, Surface):
        return surface_literal(atom, positive)
    return Leaf(atom) if positive else Complement(Leaf(atom))


def cube_tree(cube: np.ndarray, atoms) -> Node:
    """One DNF term as a tree; complemented solids are subtracted (see module doc)."""
    plain: list[Node] = []
    subtracted: list[Node] = []
    for j in np.flatnonzero(cube != ABSENT):
        atom, positive = atoms[j], bool(cube[j] == 1)
        if isinstance(atom, Solid) and not positive:
            subtracted.append(Leaf(atom))
        else:
            plain.append(atom_literal(atom, positive))
    if not plain and not subtracted:
        return EVERYTHING
    if not plain:
        return Complement(subtracted[0] if len(subtracted) == 1 else Union(*subtracted))
    base = plain[0] if len(plain) == 1 else Intersection(*plain)
    return Difference(base, *subtracted) if subtracted else base


def dnf_tree(cubes: np.ndarray, atoms) -> Node:
    """Union of the cubes as terms (``EMPTY`` for none)."""
    terms = [cube_tree(c, atoms) for c in cubes]
    if not terms:
        return EMPTY
    return terms[0] if len(terms) == 1 else Union(*terms)


__all__ = [
    "ABSENT",
    "LiteralTable",
    "problem_atoms",
    "atom_columns",
    "literal_table",
    "contains_any",
    "coverage",
    "is_implicant",
    "PrimeBudgetExceeded",
    "prime_implicants",
    "expand_minterms",
    "cube_weights",
    "dnf_nodes",
    "atom_literal",
    "cube_tree",
    "dnf_tree",
]
