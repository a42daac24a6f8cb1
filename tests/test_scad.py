"""The OpenSCAD reader and writer: known answers for every construct and every error,
and round trips of random trees (labels on points away from all surfaces, node count)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import WORLD, solids, trees

from csgsynth.csg.evaluate import inside, node_count, surfaces
from csgsynth.csg.fragments import fragments_from_r
from csgsynth.csg.scad import parse_scad, read_scad, write_scad
from csgsynth.csg.scad_eval import evaluate_program
from csgsynth.csg.scad_parser import parse_program
from csgsynth.csg.solids import Ball, Box, CappedCone, Polytope, Ring
from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus, evaluate_surfaces
from csgsynth.csg.tree import EMPTY, EVERYTHING, Complement, Difference, Intersection, Leaf, Union, walk
from csgsynth.errors import InputError, ScadError, UnsupportedError


def prim(source: str):
    """The primitive of a program that must read as a single leaf."""
    tree = parse_scad(source)
    assert isinstance(tree, Leaf), tree
    return tree.primitive


def labels(source: str, points) -> list[bool]:
    return inside(parse_scad(source), np.asarray(points, float)).tolist()


# ------------------------------------------------------------------------------ primitives
def test_cube_corner_and_centered():
    assert labels("cube(2);", [[0.1, 0.1, 0.1], [1.9, 1.9, 1.9], [-0.1, 1, 1], [2.1, 1, 1]]) == [True, True, False, False]
    assert labels("cube(2, center = true);", [[-0.9, -0.9, 0.9], [1.1, 0, 0]]) == [True, False]
    box = prim("cube([1, 2, 3]);")
    np.testing.assert_array_equal(box.bounds(), [[0, 0, 0], [1, 2, 3]])
    np.testing.assert_array_equal(prim("cube(size = [1, 2, 3], center = true);").bounds(), [[-0.5, -1, -1.5], [0.5, 1, 1.5]])


def test_cylinder_radius_forms_and_default_fragments():
    c = prim("cylinder(h = 2, r = 1);")
    assert isinstance(c, CappedCone)
    assert (c.base, c.axis, c.height, c.r1, c.r2) == ((0, 0, 0), (0, 0, 1), 2, 1, 1)
    # $fa = 12, $fs = 2: r = 1 -> max(min(30, pi), 5) = 5 fragments; r = 10 -> min(30, 31.4) = 30.
    assert c.fragments == 5
    assert prim("cylinder(h = 1, r = 10);").fragments == 30
    assert prim("cylinder(h = 1, r = 10, $fa = 6);").fragments == 32  # min(60, 31.4) -> 32
    assert prim("cylinder(h = 1, r = 10, $fs = 0.5, $fa = 1);").fragments == math.ceil(10 * 2 * math.pi / 0.5)
    d = prim("cylinder(h = 4, d = 6, r = 1, center = true);")  # d wins over r
    assert (d.base, d.r1, d.r2, d.height) == ((0, 0, -2), 3, 3, 4)
    f = prim("cylinder(3, 2, 1);")  # positional h, r1, r2
    assert (f.height, f.r1, f.r2) == (3, 2, 1)
    g = prim("cylinder(h = 1, r = 5, d1 = 2, r2 = 0);")
    assert (g.r1, g.r2) == (1, 0)
    assert isinstance(g.lateral(), Cone)
    assert labels("cylinder(h = 2, r1 = 1, r2 = 0);", [[0.4, 0, 1], [0.6, 0, 1], [0, 0, 2.1]]) == [True, False, False]


def test_sphere_radius_and_diameter():
    ball = prim("sphere(2);")
    assert isinstance(ball, Ball) and ball.radius == 2 and ball.fragments == fragments_from_r(2)
    assert prim("sphere(d = 3, $fn = 20);") == Ball((0, 0, 0), 1.5, 20)


def test_low_fn_cylinder_is_a_prism_with_openscad_vertices():
    hexagon = prim("cylinder(h = 2, r = 1, $fn = 6);")
    assert isinstance(hexagon, Polytope)
    assert len(hexagon.planes) == 8  # 6 sides and 2 caps
    expected = [(math.cos(math.radians(60 * i)), math.sin(math.radians(60 * i)), z) for z in (0, 2) for i in range(6)]
    np.testing.assert_allclose(sorted(hexagon.vertices), sorted(expected), atol=1e-15)
    # A vertex lies on +x (OpenSCAD starts at angle 0): the apothem is cos(30) = 0.866.
    assert Leaf(hexagon) == parse_scad("cylinder(h = 2, r = 1, $fn = 6);")
    assert labels("cylinder(h = 2, r = 1, $fn = 6);", [[0.95, 0, 1], [0, 0.9, 1], [0, 0.85, 1]]) == [True, False, True]
    pyramid = prim("cylinder(h = 1, r1 = 1, r2 = 0, $fn = 4);")
    assert len(pyramid.planes) == 5 and len(pyramid.vertices) == 5
    assert isinstance(prim("cylinder(h = 1, r = 1, $fn = 9);"), CappedCone)


def test_low_fn_sphere_is_openscads_polyhedron():
    poly = prim("sphere(r = 1, $fn = 6);")
    assert isinstance(poly, Polytope)
    verts = np.asarray(poly.vertices)
    # rings = (6 + 1) // 2 = 3 at phi = 30, 90, 150 degrees, 6 points each.
    assert len(verts) == 18
    np.testing.assert_allclose(sorted(set(np.round(verts[:, 2], 12))), [-math.sqrt(0.75), 0, math.sqrt(0.75)])
    np.testing.assert_allclose(np.linalg.norm(verts, axis=1), 1.0)


def test_degenerate_primitives_are_empty_and_dropped_as_openscad_does():
    assert parse_scad("union() { cube(0); sphere(1); }") == parse_scad("sphere(1);")
    assert parse_scad("difference() { cube(1); cylinder(h = 0, r = 1); }") == parse_scad("cube(1);")
    assert parse_scad("cube(1); intersection() { cube(1); sphere(r = 0); }") == parse_scad("cube(1);")
    assert parse_scad("cube(2); difference() { cube([1, 0, 1]); sphere(1); }") == parse_scad("cube(2);")
    with pytest.raises(ScadError, match="no geometry"):
        parse_scad("difference() { cylinder(r1 = 0, r2 = 0); cube(1); }")


def test_torus_from_rotate_extrude():
    ring = prim("rotate_extrude($fn = 12) translate([2, 0, 0]) circle(r = 0.5, $fn = 10);")
    assert ring == Ring((0, 0, 0), (0, 0, 1), 2.0, 0.5, 12, 10)
    default = prim("rotate_extrude() translate([3, 1]) circle(1);")
    # the sweep resolves R + r = 4 (ceil(4 * 2 pi / 2) = 13), the tube its own r = 1 (5)
    assert (default.center, default.fragments, default.minor_fragments) == ((0, 0, 1), 13, 5)
    assert labels("rotate_extrude() translate([2, 0]) circle(0.5);", [[2, 0, 0.4], [0, 2.4, 0], [0, 0, 0]]) == [True, True, False]


# ------------------------------------------------------------------------------ transforms
def test_rotated_translated_cube_inside_matches_hand_geometry():
    source = "translate([1, 2, 3]) rotate([0, 0, 45]) cube([2, 1, 1]);"
    u, v = np.array([1, 1, 0]) / math.sqrt(2), np.array([-1, 1, 0]) / math.sqrt(2)
    corner = np.array([1.0, 2.0, 3.0])
    points = [corner + 1.5 * u + 0.5 * v + [0, 0, 0.5], corner + [1.5, 0, 0.5], corner + 1.9 * u + 0.9 * v + [0, 0, 0.9],
              corner + 2.1 * u + [0, 0, 0.5], corner + 1.0 * u + 0.5 * v + [0, 0, 1.1]]
    assert labels(source, points) == [True, False, True, False, False]


def test_rotate_applies_x_then_y_then_z():
    # rotate([90, 90, 0]): x stays x then goes to -z; y goes to z then to x; z goes to -y.
    source = "rotate([90, 90, 0]) cube([4, 1, 1]);"
    box = prim(source)
    np.testing.assert_array_equal(box.bounds(), [[0, -1, -4], [1, 0, 0]])
    assert labels(source, [[0.5, -0.5, -3], [0.5, 0.5, -3], [0.5, -0.5, 3]]) == [True, False, False]


def test_rotate_forms_and_exact_quarter_turns():
    axis = prim("rotate([90, 0, 0]) cylinder(h = 2, r = 1);").axis
    assert axis == (0.0, -1.0, 0.0)  # exact, as OpenSCAD's sin_degrees / cos_degrees
    assert prim("rotate(90, [1, 0, 0]) cylinder(h = 2, r = 1);").axis == axis
    assert prim("rotate(a = 90, v = [0, 1, 0]) cylinder(h = 2, r = 1);").axis == (1.0, 0.0, 0.0)
    np.testing.assert_array_equal(prim("rotate(90) cube([2, 1, 1]);").bounds(), [[-1, 0, 0], [0, 2, 1]])
    np.testing.assert_allclose(prim("rotate(45, [1, 1, 0]) cylinder(h = 1, r = 1);").axis,
                               [0.5, -0.5, math.sqrt(0.5)], atol=1e-15)


def test_mirror_scale_and_multmatrix():
    np.testing.assert_array_equal(prim("mirror([1, 0, 0]) cube(1);").bounds(), [[-1, 0, 0], [0, 1, 1]])
    np.testing.assert_allclose(prim("mirror([1, 1, 0]) cube([2, 1, 1]);").bounds(), [[-1, -2, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_array_equal(prim("scale([2, 1, 3]) cube(1);").bounds(), [[0, 0, 0], [2, 1, 3]])
    assert prim("scale(2) sphere(1);").radius == 2
    np.testing.assert_array_equal(prim("multmatrix([[1, 0, 0, 5], [0, 1, 0, 0], [0, 0, 1, 0]]) cube(1);").bounds(),
                                  [[5, 0, 0], [6, 1, 1]])
    sheared = "multmatrix([[1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) cube(1);"  # x += y
    assert labels(sheared, [[1.5, 0.9, 0.5], [0.2, 0.9, 0.5], [0.5, 0.1, 0.5]]) == [True, False, True]


def test_transforms_compose_outside_in():
    # translate after rotate: the rotation acts first on the cube
    np.testing.assert_array_equal(prim("translate([10, 0, 0]) rotate([0, 0, 90]) cube([2, 1, 1]);").bounds(),
                                  [[9, 0, 0], [10, 2, 1]])
    assert prim("translate([0, 0, 5]) scale(2) translate([1, 0, 0]) sphere(1);").center == (2, 0, 5)


def test_non_uniform_scale_of_round_solid_is_rejected_with_position():
    with pytest.raises(ScadError, match="non-uniform scale.*cylinder") as info:
        parse_scad("cube(1);\n  scale([2, 1, 1])\n    cylinder(h = 1, r = 1);")
    assert (info.value.line, info.value.column) == (3, 5)
    assert isinstance(info.value, InputError)


def test_printed_rotation_matrix_is_accepted_for_a_cylinder():
    # six printed digits: orthogonal only to ~5e-7 (as in the benchmark's rotated_cylinder)
    m = "[[0.960357, -0.0792865, 0.267261, 0], [-0.0792865, 0.841427, 0.534522, -5.2], [-0.267261, -0.534522, 0.801784, 0]]"
    c = prim(f"multmatrix({m}) cylinder(h = 2, r = 1);")
    np.testing.assert_allclose(c.axis, [0.267261, 0.534522, 0.801784], atol=1e-5)


# ---------------------------------------------------------------------- booleans and groups
def test_nary_booleans_and_implicit_unions_keep_their_structure():
    tree = parse_scad("difference() { cube(2); sphere(1); cylinder(h = 3, r = 0.5); }")
    assert isinstance(tree, Difference) and len(tree.children) == 3
    assert node_count(tree) == 5
    assert isinstance(parse_scad("translate([1, 0, 0]) { cube(1); sphere(1); }"), Union)
    assert isinstance(parse_scad("cube(1); sphere(1);"), Union)
    assert isinstance(parse_scad("union() cube(1);"), Leaf)  # one child is the child
    nested = parse_scad("intersection() { union() { cube(1); sphere(1); } union() { cube(2); } }")
    assert isinstance(nested, Intersection) and isinstance(nested.children[0], Union)
    assert node_count(nested) == 5


def test_modifiers():
    assert parse_scad("*cube(1); sphere(1);") == parse_scad("sphere(1);")
    assert parse_scad("%cube(1); sphere(1);") == parse_scad("sphere(1);")
    assert parse_scad("#cube(1); sphere(1);") == parse_scad("cube(1); sphere(1);")
    assert parse_scad("cube(5); !translate([1, 0, 0]) sphere(1); cube(3);") == parse_scad("translate([1, 0, 0]) sphere(1);")
    # a disabled first child is no child: the difference starts at the next one
    assert parse_scad("difference() { *cube(5); cube(1); sphere(0.1); }") == parse_scad("difference() { cube(1); sphere(0.1); }")


def test_transparent_and_ignored_modules():
    assert parse_scad('color("red") render() group() cube(1);') == parse_scad("cube(1);")
    assert parse_scad('echo("x", 1); assert(true); intersection() { cube(1); echo("y"); }') == parse_scad("cube(1);")


# ---------------------------------------------------------------------- the language
def test_variables_arithmetic_and_scientific_notation():
    box = prim("a = 2; b = a * 3 - 1e-1; s = -2^2; cube([a, b, -s + 5E-1]);")  # -2^2 = -(2^2)
    np.testing.assert_allclose(box.bounds()[1], [2, 5.9, 4.5])
    assert prim("cube(a); a = 3;").bounds()[1].tolist() == [3, 3, 3]  # assignments come first
    assert prim("x = 1; x = 4; cube(x);").bounds()[1].tolist() == [4, 4, 4]
    assert prim("cube(sin(30) * 4 + cos(60) * 0 + (1 < 2 ? 1 : 7) + [1, 2, 3][2] + [4, 5].y - 8);").bounds()[1][0] == 3
    assert prim("v = [1, 2, 3] * 2 + [0, 0, 1]; cube(v);").bounds()[1].tolist() == [2, 4, 7]


def test_comments_and_blocks():
    source = """
    // a line comment
    /* a block
       comment */ cube(1); { sphere(1); }
    """
    assert parse_scad(source) == parse_scad("cube(1); sphere(1);")


def test_functions_and_builtins():
    assert prim("function f(x, y = 2) = x * y; cube(f(3));").bounds()[1][0] == 6
    assert prim("function fact(n) = n <= 1 ? 1 : n * fact(n - 1); cube(fact(4));").bounds()[1][0] == 24
    assert prim("cube([max(1, 3), min([4, 2]), len([1, 2, 3]) + norm([3, 4]) - abs(-1) + floor(0.5)]);").bounds()[1].tolist() == [3, 2, 7]
    assert prim("cube(sqrt(16) + pow(2, 3) + round(0.5) + atan2(1, 1) / 45 + PI * 0);").bounds()[1][0] == 14


def test_modules_with_defaults_children_and_lexical_scope():
    tree = parse_scad("module m(s, c = [1, 2, 3]) translate(c) cube(s); m(2); m(s = 1, c = [0, 0, 0]);")
    assert tree == Union(Leaf(Box.cube(2).transformed(_shift([1, 2, 3]))), Leaf(Box.cube(1)))
    assert prim("module m(a, b = a * 2) cube([a, b, 1]); m(1);").bounds()[1].tolist() == [1, 2, 1]
    two = parse_scad("module two() { translate([5, 0, 0]) children(0); children(1); } two() { cube(1); sphere(1); }")
    assert two == Union(Leaf(Box.cube(1).transformed(_shift([5, 0, 0]))), parse_scad("sphere(1);"))
    assert prim("module k() cube($children); k() { sphere(1); sphere(2); }").bounds()[1][0] == 2
    # ordinary variables are lexical: m sees the file's x, not n's
    assert prim("x = 1; module m() cube(x); module n() { x = 5; m(); } n();").bounds()[1][0] == 1


def test_special_variables_are_dynamically_scoped():
    assert prim("module m() cylinder(h = 1, r = 1); m($fn = 12);").fragments == 12
    assert prim("$fn = 20; cylinder(h = 1, r = 1);").fragments == 20
    assert prim("module m() { $fn = 30; children(); } m() cylinder(h = 1, r = 1);").fragments == 30
    assert prim("translate([0, 0, 0], $fn = 15) { cylinder(h = 1, r = 1); }").fragments == 15
    assert prim("$fn = 20; module m() cylinder(h = 1, r = 1, $fn = 11); m();").fragments == 11
    assert isinstance(prim("module m() sphere(1); m($fn = 7);"), Polytope)
    # OpenSCAD clamps $fs and $fa to 0.01: min(36000, 2 pi / 0.01) -> 629
    assert prim("sphere(r = 1, $fa = 0, $fs = 0);").fragments == 629


def test_for_and_if():
    tree = parse_scad("for (i = [0 : 2]) translate([i * 2, 0, 0]) cube(1);")
    assert isinstance(tree, Union) and len(tree.children) == 3
    assert labels("for (p = [[0, 0, 0], [3, 0, 0]]) translate(p) cube(1);", [[3.5, 0.5, 0.5], [2, 0.5, 0.5]]) == [True, False]
    assert parse_scad("if (1 > 2) sphere(1); else cube(1);") == parse_scad("cube(1);")
    assert parse_scad("intersection_for (i = [0, 1]) translate([i, 0, 0]) cube(2);") == \
        parse_scad("intersection() { cube(2); translate([1, 0, 0]) cube(2); }")


# ------------------------------------------------------------------------ reserved modules
def test_reserved_halfspace_modules_read_back_exactly_and_take_transforms():
    assert prim("csgsynth_halfspace_plane(normal = [0, 0, 1], offset = 2);") == Plane((0, 0, 1), 2)
    assert prim("translate([1, 0, 0]) csgsynth_halfspace_plane([1, 0, 0], 0);") == Plane((1, 0, 0), 1)
    assert prim("csgsynth_halfspace_sphere(center = [1, 2, 3], radius = 4);") == Sphere((1, 2, 3), 4)
    assert prim("csgsynth_halfspace_cylinder(point = [0, 0, 0], axis = [0, 0, 1], radius = 1);") == Cylinder((0, 0, 0), (0, 0, 1), 1)
    cone = prim("csgsynth_halfspace_cone(apex = [0, 0, 0], axis = [0, 0, 1], half_angle_deg = 30);")
    assert isinstance(cone, Cone) and math.isclose(cone.half_angle, math.pi / 6)
    assert prim("csgsynth_halfspace_torus(center = [0, 0, 0], axis = [0, 0, 1], major = 2, minor = 1);") == Torus((0, 0, 0), (0, 0, 1), 2, 1)
    comp = parse_scad("csgsynth_complement() cube(1);")
    assert comp == Complement(parse_scad("cube(1);"))
    assert parse_scad("csgsynth_empty();") is EMPTY and parse_scad("csgsynth_everything();") is EVERYTHING
    assert parse_scad("union() { csgsynth_empty(); cube(1); }") == Union(EMPTY, parse_scad("cube(1);"))


def test_writer_prelude_is_ignored_by_the_reader():
    tree = Leaf(Plane((0, 0, 1), 0.5)) & Leaf(Ball((0, 0, 0), 1, 24))
    text = write_scad(tree)
    assert "module csgsynth_halfspace_plane" in text and "csgsynth_extent = " in text
    assert parse_scad(text) is tree


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize("name", ["hull", "minkowski", "import", "text", "polyhedron", "linear_extrude", "surface",
                                  "offset", "projection", "square", "polygon", "circle", "resize"])
def test_unsupported_modules_are_named_with_position(name):
    with pytest.raises(UnsupportedError, match=f"'{name}'") as info:
        parse_scad(f"cube(1);\n  {name}() cube(1);")
    assert (info.value.line, info.value.column) == (2, 3)
    assert f"2:3: unsupported construct '{name}'" in str(info.value)


@pytest.mark.parametrize("source, fragment, position", [
    ("rotate_extrude(angle = 180) translate([2, 0]) circle(1);", "angle = 180", (1, 1)),
    ("\nrotate_extrude() translate([1, 0]) circle(2);", "spindle", (2, 1)),
    ("rotate_extrude() square(1);", "rotate_extrude of anything but", (1, 1)),
    ("x = [for (i = [0 : 3]) i];", "list comprehension", (1, 6)),
    ("x = let (a = 1) a;", "'let' expression", (1, 5)),
    ("include <lib.scad>", "'include'", (1, 1)),
    ("use <lib.scad>", "'use'", (1, 1)),
])
def test_unsupported_constructs(source, fragment, position):
    with pytest.raises(UnsupportedError, match=fragment) as info:
        parse_scad(source)
    assert (info.value.line, info.value.column) == position


@pytest.mark.parametrize("source, fragment, position", [
    ("cube(1);\nfoo(2);", "unknown module 'foo'", (2, 1)),
    ("cube(q);", "unknown variable 'q'", (1, 6)),
    ("cube(f(1));", "unknown function 'f'", (1, 6)),
    ("cube(1)", "expected a statement, found end of file", (1, 8)),
    ("cube(1;", "expected ',' between arguments, found ';'", (1, 7)),
    ("union() {\n  cube(1);\n", "expected '}' to close the block, found end of file", (3, 1)),
    ("cube(@);", "unexpected character '@'", (1, 6)),
    ("cube(1); /* open", "unterminated comment", (1, 10)),
    ('cube("a");', 'cube size must be a number or a vector of 3 numbers, got "a"', (1, 1)),
    ("translate([1, 2, 3, 4]) cube(1);", "translate vector", (1, 1)),
    ("module m() {}\n   children();", "children\\(\\) outside of a module", (2, 4)),
    ("multmatrix([1, 2]) cube(1);", "multmatrix needs a 3x4 or 4x4 matrix", (1, 1)),
])
def test_errors_name_the_problem_and_position(source, fragment, position):
    with pytest.raises(ScadError, match=fragment) as info:
        parse_scad(source)
    assert (info.value.line, info.value.column) == position
    assert not isinstance(info.value, UnsupportedError)


@pytest.mark.parametrize("source", ["", "  // only a comment\n", "a = 1; module m() cube(1);", "*cube(1);"])
def test_no_geometry(source):
    with pytest.raises(ScadError, match="no geometry"):
        parse_scad(source)


@pytest.mark.parametrize("source", [
    "module f(n) { f(n + 1); } f(0);",
    "module f(n) { translate([1, 0, 0]) rotate([0, 0, 1]) union() { if (n > 0) f(n - 1); } } f(1000);",
    "function g(x) = g(x + 1); cube(g(1));",
    "cube(" + "(" * 500 + "1" + ")" * 500 + ");",
    "cube(" + "-" * 500 + "1);",
    "x = " + "[" * 300 + "]" * 300 + "; cube(1);",
    "translate([0, 0, 0]) " * 500 + "cube(1);",
])
def test_recursion_and_deep_nesting_are_errors_not_crashes(source):
    with pytest.raises(ScadError, match="recursion too deep|nested") as info:
        parse_scad(source)
    assert info.value.line >= 1


def test_exponential_programs_are_stopped():
    program = parse_program("module f(n) { if (n > 0) { f(n - 1); f(n - 1); } else cube(1); } f(30);")
    with pytest.raises(ScadError, match="more than 1000 modules"):
        evaluate_program(program, max_instantiations=1000)


def test_errors_name_the_file(tmp_path):
    path = tmp_path / "bad.scad"
    path.write_text("cube(1);\nhull() cube(1);\n")
    with pytest.raises(UnsupportedError, match=r"bad\.scad:2:1: unsupported construct 'hull'"):
        read_scad(path)
    with pytest.raises(InputError, match="no such file"):
        read_scad(tmp_path / "missing.scad")


# ------------------------------------------------------------------------------- writer
def test_writer_output_is_deterministic_and_readable():
    tree = Difference(Leaf(Box.cube([2, 2, 2], center=True)), Leaf(CappedCone((0, 0, -2), (0, 0, 1), 4, 0.5, 0.5, 12)))
    text = write_scad(tree)
    assert text == write_scad(parse_scad(text)) == write_scad(tree)
    assert text.splitlines()[1:] == [
        "difference() {",
        "  cube([2, 2, 2], center = true);",
        "  translate([0, 0, -2]) cylinder(h = 4, r = 0.5, $fn = 12);",
        "}",
    ]
    # -0.0 is written as 0, other numbers as the shortest repr that reads back exactly
    assert "translate([0, 0, 1e-05]) sphere(r = 1, $fn = 64);" in write_scad(Leaf(Ball((-0.0, 0.0, 1e-5), 1.0)))
    assert write_scad(Leaf(Ball((0.1, 1 / 3, -2.5e-300), 7.0))).splitlines()[1] == \
        "translate([0.1, 0.3333333333333333, -2.5e-300]) sphere(r = 7, $fn = 64);"


def test_writer_uses_rotate_for_rotations_and_multmatrix_otherwise():
    rotated = Box.cube([1, 2, 3]).transformed(_rotation_z(30))
    assert "rotate([0, 0, 30" in write_scad(Leaf(rotated)) or "rotate([0, 0, 29.99" in write_scad(Leaf(rotated))
    mirrored = Box((0, 0, 0), ((-1, 0, 0), (0, 1, 0), (0, 0, 1)))
    assert "multmatrix" in write_scad(Leaf(mirrored))
    assert parse_scad(write_scad(Leaf(mirrored))) == Leaf(mirrored)
    ring = Ring((1, 2, 3), (1, 0, 0), 2, 0.5)
    assert "rotate_extrude($fn = 64) translate([2, 0]) circle(r = 0.5, $fn = 64);" in write_scad(Leaf(ring))


def test_writer_keeps_low_fragment_hints_round():
    c = CappedCone((0, 0, 0), (0, 0, 1), 1, 1, 1, 6)
    back = prim(write_scad(Leaf(c)))
    assert isinstance(back, CappedCone) and back.fragments == 6


def test_empty_and_everything_children_round_trip_with_their_node_count():
    ball, box = Leaf(Ball((0, 0, 0), 1.0, 16)), Leaf(Box.cube(1.5, center=True))
    tree = Union(Intersection(EVERYTHING, box), Difference(ball, EMPTY), Union(EMPTY, Complement(EMPTY) & ball))
    back = parse_scad(write_scad(tree))
    assert back is tree  # written with exact numbers, read back to the same interned tree
    assert node_count(back) == node_count(tree) == 10


def test_writer_refuses_trees_deeper_than_the_reader_reads():
    from csgsynth.csg.scad_writer import MAX_SCAD_DEPTH

    tree = Leaf(Ring((0, 0, 0), (1, 1, 0), 2, 1))
    for i in range(MAX_SCAD_DEPTH - 1):
        tree = Union(tree, Leaf(Ball((i, 0, 0), 1.0)))
    assert node_count(parse_scad(write_scad(tree))) == node_count(tree)  # the deepest writable tree reads back
    with pytest.raises(InputError, match="write it as JSON"):
        write_scad(Union(tree, Leaf(Ball((0, 0, 0), 2.0))))


def test_writer_rejects_bad_bound_and_non_trees():
    with pytest.raises(InputError, match="bound"):
        write_scad(Leaf(Plane((0, 0, 1), 0)), bound=[[0, 0], [1, 1]])
    with pytest.raises(InputError, match="tree node"):
        write_scad("cube(1);")


def _rotation_z(degrees: float) -> np.ndarray:
    m = np.eye(4)
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    m[:2, :2] = [[c, -s], [s, c]]
    return m


def _shift(v) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = v
    return m


# ---------------------------------------------------------------------------- properties
_VALUES = st.recursive(
    st.sampled_from(["0", "1", "-1", "2.5", "1e-9", "1e300", "true", "undef", '"a"', "[]", "PI", "0/0", "1/0"]),
    lambda inner: st.lists(inner, max_size=4).map(lambda items: "[" + ", ".join(items) + "]"),
    max_leaves=6,
)
_NAMES = st.sampled_from([
    "cube", "sphere", "cylinder", "translate", "rotate", "scale", "mirror", "multmatrix", "union", "difference",
    "intersection", "rotate_extrude", "color", "children", "for", "let", "echo", "circle", "m", "csgsynth_complement",
    "csgsynth_halfspace_plane", "csgsynth_halfspace_cone", "csgsynth_halfspace_torus", "csgsynth_polytope",
])
_KEYS = st.sampled_from([None, "r", "d", "h", "r1", "r2", "center", "size", "v", "a", "m", "$fn", "$fa", "$fs", "angle",
                         "i", "normal", "offset", "axis", "apex", "half_angle_deg", "major", "minor", "planes", "s"])
_ARGS = st.lists(st.tuples(_KEYS, _VALUES).map(lambda kv: kv[1] if kv[0] is None else f"{kv[0]} = {kv[1]}"), max_size=4)
_STATEMENTS = st.recursive(
    st.tuples(_NAMES, _ARGS).map(lambda t: f"{t[0]}({', '.join(t[1])});"),
    lambda inner: st.tuples(_NAMES, _ARGS, st.lists(inner, max_size=3)).map(
        lambda t: f"{t[0]}({', '.join(t[1])}) {{ {' '.join(t[2])} }}"),
    max_leaves=8,
)


@given(st.lists(_STATEMENTS, min_size=1, max_size=4))
def test_any_program_gives_a_tree_or_an_input_error(statements):
    source = "module m(s = 1) { children(); cube(s); } " + " ".join(statements)
    try:
        tree = parse_scad(source)
    except InputError:
        return
    assert node_count(tree) >= 0



RNG = np.random.default_rng(20261214)
PROBES = RNG.uniform(WORLD[0], WORLD[1], size=(3000, 3))


def _away_from_surfaces(tree) -> np.ndarray:
    """The probe points farther than 1e-6 (relative to the world box) from every surface."""
    values = evaluate_surfaces(surfaces(tree), PROBES)
    return PROBES[np.all(np.abs(values) > 1e-6 * 20.0, axis=1)]


@given(trees(max_leaves=8))
def test_random_trees_round_trip_through_scad(tree):
    text = write_scad(tree)
    back = parse_scad(text)
    assert node_count(back) == node_count(tree)
    points = _away_from_surfaces(tree)
    np.testing.assert_array_equal(inside(back, points), inside(tree, points))


@given(solids())
def test_every_solid_kind_reads_back_as_the_same_kind_with_the_same_parameters(solid):
    back = prim(write_scad(Leaf(solid)))
    assert type(back) is type(solid)
    mine, theirs = solid.params(), back.params()
    for key, value in mine.items():
        if key in ("fragments", "minor_fragments"):
            continue
        if key == "planes":
            np.testing.assert_allclose([[*p["normal"], p["offset"]] for p in theirs[key]],
                                       [[*p["normal"], p["offset"]] for p in value], atol=1e-12)
        elif key == "axis" and type(solid).__name__ == "Ring":
            np.testing.assert_allclose(np.abs(np.dot(theirs[key], value)), 1.0, atol=1e-12)
        else:
            np.testing.assert_allclose(theirs[key], value, atol=1e-9)


def test_shared_dimensions_become_meta_parameters_and_read_back_exactly():
    """InverseCSG 7.2: solids that share a radius / height / side share one name."""
    from csgsynth.csg.scad_writer import meta_parameters

    a = Leaf(CappedCone((0, 0, 0), (0, 0, 1), 2.5, 0.75, 0.75, 24))
    b = Leaf(CappedCone((3, 0, 0), (1, 0, 0), 2.5, 0.75, 0.75, 24))
    c = Leaf(CappedCone((0, 3, 0), (0, 0, 1), 1.25, 0.75, 0.75, 24))
    cube = Leaf(Box.cube([2.5, 1, 1]))
    tree = Union(Difference(cube, a), b, c)
    names = meta_parameters(tree)
    assert names == {("height", "2.5"): "height_1", ("radius", "0.75"): "radius_1"}
    text = write_scad(tree)
    assert "height_1 = 2.5;" in text and "radius_1 = 0.75;" in text
    assert text.count("r = radius_1") == 3 and text.count("h = height_1") == 2
    assert "cube([2.5, 1, 1]" in text  # a side is not a height: kinds are not mixed
    assert parse_scad(text) == tree
    assert "radius_1" not in write_scad(tree, symmetry=False)
    edited = parse_scad(text.replace("radius_1 = 0.75;", "radius_1 = 0.5;"))
    radii = {n.primitive.r1 for n in walk(edited) if isinstance(n, Leaf) and isinstance(n.primitive, CappedCone)}
    assert radii == {0.5}
