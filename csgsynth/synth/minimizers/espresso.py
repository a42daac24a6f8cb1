"""Espresso (Brayton et al. 1984) through pyeda's C extension.

pyeda 0.29 installs and imports on Python 3.11 here, so its bundled Espresso is used
directly: the positive minterms are the F-cover, the negative minterms the R-cover
and Espresso treats every other sign vector as a don't-care (pyeda's ``espresso_tts``
would need the full truth table instead). Espresso minimizes the number of terms,
then literals; it is a heuristic and ignores the node weights of complemented solids.
It runs in C and cannot be interrupted, so under a ``time_limit`` it runs in a forked
child process that is killed when the limit strikes; the result is then the on-set
itself (one term per positive minterm: valid, not minimized) and says it timed out.
A small problem with ample time left runs in-process instead
(:func:`runs_in_process`): Espresso solves it in milliseconds, while forking the
guarding child costs tens of milliseconds.
"""

from __future__ import annotations

import multiprocessing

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


# (positive + negative minterms) x atoms up to which Espresso runs in-process given at
# least IN_PROCESS_SECONDS: on random minterms of that size (far harder than CIT
# problems, whose don't-cares are most sign vectors) its slowest run took 0.15 s here.
IN_PROCESS_CELLS = 2048
IN_PROCESS_SECONDS = 2.0


def runs_in_process(on: np.ndarray, off: np.ndarray, seconds: float | None) -> bool:
    """Whether Espresso on ``on``/``off`` may run unguarded with ``seconds`` left (None: no limit)."""
    if seconds is None:
        return True
    cells = (len(on) + len(off)) * on.shape[1]
    return cells <= IN_PROCESS_CELLS and seconds >= IN_PROCESS_SECONDS


def _child(connection, on: np.ndarray, off: np.ndarray) -> None:
    connection.send(espresso_cubes(on, off))
    connection.close()


def espresso_cubes_within(on: np.ndarray, off: np.ndarray, seconds: float) -> np.ndarray | None:
    """:func:`espresso_cubes` in a child process; None if it takes longer than ``seconds``."""
    if not seconds > 0:  # no time at all: a child's answer could only win a race with the poll
        return None
    context = multiprocessing.get_context("fork")
    receiver, sender = context.Pipe(duplex=False)
    child = context.Process(target=_child, args=(sender, on, off), daemon=True)
    child.start()
    sender.close()
    try:
        if receiver.poll(seconds):
            try:
                return receiver.recv()
            except EOFError:  # the child died without an answer
                return None
        return None
    finally:
        receiver.close()
        if child.is_alive():
            child.kill()
        child.join()


class Espresso:
    name = "espresso"
    capabilities = Capabilities(exact=False, time_limit=True, weights=False, requires=("pyeda.boolalg.espresso",))

    def minimize(self, problem: Problem, *, seed: int = 0, time_limit: float | None = None):
        deadline = Deadline(time_limit)
        table = literal_table(problem)
        trivial = trivial_tree(table)
        if trivial is not None:
            return make_result(trivial, optimal=True, timed_out=False, timing={"total": deadline.elapsed()})
        timed_out = False
        if runs_in_process(table.on, table.off, deadline.remaining()):
            cubes = espresso_cubes(table.on, table.off)
        else:
            cubes = espresso_cubes_within(table.on, table.off, deadline.remaining())
            if cubes is None:  # killed at the limit: the on-set is the valid cover at hand
                timed_out = True
                cubes = np.asarray(table.on, np.int8)
        fallback = False
        if not timed_out and (not is_implicant(cubes, table).all() or len(cubes) == 0):
            # Never seen; keep the contract (a valid tree) if Espresso ever returns a bad cover.
            chart = prime_chart(table, max_cubes=0)
            cubes = chart.primes[greedy_cover(chart.cover, chart.weights)]
            fallback = True
        return make_result(
            dnf_tree(cubes, table.atoms),
            optimal=False,
            timed_out=timed_out,
            timing={"total": deadline.elapsed()},
            terms=int(len(cubes)),
            cover_cost=dnf_nodes(cube_weights(cubes, table)),
            fallback=fallback,
        )


register(Espresso())

__all__ = ["Espresso", "espresso_cubes", "espresso_cubes_within", "runs_in_process"]
