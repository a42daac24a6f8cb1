"""Our synthesis over our surfaces plus InverseCSG's: is a gap to InverseCSG's count the
search or the vocabulary?

For each model, the default problem (front end, seed 0) is synthesized as it is and again
with the surfaces of InverseCSG's shipped ``sketch_final.scad`` leaves that none of ours
stands for (:func:`csgsynth.bench.inversecsg.foreign_surfaces`: their inside differs
from every surface of ours on 3 or more CIT representatives) added to the detected ones
before the auxiliary planes, sampling and CITs. Both trees go through our validity test
on their own problem (every CIT representative, 10^6 seeded volume samples in pure CITs)
and are measured against the mesh. InverseCSG's files are read in place, never copied.

    python benchmarks/their_surfaces.py [--models 130 139 148 169] [--timeout 150] [--jobs 2] [--out benchmarks/results/their_surfaces.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DATA = ROOT.parent / "shared" / "benchmarks" / "inversecsg"
DEFAULT_MODELS = ("011", "123", "130", "139", "148", "169")  # where ours was larger (session 14)


def measure(folder: Path, *, timeout: float, jobs: int, volume_samples: int = 1_000_000) -> dict:
    """One row: nodes, validity and volume error with our surfaces and with theirs added."""
    from csgsynth.bench.inversecsg import benchmark_mesh, foreign_surfaces, tree_validity
    from csgsynth.csg.evaluate import node_count
    from csgsynth.csg.scad import read_scad
    from csgsynth.geometry.frontend import build_problem
    from csgsynth.metrics import rel_volume_error
    from csgsynth.synth.run import synthesize

    mesh = benchmark_mesh(folder)[0]
    theirs = read_scad(folder / "sketch_final.scad")
    row: dict = {"model": folder.name, "inversecsg_nodes": node_count(theirs)}
    front = build_problem(mesh, seed=0)
    extra = foreign_surfaces(theirs, front.problem)
    row["added"] = dict(sorted(Counter(s.kind for s in extra).items()))
    detected = tuple(front.problem.surfaces[: front.stats["detected_surfaces"]])
    variants = {"ours": front.problem}
    if extra:
        variants["with_theirs"] = build_problem(mesh, seed=0, detection=detected + tuple(extra)).problem
    for name, problem in variants.items():
        start = time.perf_counter()
        result = synthesize(problem, seed=0, timeout=timeout, jobs=jobs, volume_samples=0)
        check = tree_validity(result.tree, problem, volume_samples=volume_samples)
        row[name] = {
            "surfaces": len(problem.surfaces), "cits": len(problem.points), "nodes": node_count(result.tree),
            "valid": check["cit_errors"] == 0 and check.get("volume_errors", 0) == 0, **check,
            "rel_volume_error": rel_volume_error(result.tree, mesh), "path": result.metrics.get("path"),
            "seconds": round(time.perf_counter() - start, 1),
        }
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the inversecsg benchmark folder")
    parser.add_argument("--models", nargs="+", default=list(DEFAULT_MODELS))
    parser.add_argument("--timeout", type=float, default=150.0, help="synthesis budget per run, seconds")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--volume-samples", type=int, default=1_000_000)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "their_surfaces.json")
    args = parser.parse_args(argv)
    missing = [m for m in args.models if not (args.data / m / "sketch_final.scad").is_file()]
    if missing:
        print(f"their_surfaces: no benchmark model {' '.join(missing)} under {args.data}", file=sys.stderr)
        return 2
    rows = []
    print(f"{'model':>6} {'InverseCSG':>10} {'ours':>5} {'+theirs':>8}  added                      "
          f"valid  vol.err ours / +theirs   CITs ours / +theirs")
    for model in args.models:
        r = measure(args.data / model, timeout=args.timeout, jobs=args.jobs, volume_samples=args.volume_samples)
        rows.append(r)
        ours, plus = r["ours"], r.get("with_theirs")
        added = ", ".join(f"{v} {k}" for k, v in r["added"].items()) or "none"
        print(f"{model:>6} {r['inversecsg_nodes']:>10} {ours['nodes']:>5} {plus['nodes'] if plus else '–':>8}  "
              f"{added:<26} {ours['valid']!s:>5}/{(plus or ours)['valid']!s:<5} "
              f"{ours['rel_volume_error']:>7.2%} / {(plus or ours)['rel_volume_error']:.2%}"
              f"   {ours['cits']:>6} / {plus['cits'] if plus else '–'}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"timeout": args.timeout, "jobs": args.jobs, "models": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
