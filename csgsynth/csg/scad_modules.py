"""OpenSCAD's built-in modules for the evaluator of :mod:`csgsynth.csg.scad_eval`.

Each handler is ``(evaluator, statement, context, matrix) -> Node | None | OMIT``:
``None`` is empty geometry, ``OMIT`` no child at all (``echo``). The rules for empty
children are OpenSCAD's: dropped from unions, an intersection with an empty child is
empty, a difference whose first child is empty is empty.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .fragments import POLYGONAL_MAX_FRAGMENTS, fragments_from_r
from .scad_geometry import (
    linear,
    mirror_matrix,
    polygonal_cylinder,
    polygonal_sphere,
    rotation_axis,
    rotation_xyz,
    translation,
)
from .scad_parser import If, Instantiation
from .scad_values import MAX_RANGE_ELEMENTS, RangeValue, is_number, to_text
from .solids import Ball, Box, CappedCone, Ring
from .tree import Difference, Intersection, Node, Union

if TYPE_CHECKING:  # pragma: no cover
    from .scad_eval import _Context, _Evaluator

OMIT = object()  # an instantiation that contributes no child at all (echo, a disabled '*' node)


def union_of(results: list) -> Node | None:
    kids = [r for r in results if r is not None]
    if not kids:
        return None
    return kids[0] if len(kids) == 1 else Union(*kids)


def intersection_of(results: list) -> Node | None:
    if not results or any(r is None for r in results):
        return None
    return results[0] if len(results) == 1 else Intersection(*results)


def difference_of(results: list) -> Node | None:
    if not results or results[0] is None:
        return None
    kids = [results[0]] + [r for r in results[1:] if r is not None]
    return kids[0] if len(kids) == 1 else Difference(*kids)


def show(value) -> str:
    return f'"{value}"' if isinstance(value, str) else to_text(value)


def _group(ev: "_Evaluator", stmt: Instantiation, ctx: "_Context", matrix):
    _, call_ctx = ev.arguments(stmt, ctx, ())
    return union_of(ev.children(stmt, call_ctx, matrix))


def _ignored(ev: "_Evaluator", stmt: Instantiation, ctx: "_Context", matrix):
    """``echo``/``assert``: no geometry of their own; children (if any) are a group."""
    if not stmt.children:
        return OMIT
    return _group(ev, stmt, ctx, matrix)


def _operation(combine):
    def handler(ev: "_Evaluator", stmt: Instantiation, ctx: "_Context", matrix):
        _, call_ctx = ev.arguments(stmt, ctx, ())
        return combine(ev.children(stmt, call_ctx, matrix))
    return handler


def _transform(signature: tuple[str, ...], build):
    def handler(ev: "_Evaluator", stmt: Instantiation, ctx: "_Context", matrix):
        values, call_ctx = ev.arguments(stmt, ctx, signature)
        return union_of(ev.children(stmt, call_ctx, matrix @ build(ev, values, stmt)))
    return handler


def _translate(ev, values, stmt):
    if values.get("v") is None:
        return np.eye(4)
    return translation(ev.vector3(values["v"], "translate vector", stmt, 0.0))


def _rotate(ev, values, stmt):
    a, v = values.get("a"), values.get("v")
    if a is None:
        return np.eye(4)
    if isinstance(a, list):
        return linear(rotation_xyz(ev.vector3(a, "rotate angles", stmt, 0.0, 1)))
    angle = ev.number(a, "rotate angle", stmt)
    axis = np.array([0.0, 0.0, 1.0])
    if isinstance(v, list) and len(v) == 3 and all(map(is_number, v)) and any(x != 0 for x in v):
        axis = ev.vector3(v, "rotate axis", stmt, 0.0, 3)
    return linear(rotation_axis(angle, axis))


def _scale(ev, values, stmt):
    v = values.get("v")
    if v is None:
        return np.eye(4)
    if is_number(v):
        factors = np.full(3, ev.number(v, "scale factor", stmt))
    else:
        factors = ev.vector3(v, "scale vector", stmt, 1.0)
    return linear(np.diag(factors))


def _mirror(ev, values, stmt):
    v = values.get("v", [1.0, 0.0, 0.0])
    return linear(mirror_matrix(ev.vector3(v, "mirror normal", stmt, 0.0)))


def _multmatrix(ev, values, stmt):
    m = values.get("m")
    ok = isinstance(m, list) and 3 <= len(m) <= 4 and all(
        isinstance(row, list) and 3 <= len(row) <= 4 and all(map(is_number, row)) for row in m
    )
    if not ok:
        raise ev.error(f"multmatrix needs a 3x4 or 4x4 matrix, got {to_text(m)}", stmt)
    out = np.eye(4)
    for i, row in enumerate(m):
        out[i, : len(row)] = row
    if not np.all(np.isfinite(out)):
        raise ev.error("multmatrix matrix must be finite", stmt)
    if not np.array_equal(out[3], [0.0, 0.0, 0.0, 1.0]):
        raise ev.unsupported("unsupported construct: a projective multmatrix (last row not [0, 0, 0, 1])", stmt)
    return out


def _cube(ev: "_Evaluator", stmt, ctx, matrix):
    values, _ = ev.arguments(stmt, ctx, ("size", "center"))
    size = values.get("size", 1.0)
    if is_number(size):
        sizes = np.full(3, ev.number(size, "cube size", stmt))
    elif isinstance(size, list):
        sizes = ev.vector3(size, "cube size", stmt, 0.0, 3)
    else:
        raise ev.error(f"cube size must be a number or a vector of 3 numbers, got {show(size)}", stmt)
    if np.any(sizes <= 0):
        return None  # OpenSCAD draws nothing for a zero or negative size
    return ev.place(Box.cube(sizes, values.get("center") is True), matrix, stmt, "cube")


def _radius(ev, values, stmt, diameter: str, radius: str):
    if values.get(diameter) is not None:
        return ev.number(values[diameter], diameter, stmt) / 2.0
    if values.get(radius) is not None:
        return ev.number(values[radius], radius, stmt)
    return None


def _cylinder(ev: "_Evaluator", stmt, ctx, matrix):
    values, call_ctx = ev.arguments(stmt, ctx, ("h", "r1", "r2", "center", "r", "d", "d1", "d2"))
    h = ev.number(values.get("h", 1.0), "cylinder h", stmt) if values.get("h") is not None else 1.0
    r1 = r2 = 1.0
    r = _radius(ev, values, stmt, "d", "r")
    if r is not None:
        r1 = r2 = r
    first, second = _radius(ev, values, stmt, "d1", "r1"), _radius(ev, values, stmt, "d2", "r2")
    r1 = first if first is not None else r1
    r2 = second if second is not None else r2
    center = values.get("center") is True
    if h <= 0 or r1 < 0 or r2 < 0 or (r1 <= 0 and r2 <= 0):
        return None
    fn, fs, fa = ev.resolution(call_ctx)
    fragments = fragments_from_r(max(r1, r2), fn, fs, fa)
    if fn > 0 and fragments <= POLYGONAL_MAX_FRAGMENTS:
        return ev.place(polygonal_cylinder(h, r1, r2, center, fragments), matrix, stmt, "cylinder")
    base = (0.0, 0.0, -h / 2.0 if center else 0.0)
    return ev.place(CappedCone(base, (0.0, 0.0, 1.0), h, r1, r2, fragments), matrix, stmt, "cylinder")


def _sphere(ev: "_Evaluator", stmt, ctx, matrix):
    values, call_ctx = ev.arguments(stmt, ctx, ("r", "d"))
    r = _radius(ev, values, stmt, "d", "r")
    r = 1.0 if r is None else r
    if r <= 0:
        return None
    fn, fs, fa = ev.resolution(call_ctx)
    fragments = fragments_from_r(r, fn, fs, fa)
    if fn > 0 and fragments <= POLYGONAL_MAX_FRAGMENTS:
        return ev.place(polygonal_sphere(r, fragments), matrix, stmt, "sphere")
    return ev.place(Ball((0.0, 0.0, 0.0), r, fragments), matrix, stmt, "sphere")


def _rotate_extrude(ev: "_Evaluator", stmt, ctx, matrix):
    values, call_ctx = ev.arguments(stmt, ctx, ("angle", "convexity"))
    angle = values.get("angle")
    if angle is not None and (not is_number(angle) or abs(angle) != 360.0):
        raise ev.unsupported(f"unsupported construct: rotate_extrude with angle = {to_text(angle)} (only 360)", stmt)
    shape = "rotate_extrude() translate([R, 0]) circle(r)"
    ev.declare(stmt.children, call_ctx)
    shapes = [s for s in stmt.children if isinstance(s, (Instantiation, If))]
    if len(shapes) != 1 or not isinstance(shapes[0], Instantiation) or shapes[0].name != "translate":
        raise ev.unsupported(f"unsupported construct: rotate_extrude of anything but {shape}", stmt)
    move = shapes[0]
    move_values, move_ctx = ev.arguments(move, call_ctx, ("v",))
    offset = _translate(ev, move_values, move)[:3, 3]
    ev.declare(move.children, move_ctx)
    circles = [s for s in move.children if isinstance(s, (Instantiation, If))]
    if len(circles) != 1 or not isinstance(circles[0], Instantiation) or circles[0].name != "circle":
        raise ev.unsupported(f"unsupported construct: rotate_extrude of anything but {shape}", move)
    circle = circles[0]
    circle_values, circle_ctx = ev.arguments(circle, move_ctx, ("r", "d"))
    r = _radius(ev, circle_values, circle, "d", "r")
    r = 1.0 if r is None else r
    major = abs(float(offset[0]))
    if r <= 0:
        return None
    if major <= r:
        raise ev.unsupported(
            f"unsupported construct: a spindle or horn torus (R = {to_text(major)} <= r = {to_text(r)}) in rotate_extrude",
            stmt,
        )
    fn, fs, fa = ev.resolution(call_ctx)
    sweep = fragments_from_r(major + r, fn, fs, fa)
    tube = fragments_from_r(r, *ev.resolution(circle_ctx))
    ring = Ring((0.0, 0.0, float(offset[1])), (0.0, 0.0, 1.0), major, r, sweep, tube)
    return ev.place(ring, matrix, stmt, "torus")


def _for(intersect: bool):
    def handler(ev: "_Evaluator", stmt: Instantiation, ctx: "_Context", matrix):
        iterations: list = []

        def loop(k: int, scope: "_Context") -> None:
            if k == len(stmt.args):
                iterations.append(union_of(ev.body(stmt.children, scope.child(), matrix)))
                return
            arg = stmt.args[k]
            if arg.name is None:
                raise ev.error("for needs 'name = values' arguments", arg)
            for item in _iterate(ev, ev.value(arg.value, scope), arg):
                inner = scope.child()
                inner.vars[arg.name] = item
                loop(k + 1, inner)

        loop(0, ctx)
        return intersection_of(iterations) if intersect else union_of(iterations)
    return handler


def _iterate(ev: "_Evaluator", value, where) -> list:
    if isinstance(value, RangeValue):
        if value.count() > MAX_RANGE_ELEMENTS:
            raise ev.error(f"range with more than {MAX_RANGE_ELEMENTS} elements", where)
        return value.values()
    if value is None:
        return []
    if isinstance(value, list):
        return value
    return [value]


def _let(ev: "_Evaluator", stmt: Instantiation, ctx: "_Context", matrix):
    scope = ctx.child()
    for arg in stmt.args:
        if arg.name is None:
            raise ev.error("let needs 'name = value' arguments", arg)
        scope.vars[arg.name] = ev.value(arg.value, scope)
    return union_of(ev.body(stmt.children, scope.child(), matrix))


def _children(ev: "_Evaluator", stmt: Instantiation, ctx: "_Context", matrix):
    frame = ctx.frame
    if frame is None:
        raise ev.error("children() outside of a module", stmt)
    values, _ = ev.arguments(stmt, ctx, ("index",))
    scope = frame.scope(ctx)
    ev.declare(frame.children, scope)
    kids = frame.geometry_children()
    index = values.get("index")
    if index is None:
        chosen = kids
    else:
        picks = _iterate(ev, index, stmt)
        chosen = [kids[int(i)] for i in picks if is_number(i) and 0 <= int(i) < len(kids)]
    results = [ev.instantiate(s, scope, matrix) for s in chosen]
    return union_of([r for r in results if r is not OMIT])


BUILTIN_MODULES = {
    "cube": _cube,
    "cylinder": _cylinder,
    "sphere": _sphere,
    "rotate_extrude": _rotate_extrude,
    "translate": _transform(("v",), _translate),
    "rotate": _transform(("a", "v"), _rotate),
    "scale": _transform(("v",), _scale),
    "mirror": _transform(("v",), _mirror),
    "multmatrix": _transform(("m",), _multmatrix),
    "union": _operation(union_of),
    "intersection": _operation(intersection_of),
    "difference": _operation(difference_of),
    "group": _group,
    "render": _group,
    "color": _group,
    "echo": _ignored,
    "assert": _ignored,
    "for": _for(intersect=False),
    "intersection_for": _for(intersect=True),
    "let": _let,
    "children": _children,
}


__all__ = ["BUILTIN_MODULES", "OMIT", "union_of", "intersection_of", "difference_of", "show"]
