"""The tree template for z3: integer choices, Boolean sample values.

The same program space as :mod:`csgsynth.encodings.sat`, stated in SMT terms: step
``i`` has integer variables ``op_i`` (an index into ``OPERATORS``), ``a_i < b_i``
(argument ids), and at each constrained sample a Boolean value ``v_i``; the same
symmetry breaking (ordered arguments, left-deep associative chains, reversed
breadth-first step numbering) is imposed.
"""

from __future__ import annotations

import numpy as np

from ..errors import SolverError
from .template import COMMUTATIVE_CHAINS, OPERATORS, Step, Template


def _z3():
    try:
        import z3
    except ImportError as exc:  # pragma: no cover - z3-solver is a dependency
        raise SolverError("the smt backend needs the z3-solver package") from exc
    return z3


def structure_constraints(template: Template) -> tuple[list, dict]:
    """The tree shape of ``template`` as z3 constraints.

    Returns
    -------
    constraints : list of z3.BoolRef
    variables : dict
        ``("op", i)``, ``("arg", i, "a" | "b")`` → z3 Int.
    """
    z3 = _z3()
    n, c = template.steps, template.n_literals
    var: dict = {}
    out = []
    for i in range(n):
        var[("op", i)] = op = z3.Int(f"op_{i}")
        var[("arg", i, "a")] = a = z3.Int(f"a_{i}")
        var[("arg", i, "b")] = b = z3.Int(f"b_{i}")
        out += [op >= 0, op < len(OPERATORS), a >= 0, a < b, b < c + i]
    for j in range(n - 1):
        sid = template.step_id(j)
        uses = [z3.Or(var[("arg", i, "a")] == sid, var[("arg", i, "b")] == sid) for i in range(j + 1, n)]
        out.append(z3.PbEq([(u, 1) for u in uses], 1))
    # Reversed breadth-first numbering: parent(j) <= parent(j + 1).
    parent = {}
    for j in range(n - 1):
        sid = template.step_id(j)
        parent[j] = z3.Int(f"parent_{j}")
        for i in range(j + 1, n):
            is_parent = z3.Or(var[("arg", i, "a")] == sid, var[("arg", i, "b")] == sid)
            out.append(z3.Implies(is_parent, parent[j] == i))
    for j in range(n - 2):
        out.append(parent[j] <= parent[j + 1])
    for i in range(n):
        for name in COMMUTATIVE_CHAINS:
            code = OPERATORS.index(name)
            a_same = z3.Or([z3.And(var[("arg", i, "a")] == template.step_id(j), var[("op", j)] == code) for j in range(i)] or [z3.BoolVal(False)])
            b_same = z3.Or([z3.And(var[("arg", i, "b")] == template.step_id(j), var[("op", j)] == code) for j in range(i)] or [z3.BoolVal(False)])
            out.append(z3.Not(z3.And(var[("op", i)] == code, a_same, b_same)))
    negation = template.complement_of()
    for i in range(n):
        a, b, op = var[("arg", i, "a")], var[("arg", i, "b")], var[("op", i)]
        for j, k in template.complements:
            out.append(z3.Not(z3.And(a == j, b == k)))
        for j in negation:
            out.append(z3.Not(z3.And(op == OPERATORS.index("difference"), b == j)))
            out.append(z3.Not(z3.And(op == OPERATORS.index("reverse_difference"), a == j)))
    return out, var


def sample_constraints(template: Template, variables: dict, key, literal_row: np.ndarray, label: bool) -> list:
    """Constraints forcing the tree's value at one sample (named ``key``) to ``label``."""
    z3 = _z3()
    row = np.asarray(literal_row, bool)
    if row.shape != (template.n_literals,):
        raise SolverError(f"sample row has shape {row.shape}, template has {template.n_literals} literals")
    c = template.n_literals
    true_literals = [j for j in range(c) if row[j]]
    values = []
    out = []
    for i in range(template.steps):
        v = z3.Bool(f"v_{key}_{i}")

        def argument_value(choice):
            options = [choice == j for j in true_literals]
            options += [z3.And(choice == template.step_id(j), values[j]) for j in range(i)]
            return z3.Or(options) if options else z3.BoolVal(False)

        a = argument_value(variables[("arg", i, "a")])
        b = argument_value(variables[("arg", i, "b")])
        op = variables[("op", i)]
        out.append(v == z3.If(op == 0, z3.Or(a, b), z3.If(op == 1, z3.And(a, b), z3.If(op == 2, z3.And(a, z3.Not(b)), z3.And(b, z3.Not(a))))))
        values.append(v)
    out.append(values[-1] if label else z3.Not(values[-1]))
    return out


def decode(template: Template, variables: dict, model) -> tuple[Step, ...]:
    """Read the program back from a z3 model."""
    program = []
    for i in range(template.steps):
        code = model.eval(variables[("op", i)], model_completion=True).as_long()
        a = model.eval(variables[("arg", i, "a")], model_completion=True).as_long()
        b = model.eval(variables[("arg", i, "b")], model_completion=True).as_long()
        program.append(Step(OPERATORS[code], a, b))
    return tuple(program)


class SmtSession:
    """An incremental z3 solver over one template."""

    def __init__(self, template: Template, seed: int = 0):
        z3 = _z3()
        self.template = template
        self._solver = z3.Solver()
        self._solver.set("random_seed", int(seed))
        constraints, self.variables = structure_constraints(template)
        self._solver.add(constraints)
        self._model = None

    def add_sample(self, key, literal_row: np.ndarray, label: bool) -> None:
        self._solver.add(sample_constraints(self.template, self.variables, key, literal_row, label))

    def solve(self, time_limit: float) -> bool | None:
        z3 = _z3()
        self._solver.set("timeout", max(int(time_limit * 1000), 1))
        result = self._solver.check()
        if result == z3.sat:
            self._model = self._solver.model()
            return True
        self._model = None
        return False if result == z3.unsat else None

    def program(self) -> tuple[Step, ...]:
        if self._model is None:
            raise SolverError("no model: the last check was not satisfiable")
        return decode(self.template, self.variables, self._model)

    def close(self) -> None:
        self._solver = None


__all__ = ["structure_constraints", "sample_constraints", "decode", "SmtSession"]
