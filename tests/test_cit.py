"""CIT sampling: stratified box samples, near-surface samples, chunked sign matrices."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from csgsynth.csg import Ball, Box, Leaf, inside
from csgsynth.csg.surfaces import Cylinder, Plane, Sphere, evaluate_surfaces
from csgsynth.errors import InputError
from csgsynth.geometry.cit import (
    cits_from_samples,
    group_signs,
    impure_volume_fraction,
    match_signs,
    near_surface_samples,
    sampling_box,
    sign_matrix,
    stratified_box_samples,
    volume_samples,
)

SURFACES = (
    Plane((1, 0, 0), 0.2),
    Plane((0.3, -1, 0.2), -0.1),
    Sphere((0.1, 0.2, 0.3), 0.7),
    Cylinder((0, 0, 0), (1, 1, 0), 0.4),
)


def test_sign_matrix_chunks_agree_with_the_implicit_functions():
    points = np.random.default_rng(0).uniform(-1, 1, (5000, 3))
    expected = evaluate_surfaces(list(SURFACES), points) <= 0
    np.testing.assert_array_equal(sign_matrix(SURFACES, points), expected)
    # A budget so small that every chunk is 1024 rows.
    np.testing.assert_array_equal(sign_matrix(SURFACES, points, max_memory=1), expected)
    with pytest.raises(InputError):
        sign_matrix(SURFACES, np.zeros((3, 2)))


def test_group_signs_groups_equal_rows():
    signs = np.array([[1, 0], [0, 1], [1, 0], [1, 1], [0, 1]], bool)
    first, inverse, counts = group_signs(signs)
    np.testing.assert_array_equal(signs[first][inverse], signs)
    assert sorted(counts.tolist()) == [1, 2, 2]
    assert counts.sum() == len(signs)


def test_stratified_samples_put_one_point_in_every_cell():
    box = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.5]])
    rng = np.random.default_rng(1)
    points = stratified_box_samples(box, 0.25, rng, max_points=10**6)
    shape = (8, 4, 2)
    assert len(points) == np.prod(shape)
    cells = np.floor(points / 0.25).astype(int)
    assert len({tuple(c) for c in cells}) == len(points)  # no cell twice
    assert np.all(points >= box[0]) and np.all(points <= box[1])
    # The memory cap coarsens the grid instead of exceeding it.
    capped = stratified_box_samples(box, 0.01, rng, max_points=500)
    assert 0 < len(capped) <= 500


def test_near_surface_samples_lie_at_the_requested_distance_on_both_sides():
    mesh = trimesh.creation.box(extents=(2, 2, 2))
    points = near_surface_samples(mesh, 2000, (0.01, 0.05), np.random.default_rng(2))
    assert len(points) == 4000
    inner, outer = points[:2000], points[2000:]
    # Outside a cube the distance is the norm of the excess over the faces: exactly the offset.
    outer_distance = np.linalg.norm(np.maximum(np.abs(outer) - 1, 0), axis=1)
    assert np.all((outer_distance >= 0.01 - 1e-9) & (outer_distance <= 0.05 + 1e-9))
    # Inside, the distance 1 - max|x| is at most the offset (less only near an edge).
    inner_distance = 1 - np.max(np.abs(inner), axis=1)
    assert np.all((inner_distance > 0) & (inner_distance <= 0.05 + 1e-9))
    assert np.mean(inner_distance >= 0.01 - 1e-9) > 0.95


def test_volume_samples_are_seeded_and_labelled():
    tree = Leaf(Box.from_bounds([-1, -1, -1], [1, 1, 1])) - Leaf(Ball((0, 0, 0), 0.5))
    mesh = trimesh.creation.box(extents=(2, 2, 2))

    def run(seed):
        return volume_samples(mesh, lambda p: inside(tree, p), margin=0.05, cell=0.05, surface_spacing=0.05,
                              jitter=(0.001, 0.01), max_points=10**6, seed=seed)

    a, b, c = run(4), run(4), run(5)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.points, c.points)
    np.testing.assert_array_equal(a.labels, inside(tree, a.points))
    np.testing.assert_allclose(a.bbox, sampling_box(mesh, 0.05))
    assert np.all(a.points >= a.bbox[0]) and np.all(a.points <= a.bbox[1])
    # Uniform samples estimate the volume fraction of the solid in the box.
    box_volume = np.prod(a.bbox[1] - a.bbox[0])
    expected = (8 - 4 / 3 * np.pi * 0.125) / box_volume
    assert abs(a.labels[a.uniform].mean() - expected) < 0.02
    assert (~a.uniform).sum() > 0


def test_impure_volume_fraction_counts_uniform_samples_of_impure_cits():
    # One plane splits the box; labels are a slab the plane does not describe.
    points = np.random.default_rng(6).uniform(-1, 1, (20000, 3))
    labels = points[:, 0] <= 0.5
    cits = cits_from_samples((Plane((1, 0, 0), 0.0),), points, labels)
    uniform = np.ones(len(points), bool)
    fraction = impure_volume_fraction(cits, uniform)
    # The x > 0 half holds the impure CIT.
    assert abs(fraction - 0.5) < 0.02
    assert impure_volume_fraction(cits, uniform, threshold=0.6) == 0.0


def test_sign_keys_are_equal_exactly_for_equal_rows():
    from csgsynth.geometry.cit import sign_keys

    rng = np.random.default_rng(4)
    signs = rng.random((300, 11)) < 0.5
    signs[7] = signs[3]
    keys = sign_keys(signs)
    same = signs[:, None, :] == signs[None, :, :]
    assert np.array_equal(keys[:, None] == keys[None, :], same.all(axis=2))
    assert keys[7] == keys[3]
    assert len(set(sign_keys(np.zeros((4, 0), bool)).tolist())) == 1


def test_match_signs_finds_each_rows_table_row_or_minus_one():
    rng = np.random.default_rng(3)
    table = np.unique(rng.random((40, 11)) < 0.5, axis=0)[rng.permutation(np.arange(30))]
    rows = rng.integers(0, len(table), 200)
    signs = table[rows].copy()
    signs[::7] = ~signs[::7]  # mostly rows no table row has
    got = match_signs(table, signs)
    for row, index in zip(signs, got):
        hits = np.flatnonzero((table == row).all(axis=1))
        assert index == (hits[0] if len(hits) else -1)
    assert (got[1::7] == rows[1::7]).all()
    assert (match_signs(table[:0], signs) == -1).all()


def test_unseen_cell_samples_find_a_thin_cell_the_first_samples_missed():
    """A slab 10^-3 thick between two planes: a coarse sampling that misses it has no CIT
    for it; the refinement rounds return points in it (and only in cells not seen)."""
    from csgsynth.geometry.cit import sign_keys, unseen_cell_samples

    surfaces = [Plane((1.0, 0.0, 0.0), 0.5), Plane((-1.0, 0.0, 0.0), -0.501), Plane((0.0, 1.0, 0.0), 0.5)]
    bbox = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    coarse = np.random.default_rng(0).uniform(0.0, 1.0, (2000, 3))
    coarse = coarse[(coarse[:, 0] < 0.5) | (coarse[:, 0] > 0.501)]
    signs = sign_matrix(surfaces, coarse)
    points, new_signs = unseen_cell_samples(surfaces, signs, bbox, count=20_000, rounds=4, min_share=1e-4, seed=3)
    assert len(points) > 0
    assert np.all((points[:, 0] > 0.5) & (points[:, 0] <= 0.501))  # only the slab was unseen
    assert np.array_equal(new_signs, sign_matrix(surfaces, points))
    assert not np.isin(sign_keys(new_signs), sign_keys(signs)).any()
    # Both halves of the slab (y below and above 0.5) are found.
    assert len(np.unique(sign_keys(new_signs))) == 2
    # Nothing is unseen once the slab is sampled: one round, nothing returned.
    again, _ = unseen_cell_samples(surfaces, np.concatenate([signs, new_signs]), bbox, count=20_000, rounds=4,
                                   min_share=1e-4, seed=4)
    assert len(again) == 0
    same = unseen_cell_samples(surfaces, signs, bbox, count=20_000, rounds=4, min_share=1e-4, seed=3)[0]
    assert np.array_equal(same, points)
