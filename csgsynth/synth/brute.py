"""Brute-force reference: the smallest tree over given literals that fits labelled points.

Enumerates the functions (as bitmasks over the samples) that trees of ``1, 2, ...``
leaves compute with union, intersection and difference, keeping each function at the
first (smallest) leaf count that reaches it. It is exponential and meant as the test
oracle for the encodings and the minimizers on small problems (a dozen literals,
dozens of samples, up to about 6 leaves).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..csg.tree import Difference, Intersection, Node, Union
from ..errors import InputError


@dataclass(frozen=True)
class BruteResult:
    """``leaves`` of the smallest fitting tree (``2 * leaves - 1`` nodes) and one such tree."""

    leaves: int
    tree: Node


def smallest_tree(nodes, values, labels, max_leaves: int = 6, max_functions: int = 2_000_000) -> BruteResult | None:
    """The smallest tree over ``nodes`` whose value at every sample equals its label.

    Parameters
    ----------
    nodes : sequence of Node, length c
        Leaf choices, each counting one leaf.
    values : (m, c) bool
        Each leaf's value at each sample.
    labels : (m,) bool
    max_leaves : int
    max_functions : int
        Guard against runaway enumeration; InputError past it.

    Returns
    -------
    BruteResult or None
        None if no tree of at most ``max_leaves`` leaves fits.
    """
    vals = np.asarray(values, bool)
    lab = np.asarray(labels, bool)
    if vals.ndim != 2 or vals.shape != (len(lab), len(nodes)):
        raise InputError(f"values must be ({len(lab)}, {len(nodes)}), got {vals.shape}")
    weights = [1 << p for p in range(len(lab))]
    full = (1 << len(lab)) - 1
    to_mask = lambda col: sum(w for w, bit in zip(weights, col) if bit)  # noqa: E731
    target = to_mask(lab)
    recipe: dict[int, tuple] = {}
    levels: list[list[int]] = [[]]
    first = []
    for j in range(len(nodes)):
        mask = to_mask(vals[:, j])
        if mask not in recipe:
            recipe[mask] = ("leaf", j)
            first.append(mask)
    levels.append(first)
    for leaves in range(1, max_leaves + 1):
        if leaves > 1:
            level = []
            for left in range(1, leaves // 2 + 1):
                right = leaves - left
                for x in levels[left]:
                    for y in levels[right]:
                        for op, mask in (("union", x | y), ("intersection", x & y),
                                         ("difference", x & ~y & full), ("reverse_difference", y & ~x & full)):
                            if mask not in recipe:
                                recipe[mask] = (op, x, y)
                                level.append(mask)
                if len(recipe) > max_functions:
                    raise InputError(f"brute force passed {max_functions} functions; use a smaller problem")
            levels.append(level)
        if target in recipe:
            return BruteResult(leaves, _build(recipe, target, tuple(nodes)))
    return None


def _build(recipe: dict, mask: int, nodes: tuple) -> Node:
    entry = recipe[mask]
    if entry[0] == "leaf":
        return nodes[entry[1]]
    op, x, y = entry
    a, b = _build(recipe, x, nodes), _build(recipe, y, nodes)
    if op == "union":
        return Union(a, b)
    if op == "intersection":
        return Intersection(a, b)
    if op == "difference":
        return Difference(a, b)
    return Difference(b, a)


__all__ = ["BruteResult", "smallest_tree"]
