"""The weighted set cover of positive minterms by prime implicants (Friedrich et al. 5.3.1).

The universe is the positive minterms; each prime implicant is a set (the minterms it
contains) weighted by its node cost (:func:`~.implicants.cube_weights`). The exact,
annealing and Petrick minimizers all start from this chart, and all fall back on the
greedy cover, which is valid by construction.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ...errors import InputError
from .implicants import LiteralTable, PrimeBudgetExceeded, coverage, cube_weights, expand_minterms, prime_implicants


@dataclass(frozen=True, eq=False)
class PrimeChart:
    """Prime implicants against the positive minterms they cover.

    Attributes
    ----------
    primes : (r, a) int8
    cover : (r, p) bool
        ``cover[i, j]``: prime ``i`` contains positive minterm ``j``.
    weights : (r,) int
        Node cost plus one of each prime as a term.
    complete : bool
        ``primes`` holds every prime implicant (the generation finished); when False
        the chart adds one greedy prime per minterm and a cover is only optimal for it.
    seconds : float
        Time spent generating the primes.
    """

    primes: np.ndarray
    cover: np.ndarray
    weights: np.ndarray
    complete: bool
    seconds: float


def prime_chart(table: LiteralTable, *, deadline: float | None = None, max_cubes: int = 50_000) -> PrimeChart:
    """All prime implicants of ``table`` (or as many as the budget allows) and their cover."""
    start = time.monotonic()
    try:
        primes = prime_implicants(table, max_cubes=max_cubes, deadline=deadline)
        complete = True
    except PrimeBudgetExceeded as stop:
        # Greedy primes guarantee every minterm is covered whatever the budget found;
        # only the minterms that no prime found so far covers need one.
        found = stop.primes
        covered = coverage(found, table.on).any(axis=0) if len(found) else np.zeros(len(table.on), bool)
        rest = replace(table, on=table.on[~covered])
        # The expansion may take as long again as the search had (at least 5 s): cut
        # earlier, minterms stay unexpanded and the cover gets much worse.
        late = None if deadline is None else deadline + max(5.0, deadline - start)
        primes = np.unique(np.concatenate([found, expand_minterms(rest, deadline=late)]), axis=0)
        complete = False
    cover = coverage(primes, table.on)
    return PrimeChart(primes, cover, cube_weights(primes, table), complete, time.monotonic() - start)


def greedy_cover(cover: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted greedy set cover with a reverse-delete pass.

    Parameters
    ----------
    cover : (r, p) bool
        ``cover[i, j]``: set ``i`` contains element ``j``; every element is in some set.
    weights : (r,) positive

    Returns
    -------
    chosen : (s,) int
        Indices of the chosen sets, sorted.
    """
    uncovered = np.ones(cover.shape[1], dtype=bool)
    return prune_cover(cover, weights, np.array(_greedy_add(cover, weights, uncovered, []), dtype=int))


def _greedy_add(cover: np.ndarray, weights: np.ndarray, uncovered: np.ndarray, chosen: list[int]) -> list[int]:
    """Add the set of best gain per weight until nothing is uncovered (``chosen`` grows).

    The gains are kept up to date by subtracting what each choice newly covers, so
    the whole run costs one pass over ``cover`` rather than one per choice.
    """
    w = np.maximum(np.asarray(weights, float), 1e-9)
    uncovered = uncovered.copy()
    gain = cover[:, uncovered].sum(axis=1).astype(np.int64)
    while uncovered.any():
        if gain.max(initial=0) == 0:
            raise InputError("set cover instance has an element that no set contains")
        best = int(np.argmax(np.where(gain > 0, gain / w, -1.0)))
        chosen.append(best)
        newly = np.flatnonzero(cover[best] & uncovered)
        uncovered[newly] = False
        gain -= cover[:, newly].sum(axis=1)
    return chosen


def prune_cover(cover: np.ndarray, weights: np.ndarray, chosen) -> np.ndarray:
    """Drop chosen sets whose elements the other chosen sets cover, heaviest first."""
    kept = list(dict.fromkeys(int(i) for i in chosen))
    if not kept:
        return np.array([], dtype=int)
    # How many kept sets hold each element: a set can go when all its elements have
    # another (one pass, not one cover test per set).
    count = cover[kept].sum(axis=0).astype(np.int64)
    if not (count > 0).all():  # not a cover: nothing is redundant
        return np.array(sorted(kept), dtype=int)
    alive = set(kept)
    for i in sorted(kept, key=lambda k: -weights[k]):
        if len(alive) > 1 and np.all(count[cover[i]] >= 2):
            alive.discard(i)
            count -= cover[i]
    return np.array(sorted(alive), dtype=int)


def repair_cover(cover: np.ndarray, weights: np.ndarray, chosen) -> np.ndarray:
    """Make any selection a cover: add sets greedily for uncovered elements, then prune."""
    chosen = [int(i) for i in chosen]
    uncovered = ~cover[chosen].any(axis=0) if chosen else np.ones(cover.shape[1], dtype=bool)
    return prune_cover(cover, weights, _greedy_add(cover, weights, uncovered, chosen))


def cover_cost(weights: np.ndarray, chosen) -> int:
    return int(np.sum(np.asarray(weights)[np.asarray(chosen, dtype=int)])) if len(chosen) else 0


# Above this many sets or elements, dominance (pairwise products) is skipped.
_DOMINANCE_LIMIT = 3000


@dataclass(frozen=True, eq=False)
class ReducedCover:
    """A set cover after essential sets and dominated sets/elements are taken out.

    Attributes
    ----------
    forced : (e,) int
        Sets every minimum cover contains (essential after reduction).
    sets : (r',) int
        Remaining candidate sets (indices into the original chart).
    elements : (p',) int
        Remaining elements to cover.
    """

    forced: np.ndarray
    sets: np.ndarray
    elements: np.ndarray


def reduce_cover(cover: np.ndarray, weights: np.ndarray) -> ReducedCover:
    """Essential sets, dominated elements and dominated sets, iterated to a fixpoint.

    Every reduction keeps at least one minimum-weight cover: an element only one
    set contains forces that set; an element whose sets include all of another
    element's sets is implied by it; a set whose elements lie in another set of no
    greater weight is never needed.
    """
    sets = np.arange(cover.shape[0])
    elements = np.arange(cover.shape[1])
    forced: list[int] = []
    while True:
        sub = cover[np.ix_(sets, elements)]
        count = sub.sum(axis=0)
        if len(elements) and count.min() == 0:
            raise InputError("set cover instance has an element that no set contains")
        single = np.flatnonzero(count == 1)
        if len(single):
            essential = np.unique(sets[np.argmax(sub[:, single], axis=0)])
            forced.extend(int(i) for i in essential)
            hit = cover[np.ix_(essential, elements)].any(axis=0)
            elements = elements[~hit]
            sets = np.setdiff1d(sets, essential)
            continue
        changed = False
        if len(elements) > _DOMINANCE_LIMIT or len(sets) > _DOMINANCE_LIMIT:
            break  # the pairwise products would not fit in memory; essentials are done
        sub = cover[np.ix_(sets, elements)].astype(np.int32)
        # Element j is implied by element i when every set containing i contains j.
        inter = sub.T @ sub
        size = np.diag(inter)
        implied = (inter == size[:, None]) & ~np.eye(len(elements), dtype=bool)
        implied &= ~((inter == size[None, :]) & (np.arange(len(elements))[None, :] < np.arange(len(elements))[:, None]))
        drop_elements = implied.any(axis=0)
        if drop_elements.any():
            elements = elements[~drop_elements]
            changed = True
        sub = cover[np.ix_(sets, elements)].astype(np.int32)
        inter = sub @ sub.T
        size = np.diag(inter)
        w = np.asarray(weights)[sets]
        # Set i is dominated by set k when i's elements lie in k and w[k] <= w[i] (ties: keep the lower index).
        dominated = (inter == size[:, None]) & (w[None, :] <= w[:, None]) & ~np.eye(len(sets), dtype=bool)
        mutual = dominated & dominated.T
        dominated &= ~(mutual & (np.arange(len(sets))[None, :] > np.arange(len(sets))[:, None]))
        drop_sets = dominated.any(axis=1) | (size == 0)
        if drop_sets.any():
            sets = sets[~drop_sets]
            changed = True
        if not changed or len(elements) == 0:
            break
    if len(elements) == 0:
        sets = sets[:0]
    return ReducedCover(np.array(sorted(set(forced)), dtype=int), sets, elements)


__all__ = [
    "PrimeChart",
    "prime_chart",
    "greedy_cover",
    "prune_cover",
    "repair_cover",
    "cover_cost",
    "ReducedCover",
    "reduce_cover",
]


def minimize_by_cover(problem, solve, *, seed: int, time_limit: float | None, max_cubes: int = 50_000):
    """The shared frame of the prime-implicant minimizers.

    Builds the literal table and the prime chart, hands the chart to ``solve`` and
    turns the chosen primes into a DNF tree. ``solve(chart, deadline, seed)`` returns
    ``(chosen indices, proven optimal for the chart, timed out, info dict)``; the
    result is optimal only if the chart is complete as well.
    """
    from . import Deadline, make_result, trivial_tree
    from .implicants import dnf_nodes, dnf_tree, literal_table

    deadline = Deadline(time_limit)
    table = literal_table(problem)
    trivial = trivial_tree(table)
    if trivial is not None:
        return make_result(trivial, optimal=True, timed_out=False, timing={"total": deadline.elapsed()})
    chart = prime_chart(table, deadline=deadline.at, max_cubes=max_cubes)
    start = time.monotonic()
    if deadline.expired():
        chosen, proven, timed_out, extra = greedy_cover(chart.cover, chart.weights), False, True, {}
    else:
        chosen, proven, timed_out, extra = solve(chart, deadline, seed)
    cover_seconds = time.monotonic() - start
    tree = dnf_tree(chart.primes[chosen], table.atoms)
    return make_result(
        tree,
        optimal=bool(proven and chart.complete),
        timed_out=bool(timed_out or not chart.complete),
        timing={"primes": chart.seconds, "cover": cover_seconds, "total": deadline.elapsed()},
        atoms=len(table.atoms),
        positive_minterms=int(len(table.on)),
        negative_minterms=int(len(table.off)),
        primes=int(len(chart.primes)),
        primes_complete=chart.complete,
        cover_cost=dnf_nodes(chart.weights[chosen]),
        **extra,
    )


__all__.append("minimize_by_cover")
