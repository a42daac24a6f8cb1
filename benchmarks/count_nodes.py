"""Node counts of InverseCSG's shipped ``sketch_final.scad`` trees, read by csgsynth.

Counts every one of the 50 benchmark models with csgsynth's own SCAD reader and
``node_count`` (leaves + boolean operators, bounding-box clip cube included) and
prints them beside the independent counts in ``published.json``; the mean is about 122.
With ``--errors``, also each tree's relative volume error against the model's mesh,
read as OpenSCAD draws it (``$fn = 12`` polygons) and with round primitives meshed finely
(:func:`csgsynth.bench.inversecsg.inversecsg_tree_errors`): how close the counted
trees are to the shapes they stand for. With ``--cits``, each tree against our own
problem of its model (the default front end, seed 0): our validity test, the CIT
representatives it misclassifies and, of 10^6 seeded points in pure CITs, those it
classifies against their CIT's label (:func:`csgsynth.bench.inversecsg.tree_validity`;
our trees pass it by construction).

    python benchmarks/count_nodes.py [--data ../shared/benchmarks/inversecsg] [--out benchmarks/results/count_nodes.json] [--errors] [--cits]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from csgsynth.csg.evaluate import leaf_count, node_count
from csgsynth.csg.scad import read_scad

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DATA = ROOT.parent / "shared" / "benchmarks" / "inversecsg"


def count_models(data: Path) -> list[dict]:
    """One row per model: ``model, leaves, ops, nodes, published, seconds``."""
    published_path = data.parent / "published.json"
    published = json.loads(published_path.read_text())["inversecsg_2018"]["sketch_final_nodes"]
    rows = []
    for model in sorted(published):
        start = time.perf_counter()
        tree = read_scad(data / model / "sketch_final.scad")
        seconds = time.perf_counter() - start
        nodes, leaves = node_count(tree), leaf_count(tree)
        rows.append({"model": model, "leaves": leaves, "ops": nodes - leaves, "nodes": nodes,
                     "published": published[model]["nodes"], "read_seconds": round(seconds, 4)})
    return rows


def add_volume_errors(rows: list[dict], data: Path) -> None:
    """``rel_volume_error`` and ``rel_volume_error_round`` of each row's tree against its mesh."""
    import trimesh

    from csgsynth.bench.inversecsg import inversecsg_tree_errors

    for r in rows:
        mesh = trimesh.load(data / r["model"] / "csg_high_res.off", process=False, force="mesh")
        errors = inversecsg_tree_errors(data / r["model"], mesh)
        r["rel_volume_error"] = errors.get("inversecsg_rel_volume_error")
        r["rel_volume_error_round"] = errors.get("inversecsg_rel_volume_error_round")


def add_validity(rows: list[dict], data: Path) -> None:
    """:func:`~csgsynth.bench.inversecsg.tree_validity` of each row's tree on our problem."""
    from csgsynth.bench.inversecsg import benchmark_mesh, tree_validity
    from csgsynth.geometry.frontend import build_problem

    for r in rows:
        start = time.perf_counter()
        problem = build_problem(benchmark_mesh(data / r["model"])[0], seed=0).problem
        r.update(tree_validity(read_scad(data / r["model"] / "sketch_final.scad"), problem))
        r["cit_seconds"] = round(time.perf_counter() - start, 2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the inversecsg benchmark folder")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "count_nodes.json")
    parser.add_argument("--errors", action="store_true",
                        help="also the trees' volume errors against the meshes (about a minute)")
    parser.add_argument("--cits", action="store_true",
                        help="also each tree on our problem of its model: misclassified CITs (a few minutes)")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"count_nodes: no benchmark data at {args.data}", file=sys.stderr)
        return 2
    rows = count_models(args.data)
    if args.errors:
        add_volume_errors(rows, args.data)
    if args.cits:
        add_validity(rows, args.data)
    def pct(value) -> str:
        return "–" if value is None else f"{value:.2%}"

    errors = (" vol.err($fn) vol.err(round)" if args.errors else "") + ("   wrong CITs  wrong volume samples" if args.cits else "")
    print(f"{'model':>6} {'leaves':>7} {'ops':>5} {'nodes':>6} {'published':>9}  match{errors}")
    for r in rows:
        match = "yes" if r["nodes"] == r["published"] else "NO"
        extra = f" {pct(r['rel_volume_error']):>12} {pct(r['rel_volume_error_round']):>14}" if args.errors else ""
        if args.cits:
            extra += f" {r['cit_errors']:>5} / {r['cits']:<5} {r['volume_errors']:>7} / {r['volume_checked']:<7}"
        print(f"{r['model']:>6} {r['leaves']:>7} {r['ops']:>5} {r['nodes']:>6} {r['published']:>9}  {match:>5}{extra}")
    mean = sum(r["nodes"] for r in rows) / len(rows)
    mean_published = sum(r["published"] for r in rows) / len(rows)
    matches = sum(r["nodes"] == r["published"] for r in rows)
    print(f"mean nodes {mean:.2f} (published {mean_published:.2f}); {matches}/{len(rows)} models match; "
          f"read time {sum(r['read_seconds'] for r in rows):.2f} s")
    if args.errors:
        for key in ("rel_volume_error", "rel_volume_error_round"):
            off = [r["model"] for r in rows if (r[key] or 0) > 0.01]
            print(f"{key}: > 1% on {len(off)} models: {' '.join(off)}")
    if args.cits:
        exact = [r["model"] for r in rows if r["cit_errors"] == 0 and r["volume_errors"] == 0]
        print(f"valid on our problem (every CIT and volume sample): {len(exact)} of {len(rows)} models: {' '.join(exact)}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    summary = {"models": rows, "mean_nodes": mean, "mean_published": mean_published, "matches": matches}
    args.out.write_text(json.dumps(summary, indent=1) + "\n")
    return 0 if matches == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
