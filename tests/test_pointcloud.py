"""Point-cloud input: bad input, the missing-extra message, and scans of benchmark meshes."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from csgsynth.errors import InputError
from csgsynth.geometry import pointcloud
from csgsynth.geometry.pointcloud import check_points, is_point_cloud_file

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared/benchmarks/inversecsg"
HAS_OPEN3D = __import__("importlib").util.find_spec("open3d") is not None


def test_too_few_or_flat_points_are_refused():
    with pytest.raises(InputError, match="at least 100 points"):
        check_points(np.zeros((99, 3)))
    flat = np.random.default_rng(0).uniform(0, 1, (500, 3))
    flat[:, 2] = 0.5
    with pytest.raises(InputError, match="flat"):
        check_points(flat)
    bad = np.random.default_rng(0).uniform(0, 1, (500, 3))
    bad[3, 1] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        check_points(bad)


def test_without_open3d_the_message_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "open3d", None)  # makes `import open3d` fail
    with pytest.raises(InputError, match=r"\[scan\]"):
        pointcloud.require_open3d()
    with pytest.raises(InputError, match=r"\[scan\]"):
        pointcloud.reconstruct_surface(np.random.default_rng(0).uniform(0, 1, (500, 3)))


def test_an_open3d_that_does_not_load_names_the_missing_library(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def broken(name, *args, **kwargs):
        if name == "open3d":
            raise ImportError("libusb-1.0.so.0: cannot open shared object file: No such file or directory")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "open3d", raising=False)
    monkeypatch.setattr(builtins, "__import__", broken)
    with pytest.raises(InputError, match="installed but does not load.*libusb-1.0-0"):
        pointcloud.require_open3d()


@pytest.mark.scan
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
def test_poisson_reconstruction_is_the_same_every_time():
    """The same points give the same surface (multithreaded, PoissonRecon did not)."""
    points, _ = trimesh.sample.sample_surface(trimesh.creation.capsule(height=2.0, radius=0.7), 8000, seed=0)
    first = pointcloud.reconstruct_surface(points)
    for _ in range(2):
        again = pointcloud.reconstruct_surface(points)
        assert np.array_equal(np.asarray(again.vertices), np.asarray(first.vertices))
        assert np.array_equal(np.asarray(again.faces), np.asarray(first.faces))


def test_point_cloud_files_are_told_from_meshes(tmp_path):
    box = trimesh.creation.box()
    box.export(tmp_path / "mesh.ply")
    trimesh.PointCloud(box.vertices).export(tmp_path / "cloud.ply")
    np.savetxt(tmp_path / "cloud.xyz", box.vertices)
    assert not is_point_cloud_file(tmp_path / "mesh.ply")
    assert is_point_cloud_file(tmp_path / "cloud.ply")
    assert is_point_cloud_file(tmp_path / "cloud.xyz")
    assert not is_point_cloud_file(tmp_path / "mesh.off")


@pytest.mark.scan
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
def test_poisson_reconstruction_is_closed_and_close_to_the_shape():
    from csgsynth.geometry.labels import label_points

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    points, _ = trimesh.sample.sample_surface(sphere, 5000, seed=0)
    mesh = pointcloud.reconstruct_surface(points, depth=6)
    assert mesh.is_watertight and mesh.volume > 0
    q = np.random.default_rng(1).uniform(-1.2, 1.2, (50_000, 3))
    truth = np.linalg.norm(q, axis=1) <= 1.0
    assert np.count_nonzero(label_points(mesh, q) != truth) / truth.sum() <= 0.03


@pytest.mark.scan
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
def test_synthesize_takes_a_point_cloud_file(tmp_path):
    """``synthesize`` on an ``.xyz`` file: the Poisson surface is the mesh it validates
    against, and the tree's volume is the box's within 3%."""
    from csgsynth.csg.evaluate import inside
    from csgsynth.synth.run import synthesize

    box = trimesh.creation.box((2.0, 3.0, 4.0))
    points, _ = trimesh.sample.sample_surface(box, 5000, seed=0)
    np.savetxt(tmp_path / "box.xyz", points)
    result = synthesize(tmp_path / "box.xyz", timeout=60, volume_samples=100_000)
    assert result.metrics["valid"]
    lo, hi = np.array([-1.5, -2.0, -2.5]), np.array([1.5, 2.0, 2.5])  # the box (+-1, 1.5, 2) and a margin
    q = np.random.default_rng(2).uniform(lo, hi, (200_000, 3))
    volume = inside(result.tree, q).mean() * float(np.prod(hi - lo))
    assert abs(volume - 24.0) <= 0.03 * 24.0


@pytest.mark.scan
@pytest.mark.slow
@pytest.mark.benchmark_data
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
@pytest.mark.skipif(not DATA.is_dir(), reason="benchmark data missing")
@pytest.mark.parametrize("model", ["011", pytest.param("096", marks=pytest.mark.long),
                                   pytest.param("145", marks=pytest.mark.long)])
def test_a_scan_of_a_benchmark_mesh_gives_a_describable_problem(model):
    """20,000 points without normals -> Poisson surface -> problem: Algorithm 1 within 3%
    of the mesh (the detector assumes the surface's noise level). 011 takes 5 s, 096 and
    145 26 s and 45 s: those two run in ``make long`` (``make bench``'s ``scan.py`` runs
    all three and synthesizes from them)."""
    from csgsynth.geometry.frontend import describability_error
    from csgsynth.geometry.io import load_mesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = load_mesh(DATA / model / "csg_high_res.off")
    points, _ = trimesh.sample.sample_surface(mesh, 20_000, seed=0)
    result = pointcloud.build_problem_from_points(points, seed=0)
    assert result.stats["detection_noise"] == pointcloud.RECONSTRUCTION_NOISE
    assert describability_error(result.problem, mesh, n=200_000, seed=1) <= 0.03


def _box_distance(points, half):
    """Distance of ``points`` to the surface of the box [-half, half]."""
    q = np.abs(points) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(np.max(q, axis=1), 0.0)
    return np.abs(outside + inside)


@pytest.mark.scan
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
def test_snapping_puts_the_poisson_surface_back_on_the_sampled_box():
    half = np.array([1.0, 1.5, 2.0])
    box = trimesh.creation.box(2 * half)
    points, _ = trimesh.sample.sample_surface(box, 10_000, seed=0)
    scan = pointcloud.scan_surface(points)
    raw = pointcloud.reconstruct_surface(points, snap=False)
    assert np.array_equal(np.asarray(pointcloud.snap_to_points(raw, points, scan.normals).vertices),
                          np.asarray(scan.mesh.vertices))
    assert scan.mesh.is_watertight and scan.mesh.volume > 0
    # away from the edges (rounded by the solve) the snapped vertices lie on the faces,
    # closer than the solve's own vertices
    v, r = np.asarray(scan.mesh.vertices), np.asarray(raw.vertices)
    flat = np.sum(np.abs(r) > half - 0.2, axis=1) == 1
    assert flat.sum() > 100
    assert np.median(_box_distance(v[flat], half)) < 1e-6
    assert np.median(_box_distance(r[flat], half)) > 10 * np.median(_box_distance(v[flat], half))


@pytest.mark.scan
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
def test_the_points_winding_number_labels_a_box_sharper_than_its_poisson_surface():
    from csgsynth.geometry.labels import label_points

    half = np.array([1.0, 1.5, 2.0])
    points, _ = trimesh.sample.sample_surface(trimesh.creation.box(2 * half), 10_000, seed=0)
    scan = pointcloud.scan_surface(points)
    q = np.random.default_rng(3).uniform(-1.3 * half, 1.3 * half, (100_000, 3))
    truth = np.all(np.abs(q) <= half, axis=1)
    from_points = scan.labels(q)
    raw = pointcloud.reconstruct_surface(points, snap=False)
    wrong_points = np.count_nonzero(from_points != truth)
    assert wrong_points / truth.sum() <= 0.01
    # the unsnapped Poisson surface rounds the box's edges: more points wrong
    assert wrong_points < np.count_nonzero(label_points(raw, q) != truth)
    # normals given inward come out outward (the surface's volume decides)
    flipped = pointcloud.scan_surface(points, -scan.normals)
    assert np.allclose(flipped.normals, scan.normals, atol=1e-12)
    assert np.count_nonzero(flipped.labels(q) != from_points) <= 10


def test_given_normals_of_the_wrong_shape_are_refused():
    points = np.random.default_rng(0).uniform(0, 1, (500, 3))
    with pytest.raises(InputError, match="normals"):
        pointcloud.oriented_normals(points, np.ones((499, 3)))
    with pytest.raises(InputError, match="normals"):
        pointcloud.oriented_normals(points, np.full((500, 3), np.nan))



def test_orientation_makes_randomly_flipped_normals_of_tori_outward():
    """Normals with random signs come back all outward: propagated along the
    neighbour graph's spanning tree from the highest point, whose normal points up.
    (Smooth shapes: across an edge of exact face normals, at right angles, the sign
    is not defined; estimated normals blend there, see the next test.)"""
    rng = np.random.default_rng(4)
    for shape in (trimesh.creation.torus(major_radius=2.0, minor_radius=0.5),
                  trimesh.creation.torus(major_radius=1.0, minor_radius=0.6)):
        points, faces = trimesh.sample.sample_surface(shape, 6000, seed=1)
        truth = shape.face_normals[faces]
        signs = rng.choice([-1.0, 1.0], size=(len(points), 1))
        oriented = pointcloud.orient_normals(points, truth * signs)
        assert np.allclose(oriented, truth)
        # and two separate shapes are two parts, each oriented from its own top
        shifted = points + [10.0, 0.0, 0.0]
        both = pointcloud.orient_normals(np.vstack([points, shifted]), np.vstack([truth, -truth]) * np.vstack([signs, signs]))
        assert np.allclose(both, np.vstack([truth, truth]))


@pytest.mark.scan
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
def test_estimated_normals_of_a_sampled_part_point_outward():
    points, faces = trimesh.sample.sample_surface(trimesh.creation.box((2.0, 3.0, 4.0)), 5000, seed=0)
    normals = pointcloud.oriented_normals(points)
    truth = trimesh.creation.box((2.0, 3.0, 4.0)).face_normals[faces]
    agree = np.einsum("ij,ij->i", normals, truth)
    assert np.all(agree > 0) and np.median(agree) > 0.99  # blended, not flipped, near the edges


@pytest.mark.scan
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
def test_a_surface_over_the_face_limit_is_decimated_and_stays_closed():
    points, _ = trimesh.sample.sample_surface(trimesh.creation.capsule(height=2.0, radius=0.7), 8000, seed=0)
    full = pointcloud.scan_surface(points)
    small = pointcloud.scan_surface(points, max_faces=len(full.mesh.faces) // 4)
    assert len(small.mesh.faces) <= len(full.mesh.faces) // 4
    assert small.mesh.is_watertight and small.mesh.volume > 0
    assert abs(small.mesh.volume - full.mesh.volume) <= 0.01 * full.mesh.volume


@pytest.mark.scan
@pytest.mark.skipif(not HAS_OPEN3D, reason="needs the [scan] extra (open3d)")
def test_a_thin_plate_keeps_its_two_faces_apart():
    """A plate 0.08 thick, whose points' 30 neighbours reach across it: the orientation
    must not pass from one face to the other through the wall (both faces' normals are
    parallel), or one face comes out inward (half the points, with no across cost)."""
    plate = trimesh.creation.box((2.0, 2.0, 0.08))
    points, faces = trimesh.sample.sample_surface(plate, 8000, seed=0)
    normals = pointcloud.oriented_normals(points)
    inward = np.count_nonzero(np.einsum("ij,ij->i", normals, plate.face_normals[faces]) < 0)
    assert inward <= 0.02 * len(points)
