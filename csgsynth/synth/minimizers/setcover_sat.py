"""Exact minimum-weight set cover of the positive minterms by prime implicants, with PySAT.

After the safe reductions (:func:`~.cover.reduce_cover`) the cover is solved by a
SAT-UNSAT linear search: a totalizer over the primes (each repeated by its weight)
bounds the cost, every model gives a cheaper cover, and the final UNSAT answer for
``cost <= best - 1`` is the optimality certificate. A timer interrupts the solver at
the time limit, which leaves the best cover found so far (at worst the greedy one).
"""

from __future__ import annotations

import math
import threading

import numpy as np

from ...problem import Problem
from . import Capabilities, register
from .cover import cover_cost, greedy_cover, minimize_by_cover, prune_cover, reduce_cover


def exact_cover(cover: np.ndarray, weights: np.ndarray, *, deadline=None):
    """Minimum-weight cover by linear SAT-UNSAT search.

    Parameters
    ----------
    cover : (r, p) bool
    weights : (r,) int
    deadline : Deadline, optional
        When to stop (each SAT call is interrupted at it).

    Returns
    -------
    chosen : (s,) int
    proven : bool
        The last call proved that no cheaper cover exists.
    info : dict
        ``certificate`` (cost, lower bound, SAT calls).
    """
    from pysat.card import ITotalizer
    from pysat.solvers import Solver

    reduced = reduce_cover(cover, weights)
    forced = list(reduced.forced)
    if len(reduced.elements) == 0:
        chosen = prune_cover(cover, weights, forced)
        cost = cover_cost(weights, chosen)
        return chosen, True, {"certificate": {"cost": cost, "lower_bound": cost, "sat_calls": 0, "reduced": "solved"}}
    sets = reduced.sets
    sub = cover[np.ix_(sets, reduced.elements)]
    w = np.asarray(weights)[sets].astype(int)
    unit = math.gcd(*w.tolist()) or 1
    units = w // unit
    best = greedy_cover(sub, w)
    best_units = int(units[best].sum())
    clauses = [[int(i) + 1 for i in np.flatnonzero(sub[:, j])] for j in range(sub.shape[1])]
    lits = [i + 1 for i in range(len(sets)) for _ in range(int(units[i]))]
    proven, calls, lower = False, 0, 0
    if best_units > 0:
        totalizer = ITotalizer(lits=lits, ubound=best_units, top_id=len(sets))
        with Solver(name="g4", bootstrap_with=clauses + totalizer.cnf.clauses) as solver:
            while True:
                bound = best_units - 1
                if bound < 0:
                    proven = True
                    break
                timer = None
                remaining = None if deadline is None else deadline.remaining()
                if remaining is not None:
                    timer = threading.Timer(remaining, solver.interrupt)
                    timer.start()
                try:
                    answer = solver.solve_limited(assumptions=[-totalizer.rhs[bound]], expect_interrupt=True)
                finally:
                    if timer is not None:
                        timer.cancel()
                calls += 1
                if answer is None:
                    break
                if answer is False:
                    proven, lower = True, best_units
                    break
                model = solver.get_model()
                picked = [i for i in range(len(sets)) if model[i] > 0]
                best = prune_cover(sub, w, picked)
                best_units = int(units[best].sum())
                solver.clear_interrupt()
            totalizer.delete()
    else:
        proven = True
    chosen = prune_cover(cover, weights, forced + [int(sets[i]) for i in best])
    cost = cover_cost(weights, chosen)
    forced_cost = cover_cost(weights, forced)
    return chosen, proven, {
        "certificate": {
            "cost": cost,
            "lower_bound": cost if proven else forced_cost + lower * unit,
            "sat_calls": calls,
            "proof": "UNSAT of cost <= cost - 1 under the totalizer bound" if proven else None,
            "reduced_sets": int(len(sets)),
            "reduced_elements": int(len(reduced.elements)),
        }
    }


class SetCoverSat:
    name = "setcover-sat"
    capabilities = Capabilities(exact=True, time_limit=True, weights=True, requires=("pysat.solvers", "pysat.card"))

    def minimize(self, problem: Problem, *, seed: int = 0, time_limit: float | None = None):
        def solve(chart, deadline, seed):
            chosen, proven, info = exact_cover(chart.cover, chart.weights, deadline=deadline)
            return chosen, proven, not proven, info

        return minimize_by_cover(problem, solve, seed=seed, time_limit=time_limit)


register(SetCoverSat())

__all__ = ["SetCoverSat", "exact_cover"]
