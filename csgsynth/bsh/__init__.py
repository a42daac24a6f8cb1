"""Boundary-sampled halfspaces (Du et al. 2021): CSG tree <-> halfspaces + boundary samples.

- :mod:`~csgsynth.bsh.arrangement`: the voxel arrangement (cells, faces).
- :mod:`~csgsynth.bsh.patches`: boundary patches for oriented halfspaces, areas, adjacency.
- :mod:`~csgsynth.bsh.extract`: s-t graph cut and beam search (BSH -> cell labels).
- :mod:`~csgsynth.bsh.generate`: sample generation (tree -> BSH).
- :mod:`~csgsynth.bsh.refine`: grid knots where the voxels lose part of the solid.
- :mod:`~csgsynth.bsh.format`: the :class:`Bsh` value and its JSON file.
- :mod:`~csgsynth.bsh.solid`: the extracted solid (points, cell-term tree, voxel mesh).
- :mod:`~csgsynth.bsh.plot2d`: pictures of 2D BSH.
"""

from .format import Bsh, Sample
from .generate import Generation, bsh_from_tree
from .solid import BshSolid, extract_bsh

__all__ = ["Bsh", "Sample", "Generation", "bsh_from_tree", "BshSolid", "extract_bsh"]
