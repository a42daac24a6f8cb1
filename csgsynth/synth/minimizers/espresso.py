"""Espresso (Brayton et al. 1984) through pyeda's C extension.

pyeda 0.29 installs and imports on Python 3.11 here, so its bundled Espresso is used
directly: the positive minterms are the F-cover, the negative minterms the R-cover
and Espresso treats every other sign vector as a don't-care (pyeda's ``espresso_tts``
would need the full truth table instead). Espresso minimizes the number of terms,
then literals; it is a heuristic, has no time limit (it runs in C) and ignores the
node weights of complemented solids.
"""

from __future__ import annotations

import numpy as np

from ...problem import Problem
from . import Capabilities, Deadline, make_result, register, trivial_tree
from .cover import greedy_cover, prime_chart
from .implicants import ABSENT, cube_weights, dnf_nodes, dnf_tree, is_implicant, literal_table

# Positional cube notation: 1 = complemented literal, 2 = literal, 3 = absent.
_TO_PCN = {False: 1, True: 2}
_FROM_PCN = {1: 0, 2: 1, 3: ABSENT}


def espresso_cubes(on: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Espresso's cover of ``on`` that avoids ``off``, as ``(n, a) int8`` cubes."""
    from pyeda.boolalg.espresso import FTYPE, RTYPE, espresso, set_config
    from pyeda.boolalg.minimization import CONFIG

    # pyeda keeps Espresso's options as module state; use its own defaults each call.
    set_config(**CONFIG)
    a = on.shape[1]
    cover = {(tuple(_TO_PCN[bool(v)] for v in row), (1,)) for row in on}
    cover |= {(tuple(_TO_PCN[bool(v)] for v in row), (0,)) for row in off}
    result = espresso(a, 1, cover, intype=FTYPE | RTYPE)
    cubes = [[_FROM_PCN[v] for v in inputs] for inputs, outputs in result if outputs[0] == 1]
    return np.array(cubes, dtype=np.int8).reshape(len(cubes), a)


class Espresso:
    name = "espresso"
    capabilities = Capabilities(exact=False, time_limit=False, weights=False, requires=("pyeda.boolalg.espresso",))

    def minimize(self, problem: Problem, *, seed: int = 0, time_limit: float | None = None):
        deadline = Deadline(time_limit)
        table = literal_table(problem)
        trivial = trivial_tree(table)
        if trivial is not None:
            return make_result(trivial, optimal=True, timed_out=False, timing={"total": deadline.elapsed()})
        cubes = espresso_cubes(table.on, table.off)
        fallback = False
        if not is_implicant(cubes, table).all() or len(cubes) == 0:
            # Never seen; keep the contract (a valid tree) if Espresso ever returns a bad cover.
            chart = prime_chart(table, max_cubes=0)
            cubes = chart.primes[greedy_cover(chart.cover, chart.weights)]
            fallback = True
        return make_result(
            dnf_tree(cubes, table.atoms),
            optimal=False,
            timed_out=False,
            timing={"total": deadline.elapsed()},
            terms=int(len(cubes)),
            cover_cost=dnf_nodes(cube_weights(cubes, table)),
            fallback=fallback,
        )


register(Espresso())

__all__ = ["Espresso", "espresso_cubes"]
