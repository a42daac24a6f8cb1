"""Inflation keeps the solid exactly, grows the tree, and is reproducible."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csgsynth.csg.evaluate import inside, node_count, primitives
from csgsynth.csg.solids import Ball, Box, CappedCone
from csgsynth.csg.tree import Difference, Leaf, Union
from csgsynth.errors import InputError
from csgsynth.synth.inflate import DATA_SET_1, DATA_SET_2, InflationSettings, inflate, node_creature
from csgsynth.synth.minimizers.ga import Scorer, creature_tree

from strategies import trees

BASE = Leaf(Box.from_bounds([0, 0, 0], [4, 4, 1]))
POST = Leaf(Box.from_bounds([1, 1, 0], [3, 3, 3]))
KNOB = Leaf(Ball((2.0, 2.0, 3.0), 1.2))
HOLE = Leaf(CappedCone((2.0, 2.0, -1.0), (0.0, 0.0, 1.0), 5.0, 0.5, 0.5))
MODEL = Difference(Union(BASE, POST, KNOB), HOLE)
POINTS = np.random.default_rng(0).uniform(-1.0, 5.0, (20000, 3))


@pytest.mark.parametrize("settings_", [DATA_SET_1, DATA_SET_2], ids=["ds1", "ds2"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_inflation_preserves_labels(settings_, seed):
    result = inflate(MODEL, settings_, seed=seed)
    assert np.array_equal(inside(result.tree, POINTS), inside(MODEL, POINTS))
    assert result.nodes == node_count(result.tree) > result.original_nodes
    assert len(result.operations) == settings_.iterations


def test_inflation_is_seeded():
    a = inflate(MODEL, DATA_SET_1, seed=5)
    b = inflate(MODEL, DATA_SET_1, seed=5)
    assert a.tree is b.tree and a.operations == b.operations


def test_data_set_2_uses_only_gri():
    result = inflate(MODEL, DATA_SET_2, seed=3)
    assert set(result.operations) <= {"GRI", "-"}


def test_bad_settings():
    with pytest.raises(InputError):
        InflationSettings(weights=(0, 0, 0, 0, 0))


@settings(max_examples=25)
@given(trees(max_leaves=5, halfspaces=False, solids=True), st.integers(0, 2**16))
def test_inflation_property(tree, seed):
    points = np.random.default_rng(seed).uniform(-10, 10, (3000, 3))
    result = inflate(tree, InflationSettings(iterations=4), seed=seed)
    assert np.array_equal(inside(result.tree, points), inside(tree, points))


def test_node_creature_round_trip():
    atoms = primitives(MODEL)
    creature = node_creature(MODEL, {a: i for i, a in enumerate(atoms)})
    back = creature_tree(creature, atoms)
    assert np.array_equal(inside(back, POINTS), inside(MODEL, POINTS))
    scorer = Scorer(np.zeros((1, len(atoms)), bool), np.zeros(1, bool), np.ones(len(atoms), bool))
    assert scorer.evaluate(creature)[1] == node_count(back)
