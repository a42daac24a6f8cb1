"""The fast paths of BSH generation and extraction agree with the direct computations.

Each test recomputes one quantity the slow, obvious way (every surface on every voxel
centre, dense candidate rows, a full nearest-face scan, a cold graph cut) and asserts
the fast version gives exactly the same arrays.
"""

import numpy as np
import pytest

from csgsynth.bsh.arrangement import _pack_rows, build_arrangement, grid_for_box, voxel_sign_rows, voxel_signs
from csgsynth.bsh.extract import _cut_model, _min_cut, extract
from csgsynth.bsh.generate import _owning_halfspaces, bsh_from_tree
from csgsynth.bsh.patches import build_patches
from csgsynth.bsh.solid import sampled_graph
from bsh_cases import island_bsh
from csgsynth.csg.evaluate import SignEvaluator, inside, surfaces as tree_surfaces
from csgsynth.csg.solids import Box
from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Sphere, evaluate_surfaces
from csgsynth.csg.tree import Complement, Difference, Intersection, Leaf, Union

BOX = [[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]


def _mixed_surfaces():
    return [
        Plane((1, 0, 0), 0.1),
        Plane((0, -1, 0), 0.3),
        Plane((0.6, 0.8, 0.0), 0.2),  # oblique: two terms
        Plane((0.48, 0.6, 0.64), -0.1),  # oblique: three terms
        Cylinder((0.2, 0.1, 0.0), (0, 0, 1), 0.55),
        Cylinder((0.0, 0.0, -0.3), (1, 0, 0), 0.4),
        Cylinder((0.0, 0.0, 0.0), (1, 1, 0), 0.3),  # not along an axis: evaluated in full
        Sphere((0.1, -0.2, 0.3), 0.6),
        Cone((0.0, 0.0, -0.9), (0, 0, 1), 0.4),
    ]


def test_voxel_sign_rows_equal_the_surfaces_on_every_centre():
    surfaces = _mixed_surfaces()
    grid = grid_for_box(BOX, resolution=24, surfaces=surfaces)
    reference = evaluate_surfaces(surfaces, grid.centers()) <= 0.0
    rows = voxel_sign_rows(surfaces, grid)
    assert rows.shape == (len(surfaces), grid.size)
    assert np.array_equal(rows.T, reference)
    assert np.array_equal(voxel_signs(surfaces, grid), reference)


def test_a_cylinder_through_voxel_centres_keeps_their_exact_signs():
    # An axis cylinder whose surface passes (all but) through voxel centres: there its
    # value on one cross-section and on the centre itself differ in the last bit, so
    # those centres are evaluated in full.
    grid = grid_for_box(BOX, resolution=16)
    mids = grid.mids
    center = (mids[0][8], mids[1][8], 0.0)
    # centre (12, 8, k) lies one rounding step inside the cylinder
    radius = float(np.nextafter(mids[0][12] - mids[0][8], np.inf))
    cylinder = Cylinder(center, (0, 0, 1), radius)
    full = cylinder.f(grid.centers()) <= 0.0
    section = grid.centers()
    section[:, 2] = 0.0
    assert np.any(full != (cylinder.f(section) <= 0.0))  # the case this test is about
    assert np.array_equal(voxel_sign_rows([cylinder], grid)[0], full)


def test_2d_sign_rows_equal_the_surfaces():
    surfaces = [Plane((0.6, -0.8, 0.0), 0.1), Cylinder((0.1, 0.2, 0.0), (0, 0, 1), 0.5), Plane((0, 1, 0), 0.25)]
    grid = grid_for_box([[-1, -1, 0], [1, 1, 0]], resolution=40, dims=2, surfaces=surfaces)
    assert np.array_equal(voxel_sign_rows(surfaces, grid).T, evaluate_surfaces(surfaces, grid.centers()) <= 0.0)


def test_pack_rows_is_packbits_along_the_surfaces():
    rng = np.random.default_rng(1)
    for k in (0, 1, 7, 8, 9, 30):
        rows = rng.random((k, 50)) < 0.5
        assert np.array_equal(_pack_rows(rows), np.packbits(rows, axis=0))


def _tree():
    box = Leaf(Box.cube((1.6, 1.6, 1.2)))
    hole = Leaf(Cylinder((0.2, 0.1, 0.0), (0, 0, 1), 0.4))
    ball = Leaf(Sphere((0.6, 0.6, 0.5), 0.35))
    cut = Complement(Leaf(Plane((0.6, 0.8, 0.0), 0.9)))
    return Union(Difference(Intersection(box, cut), hole), ball)


def test_voxel_labels_from_signs_equal_the_tree_on_the_centres():
    tree = _tree()
    surfaces = tree_surfaces(tree)
    grid = grid_for_box(BOX, resolution=24, surfaces=surfaces)
    labels = SignEvaluator(tree, surfaces)(voxel_sign_rows(surfaces, grid), chunk=1000)
    expected = inside(tree, grid.centers())
    assert expected.any() and not expected.all()
    assert np.array_equal(labels, expected)


def _graph():
    tree = _tree()
    surfaces = tree_surfaces(tree)
    grid = grid_for_box(BOX, resolution=20, surfaces=surfaces)
    arr = build_arrangement(surfaces, grid)
    column = np.repeat(np.arange(len(surfaces)), 2)
    sense = np.tile([1, -1], len(surfaces))
    return build_patches(arr, column, sense), tree


def test_membership_and_halfspace_faces_equal_the_dense_computation():
    graph, _ = _graph()
    cand = graph.candidates
    member_patch, member_halfspace, member_edges = graph.membership()
    ids = np.full(cand.shape, -1, dtype=np.int64)
    ids[member_patch, member_halfspace] = np.arange(len(member_patch))
    p, q = graph.patch_edges.T
    edge, hs = np.nonzero(cand[p] & cand[q])
    assert len(edge) > 0
    assert np.array_equal(member_edges, np.stack([ids[p[edge], hs], ids[q[edge], hs]], axis=1))
    for h in range(graph.n_halfspaces):
        rows = []
        for column in range(2):
            patch = graph.face_patch[:, column]
            ok = patch >= 0
            ok[ok] = cand[patch[ok], h]
            rows += [(int(f), int(patch[f])) for f in np.nonzero(ok)[0]]
        rows.sort()
        faces, patches = graph.halfspace_faces(h)
        assert [(int(f), int(x)) for f, x in zip(faces, patches)] == rows
        assert np.array_equal(graph.halfspace_face_centers(h), graph.arrangement.face_centers(faces))


def test_nearest_faces_breaks_ties_as_a_full_scan():
    graph, _ = _graph()
    h = int(np.argmax([len(graph.halfspace_faces(h)[0]) for h in range(graph.n_halfspaces)]))
    centers = graph.halfspace_face_centers(h)
    rng = np.random.default_rng(2)
    picks = rng.integers(0, len(centers), size=(40, 2))
    # midpoints of two centres (ties when nothing is nearer), centres themselves, jitter
    points = np.concatenate([(centers[picks[:, 0]] + centers[picks[:, 1]]) / 2, centers[picks[:, 0]],
                             centers[picks[:, 0]] + rng.normal(scale=0.05, size=(40, 3))])
    scan = np.array([int(np.argmin(np.einsum("ij,ij->i", centers - x, centers - x))) for x in points])
    # answered first by scans, then by the k-d tree (after _SCANS queries)
    one_by_one = np.array([graph.nearest_faces(h, x[None])[0] for x in points])
    batched = graph.nearest_faces(h, points)
    assert np.array_equal(one_by_one, scan)
    assert np.array_equal(batched, scan)


def test_warm_started_cut_gives_the_cold_labels():
    # The island case of test_bsh_extract: two squares side by side, samples on the
    # left one's top and bottom only; the search removes the right square's.
    sg = sampled_graph(island_bsh())
    searched = extract(sg.graph, sg.sample_patch, sg.sample_halfspace)
    model = _cut_model(sg.graph, sg.sample_patch)
    plain, plain_residual = _min_cut(model, frozenset())
    assert np.array_equal(_min_cut(model, searched.removed, (frozenset(), plain_residual))[0], searched.labels)
    # a chain of warm starts: the plain cut, one island patch marked, all of them
    boundary = plain[sg.graph.inner] & ~plain[sg.graph.outer] & (sg.graph.owner >= 0)
    boundary[sg.sample_patch] = False
    islands = np.nonzero(boundary)[0]
    assert len(islands) >= 2
    first, every = frozenset(islands[:1].tolist()), frozenset(islands.tolist())
    cold_first, cold_every = _min_cut(model, first)[0], _min_cut(model, every)[0]
    assert not np.array_equal(plain, cold_every)  # the marks change the cut
    warm_first, first_residual = _min_cut(model, first, (frozenset(), plain_residual))
    assert np.array_equal(warm_first, cold_first)
    assert np.array_equal(_min_cut(model, every, (first, first_residual))[0], cold_every)


@pytest.mark.parametrize("drop", [False, True])
def test_owning_halfspaces_are_the_owners_of_the_target_boundary(drop):
    graph, tree = _graph()
    arr = graph.arrangement
    labels = np.bincount(arr.voxel_cell, weights=inside(tree, arr.grid.centers()), minlength=arr.n_cells) * 2 > arr.cell_voxels
    column, sense = graph.halfspace_column, graph.halfspace_sense
    if drop:  # a sense the solid never has on some surfaces: those own nothing
        column, sense = column[::2], sense[::2]
        graph = build_patches(arr, column, sense)
    on_boundary = labels[graph.inner] & ~labels[graph.outer]
    owners = sorted(set(graph.owner[on_boundary & (graph.owner >= 0)].tolist()))
    assert _owning_halfspaces(arr, labels, column, sense) == owners
    assert 0 < len(owners) < graph.n_halfspaces
