"""The CEGIS proposal step as a set-cover QUBO over negative-free terms.

Candidate set: a *term* is an intersection of literal columns (solid candidates and
both sides of every halfspace) that contains no constrained negative sample, is
*prime* (dropping any literal lets a negative in) and contains at least one
constrained positive. Any union of terms is therefore consistent with every
constrained negative by construction; a union is consistent with the positives iff
the chosen terms cover them. The cost of a term is its number of literals (leaves),
so the cost of a cover is the leaf count of the union-of-intersections tree
(``2 * leaves - 1`` nodes by ``node_count``).

The cover is encoded with :func:`csgsynth.encodings.qubo.set_cover_bqm` (Lucas' one-hot
count variables). Penalty rule (with objective scale ``B = 1`` and integer costs
``w``): ``A > max_k w[k]`` makes every ground state a minimum-cost cover. Proof
sketch: an assignment leaving ``u`` positives uncovered, or with inconsistent counts,
pays at least ``A`` per violated element; adding one term per uncovered positive and
setting the counts right gives a feasible assignment costing at most ``max w`` more
per element, so it is strictly cheaper. ``penalty_weight`` uses ``A = max w + 1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .qubo import SetCoverQubo, set_cover_bqm
from .template import Step


@dataclass(frozen=True, eq=False)
class TermCover:
    """Candidate terms of a proposal step and the positives each covers.

    Attributes
    ----------
    terms : tuple of tuple of int
        Literal columns of each term (sorted).
    cover : (r, p) bool
        ``cover[k, i]``: term ``k`` contains constrained positive ``i``.
    costs : (r,) int
        Leaves of each term.
    complete : bool
        False when enumeration stopped at ``max_size`` or ``max_terms`` with
        unexplored extensions (the candidate set may then miss an optimum).
    """

    terms: tuple[tuple[int, ...], ...]
    cover: np.ndarray
    costs: np.ndarray
    complete: bool

    @property
    def feasible(self) -> bool:
        return bool(self.cover.shape[1] == 0 or self.cover.any(axis=0).all())


def candidate_terms(values: np.ndarray, labels: np.ndarray, *, max_size: int = 3, max_terms: int = 2000,
                    max_frontier: int = 20_000) -> TermCover:
    """Prime negative-free terms of up to ``max_size`` literals, breadth-first.

    Parameters
    ----------
    values : (m, c) bool
        Literal values at the constrained samples.
    labels : (m,) bool
    max_size : int
    max_terms : int
        Cap on the number of terms (smallest terms are found first).
    max_frontier : int
        Cap on the partial terms (still containing a negative) extended per size;
        past it those covering the most positives are kept and the result is
        marked incomplete.
    """
    vals = np.asarray(values, bool)
    lab = np.asarray(labels, bool)
    if vals.ndim != 2 or lab.shape != (vals.shape[0],):
        raise InputError(f"values (m, c) and labels (m,) disagree: {vals.shape} vs {lab.shape}")
    if max_size < 1:
        raise InputError(f"max_size must be at least 1, got {max_size}")
    pos, neg = vals[lab], vals[~lab]
    c = vals.shape[1]
    terms: list[tuple[int, ...]] = []
    rows: list[np.ndarray] = []
    complete = True
    # Frontier: terms that still contain a negative but cover a positive.
    frontier: list[tuple[tuple[int, ...], np.ndarray, np.ndarray]] = [((), np.ones(len(pos), bool), np.ones(len(neg), bool))]
    for size in range(1, max_size + 1):
        nxt = []
        seen: set[tuple[int, ...]] = set()
        for term, p_in, n_in in frontier:
            for j in range(term[-1] + 1 if term else 0, c):
                new = term + (j,)
                if new in seen:
                    continue
                seen.add(new)
                p_new, n_new = p_in & pos[:, j], n_in & neg[:, j]
                if not p_new.any() or (p_new == p_in).all() and size > 1 and (n_new == n_in).all():
                    continue
                if not n_new.any():
                    if _prime(new, pos, neg):
                        terms.append(new)
                        rows.append(p_new)
                        if len(terms) >= max_terms:
                            return _cover(terms, rows, len(pos), False)
                else:
                    nxt.append((new, p_new, n_new))
        if len(nxt) > max_frontier:
            order = np.argsort([-int(t[1].sum()) for t in nxt], kind="stable")[:max_frontier]
            nxt = [nxt[i] for i in order]
            complete = False
        frontier = nxt
        if not frontier:
            break
    else:
        complete = complete and not frontier
    return _cover(terms, rows, len(pos), complete)


def _prime(term: tuple[int, ...], pos: np.ndarray, neg: np.ndarray) -> bool:
    """No literal of ``term`` can be dropped while keeping out every negative."""
    if len(term) == 1:
        return True
    for drop in range(len(term)):
        rest = [j for i, j in enumerate(term) if i != drop]
        if not np.all(neg[:, rest], axis=1).any():
            return False
    return True


def _cover(terms, rows, p, complete) -> TermCover:
    cover = np.stack(rows) if rows else np.zeros((0, p), bool)
    return TermCover(tuple(terms), cover, np.array([len(t) for t in terms], int), complete)


def cover_qubo(terms: TermCover) -> SetCoverQubo:
    """The set-cover BQM of ``terms`` (objective: leaves; penalty ``A = max cost + 1``)."""
    if not terms.feasible:
        raise InputError("some constrained positive lies in no candidate term; the cover is infeasible")
    return set_cover_bqm(terms.cover, terms.costs)


def cover_program(terms: tuple[tuple[int, ...], ...], n_literals: int) -> tuple[Step, ...]:
    """A straight-line program computing the union of intersections ``terms``.

    A single one-literal term ``(l,)`` becomes ``l ∪ l`` (one step is the least a
    program has).
    """
    if not terms:
        raise InputError("a cover program needs at least one term")
    steps: list[Step] = []

    def new(op, a, b) -> int:
        steps.append(Step(op, min(a, b), max(a, b)))
        return n_literals + len(steps) - 1

    ids = []
    for term in terms:
        acc = term[0]
        for j in term[1:]:
            acc = new("intersection", j, acc)
        ids.append(acc)
    acc = ids[0]
    for i in ids[1:]:
        acc = new("union", i, acc)
    if not steps:
        new("union", acc, acc)
    return tuple(steps)


def min_cover_cost(terms: TermCover, max_terms: int = 16) -> int | None:
    """Exact minimum cover cost by enumeration (None when there are more than ``max_terms``)."""
    r, p = terms.cover.shape
    if r > max_terms or not terms.feasible:
        return None
    masks = (np.arange(1 << r)[:, None] >> np.arange(r)) & 1
    covered = (masks @ terms.cover.astype(int)) > 0
    ok = covered.all(axis=1)
    return int((masks[ok] @ terms.costs).min())


__all__ = ["TermCover", "candidate_terms", "cover_qubo", "cover_program", "min_cover_cost"]
