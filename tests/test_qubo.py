"""The set-cover QUBO: ground states are minimum covers, and the penalty rule holds."""

from __future__ import annotations

import itertools

import dimod
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from csgsynth.encodings.qubo import penalty_weight, set_cover_bqm
from csgsynth.synth.minimizers import Deadline
from csgsynth.synth.minimizers.setcover_qubo import anneal_cover


def _min_cover_weight(cover: np.ndarray, weights: np.ndarray) -> float:
    best = np.inf
    for pick in itertools.product((0, 1), repeat=len(weights)):
        chosen = np.array(pick, bool)
        if cover[chosen].any(axis=0).all():
            best = min(best, float(weights[chosen].sum()))
    return best


@st.composite
def instances(draw, max_sets=4, max_elements=3):
    r = draw(st.integers(1, max_sets))
    p = draw(st.integers(1, max_elements))
    cover = np.array(draw(st.lists(st.lists(st.booleans(), min_size=p, max_size=p), min_size=r, max_size=r)), bool)
    cover[draw(st.integers(0, r - 1))] = True  # one set covers everything: always feasible
    weights = np.array(draw(st.lists(st.integers(1, 6), min_size=r, max_size=r)), float)
    return cover, weights


def test_ground_state_is_minimum_cover():
    rng = np.random.default_rng(4)
    for _ in range(6):
        r, p = 4, 3
        cover = rng.random((r, p)) < 0.5
        cover[rng.integers(r)] = True
        weights = rng.integers(1, 5, r).astype(float)
        qubo = set_cover_bqm(cover, weights)
        ground = dimod.ExactSolver().sample(qubo.bqm).first
        chosen = qubo.decode(ground.sample)
        assert cover[chosen].any(axis=0).all()
        assert np.isclose(weights[chosen].sum(), _min_cover_weight(cover, weights))
        assert np.isclose(ground.energy, _min_cover_weight(cover, weights))


@given(instances())
def test_penalty_rule(instance):
    cover, weights = instance
    qubo = set_cover_bqm(cover, weights)
    assert qubo.penalty == penalty_weight(weights)
    samples = dimod.ExactSolver().sample(qubo.bqm)
    optimum = _min_cover_weight(cover, weights)
    rows = list(samples.data(["sample", "energy"]))
    energies = np.array([e for _, e in rows])
    feasible = np.array([
        cover[qubo.decode(s)].any(axis=0).all() and np.isclose(e, weights[qubo.decode(s)].sum()) for s, e in rows
    ])
    # Every state that is not a consistent cover lies strictly above the optimum.
    assert energies[~feasible].min(initial=np.inf) > optimum + 1e-9
    assert np.isclose(energies.min(), optimum)


def test_too_small_penalty_breaks_the_rule():
    # One element, one set of weight 5: with A below the weight, leaving it uncovered is cheaper.
    cover = np.array([[True]])
    qubo = set_cover_bqm(cover, np.array([5.0]), penalty=2.0)
    ground = dimod.ExactSolver().sample(qubo.bqm).first
    assert len(qubo.decode(ground.sample)) == 0


def test_annealing_returns_a_cover():
    rng = np.random.default_rng(9)
    cover = rng.random((12, 10)) < 0.3
    cover[:, ~cover.any(axis=0)] = True
    weights = rng.integers(1, 6, 12)
    chosen, timed_out, info = anneal_cover(cover, weights, seed=1, num_reads=8, num_sweeps=200, deadline=Deadline(None))
    assert cover[chosen].any(axis=0).all()
    assert weights[chosen].sum() >= _min_cover_weight(cover, weights.astype(float))
