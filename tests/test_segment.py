"""HAC segmentation of positive CITs: a partition of P+, capped, deterministic, local."""

from __future__ import annotations

import numpy as np
import pytest

from csgsynth.csg import Box, Leaf, inside, surfaces
from csgsynth.errors import InputError
from csgsynth.geometry.cit import cits_from_samples
from csgsynth.geometry.segment import segment_positive_cits


@pytest.fixture(scope="module")
def two_blocks():
    """Two grids of blocks far apart: each grid cut into many CITs by its own planes."""
    left = Leaf(Box.from_bounds([-5, -1, -1], [-3, 1, 1]))
    right = Leaf(Box.from_bounds([3, -1, -1], [5, 1, 1]))
    cuts = [Leaf(Box.from_bounds([x, -2, -2], [x + 0.1, 2, 2])) for x in (-4.5, -4.0, -3.5, 3.5, 4.0, 4.5)]
    tree = (left | right)
    extra = [s for c in cuts for s in surfaces(c)]
    surf = tuple(dict.fromkeys(list(surfaces(tree)) + extra))
    points = np.random.default_rng(0).uniform(-6, 6, (60000, 3))
    cits = cits_from_samples(surf, points, inside(tree, points))
    return cits


def test_segments_partition_the_positives_within_the_cap(two_blocks):
    cits = two_blocks
    segments = segment_positive_cits((cits.points, cits.signs, cits.labels), max_size=4)
    assert np.all(segments[~cits.labels] == -1)
    assert np.all(segments[cits.labels] >= 0)
    ids, sizes = np.unique(segments[cits.labels], return_counts=True)
    np.testing.assert_array_equal(ids, np.arange(len(ids)))
    assert sizes.max() <= 4
    assert len(ids) >= int(np.ceil(cits.labels.sum() / 4))


@pytest.mark.parametrize("distance", ["hamming", "euclidean"])
def test_segments_do_not_mix_far_apart_parts(two_blocks, distance):
    cits = two_blocks
    positive = cits.labels
    per_block = int(np.count_nonzero(positive & (cits.points[:, 0] < 0)))
    assert per_block == int(np.count_nonzero(positive & (cits.points[:, 0] > 0)))
    segments = segment_positive_cits((cits.points, cits.signs, cits.labels), max_size=per_block, distance=distance)
    for seg in np.unique(segments[positive]):
        xs = cits.points[segments == seg, 0]
        assert np.all(xs < 0) or np.all(xs > 0)


def test_segmentation_is_deterministic(two_blocks):
    cits = two_blocks
    a = segment_positive_cits((cits.points, cits.signs, cits.labels), max_size=3, seed=0)
    b = segment_positive_cits((cits.points, cits.signs, cits.labels), max_size=3, seed=7)
    np.testing.assert_array_equal(a, b)


def test_bad_arguments_are_refused(two_blocks):
    cits = two_blocks
    with pytest.raises(InputError):
        segment_positive_cits((cits.points, cits.signs, cits.labels), max_size=0)
    with pytest.raises(InputError):
        segment_positive_cits((cits.points, cits.signs, cits.labels), distance="cosine")
