"""Proven lower bounds on the node count of the benchmark models, beside ours and InverseCSG's.

For each model, our problem of it (the default front end, seed 0, the problem the
benchmark synthesizes from) and :func:`csgsynth.synth.bound.node_lower_bound`: CEGIS
over every box, capped cylinder, solid candidate and halfspace the problem's surfaces
bound, deepening from two leaves up to one leaf less than our tree
(``benchmarks/results/trees``). Each refuted leaf count ``L`` proves that no tree with
``2L - 1`` nodes or fewer over that vocabulary classifies every CIT as labelled; when
all are refuted, our tree is minimal over the vocabulary. The table says whether
InverseCSG's count (its ``sketch_final.scad``, our counter) is among the refuted ones:
then no tree of its size over our surfaces is valid on the shape.

By default the models where InverseCSG's tree is smaller than ours. Rows of models
not run again stay in ``--out``.

    python benchmarks/lower_bound.py [--data ../shared/benchmarks/inversecsg] [--models 011 169 | all]
        [--time 600] [--trees benchmarks/results/trees] [--out benchmarks/results/lower_bound.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DATA = ROOT.parent / "shared" / "benchmarks" / "inversecsg"


def bound_model(folder: Path, ours: int, *, time_limit: float, seed: int = 0) -> dict:
    """One row: the vocabulary, the proven bound, when InverseCSG's count was refuted."""
    import numpy as np

    from csgsynth.bench.inversecsg import benchmark_mesh
    from csgsynth.csg.evaluate import inside, node_count
    from csgsynth.csg.scad import read_scad
    from csgsynth.errors import InputError
    from csgsynth.geometry.frontend import build_problem
    from csgsynth.synth.bound import node_lower_bound, solid_vocabulary

    row: dict = {"model": folder.name, "ours": ours, "inversecsg": node_count(read_scad(folder / "sketch_final.scad")),
                 "time_limit": time_limit}
    start = time.perf_counter()
    problem = build_problem(benchmark_mesh(folder)[0], seed=seed).problem
    row["cits"] = len(problem.labels)
    try:
        vocab = solid_vocabulary(problem)
    except InputError as exc:
        row.update(status="not attempted", reason=str(exc), seconds=round(time.perf_counter() - start, 2))
        return row
    row["columns"] = vocab.values.shape[1]
    # leaves L with 2L - 1 < ours
    bound = node_lower_bound(problem, ours // 2, time_limit=time_limit, seed=seed, vocabulary=vocab)
    row.update(lower_leaves=bound.leaves, lower_nodes=bound.nodes, samples=bound.samples,
               status={"found": "smaller tree found", "proven": "ours minimal"}.get(bound.status, "timeout"),
               inversecsg_refuted=row["inversecsg"] < bound.nodes,
               inversecsg_refuted_after=bound.refuted.get((row["inversecsg"] + 1) // 2),  # its leaves, 2L - 1 nodes
               refuted=bound.refuted, seconds=round(time.perf_counter() - start, 2))
    if bound.found is not None:
        row["found_nodes"] = node_count(bound.found)
        row["found_cit_errors"] = int(np.sum(inside(bound.found, problem.points) != problem.labels))
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the inversecsg benchmark folder")
    parser.add_argument("--trees", type=Path, default=ROOT / "benchmarks" / "results" / "trees",
                        help="our trees, one MODEL.json each (the benchmark's)")
    parser.add_argument("--models", nargs="*", default=None,
                        help="model names, or 'all' (default: where InverseCSG's count is below ours)")
    parser.add_argument("--time", type=float, default=600.0, help="seconds of CEGIS per model")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "lower_bound.json")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"lower_bound: no benchmark data at {args.data}", file=sys.stderr)
        return 2
    from csgsynth.csg.evaluate import node_count
    from csgsynth.csg.scad import read_scad
    from csgsynth.csg.serialize import loads

    ours = {p.stem: node_count(loads(p.read_text())) for p in sorted(args.trees.glob("*.json"))}
    if not ours:
        print(f"lower_bound: no trees in {args.trees}", file=sys.stderr)
        return 2
    if args.models in (None, []):
        models = [m for m in ours if (args.data / m / "sketch_final.scad").exists()
                  and node_count(read_scad(args.data / m / "sketch_final.scad")) < ours[m]]
    elif args.models == ["all"]:
        models = list(ours)
    else:
        missing = [m for m in args.models if m not in ours]
        if missing:
            print(f"lower_bound: no tree for {' '.join(missing)} in {args.trees}", file=sys.stderr)
            return 2
        models = args.models
    rows: list[dict] = []

    def save() -> None:
        """After every model, so an interrupted run keeps what it measured; the file's
        rows of other models stay (each row records its time limit)."""
        done = {r["model"] for r in rows}
        kept = [] if not args.out.exists() else [
            r for r in json.loads(args.out.read_text()).get("models", []) if r["model"] not in done]
        args.out.parent.mkdir(parents=True, exist_ok=True)
        merged = sorted(kept + rows, key=lambda r: r["model"])
        args.out.write_text(json.dumps({"models": merged}, indent=1) + "\n")

    print(f"{'model':>6} {'ours':>5} {'InvCSG':>6} {'CITs':>5} {'vocab':>6} {'proven >=':>9}  {'InvCSG refuted':>14}  status")
    for m in models:
        r = bound_model(args.data / m, ours[m], time_limit=args.time)
        rows.append(r)
        refuted = "–" if "lower_nodes" not in r else (f"yes ({r['inversecsg_refuted_after'] or 0:.1f} s)" if r["inversecsg_refuted"] else "no")
        print(f"{m:>6} {r['ours']:>5} {r['inversecsg']:>6} {r['cits']:>5} {r.get('columns', '–'):>6} "
              f"{r.get('lower_nodes', '–'):>9}  {refuted:>14}  {r['status']} ({r['seconds']:.0f} s)", flush=True)
        save()
    return 0


if __name__ == "__main__":
    sys.exit(main())
