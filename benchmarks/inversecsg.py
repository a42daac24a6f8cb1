"""The InverseCSG benchmark: synthesize every model, compare with InverseCSG's trees.

Usage::

    python benchmarks/inversecsg.py --data ../shared/benchmarks/inversecsg [--models 011 144 ...]
        [--jobs N] [--timeout S] [--results benchmarks/results/inversecsg.jsonl]

One JSON line per model is appended to the results file as soon as it is done, and
models already there are skipped (resumable). At the end a markdown table (model, our
nodes, InverseCSG's nodes counted by the same counter, ground-truth nodes, relative
volume error, Hausdorff, seconds per stage, optimal parts / parts) is printed and
written beside the results file (``.md``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

# The 50 models the paper counts (README of the data folder).
MODELS = (
    "011 039 041 056 060 067 068 081 082 091 096 101 107 109 112 114 117 123 126 127 128 129 130 131 133 "
    "139 140 142 143 144 145 146 147 148 150 152 153 155 156 157 158 159 160 161 162 167 168 169 170 176"
).split()


def run_model(folder: Path, *, jobs: int, timeout: float, seed: int, volume_samples: int) -> dict:
    from csgsynth.csg.evaluate import node_count
    from csgsynth.csg.scad import read_scad
    from csgsynth.geometry.io import load_mesh
    from csgsynth.metrics import hausdorff_rel, mc_rel_volume_error, rel_volume_error
    from csgsynth.synth.run import synthesize

    row: dict = {"model": folder.name, "seed": seed, "jobs": jobs, "timeout": timeout}
    for name, key in (("sketch_final.scad", "inversecsg_nodes"), ("csg.scad", "ground_truth_nodes")):
        path = folder / name
        if path.exists():
            try:
                row[key] = node_count(read_scad(path))
            except Exception as exc:  # noqa: BLE001 - a reader failure is a reported number, not a crash
                row[key] = None
                row[f"{key}_error"] = f"{type(exc).__name__}: {exc}"
    mesh = load_mesh(folder / "csg_high_res.off")
    start = time.perf_counter()
    result = synthesize(mesh, seed=seed, timeout=timeout, jobs=jobs, volume_samples=volume_samples)
    row["seconds"] = time.perf_counter() - start
    row.update({k: v for k, v in result.metrics.items()})
    row["timing"] = result.info["timing"]
    row["fallback_parts"] = result.fallback_segments
    clock = time.perf_counter()
    for key, compute in (
        ("rel_volume_error", lambda: rel_volume_error(result.tree, mesh)),
        ("hausdorff_rel", lambda: hausdorff_rel(result.tree, mesh, seed=seed)),
        ("mc_rel_volume_error", lambda: mc_rel_volume_error(result.tree, mesh, n=min(volume_samples, 200_000), seed=seed).value),
    ):
        try:
            row[key] = float(compute())
        except Exception as exc:  # noqa: BLE001
            row[key] = None
            row[f"{key}_error"] = f"{type(exc).__name__}: {exc}"
    row["timing"]["metrics"] = time.perf_counter() - clock
    return row


def table(rows: list[dict]) -> str:
    head = ("| model | nodes | InverseCSG | truth | rel. vol. err | Hausdorff | valid | detect+cit s | synth s | "
            "simplify s | total s | optimal / parts |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]

    def fmt(value, spec):
        return "–" if value is None else format(value, spec)

    for r in rows:
        if "error" in r:
            lines.append(f"| {r['model']} | failed: {r['error'][:60]} |" + " |" * 10)
            continue
        t = r.get("timing", {})
        front = sum(v for k, v in t.items() if k not in ("synth", "simplify", "validate", "total", "metrics"))
        lines.append(
            f"| {r['model']} | {r['nodes']} | {fmt(r.get('inversecsg_nodes'), 'd')} | {fmt(r.get('ground_truth_nodes'), 'd')} "
            f"| {fmt(r.get('rel_volume_error'), '.3%')} | {fmt(r.get('hausdorff_rel'), '.3%')} | {r['valid']} "
            f"| {front:.1f} | {t.get('synth', 0):.1f} | {t.get('simplify', 0):.1f} | {t.get('total', 0):.1f} "
            f"| {r['optimal_segments']} / {r['parts']} |"
        )
    done = [r for r in rows if "error" not in r]
    if done:
        ours = sum(r["nodes"] for r in done) / len(done)
        theirs = [r["inversecsg_nodes"] for r in done if r.get("inversecsg_nodes")]
        wall = sum(r["timing"].get("total", 0) for r in done)
        lines.append("")
        lines.append(f"{len(done)} models: mean nodes {ours:.1f} (InverseCSG {sum(theirs) / max(len(theirs), 1):.1f}), "
                     f"above InverseCSG: {sum(r['nodes'] > (r.get('inversecsg_nodes') or 10**9) for r in done)}, "
                     f"valid: {sum(bool(r['valid']) for r in done)}, "
                     f"rel. volume error > 1%: {sum((r.get('rel_volume_error') or 0) > 0.01 for r in done)}, "
                     f"synthesis wall {wall / 60:.1f} min, slowest {max(r['timing'].get('total', 0) for r in done):.0f} s")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=str(REPO.parent / "shared/benchmarks/inversecsg"))
    parser.add_argument("--models", nargs="*", default=None)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--timeout", type=float, default=240.0, help="per-model wall budget (s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--volume-samples", type=int, default=1_000_000)
    parser.add_argument("--results", default=str(REPO / "benchmarks/results/inversecsg.jsonl"))
    args = parser.parse_args(argv)
    data = Path(args.data)
    if not data.is_dir():
        print(f"benchmark data not found: {data}", file=sys.stderr)
        return 2
    results = Path(args.results)
    results.parent.mkdir(parents=True, exist_ok=True)
    known = {}
    if results.exists():
        for line in results.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                known[row["model"]] = row
    models = args.models or list(MODELS)
    for model in models:
        if model in known:
            continue
        print(f"== {model}", file=sys.stderr, flush=True)
        try:
            row = run_model(data / model, jobs=args.jobs, timeout=args.timeout, seed=args.seed,
                            volume_samples=args.volume_samples)
        except Exception as exc:  # noqa: BLE001 - one failed model must not stop the benchmark
            row = {"model": model, "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
        known[model] = row
        with results.open("a") as handle:
            handle.write(json.dumps(row, default=str) + "\n")
        print(f"   {model}: nodes {row.get('nodes')} (InverseCSG {row.get('inversecsg_nodes')}), "
              f"valid {row.get('valid')}, {row.get('seconds', 0):.0f} s", file=sys.stderr, flush=True)
    rows = [known[m] for m in models if m in known]
    text = table(rows)
    print(text)
    results.with_suffix(".md").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
