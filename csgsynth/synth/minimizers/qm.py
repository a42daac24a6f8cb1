"""Quine–McCluskey: all prime implicants, then a minimum cover (Petrick's problem).

The prime implicants come from :func:`~.implicants.prime_implicants` (every cube that
contains a positive CIT and no negative one, unsampled sign vectors being don't-cares).
The prime chart is reduced (essential primes, row and column dominance) and its cyclic
core solved by depth-first branch and bound, which is Petrick's method without
multiplying out the product of sums. Within the time limit it is exact.
"""

from __future__ import annotations

import numpy as np

from ...problem import Problem
from . import Capabilities, register
from .cover import cover_cost, greedy_cover, minimize_by_cover, prune_cover, reduce_cover


def branch_and_bound(cover: np.ndarray, weights: np.ndarray, deadline) -> tuple[np.ndarray, bool]:
    """Minimum-weight cover by depth-first branch and bound.

    Branches on the uncovered element with the fewest sets, cheapest set first; the
    bound adds, to the cost so far, the largest over uncovered elements of the
    cheapest set containing it.

    Returns
    -------
    chosen : (s,) int
    proven : bool
        The search finished before the deadline.
    """
    reduced = reduce_cover(cover, weights)
    forced = [int(i) for i in reduced.forced]
    if len(reduced.elements) == 0:
        return prune_cover(cover, weights, forced), True
    sub = cover[np.ix_(reduced.sets, reduced.elements)]
    w = np.asarray(weights)[reduced.sets].astype(float)
    best = list(greedy_cover(sub, w))
    best_cost = [float(w[best].sum())]
    sets_of = [np.flatnonzero(sub[:, j]) for j in range(sub.shape[1])]
    cheapest = np.array([w[s].min() for s in sets_of])
    finished = [True]
    steps = [0]

    def search(uncovered: np.ndarray, chosen: list[int], cost: float) -> None:
        steps[0] += 1
        if steps[0] % 256 == 0 and deadline.expired():
            finished[0] = False
        if not finished[0]:
            return
        if not uncovered.any():
            if cost < best_cost[0]:
                best_cost[0], best[:] = cost, list(chosen)
            return
        open_elements = np.flatnonzero(uncovered)
        if cost + cheapest[open_elements].max() >= best_cost[0]:
            return
        counts = np.array([len(sets_of[j]) for j in open_elements])
        element = open_elements[int(np.argmin(counts))]
        for i in sorted(sets_of[element], key=lambda k: w[k]):
            chosen.append(int(i))
            search(uncovered & ~sub[i], chosen, cost + w[i])
            chosen.pop()

    search(np.ones(sub.shape[1], dtype=bool), [], 0.0)
    chosen = forced + [int(reduced.sets[i]) for i in best]
    return prune_cover(cover, weights, chosen), finished[0]


class QuineMcCluskey:
    name = "qm"
    capabilities = Capabilities(exact=True, time_limit=True, weights=True)

    def minimize(self, problem: Problem, *, seed: int = 0, time_limit: float | None = None):
        def solve(chart, deadline, seed):
            chosen, proven = branch_and_bound(chart.cover, chart.weights, deadline)
            return chosen, proven, not proven, {"cost": cover_cost(chart.weights, chosen)}

        return minimize_by_cover(problem, solve, seed=seed, time_limit=time_limit)


register(QuineMcCluskey())

__all__ = ["QuineMcCluskey", "branch_and_bound"]
