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
    row = np.asarray(literal_row, bool)
    if row.shape != (template.n_literals,):
        raise SolverError(f"sample row has shape {row.shape}, template has {template.n_literals} literals")
    truth = row.tolist()
    c = template.n_literals
    clauses: list[list[int]] = []
    add = clauses.append
    vals: list[int] = []
    for i in range(template.steps):
        v = pool.id(("val", key, i))
        vals.append(v)
        a = pool.id(("in", key, i, "a"))
        b = pool.id(("in", key, i, "b"))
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
        cnf, self.pool = structure_cnf(template)
        self._solver = Solver(name=solver, bootstrap_with=cnf.clauses)
        self._ids = _StructureIds(template, self.pool)
        self._model = None

    def add_sample(self, key, literal_row: np.ndarray, label: bool) -> None:
        self._solver.append_formula(sample_clauses(self.template, self.pool, key, literal_row, label, self._ids))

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
