"""Problems with a known answer, built from CSG trees (for tests and benchmarks)."""

from __future__ import annotations

import numpy as np

from ..csg.evaluate import bounds, inside, surfaces
from ..csg.solids import Solid
from ..csg.tree import Leaf, Node, walk
from ..errors import InputError
from ..geometry.cit import cits_from_samples
from ..problem import Problem


def problem_from_tree(tree: Node, *, n: int, seed: int, extra_solids=(), extra_surfaces=(), margin: float = 0.1) -> Problem:
    """The CIT problem of ``tree`` from ``n`` uniform samples in its padded bounding box.

    Parameters
    ----------
    tree : Node
        A bounded tree; its surfaces (solids expanded) are the problem's surfaces and
        its solid leaves, then ``extra_solids``, the candidate solids.
    n : int
        Volume samples.
    seed : int
    extra_solids : sequence of Solid
        Distractor candidates; their halfspaces are added to the surfaces.
    extra_surfaces : sequence of Surface
        Distractor surfaces.
    margin : float
        Padding of the bounding box, as a fraction of its diagonal.

    Returns
    -------
    Problem
        Unsegmented (every segment id -1); ``meta["samples"] = n``.
    """
    box = bounds(tree)
    if box is None or not np.all(np.isfinite(box)):
        raise InputError("problem_from_tree needs a bounded, non-empty tree")
    pad = margin * float(np.linalg.norm(box[1] - box[0]))
    lo, hi = box[0] - pad, box[1] + pad
    rng = np.random.default_rng(seed)
    points = rng.uniform(lo, hi, (int(n), 3))
    labels = inside(tree, points)
    solids = list(dict.fromkeys([node.primitive for node in walk(tree) if isinstance(node, Leaf) and isinstance(node.primitive, Solid)] + list(extra_solids)))
    surf = list(dict.fromkeys(list(surfaces(tree)) + [h for s in extra_solids for h in s.halfspaces()] + list(extra_surfaces)))
    cits = cits_from_samples(surf, points, labels)
    return Problem.from_cits(surf, solids, cits, np.array([lo, hi]), meta={"samples": int(n), "seed": int(seed)})


__all__ = ["problem_from_tree"]
