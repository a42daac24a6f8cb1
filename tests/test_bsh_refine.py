"""Grid refinement where no voxel centre sees part of the solid, and the sign-vector
fallback of point classification."""

import json

import numpy as np
import pytest

from csgsynth.bsh.arrangement import build_arrangement, grid_for_box
from csgsynth.bsh.format import Bsh
from csgsynth.bsh.generate import MAX_LOST_FRACTION, bsh_from_tree
from csgsynth.bsh.refine import _split_knots, probe_size
from csgsynth.bsh.solid import classify_points, extract_bsh
from csgsynth.csg.evaluate import bounds, inside
from csgsynth.csg.solids import Box
from csgsynth.csg.surfaces import Cylinder, Sphere
from csgsynth.csg.tree import Difference, Leaf, Union
from csgsynth.errors import InputError


def _iou(tree, solid, n=60000, seed=0):
    box = bounds(tree)
    pts = np.random.default_rng(seed).uniform(box[0], box[1], size=(n, 3))
    a, b = inside(tree, pts), solid.inside(pts)
    return np.count_nonzero(a & b) / np.count_nonzero(a | b)


def _clipped_box(depth=0.2, radius=5.0):
    # A 1 x 1 x 2 box whose vertical edge x = y = 1 a large z-cylinder clips, `depth`
    # deep along the diagonal: at resolution 8 the voxels are 1/3 wide, the corner
    # voxel's centre lies 0.236 from the edge, outside the cut, and no voxel centre is
    # in it (the plane knots put voxel edges on the box's faces).
    offset = (radius - depth) / np.sqrt(2)
    box = Leaf(Box.from_bounds((0, 0, 0), (1, 1, 2)))
    return Difference(box, Leaf(Cylinder((1 + offset, 1 + offset, 0), (0, 0, 1), radius)))


def _round_trip(tree, **kw):
    gen = bsh_from_tree(tree, **kw)
    return gen, extract_bsh(Bsh.from_json(json.loads(gen.bsh.dumps())))


def test_refinement_recovers_a_cut_no_voxel_centre_sees():
    tree = _clipped_box()
    plain, plain_solid = _round_trip(tree, resolution=8, max_lost_fraction=None)
    assert plain.refinements == 0 and plain.lost_fraction is None
    assert _iou(tree, plain_solid) < 0.98  # the cut is 4% of the box's cross-section
    gen, solid = _round_trip(tree, resolution=8)
    assert gen.refinements >= 1
    assert gen.lost_fraction <= MAX_LOST_FRACTION
    assert _iou(tree, solid) >= 0.99
    # the resolution stays; the knots in the file rebuild the refined grid exactly
    assert gen.bsh.resolution == 8
    assert len(sum(gen.bsh.knots, ())) > len(sum(plain.bsh.knots, ()))
    refined, read = gen.solid.arrangement.grid, solid.arrangement.grid
    assert all(np.array_equal(a, b) for a, b in zip(refined.edges, read.edges))
    # a voxel centre now lies in the cut
    cut = ~inside(tree, refined.centers()) & (refined.centers()[:, :2] <= 1).all(axis=1)
    cut &= (refined.centers()[:, 2] >= 0) & (refined.centers()[:, 2] <= 2)
    assert cut.any()


def test_no_refinement_leaves_the_bsh_unchanged():
    box = Leaf(Box.cube((4, 4, 2)))
    tree = Union(Difference(box, Leaf(Cylinder((0, 0, 0), (0, 0, 1), 0.8))), Leaf(Sphere((2, 2, 1), 0.9)))
    gen = bsh_from_tree(tree, resolution=32)
    assert gen.refinements == 0 and gen.lost_fraction <= MAX_LOST_FRACTION
    assert gen.bsh.dumps() == bsh_from_tree(tree, resolution=32, max_lost_fraction=None).bsh.dumps()


def test_refinement_is_deterministic():
    tree = _clipped_box(depth=0.22)
    assert bsh_from_tree(tree, resolution=8).bsh.dumps() == bsh_from_tree(tree, resolution=8).bsh.dumps()


def test_max_lost_fraction_is_checked():
    with pytest.raises(InputError, match="max_lost_fraction"):
        bsh_from_tree(_clipped_box(), resolution=8, max_lost_fraction=-0.1)


@pytest.mark.parametrize(
    "x, lo, hi, centred",
    [
        (0.85, 0.0, 1.0, True),  # near hi: mirror hi about x
        (0.15, 0.0, 1.0, True),  # near lo: mirror lo
        (0.5, 0.0, 1.0, True),  # middle: two knots around x
        (0.97, 0.0, 1.0, False),  # closer than gap / 2 to hi: the thinnest part allowed
    ],
)
def test_split_knots_centre_a_part_on_the_point(x, lo, hi, centred):
    gap = 0.25
    knots = _split_knots(x, lo, hi, gap)
    edges = np.array([lo, *sorted(knots), hi])
    parts = np.diff(edges)
    assert knots and np.all(parts >= gap - 1e-12)
    mids = (edges[1:] + edges[:-1]) / 2
    nearest = float(np.min(np.abs(mids - x)))
    if centred:
        assert nearest == pytest.approx(0.0, abs=1e-12)
    else:
        assert nearest == pytest.approx(abs(x - (hi - gap / 2)))


def test_split_knots_leave_a_thin_interval_alone():
    assert _split_knots(0.1, 0.0, 0.4, 0.25) == []


def test_probe_size_targets_points_inside_the_solid():
    assert probe_size(1.0) == 4096  # at least LOST_MIN_POINTS
    assert probe_size(0.1) == 20480
    assert probe_size(1e-6) == 1 << 15  # at most LOST_MAX_POINTS


def test_classification_falls_back_to_the_cells_with_the_sign_vector():
    # A shell thinner than a voxel between two circles (2D): where no voxel centre
    # near a point falls in the shell, the shell's cells elsewhere give the label.
    grid = grid_for_box([[-1.5, -1.5, 0], [1.5, 1.5, 0]], resolution=24, dims=2)
    width = 0.3 * grid.spacing
    inner = Cylinder((0, 0, 0), (0, 0, 1), 1.0)
    outer = Cylinder((0, 0, 0), (0, 0, 1), 1.0 + width)
    arr = build_arrangement([inner, outer], grid)
    shell = ~arr.cell_signs[:, 0] & arr.cell_signs[:, 1]
    assert shell.any()
    t = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    r = 1.0 + width / 2
    pts = np.stack([r * np.cos(t), r * np.sin(t), np.zeros_like(t)], axis=1)
    assert classify_points(arr, shell, pts).all()
    # some of those points have no shell cell in the voxels around them
    voxel = grid.voxel_of(pts)
    ijk = grid.ijk(voxel)
    near_shell = np.zeros(len(pts), dtype=bool)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            q = ijk + np.array([dx, dy, 0])
            near_shell |= shell[arr.voxel_cell[np.ravel_multi_index(tuple(q.T), grid.shape)]]
    assert not near_shell.all()
