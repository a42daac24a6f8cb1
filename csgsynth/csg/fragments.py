"""OpenSCAD's rule for how many polygon fragments approximate a circle.

Mirrors ``get_fragments_from_r`` of OpenSCAD 2021.01 so that our meshes of a SCAD
program place their vertices where OpenSCAD's do.
"""

from __future__ import annotations

import math

GRID_FINE = 0.00000095367431640625  # OpenSCAD's grid: radii below it get 3 fragments

DEFAULT_FN = 0.0
DEFAULT_FA = 12.0
DEFAULT_FS = 2.0

# OpenSCAD draws a circle with this few fragments as a visible polygon; such round
# primitives are represented exactly as polytopes (planes), not as round solids.
POLYGONAL_MAX_FRAGMENTS = 8


def fragments_from_r(r: float, fn: float = DEFAULT_FN, fs: float = DEFAULT_FS, fa: float = DEFAULT_FA) -> int:
    """Number of fragments OpenSCAD uses for a circle of radius ``r``.

    Parameters
    ----------
    r : float
        Radius.
    fn, fs, fa : float
        The special variables ``$fn``, ``$fs``, ``$fa`` in force.

    Returns
    -------
    fragments : int
        At least 3.
    """
    if r < GRID_FINE:
        return 3
    if fn > 0.0:
        return int(fn) if fn >= 3 else 3
    return int(math.ceil(max(min(360.0 / fa, r * 2 * math.pi / fs), 5)))


__all__ = ["fragments_from_r", "GRID_FINE", "DEFAULT_FN", "DEFAULT_FA", "DEFAULT_FS", "POLYGONAL_MAX_FRAGMENTS"]
