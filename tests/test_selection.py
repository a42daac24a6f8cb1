"""Selection: label cost beats facet planes, duplicates vanish, similarity thresholds."""

from __future__ import annotations

import math

import numpy as np

from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus
from csgsynth.geometry.ransac import Candidate
from csgsynth.geometry.sampling import facet_allowance, sample_surface
from csgsynth.geometry.selection import group_similar, same_surface, select, similarity
from csgsynth.geometry.tolerances import Tolerances
from detect_meshes import box, capped_cylinder


def _candidates(mesh, rows, samples):
    """Candidates whose inliers are the samples on facets they fit (near every facet)."""
    return [Candidate(kind, np.asarray(row, dtype=float), np.arange(len(samples)), 0) for kind, row in rows]


def _facet_planes(mesh):
    rows = []
    for n in np.unique(np.round(mesh.face_normals, 9), axis=0):
        face = int(np.flatnonzero(np.all(np.abs(np.round(mesh.face_normals, 9) - n) < 1e-9, axis=1))[0])
        nrm = mesh.face_normals[face]
        rows.append(("plane", [*nrm, float(nrm @ mesh.triangles[face, 0])]))
    return rows


def _run(mesh, rows, tol=Tolerances()):
    samples = sample_surface(mesh, spacing=0.02, seed=0)
    diag = float(np.linalg.norm(mesh.extents))
    allowance = facet_allowance(mesh, math.radians(tol.facet_angle))
    cands = _candidates(mesh, rows, samples.points)
    sel = select(mesh, cands, samples.points, allowance, mesh.face_normals, diag=diag, tolerances=tol, seed=0)
    return [cands[i] for i in sel.chosen], sel


def test_one_cylinder_beats_twelve_facet_planes():
    mesh = capped_cylinder(radius=1.5, height=4.0, segments=12)
    rows = _facet_planes(mesh) + [("cylinder", [0, 0, 0, 0, 0, 1, 1.5])]
    chosen, sel = _run(mesh, rows)
    kinds = sorted(c.kind for c in chosen)
    assert kinds == ["cylinder", "plane", "plane"]
    assert np.all(sel.labels >= 0)
    # The side facets carry the cylinder, the caps their planes.
    side = np.abs(mesh.face_normals[:, 2]) < 0.5
    cyl = [i for i, c in enumerate(chosen) if c.kind == "cylinder"][0]
    assert np.all(sel.labels[side] == cyl) and np.all(sel.labels[~side] != cyl)


def test_an_octagon_stays_planar():
    mesh = capped_cylinder(radius=1.5, height=4.0, segments=8)
    rows = _facet_planes(mesh) + [("cylinder", [0, 0, 0, 0, 0, 1, 1.5])]
    chosen, sel = _run(mesh, rows)
    assert [c.kind for c in chosen].count("plane") == 10 and "cylinder" not in [c.kind for c in chosen]
    assert np.all(sel.labels >= 0)


def test_duplicates_and_spurious_primitives_are_dropped():
    mesh = box((2.0, 3.0, 4.0))
    rows = _facet_planes(mesh)
    # A duplicate of every plane, a sphere through the corners (it explains no facet:
    # its distance to face centres is far beyond tolerance) and a plane far away.
    rows = rows + rows + [("sphere", [0, 0, 0, math.sqrt(1 + 2.25 + 4)]), ("plane", [1, 0, 0, 5.0])]
    chosen, sel = _run(mesh, rows)
    assert len(chosen) == 6 and all(c.kind == "plane" for c in chosen)
    # Every face of the box is labelled by the plane it lies on.
    for face in range(len(mesh.faces)):
        row = chosen[sel.labels[face]].params
        assert abs(row[:3] @ mesh.face_normals[face]) > 1 - 1e-9


def test_similarity_thresholds():
    diag = 10.0
    assert same_surface(Plane((0, 0, 1), 1.0), Plane((0, 0, -1), -1.01), diag=diag)
    assert not same_surface(Plane((0, 0, 1), 1.0), Plane((0, 0, 1), 1.03), diag=diag)
    tilted = (math.sin(math.radians(2)), 0.0, math.cos(math.radians(2)))
    assert not same_surface(Plane((0, 0, 1), 1.0), Plane(tilted, 1.0), diag=diag)
    assert same_surface(Cylinder((0, 0, 0), (0, 0, 1), 1.0), Cylinder((0.01, 0, 3), (0, 0, -1), 1.005), diag=diag)
    assert not same_surface(Cylinder((0, 0, 0), (0, 0, 1), 1.0), Cylinder((0, 0, 0), (0, 0, 1), 1.02), diag=diag)
    assert same_surface(Sphere((0, 0, 0), 2.0), Sphere((0.01, 0, 0), 2.01), diag=diag)
    assert not same_surface(Sphere((0, 0, 0), 2.0), Cylinder((0, 0, 0), (0, 0, 1), 2.0), diag=diag)
    assert not same_surface(Cone((0, 0, 0), (0, 0, 1), 0.5), Cone((0, 0, 0), (0, 0, -1), 0.5), diag=diag)
    assert same_surface(Torus((0, 0, 0), (0, 0, 1), 3, 1), Torus((0, 0, 0.01), (0, 0, -1), 3.01, 1.005), diag=diag)
    surfaces = [Plane((0, 0, 1), 1.0), Sphere((0, 0, 0), 1.0), Plane((0, 0, 1), 1.005), Plane((0, 0, 1), 1.01)]
    sim = similarity(surfaces, diag=diag)
    assert np.array_equal(sim, sim.T) and np.all(np.diag(sim))
    # Chains merge transitively (1.0 ~ 1.005 ~ 1.01 in steps of less than 0.02).
    assert group_similar(surfaces, diag=diag, tolerances=Tolerances()).tolist() == [0, 1, 0, 0]
