"""The tree template as CNF for PySAT (variables named through an ``IDPool``).

Keys of the pool (every variable has a meaning):

``("op", i, name)``
    step ``i`` applies operator ``name``.
``("arg", i, "a" | "b", j)``
    the first / second argument of step ``i`` is argument id ``j``.
``("used", j, i)``
    step ``j`` is an argument of step ``i``.
``("upto", i, j)``
    the second argument of step ``i`` is argument id ``j`` or an earlier one (forced
    true by it, for the ordering of commutative arguments).
``("val", key, i)``, ``("in", key, i, "a" | "b")``
    at the sample named ``key``: the value of step ``i`` and of its arguments.

``structure_cnf`` states the tree shape and the symmetry breaking of
:mod:`csgsynth.encodings.template`; ``sample_cnf`` adds one block per constrained
sample, which CEGIS feeds to an incremental solver as counterexamples arrive.
"""

from __future__ import annotations

import time
from collections import OrderedDict

import numpy as np
from pysat.card import CardEnc, EncType
from pysat.formula import CNF, IDPool

from ..errors import SolverError
from .template import COMMUTATIVE_CHAINS, OPERATORS, Step, Template

# Conflicts per solver call between wall-clock checks (CaDiCaL cannot be interrupted
# from another thread through PySAT, so time limits are enforced in slices).
CONFLICT_SLICE = 4000


def _exactly_one(lits: list[int], pool: IDPool) -> list[list[int]]:
    if len(lits) == 1:
        return [[lits[0]]]
    enc = EncType.pairwise if len(lits) <= 6 else EncType.seqcounter
    return CardEnc.equals(lits=lits, bound=1, vpool=pool, encoding=enc).clauses


def structure_cnf(template: Template, pool: IDPool | None = None) -> tuple[CNF, IDPool]:
    """Clauses for the tree shape of ``template``.

    Returns
    -------
    cnf : CNF
    pool : IDPool
        The pool (created if not given) holding every variable by its key.
    """
    pool = IDPool() if pool is None else pool
    clauses: list[list[int]] = []
    n, c = template.steps, template.n_literals
    op = lambda i, name: pool.id(("op", i, name))  # noqa: E731
    arg = lambda i, slot, j: pool.id(("arg", i, slot, j))  # noqa: E731
    used = lambda j, i: pool.id(("used", j, i))  # noqa: E731
    for i in range(n):
        clauses.extend(_exactly_one([op(i, name) for name in OPERATORS], pool))
        ids = list(template.arguments(i))
        clauses.extend(_exactly_one([arg(i, "a", j) for j in ids], pool))
        clauses.extend(_exactly_one([arg(i, "b", j) for j in ids], pool))
        # a < b: commutative arguments ordered, no identical siblings. ("upto", i, j)
        # holds when b is argument j or an earlier one (forced true only, which is
        # all the clause a = j -> not upto(j) needs): linear in the arguments, where
        # "a = j -> b is one of those after j" took a clause of that many literals
        # for every j (4.4 of 11.5 s of subtree re-synthesis over 420 literals).
        clauses.append([-arg(i, "b", ids[0])])
        clauses.append([-arg(i, "a", ids[-1])])
        before = None
        for j in ids:
            upto = pool.id(("upto", i, j))
            clauses.append([-arg(i, "b", j), upto])
            if before is not None:
                clauses.append([-before, upto])
            clauses.append([-arg(i, "a", j), -upto])
            before = upto
    for j in range(n - 1):
        parents = range(j + 1, n)
        sid = template.step_id(j)
        for i in parents:
            a, b, u = arg(i, "a", sid), arg(i, "b", sid), used(j, i)
            clauses.extend([[-a, u], [-b, u], [-u, a, b]])
        clauses.extend(_exactly_one([used(j, i) for i in parents], pool))
    # Reversed breadth-first numbering: the parent of step j+1 is not before j's.
    for j in range(n - 2):
        for i in range(j + 1, n):
            for earlier in range(j + 2, i):
                clauses.append([-used(j, i), -used(j + 1, earlier)])
    # Left-deep associative chains: no union of two unions (likewise intersections).
    for i in range(n):
        for j in range(i):
            for k in range(j + 1, i):
                for name in COMMUTATIVE_CHAINS:
                    clauses.append([
                        -op(i, name), -arg(i, "a", template.step_id(j)), -arg(i, "b", template.step_id(k)),
                        -op(j, name), -op(k, name),
                    ])
    # Complementary literals: never both arguments of one step; never subtracted.
    negation = template.complement_of()
    for i in range(n):
        for j, k in template.complements:
            clauses.append([-arg(i, "a", j), -arg(i, "b", k)])
        for j in negation:
            clauses.append([-op(i, "difference"), -arg(i, "b", j)])
            clauses.append([-op(i, "reverse_difference"), -arg(i, "a", j)])
    # by_ref: no copy; and no CNF.extend, which re-sorts a process-wide list of
    # intervals that grows with every formula built (quadratic over a long run).
    return CNF(from_clauses=clauses, by_ref=True), pool


def sample_cnf(template: Template, pool: IDPool, key, literal_row: np.ndarray, label: bool) -> CNF:
    """Clauses forcing the tree's value at one sample to ``label``.

    Parameters
    ----------
    template : Template
    pool : IDPool
        The pool of ``structure_cnf``; this sample's variables are added to it.
    key : hashable
        Names the sample's variables (e.g. its CIT index).
    literal_row : (c,) bool
        Each literal's value at the sample.
    label : bool
    """
    return CNF(from_clauses=sample_clauses(template, pool, key, literal_row, label, _StructureIds(template, pool)),
               by_ref=True)


class _StructureIds:
    """The structure variables of a template, looked up once: ``arg[i][slot]``, ``op[i]``."""

    def __init__(self, template: Template, pool: IDPool):
        self.arg = [{slot: [pool.id(("arg", i, slot, j)) for j in template.arguments(i)] for slot in ("a", "b")}
                    for i in range(template.steps)]
        self.op = [[pool.id(("op", i, name)) for name in ("union", "intersection", "difference", "reverse_difference")]
                   for i in range(template.steps)]


def sample_clauses(template: Template, pool: IDPool, key, literal_row: np.ndarray, label: bool,
                   ids: _StructureIds) -> list[list[int]]:
    """The clauses of :func:`sample_cnf` as a plain list (what an incremental session adds).

    Built without a ``CNF`` object (whose per-clause bookkeeping cost more than the
    solving on large parts); the clauses and the new variables' numbering are those
    of ``sample_cnf``.
    """
    return _sample_block(template, pool.id, key, literal_row, label, ids)


def _sample_block(template: Template, new_id, key, literal_row: np.ndarray, label: bool,
                  ids: _StructureIds) -> list[list[int]]:
    """:func:`sample_clauses` with the sample's variables numbered by ``new_id(key)``.

    (Building the binary clauses as one integer array and converting it at once was
    no faster: making the lists is the cost either way.)
    """
    row = np.asarray(literal_row, bool)
    if row.shape != (template.n_literals,):
        raise SolverError(f"sample row has shape {row.shape}, template has {template.n_literals} literals")
    truth = row.tolist()
    c = template.n_literals
    clauses: list[list[int]] = []
    add = clauses.append
    vals: list[int] = []
    for i in range(template.steps):
        v = new_id(("val", key, i))
        vals.append(v)
        a = new_id(("in", key, i, "a"))
        b = new_id(("in", key, i, "b"))
        for x, args in ((a, ids.arg[i]["a"]), (b, ids.arg[i]["b"])):
            for s, true in zip(args, truth):
                add([-s, x] if true else [-s, -x])
            for s, w in zip(args[c:], vals):
                add([-s, -w, x])
                add([-s, w, -x])
        u, t, d, r = ids.op[i]
        clauses += [[-u, -v, a, b], [-u, v, -a], [-u, v, -b],
                    [-t, -v, a], [-t, -v, b], [-t, v, -a, -b],
                    [-d, -v, a], [-d, -v, -b], [-d, v, -a, b],
                    [-r, -v, b], [-r, -v, -a], [-r, v, -b, a]]
    add([vals[-1]] if label else [-vals[-1]])
    return clauses


def decode(template: Template, pool: IDPool, model) -> tuple[Step, ...]:
    """Read the program back from a satisfying assignment (a list of literals)."""
    true = {lit for lit in model if lit > 0}

    def chosen(key_prefix, options):
        for option in options:
            if pool.id(key_prefix + (option,)) in true:
                return option
        raise SolverError(f"model assigns no value to {key_prefix!r}")

    program = []
    for i in range(template.steps):
        name = chosen(("op", i), OPERATORS)
        a = chosen(("arg", i, "a"), template.arguments(i))
        b = chosen(("arg", i, "b"), template.arguments(i))
        program.append(Step(name, a, b))
    return tuple(program)


# The structure of the most recent templates, kept for the sessions that follow over
# the same template (CEGIS and term merging open one per size tried, and often the
# same again): its clauses, the pool naming their variables and the looked-up ids,
# all shared read only. A session over a cached template gets the same CNF with the
# same numbering, so the same answers. At most this many are kept.
STRUCTURE_CACHE = 16
_STRUCTURES: OrderedDict = OrderedDict()


def _structure(template: Template) -> tuple[list[list[int]], IDPool, _StructureIds]:
    hit = _STRUCTURES.pop(template, None)
    if hit is None:
        cnf, pool = structure_cnf(template)
        hit = (cnf.clauses, pool, _StructureIds(template, pool))
    _STRUCTURES[template] = hit
    while len(_STRUCTURES) > STRUCTURE_CACHE:
        _STRUCTURES.popitem(last=False)
    return hit


class SatSession:
    """An incremental PySAT solver over one template; samples are added as they come.

    Parameters
    ----------
    template : Template
    solver : str
        A PySAT solver name; ``cadical195`` by default.
    """

    def __init__(self, template: Template, solver: str = "cadical195"):
        from pysat.solvers import Solver

        self.template = template
        clauses, self.pool, self._ids = _structure(template)
        self._solver = Solver(name=solver, bootstrap_with=clauses)
        # The pool is shared with other sessions over the same template (read only):
        # the samples' variables are numbered here, from where it ends, as the pool
        # itself would number them.
        self._top = self.pool.top
        self._sample_ids: dict = {}
        self._model = None

    def _new_id(self, key) -> int:
        vid = self._sample_ids.get(key)
        if vid is None:
            self._top += 1
            vid = self._sample_ids[key] = self._top
        return vid

    def add_sample(self, key, literal_row: np.ndarray, label: bool) -> None:
        self._solver.append_formula(_sample_block(self.template, self._new_id, key, literal_row, label, self._ids))

    @property
    def conflicts(self) -> int:
        """Conflicts spent by this session's solver so far (a machine-independent effort)."""
        return int(self._solver.accum_stats().get("conflicts", 0))

    def solve(self, time_limit: float, conflicts: int | None = None) -> bool | None:
        """True (SAT), False (UNSAT) or None (time limit or conflict budget reached).

        ``conflicts`` bounds this call's effort in solver conflicts, which makes the
        answer independent of the machine's speed and load (``time_limit`` is then
        only a safety net).
        """
        deadline = time.monotonic() + max(time_limit, 0.0)
        start = self.conflicts
        while True:
            step = CONFLICT_SLICE if conflicts is None else min(CONFLICT_SLICE, int(conflicts) - (self.conflicts - start))
            if step <= 0:
                return None
            self._solver.conf_budget(step)
            result = self._solver.solve_limited()
            if result is not None:
                self._model = self._solver.get_model() if result else None
                return result
            if time.monotonic() >= deadline:
                return None

    def program(self) -> tuple[Step, ...]:
        if self._model is None:
            raise SolverError("no model: the last solve was not satisfiable")
        return decode(self.template, self.pool, self._model)

    def close(self) -> None:
        self._solver.delete()


__all__ = ["structure_cnf", "sample_cnf", "sample_clauses", "decode", "SatSession", "CONFLICT_SLICE"]
