"""The ``qubo`` synthesis backend: CEGIS proposals by simulated annealing on a set cover.

A session over a template of ``L`` leaves keeps the constrained samples CEGIS has
sent. ``solve`` enumerates the prime negative-free terms of those samples
(:func:`csgsynth.encodings.qubo_synthesis.candidate_terms`), encodes covering the
positives at least leaf cost as a QUBO, anneals it with dwave-samplers'
``SimulatedAnnealingSampler`` (seeded), decodes the best read and repairs it into a
cover (so the proposal always agrees with every constrained sample) and answers SAT
with the union-of-intersections program when it has at most ``L`` leaves. CEGIS then
checks it on every CIT and sends counterexamples back, which enter the next QUBO as
new elements (positives) or prune terms (negatives).

When the cover needs more than ``L`` leaves (no union of intersections fits, the
candidate set was truncated, or annealing missed), the session falls back to the
SAT encoding of the same template, fed the same samples, and records it: its answer,
including an UNSAT proof, is exact, so CEGIS's ``optimal`` flag stays sound. A QUBO
answer is never an UNSAT proof.

``session.stats``: ``iterations`` (QUBO solves), ``fallback`` (SAT solves),
``exact_checks`` / ``exact_hits`` (solves where the exact minimum cover was known by
enumeration, and where the annealer's best raw read, before repair, reached it).
"""

from __future__ import annotations

import time

import numpy as np

from ..encodings.qubo_synthesis import candidate_terms, cover_program, cover_qubo, min_cover_cost
from ..encodings.template import Step, Template
from ..errors import InputError
from .backend import BACKENDS, Backend, RecordingSession
from .minimizers.cover import cover_cost, repair_cover


class QuboSession(RecordingSession):
    """CEGIS proposals from annealing; SAT on the same template as fallback.

    Parameters
    ----------
    template : Template
    seed : int
    num_reads, num_sweeps : int
        Annealer budget per solve.
    max_size : int
        Largest term (literals) enumerated.
    max_terms : int
    fallback : bool
        Fall back to SAT when the cover does not fit ``L`` leaves; without it the
        session answers None (unknown) there.
    log : list, optional
        Receives a copy of ``stats`` when the session closes.
    """

    def __init__(self, template: Template, *, seed: int = 0, num_reads: int = 32, num_sweeps: int = 500,
                 max_size: int = 4, max_terms: int = 400, fallback: bool = True, log: list | None = None):
        if num_reads < 1 or num_sweeps < 1 or max_size < 1 or max_terms < 1:
            raise InputError(f"num_reads, num_sweeps, max_size and max_terms must be positive, got "
                             f"{num_reads}, {num_sweeps}, {max_size}, {max_terms}")
        self.template = template
        self._log = log
        self.num_reads, self.num_sweeps = int(num_reads), int(num_sweeps)
        self.max_size, self.max_terms = int(max_size), int(max_terms)
        self.fallback = fallback
        self._rng = np.random.default_rng(seed)
        self._rows: list[np.ndarray] = []
        self._labels: list[bool] = []
        self._keys: list = []
        self._sat = None
        self._program: tuple[Step, ...] | None = None
        self.stats = {"leaves": template.leaves, "iterations": 0, "fallback": 0, "exact_checks": 0, "exact_hits": 0, "qubo_variables": 0}

    def add_sample(self, key, literal_row: np.ndarray, label: bool) -> None:
        self._keys.append(key)
        self._rows.append(np.asarray(literal_row, bool))
        self._labels.append(bool(label))
        if self._sat is not None:
            self._sat.add_sample(key, literal_row, label)

    def solve(self, time_limit: float) -> bool | None:
        """True with a program of at most ``L`` leaves, False (SAT fallback's proof) or None."""
        start = time.monotonic()
        self._program = None
        values, labels = np.array(self._rows, bool), np.array(self._labels, bool)
        if len(values) and labels.any():
            chosen = self._anneal(values, labels, start + time_limit)
            if chosen is not None and sum(len(t) for t in chosen) <= self.template.leaves:
                self._program = cover_program(chosen, self.template.n_literals)
                return True
        if not self.fallback:
            return None
        return self._fallback(max(time_limit - (time.monotonic() - start), 0.0))

    def _anneal(self, values, labels, deadline):
        """The repaired best cover (tuple of terms), or None when none exists."""
        from dwave.samplers import SimulatedAnnealingSampler

        terms = candidate_terms(values, labels, max_size=min(self.max_size, self.template.leaves), max_terms=self.max_terms)
        if not terms.feasible or len(terms.terms) == 0:
            return None
        self.stats["iterations"] += 1
        qubo = cover_qubo(terms)
        self.stats["qubo_variables"] = max(self.stats["qubo_variables"], len(qubo.bqm.variables))
        best, best_cost, raw_best = None, np.inf, np.inf
        sampler = SimulatedAnnealingSampler()
        done = 0
        while done < self.num_reads and (best is None or time.monotonic() < deadline):
            reads = min(8, self.num_reads - done)
            result = sampler.sample(qubo.bqm, num_reads=reads, num_sweeps=self.num_sweeps, seed=int(self._rng.integers(2**31)))
            for sample, energy in result.data(["sample", "energy"]):
                picked = qubo.decode(sample)
                if abs(energy - cover_cost(terms.costs, picked)) < 1e-6 and terms.cover[picked].any(axis=0).all():
                    raw_best = min(raw_best, cover_cost(terms.costs, picked))
                repaired = repair_cover(terms.cover, terms.costs, picked)
                cost = cover_cost(terms.costs, repaired)
                if cost < best_cost:
                    best, best_cost = repaired, cost
            done += reads
        exact = min_cover_cost(terms)
        if exact is not None:
            self.stats["exact_checks"] += 1
            self.stats["exact_hits"] += int(raw_best == exact)
        return tuple(terms.terms[k] for k in best)

    def _fallback(self, time_limit: float) -> bool | None:
        from ..encodings.sat import SatSession

        self.stats["fallback"] += 1
        if self._sat is None:
            self._sat = SatSession(self.template)
            for key, row, label in zip(self._keys, self._rows, self._labels):
                self._sat.add_sample(key, row, label)
        answer = self._sat.solve(time_limit)
        if answer:
            self._program = self._sat.program()
        return answer

    def close(self) -> None:
        super().close()
        if self._sat is not None:
            self._sat.close()
            self._sat = None


def qubo_backend(*, num_reads: int = 32, num_sweeps: int = 500, max_size: int = 4, max_terms: int = 400,
                 fallback: bool = True, log: list | None = None) -> Backend:
    """A ``qubo`` backend with these annealing options (see :class:`QuboSession`).

    ``log``: when given, every session appends its ``stats`` dict to it on close
    (one entry per template size CEGIS tried), so a caller can see which sizes fell
    back to SAT.
    """

    def open_session(template: Template, seed: int) -> QuboSession:
        return QuboSession(template, seed=seed, num_reads=num_reads, num_sweeps=num_sweeps, max_size=max_size,
                           max_terms=max_terms, fallback=fallback, log=log)

    return Backend("qubo", "set cover of prime terms as a QUBO, simulated annealing (dwave-samplers); SAT fallback",
                   open_session, incremental=True, time_limit=True, proves_optimum=False)


QUBO_BACKEND = qubo_backend()
BACKENDS.setdefault("qubo", QUBO_BACKEND)

__all__ = ["QuboSession", "qubo_backend", "QUBO_BACKEND"]
