"""Boundary extraction on the paper's illustrative cases, made in 2D (lines and circles)."""

import numpy as np
import pytest

from csgsynth.bsh.extract import extract
from csgsynth.bsh.format import Bsh, Sample
from csgsynth.bsh.solid import extract_bsh, sampled_graph
from bsh_cases import ISLAND_BOX, island_bsh
from csgsynth.csg.surfaces import Cylinder, Plane


def _points(box, n=60000, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(np.asarray(box[0]), np.asarray(box[1]), size=(n, 3))
    pts[:, 2] = 0.0
    return pts


def _iou(a, b):
    return np.count_nonzero(a & b) / max(np.count_nonzero(a | b), 1)


def _disc(center, r):
    return Cylinder((center[0], center[1], 0.0), (0, 0, 1), r)


BOX2 = [[-1.6, -1.2, 0.0], [1.6, 1.2, 0.0]]


@pytest.mark.parametrize(
    "sample_b, expected",
    [
        (Sample((0.4 + 1.0, 0.0, 0.0), 1, 1), "union"),  # B's far side, solid inside B
        (Sample((0.4 - 1.0, 0.0, 0.0), 1, -1), "difference"),  # B's arc inside A, solid outside B
    ],
)
def test_orientation_sample_chooses_between_union_and_difference(sample_b, expected):
    # Figure 2: two discs A, B; the orientation of B's sample decides A u B or A - B.
    a, b = _disc((-0.4, 0.0), 1.0), _disc((0.4, 0.0), 1.0)
    bsh = Bsh([a, b], [Sample((-1.4, 0.0, 0.0), 0, 1), sample_b], bbox=BOX2, resolution=64, dims=2)
    solid = extract_bsh(bsh)
    pts = _points(BOX2)
    in_a, in_b = a.inside(pts), b.inside(pts)
    truth = in_a | in_b if expected == "union" else in_a & ~in_b
    assert solid.extraction.missing == 0 and solid.extraction.sample_connected
    assert _iou(solid.inside(pts), truth) > 0.98


def test_island_is_removed_by_beam_search():
    # Two unit squares side by side share their top and bottom lines; only the left
    # square's top and bottom carry samples. The plain graph cut keeps both squares, so
    # the right square's top and bottom are sample-free components (islands); the beam
    # search removes them and the right square (its two side samples are then missed).
    bsh, box = island_bsh(), ISLAND_BOX
    sg = sampled_graph(bsh)
    cut = extract(sg.graph, sg.sample_patch, sg.sample_halfspace, max_steps=0)
    searched = extract(sg.graph, sg.sample_patch, sg.sample_halfspace)
    pts = _points(box)
    left = (pts[:, 0] >= 0) & (pts[:, 0] <= 1) & (pts[:, 1] >= 0) & (pts[:, 1] <= 1)
    right = (pts[:, 0] >= 2) & (pts[:, 0] <= 3) & (pts[:, 1] >= 0) & (pts[:, 1] <= 1)
    from csgsynth.bsh.solid import BshSolid

    assert cut.missing == 0 and not cut.sample_connected
    assert _iou(BshSolid(sg.graph, cut.labels).inside(pts), left | right) > 0.99
    assert searched.sample_connected and searched.missing == 2 and searched.steps >= 1
    assert _iou(BshSolid(sg.graph, searched.labels).inside(pts), left) > 0.99


def _fillet(r):
    lines = [Plane((0, -1, 0), 0), Plane((-1, 0, 0), 0), Plane((1, 0, 0), 2), Plane((0, 1, 0), 2)]
    angle = np.deg2rad(225)
    samples = [Sample((1.5, 0, 0), 0, 1), Sample((0, 1.5, 0), 1, 1), Sample((2, 1, 0), 2, 1), Sample((1, 2, 0), 3, 1)]
    samples.append(Sample((1 + r * np.cos(angle), 1 + r * np.sin(angle), 0), 4, 1))
    box = [[-0.2, -0.2, 0], [2.2, 2.2, 0]]
    bsh = Bsh(lines + [_disc((1, 1), r)], samples, bbox=box, resolution=64, dims=2)
    pts = _points(box)
    square = (pts[:, 0] >= 0) & (pts[:, 0] <= 2) & (pts[:, 1] >= 0) & (pts[:, 1] <= 2)
    corner = (pts[:, 0] < 1) & (pts[:, 1] < 1) & (np.hypot(pts[:, 0] - 1, pts[:, 1] - 1) > r)
    return extract_bsh(bsh), pts, square, square & ~corner


def test_rounded_corner_whose_arc_crosses_the_lines():
    solid, pts, _, fillet = _fillet(1.03)
    assert solid.extraction.missing == 0
    assert _iou(solid.inside(pts), fillet) > 0.99


def test_tangential_contact_limitation():
    # Known limitation (paper, Figure 21 and Section 8): an arc that meets the lines
    # almost tangentially, here missing them by 3% of its radius, never intersects them
    # in the arrangement, so the rounded corner cannot be formed: the arc's sample is
    # missed and the corner comes out square.
    solid, pts, square, fillet = _fillet(0.97)
    assert solid.extraction.missing == 1
    assert _iou(solid.inside(pts), square) > 0.99
    assert _iou(solid.inside(pts), fillet) < 0.97


def test_beam_width_two_also_finds_a_sample_connected_boundary():
    a, b = _disc((-0.4, 0.0), 1.0), _disc((0.4, 0.0), 1.0)
    bsh = Bsh([a, b], [Sample((-1.4, 0.0, 0.0), 0, 1), Sample((1.4, 0, 0), 1, 1)], bbox=BOX2, resolution=48, dims=2)
    assert extract_bsh(bsh, beam_width=2).extraction.sample_connected
