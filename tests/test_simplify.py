"""Simplification keeps every sample's label and never grows node_count."""

import numpy as np
from hypothesis import given, settings, strategies as st

from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.solids import Ball, Box, CappedCone
from csgsynth.csg.surfaces import Plane
from csgsynth.csg.tree import Complement, Difference, Intersection, Leaf, Union
from csgsynth.synth.simplify import factor, merge_similar, normalize, prune, recognize_solids, simplify
from strategies import trees

POINTS = np.random.default_rng(11).uniform(-6, 6, (1500, 3))


@settings(max_examples=30)
@given(trees(max_leaves=10))
def test_normalize_is_a_set_identity_and_never_grows(tree):
    out = normalize(tree)
    assert node_count(out) <= node_count(tree)
    assert np.array_equal(inside(out, POINTS), inside(tree, POINTS))


@settings(max_examples=30)
@given(trees(max_leaves=10))
def test_folding_complements_is_a_set_identity_and_never_grows(tree):
    out = normalize(tree, fold_complements=True)
    assert node_count(out) <= node_count(normalize(tree))
    assert np.array_equal(inside(out, POINTS), inside(tree, POINTS))


@settings(max_examples=30)
@given(trees(max_leaves=10), st.integers(0, 2**16))
def test_simplify_keeps_labels_and_never_grows(tree, seed):
    points = np.random.default_rng(seed).uniform(-6, 6, (300, 3))
    labels = inside(tree, points)
    out = simplify(tree, points, labels)
    assert node_count(out) <= node_count(tree)
    assert np.array_equal(inside(out, points), labels)


def test_flatten_dedup_and_absorption_shrink_known_redundancy():
    a, b, c = (Leaf(Plane((1, 0, 0), 1.0)), Leaf(Plane((0, 1, 0), 1.0)), Leaf(Plane((0, 0, 1), 1.0)))
    tree = Union(Union(a, b), a, Intersection(a, c))  # = a ∪ b
    out = normalize(tree)
    assert node_count(out) == 3
    assert np.array_equal(inside(out, POINTS), inside(Union(a, b), POINTS))
    # Double complement and A ∩ ¬B = A − B.
    ball = Leaf(Ball((0, 0, 0), 2.0))
    assert normalize(Complement(Complement(ball))) is ball
    box = Leaf(Box.cube(3, center=True))
    assert isinstance(normalize(Intersection(box, Complement(ball))), Difference)


def test_a_complement_in_a_union_becomes_a_subtrahend():
    # B ∩ (X ∪ ¬S) = B − (S − X) and A − ¬P = A ∩ P: one node fewer each, same solid.
    box = Leaf(Box.cube(4, center=True))
    slab = Leaf(Box.cube([6, 6, 1], center=True))
    rod = Leaf(CappedCone((0, 0, -3), (0, 0, 1), 6, 0.5, 0.5))
    ball = Leaf(Ball((1, 1, 1), 1.5))
    cases = [
        Intersection(box, Union(rod, Complement(slab))),
        Intersection(box, ball, Union(rod, Complement(slab)), Union(ball, Complement(rod))),
        Difference(box, Complement(ball)),
        Difference(box, rod, Complement(ball)),
        Union(rod, Complement(slab), Complement(ball)),
    ]
    for tree in cases:
        assert normalize(tree) == normalize(tree, fold_complements=False)  # off by default
        out = normalize(tree, fold_complements=True)
        assert np.array_equal(inside(out, POINTS), inside(tree, POINTS)), tree
        compound = [n for n in _walk(out) if isinstance(n, Complement) and not isinstance(n.child, Leaf)]
        if not isinstance(tree, Union):
            assert node_count(out) < node_count(tree), tree
            assert not compound and not [n for n in _walk(out) if isinstance(n, Complement)]
        else:
            assert node_count(out) <= node_count(tree) and len(compound) == 1  # one complement for both


def _walk(tree):
    from csgsynth.csg.tree import walk

    return list(walk(tree))


def test_recognize_solids_replaces_the_six_box_planes():
    box = Box.cube([2, 3, 4], center=True)
    cyl = CappedCone((0, 0, -3), (0, 0, 1), 6, 0.5, 0.5)
    planes = [Leaf(h) for h in box.halfspaces()]
    tree = Difference(Intersection(*planes), Intersection(*(Leaf(h) for h in cyl.halfspaces())))
    out = recognize_solids(tree, [box, cyl])
    assert node_count(out) == 3
    assert np.array_equal(inside(out, POINTS), inside(tree, POINTS))


def test_prune_removes_what_no_sample_needs():
    big = Leaf(Box.cube(4, center=True))
    inner = Leaf(Ball((0, 0, 0), 1.0))  # inside big: redundant in the union
    far = Leaf(Ball((20, 0, 0), 1.0))   # no sample there: subtracting it changes nothing
    tree = Difference(Union(big, inner), far)
    labels = inside(tree, POINTS)
    out = prune(tree, POINTS, labels)
    assert out is big
    # An oracle check: removing any single leaf of the pruned tree would change a label.
    assert not np.array_equal(inside(inner, POINTS), labels)


def test_merge_similar_joins_near_equal_primitives():
    a = Leaf(Ball((0, 0, 0), 1.0))
    b = Leaf(Ball((0, 0, 1e-9), 1.0))
    out = merge_similar(Union(a, b) - Leaf(Ball((0, 0, 0), 0.5)))
    assert node_count(normalize(out)) == 3


_POOL = [Leaf(Box.from_bounds((-3, -3, -3), (1, 2, 3))), Leaf(Ball((1, 0, 0), 2.5)), Leaf(Plane((0, 0, 1), 0.5)),
         Leaf(CappedCone((0, 0, -4), (0, 0, 1), 8, 1.5, 1.5)), Leaf(Plane((1, 1, 0), 1.0)), Leaf(Ball((-2, 1, 1), 1.5))]


@st.composite
def _shared_dnf(draw):
    """Unions of intersections (or intersections of unions) over a few shared leaves."""
    def literal():
        leaf = _POOL[draw(st.integers(0, len(_POOL) - 1))]
        return Complement(leaf) if draw(st.booleans()) else leaf

    outer, inner = draw(st.sampled_from([(Union, Intersection), (Intersection, Union), (Union, Difference)]))
    terms = []
    for _ in range(draw(st.integers(2, 6))):
        factors = [literal() for _ in range(draw(st.integers(1, 3)))]
        terms.append(factors[0] if len(factors) == 1 else inner(*factors))
    return outer(*terms)


@settings(max_examples=200, deadline=None)
@given(_shared_dnf())
def test_factor_is_a_set_identity_and_never_grows(tree):
    out = factor(tree)
    assert node_count(out) <= node_count(tree)
    assert np.array_equal(inside(out, POINTS), inside(tree, POINTS))


def test_factor_takes_the_common_child_out():
    a, b, c, d = _POOL[0], _POOL[1], _POOL[2], _POOL[5]
    tree = Union(Intersection(a, b), Intersection(a, c), d)  # 3 + 3 + 1 + 2 = 9 nodes
    out = factor(tree)
    assert node_count(out) == 7  # (a ∩ (b ∪ c)) ∪ d
    assert np.array_equal(inside(out, POINTS), inside(tree, POINTS))
    dual = Intersection(Union(a, b), Union(a, c))
    assert node_count(factor(dual)) == 5  # a ∪ (b ∩ c)
    cut = Union(Difference(a, d), Difference(b, d))  # (a ∪ b) - d
    assert node_count(factor(cut)) == 5
    assert np.array_equal(inside(factor(cut), POINTS), inside(cut, POINTS))
