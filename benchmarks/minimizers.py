"""Remaining-solid minimizers compared (Friedrich et al. 2020, Tables 1-2).

Parts (each appends one JSON line per run to ``benchmarks/results/minimizers.<part>.jsonl``
and skips runs already there, so an interrupted run resumes):

``inflated``
    Ground-truth trees (the benchmark's ``csg.scad`` files and ``examples/*.scad``),
    inflated with the paper's data-set 1 and data-set 2 settings, optimized by the
    pipeline with every minimizer; also every minimizer run directly on the inflated
    tree's whole CIT problem (no decomposition: the size the paper's Table 2 times).
``shipped``
    The 50 ``sketch_final.scad`` trees InverseCSG ships, optimized by the pipeline.
``qubo``
    Set-cover instances (raw prime charts with at most 60 primes) from random windows
    of every tree's CIT problem: simulated annealing against the exact optimum.
``table2``
    The direct runs of the four Table 2 pairs (``TABLE2_PAIRS``, data set 1) again,
    ``--runs`` times each on an otherwise idle machine, the median kept
    (``minimizers.table2.jsonl``; the report prefers it to the single timing of the
    ``inflated`` part, which runs next to the pipeline and is noisier).
``report``
    Reads the JSON lines and writes ``benchmarks/results/minimizers.json``,
    ``minimizers.md`` and ``minimizers.png``.

Usage::

    python benchmarks/minimizers.py inflated --data ../shared/benchmarks/inversecsg
    python benchmarks/minimizers.py shipped --data ../shared/benchmarks/inversecsg
    python benchmarks/minimizers.py table2 --runs 5
    python benchmarks/minimizers.py report

The benchmark data are read in place and never copied.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from csgsynth.csg.evaluate import inside, node_count  # noqa: E402
from csgsynth.csg.scad import read_scad  # noqa: E402
from csgsynth.synth.inflate import DATA_SETS, inflate  # noqa: E402
from csgsynth.synth.minimizers import Deadline, get_minimizer, is_valid  # noqa: E402
from csgsynth.synth.minimizers.cover import prime_chart  # noqa: E402
from csgsynth.synth.minimizers.implicants import literal_table  # noqa: E402
from csgsynth.synth.minimizers.setcover_qubo import anneal_cover  # noqa: E402
from csgsynth.synth.minimizers.setcover_sat import exact_cover  # noqa: E402
from csgsynth.synth.pipeline import optimize_tree  # noqa: E402
from csgsynth.synth.tree_sampling import sample_tree  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
MINIMIZERS = ("espresso", "qm", "setcover-sat", "setcover-qubo", "ga")
PUBLISHED = ROOT.parent / "shared" / "benchmarks" / "published.json"
# Paper models of Table 2 and the ground-truth trees of about the same size (nodes).
TABLE2_PAIRS = {"model2": ("161", 13), "model10": ("144", 17), "model11": ("145", 37), "model8": ("160", 73)}
QUBO_MAX_PRIMES = 60


def ground_truth_models(data: Path) -> dict[str, Path]:
    models = {p.parent.name: p for p in sorted(data.glob("*/csg.scad"))}
    models.update({f"ex_{p.stem}": p for p in sorted((ROOT / "examples").glob("*.scad"))})
    return models


def done_keys(path: Path) -> set:
    if not path.exists():
        return set()
    return {json.loads(line)["key"] for line in path.read_text().splitlines() if line.strip()}


def append(path: Path, row: dict) -> None:
    with path.open("a") as handle:
        handle.write(json.dumps(row) + "\n")


def pipeline_row(tree, problem, minimizer: str, seed: int, time_limit: float) -> dict:
    result = optimize_tree(tree, minimizer=minimizer, seed=seed, time_limit=time_limit, problem=problem)
    rso = result.minimizer
    # Labels unchanged on every sample: the CITs and a fresh set of uniform samples.
    rng = np.random.default_rng(seed + 1)
    probe = problem.bbox[0] + rng.random((20000, 3)) * (problem.bbox[1] - problem.bbox[0])
    agree = float(np.mean(inside(result.tree, probe) == inside(tree, probe)))
    return {
        "nodes_in": result.input_nodes,
        "nodes_out": result.nodes,
        "valid": result.valid,
        "chosen": result.chosen,
        "candidates": result.candidates,
        "dominant": len(result.decomposition.chain),
        "remaining_cits": int(len(result.remaining.labels)),
        "rso_seconds": rso.info["timing"]["total"] if rso else 0.0,
        "rso_nodes": rso.nodes if rso else 0,
        "rso_optimal": bool(rso.optimal) if rso else True,
        "rso_timed_out": bool(rso.timed_out) if rso else False,
        "rso_info": _plain({k: v for k, v in rso.info.items() if k != "timing"}) if rso else {},
        "timing": result.timing,
        "fresh_sample_agreement": agree,
        "remaining_problem": result.remaining if rso else None,
    }


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


def qubo_instance(problem, seed: int, key: str) -> dict | None:
    """Annealer vs exact optimum on the raw (unreduced) prime chart of ``problem``."""
    table = literal_table(problem)
    if len(table.on) == 0 or len(table.off) == 0:
        return None
    chart = prime_chart(table)
    if not chart.complete or len(chart.primes) > QUBO_MAX_PRIMES:
        return None
    exact, proven, _ = exact_cover(chart.cover, chart.weights, deadline=Deadline(60.0))
    start = time.monotonic()
    annealed, _, info = anneal_cover(
        chart.cover, chart.weights, seed=seed, num_reads=64, num_sweeps=1000, deadline=Deadline(60.0), reduce=False
    )
    return {
        "key": key,
        "primes": int(len(chart.primes)),
        "elements": int(chart.cover.shape[1]),
        "exact_cost": int(chart.weights[exact].sum()),
        "exact_proven": bool(proven),
        "qubo_cost": int(chart.weights[annealed].sum()),
        "qubo_seconds": time.monotonic() - start,
        "qubo_variables": info["qubo_variables"],
        "feasible_reads": info["feasible_reads"],
        "raw_feasible_cost": info.get("best_raw_feasible_cost"),
        "reads": info["reads"],
    }


def run_inflated(args) -> None:
    out = RESULTS / "minimizers.inflated.jsonl"
    qubo_out = RESULTS / "minimizers.qubo.jsonl"
    done = done_keys(out)
    qubo_done = done_keys(qubo_out)
    models = ground_truth_models(Path(args.data))
    for name, path in models.items():
        original = read_scad(path)
        if node_count(original) < 9:
            continue
        for ds, settings in DATA_SETS.items():
            inflated = inflate(original, settings, seed=args.seed).tree
            problem = sample_tree(inflated, samples=args.samples, seed=args.seed)
            for minimizer in MINIMIZERS:
                key = f"{name}/ds{ds}/{minimizer}"
                if key in done:
                    continue
                row = pipeline_row(inflated, problem, minimizer, args.seed, args.time_limit)
                rest = row.pop("remaining_problem")
                start = time.monotonic()
                direct = get_minimizer(minimizer).minimize(problem, seed=args.seed, time_limit=args.time_limit)
                row.update(
                    key=key, model=name, data_set=ds, minimizer=minimizer, original_nodes=node_count(original),
                    cits=int(len(problem.labels)),
                    direct_nodes=direct.nodes, direct_seconds=time.monotonic() - start,
                    direct_valid=is_valid(direct.tree, problem), direct_optimal=bool(direct.optimal),
                    direct_timed_out=bool(direct.timed_out),
                )
                append(out, row)
                print(f"{key}: {row['nodes_in']} -> {row['nodes_out']} (original {row['original_nodes']}) "
                      f"rso {row['rso_seconds']:.3f}s direct {row['direct_nodes']} in {row['direct_seconds']:.3f}s", flush=True)
                if minimizer == "setcover-sat":
                    for label, prob in (("full", problem), ("remaining", rest)):
                        qkey = f"{name}/ds{ds}/{label}"
                        if prob is not None and qkey not in qubo_done:
                            inst = qubo_instance(prob, args.seed, qkey)
                            if inst:
                                append(qubo_out, inst)


def run_table2(args) -> None:
    """Median of ``args.runs`` direct runs per Table 2 pair and minimizer (appended afresh)."""
    import statistics

    out = RESULTS / "minimizers.table2.jsonl"
    data = Path(args.data)
    for paper_model, (name, _) in TABLE2_PAIRS.items():
        path = data / name / "csg.scad"
        if not path.exists():
            print(f"{name}: no csg.scad under {data}, skipped", flush=True)
            continue
        original = read_scad(path)
        inflated = inflate(original, DATA_SETS["1"], seed=args.seed).tree
        problem = sample_tree(inflated, samples=args.samples, seed=args.seed)
        for minimizer in args.minimizers:
            seconds, outcomes = [], set()
            for _ in range(args.runs):
                start = time.monotonic()
                direct = get_minimizer(minimizer).minimize(problem, seed=args.seed, time_limit=args.time_limit)
                seconds.append(time.monotonic() - start)
                outcomes.add((direct.nodes, is_valid(direct.tree, problem), bool(direct.timed_out)))
            nodes, valid, timed_out = sorted(outcomes)[0]
            row = {"key": f"{name}/ds1/{minimizer}", "paper_model": paper_model, "model": name, "minimizer": minimizer,
                   "original_nodes": node_count(original), "cits": int(len(problem.labels)), "runs": args.runs,
                   "seconds": seconds, "median_seconds": statistics.median(seconds), "nodes": nodes,
                   "valid": valid, "timed_out": timed_out, "same_every_run": len(outcomes) == 1}
            append(out, row)
            print(f"{paper_model} ~ {name} {minimizer}: median {row['median_seconds'] * 1000:.1f} ms over {args.runs} "
                  f"({', '.join(f'{t * 1000:.1f}' for t in seconds)}), {nodes} nodes", flush=True)


def run_shipped(args) -> None:
    out = RESULTS / "minimizers.shipped.jsonl"
    done = done_keys(out)
    paths = sorted(Path(args.data).glob("*/sketch_final.scad"))
    trees = sorted(((node_count(read_scad(p)), p) for p in paths), key=lambda t: t[0])
    for nodes, path in trees:
        if all(f"{path.parent.name}/{m}" in done for m in args.minimizers):
            continue
        tree = read_scad(path)
        problem = sample_tree(tree, samples=args.samples, seed=args.seed)
        for minimizer in args.minimizers:
            key = f"{path.parent.name}/{minimizer}"
            if key in done:
                continue
            row = pipeline_row(tree, problem, minimizer, args.seed, args.time_limit)
            row.pop("remaining_problem")
            row.update(key=key, model=path.parent.name, minimizer=minimizer, cits=int(len(problem.labels)))
            append(out, row)
            print(f"{key}: {row['nodes_in']} -> {row['nodes_out']} in {row['timing']['total']:.2f}s", flush=True)


def run_qubo(args) -> None:
    """More set-cover instances: every tree's CITs inside random windows of its domain.

    A window (an axis-aligned box with 15-50% of the domain's side lengths) holds a
    local CIT problem, like one HAC segment of InverseCSG; its raw prime chart is an
    instance when prime generation completes with at most 60 primes.
    """
    from csgsynth.synth.tree_sampling import restrict

    out = RESULTS / "minimizers.qubo.jsonl"
    done = done_keys(out)
    data = Path(args.data)
    trees = {f"{p.parent.name}/shipped": p for p in sorted(data.glob("*/sketch_final.scad"))}
    trees.update({f"{name}/truth": p for name, p in ground_truth_models(data).items()})
    for name, path in trees.items():
        tree = read_scad(path)
        if node_count(tree) < 9:
            continue
        problem = sample_tree(tree, samples=args.samples, seed=args.seed)
        rng = np.random.default_rng(args.seed)
        size = problem.bbox[1] - problem.bbox[0]
        for w in range(args.windows):
            key = f"{name}/window{w}"
            if key in done:
                continue
            side = size * rng.uniform(0.15, 0.5, 3)
            low = problem.bbox[0] + rng.random(3) * (size - side)
            inside_window = np.all((problem.points >= low) & (problem.points <= low + side), axis=1)
            if inside_window.sum() < 4:
                continue
            inst = qubo_instance(restrict(problem, inside_window), args.seed, key)
            if inst and inst["primes"] >= 2:
                append(out, inst)
                print(f"{key}: {inst['primes']} primes, exact {inst['exact_cost']}, qubo {inst['qubo_cost']}", flush=True)


def run_qubo_random(args) -> None:
    """Harder synthetic set covers: 20-60 sets of weight 2..12 over 10-40 elements."""
    out = RESULTS / "minimizers.qubo.jsonl"
    done = done_keys(out)
    rng = np.random.default_rng(args.seed)
    for i in range(args.random_instances):
        r, p = int(rng.integers(20, 61)), int(rng.integers(10, 41))
        cover = rng.random((r, p)) < rng.uniform(0.05, 0.3)
        cover[rng.integers(r, size=p), np.arange(p)] = True  # every element coverable
        weights = 2 * rng.integers(1, 7, r)
        key = f"random/{i}"
        if key in done:
            continue
        exact, proven, _ = exact_cover(cover, weights, deadline=Deadline(60.0))
        start = time.monotonic()
        annealed, _, info = anneal_cover(cover, weights, seed=args.seed + i, num_reads=64, num_sweeps=1000,
                                         deadline=Deadline(120.0), reduce=False)
        row = {"key": key, "primes": r, "elements": p, "exact_cost": int(weights[exact].sum()), "exact_proven": bool(proven),
               "qubo_cost": int(weights[annealed].sum()), "qubo_seconds": time.monotonic() - start,
               "qubo_variables": info["qubo_variables"], "feasible_reads": info["feasible_reads"],
               "raw_feasible_cost": info.get("best_raw_feasible_cost"), "reads": info["reads"]}
        append(out, row)
        print(f"{key}: {r} sets, exact {row['exact_cost']}, qubo {row['qubo_cost']}, raw {row['raw_feasible_cost']}", flush=True)


def _rows(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []


def report(args) -> None:
    inflated = _rows(RESULTS / "minimizers.inflated.jsonl")
    shipped = _rows(RESULTS / "minimizers.shipped.jsonl")
    qubo = _rows(RESULTS / "minimizers.qubo.jsonl")
    repeated = {r["key"]: r for r in _rows(RESULTS / "minimizers.table2.jsonl")}  # the last run of each key
    published = json.loads(PUBLISHED.read_text())["friedrich_2020"] if PUBLISHED.exists() else {}
    summary: dict = {"minimizers": list(MINIMIZERS), "inflated": {}, "shipped": {}, "qubo": {}, "table2": {}}
    lines = ["# Remaining-solid minimizers", ""]

    # (a) inflated trees
    models = sorted({r["model"] for r in inflated}, key=lambda m: next(r["original_nodes"] for r in inflated if r["model"] == m))
    lines += ["## (a) Inflated ground-truth trees (pipeline)", "",
              "nodes after the pipeline / pipeline seconds; `orig` = the minimal tree, `in` = inflated", ""]
    for ds in ("1", "2"):
        lines += [f"### data set {ds}", "", "| model | orig | in | " + " | ".join(MINIMIZERS) + " |",
                  "|---|---|---|" + "---|" * len(MINIMIZERS)]
        for m in models:
            rs = {r["minimizer"]: r for r in inflated if r["model"] == m and r["data_set"] == ds}
            if not rs:
                continue
            any_row = next(iter(rs.values()))
            cells = [f"{rs[k]['nodes_out']} / {rs[k]['timing']['total']:.2f}" if k in rs else "-" for k in MINIMIZERS]
            lines.append(f"| {m} | {any_row['original_nodes']} | {any_row['nodes_in']} | " + " | ".join(cells) + " |")
        lines.append("")
    per_min = {}
    for k in MINIMIZERS:
        rs = [r for r in inflated if r["minimizer"] == k]
        if not rs:
            continue
        per_min[k] = {
            "runs": len(rs),
            "valid": sum(r["valid"] for r in rs),
            "recovered_le_original": sum(r["nodes_out"] <= r["original_nodes"] for r in rs),
            "mean_nodes_in": float(np.mean([r["nodes_in"] for r in rs])),
            "mean_nodes_out": float(np.mean([r["nodes_out"] for r in rs])),
            "mean_original": float(np.mean([r["original_nodes"] for r in rs])),
            "mean_pipeline_seconds": float(np.mean([r["timing"]["total"] for r in rs])),
            "mean_rso_seconds": float(np.mean([r["rso_seconds"] for r in rs])),
            "direct_valid": sum(r["direct_valid"] for r in rs),
            "direct_timed_out": sum(r["direct_timed_out"] for r in rs),
            "mean_direct_nodes": float(np.mean([r["direct_nodes"] for r in rs])),
            "mean_direct_seconds": float(np.mean([r["direct_seconds"] for r in rs])),
            "min_fresh_sample_agreement": float(min(r["fresh_sample_agreement"] for r in rs)),
        }
    summary["inflated"] = per_min
    lines += ["### summary (both data sets)", "",
              "| minimizer | runs | valid | nodes <= original | mean orig / in / out | mean pipeline s | mean RSO s | direct: valid, timed out, mean nodes, mean s |",
              "|---|---|---|---|---|---|---|---|"]
    for k, s in per_min.items():
        lines.append(f"| {k} | {s['runs']} | {s['valid']} | {s['recovered_le_original']} ({100 * s['recovered_le_original'] / s['runs']:.0f}%) | "
                     f"{s['mean_original']:.1f} / {s['mean_nodes_in']:.1f} / {s['mean_nodes_out']:.1f} | {s['mean_pipeline_seconds']:.3f} | "
                     f"{s['mean_rso_seconds']:.3f} | {s['direct_valid']}, {s['direct_timed_out']}, {s['mean_direct_nodes']:.1f}, {s['mean_direct_seconds']:.3f} |")
    lines.append("")

    # Table 2 comparison
    paper = published.get("table2_rso_ms_ds1", {})
    names = {"qm": "qm", "espresso": "espresso", "setcover-qubo": "set_cover_qubo", "ga": "ga"}
    lines += ["## Times next to the paper's Table 2 (data set 1, ms)", "",
              "ours: minimizer on the inflated tree's whole CIT problem (`direct`: the median of the `table2` part's repeated runs; "
              "`*`: the `inflated` part's single run) and inside the pipeline (`RSO`, 0 when decomposition leaves no remaining solid)", "",
              "| paper model (nodes) | our model (nodes) | minimizer | paper ms | ours direct ms | ours RSO ms | ratio direct/paper |",
              "|---|---|---|---|---|---|---|"]
    for pm, (ours, pn) in TABLE2_PAIRS.items():
        for k, pk in names.items():
            r = next((r for r in inflated if r["model"] == ours and r["data_set"] == "1" and r["minimizer"] == k), None)
            pv = paper.get(pm, {}).get(pk)
            if r is None:
                continue
            again = repeated.get(f"{ours}/ds1/{k}")
            direct_ms = (again["median_seconds"] if again else r["direct_seconds"]) * 1000
            ratio = direct_ms / pv if pv else None
            summary["table2"][f"{pm}/{k}"] = {"paper_ms": pv, "ours_direct_ms": direct_ms,
                                               "ours_direct_source": f"median of {again['runs']} (table2)" if again else "inflated",
                                               "ours_rso_ms": r["rso_seconds"] * 1000, "our_model": ours, "ratio": ratio}
            lines.append(f"| {pm} ({pn}) | {ours} ({r['original_nodes']}) | {k} | {pv if pv is not None else '-'} | "
                         f"{direct_ms:.1f}{'' if again else ' *'} | {r['rso_seconds'] * 1000:.1f} | {f'{ratio:.4f}' if ratio is not None else '-'} |")
    lines.append("")

    # QUBO
    synthetic = [q for q in qubo if q["key"].startswith("random/")]
    qubo = [q for q in qubo if not q["key"].startswith("random/")]
    if synthetic:
        hit = [q for q in synthetic if q["qubo_cost"] == q["exact_cost"]]
        raw = [q for q in synthetic if q.get("raw_feasible_cost") == q["exact_cost"]]
        summary["qubo_random"] = {"instances": len(synthetic), "optimal": len(hit), "raw_optimal": len(raw),
                                  "failures": [q for q in synthetic if q["qubo_cost"] != q["exact_cost"]],
                                  "mean_seconds": float(np.mean([q["qubo_seconds"] for q in synthetic]))}
        lines += ["## setcover-qubo on synthetic covers (20-60 sets, no reduction)", "",
                  f"{len(hit)} / {len(synthetic)} optimal after repair decoding; {len(raw)} / {len(synthetic)} by the best zero-penalty raw sample; "
                  f"mean {summary['qubo_random']['mean_seconds']:.2f} s per instance (64 reads x 1000 sweeps)", ""]
        for q in summary["qubo_random"]["failures"]:
            lines.append(f"- miss {q['key']}: {q['primes']} sets, {q['elements']} elements, QUBO {q['qubo_cost']} vs optimum {q['exact_cost']}")
        lines.append("")
    if qubo:
        hit = [q for q in qubo if q["qubo_cost"] == q["exact_cost"]]
        miss = [q for q in qubo if q["qubo_cost"] != q["exact_cost"]]
        summary["qubo"] = {"instances": len(qubo), "optimal": len(hit), "ratio": len(hit) / len(qubo),
                           "failures": miss, "max_primes": max(q["primes"] for q in qubo),
                           "mean_primes": float(np.mean([q["primes"] for q in qubo]))}
        lines += ["## setcover-qubo vs exact optimum (raw chart, no reduction, <= 60 primes)", "",
                  f"{len(hit)} / {len(qubo)} instances optimal ({100 * len(hit) / len(qubo):.1f}%); primes per instance "
                  f"mean {summary['qubo']['mean_primes']:.1f}, max {summary['qubo']['max_primes']}", ""]
        with_raw = [q for q in qubo if "raw_feasible_cost" in q]
        raw_hit = [q for q in with_raw if q["raw_feasible_cost"] == q["exact_cost"]]
        summary["qubo"]["raw_instances"] = len(with_raw)
        summary["qubo"]["raw_optimal"] = len(raw_hit)
        summary["qubo"]["mean_feasible_read_fraction"] = float(np.mean([q["feasible_reads"] / max(q["reads"], 1) for q in qubo]))
        if with_raw:
            lines += [f"Without the repair decoder (best zero-penalty raw sample): {len(raw_hit)} / {len(with_raw)} optimal; "
                      f"mean fraction of zero-penalty reads {summary['qubo']['mean_feasible_read_fraction']:.2f}", ""]
        for q in miss:
            lines.append(f"- miss {q['key']}: {q['primes']} primes, {q['elements']} minterms, QUBO cost {q['qubo_cost']} vs optimum {q['exact_cost']}")
        lines.append("")

    # (b) shipped trees
    if shipped:
        lines += ["## (b) InverseCSG's 50 shipped sketch_final trees (pipeline)", "",
                  "| minimizer | trees | valid | mean nodes before | mean nodes after | mean pipeline s | max pipeline s | min fresh-sample agreement |",
                  "|---|---|---|---|---|---|---|---|"]
        for k in MINIMIZERS:
            rs = [r for r in shipped if r["minimizer"] == k]
            if not rs:
                continue
            s = {"trees": len(rs), "valid": sum(r["valid"] for r in rs),
                 "mean_before": float(np.mean([r["nodes_in"] for r in rs])),
                 "mean_after": float(np.mean([r["nodes_out"] for r in rs])),
                 "mean_seconds": float(np.mean([r["timing"]["total"] for r in rs])),
                 "max_seconds": float(max(r["timing"]["total"] for r in rs)),
                 "min_agreement": float(min(r["fresh_sample_agreement"] for r in rs))}
            summary["shipped"][k] = s
            lines.append(f"| {k} | {s['trees']} | {s['valid']} | {s['mean_before']:.1f} | {s['mean_after']:.1f} | "
                         f"{s['mean_seconds']:.2f} | {s['max_seconds']:.2f} | {s['min_agreement']:.4f} |")
        lines.append("")
        lines += ["| model | before | " + " | ".join(MINIMIZERS) + " |", "|---|---|" + "---|" * len(MINIMIZERS)]
        for m in sorted({r["model"] for r in shipped}):
            rs = {r["minimizer"]: r for r in shipped if r["model"] == m}
            before = next(iter(rs.values()))["nodes_in"]
            cells = [f"{rs[k]['nodes_out']} / {rs[k]['timing']['total']:.2f}" if k in rs else "-" for k in MINIMIZERS]
            lines.append(f"| {m} | {before} | " + " | ".join(cells) + " |")
        lines.append("")

    (RESULTS / "minimizers.json").write_text(json.dumps(_plain(summary), indent=1) + "\n")
    (RESULTS / "minimizers.md").write_text("\n".join(lines) + "\n")
    plot(inflated, shipped)
    print("\n".join(lines))


def plot(inflated, shipped) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("(a) inflated, data set 1", [r for r in inflated if r["data_set"] == "1"]),
              ("(a) inflated, data set 2", [r for r in inflated if r["data_set"] == "2"]),
              ("(b) shipped sketch_final", shipped)]
    panels = [(t, rs) for t, rs in panels if rs]
    if not panels:
        return
    fig, axes = plt.subplots(2, len(panels), figsize=(7 * len(panels), 8), squeeze=False)
    for col, (title, rs) in enumerate(panels):
        models = sorted({r["model"] for r in rs}, key=lambda m: next(r["nodes_in"] for r in rs if r["model"] == m))
        x = np.arange(len(models))
        width = 0.8 / len(MINIMIZERS)
        for i, k in enumerate(MINIMIZERS):
            by = {r["model"]: r for r in rs if r["minimizer"] == k}
            axes[0, col].bar(x + i * width, [by[m]["nodes_out"] if m in by else 0 for m in models], width, label=k)
            axes[1, col].bar(x + i * width, [by[m]["timing"]["total"] if m in by else 0 for m in models], width, label=k)
        inputs = {r["model"]: r["nodes_in"] for r in rs}
        axes[0, col].plot(x + 0.4, [inputs[m] for m in models], "k.", label="input")
        if "original_nodes" in rs[0]:
            orig = {r["model"]: r["original_nodes"] for r in rs}
            axes[0, col].plot(x + 0.4, [orig[m] for m in models], "r_", markersize=10, label="original")
        for row, label in ((0, "nodes"), (1, "pipeline seconds")):
            ax = axes[row, col]
            ax.set_yscale("log")
            ax.set_ylabel(label)
            ax.set_xticks(x + 0.4)
            ax.set_xticklabels(models, rotation=90, fontsize=6)
        axes[0, col].set_title(title)
        axes[0, col].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(RESULTS / "minimizers.png", dpi=110)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("part", choices=("inflated", "shipped", "qubo", "qubo-random", "table2", "report"))
    parser.add_argument("--runs", type=int, default=5, help="repeats per pair and minimizer in the table2 part")
    parser.add_argument("--random-instances", type=int, default=40)
    parser.add_argument("--minimizers", nargs="+", default=list(MINIMIZERS), choices=MINIMIZERS,
                        help="minimizers to run in the shipped part (default all)")
    parser.add_argument("--windows", type=int, default=6, help="windows per tree for the qubo part")
    parser.add_argument("--data", default=str(ROOT.parent / "shared" / "benchmarks" / "inversecsg"))
    parser.add_argument("--samples", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=30.0)
    args = parser.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)
    {"inflated": run_inflated, "shipped": run_shipped, "qubo": run_qubo, "qubo-random": run_qubo_random, "table2": run_table2,
     "report": report}[args.part](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
