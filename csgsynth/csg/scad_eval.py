"""Evaluate an OpenSCAD syntax tree into a CSG tree (transforms baked into primitives).

Scoping follows OpenSCAD 2021.01: ordinary variables are lexical, special variables
(``$fn``, ``$fa``, ``$fs``, ...) are dynamic, i.e. a ``$fn`` passed to a call or set in a
module is seen by everything instantiated inside it. In each scope all assignments are
made before any module is instantiated, and module and function definitions are
visible throughout their scope.

Geometry
--------
* ``cube``/``cylinder``/``sphere`` become :class:`Box`/:class:`CappedCone`/:class:`Ball`
  leaves with the resolved fragment count as their meshing hint; a ``cylinder`` or
  ``sphere`` whose ``$fn`` is set and gives at most ``POLYGONAL_MAX_FRAGMENTS``
  fragments is the prism / polyhedron OpenSCAD draws, a :class:`Polytope` with
  OpenSCAD's vertex placement.
* ``rotate_extrude() translate([R, y]) circle(r)`` with ``R > r`` is a :class:`Ring`.
* A group (a module call, a block, ``for``, ``if``) with several children is their
  union, ``union``/``intersection``/``difference`` are the tree's n-ary nodes, and a node
  with one child is that child. Nothing else is flattened, so ``node_count`` counts the
  program as written.
* Empty geometry (a zero-size primitive, an empty group) is dropped as OpenSCAD drops
  it: from unions; an intersection with an empty child is empty; a difference whose
  first child is empty is empty. The reserved ``csgsynth_empty()`` is an explicit
  ``EMPTY`` node and is kept.
* The writer's reserved modules (``csgsynth_halfspace_*``, ``csgsynth_complement``,
  ``csgsynth_polytope``, ``csgsynth_empty``, ``csgsynth_everything``) are read back as
  the exact leaves and nodes; their definitions in a file's prelude are ignored.
* A round primitive under a transform that is a similarity only up to printing
  precision (a rotation matrix written with 6 digits) is placed with the nearest
  similarity; a visibly non-uniform scale or shear is an error.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, ScadError
from .fragments import DEFAULT_FA, DEFAULT_FN, DEFAULT_FS
from .scad_lexer import ScadUnsupportedError
from .scad_modules import BUILTIN_MODULES, OMIT, show, union_of
from .scad_parser import (
    Argument,
    Assignment,
    Binary,
    Call,
    Expr,
    FunctionDef,
    If,
    Index,
    Instantiation,
    Literal,
    Member,
    ModuleDef,
    Range,
    Stmt,
    Ternary,
    Unary,
    Var,
    Vector,
)
from .scad_values import BUILTIN_FUNCTIONS, RangeValue, binary_op, is_number, to_text, truthy, unary_op
from .solids import Polytope, Solid
from .surfaces import Cone, Cylinder, Plane, Sphere, Surface, Torus
from .tree import EMPTY, EVERYTHING, Complement, Leaf, Node

MAX_CALL_DEPTH = 100  # nested user module / function calls
# Module instantiations allowed per file, plus one per source character (see parse_scad):
# a guard against exponential programs that still lets big written trees through.
MAX_INSTANTIATIONS = 50_000
SIMILARITY_SLACK = 1e-5  # relative spread of singular values accepted as printing noise

# Reserved modules written by csgsynth's SCAD writer, with their parameters.
RESERVED_MODULES = {
    "csgsynth_halfspace_plane": ("normal", "offset"),
    "csgsynth_halfspace_sphere": ("center", "radius"),
    "csgsynth_halfspace_cylinder": ("point", "axis", "radius"),
    "csgsynth_halfspace_cone": ("apex", "axis", "half_angle_deg"),
    "csgsynth_halfspace_torus": ("center", "axis", "major", "minor"),
    "csgsynth_polytope": ("planes", "vertices"),
    "csgsynth_complement": (),
    "csgsynth_empty": (),
    "csgsynth_everything": (),
}

UNSUPPORTED_MODULES = frozenset({
    "hull", "minkowski", "import", "text", "polyhedron", "linear_extrude", "surface", "offset",
    "projection", "resize", "square", "polygon", "circle", "child", "parent_module", "roof",
})

_MIN_RESOLUTION = 0.01  # OpenSCAD's F_MINIMUM: smaller $fs / $fa are clamped to it
_SPECIAL_DEFAULTS = {"$fn": DEFAULT_FN, "$fa": DEFAULT_FA, "$fs": DEFAULT_FS, "$t": 0.0, "$preview": False}


class _Frame:
    """A user module call: its children statements and the context they were written in."""

    __slots__ = ("children", "context")

    def __init__(self, children: tuple[Stmt, ...], context: "_Context"):
        self.children = children
        self.context = context

    def scope(self, dynamic: "_Context") -> "_Context":
        """The context the children are instantiated in: lexically the call site's,
        dynamically (for ``$`` variables) that of the ``children()`` statement."""
        return _Context(self.context, dynamic)

    def geometry_children(self) -> list[Stmt]:
        return [s for s in self.children if isinstance(s, (Instantiation, If))]


class _Context:
    """One scope: variables, modules and functions, with lexical and dynamic parents."""

    __slots__ = ("vars", "modules", "functions", "lexical", "dynamic", "frame")

    def __init__(self, lexical: "_Context | None", dynamic: "_Context | None", frame: _Frame | None = None):
        self.vars: dict[str, object] = {}
        self.modules: dict[str, tuple[ModuleDef, _Context]] = {}
        self.functions: dict[str, tuple[FunctionDef, _Context]] = {}
        self.lexical = lexical
        self.dynamic = dynamic
        self.frame = frame if frame is not None else (lexical.frame if lexical is not None else None)

    def child(self) -> "_Context":
        return _Context(self, self)

    def lookup(self, name: str) -> tuple[bool, object]:
        special = name.startswith("$")
        ctx = self
        while ctx is not None:
            if name in ctx.vars:
                return True, ctx.vars[name]
            ctx = ctx.dynamic if special else ctx.lexical
        return False, None

    def find(self, table: str, name: str):
        ctx = self
        while ctx is not None:
            found = getattr(ctx, table).get(name)
            if found is not None:
                return found
            ctx = ctx.lexical
        return None


class _Evaluator:
    def __init__(self, path: str | None, max_instantiations: int = MAX_INSTANTIATIONS):
        self.path = path
        self.depth = 0
        self.max_instantiations = max_instantiations
        self.budget = max_instantiations
        self.current: Stmt | None = None  # the statement being instantiated, for errors without a position
        self.root: Node | None = None
        self.root_set = False

    # -- errors
    def error(self, message: str, where) -> ScadError:
        return ScadError(message, getattr(where, "line", 0), getattr(where, "column", 0), self.path)

    def unsupported(self, message: str, where) -> ScadUnsupportedError:
        return ScadUnsupportedError(message, where.line, where.column, self.path)

    # -- expressions
    def value(self, expr: Expr, ctx: _Context):
        if isinstance(expr, Literal):
            return expr.value
        if isinstance(expr, Var):
            return self.variable(expr, ctx)
        if isinstance(expr, Vector):
            return [self.value(item, ctx) for item in expr.items]
        if isinstance(expr, Binary):
            left = self.value(expr.left, ctx)
            if expr.op == "&&" and not truthy(left):
                return False
            if expr.op == "||" and truthy(left):
                return True
            return binary_op(expr.op, left, self.value(expr.right, ctx))
        if isinstance(expr, Unary):
            return unary_op(expr.op, self.value(expr.operand, ctx))
        if isinstance(expr, Ternary):
            branch = expr.then if truthy(self.value(expr.condition, ctx)) else expr.otherwise
            return self.value(branch, ctx)
        if isinstance(expr, Range):
            start = self.value(expr.start, ctx)
            step = 1.0 if expr.step is None else self.value(expr.step, ctx)
            end = self.value(expr.end, ctx)
            if not all(is_number(v) for v in (start, step, end)):
                raise self.error("range bounds and step must be numbers", expr)
            return RangeValue(start, step, end)
        if isinstance(expr, Call):
            return self.call_function(expr, ctx)
        if isinstance(expr, Index):
            target, index = self.value(expr.target, ctx), self.value(expr.index, ctx)
            if isinstance(target, (list, str)) and is_number(index) and math.isfinite(index):
                i = int(math.floor(index))
                return target[i] if 0 <= i < len(target) else None
            return None
        if isinstance(expr, Member):
            target = self.value(expr.target, ctx)
            i = {"x": 0, "y": 1, "z": 2}.get(expr.name)
            if isinstance(target, list) and i is not None and i < len(target):
                return target[i]
            return None
        raise self.error(f"cannot evaluate {type(expr).__name__}", expr)  # pragma: no cover

    def variable(self, expr: Var, ctx: _Context):
        found, value = ctx.lookup(expr.name)
        if found:
            return value
        if expr.name == "$children":
            frame = ctx.frame
            return float(len(frame.geometry_children())) if frame is not None else 0.0
        if expr.name in _SPECIAL_DEFAULTS:
            return _SPECIAL_DEFAULTS[expr.name]
        if expr.name.startswith("$"):
            return None
        if expr.name == "PI":
            return math.pi
        raise self.error(f"unknown variable '{expr.name}'", expr)

    def call_function(self, expr: Call, ctx: _Context):
        if not isinstance(expr.callee, Var):
            raise self.unsupported("unsupported construct: calling a computed function value", expr)
        name = expr.callee.name
        found = ctx.find("functions", name)
        if found is None:
            builtin = BUILTIN_FUNCTIONS.get(name)
            if builtin is None:
                if name in ("rands", "lookup", "search", "version", "version_num", "parent_module", "chr", "ord"):
                    raise self.unsupported(f"unsupported function '{name}'", expr)
                raise self.error(f"unknown function '{name}'", expr)
            return builtin([self.value(a.value, ctx) for a in expr.args])
        definition, def_ctx = found
        body_ctx = _Context(def_ctx, ctx)
        self.bind_parameters(definition.params, expr.args, ctx, body_ctx, name)
        self.enter(expr, f"function '{name}'")
        result = self.value(definition.body, body_ctx)
        self.depth -= 1
        return result

    def enter(self, where, what: str) -> None:
        self.depth += 1
        if self.depth > MAX_CALL_DEPTH:
            raise self.error(f"recursion too deep: more than {MAX_CALL_DEPTH} nested calls (in {what})", where)

    def bind_parameters(self, params, args: tuple[Argument, ...], caller: _Context, body: _Context, name: str) -> None:
        names = [p.name for p in params]
        positional = [a for a in args if a.name is None]
        for param, arg in zip(params, positional):
            body.vars[param.name] = self.value(arg.value, caller)
        for arg in args:
            if arg.name is not None and (arg.name in names or arg.name.startswith("$")):
                body.vars[arg.name] = self.value(arg.value, caller)
        for param in params:
            if param.name not in body.vars:
                body.vars[param.name] = None if param.default is None else self.value(param.default, body)

    # -- statements
    def body(self, stmts: tuple[Stmt, ...] | list[Stmt], ctx: _Context, matrix: np.ndarray) -> list:
        """Hoist definitions, make the assignments, then instantiate: the children results."""
        self.declare(stmts, ctx)
        results = []
        for stmt in stmts:
            if isinstance(stmt, (Instantiation, If)):
                result = self.instantiate(stmt, ctx, matrix)
                if result is not OMIT:
                    results.append(result)
        return results

    def declare(self, stmts, ctx: _Context) -> None:
        for stmt in stmts:
            if isinstance(stmt, ModuleDef) and stmt.name not in RESERVED_MODULES:
                ctx.modules[stmt.name] = (stmt, ctx)
            elif isinstance(stmt, FunctionDef):
                ctx.functions[stmt.name] = (stmt, ctx)
        for stmt in stmts:
            if isinstance(stmt, Assignment):
                ctx.vars[stmt.name] = self.value(stmt.value, ctx)

    def instantiate(self, stmt: Stmt, ctx: _Context, matrix: np.ndarray):
        self.budget -= 1
        self.current = stmt
        if self.budget < 0:
            raise self.error(f"the program instantiates more than {self.max_instantiations} modules", stmt)
        if isinstance(stmt, If):
            branch = stmt.then if truthy(self.value(stmt.condition, ctx)) else stmt.otherwise
            return union_of(self.body(branch, ctx.child(), matrix))
        if stmt.modifier in ("*", "%"):  # disabled / background: not part of the geometry
            return OMIT
        result = self.module(stmt, ctx, matrix)
        if stmt.modifier == "!" and not self.root_set:
            self.root_set = True
            self.root = None if result is OMIT else result
        return result

    def module(self, stmt: Instantiation, ctx: _Context, matrix: np.ndarray):
        name = stmt.name
        if name in RESERVED_MODULES:
            return self.reserved(stmt, ctx, matrix)
        found = ctx.find("modules", name)
        if found is not None:
            return self.user_module(stmt, ctx, matrix, *found)
        handler = BUILTIN_MODULES.get(name)
        if handler is not None:
            return handler(self, stmt, ctx, matrix)
        if name in UNSUPPORTED_MODULES:
            raise self.unsupported(f"unsupported construct '{name}'", stmt)
        raise self.error(f"unknown module '{name}'", stmt)

    def user_module(self, stmt: Instantiation, ctx: _Context, matrix, definition: ModuleDef, def_ctx: _Context):
        body_ctx = _Context(def_ctx, ctx, _Frame(stmt.children, ctx))
        self.bind_parameters(definition.params, stmt.args, ctx, body_ctx, stmt.name)
        self.enter(stmt, f"module '{stmt.name}'")
        result = union_of(self.body(definition.body, body_ctx, matrix))
        self.depth -= 1
        return result

    def arguments(self, stmt: Instantiation, ctx: _Context, signature: tuple[str, ...]) -> tuple[dict, _Context]:
        """Bind a built-in's arguments: ``(values by parameter name, context for its children)``."""
        values: dict[str, object] = {}
        call_ctx = ctx.child()
        positional = [a for a in stmt.args if a.name is None]
        for name, arg in zip(signature, positional):
            values[name] = self.value(arg.value, ctx)
        for arg in stmt.args:
            if arg.name is None:
                continue
            if arg.name.startswith("$"):
                call_ctx.vars[arg.name] = self.value(arg.value, ctx)
            elif arg.name in signature:
                values[arg.name] = self.value(arg.value, ctx)
        return values, call_ctx

    def children(self, stmt: Instantiation, call_ctx: _Context, matrix) -> list:
        return self.body(stmt.children, call_ctx, matrix)

    # -- value checks
    def number(self, value, what: str, where) -> float:
        if not is_number(value) or not math.isfinite(value):
            raise self.error(f"{what} must be a finite number, got {show(value)}", where)
        return value

    def vector3(self, value, what: str, where, pad: float, minimum: int = 2) -> np.ndarray:
        if not isinstance(value, list) or not minimum <= len(value) <= 3 or not all(is_number(v) for v in value):
            count = "3" if minimum == 3 else f"{minimum} to 3"
            raise self.error(f"{what} must be a vector of {count} numbers, got {show(value)}", where)
        out = np.array(list(value) + [pad] * (3 - len(value)), float)
        if not np.all(np.isfinite(out)):
            raise self.error(f"{what} must be finite, got {to_text(value)}", where)
        return out

    def special(self, ctx: _Context, name: str) -> float:
        value = self.variable(Var(0, 0, name), ctx)
        return value if is_number(value) and math.isfinite(value) else _SPECIAL_DEFAULTS[name]

    def resolution(self, ctx: _Context) -> tuple[float, float, float]:
        """``($fn, $fs, $fa)`` as OpenSCAD 2021.01 uses them: $fs and $fa clamped to 0.01,
        a non-finite $fn gives 3 fragments."""
        fn = self.variable(Var(0, 0, "$fn"), ctx)
        if is_number(fn) and not math.isfinite(fn):
            fn = 3.0
        elif not is_number(fn):
            fn = DEFAULT_FN
        fs = max(self.special(ctx, "$fs"), _MIN_RESOLUTION)
        fa = max(self.special(ctx, "$fa"), _MIN_RESOLUTION)
        return fn, fs, fa

    # -- placing primitives
    def place(self, primitive: Solid | Surface, matrix: np.ndarray, where, what: str):
        """``Leaf(primitive)`` under ``matrix``; None if the transform flattens a solid."""
        if np.array_equal(matrix, np.eye(4)):
            return Leaf(primitive)
        lin = matrix[:3, :3]
        scale = float(np.max(np.abs(lin))) or 1.0
        with np.errstate(all="ignore"):  # a singular or huge matrix is judged below, not warned about
            flat = not abs(np.linalg.det(lin / scale)) > 1e-12
        if flat:
            if isinstance(primitive, Solid):
                return None  # OpenSCAD flattens it to nothing
            raise self.error(f"a singular transform (zero scale) of a {what} halfspace", where)
        try:
            return Leaf(primitive.transformed(matrix))
        except InputError:
            pass
        u, s, vt = np.linalg.svd(lin)
        if s.max() - s.min() > SIMILARITY_SLACK * s.mean():
            raise self.error(
                f"a non-uniform scale or shear of a {what} is not supported (scale factors {s.round(6).tolist()})",
                where,
            )
        snapped = matrix.copy()
        snapped[:3, :3] = s.mean() * (u @ vt)
        try:
            return Leaf(primitive.transformed(snapped))
        except InputError as exc:
            raise self.error(str(exc), where) from None

    # -- reserved modules of the writer
    def reserved(self, stmt: Instantiation, ctx: _Context, matrix):
        name = stmt.name
        values, call_ctx = self.arguments(stmt, ctx, RESERVED_MODULES[name])
        if name == "csgsynth_complement":
            return Complement(union_of(self.children(stmt, call_ctx, matrix)) or EMPTY)
        if name == "csgsynth_empty":
            return EMPTY
        if name == "csgsynth_everything":
            return EVERYTHING
        missing = [p for p in RESERVED_MODULES[name] if values.get(p) is None]
        if missing:
            raise self.error(f"{name} needs its argument '{missing[0]}'", stmt)
        try:
            primitive = self.reserved_primitive(name, values, stmt)
        except InputError as exc:
            if isinstance(exc, ScadError):
                raise
            raise self.error(f"{name}: {exc}", stmt) from None
        return self.place(primitive, matrix, stmt, name.removeprefix("csgsynth_").removeprefix("halfspace_"))

    def reserved_primitive(self, name: str, v: dict, stmt):
        def vec(key):
            return self.vector3(v[key], f"{name} {key}", stmt, 0.0, 3)

        def num(key):
            return self.number(v[key], f"{name} {key}", stmt)

        if name == "csgsynth_halfspace_plane":
            return Plane(tuple(vec("normal")), num("offset"))
        if name == "csgsynth_halfspace_sphere":
            return Sphere(tuple(vec("center")), num("radius"))
        if name == "csgsynth_halfspace_cylinder":
            return Cylinder(tuple(vec("point")), tuple(vec("axis")), num("radius"))
        if name == "csgsynth_halfspace_cone":
            return Cone(tuple(vec("apex")), tuple(vec("axis")), math.radians(num("half_angle_deg")))
        if name == "csgsynth_halfspace_torus":
            return Torus(tuple(vec("center")), tuple(vec("axis")), num("major"), num("minor"))
        planes, vertices = v["planes"], v["vertices"]
        if not isinstance(planes, list) or not all(isinstance(p, list) and len(p) == 4 and all(map(is_number, p)) for p in planes):
            raise self.error(f"{name} planes must be a list of [nx, ny, nz, offset]", stmt)
        if not isinstance(vertices, list):
            raise self.error(f"{name} vertices must be a list of points", stmt)
        return Polytope(
            tuple(Plane(tuple(p[:3]), p[3]) for p in planes),
            tuple(tuple(self.vector3(x, f"{name} vertex", stmt, 0.0, 3)) for x in vertices),
        )


def evaluate_program(
    program: tuple[Stmt, ...], path: str | None = None, *, max_instantiations: int = MAX_INSTANTIATIONS
) -> Node:
    """The CSG tree of a parsed OpenSCAD program.

    Parameters
    ----------
    program : tuple of Stmt
        From :func:`csgsynth.csg.scad_parser.parse_program`.
    path : str, optional
        Named in error messages.
    max_instantiations : int
        Refuse programs that instantiate more modules (a guard against exponential
        recursion; :data:`MAX_INSTANTIATIONS` by default).

    Raises
    ------
    ScadError
        With ``line:column`` for every problem; ``ScadUnsupportedError`` (also an
        ``UnsupportedError``) for constructs outside the subset; "no geometry" when
        the program draws nothing.
    """
    evaluator = _Evaluator(path, max_instantiations)
    try:
        results = evaluator.body(program, _Context(None, None), np.eye(4))
    except RecursionError:
        raise evaluator.error("the program is nested too deeply to evaluate", evaluator.current) from None
    tree = evaluator.root if evaluator.root_set else union_of(results)
    if tree is None:
        raise ScadError("no geometry: the program draws nothing", 0, 0, path)
    return tree


__all__ = [
    "evaluate_program",
    "RESERVED_MODULES",
    "UNSUPPORTED_MODULES",
    "MAX_CALL_DEPTH",
    "MAX_INSTANTIATIONS",
]
