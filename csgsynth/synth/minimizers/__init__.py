"""Remaining-solid minimizers behind one protocol (Friedrich et al. 5.3).

Every minimizer turns a :class:`~csgsynth.problem.Problem` into a tree that gives
every CIT representative its label, as small as it can::

    result = get_minimizer("setcover-sat").minimize(problem, seed=0, time_limit=10.0)
    result.tree, result.nodes, result.optimal, result.info["timing"]

A time limit never costs validity: a minimizer that runs out of time returns the best
valid tree it has (at worst a greedy cover of the positive minterms).

Minimizers register by name (:func:`register`) and declare what they can do
(:class:`Capabilities`); optional dependencies are imported when a minimizer runs,
so a missing one shows up in :func:`availability` and at call time, not at import.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ...csg.evaluate import inside, node_count
from ...csg.tree import EMPTY, EVERYTHING, Node
from ...errors import InputError
from ...problem import Problem


@dataclass(frozen=True)
class Capabilities:
    """What a minimizer promises.

    Attributes
    ----------
    exact : bool
        Returns a proven minimum (of the DNF over prime implicants) when it finishes.
    time_limit : bool
        Honours ``time_limit`` (stops and returns its best tree so far).
    weights : bool
        Minimizes node count (weighted cover), not only the number of terms.
    requires : tuple of str
        Python modules it imports when it runs.
    """

    exact: bool
    time_limit: bool
    weights: bool
    requires: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class MinimizerResult:
    """A minimized tree.

    Attributes
    ----------
    tree : Node
        Gives every CIT representative of the problem its label.
    nodes : int
        ``node_count(tree)``.
    optimal : bool
        Proven minimal among DNFs over the problem's atoms.
    timed_out : bool
        The time limit stopped the search (``tree`` is the best so far).
    info : dict
        ``info["timing"]`` (seconds per phase and ``"total"``) and minimizer details
        (certificate, number of primes, ...).
    """

    tree: Node
    nodes: int
    optimal: bool
    timed_out: bool
    info: dict = field(default_factory=dict)


@runtime_checkable
class Minimizer(Protocol):
    name: str
    capabilities: Capabilities

    def minimize(self, problem: Problem, *, seed: int = 0, time_limit: float | None = None) -> MinimizerResult:
        ...


class Deadline:
    """A wall-clock budget started at construction (``None``: unlimited)."""

    def __init__(self, time_limit: float | None):
        if time_limit is not None and not time_limit > 0:
            raise InputError(f"time_limit must be positive seconds, got {time_limit!r}")
        self.start = time.monotonic()
        self.at = None if time_limit is None else self.start + float(time_limit)

    def expired(self) -> bool:
        return self.at is not None and time.monotonic() >= self.at

    def remaining(self) -> float | None:
        return None if self.at is None else max(self.at - time.monotonic(), 0.0)

    def elapsed(self) -> float:
        return time.monotonic() - self.start


def make_result(tree: Node, *, optimal: bool, timed_out: bool, timing: dict, **info) -> MinimizerResult:
    """A :class:`MinimizerResult` with its node count filled in."""
    return MinimizerResult(tree=tree, nodes=node_count(tree), optimal=optimal, timed_out=timed_out, info={"timing": timing, **info})


def trivial_tree(table) -> Node | None:
    """``EMPTY`` with no positive minterm, ``EVERYTHING`` with no negative one, else None."""
    if len(table.on) == 0:
        return EMPTY
    if len(table.off) == 0:
        return EVERYTHING
    return None


def is_valid(tree: Node, problem: Problem) -> bool:
    """The tree gives every CIT representative of ``problem`` its label."""
    return bool(np.array_equal(inside(tree, problem.points), np.asarray(problem.labels, bool)))


_REGISTRY: dict[str, Minimizer] = {}


def register(minimizer: Minimizer) -> Minimizer:
    """Add ``minimizer`` under its ``name`` (a later registration replaces it)."""
    if not isinstance(minimizer, Minimizer):
        raise InputError(f"{minimizer!r} does not implement the Minimizer protocol")
    _REGISTRY[minimizer.name] = minimizer
    return minimizer


def get_minimizer(name: str) -> Minimizer:
    """The registered minimizer called ``name``."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise InputError(f"unknown minimizer {name!r}; registered: {', '.join(sorted(_REGISTRY))}") from None


def registered_minimizers() -> list[str]:
    """Names of every registered minimizer, available here or not."""
    return list(_REGISTRY)


def availability(name: str) -> tuple[bool, str]:
    """Whether minimizer ``name`` can run here, and why not."""
    for module in get_minimizer(name).capabilities.requires:
        try:
            importlib.import_module(module)
        except Exception as exc:  # an optional dependency that fails to import for any reason
            return False, f"cannot import {module}: {type(exc).__name__}: {exc}"
    return True, ""


def available_minimizers() -> list[str]:
    """Names of the registered minimizers whose dependencies import here."""
    return [name for name in _REGISTRY if availability(name)[0]]


# Importing the modules registers the built-in minimizers (their heavy imports are lazy).
from . import brute, espresso, ga, qm, setcover_qubo, setcover_sat  # noqa: E402,F401

__all__ = [
    "Capabilities",
    "MinimizerResult",
    "Minimizer",
    "Deadline",
    "make_result",
    "trivial_tree",
    "is_valid",
    "register",
    "get_minimizer",
    "registered_minimizers",
    "availability",
    "available_minimizers",
]
