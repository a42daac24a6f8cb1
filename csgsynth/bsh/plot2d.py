"""Pictures of 2D BSH: halfspace boundaries, samples with their orientation, the solid.

The extracted region is drawn as its inside voxels; each sample gets a tick along
the solid's outward normal (the paper's Figure 2 convention).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..csg.surfaces import Cylinder, Plane
from ..errors import InputError
from .format import Bsh
from .solid import BshSolid

_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")


def _outward(surface, point: np.ndarray, orientation: int, step: float) -> np.ndarray:
    """Unit outward normal of the solid at a sample (numerical gradient of ``f``)."""
    e = np.eye(3)[:2] * step * 1e-3
    grad = np.array([surface.f((point + d)[None])[0] - surface.f((point - d)[None])[0] for d in e])
    norm = np.linalg.norm(grad)
    return orientation * grad / norm if norm > 0 else np.zeros(2)


def plot_bsh(bsh: Bsh, solid: BshSolid | None = None, *, ax=None, title: str | None = None):
    """Draw a 2D BSH (and its extracted solid) on a matplotlib axis; return the axis."""
    if bsh.dims != 2:
        raise InputError(f"plot_bsh draws 2D BSH only, this one has dims = {bsh.dims}")
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(4, 4), dpi=100)
    lo, hi = bsh.bbox[0, :2], bsh.bbox[1, :2]
    if solid is not None:
        grid = solid.arrangement.grid
        occupied = solid.labels[solid.arrangement.voxel_cell].reshape(grid.shape)[:, :, 0]
        ax.pcolormesh(grid.edges[0], grid.edges[1], occupied.T, cmap="Greys", vmin=0, vmax=2.5, shading="flat")
    diag = float(np.linalg.norm(hi - lo))
    for i, h in enumerate(bsh.halfspaces):
        color = _COLORS[i % len(_COLORS)]
        if isinstance(h, Plane):
            n = np.asarray(h.normal[:2])
            t = np.array([-n[1], n[0]])
            base = n * h.offset
            ends = np.array([base - t * diag, base + t * diag])
            ax.plot(ends[:, 0], ends[:, 1], color=color, lw=1, alpha=0.8)
        elif isinstance(h, Cylinder):
            ax.add_patch(plt.Circle(h.point[:2], h.radius, fill=False, color=color, lw=1, alpha=0.8))
    for s in bsh.samples:
        color = _COLORS[s.halfspace % len(_COLORS)]
        p = np.asarray(s.point)
        out = _outward(bsh.halfspaces[s.halfspace], p, s.orientation, diag)
        ax.plot(*p[:2], "o", color=color, ms=5, mec="black", mew=0.5)
        tick = np.array([p[:2], p[:2] + out * 0.06 * diag])
        ax.plot(tick[:, 0], tick[:, 1], color=color, lw=2)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def save_png(path: str | Path, panels, *, force: bool = False) -> Path:
    """Write side-by-side panels ``[(bsh, solid, title), ...]`` to a PNG file."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ..output import atomic_output

    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.4), dpi=90, squeeze=False)
    for ax, (bsh, solid, title) in zip(axes[0], panels):
        plot_bsh(bsh, solid, ax=ax, title=title)
    fig.tight_layout()
    with atomic_output(path, force) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return Path(path)


__all__ = ["plot_bsh", "save_png"]
