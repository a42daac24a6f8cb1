"""Algorithm 2 of InverseCSG: counterexample-guided inductive synthesis.

The synthesizer sees a few constrained samples; its candidate is checked against every
constrained CIT with vectorized program evaluation; the heaviest counterexamples (by
volume count) are added and the solver is asked again, incrementally. Iterative
deepening on the number of leaves ``L`` makes the answer minimal: an UNSAT answer on a
subset of the samples is UNSAT on all of them, so when a tree of ``L`` leaves is found
after UNSAT was proven for ``L - 1`` (and so for every smaller size), it is
``optimal`` for the template (binary union / intersection / difference over the given
literals; ``2L - 1`` nodes).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..encodings.template import Step, Template, complement_pairs, program_values
from ..errors import InputError
from .backend import Backend, get_backend


@dataclass(frozen=True)
class CegisResult:
    """Outcome of one CEGIS run.

    Attributes
    ----------
    status : str
        ``"solved"``, ``"timeout"`` or ``"too_large"`` (no tree of ``max_leaves``).
    program : tuple of Step or None
        The straight-line program (``None`` for a single-literal answer or failure).
    literal : int or None
        The literal column when the answer is one leaf.
    leaves : int
        Leaves of the answer (0 when unsolved).
    optimal : bool
        UNSAT was proven for every smaller leaf count.
    proven_lower : int
        Every tree fitting the samples has at least this many leaves.
    samples : int
        Constrained samples the solver saw.
    rounds : int
        Solver calls.
    seconds : float
    """

    status: str
    program: tuple[Step, ...] | None
    literal: int | None
    leaves: int
    optimal: bool
    proven_lower: int
    samples: int
    rounds: int
    seconds: float
    log: tuple = field(default=())

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def cegis(
    values: np.ndarray,
    labels: np.ndarray,
    weights: np.ndarray | None = None,
    *,
    backend: str | Backend = "sat",
    max_leaves: int = 16,
    time_limit: float = 60.0,
    initial: int = 6,
    batch: int = 4,
    seed: int = 0,
    size_time: float | None = None,
    conflicts: int | None = None,
    size_conflicts: int | None = None,
    min_leaves: int = 2,
) -> CegisResult:
    """Find a minimal program over literal columns that reproduces ``labels``.

    Parameters
    ----------
    values : (m, c) bool
        Literal values at the constrained samples (don't-care rows already removed).
    labels : (m,) bool
    weights : (m,) float, optional
        Counterexample priority (the CITs' volume counts); heavier first.
    backend : str or Backend
    max_leaves : int
    time_limit : float
        Seconds for the whole run; every solver call gets what remains.
    initial : int
        Samples given to the solver before the first call.
    batch : int
        Counterexamples added per round (half from each misclassified class, if any).
    seed : int
        Breaks ties between equally heavy samples, and seeds the solver.
    size_time : float, optional
        Seconds allowed per leaf count (best effort, as the paper runs Sketch): past
        it the next size is tried and the answer is no longer ``optimal``. Default:
        no per-size limit (exact iterative deepening within ``time_limit``).
    conflicts, size_conflicts : int, optional
        Effort budgets in solver conflicts for the whole run and per leaf count, used
        instead of ``size_time`` when the backend supports them (``sat``): the answer
        then does not depend on the machine's speed or load, and ``time_limit`` is
        only a safety net.
    """
    start = time.monotonic()
    vals = np.asarray(values, bool)
    lab = np.asarray(labels, bool)
    m, c = vals.shape if vals.ndim == 2 else (None, None)
    if m is None or lab.shape != (m,):
        raise InputError(f"values (m, c) and labels (m,) disagree: {np.shape(values)} vs {np.shape(labels)}")
    if max_leaves < 1:
        raise InputError(f"max_leaves must be at least 1, got {max_leaves}")
    w = np.ones(m) if weights is None else np.asarray(weights, float)
    rng = np.random.default_rng(seed)
    # Priority: heaviest first, ties broken by a seeded permutation.
    priority = np.lexsort((rng.permutation(m), -w))
    rank = np.empty(m, int)
    rank[priority] = np.arange(m)
    engine = get_backend(backend) if isinstance(backend, str) else backend
    effort = conflicts is not None and getattr(engine, "conflict_budget", False)
    spent = 0  # conflicts of the closed sessions (effort mode)
    per_size = int(size_conflicts) if size_conflicts is not None else 1 << 62

    def elapsed() -> float:
        return time.monotonic() - start

    def result(status, program=None, literal=None, leaves=0, optimal=False, lower=1, samples=0, rounds=0):
        return CegisResult(status, program, literal, leaves, optimal, lower, samples, rounds, elapsed(), tuple(log))

    log: list[tuple] = []
    if m == 0 or c == 0:
        raise InputError("cegis needs constrained samples and literals")
    # One leaf: a literal column equal to the labels.
    exact = np.flatnonzero(np.all(vals == lab[:, None], axis=0))
    if len(exact):
        return result("solved", literal=int(exact[0]), leaves=1, optimal=True, samples=m)
    chosen = _initial_samples(lab, priority, initial)
    complements = complement_pairs(vals)
    rounds = 0
    lower = 2  # every smaller size is proven impossible (one leaf was checked exactly)
    for leaves in range(max(2, min_leaves), max_leaves + 1):
        template = Template(c, leaves, complements)
        session = engine.session(template, seed=seed)
        size_end = elapsed() + (np.inf if size_time is None or effort else size_time)
        try:
            for p in chosen:
                session.add_sample(int(p), vals[p], bool(lab[p]))
            while True:
                remaining = min(time_limit, size_end) - elapsed()
                budget = min(int(conflicts) - spent, per_size) - session.conflicts if effort else None
                if remaining <= 0 or (effort and budget <= 0):
                    answer = None
                else:
                    answer = session.solve(remaining, conflicts=budget) if effort else session.solve(remaining)
                    rounds += 1
                    log.append((leaves, len(chosen), answer, round(elapsed(), 3)))
                if answer is None:
                    if elapsed() >= time_limit or (effort and spent + session.conflicts >= int(conflicts)):
                        return result("timeout", lower=lower, samples=len(chosen), rounds=rounds)
                    break  # this size took too long: best effort, try the next one
                if answer is False:
                    if lower == leaves:
                        lower = leaves + 1
                    break
                program = session.program()
                wrong = np.flatnonzero(program_values(vals, program) != lab)
                if len(wrong) == 0:
                    return result("solved", program=program, leaves=leaves, optimal=lower == leaves,
                                  lower=lower, samples=len(chosen), rounds=rounds)
                new = _counterexamples(wrong, lab, rank, batch)
                chosen.extend(new)
                for p in new:
                    session.add_sample(int(p), vals[p], bool(lab[p]))
        finally:
            if effort:
                spent += session.conflicts
            session.close()
    return result("too_large", lower=lower, samples=len(chosen), rounds=rounds)


def _initial_samples(labels: np.ndarray, priority: np.ndarray, count: int) -> list[int]:
    """The heaviest samples of each class, alternating, ``count`` in all."""
    pos = [int(p) for p in priority if labels[p]]
    neg = [int(p) for p in priority if not labels[p]]
    out: list[int] = []
    while len(out) < count and (pos or neg):
        for group in (pos, neg):
            if group and len(out) < count:
                out.append(group.pop(0))
    return out


def _counterexamples(wrong: np.ndarray, labels: np.ndarray, rank: np.ndarray, batch: int) -> list[int]:
    """Up to ``batch`` misclassified samples, heaviest first, from both classes."""
    ordered = wrong[np.argsort(rank[wrong], kind="stable")]
    pos = [int(p) for p in ordered if labels[p]]
    neg = [int(p) for p in ordered if not labels[p]]
    out: list[int] = []
    while len(out) < batch and (pos or neg):
        for group in (pos, neg):
            if group and len(out) < batch:
                out.append(group.pop(0))
    return out


__all__ = ["CegisResult", "cegis"]
