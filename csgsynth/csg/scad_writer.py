"""CSG tree -> readable OpenSCAD that csgsynth reads back to the same tree.

What is written
---------------
* Solid primitives as OpenSCAD's own primitives: ``Box`` as ``cube`` (under
  ``translate`` and ``rotate([x, y, z])`` when its frame is a rotation, under
  ``multmatrix`` when it is mirrored or sheared), ``CappedCone`` as ``cylinder``,
  ``Ball`` as ``sphere``, ``Ring`` as ``rotate_extrude() translate([R, 0]) circle(r)``.
  The fragment hint is written as ``$fn``; an unset hint as ``$fn = 64``
  (:data:`DEFAULT_WRITE_FN`). A round solid whose hint is at most 8 cannot be written as
  ``$fn`` (OpenSCAD, and csgsynth's reader, draw such a cylinder as a prism), so it is
  written with ``$fa``/``$fs`` giving the same count (a hint below 5 becomes 5).
* A ``Polytope`` as the reserved ``csgsynth_polytope(planes, vertices, faces)``, one
  leaf on reading; OpenSCAD draws it as the hull of its vertices.
* Halfspace leaves as ``csgsynth_halfspace_plane|sphere|cylinder|cone|torus(...)``,
  complements as ``csgsynth_complement() child``, ``EMPTY``/``EVERYTHING`` as
  ``csgsynth_empty()``/``csgsynth_everything()``. A prelude defines these modules in
  plain OpenSCAD, sized by ``csgsynth_extent`` (the radius of a ball about the origin
  that holds ``bound``), so that OpenSCAD renders the same solid inside ``bound``.
* Symmetry meta-parameters (InverseCSG 7.2): a dimension that several solids share
  exactly (a radius, a height, a cube side) is written once as a named variable,
  ``radius_1 = 0.42;``, and used by name, so that editing it edits them all; only
  equal values are named, so the tree read back is the same.
* ``union``/``intersection``/``difference`` as themselves, n-ary, never re-associated,
  so ``node_count`` is unchanged on reading back. Shared subtrees are written out at
  every use.

The output is byte-deterministic: numbers are Python's shortest round-trip ``repr``
(integers without ``.0``, ``-0`` as ``0``), two-space indentation.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .evaluate import bounds as tree_bounds
from .evaluate import depth, node_count
from .scad_parser import MAX_NESTING
from .scad_geometry import rotation_xyz
from .solids import Ball, Box, CappedCone, Polytope, Ring, Solid
from .surfaces import Cone, Cylinder, Plane, Sphere, Surface, Torus
from .tree import EMPTY, EVERYTHING, Complement, Difference, Intersection, Leaf, Node, Union, walk

DEFAULT_WRITE_FN = 64
INDENT = "  "
# Deeper trees would not read back: the reader nests at most MAX_NESTING levels, and a
# leaf adds up to 3 (translate, rotate, rotate_extrude ... circle).
MAX_SCAD_DEPTH = MAX_NESTING - 4

_FRAME = """module csgsynth_frame(origin, axis) {
  // z axis -> axis, origin -> origin
  translate(origin) rotate([0, acos(axis[2] / norm(axis)), atan2(axis[1], axis[0])]) children();
}"""

_PRELUDE = {
    "csgsynth_halfspace_plane": """module csgsynth_halfspace_plane(normal, offset) {
  // normal . x <= offset: a cube against the plane
  s = 4 * (csgsynth_extent + abs(offset));
  csgsynth_frame(offset * normal, normal) translate([0, 0, -s / 2]) cube(s, center = true);
}""",
    "csgsynth_halfspace_sphere": """module csgsynth_halfspace_sphere(center, radius) {
  translate(center) sphere(r = radius, $fn = csgsynth_fn);
}""",
    "csgsynth_halfspace_cylinder": """module csgsynth_halfspace_cylinder(point, axis, radius) {
  // an infinite cylinder, as long as the extent needs
  csgsynth_frame(point, axis)
    cylinder(h = 4 * (csgsynth_extent + norm(point)), r = radius, center = true, $fn = csgsynth_fn);
}""",
    "csgsynth_halfspace_cone": """module csgsynth_halfspace_cone(apex, axis, half_angle_deg) {
  // one nappe from the apex along the axis
  l = 2 * (csgsynth_extent + norm(apex));
  csgsynth_frame(apex, axis) cylinder(h = l, r1 = 0, r2 = l * tan(half_angle_deg), $fn = csgsynth_fn);
}""",
    "csgsynth_halfspace_torus": """module csgsynth_halfspace_torus(center, axis, major, minor) {
  csgsynth_frame(center, axis)
    rotate_extrude($fn = csgsynth_fn) translate([major, 0]) circle(r = minor, $fn = csgsynth_fn);
}""",
    "csgsynth_polytope": """module csgsynth_polytope(planes, vertices, faces) {
  // the intersection of planes [nx, ny, nz, d] (n . x <= d), drawn as the hull of its vertices
  hull() polyhedron(points = vertices, faces = faces);
}""",
    "csgsynth_complement": """module csgsynth_complement() {
  difference() {
    cube(4 * csgsynth_extent, center = true);
    children();
  }
}""",
    "csgsynth_empty": """module csgsynth_empty() {
}""",
    "csgsynth_everything": """module csgsynth_everything() {
  cube(4 * csgsynth_extent, center = true);
}""",
}

_NEEDS_FRAME = ("csgsynth_halfspace_plane", "csgsynth_halfspace_cylinder", "csgsynth_halfspace_cone",
                "csgsynth_halfspace_torus")


def number(x) -> str:
    """Shortest round-trip text of a float: ``2`` for 2.0, ``0`` for -0.0, else ``repr``."""
    x = float(x)
    if not math.isfinite(x):
        raise InputError(f"cannot write the non-finite number {x} to OpenSCAD")
    if x == 0.0:
        return "0"
    if x.is_integer() and abs(x) < 1e16:
        return str(int(x))
    return repr(x)


def vector(values) -> str:
    return "[" + ", ".join(number(v) for v in values) + "]"


def matrix_rows(m: np.ndarray) -> str:
    return "[" + ", ".join(vector(row) for row in m) + "]"


def _euler_xyz(rotation: np.ndarray) -> np.ndarray | None:
    """Angles ``[x, y, z]`` in degrees with ``rotation_xyz(angles) == rotation``, or None."""
    r = rotation
    beta = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))  # atan2, not asin: accurate near +-90
    if abs(math.cos(beta)) > 1e-9:
        alpha = math.atan2(r[2, 1], r[2, 2])
        gamma = math.atan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put the whole rotation about x
        gamma = 0.0
        alpha = math.atan2(r[0, 1], r[1, 1]) if beta > 0 else math.atan2(-r[0, 1], r[1, 1])
    angles = np.degrees([alpha, beta, gamma])
    if not np.allclose(rotation_xyz(angles), r, rtol=0.0, atol=1e-12):
        return None
    return angles


def _axis_angles(axis) -> np.ndarray:
    """``[0, y, z]`` degrees rotating +z onto the unit ``axis``."""
    a = np.asarray(axis, float)
    tilt = math.atan2(math.hypot(a[0], a[1]), a[2])  # atan2, not acos: accurate for axes near +-z
    return np.array([0.0, math.degrees(tilt), math.degrees(math.atan2(a[1], a[0]))])


def _placed(statement: str, origin, angles=None) -> str:
    parts = []
    if np.any(np.asarray(origin) != 0.0):
        parts.append(f"translate({vector(origin)})")
    if angles is not None and np.any(np.asarray(angles) != 0.0):
        parts.append(f"rotate({vector(angles)})")
    parts.append(statement)
    return " ".join(parts)


def _resolution(fragments: int | None, radius: float) -> str:
    """``$fn`` for a round solid's hint; ``$fa``/``$fs`` for a hint OpenSCAD's $fn would make polygonal."""
    k = DEFAULT_WRITE_FN if fragments is None else fragments
    if k > 8:
        return f"$fn = {k}"
    k = max(k, 5)
    return f"$fa = {number(360.0 / (k - 0.5))}, $fs = {number(radius * 1e-3)}"


def _cube_frame(solid: Box):
    """``(side lengths, Euler angles)`` of a cuboid with a proper rotation, else ``(lengths, None)``."""
    axes = np.asarray(solid.axes)
    lengths = np.linalg.norm(axes, axis=1)
    rotation = (axes / lengths[:, None]).T
    angles = None
    if solid.is_cuboid(1e-12) and np.linalg.det(rotation) > 0:
        angles = _euler_xyz(rotation)
    return 2.0 * lengths, angles


def _dimensions(solid: Solid) -> list[tuple[str, float]]:
    """The ``(kind, value)`` dimensions a solid's statement writes (meta-parameter candidates)."""
    if isinstance(solid, Box):
        sides, angles = _cube_frame(solid)
        return [] if angles is None else [("side", float(v)) for v in sides]
    if isinstance(solid, CappedCone):
        radii = [solid.r1] if solid.r1 == solid.r2 else [solid.r1, solid.r2]
        return [("height", solid.height)] + [("radius", r) for r in radii]
    if isinstance(solid, Ball):
        return [("radius", solid.radius)]
    if isinstance(solid, Ring):
        return [("major", solid.major_radius), ("minor", solid.minor_radius)]
    return []


def meta_parameters(tree: Node) -> dict[tuple[str, str], str]:
    """Names for the dimensions several solids of ``tree`` share: ``{(kind, text): name}``.

    Values are compared as written (shortest round-trip text), so only exactly equal
    dimensions share a name; every written occurrence counts (a solid used twice is
    written twice); names are numbered per kind in order of first use.
    """
    counts: dict[tuple[str, str], int] = {}
    stack = [tree]
    while stack:
        node = stack.pop()
        stack.extend(reversed(node.children))
        if isinstance(node, Leaf) and isinstance(node.primitive, Solid):
            for key in dict.fromkeys((kind, number(value)) for kind, value in _dimensions(node.primitive)):
                counts[key] = counts.get(key, 0) + 1  # once per solid: a cube's equal sides are not shared
    names: dict[tuple[str, str], str] = {}
    per_kind: dict[str, int] = {}
    for (kind, text), count in counts.items():
        if count > 1 and text != "0":
            per_kind[kind] = per_kind.get(kind, 0) + 1
            names[(kind, text)] = f"{kind}_{per_kind[kind]}"
    return names


def _solid(solid: Solid, names: dict[tuple[str, str], str] | None = None) -> str:
    names = names or {}

    def dim(kind: str, value: float) -> str:
        text = number(value)
        return names.get((kind, text), text)

    if isinstance(solid, Box):
        sides, angles = _cube_frame(solid)
        if angles is not None:
            size = "[" + ", ".join(dim("side", v) for v in sides) + "]"
            return _placed(f"cube({size}, center = true);", solid.center, angles)
        m = np.column_stack([np.asarray(solid.axes).T, solid.center])
        return f"multmatrix({matrix_rows(m)}) cube(2, center = true);"
    if isinstance(solid, CappedCone):
        radii = (f"r = {dim('radius', solid.r1)}" if solid.r1 == solid.r2
                 else f"r1 = {dim('radius', solid.r1)}, r2 = {dim('radius', solid.r2)}")
        res = _resolution(solid.fragments, max(solid.r1, solid.r2))
        return _placed(f"cylinder(h = {dim('height', solid.height)}, {radii}, {res});", solid.base, _axis_angles(solid.axis))
    if isinstance(solid, Ball):
        return _placed(f"sphere(r = {dim('radius', solid.radius)}, {_resolution(solid.fragments, solid.radius)});",
                       solid.center)
    if isinstance(solid, Ring):
        sweep = DEFAULT_WRITE_FN if solid.fragments is None else solid.fragments
        tube = DEFAULT_WRITE_FN if solid.minor_fragments is None else solid.minor_fragments
        shape = (f"rotate_extrude($fn = {sweep}) translate([{dim('major', solid.major_radius)}, 0]) "
                 f"circle(r = {dim('minor', solid.minor_radius)}, $fn = {tube});")
        return _placed(shape, solid.center, _axis_angles(solid.axis))
    if isinstance(solid, Polytope):
        from scipy.spatial import ConvexHull

        vertices = np.asarray(solid.vertices)
        faces = ConvexHull(vertices).simplices.tolist()
        planes = "[" + ", ".join(vector([*p.normal, p.offset]) for p in solid.planes) + "]"
        verts = "[" + ", ".join(vector(v) for v in vertices) + "]"
        face_text = "[" + ", ".join("[" + ", ".join(str(i) for i in f) + "]" for f in faces) + "]"
        return f"csgsynth_polytope(planes = {planes}, vertices = {verts}, faces = {face_text});"
    raise InputError(f"cannot write solid kind {type(solid).__name__} to OpenSCAD")


def _surface(surface: Surface) -> tuple[str, str]:
    """``(reserved module name, call)`` for a halfspace leaf."""
    if isinstance(surface, Plane):
        args = f"normal = {vector(surface.normal)}, offset = {number(surface.offset)}"
    elif isinstance(surface, Sphere):
        args = f"center = {vector(surface.center)}, radius = {number(surface.radius)}"
    elif isinstance(surface, Cylinder):
        args = f"point = {vector(surface.point)}, axis = {vector(surface.axis)}, radius = {number(surface.radius)}"
    elif isinstance(surface, Cone):
        args = (f"apex = {vector(surface.apex)}, axis = {vector(surface.axis)}, "
                f"half_angle_deg = {number(math.degrees(surface.half_angle))}")
    elif isinstance(surface, Torus):
        args = (f"center = {vector(surface.center)}, axis = {vector(surface.axis)}, "
                f"major = {number(surface.major_radius)}, minor = {number(surface.minor_radius)}")
    else:
        raise InputError(f"cannot write surface kind {type(surface).__name__} to OpenSCAD")
    name = f"csgsynth_halfspace_{surface.kind}"
    return name, f"{name}({args});"


class _Writer:
    def __init__(self, names: dict[tuple[str, str], str] | None = None):
        self.used: set[str] = set()
        self.lines: list[str] = []
        self.names = names or {}

    def node(self, node: Node, depth: int) -> None:
        pad = INDENT * depth
        if isinstance(node, Leaf):
            prim = node.primitive
            if isinstance(prim, Surface):
                name, call = _surface(prim)
                self.used.add(name)
                self.lines.append(pad + call)
            else:
                if isinstance(prim, Polytope):
                    self.used.add("csgsynth_polytope")
                self.lines.append(pad + _solid(prim, self.names))
            return
        if node is EMPTY or node is EVERYTHING:
            name = "csgsynth_empty" if node is EMPTY else "csgsynth_everything"
            self.used.add(name)
            self.lines.append(f"{pad}{name}();")
            return
        if isinstance(node, Complement):
            self.used.add("csgsynth_complement")
            opener = "csgsynth_complement()"
        elif isinstance(node, (Union, Intersection, Difference)):
            opener = f"{node.kind}()"
        else:  # pragma: no cover - every node type is handled above
            raise InputError(f"cannot write node type {type(node).__name__}")
        self.lines.append(f"{pad}{opener} {{")
        for child in node.children:
            self.node(child, depth + 1)
        self.lines.append(pad + "}")


def _extent(tree: Node, bound) -> float:
    """Radius of a ball about the origin holding ``bound`` (default: the tree's bounds)."""
    if bound is not None:
        box = np.asarray(bound, float)
        if box.shape != (2, 3) or not np.all(np.isfinite(box)):
            raise InputError(f"bound must be a finite (2, 3) array [min, max], got {box.tolist()}")
    else:
        box = tree_bounds(tree)
        if box is None or not np.all(np.isfinite(box)) or np.any(box[0] > box[1]):
            box = _anchor_box(tree)
    corners = np.array([[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    return max(1.0, float(np.max(np.linalg.norm(corners, axis=1))))


def _anchor_box(tree: Node) -> np.ndarray:
    """A box around every leaf's bounded part or anchor point, for unbounded trees."""
    points = [np.zeros(3)]
    for node in walk(tree):
        if not isinstance(node, Leaf):
            continue
        prim = node.primitive
        if isinstance(prim, Solid):
            points.extend(prim.bounds())
        elif isinstance(prim, Plane):
            points.append(np.asarray(prim.normal) * prim.offset)
        elif isinstance(prim, Sphere):
            points.extend([np.asarray(prim.center) - prim.radius, np.asarray(prim.center) + prim.radius])
        elif isinstance(prim, Cylinder):
            points.extend([np.asarray(prim.point) - prim.radius, np.asarray(prim.point) + prim.radius])
        elif isinstance(prim, Cone):
            points.append(np.asarray(prim.apex))
        elif isinstance(prim, Torus):
            reach = prim.major_radius + prim.minor_radius
            points.extend([np.asarray(prim.center) - reach, np.asarray(prim.center) + reach])
    pts = np.asarray(points)
    return np.array([pts.min(axis=0), pts.max(axis=0)])


def write_scad(tree: Node, *, bound=None, symmetry: bool = True) -> str:
    """OpenSCAD source for ``tree`` that :func:`csgsynth.csg.scad.parse_scad` reads back.

    Parameters
    ----------
    tree : Node
    bound : (2, 3) float, optional
        ``[min, max]`` of the region in which OpenSCAD must render the same solid
        (halfspaces and complements are clipped to a ball holding it). Default: the
        tree's bounds, or a box around its leaves' anchor points if it is unbounded.
    symmetry : bool
        Name the dimensions several solids share (:func:`meta_parameters`).

    Returns
    -------
    source : str
        Ends with a newline; the same tree always gives the same bytes.
    """
    if not isinstance(tree, Node):
        raise InputError(f"write_scad takes a tree node, got {type(tree).__name__}")
    levels = depth(tree)
    if levels > MAX_SCAD_DEPTH:
        raise InputError(
            f"the tree is {levels} levels deep; SCAD output is limited to {MAX_SCAD_DEPTH} levels "
            "(the reader's nesting limit): write it as JSON instead"
        )
    names = meta_parameters(tree) if symmetry else {}
    writer = _Writer(names)
    writer.node(tree, 0)
    head = [f"// CSG tree written by csgsynth ({node_count(tree)} nodes)."]
    if names:
        head.append("// Dimensions shared by several solids (symmetry meta-parameters): edit one to edit them all.")
        head += [f"{name} = {text};" for (_, text), name in names.items()]
    if writer.used:
        head += [
            "// The csgsynth_* modules are read back by csgsynth as exact halfspaces and operators;",
            "// the definitions below let OpenSCAD draw them, clipped to a ball of radius csgsynth_extent.",
            f"csgsynth_extent = {number(_extent(tree, bound))};",
            f"csgsynth_fn = {DEFAULT_WRITE_FN};",
        ]
        if writer.used & set(_NEEDS_FRAME):
            head.append(_FRAME)
        head += [_PRELUDE[name] for name in _PRELUDE if name in writer.used]
        head.append("")
    return "\n".join(head + writer.lines) + "\n"


__all__ = ["write_scad", "meta_parameters", "number", "DEFAULT_WRITE_FN", "MAX_SCAD_DEPTH"]
