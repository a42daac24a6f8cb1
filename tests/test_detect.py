"""Known-answer detection on generated meshes, determinism, noise, remeshing, benchmark."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import trimesh

from csgsynth.csg.surfaces import Cone, Cylinder
from csgsynth.errors import InputError
from csgsynth.geometry.detect import detect_surfaces
from csgsynth.geometry.selection import same_surface
from csgsynth.geometry.tolerances import Tolerances
from detect_meshes import ball, box, capped_cylinder, frustum, moved, ring

DATA = Path(__file__).resolve().parents[1].parent / "shared/benchmarks/inversecsg"
# Coarser than the default sampling keeps these tests fast; the answers are the same.
TOL = Tolerances(spacing=0.01)


def kinds(detection):
    return Counter(s.kind for s in detection.surfaces)


def within(value, truth, rel=0.005):
    return abs(value - truth) <= rel * abs(truth)


def test_a_box_gives_six_outward_planes():
    mesh, matrix = moved(box((2.0, 3.0, 4.0)), seed=1)
    det = detect_surfaces(mesh, seed=0, tolerances=TOL)
    assert kinds(det) == {"plane": 6}
    center = matrix[:3, 3]
    for i, plane in enumerate(det.surfaces):
        assert plane.f(center[None])[0] < 0  # the solid is on the inside
        faces = det.face_labels == i
        assert np.all(mesh.face_normals[faces] @ np.asarray(plane.normal) > 1 - 1e-9)
        assert np.allclose(plane.f(mesh.triangles[faces].reshape(-1, 3)), 0.0, atol=1e-9)
    assert np.all(det.face_labels >= 0)
    # Offsets are the half sizes (in some order, twice each).
    offsets = sorted(abs(p.offset - np.dot(p.normal, center)) for p in det.surfaces)
    assert np.allclose(offsets, [1, 1, 1.5, 1.5, 2, 2], atol=1e-9)


def test_a_capped_cylinder_gives_one_cylinder_and_two_planes():
    mesh, matrix = moved(capped_cylinder(radius=1.5, height=4.0, segments=96), seed=2)
    det = detect_surfaces(mesh, seed=0, tolerances=TOL)
    assert kinds(det) == {"cylinder": 1, "plane": 2}
    cyl = next(s for s in det.surfaces if isinstance(s, Cylinder))
    truth = Cylinder((0, 0, 0), (0, 0, 1), 1.5).transformed(matrix)
    assert within(cyl.radius, 1.5)
    assert abs(np.dot(cyl.axis, truth.axis)) > math.cos(math.radians(0.1))
    assert same_surface(cyl, truth, diag=float(np.linalg.norm(mesh.extents)), angle=0.1, offset=0.001, radius=0.005)


def test_a_twelve_gon_prism_is_a_cylinder():
    det = detect_surfaces(capped_cylinder(radius=1.0, height=3.0, segments=12), seed=0, tolerances=TOL)
    assert kinds(det) == {"cylinder": 1, "plane": 2}
    assert np.all(det.face_labels >= 0)


def test_a_cone_is_recovered():
    mesh, matrix = moved(frustum(r_bottom=2.0, r_top=0.5, height=4.0), seed=3)
    det = detect_surfaces(mesh, seed=0, tolerances=TOL)
    assert kinds(det) == {"cone": 1, "plane": 2}
    cone = next(s for s in det.surfaces if isinstance(s, Cone))
    # Radius 2 at z = -2 shrinking to 0.5 at z = 2: apex at z = 2 + 0.5 / tan.
    half = math.atan(1.5 / 4.0)
    apex = matrix[:3, :3] @ np.array([0, 0, 2 + 0.5 / math.tan(half)]) + matrix[:3, 3]
    assert within(cone.half_angle, half)
    assert np.linalg.norm(np.asarray(cone.apex) - apex) < 0.005 * 2 + 1e-9
    assert np.dot(cone.axis, matrix[:3, :3] @ np.array([0, 0, -1])) > math.cos(math.radians(0.1))


def test_a_sphere_is_recovered():
    mesh, matrix = moved(ball(radius=2.0), seed=4)
    det = detect_surfaces(mesh, seed=0, tolerances=TOL)
    assert kinds(det) == {"sphere": 1}
    sphere = det.surfaces[0]
    assert within(sphere.radius, 2.0)
    assert np.linalg.norm(np.asarray(sphere.center) - matrix[:3, 3]) < 0.005 * 2


def test_a_torus_is_recovered():
    mesh, matrix = moved(ring(major=2.0, minor=0.6), seed=5)
    det = detect_surfaces(mesh, seed=0, tolerances=TOL)
    assert kinds(det) == {"torus": 1}
    torus = det.surfaces[0]
    assert within(torus.major_radius, 2.0) and within(torus.minor_radius, 0.6)
    assert np.linalg.norm(np.asarray(torus.center) - matrix[:3, 3]) < 0.005 * 2
    assert abs(np.dot(torus.axis, matrix[:3, 2])) > math.cos(math.radians(0.1))


def test_the_same_seed_gives_identical_surfaces():
    mesh = capped_cylinder(radius=1.0, height=2.0, segments=48)
    a = detect_surfaces(mesh, seed=7, tolerances=TOL)
    b = detect_surfaces(mesh, seed=7, tolerances=TOL)
    assert a.surfaces == b.surfaces
    assert np.array_equal(a.face_labels, b.face_labels)


def _subdivided(mesh, times):
    verts, faces = mesh.vertices, mesh.faces
    for _ in range(times):
        verts, faces = trimesh.remesh.subdivide(verts, faces)
    return trimesh.Trimesh(verts, faces, process=True)


def test_a_noisy_box_gives_six_planes():
    mesh = _subdivided(box((2.0, 3.0, 4.0)), 4)
    diag = float(np.linalg.norm(mesh.extents))
    rng = np.random.default_rng(0)
    noisy = trimesh.Trimesh(mesh.vertices + rng.normal(0, 0.01 * diag / math.sqrt(3), mesh.vertices.shape),
                            mesh.faces, process=False)
    det = detect_surfaces(noisy, seed=0, tolerances=Tolerances(spacing=0.01, noise=0.01))
    assert kinds(det) == {"plane": 6}
    for plane in det.surfaces:
        axis = int(np.argmax(np.abs(plane.normal)))
        assert abs(plane.normal[axis]) > math.cos(math.radians(2))
        assert abs(abs(plane.offset) - (1.0, 1.5, 2.0)[axis]) < 0.01 * diag


@pytest.mark.parametrize("level", [0.0025, 0.005])
def test_noisy_slivers_of_a_cap_fan_stay_one_plane(level):
    """A 200-gon's caps are fans of long slivers: under vertex noise far below their
    length they tilt far from the cap, so only their least height says whether their
    own normal can be trusted (taking their size from the area gave 25 planes and 41
    cylinders at 0.25% noise)."""
    mesh = capped_cylinder(radius=1.5, height=3.0, segments=200)
    diag = float(np.linalg.norm(mesh.extents))
    rng = np.random.default_rng(0)
    noisy = trimesh.Trimesh(mesh.vertices + rng.normal(0, level * diag / math.sqrt(3), mesh.vertices.shape),
                            mesh.faces, process=False)
    det = detect_surfaces(noisy, seed=0, tolerances=Tolerances(noise=level))
    assert kinds(det) == {"plane": 2, "cylinder": 1}
    (cylinder,) = [s for s in det.surfaces if isinstance(s, Cylinder)]
    assert abs(cylinder.radius - 1.5) < 2 * level * diag
    caps = sorted(s.offset * s.normal[2] for s in det.surfaces if s.kind == "plane")
    assert np.allclose(caps, [-1.5, 1.5], atol=2 * level * diag)


def test_a_remeshed_input_gives_the_same_primitives():
    mesh = capped_cylinder(radius=1.5, height=3.0, segments=60)
    base = detect_surfaces(mesh, seed=0, tolerances=TOL)
    fine = detect_surfaces(_subdivided(mesh, 1), seed=0, tolerances=TOL)
    diag = float(np.linalg.norm(mesh.extents))
    assert kinds(fine) == kinds(base)
    for s in fine.surfaces:
        assert any(same_surface(s, t, diag=diag) for t in base.surfaces)


def test_bad_arguments_are_input_errors():
    with pytest.raises(InputError, match="runs"):
        detect_surfaces(box(), runs=0)
    with pytest.raises(InputError, match="kinds"):
        detect_surfaces(box(), kinds=("plane", "ellipsoid"))
    with pytest.raises(InputError, match="min_points"):
        Tolerances(min_points=1)


@pytest.mark.benchmark_data
@pytest.mark.skipif(not (DATA / "145").is_dir(), reason="benchmark data not found")
def test_model_145_ground_truth_surfaces_are_detected():
    from csgsynth.csg.evaluate import surfaces as tree_surfaces
    from csgsynth.csg.scad import read_scad
    from csgsynth.geometry.io import load_model
    from csgsynth.geometry.ransac_fit import residuals

    mesh = load_model(DATA / "145" / "csg_high_res.off").mesh
    det = detect_surfaces(mesh, seed=0)
    diag = float(np.linalg.norm(mesh.extents))
    area = mesh.area_faces
    verts = mesh.triangles.reshape(-1, 3)
    carrying = 0
    for surface in tree_surfaces(read_scad(DATA / "145" / "csg.scad")):
        p = surface.params()
        row = {"plane": lambda: [*p["normal"], p["offset"]],
               "cylinder": lambda: [*p["point"], *p["axis"], p["radius"]]}[surface.kind]()
        dist = residuals(surface.kind, np.array([row]), verts)[0][0].reshape(-1, 3)
        if area[np.all(dist < 1e-4 * diag, axis=1)].sum() < 1e-4 * area.sum():
            continue  # hidden: an auxiliary plane's job
        carrying += 1
        assert any(same_surface(surface, d, diag=diag) for d in det.surfaces), surface
    assert carrying > 20
    # 60-gon prisms become cylinders, not facet planes.
    assert kinds(det)["cylinder"] >= 10 and kinds(det)["plane"] < 30


def test_unlabelled_patches_are_fitted_as_planes_and_cylinders():
    # Nothing labelled (as if RANSAC had seen none of it): the residual pass alone
    # recovers the capped cylinder's three surfaces from the faces, exactly.
    from csgsynth.geometry.detect import residual_surfaces

    mesh, matrix = moved(capped_cylinder(radius=1.5, height=4.0, segments=96), seed=3)
    diag = float(np.linalg.norm(mesh.extents))
    surfaces, labels, added = residual_surfaces(mesh, [], -np.ones(len(mesh.faces), int), diag, Tolerances())
    assert added == 3 and Counter(s.kind for s in surfaces) == {"cylinder": 1, "plane": 2}
    assert np.all(labels >= 0)
    truth = Cylinder((0, 0, 0), (0, 0, 1), 1.5).transformed(matrix)
    cyl = next(s for s in surfaces if isinstance(s, Cylinder))
    assert same_surface(cyl, truth, diag=diag, angle=0.01, offset=1e-6, radius=1e-6)
    centre = matrix[:3, 3]
    for plane in (s for s in surfaces if s.kind == "plane"):
        assert plane.f(centre[None])[0] == pytest.approx(-2.0, abs=1e-9)  # outward, 2 from the centre
    # A known surface is reused, not added twice; faces no plane or cylinder fits stay free.
    again, labels2, added2 = residual_surfaces(mesh, surfaces, -np.ones(len(mesh.faces), int), diag, Tolerances())
    assert added2 == 0 and len(again) == 3 and np.array_equal(labels2, labels)
    sphere = ball(radius=2.0, segments=64)
    _, free, none = residual_surfaces(sphere, [], -np.ones(len(sphere.faces), int), 4 * 3 ** 0.5, Tolerances())
    assert none == 0 and np.all(free < 0)


def test_the_residual_pass_leaves_concave_partial_arcs_fillets_to_the_cits():
    """A concave cylinder patch under 180 degrees (a cove, as 131's and 153's fillets) is
    not added; a concave full arc (a hole) and convex partial arcs (rounded ends) are."""
    import manifold3d

    from csgsynth.geometry.detect import residual_surfaces
    from detect_meshes import to_trimesh

    slab = manifold3d.Manifold.cube([4.0, 4.0, 2.0], True)
    cove = manifold3d.Manifold.cylinder(3.0, 1.0, 1.0, 96, True).translate([2.0, 2.0, 0.0])
    hole = manifold3d.Manifold.cylinder(3.0, 0.5, 0.5, 96, True)
    ends = manifold3d.Manifold.cylinder(3.0, 1.6, 1.6, 96, True)  # two convex 103-degree arcs
    cases = {"cove and hole": (to_trimesh(slab - cove - hole), [0.5]),
             "rounded ends": (to_trimesh(manifold3d.Manifold.cube([4.0, 2.0, 2.0], True) ^ ends), [1.6])}
    for name, (solid, radii) in cases.items():
        mesh, matrix = moved(solid, seed=4)
        diag = float(np.linalg.norm(mesh.extents))
        surfaces, labels, added = residual_surfaces(mesh, [], -np.ones(len(mesh.faces), int), diag, Tolerances(),
                                                    kinds=("cylinder",))
        assert [s.radius for s in surfaces] == pytest.approx(radii, rel=1e-3) and added == len(surfaces), name
        # The cove's faces stay unlabelled: the points of its arc, 1 from the box's edge.
        centres = trimesh.transform_points(mesh.triangles_center, np.linalg.inv(matrix))
        on_cove = np.abs(np.hypot(centres[:, 0] - 2.0, centres[:, 1] - 2.0) - 1.0) < 1e-3
        assert on_cove.any() == (name == "cove and hole") and np.all(labels[on_cove] < 0), name


@pytest.mark.benchmark_data
@pytest.mark.skipif(not (DATA / "162").is_dir(), reason="benchmark data not found")
def test_small_visible_surfaces_of_162_and_160_are_detected():
    # 162: the base of a pin left visible as a thin ring by a sphere (0.05% of the area);
    # 160: two cross holes of radius 0.17. RANSAC's support misses them; the residual pass does not.
    from csgsynth.csg.surfaces import Plane
    from csgsynth.geometry.io import load_model

    # By default the pass fits cylinders only: 160's holes are found, 162's ring is not.
    cases = {"162": (Plane((0.0, 0.0, -1.0), -3.519412), False),
             "160": (Cylinder((0.99138, 0.0, 0.603449), (0.0, 1.0, 0.0), 0.172414), True)}
    for model, (truth, by_default) in cases.items():
        mesh = load_model(DATA / model / "csg_high_res.off").mesh
        diag = float(np.linalg.norm(mesh.extents))
        for residual, expected in ((False, False), (("cylinder",), by_default), (True, True)):
            det = detect_surfaces(mesh, seed=0, residual=residual)
            found = any(same_surface(truth, s, diag=diag, angle=1.0, offset=0.002, radius=0.01) for s in det.surfaces)
            assert found == expected, (model, residual)
            assert (det.stats["residual_surfaces"] >= 1) == expected, (model, residual)
            if residual == ("cylinder",):
                default = detect_surfaces(mesh, seed=0)
                assert [s.params() for s in default.surfaces] == [s.params() for s in det.surfaces]


def test_a_past_deadline_stops_detection_after_the_first_run():
    import time

    mesh, _ = moved(box((2.0, 3.0, 4.0)), seed=1)
    full = detect_surfaces(mesh, seed=0, tolerances=TOL)
    cut = detect_surfaces(mesh, seed=0, tolerances=TOL, deadline=time.time() - 1)
    assert full.stats["runs"] == 3 and cut.stats["runs"] == 1
    assert len(cut.stats["candidates_per_run"]) == 1
    assert kinds(cut) == {"plane": 6}  # one run finds a box's planes


def test_a_passed_cutoff_stops_detection_after_its_first_candidate():
    """``cutoff``: a RANSAC run, the first too, stops at it once it has a candidate (a
    noisy 2% mesh kept the first run going for minutes)."""
    import time

    mesh = _subdivided(box((2.0, 3.0, 4.0)), 2)
    past = time.time() - 1.0
    cut = detect_surfaces(mesh, seed=0, tolerances=TOL, cutoff=past)
    assert cut.stats["candidates_per_run"] == [1, 1, 1] and cut.stats["deadline_reached"]
    both = detect_surfaces(mesh, seed=0, tolerances=TOL, deadline=past, cutoff=past)
    assert both.stats["candidates_per_run"] == [1] and len(both.surfaces) == 1
    full = detect_surfaces(mesh, seed=0, tolerances=TOL)
    assert not full.stats["deadline_reached"] and len(full.surfaces) == 6


def test_residual_kinds_are_planes_and_cylinders():
    from csgsynth.geometry.detect import DEFAULT_RESIDUAL, residual_kinds

    assert residual_kinds(True) == ("plane", "cylinder") and residual_kinds(False) == residual_kinds(None) == ()
    assert residual_kinds("cylinder") == ("cylinder",) == DEFAULT_RESIDUAL
    assert residual_kinds(["cylinder", "plane", "plane"]) == ("plane", "cylinder")
    with pytest.raises(InputError, match="not 'sphere'"):
        residual_kinds(("sphere",))
