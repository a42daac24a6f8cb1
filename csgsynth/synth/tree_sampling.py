"""Sampling a given CSG tree's halfspaces into a :class:`~csgsynth.problem.Problem`.

Friedrich et al. (5.1, 5.3.1) sample the tree's domain and label every sample by the
tree itself, so every CIT is pure. Two strategies:

``"uniform"``
    Seeded uniform samples in the padded bounding box, plus a few samples in the box
    of every primitive so that small primitives get CITs of their own; one
    representative per CIT (the paper's CIT-based sampling).
``"hierarchical"``
    The paper's octree sampling (5.1.1): the centers of the cells of every level of
    a regular subdivision of the bounding box, coarse to fine, until the cell size
    reaches ``min_cell``.

The atoms of the problem (``meta["atoms"]``) are the tree's own leaves: its bare
surfaces and its solid primitives.
"""

from __future__ import annotations

import numpy as np

from ..csg.evaluate import bounds, inside, primitives, surfaces
from ..csg.solids import Solid
from ..csg.surfaces import Surface
from ..csg.tree import Node
from ..errors import InputError
from ..geometry.cit import cits_from_samples, sign_matrix
from ..problem import Problem

STRATEGIES = ("uniform", "hierarchical")


def tree_domain(tree: Node, margin: float = 0.05) -> np.ndarray:
    """``(2, 3)`` float: the tree's bounding box grown by ``margin`` of its diagonal."""
    box = bounds(tree)
    if box is None or not np.all(np.isfinite(box)) or np.any(box[1] < box[0]):
        # An unbounded or empty tree: fall back on the union of its solids' boxes.
        solid_boxes = [p.bounds() for p in primitives(tree) if isinstance(p, Solid)]
        if not solid_boxes:
            raise InputError("the tree is unbounded and has no solid primitive to bound its domain")
        box = np.array([np.min([b[0] for b in solid_boxes], axis=0), np.max([b[1] for b in solid_boxes], axis=0)])
    pad = margin * float(np.linalg.norm(box[1] - box[0])) + 1e-9
    return np.array([box[0] - pad, box[1] + pad])


def uniform_samples(box: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, 3)`` float: uniform points in ``box``."""
    return box[0] + rng.random((n, 3)) * (box[1] - box[0])


def hierarchical_samples(box: np.ndarray, min_cell: float, max_points: int = 2_000_000) -> np.ndarray:
    """Octree cell centers of every level, coarse to fine (Friedrich et al. 5.1.1).

    Level ``i`` splits each side of ``box`` into ``2**i`` cells; levels are added while
    every cell side is above ``min_cell`` and the total stays within ``max_points``.

    Returns
    -------
    points : (n, 3) float
        Level 0 first.
    """
    if not min_cell > 0:
        raise InputError(f"min_cell must be positive, got {min_cell!r}")
    size = box[1] - box[0]
    levels, total, level = [], 0, 0
    while True:
        cells = 2**level
        count = cells**3
        if level > 0 and (np.any(size / cells <= min_cell) or total + count > max_points):
            break
        ticks = [box[0][d] + (np.arange(cells) + 0.5) * size[d] / cells for d in range(3)]
        grid = np.stack(np.meshgrid(*ticks, indexing="ij"), axis=-1).reshape(-1, 3)
        levels.append(grid)
        total += count
        level += 1
    return np.concatenate(levels)


def tree_atoms(tree: Node, all_surfaces: list) -> dict:
    """``meta["atoms"]`` for a tree: indices of its bare surfaces and of its solids."""
    prims = primitives(tree)
    index = {s: i for i, s in enumerate(all_surfaces)}
    solids = [p for p in prims if isinstance(p, Solid)]
    return {
        "surfaces": [index[p] for p in prims if isinstance(p, Surface)],
        "solids": list(range(len(solids))),
    }


def sample_tree(
    tree: Node,
    *,
    strategy: str = "uniform",
    samples: int = 20_000,
    per_primitive: int = 64,
    min_cell: float | None = None,
    seed: int = 0,
    margin: float = 0.05,
    extra_points=None,
) -> Problem:
    """The CITs of ``tree``'s halfspaces, labelled by the tree.

    Parameters
    ----------
    tree : Node
    strategy : {"uniform", "hierarchical"}
    samples : int
        Uniform samples in the domain (``"uniform"``), or the point budget of the
        octree (``"hierarchical"``).
    per_primitive : int
        Extra uniform samples in each solid primitive's bounding box (``"uniform"``).
    min_cell : float, optional
        Smallest octree cell side; default 1/64 of the longest domain side.
    seed : int
    margin : float
        Domain padding as a fraction of the bounding-box diagonal.
    extra_points : (n, 3) float, optional
        Points sampled as well, e.g. another problem's CIT representatives, so that
        every CIT of that problem is a sample of this one (an optimized tree then
        keeps that problem's labels too).

    Returns
    -------
    Problem
        ``meta`` records the strategy, seed, sample count and the atoms.
    """
    if strategy not in STRATEGIES:
        raise InputError(f"unknown sampling strategy {strategy!r}; use one of {', '.join(STRATEGIES)}")
    if samples < 1:
        raise InputError(f"samples must be positive, got {samples}")
    box = tree_domain(tree, margin)
    rng = np.random.default_rng(seed)
    if strategy == "uniform":
        parts = [uniform_samples(box, samples, rng)]
        for prim in primitives(tree):
            if isinstance(prim, Solid) and per_primitive > 0:
                parts.append(uniform_samples(prim.bounds(), per_primitive, rng))
        points = np.concatenate(parts)
    else:
        cell = float(np.max(box[1] - box[0])) / 64 if min_cell is None else float(min_cell)
        points = hierarchical_samples(box, cell, max_points=samples)
    if extra_points is not None and len(extra_points):
        points = np.concatenate([points, np.asarray(extra_points, float).reshape(-1, 3)])
    surface_list = surfaces(tree)
    if not surface_list:
        raise InputError("the tree has no surfaces to sample")
    signs = sign_matrix(surface_list, points)
    labels = inside(tree, points)
    cits = cits_from_samples(surface_list, points, labels, signs=signs)
    solids = tuple(p for p in primitives(tree) if isinstance(p, Solid))
    return Problem.from_cits(
        surface_list,
        solids,
        cits,
        box,
        meta={
            "source": "tree",
            "strategy": strategy,
            "seed": int(seed),
            "samples": int(len(points)),
            "atoms": tree_atoms(tree, surface_list),
        },
    )


def restrict(problem: Problem, rows: np.ndarray, atoms: dict | None = None) -> Problem:
    """The sub-problem on CITs ``rows`` (bool mask or indices), optionally with new atoms."""
    idx = np.flatnonzero(rows) if np.asarray(rows).dtype == bool else np.asarray(rows, dtype=int)
    meta = dict(problem.meta)
    if atoms is not None:
        meta["atoms"] = atoms
    return Problem(
        surfaces=problem.surfaces,
        solids=problem.solids,
        points=problem.points[idx],
        signs=problem.signs[idx],
        labels=problem.labels[idx],
        counts=problem.counts[idx],
        impurity=problem.impurity[idx],
        segments=problem.segments[idx],
        bbox=problem.bbox,
        meta=meta,
    )


__all__ = [
    "STRATEGIES",
    "tree_domain",
    "uniform_samples",
    "hierarchical_samples",
    "tree_atoms",
    "sample_tree",
    "restrict",
]
