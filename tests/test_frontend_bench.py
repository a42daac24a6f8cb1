"""benchmarks/frontend.py: where Algorithm 1's wrong points lie (no detection run)."""

import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import frontend as bench  # noqa: E402
from csgsynth.csg.solids import Box  # noqa: E402
from csgsynth.csg.tree import Leaf  # noqa: E402
from csgsynth.synth.testing import problem_from_tree  # noqa: E402


def test_error_cells_tell_unsampled_cells_from_impure_cits():
    # Two boxes side by side; every cell of the box's 12 planes holds CIT samples except
    # what we drop: the CITs inside the right box are removed (unsampled cells), and the
    # CIT holding the left box's centre is marked impure.
    left, right = Box.from_bounds((0, 0, 0), (1, 1, 1)), Box.from_bounds((2, 0, 0), (3, 1, 1))
    problem = problem_from_tree(Leaf(left) | Leaf(right), n=20_000, seed=0)
    points = np.asarray(problem.points)
    keep = ~np.all((points > [2, 0, 0]) & (points < [3, 1, 1]), axis=1)
    impurity = np.asarray(problem.impurity, float)[keep].copy()
    centre = np.flatnonzero(np.all((points[keep] > 0) & (points[keep] < 1), axis=1))
    assert len(centre) == 1  # the one cell inside the left box
    impurity[centre] = 0.25
    cut = dataclasses.replace(problem, points=points[keep], signs=np.asarray(problem.signs)[keep],
                              labels=np.asarray(problem.labels)[keep], counts=np.asarray(problem.counts)[keep],
                              impurity=impurity, segments=np.asarray(problem.segments)[keep])
    wrong = np.array([[2.5, 0.5, 0.5], [2.2, 0.1, 0.9], [0.5, 0.5, 0.5], [0.1, 0.2, 0.3], [1.5, 0.5, 0.5]])
    unsampled, impure = bench.error_cells(cut, wrong)
    assert unsampled == 2 / 5 and impure == 2 / 5  # the last point is in a pure, sampled cell
    assert bench.error_cells(cut, np.zeros((0, 3))) == (0.0, 0.0)


def test_noise_oracle_is_exact_without_noise_and_grows_with_it():
    """The noise rows' reference: a box's own surfaces rebuilt on its noisy copy (and refitted
    on the noisy vertices) describe the clean box exactly at zero noise, and less well
    at 2% of the diagonal than at 0.5%."""
    import trimesh

    from csgsynth.geometry.frontend import FrontendOptions

    verts, faces = trimesh.creation.box((2.0, 3.0, 4.0)).vertices, trimesh.creation.box().faces
    for _ in range(2):
        verts, faces = trimesh.remesh.subdivide(verts, faces)
    mesh = trimesh.Trimesh(verts, faces, process=True)
    fast = FrontendOptions(cell=0.02, surface_spacing=0.01)
    errors = {level: bench.noise_oracle(mesh, bench.noisy(mesh, level, 0), 100_000, 0, fast)
              for level in (0.0, 0.005, 0.02)}
    assert errors[0.0] == {"oracle_clean_surfaces": 0.0, "oracle_refitted": 0.0}
    for key in ("oracle_clean_surfaces", "oracle_refitted"):
        assert 0 < errors[0.005][key] < errors[0.02][key] < 0.1


def test_unmatched_ground_truth_surfaces_say_where_they_bound_the_mesh(tmp_path):
    """A box's csg.scad against a problem that lacks one of its planes and has a
    second plane at another offset: that one plane is unmatched, bounding a sixth of
    the mesh area (a 2 x 2 x 2 cube), none of it on a problem surface."""
    from types import SimpleNamespace

    from csgsynth.csg.mesh import to_trimesh
    from csgsynth.csg.scad import read_scad
    from csgsynth.csg.surfaces import Plane

    (tmp_path / "csg.scad").write_text("cube([2, 2, 2], center = true);\n")
    mesh = to_trimesh(read_scad(tmp_path / "csg.scad"))
    planes = [Plane(tuple(s * np.eye(3)[i]), 1.0) for i in range(3) for s in (1, -1)]
    found = SimpleNamespace(surfaces=tuple(planes[1:]) + (Plane((1.0, 0.0, 0.0), 0.5),))
    out = bench.ground_truth(tmp_path, mesh, found)
    assert out["gt_bounding"] == 6
    (miss,) = out["gt_unmatched"]
    assert miss["kind"] == "plane" and np.allclose(miss["normal"], [1, 0, 0]) and np.isclose(miss["offset"], 1.0)
    assert np.isclose(miss["area_fraction"], 1 / 6) and miss["on_problem_surfaces"] == 0.0
    assert "1.7e-01 of the mesh area, 0% of it on problem surfaces" in bench.describe_unmatched(miss)
    # Every plane given: nothing unmatched.
    assert bench.ground_truth(tmp_path, mesh, SimpleNamespace(surfaces=tuple(planes)))["gt_unmatched"] == []


def test_grown_terms_reach_the_cells_no_sample_reached():
    """A cube cut in two by a distractor plane, the half beyond it left unsampled (its
    CITs removed): Algorithm 1's union of full sign vectors misses that half, the greedy
    cover's term drops the plane's literal (no negative CIT is on the far side inside
    the cube) and describes the whole cube."""
    from csgsynth.csg.mesh import to_trimesh
    from csgsynth.csg.surfaces import Plane

    cube = Leaf(Box.from_bounds((0, 0, 0), (2, 2, 2)))
    problem = problem_from_tree(cube, n=20_000, seed=0, extra_surfaces=(Plane((1.0, 0.0, 0.0), 1.0),))
    points = np.asarray(problem.points)
    keep = ~(np.asarray(problem.labels, bool) & (points[:, 0] > 1.0))
    cut = dataclasses.replace(problem, points=points[keep], signs=np.asarray(problem.signs)[keep],
                              labels=np.asarray(problem.labels)[keep], counts=np.asarray(problem.counts)[keep],
                              impurity=np.asarray(problem.impurity)[keep], segments=np.asarray(problem.segments)[keep])
    mesh = to_trimesh(cube)
    naive = bench.describability(cut, mesh, 100_000, 1)
    assert abs(naive["rel_volume_error"] - 0.5) < 0.02 and naive["error_unsampled_fraction"] == 1.0
    grown = bench.grown_terms(cut, mesh, 100_000, 1)
    assert grown["rel_volume_error"] == 0.0 and grown["nodes"] >= 1
    # On the full problem both are exact.
    assert bench.describability(problem, mesh, 100_000, 1)["rel_volume_error"] == 0.0
