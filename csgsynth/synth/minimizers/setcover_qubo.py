"""The prime-implicant set cover as a QUBO, solved by simulated annealing.

The chart is first reduced (essential primes and dominance, which keep an optimum),
then the cyclic core is encoded with :func:`csgsynth.encodings.qubo.set_cover_bqm`
(Lucas' formulation, penalty ``A > B * max weight``) and sampled with
dwave-samplers' ``SimulatedAnnealingSampler`` (``dwave-neal`` is a deprecated
re-export of it). Every read is decoded and *repaired*: uncovered minterms get the
greedy cheapest set, then redundant sets are dropped, so every read is a valid cover;
the cheapest one wins. Reads run in batches so the time limit is checked between them.
"""

from __future__ import annotations

import math

import numpy as np

from ...encodings.qubo import set_cover_bqm
from ...problem import Problem
from . import Capabilities, register
from .cover import ReducedCover, cover_cost, greedy_cover, minimize_by_cover, prune_cover, reduce_cover, repair_cover


def anneal_cover(cover, weights, *, seed: int, num_reads: int, num_sweeps: int, deadline, batch: int = 16, reduce: bool = True):
    """Best repaired cover over simulated-annealing reads of the set-cover QUBO.

    ``reduce=False`` anneals the whole chart (no essential/dominance reduction), which
    is how the benchmark measures the annealer itself.

    Returns
    -------
    chosen : (s,) int
    timed_out : bool
    info : dict
        ``reads``, ``feasible_reads`` (raw samples that were covers with consistent
        counts, i.e. zero penalty), ``best_raw_feasible_cost`` (the cheapest of those,
        before repair), ``qubo_variables``, ``best_energy``.
    """
    from dwave.samplers import SimulatedAnnealingSampler

    if reduce:
        reduced = reduce_cover(cover, weights)
    else:
        reduced = ReducedCover(np.zeros(0, int), np.arange(cover.shape[0]), np.arange(cover.shape[1]))
    forced = [int(i) for i in reduced.forced]
    info = {"reads": 0, "feasible_reads": 0, "qubo_variables": 0, "best_energy": None, "best_raw_feasible_cost": None}
    if len(reduced.elements) == 0:
        return prune_cover(cover, weights, forced), False, info
    sub = cover[np.ix_(reduced.sets, reduced.elements)]
    w = np.asarray(weights)[reduced.sets].astype(float)
    unit = math.gcd(*[int(v) for v in w]) or 1
    qubo = set_cover_bqm(sub, w / unit)
    info["qubo_variables"] = len(qubo.bqm.variables)
    sampler = SimulatedAnnealingSampler()
    rng = np.random.default_rng(seed)
    best = greedy_cover(sub, w)
    best_cost = cover_cost(w, best)
    timed_out = False
    done = 0
    while done < num_reads:
        if deadline.expired():
            timed_out = True
            break
        reads = min(batch, num_reads - done)
        samples = sampler.sample(qubo.bqm, num_reads=reads, num_sweeps=num_sweeps, seed=int(rng.integers(2**31)))
        for sample, energy in samples.data(["sample", "energy"]):
            picked = qubo.decode(sample)
            feasible = abs(energy - cover_cost(w / unit, picked)) < 1e-6 and cover_cost(w, picked) > 0
            feasible = feasible and sub[picked].any(axis=0).all()
            info["feasible_reads"] += int(feasible)
            if feasible:
                raw = cover_cost(w, picked) + cover_cost(weights, forced)
                if info["best_raw_feasible_cost"] is None or raw < info["best_raw_feasible_cost"]:
                    info["best_raw_feasible_cost"] = raw
            if info["best_energy"] is None or energy < info["best_energy"]:
                info["best_energy"] = float(energy)
            repaired = repair_cover(sub, w, picked)
            cost = cover_cost(w, repaired)
            if cost < best_cost:
                best, best_cost = repaired, cost
        done += reads
    info["reads"] = done
    chosen = prune_cover(cover, weights, forced + [int(reduced.sets[i]) for i in best])
    return chosen, timed_out, info


class SetCoverQuboMinimizer:
    """Set cover by simulated annealing; ``num_reads`` and ``num_sweeps`` are settable."""

    name = "setcover-qubo"
    capabilities = Capabilities(exact=False, time_limit=True, weights=True, requires=("dimod", "dwave.samplers"))

    def __init__(self, num_reads: int = 64, num_sweeps: int = 1000):
        self.num_reads = int(num_reads)
        self.num_sweeps = int(num_sweeps)

    def minimize(self, problem: Problem, *, seed: int = 0, time_limit: float | None = None):
        def solve(chart, deadline, seed):
            chosen, timed_out, info = anneal_cover(
                chart.cover, chart.weights, seed=seed, num_reads=self.num_reads, num_sweeps=self.num_sweeps, deadline=deadline
            )
            return chosen, False, timed_out, {"annealing": info, "num_reads": self.num_reads, "num_sweeps": self.num_sweeps}

        return minimize_by_cover(problem, solve, seed=seed, time_limit=time_limit)


register(SetCoverQuboMinimizer())

__all__ = ["SetCoverQuboMinimizer", "anneal_cover"]
