"""The front end end to end: describability, determinism, Algorithm 1, bad input, CLI."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from csgsynth.csg import Ball, Box, CappedCone, Leaf, inside, surfaces
from csgsynth.csg.mesh import to_trimesh
from csgsynth.errors import InputError
from csgsynth.geometry.frontend import FrontendOptions, build_problem, describability_error, naive_inside
from csgsynth.synth.naive import naive_tree

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared/benchmarks/inversecsg"
FAST = FrontendOptions(cell=0.02, surface_spacing=0.01)


@pytest.fixture(scope="module")
def model():
    """An L-block with a through hole, a boss and a ball half sunk into it."""
    tree = Leaf(Box.from_bounds([0, 0, 0], [4, 2, 1])) | Leaf(Box.from_bounds([0, 0, 0], [1, 2, 3]))
    tree = tree - Leaf(CappedCone((2.5, 1, -1), (0, 0, 1), 3, 0.4, 0.4, fragments=64))
    tree = tree | Leaf(CappedCone((3.3, 1, 1), (0, 0, 1), 0.8, 0.3, 0.3, fragments=64))
    tree = tree | Leaf(Ball((1.6, 1.0, 1.0), 0.5, fragments=48))
    return tree, to_trimesh(tree)


@pytest.fixture(scope="module")
def result(model):
    tree, mesh = model
    return build_problem(mesh, seed=0, options=FAST, detection=surfaces(tree))


def test_algorithm_1_reproduces_the_model(model, result):
    tree, mesh = model
    # With the surfaces the model was built from, only the tessellation differs.
    assert describability_error(result.problem, mesh, n=200_000, seed=1) <= 0.01
    # And against the analytic solid itself (independent of the mesh).
    points = np.random.default_rng(2).uniform(result.problem.bbox[0], result.problem.bbox[1], (100_000, 3))
    truth = inside(tree, points)
    assert np.count_nonzero(naive_inside(result.problem, points) != truth) / truth.sum() <= 0.01
    # The problem's own CITs are labelled as the analytic solid labels their representatives,
    # except for CITs inside the tessellation gap (impure or tiny).
    agree = inside(tree, result.problem.points) == result.problem.labels
    assert result.problem.counts[~agree].sum() <= 0.01 * result.problem.counts.sum()


def test_naive_inside_is_the_naive_tree(result):
    problem = result.problem
    tree = naive_tree(problem)
    points = np.random.default_rng(3).uniform(problem.bbox[0], problem.bbox[1], (20_000, 3))
    np.testing.assert_array_equal(naive_inside(problem, points), inside(tree, points))


def test_the_problem_is_consistent(result):
    problem = result.problem
    assert problem.signs.shape == (len(problem.points), len(problem.surfaces))
    assert np.all(problem.segments[problem.labels] >= 0) and np.all(problem.segments[~problem.labels] == -1)
    assert np.bincount(problem.segments[problem.labels]).max() <= FAST.max_segment_size
    assert result.stats["detected_surfaces"] + result.stats["auxiliary_planes"] == len(problem.surfaces)
    assert result.stats["solids"].get("capped_cone", 0) == 2 and result.stats["solids"].get("ball", 0) == 1
    assert set(result.timings) >= {"detect", "sample", "auxiliary", "cit", "solids", "segment", "total"}


def test_same_seed_gives_a_byte_identical_problem(model, result, tmp_path):
    tree, mesh = model
    again = build_problem(mesh, seed=0, options=FAST, detection=surfaces(tree))
    other = build_problem(mesh, seed=1, options=FAST, detection=surfaces(tree))
    result.problem.save(tmp_path / "a.json")
    again.problem.save(tmp_path / "b.json")
    other.problem.save(tmp_path / "c.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    assert (tmp_path / "a.json").read_bytes() != (tmp_path / "c.json").read_bytes()


def test_bad_meshes_are_refused():
    box = trimesh.creation.box()
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)
    with pytest.raises(InputError, match="not closed"):
        build_problem(open_box, detection=())
    tiny = trimesh.Trimesh(box.vertices, box.faces[:3], process=False)
    with pytest.raises(InputError, match="at least 4 faces"):
        build_problem(tiny, detection=())


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "csgsynth.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=300, cwd=REPO)


def test_cli_refuses_an_open_mesh_with_exit_2(tmp_path):
    box = trimesh.creation.box()
    trimesh.Trimesh(box.vertices, box.faces[:-2], process=False).export(tmp_path / "open.off")
    done = _cli("detect", tmp_path / "open.off", "-o", tmp_path / "p.json")
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "p.json").exists()


def test_cli_refuses_a_tiny_point_cloud_with_exit_2(tmp_path):
    np.savetxt(tmp_path / "few.xyz", np.random.default_rng(0).uniform(0, 1, (50, 3)))
    done = _cli("detect", tmp_path / "few.xyz", "-o", tmp_path / "p.json")
    assert done.returncode == 2, done.stderr
    assert "100 points" in done.stderr or "[scan]" in done.stderr
    assert not (tmp_path / "p.json").exists()


def test_cli_detect_writes_the_same_problem_for_the_same_seed(tmp_path):
    tree = Leaf(Box.from_bounds([0, 0, 0], [3, 2, 1])) - Leaf(Box.from_bounds([1, 0.5, 0.5], [2, 1.5, 2]))
    to_trimesh(tree).export(tmp_path / "pocket.off")
    outs = []
    for name in ("a.json", "b.json"):
        done = _cli("detect", tmp_path / "pocket.off", "-o", tmp_path / name, "--seed", "3")
        assert done.returncode == 0, done.stderr
        assert "CITs" in done.stdout
        outs.append((tmp_path / name).read_bytes())
    assert outs[0] == outs[1]
    done = _cli("detect", tmp_path / "pocket.off", "-o", tmp_path / "a.json")
    assert done.returncode == 2  # never overwritten without --force
    from csgsynth.problem import Problem

    problem = Problem.load(tmp_path / "a.json")
    points = np.random.default_rng(0).uniform(problem.bbox[0], problem.bbox[1], (50_000, 3))
    truth = inside(tree, points)
    assert np.count_nonzero(naive_inside(problem, points) != truth) / truth.sum() <= 0.01


@pytest.mark.benchmark_data
@pytest.mark.skipif(not DATA.is_dir(), reason="benchmark data missing")
def test_detected_surfaces_describe_model_056():
    """056's short round faces are cylinders (they were explained by cones of 0.2 and 0.3
    degrees, Algorithm 1 then 1.31% off the mesh)."""
    from csgsynth.geometry.io import load_mesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = load_mesh(DATA / "056/csg_high_res.off")
    result = build_problem(mesh, seed=0)
    assert "cone" not in result.stats["surfaces"]
    assert describability_error(result.problem, mesh, n=500_000, seed=1) <= 0.01


@pytest.mark.benchmark_data
@pytest.mark.skipif(not DATA.is_dir(), reason="benchmark data missing")
def test_ground_truth_surfaces_describe_model_145():
    from csgsynth.csg.scad import read_scad
    from csgsynth.geometry.io import load_mesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = load_mesh(DATA / "145/csg_high_res.off")
    truth = surfaces(read_scad(DATA / "145/csg.scad"))
    result = build_problem(mesh, seed=0, options=FAST, detection=truth)
    assert describability_error(result.problem, mesh, n=200_000, seed=1) <= 0.01


def test_cli_noise_option_widens_detection_and_refuses_bad_levels(tmp_path):
    """``--noise``: on a box with vertex noise of 1% of its diagonal the detector finds its
    six faces as six planes only when told the noise level; a level outside [0, 0.1] is
    bad input."""
    verts, faces = trimesh.creation.box((2.0, 3.0, 4.0)).vertices, trimesh.creation.box().faces
    for _ in range(2):
        verts, faces = trimesh.remesh.subdivide(verts, faces)
    diag = float(np.linalg.norm([2.0, 3.0, 4.0]))
    noise = np.random.default_rng(0).normal(0, 0.01 * diag / np.sqrt(3), verts.shape)
    trimesh.Trimesh(verts + noise, faces, process=False).export(tmp_path / "noisy.off")
    told = _cli("detect", tmp_path / "noisy.off", "-o", tmp_path / "told.json", "--noise", "0.01", "--quiet")
    assert told.returncode == 0, told.stderr
    assert "surfaces: 6 plane;" in told.stdout, told.stdout
    untold = _cli("detect", tmp_path / "noisy.off", "-o", tmp_path / "untold.json", "--quiet")
    assert untold.returncode == 0, untold.stderr
    assert not re.search(r"surfaces: [^;]*\b6 plane;", untold.stdout), untold.stdout
    bad = _cli("detect", tmp_path / "noisy.off", "-o", tmp_path / "bad.json", "--noise", "0.5")
    assert bad.returncode == 2 and "--noise" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "bad.json").exists()


@pytest.mark.benchmark_data
@pytest.mark.skipif(not DATA.is_dir(), reason="benchmark data missing")
def test_a_pair_of_auxiliary_planes_describes_model_107():
    """107's corner cells beside cylinders tangent to two planes share their sign vectors
    with the far side of both planes; only both planes through the axis split them (1.11%
    off with single planes only)."""
    from csgsynth.geometry.io import load_mesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = load_mesh(DATA / "107/csg_high_res.off")
    result = build_problem(mesh, seed=0)
    assert describability_error(result.problem, mesh, n=500_000, seed=1) <= 0.01


@pytest.mark.benchmark_data
@pytest.mark.skipif(not DATA.is_dir(), reason="benchmark data missing")
def test_unseen_cell_rounds_describe_model_068():
    """068's arrangement has cells no first sample reached (1.74% off without the rounds);
    the rounds reuse the same surfaces and only add CITs."""
    from dataclasses import replace

    from csgsynth.geometry.io import load_mesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = load_mesh(DATA / "068/csg_high_res.off")
    plain = build_problem(mesh, seed=0)
    refined = build_problem(mesh, seed=0, options=replace(FrontendOptions(), refine_rounds=4), detection=plain.detection)
    assert refined.problem.surfaces == plain.problem.surfaces
    assert len(refined.problem.labels) > len(plain.problem.labels)
    assert describability_error(refined.problem, mesh, n=500_000, seed=1) <= 0.01


def test_cli_residual_surfaces_refuses_noise_with_exit_2(tmp_path):
    to_trimesh(Leaf(Box.from_bounds([0, 0, 0], [1, 1, 1]))).export(tmp_path / "box.off")
    done = _cli("detect", tmp_path / "box.off", "-o", tmp_path / "p.json", "--residual-surfaces", "all", "--noise", "0.01")
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    assert "--residual-surfaces" in done.stderr and "--noise" in done.stderr
    assert not (tmp_path / "p.json").exists()


@pytest.mark.benchmark_data
@pytest.mark.skipif(not (DATA / "160").is_dir(), reason="benchmark data missing")
def test_cli_residual_surfaces_finds_the_cross_holes_of_160(tmp_path):
    """``--residual-surfaces`` reaches the detector: 160's two cross holes (radius 0.172,
    along y) are in the problem by default (cylinders) and not with ``none``."""
    from csgsynth.csg.surfaces import Cylinder
    from csgsynth.geometry.selection import same_surface
    from csgsynth.problem import Problem

    holes = [Cylinder((x, 0.0, 0.603449), (0.0, 1.0, 0.0), 0.172414) for x in (0.301724, 0.99138)]
    found = {}
    for flag in ((), ("--residual-surfaces", "none")):
        out = tmp_path / f"p{len(flag)}.json"
        done = _cli("detect", DATA / "160/csg_high_res.off", "-o", out, "--quiet", *flag)
        assert done.returncode == 0, done.stderr
        problem = Problem.load(out)
        diag = float(np.linalg.norm(np.ptp(np.asarray(problem.bbox), axis=0)))
        found[bool(flag)] = [any(same_surface(h, s, diag=diag, angle=1.0, offset=0.002, radius=0.01)
                                 for s in problem.surfaces) for h in holes]
    assert found == {False: [True, True], True: [False, False]}


def _plane_at(problem, normal, offset, tol=1e-3) -> bool:
    from csgsynth.csg.surfaces import Plane

    n = np.asarray(normal, float)
    return any(isinstance(s, Plane) and abs(abs(float(np.dot(s.normal, n))) - 1) < 1e-6
               and abs(s.offset * float(np.dot(s.normal, n)) - offset) < tol for s in problem.surfaces)


def test_slot_planes_end_an_arm_at_its_bosses_and_the_tree_still_fits():
    """A hub with an arm whose sides are tangent to the two bosses it ends in: with
    ``slot_planes`` the front end adds the planes through the boss axes (y = +-4, where
    the arm's sides meet the bosses, and x = 0, where the bounding planes y = +-4.8
    touch them); the problem's CITs are then finer, and a synthesized tree fits them all."""
    from csgsynth.synth.run import synthesize

    def cyl(x, y, r, z0, z1):
        return Leaf(CappedCone((x, y, z0), (0, 0, 1), z1 - z0, r, r, fragments=64))

    tree = (cyl(0, 0, 2.5, 0, 1) | Leaf(Box.from_bounds([-0.8, -4, 0], [0.8, 4, 0.6]))
            | cyl(0, 4, 0.8, 0, 1) | cyl(0, -4, 0.8, 0, 1)) - (cyl(0, 4, 0.4, -1, 2) | cyl(0, -4, 0.4, -1, 2))
    mesh = to_trimesh(tree)
    plain = build_problem(mesh, seed=0, options=FAST)
    slots = build_problem(mesh, seed=0, options=FrontendOptions(cell=0.02, surface_spacing=0.01, slot_planes=True))
    assert plain.stats["slot_planes"] == 0 and slots.stats["slot_planes"] == 3
    wanted = [((0, 1, 0), 4.0), ((0, 1, 0), -4.0), ((1, 0, 0), 0.0)]
    assert [_plane_at(plain.problem, *w) for w in wanted] == [False] * 3
    assert [_plane_at(slots.problem, *w) for w in wanted] == [True] * 3
    assert len(slots.problem.points) > len(plain.problem.points)
    result = synthesize(slots.problem, seed=0, volume_samples=0)
    assert np.array_equal(inside(result.tree, slots.problem.points), slots.problem.labels)
    points = np.random.default_rng(1).uniform(slots.problem.bbox[0], slots.problem.bbox[1], (100_000, 3))
    assert np.count_nonzero(inside(result.tree, points) != inside(tree, points)) / len(points) < 0.005


@pytest.mark.benchmark_data
@pytest.mark.skipif(not (DATA / "130").is_dir(), reason="benchmark data missing")
def test_cli_slot_planes_reach_the_front_end_of_130(tmp_path):
    """``--slot-planes`` on ``detect``: 130's arms end at the axes of its two bosses
    (y = +-4.167), planes the default problem does not have."""
    from csgsynth.problem import Problem

    found = {}
    for flag in ((), ("--slot-planes",)):
        out = tmp_path / f"p{len(flag)}.json"
        done = _cli("detect", DATA / "130/csg_high_res.off", "-o", out, "--quiet", *flag)
        assert done.returncode == 0, done.stderr
        problem = Problem.load(out)
        found[bool(flag)] = [_plane_at(problem, (0, 1, 0), y, tol=0.01) for y in (4.167, -4.167)]
    assert found == {False: [False, False], True: [True, True]}
