"""Meshing through manifold3d, checked against independent volume formulas."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from csgsynth.csg.mesh import to_manifold, to_trimesh, volume
from csgsynth.csg.primitive_mesh import axis_frame, sphere_mesh, torus_mesh
from csgsynth.csg.solids import Ball, Box, CappedCone, Polytope, Ring
from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus
from csgsynth.csg.tree import EMPTY, EVERYTHING, Complement, Difference, Intersection, Leaf, Union
from csgsynth.errors import InputError

DATA = Path(__file__).resolve().parents[1].parent / "shared/benchmarks/inversecsg"


def polygon_area(r: float, n: int) -> float:
    """Area of the regular n-gon inscribed in a circle of radius r."""
    return 0.5 * n * r * r * math.sin(2 * math.pi / n)


def openscad_sphere_points(r: float, n: int) -> np.ndarray:
    """Vertices of OpenSCAD 2021.01's sphere, written out from its documented layout."""
    rings = (n + 1) // 2
    pts = []
    for i in range(rings):
        phi = math.pi * (i + 0.5) / rings
        for j in range(n):
            t = 2 * math.pi * j / n
            pts.append((r * math.sin(phi) * math.cos(t), r * math.sin(phi) * math.sin(t), r * math.cos(phi)))
    return np.array(pts)


@pytest.mark.parametrize("n", [3, 5, 12, 30, 61])
@pytest.mark.parametrize("axis", [(0, 0, 1), (0, 0, -1), (1, 2, -3)])
def test_cylinder_is_a_polygon_prism(n, axis):
    cyl = CappedCone((1, -2, 0.5), axis, 2.5, 1.3, 1.3, fragments=n)
    assert volume(Leaf(cyl)) == pytest.approx(2.5 * polygon_area(1.3, n), rel=1e-9)


@pytest.mark.parametrize("r1, r2", [(1.0, 0.4), (0.0, 2.0), (1.5, 0.0)])
def test_frustum_and_cone_volume(r1, r2):
    n, h = 17, 3.0
    a1, a2 = polygon_area(r1, n), polygon_area(r2, n)
    expected = h / 3 * (a1 + a2 + math.sqrt(a1 * a2))
    assert volume(Leaf(CappedCone((0, 0, 0), (0, 1, 1), h, r1, r2, fragments=n))) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("n", [3, 4, 9, 12, 40])
def test_sphere_volume_is_its_vertex_hull(n):
    expected = ConvexHull(openscad_sphere_points(2.0, n)).volume
    assert volume(Leaf(Ball((0.3, -1, 2), 2.0, fragments=n))) == pytest.approx(expected, rel=1e-9)
    vertices, _ = sphere_mesh(2.0, n)
    assert np.allclose(np.sort(vertices, axis=0), np.sort(openscad_sphere_points(2.0, n), axis=0))


def test_high_resolution_tends_to_the_analytic_volume():
    n = 512
    # Inscribed polygons lose about (2 pi^2 / 3) / n^2 of the area (the sphere's polar caps
    # somewhat more); allow a few times that, far below the error at n = 64 (about 2e-3).
    tol = 30.0 / n**2
    assert volume(Leaf(Ball((0, 0, 0), 1.5)), min_fragments=n) == pytest.approx(4 / 3 * math.pi * 1.5**3, rel=tol)
    cyl = Leaf(CappedCone((0, 0, 0), (1, 1, 1), 2.0, 0.7, 0.7, fragments=12))
    assert volume(cyl, min_fragments=n) == pytest.approx(math.pi * 0.49 * 2.0, rel=tol)
    ring = Leaf(Ring((0, 0, 0), (0, 1, 0), 3.0, 1.0))
    assert volume(ring, min_fragments=n) == pytest.approx(2 * math.pi**2 * 3.0 * 1.0, rel=tol)


@pytest.mark.parametrize("n, m", [(12, 8), (9, 5), (30, 16)])
def test_torus_volume_is_pappus_for_the_polygon_tube(n, m):
    # Each of the n segments between slices is the tube polygon swept linearly between two
    # half-planes at angle 2 pi / n; its Jacobian is rho sin(2 pi / n), so the volume is
    # n sin(2 pi / n) * area * centroid radius.
    expected = n * math.sin(2 * math.pi / n) * polygon_area(0.8, m) * 2.5
    ring = Ring((1, 2, 3), (1, -1, 0.5), 2.5, 0.8, fragments=n, minor_fragments=m)
    assert volume(Leaf(ring)) == pytest.approx(expected, rel=1e-9)
    assert to_trimesh(Leaf(ring)).is_watertight


def test_torus_slices_follow_openscad_rotate_extrude():
    # rotate_extrude places slice j at (x sin a, x cos a) with a = -90 + 360 j / n.
    vertices, _ = torus_mesh(3.0, 1.0, 5, 4)
    a = np.radians(-90 + 360 * np.arange(5) / 5)
    radial = 3.0 + np.cos(np.radians(360 * np.arange(4) / 4))
    expected = np.array([(x * math.sin(s), x * math.cos(s)) for s in a for x in radial])
    assert np.allclose(vertices[:, :2], expected)


def test_axis_frame_is_a_rotation_to_the_axis():
    for axis in [(0, 0, 1), (0, 0, -1), (1, 0, 0), (0.3, -0.4, 0.866)]:
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        rot = axis_frame(a)
        assert np.allclose(rot @ rot.T, np.eye(3)) and np.isclose(np.linalg.det(rot), 1.0)
        assert np.allclose(rot @ [0, 0, 1], a)
    # rotate([0, 90, 0]) of OpenSCAD: +z to +x, +x to -z.
    assert np.allclose(axis_frame((1, 0, 0)) @ [1, 0, 0], [0, 0, -1])


def test_box_and_polytope_volumes():
    box = Box((1, 2, 3), ((1, 0, 0), (0.5, 2, 0), (0, 0.3, -1.5)))
    assert volume(Leaf(box)) == pytest.approx(8 * abs(np.linalg.det(np.asarray(box.axes))), rel=1e-12)
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(40, 3))
    assert volume(Leaf(Polytope.hull(pts))) == pytest.approx(ConvexHull(pts).volume, rel=1e-9)


def test_boolean_identities():
    a = Leaf(Box.cube((2, 3, 1.5), center=True))
    b = Leaf(Ball((1, 0.5, 0.2), 1.2, fragments=24))
    c = Leaf(CappedCone((-0.5, 0, -2), (0.2, 0.1, 1), 4, 0.6, 0.3, fragments=20))
    va, vb, vc = (volume(x) for x in (a, b, c))
    vab = volume(a & b)
    assert 0 < vab < min(va, vb)
    assert volume(a | b) == pytest.approx(va + vb - vab, rel=1e-9)
    assert volume(a - b) == pytest.approx(va - vab, rel=1e-9)
    # n-ary nodes: inclusion-exclusion over three solids, and Difference(a, b, c).
    triple = volume(Intersection(a, b, c))
    union = va + vb + vc - vab - volume(a & c) - volume(b & c) + triple
    assert volume(Union(a, b, c)) == pytest.approx(union, rel=1e-9)
    assert volume(Difference(a, b, c)) == pytest.approx(va - volume(a & Union(b, c)), rel=1e-9)
    assert volume(EMPTY) == 0.0
    assert volume(a & Leaf(Ball((10, 10, 10), 1.0))) == 0.0


def test_shared_subtrees_mesh_once_and_agree():
    a = Leaf(Ball((0, 0, 0), 1.0, fragments=16))
    shared = a - Leaf(Box.cube(1.0))
    tree = Union(shared, Intersection(shared, Leaf(Box.cube(4, center=True))))
    assert volume(tree) == pytest.approx(volume(shared), rel=1e-12)


BOUND = np.array([[-2.0, -1.0, -1.5], [2.0, 3.0, 0.5]])
BOUND_VOLUME = float(np.prod(BOUND[1] - BOUND[0]))


def test_halfspaces_and_complements_are_clipped_by_the_bound():
    plane = Leaf(Plane((0, 0, 1), 0.0))
    assert volume(plane, bound=BOUND) == pytest.approx(4 * 4 * 1.5, rel=1e-12)
    assert volume(Complement(plane), bound=BOUND) == pytest.approx(4 * 4 * 0.5, rel=1e-12)
    ball = Leaf(Ball((0, 1, -0.5), 0.8, fragments=20))
    assert volume(Complement(ball), bound=BOUND) == pytest.approx(BOUND_VOLUME - volume(ball), rel=1e-9)
    assert volume(EVERYTHING, bound=BOUND) == pytest.approx(BOUND_VOLUME, rel=1e-12)
    # An infinite cylinder along x through the box: prism of the n-gon over the box's x extent.
    cyl = Leaf(Cylinder((0, 1, -0.5), (1, 0, 0), 0.7))
    assert volume(cyl, bound=BOUND, default_fragments=24) == pytest.approx(4 * polygon_area(0.7, 24), rel=1e-9)
    # An infinite cone with its apex at the box's bottom face, opening upwards.
    cone = Leaf(Cone((0, 1, -1.5), (0, 0, 1), math.atan(0.5)))
    expected = 2.0 / 3.0 * polygon_area(1.0, 24)
    assert volume(cone, bound=BOUND, default_fragments=24) == pytest.approx(expected, rel=1e-9)
    # A bare round surface is its solid.
    assert volume(Leaf(Sphere((0, 0, 0), 1.0)), default_fragments=20) == pytest.approx(
        volume(Leaf(Ball((0, 0, 0), 1.0, fragments=20))), rel=1e-12
    )
    torus = Leaf(Torus((0, 0, 0), (0, 0, 1), 2.0, 0.5))
    assert volume(torus, default_fragments=16) == pytest.approx(
        16 * math.sin(2 * math.pi / 16) * polygon_area(0.5, 16) * 2.0, rel=1e-9
    )


def test_default_bound_does_not_change_a_bounded_result():
    box = Leaf(Box.cube(2, center=True))
    plane = Leaf(Plane((1, 1, 0), 0.5))  # x + y <= 0.5 / sqrt(2) * sqrt(2) = 0.5
    # The square [-1, 1]^2 minus the triangle x + y > 0.5 (legs 1.5), times height 2.
    assert volume(box & plane) == pytest.approx((4 - 1.5**2 / 2) * 2, rel=1e-12)
    ball = Leaf(Ball((1, 1, 1), 0.5, fragments=12))
    with_hole = Intersection(box, plane, Complement(ball))
    assert volume(with_hole) == pytest.approx(volume(box & plane) - volume(Intersection(box, plane, ball)), rel=1e-9)


def test_unbounded_tree_without_bound_is_an_input_error():
    with pytest.raises(InputError, match="unbounded"):
        to_manifold(Complement(Leaf(Box.cube(1))))
    with pytest.raises(InputError, match="bound"):
        to_manifold(Leaf(Box.cube(1)), bound=[[0, 0, 0], [1, -1, 1]])


def test_fragment_rules():
    cyl = Leaf(CappedCone((0, 0, 0), (0, 0, 1), 1.0, 1.0, 1.0, fragments=6))
    assert volume(cyl) == pytest.approx(polygon_area(1, 6))
    assert volume(cyl, min_fragments=40) == pytest.approx(polygon_area(1, 40))
    bare = Leaf(CappedCone((0, 0, 0), (0, 0, 1), 1.0, 1.0, 1.0))
    assert volume(bare, default_fragments=10) == pytest.approx(polygon_area(1, 10))
    with pytest.raises(InputError):
        volume(bare, default_fragments=2)


@pytest.mark.benchmark_data
@pytest.mark.parametrize("model", ["144", "145", "153", "157", "158", "159", "160", "161", "162"])
def test_ground_truth_tree_matches_the_input_mesh(model):
    import trimesh

    if not DATA.is_dir():
        pytest.skip(f"benchmark data not found at {DATA}")
    scad = pytest.importorskip("csgsynth.csg.scad")
    tree = scad.read_scad(DATA / model / "csg.scad")
    reference = trimesh.load(str(DATA / model / "csg_high_res.off"), force="mesh")
    error = abs(volume(tree) - reference.volume) / reference.volume
    if model == "153":
        # Known: 153's ground-truth program does not describe its mesh (see the report).
        assert error > 0.01, f"153 now matches its mesh (error {error:.4f}); drop the expected mismatch"
        pytest.xfail(f"153's csg.scad differs from csg_high_res.off by {100 * error:.1f}% in volume")
    assert error < 0.01, f"{model}: volume {volume(tree):.4f} vs mesh {reference.volume:.4f}"


def test_leaves_sharing_a_face_up_to_rounding_mesh_as_one_shell():
    """Two boxes meeting on x = 0.3, each built from a centre and half extent (the
    left one's face at 0.1 + 0.2 = 0.30000000000000004, the right one's at 0.5 - 0.2 =
    0.3), and a capped cylinder ending on a face from its start and height: the union
    is one closed shell with the surface area of the solid, not two shells either side
    of a 1e-16 crack (169's tree had one over a whole face, 13% more area than its
    solid)."""
    from csgsynth.csg.tree import Leaf

    left = Box((0.1, 0.5, 0.5), ((0.2, 0, 0), (0, 0.5, 0), (0, 0, 0.5)))
    right = Box((0.5, 0.5, 0.5), ((0.2, 0, 0), (0, 0.5, 0), (0, 0, 0.5)))
    assert left.center[0] + left.axes[0][0] != right.center[0] - right.axes[0][0]  # the faces differ by rounding
    solid = to_manifold(Leaf(left) | Leaf(right))
    assert len(solid.decompose()) == 1 and solid.genus() == 0
    assert solid.surface_area() == pytest.approx(2 * (0.8 * 1 + 0.8 * 1 + 1 * 1), rel=1e-12)
    assert solid.volume() == pytest.approx(0.8, rel=1e-12)
    # A rod along x ending 1e-16 short of the left box's face at -0.1: fused with it too.
    end = -0.1 - 1e-16
    assert end != left.center[0] - left.axes[0][0]
    rod = CappedCone((-0.7, 0.5, 0.5), (1, 0, 0), end + 0.7, 0.3, 0.3, 64)
    with_rod = to_manifold(Leaf(left) | Leaf(right) | Leaf(rod))
    assert len(with_rod.decompose()) == 1 and with_rod.genus() == 0
