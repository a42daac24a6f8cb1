"""Algorithm 1 of InverseCSG: the union of the positive CITs.

Each positive CIT is the intersection of its literals (a surface's halfspace or its
complement, by the CIT's sign vector); their union reproduces the labels of every CIT
exactly. It is always valid and usually huge: the fallback of divide and conquer and
the describability check of the front end.
"""

from __future__ import annotations

import numpy as np

from ..csg.surfaces import Plane
from ..csg.tree import Complement, Intersection, Leaf, Node, Union
from ..problem import Problem


def literal(surface, inside: bool) -> Node:
    """The halfspace of ``surface`` (``inside``) or its complement, as a tree node.

    A plane's complement is written as the flipped plane, a single leaf.
    """
    if inside:
        return Leaf(surface)
    if isinstance(surface, Plane):
        return Leaf(surface.flipped())
    return Complement(Leaf(surface))


def cit_term(surfaces, sign_row: np.ndarray) -> Node:
    """The intersection term of one sign vector over ``surfaces``."""
    return Intersection(*(literal(s, bool(b)) for s, b in zip(surfaces, sign_row)))


def naive_tree(problem: Problem, indices: np.ndarray | None = None) -> Node:
    """Union of the positive CITs of ``problem`` (or of the positive ``indices``).

    Parameters
    ----------
    problem : Problem
    indices : (p,) int, optional
        Which CITs to cover; default every positive CIT.

    Returns
    -------
    tree : Node
        ``Union()`` (empty) if there is nothing to cover.
    """
    chosen = problem.positive if indices is None else np.asarray(indices, dtype=int)
    rows = {bytes(np.packbits(problem.signs[i])): problem.signs[i] for i in chosen}
    return Union(*(cit_term(problem.surfaces, rows[k]) for k in sorted(rows)))


__all__ = ["literal", "cit_term", "naive_tree"]
