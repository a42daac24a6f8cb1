"""Where a synthesized tree's volume error lies: the exact symmetric difference, drawn.

For each model, the committed tree (``benchmarks/results/trees/MODEL.json``) against the
model's mesh: the two halves of the symmetric difference through manifold3d (tree minus
mesh, mesh minus tree; the benchmark's ``rel_volume_error`` is their volume over the
mesh's), each split into its connected pieces. A piece's thickness is estimated as
``2 V / A`` (volume over half its surface area: exact for a flat shell, whatever its
extent), so a skin along a surface shows up as thin however large it is. Printed and
written to JSON: the error, the share of it in pieces thinner than 0.5% of the bounding
box diagonal, and the largest pieces. Drawn (PNG): three axis-aligned sections, each
through the height where the difference's section is largest, and a close-up of the
first; the mesh grey, the tree's outline black, red where the tree reaches beyond the
mesh and blue where the mesh reaches beyond the tree.

    python benchmarks/error_map.py [--models 067] [--trees benchmarks/results/trees] [--out benchmarks/results/error_map]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DATA = ROOT.parent / "shared" / "benchmarks" / "inversecsg"
THIN = 0.005  # of the bounding box diagonal


def pieces(manifold) -> list[dict]:
    """The connected pieces of ``manifold``: volume, surface area, thickness 2 V / A."""
    out = []
    for part in manifold.decompose():
        volume, area = float(part.volume()), float(part.surface_area())
        if volume <= 0:
            continue
        out.append({"volume": volume, "area": area, "thickness": 2.0 * volume / area if area > 0 else 0.0})
    return out


def error_map(model: str, data: Path, trees: Path) -> tuple[dict, dict]:
    """The record of one model and the solids to draw (manifolds: mesh, tree, both halves)."""
    from csgsynth.bench.inversecsg import benchmark_mesh
    from csgsynth.csg.serialize import loads
    from csgsynth.metrics import as_manifold

    mesh, _ = benchmark_mesh(data / model)
    tree = loads((trees / f"{model}.json").read_text())
    tm, mm = as_manifold(tree), as_manifold(mesh)
    reference = float(mm.volume())
    diagonal = float(np.linalg.norm(np.ptp(np.asarray(mesh.vertices, float), axis=0)))
    over, under = tm - mm, mm - tm
    parts = {"tree beyond the mesh": pieces(over), "mesh beyond the tree": pieces(under)}
    total = sum(p["volume"] for ps in parts.values() for p in ps)
    thin = sum(p["volume"] for ps in parts.values() for p in ps if p["thickness"] < THIN * diagonal)
    record = {
        "model": model,
        "rel_volume_error": total / reference,
        "tree_beyond_mesh": sum(p["volume"] for p in parts["tree beyond the mesh"]) / reference,
        "mesh_beyond_tree": sum(p["volume"] for p in parts["mesh beyond the tree"]) / reference,
        "pieces": sum(len(ps) for ps in parts.values()),
        "thin_share": thin / total if total > 0 else 0.0,
        "thin_limit": THIN,
        "median_thickness_rel": float(np.median([p["thickness"] for ps in parts.values() for p in ps]) / diagonal)
        if total > 0 else 0.0,
        "largest": sorted(({"side": side, "volume_rel": p["volume"] / reference, "thickness_rel": p["thickness"] / diagonal}
                           for side, ps in parts.items() for p in ps), key=lambda r: -r["volume_rel"])[:5],
    }
    return record, {"mesh": mm, "tree": tm, "over": over, "under": under}


# Each view turns the model so that the cut axis is z, then maps the section's 2D
# coordinates back to the two remaining model axes.
VIEWS = (("z", (0, 0, 0), lambda p: p, ("x", "y")),
         ("y", (90, 0, 0), lambda p: np.c_[p[:, 0], -p[:, 1]], ("x", "z")),
         ("x", (0, -90, 0), lambda p: np.c_[p[:, 1], -p[:, 0]], ("y", "z")))


def _sections(turned: dict, back, height: float) -> dict[str, list[np.ndarray]]:
    """Each turned solid's section at ``height``, as polygons in the view's model axes."""
    return {key: [back(np.asarray(poly, float)) for poly in solid.slice(height).to_polygons() if len(poly) >= 3]
            for key, solid in turned.items()}


def _worst_height(turned: dict, n: int = 41) -> float:
    """The cut height (along the view's axis) where the difference's section is largest."""
    box = turned["mesh"].bounding_box()
    heights = np.linspace(box[2], box[5], n + 2)[1:-1]
    area = [sum(turned[k].slice(h).area() for k in ("over", "under")) for h in heights]
    return float(heights[int(np.argmax(area))])


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) / 2


def draw(record: dict, solids: dict, path: Path) -> None:
    """Three sections, each through the height where the difference is largest, and a
    close-up of the first: mesh grey, the tree's outline black, red where the tree
    reaches beyond the mesh, blue where the mesh reaches beyond the tree."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    def show(ax, sections, labels, lo, hi, title, mesh_edge, width):
        for key, face, edge in (("mesh", "0.85", mesh_edge), ("over", "tab:red", "none"),
                                ("under", "tab:blue", "none"), ("tree", "none", "black")):
            polys = sections[key]
            if polys:  # one compound path per solid: its holes (clockwise contours) stay empty
                verts = np.concatenate([np.vstack([p, p[:1]]) for p in polys])
                codes = np.concatenate([np.r_[MplPath.MOVETO, np.full(len(p) - 1, MplPath.LINETO), MplPath.CLOSEPOLY]
                                        for p in polys])
                ax.add_patch(PathPatch(MplPath(verts, codes), facecolor=face, edgecolor=edge, linewidth=width))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.set_title(title)

    fig, axes = plt.subplots(1, 4, figsize=(20, 5.4))
    zoom = None
    for ax, (axis, angles, back, labels) in zip(axes, VIEWS):
        turned = {key: solid.rotate(angles) for key, solid in solids.items()}
        height = _worst_height(turned)
        sections = _sections(turned, back, height)
        pts = np.concatenate(sections["mesh"]) if sections["mesh"] else np.zeros((1, 2))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = 0.05 * float((hi - lo).max() or 1.0)
        show(ax, sections, labels, lo - pad, hi + pad,
             f"section {axis} = {height:.3g}" if axis != "y" else f"section y = {-height:.3g}", "none", 0.6)
        errs = sections["over"] + sections["under"]
        if zoom is None and errs:  # a window on the largest piece of the difference in this section
            big = max(errs, key=_area)
            half = 0.08 * float((hi - lo).max())
            zoom = (sections, labels, big[len(big) // 4], half)
    if zoom is not None:
        sections, labels, centre, half = zoom
        show(axes[3], sections, labels, centre - half, centre + half,
             f"close-up of the first section ({2 * half:.2g} wide)", "0.5", 0.8)
    fig.suptitle(f"{record['model']}: volume error {record['rel_volume_error']:.2%} (red: tree beyond the mesh "
                 f"{record['tree_beyond_mesh']:.2%}, blue: mesh beyond the tree {record['mesh_beyond_tree']:.2%}); "
                 f"{record['thin_share']:.0%} of it in pieces thinner than {THIN:.1%} of the diagonal")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--models", nargs="+", default=["067"])
    parser.add_argument("--trees", type=Path, default=ROOT / "benchmarks" / "results" / "trees")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "error_map")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"error_map: benchmark data not found: {args.data} (pass --data)", file=sys.stderr)
        return 2
    missing = [m for m in args.models if not (args.trees / f"{m}.json").exists() or not (args.data / m).is_dir()]
    if missing:
        print(f"error_map: no tree or no model folder for {' '.join(missing)}", file=sys.stderr)
        return 2
    records = []
    print(f"{'model':>6} {'error':>8} {'tree>mesh':>10} {'mesh>tree':>10} {'pieces':>7} {'thin':>6} {'median t':>9}")
    for model in args.models:
        record, solids = error_map(model, args.data, args.trees)
        draw(record, solids, args.out / f"{model}.png")
        records.append(record)
        print(f"{model:>6} {record['rel_volume_error']:>8.3%} {record['tree_beyond_mesh']:>10.3%} "
              f"{record['mesh_beyond_tree']:>10.3%} {record['pieces']:>7d} {record['thin_share']:>6.0%} "
              f"{record['median_thickness_rel']:>9.4%}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "error_map.json").write_text(json.dumps(records, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
