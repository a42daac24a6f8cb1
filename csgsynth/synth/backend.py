"""Synthesis backends: one protocol, a registry, capabilities declared as data.

A backend opens a :class:`Session` on a tree template; a session takes constrained
samples incrementally and answers SAT / UNSAT / unknown within a time limit. The SAT
(PySAT, CaDiCaL) and SMT (z3) encodings both decode to the same program type, so
CEGIS is written once against this protocol.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from ..encodings.template import Step, Template
from ..errors import InputError, SolverError


class Session(Protocol):
    def add_sample(self, key, literal_row: np.ndarray, label: bool) -> None: ...

    def solve(self, time_limit: float) -> bool | None: ...

    def program(self) -> tuple[Step, ...]: ...

    def close(self) -> None: ...


class SynthesisBackend(Protocol):
    name: str

    def session(self, template: Template, *, seed: int = 0) -> Session: ...


class RecordingSession:
    """What the sessions that search for a program themselves (``qubo``, ``ga``) share:
    the program of the last successful solve, and their ``stats`` dict appended once
    to an optional ``_log`` list when they close."""

    _program: tuple[Step, ...] | None = None
    _log: list | None = None
    stats: dict

    def program(self) -> tuple[Step, ...]:
        if self._program is None:
            raise SolverError("no program: the last solve found none")
        return self._program

    def close(self) -> None:
        if self._log is not None:
            self._log.append(dict(self.stats))
            self._log = None


@dataclass(frozen=True)
class Backend:
    """A registered backend: its name, what it can do, and its session factory."""

    name: str
    description: str
    open: Callable[[Template, int], Session]
    incremental: bool = True
    time_limit: bool = True
    proves_optimum: bool = True
    # Sessions take ``solve(time_limit, conflicts=n)`` and expose ``conflicts`` (spent so
    # far): effort budgets that do not depend on the machine's speed or load.
    conflict_budget: bool = False

    def session(self, template: Template, *, seed: int = 0) -> Session:
        return self.open(template, seed)


def _sat(template: Template, seed: int) -> Session:
    from ..encodings.sat import SatSession

    return SatSession(template)


def _smt(template: Template, seed: int) -> Session:
    from ..encodings.smt import SmtSession

    return SmtSession(template, seed=seed)


BACKENDS: dict[str, Backend] = {
    "sat": Backend("sat", "CNF over an IDPool, CaDiCaL 1.9.5 through PySAT (incremental)", _sat, conflict_budget=True),
    "smt": Backend("smt", "integer choices and Boolean values in z3 (incremental)", _smt),
}


# Backends in their own modules, registered on first use (their solvers import slowly).
LAZY_BACKENDS = {"qubo": ("dwave.samplers", "dimod"), "ga": ()}


def get_backend(name: str) -> Backend:
    """The registered backend called ``name``; InputError naming the choices otherwise."""
    if name in LAZY_BACKENDS and name not in BACKENDS:  # they register themselves; here so workers see them too
        importlib.import_module(f"{__package__}.{name}_backend")
    try:
        return BACKENDS[name]
    except KeyError:
        raise InputError(f"unknown synthesis backend {name!r}; choose one of {', '.join(backend_names())}") from None


def backend_names() -> tuple[str, ...]:
    """Every synthesis backend name, the lazily registered ones included, without importing them."""
    return tuple(dict.fromkeys([*BACKENDS, *LAZY_BACKENDS]))


__all__ = ["Session", "SynthesisBackend", "RecordingSession", "Backend", "BACKENDS", "LAZY_BACKENDS", "get_backend", "backend_names"]
