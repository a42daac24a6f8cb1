"""BSH round trip on the InverseCSG trees: tree -> samples -> BSH JSON -> extraction -> IoU.

For every tree: generate samples (csgsynth.bsh.generate), write and re-read the BSH
JSON, extract it from scratch (csgsynth.bsh.solid), and compare the extracted solid
with the tree by Monte Carlo (uniform points in the tree's bounds, seeded). The table
has the paper's Table 1 columns: samples against components (lower bound) and
patches (upper bound), and ``ref``: the grid refinements the generation made
(csgsynth.bsh.refine; the rows also record the estimated lost volume and the voxels).

Usage::

    python benchmarks/bsh.py [--data DIR] [--trees DIR] [--models 144 011 ...]
        [--resolution 64] [--points 100000] [--seed 0] [--timeout 120]
        [--out benchmarks/results/bsh.json]

Without ``--trees`` it runs every ``csg.scad`` (ground truth: the 9 numbered models
and 26 extras) and every ``sketch_final.scad`` (InverseCSG's outputs, a stand-in for
our own synthesized trees) under ``--data``. With ``--trees DIR`` it runs every
``*.scad`` / ``*.json`` tree in DIR instead.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from csgsynth.bsh.format import Bsh  # noqa: E402
from csgsynth.bsh.generate import bsh_from_tree  # noqa: E402
from csgsynth.bsh.solid import extract_bsh  # noqa: E402
from csgsynth.csg.evaluate import bounds, inside, surfaces  # noqa: E402

DEFAULT_DATA = ROOT.parent / "shared/benchmarks/inversecsg"
PUBLISHED = ROOT.parent / "shared/benchmarks/published.json"


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout()


def read_tree(path: Path):
    try:
        from csgsynth.csg.treeio import read_tree as reader  # developer A's reader (.scad/.json)
    except ImportError:
        from csgsynth.csg.scad import read_scad as reader
    return reader(path)


def tree_files(args) -> list[tuple[str, str, Path]]:
    if args.trees:
        folder = Path(args.trees)
        return [
            (p.stem, "trees", p)
            for p in sorted(folder.iterdir())
            if p.suffix in (".scad", ".json") and (not args.models or p.stem in args.models)
        ]
    data = Path(args.data)
    rows = []
    for name in [f"{s}.scad" for s in args.sources]:
        for p in sorted(data.glob(f"*/{name}")):
            if args.models and p.parent.name not in args.models:
                continue
            rows.append((p.parent.name, name.split(".")[0], p))
    return rows


def iou(tree, solid, points: int, seed: int) -> float:
    box = bounds(tree)
    rng = np.random.default_rng(seed)
    pts = rng.uniform(box[0], box[1], size=(points, 3))
    a = inside(tree, pts)
    b = solid.inside(pts)
    union = int(np.count_nonzero(a | b))
    return float(np.count_nonzero(a & b) / union) if union else 1.0


def run_one(path: Path, args) -> dict:
    tree = read_tree(path)
    start, cpu = time.perf_counter(), time.process_time()
    gen = bsh_from_tree(tree, resolution=args.resolution, beam_width=args.beam)
    t_gen, c_gen = time.perf_counter() - start, time.process_time() - cpu
    text = gen.bsh.dumps()
    start, cpu = time.perf_counter(), time.process_time()
    solid = extract_bsh(Bsh.from_json(json.loads(text)), beam_width=args.beam)
    t_ext, c_ext = time.perf_counter() - start, time.process_time() - cpu
    return {
        "surfaces": len(surfaces(tree)),
        "halfspaces": len(gen.bsh.halfspaces),
        "components": gen.components,
        "patches": gen.patches,
        "samples": len(gen.bsh.samples),
        "reproduced": gen.reproduced,
        "iou": round(iou(tree, solid, args.points, args.seed), 5),
        "cells": solid.arrangement.n_cells,
        "voxels": solid.arrangement.grid.size,
        "lost_fraction": None if gen.lost_fraction is None else round(gen.lost_fraction, 5),
        "refinements": gen.refinements,
        "seconds_generate": round(t_gen, 3),
        "seconds_extract": round(t_ext, 3),
        "seconds": round(t_gen + t_ext, 3),
        "cpu_seconds": round(c_gen + c_ext, 3),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(DEFAULT_DATA))
    parser.add_argument("--trees", help="a directory of our synthesized trees (.scad/.json) instead of --data")
    parser.add_argument("--models", nargs="*", help="model folder names to run (default all)")
    parser.add_argument("--sources", nargs="*", default=["csg", "sketch_final"], choices=["csg", "sketch_final"])
    parser.add_argument("--merge", nargs="*", help="only merge these result JSON files into --out")
    parser.add_argument("--resolution", type=int, default=64)
    parser.add_argument("--beam", type=int, default=1)
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=120, help="CPU seconds per model")
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/bsh.json"))
    parser.add_argument("--figures", help="only draw the 2D pictures of the paper's cases into this folder")
    args = parser.parse_args(argv)
    if args.merge:
        rows = [r for f in args.merge for r in json.loads(Path(f).read_text())["rows"]]
        _write(args, rows)
        _summary(rows)
        return 0
    if args.figures:
        figures(Path(args.figures))
        return 0
    if not args.trees and not Path(args.data).is_dir():
        print(f"no benchmark data at {args.data}", file=sys.stderr)
        return 2
    rows = []
    # CPU-time limit: the machine is shared, wall-clock time depends on its load.
    signal.signal(signal.SIGPROF, _alarm)
    header = f"{'model':>22} {'source':>12} {'hs':>4} {'comp':>5} {'patch':>6} {'samp':>5} {'IoU':>7} {'sec':>7} {'cpu':>7} {'ref':>3}"
    print(header)
    for name, source, path in tree_files(args):
        row = {"model": name, "source": source}
        signal.setitimer(signal.ITIMER_PROF, args.timeout)
        try:
            row.update(run_one(path, args))
        except _Timeout:
            row["error"] = f"timeout after {args.timeout} CPU s"
        except Exception as exc:  # a benchmark records failures and goes on
            row["error"] = f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
        finally:
            signal.setitimer(signal.ITIMER_PROF, 0)
        rows.append(row)
        if "error" in row:
            print(f"{name:>22} {source:>12}  ERROR {row['error']}", flush=True)
        else:
            print(
                f"{name:>22} {source:>12} {row['halfspaces']:>4} {row['components']:>5} {row['patches']:>6} "
                f"{row['samples']:>5} {row['iou']:>7.4f} {row['seconds']:>7.2f} {row['cpu_seconds']:>7.2f} {row['refinements']:>3}",
                flush=True,
            )
        _write(args, rows)
    _summary(rows)
    return 0


def figures(folder: Path) -> None:
    """The 2D illustrative cases (orientation, island, tangential contact) as PNGs."""
    from csgsynth.bsh.extract import extract
    from csgsynth.bsh.format import Sample
    from csgsynth.bsh.plot2d import save_png
    from csgsynth.bsh.solid import BshSolid, sampled_graph
    from csgsynth.csg.surfaces import Cylinder, Plane

    folder.mkdir(parents=True, exist_ok=True)
    box = [[-1.6, -1.2, 0.0], [1.6, 1.2, 0.0]]
    a, b = Cylinder((-0.4, 0, 0), (0, 0, 1), 1.0), Cylinder((0.4, 0, 0), (0, 0, 1), 1.0)
    panels = []
    for sample_b, title in ((Sample((1.4, 0, 0), 1, 1), "B sampled +1: A u B"), (Sample((-0.6, 0, 0), 1, -1), "B sampled -1: A - B")):
        bsh = Bsh([a, b], [Sample((-1.4, 0, 0), 0, 1), sample_b], bbox=box, resolution=64, dims=2)
        panels.append((bsh, extract_bsh(bsh), title))
    save_png(folder / "orientation.png", panels, force=True)

    planes = [Plane((-1, 0, 0), 0), Plane((1, 0, 0), 1), Plane((-1, 0, 0), -2), Plane((1, 0, 0), 3), Plane((0, -1, 0), 0), Plane((0, 1, 0), 1)]
    samples = [Sample((0, 0.5, 0), 0, 1), Sample((1, 0.5, 0), 1, 1), Sample((2, 0.5, 0), 2, 1), Sample((3, 0.5, 0), 3, 1), Sample((0.5, 0, 0), 4, 1), Sample((0.5, 1, 0), 5, 1)]
    bsh = Bsh(planes, samples, bbox=[[-0.5, -0.5, 0], [3.5, 1.5, 0]], resolution=64, dims=2)
    sg = sampled_graph(bsh)
    cut = extract(sg.graph, sg.sample_patch, sg.sample_halfspace, max_steps=0)
    searched = extract(sg.graph, sg.sample_patch, sg.sample_halfspace)
    save_png(
        folder / "island.png",
        [(bsh, BshSolid(sg.graph, cut.labels), "graph cut: islands on top/bottom"), (bsh, BshSolid(sg.graph, searched.labels), "beam search (K=1)")],
        force=True,
    )

    panels = []
    for r in (1.03, 0.97):
        lines = [Plane((0, -1, 0), 0), Plane((-1, 0, 0), 0), Plane((1, 0, 0), 2), Plane((0, 1, 0), 2)]
        t = np.deg2rad(225)
        samples = [Sample((1.5, 0, 0), 0, 1), Sample((0, 1.5, 0), 1, 1), Sample((2, 1, 0), 2, 1), Sample((1, 2, 0), 3, 1)]
        samples.append(Sample((1 + r * np.cos(t), 1 + r * np.sin(t), 0), 4, 1))
        bsh = Bsh(lines + [Cylinder((1, 1, 0), (0, 0, 1), r)], samples, bbox=[[-0.2, -0.2, 0], [2.2, 2.2, 0]], resolution=64, dims=2)
        panels.append((bsh, extract_bsh(bsh), f"arc r = {r}: {'crosses' if r > 1 else 'misses'} the lines"))
    save_png(folder / "tangential.png", panels, force=True)


def _summary(rows: list[dict], quiet: bool = False) -> dict:
    out = {}
    for source in sorted({r["source"] for r in rows}):
        ok = [r for r in rows if r["source"] == source and "error" not in r]
        n = len([r for r in rows if r["source"] == source])
        if not ok:
            continue
        ious = np.array([r["iou"] for r in ok])
        timed = [r for r in ok if "cpu_seconds" in r]
        secs = np.array([r["cpu_seconds"] for r in timed]) if timed else np.array([np.nan])
        out[source] = {
            "models": n,
            "completed": len(ok),
            "iou_min": float(ious.min()),
            "iou_at_least_0.99": int(np.count_nonzero(ious >= 0.99)),
            "cpu_timed": len(timed),
            "cpu_seconds_median": float(np.median(secs)),
            "cpu_seconds_max": float(secs.max()),
            "within_10_cpu_s": int(np.count_nonzero(secs <= 10)),
            "samples_between_bounds": int(sum(r["components"] <= r["samples"] <= r["patches"] for r in ok)),
            "refined": int(sum(r.get("refinements", 0) > 0 for r in ok)),
        }
        if not quiet:
            print(f"{source}: {json.dumps(out[source])}")
    return out


def _write(args, rows: list[dict]) -> None:
    published = json.loads(PUBLISHED.read_text()).get("bsh_2021") if PUBLISHED.exists() else None
    doc = {
        "settings": {"resolution": args.resolution, "beam_width": args.beam, "points": args.points, "seed": args.seed},
        "summary": _summary(rows, quiet=True),
        "rows": rows,
        "published_bsh_2021": published,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(out)


if __name__ == "__main__":
    sys.exit(main())
