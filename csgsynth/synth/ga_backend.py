"""The ``ga`` synthesis backend: CEGIS proposals from the genetic algorithm over trees.

A session over a template of ``L`` leaves keeps the constrained samples CEGIS has
sent. ``solve`` runs the GA of :mod:`csgsynth.synth.minimizers.ga` (Friedrich et al.
5.3.2 with their settings: population 150, mutation 0.3, crossover 0.4, tournament
2, fitness weights geometry 50 / proximity 1 / size 10, at most 1000 generations,
stop after 500 without gain) on those samples, with one token per literal column
(so a tree of ``L`` leaves has ``2L - 1`` nodes, the template's measure) and children
capped at ``2L - 1`` nodes. It stops at the first generation holding a tree that
gives every sample its label and answers SAT with it; CEGIS checks it on every
constrained CIT and sends counterexamples back, and the next solve continues from
the last generation (it fitted the earlier samples), with the new samples added.

A GA cannot prove that no tree fits: when its generations or its time run out the
answer is None (unknown), CEGIS moves on to ``L + 1`` leaves, and past the largest
size divide and conquer splits the part or falls back to Algorithm 1, as for any
backend. So ``optimal`` is only ever claimed for two leaves (one leaf is checked
exactly before any solver runs) and the backend declares ``proves_optimum=False``.

``session.stats``: ``solves``, ``found`` (solves answered SAT), ``unknown``,
``generations`` (summed over solves), ``timed_out`` (solves the time limit cut).
"""

from __future__ import annotations

import numpy as np

from ..encodings.template import Step, Template, program_values
from ..errors import InputError
from .backend import BACKENDS, Backend, RecordingSession
from .minimizers import Deadline
from .minimizers.ga import DIFFERENCE, INTERSECTION, UNION, GaSettings, Scorer, evolve

_OPERATOR = {UNION: "union", INTERSECTION: "intersection"}


def creature_program(creature: tuple, n_literals: int) -> tuple[Step, ...]:
    """A GA creature over literal tokens as a straight-line program (arguments ``a <= b``).

    A difference whose subtrahend has the smaller id becomes ``reverse_difference``;
    a lone literal ``l`` becomes ``l ∪ l`` (one step is the least a program has).
    """
    steps: list[Step] = []

    def new(op: str, a: int, b: int) -> int:
        steps.append(Step(op, a, b))
        return n_literals + len(steps) - 1

    stack: list[int] = []
    for token in reversed(creature):
        if token >= 0:
            if token >= n_literals:
                raise InputError(f"creature token {token} is not one of {n_literals} literals")
            stack.append(token)
            continue
        left, right = stack.pop(), stack.pop()
        if token == DIFFERENCE:
            stack.append(new("difference", left, right) if left <= right else new("reverse_difference", right, left))
        else:
            stack.append(new(_OPERATOR[token], min(left, right), max(left, right)))
    if not steps:
        new("union", stack[0], stack[0])
    return tuple(steps)


class GaSession(RecordingSession):
    """CEGIS proposals from the GA; never an UNSAT proof.

    Parameters
    ----------
    template : Template
    seed : int
        Seeds every solve (a session's answers depend only on it and its samples,
        unless the time limit strikes).
    settings : GaSettings
        Friedrich et al.'s settings by default; ``max_size_factor`` is not used (the
        template fixes the size cap).
    log : list, optional
        Receives a copy of ``stats`` when the session closes.
    """

    def __init__(self, template: Template, *, seed: int = 0, settings: GaSettings = GaSettings(), log: list | None = None):
        if settings.population < 2 or settings.max_iterations < 1 or settings.tournament < 1:
            raise InputError(f"GA population must be at least 2 and iterations and tournament at least 1, got "
                             f"{settings.population}, {settings.max_iterations}, {settings.tournament}")
        self.template = template
        self.settings = settings
        self._log = log
        self._rng = np.random.default_rng(seed)
        self._rows: list[np.ndarray] = []
        self._labels: list[bool] = []
        self._population: list[tuple] = []
        self._program: tuple[Step, ...] | None = None
        self.stats = {"leaves": template.leaves, "solves": 0, "found": 0, "unknown": 0, "generations": 0, "timed_out": 0}

    def add_sample(self, key, literal_row: np.ndarray, label: bool) -> None:
        row = np.asarray(literal_row, bool)
        if row.shape != (self.template.n_literals,):
            raise InputError(f"sample {key!r} has {row.shape} literal values, the template {self.template.n_literals}")
        self._rows.append(row)
        self._labels.append(bool(label))

    def solve(self, time_limit: float) -> bool | None:
        """True with a program of at most ``L`` leaves fitting every sample, else None."""
        self._program = None
        if not time_limit > 0:
            return None
        self.stats["solves"] += 1
        values, labels = np.array(self._rows, bool).reshape(-1, self.template.n_literals), np.array(self._labels, bool)
        leaves = self.template.leaves
        outcome = evolve(Scorer.over_literals(values, labels), None, self._population, self.settings, self._rng,
                         Deadline(time_limit), cap=2 * leaves - 1, max_leaves=leaves, stop_when_valid=True)
        self._population = list(outcome.population)
        self.stats["generations"] += outcome.iterations
        self.stats["timed_out"] += int(outcome.timed_out)
        creature = outcome.smallest_valid
        if creature is not None:
            program = creature_program(creature, self.template.n_literals)
            # The cap keeps children within 2L - 1 nodes; this guards the decoding too.
            if len(program) <= self.template.steps and np.array_equal(program_values(values, program), labels):
                self._program = program
                self.stats["found"] += 1
                return True
        self.stats["unknown"] += 1
        return None


def ga_backend(*, settings: GaSettings = GaSettings(), log: list | None = None) -> Backend:
    """A ``ga`` backend with these GA settings (see :class:`GaSession`).

    ``log``: when given, every session appends its ``stats`` dict to it on close (one
    entry per template size CEGIS tried).
    """

    def open_session(template: Template, seed: int) -> GaSession:
        return GaSession(template, seed=seed, settings=settings, log=log)

    return Backend("ga", "genetic algorithm over trees (Friedrich et al. settings); unknown when it finds none",
                   open_session, incremental=True, time_limit=True, proves_optimum=False)


GA_BACKEND = ga_backend()
BACKENDS.setdefault("ga", GA_BACKEND)

__all__ = ["GaSession", "ga_backend", "creature_program", "GA_BACKEND"]
