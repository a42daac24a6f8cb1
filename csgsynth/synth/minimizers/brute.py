"""Exhaustive reference minimizer for tiny problems: the oracle of the conformance test.

It looks at every cube over the atoms (``3**a`` of them), keeps those that contain no
negative minterm, and finds the cheapest union of them covering every positive
minterm by dynamic programming over the subsets of positive minterms. It uses no
prime implicants, so it checks the prime-based minimizers independently.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from ...errors import InputError
from ...problem import Problem
from . import Capabilities, make_result, register, trivial_tree
from .implicants import coverage, cube_weights, dnf_nodes, dnf_tree, is_implicant, literal_table

MAX_ATOMS = 7
MAX_POSITIVE = 14


class BruteForce:
    """Minimum-node DNF over all implicants, for at most 7 atoms and 14 positive minterms."""

    name = "brute"
    capabilities = Capabilities(exact=True, time_limit=False, weights=True)

    def minimize(self, problem: Problem, *, seed: int = 0, time_limit: float | None = None):
        start = time.monotonic()
        table = literal_table(problem)
        trivial = trivial_tree(table)
        if trivial is not None:
            return make_result(trivial, optimal=True, timed_out=False, timing={"total": time.monotonic() - start})
        a, p = table.on.shape[1], len(table.on)
        if a > MAX_ATOMS or p > MAX_POSITIVE:
            raise InputError(
                f"brute force is for tiny problems: {a} atoms and {p} positive minterms "
                f"(limits {MAX_ATOMS} and {MAX_POSITIVE})"
            )
        cubes = np.array(list(itertools.product((-1, 0, 1), repeat=a)), dtype=np.int8)
        cubes = cubes[is_implicant(cubes, table)]
        cover = coverage(cubes, table.on)
        useful = cover.any(axis=1)
        cubes, cover = cubes[useful], cover[useful]
        masks = (cover.astype(np.int64) << np.arange(p, dtype=np.int64)).sum(axis=1)
        weights = cube_weights(cubes, table)
        full = (1 << p) - 1
        cost = np.full(full + 1, np.iinfo(np.int64).max // 2, dtype=np.int64)
        via = np.full(full + 1, -1, dtype=np.int64)
        cost[0] = 0
        # Every mask reachable from m is >= m, so increasing order settles m before its successors.
        for m in range(full + 1):
            if m == full or cost[m] >= np.iinfo(np.int64).max // 2:
                continue
            targets = m | masks
            trial = cost[m] + weights
            better = trial < cost[targets]
            for t, c, i in zip(targets[better], trial[better], np.flatnonzero(better)):
                if c < cost[t]:
                    cost[t], via[t] = c, i
        chosen, m = [], full
        while m:
            i = int(via[m])
            chosen.append(i)
            # Any predecessor m' with m' | masks[i] == m and cost[m'] + w == cost[m] will do.
            m = next(
                prev for prev in _submasks(m) if (prev | masks[i]) == m and cost[prev] + weights[i] == cost[m]
            )
        tree = dnf_tree(cubes[chosen], table.atoms)
        return make_result(
            tree,
            optimal=True,
            timed_out=False,
            timing={"total": time.monotonic() - start},
            optimum=dnf_nodes(weights[chosen]),
            implicants=int(len(cubes)),
        )


def _submasks(m: int):
    sub = m
    while True:
        yield sub
        if sub == 0:
            return
        sub = (sub - 1) & m


register(BruteForce())

__all__ = ["BruteForce", "MAX_ATOMS", "MAX_POSITIVE"]
