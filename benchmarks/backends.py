"""SAT vs SMT vs QUBO vs GA inside the CEGIS loop, and the minimizers after SAT synthesis.

Per model the geometry front end runs once (its Problem is cached under
``benchmarks/results/cache/``, keyed by the mesh bytes, the seed, the front-end
options and the front-end source); then ``synthesize(problem, backend=b,
minimizer=None)`` per backend, and the optimization pipeline with each minimizer on
the SAT tree (``csgsynth.synth.run.optimize_result``, as ``synthesize --minimizer``
runs it). Recorded per model and method: nodes, valid (no CIT representative and no
seeded volume sample in a pure CIT against its label, ``csgsynth.synth.run.volume_check``
with the mesh), fallback segments (Algorithm 1 parts, and failed parts whose greedy
cover was kept), seconds.

``qubo-anneal`` is the QUBO backend without its SAT fallback (registered by this
script), so that what annealing alone reaches is measured. For it, QUBO and GA, on
the segments SAT solved with a proven optimum (records with ``optimal=True``, matched
by segment path), the share where the backend reached the same leaf count and the
time ratio to SAT; for QUBO also the session statistics (solves, SAT fallbacks, and
how often the annealer's raw best read was the exact minimum cover of its QUBO).

Usage::

    python benchmarks/backends.py [--data ../shared/benchmarks/inversecsg] [--models 011 096 ...]
        [--backends sat,smt,qubo,ga,qubo-anneal] [--minimizers setcover-sat,setcover-qubo,ga,espresso,qm]
        [--timeout 60] [--minimizer-time 30] [--volume-samples 200000] [--seed 0]
    python benchmarks/backends.py --report-only

One JSON line per model is appended to ``benchmarks/results/backends.jsonl.gz`` as
soon as it is done (gzip when the name ends in ``.gz``: 0.4 MB against 5.6 MB plain;
each append is one more gzip member, which readers join) (models already there with the same settings are skipped and methods
missing from their line are run and merged in, so a run resumes); then
``backends.json``, ``backends.md`` and ``backends.png`` are rebuilt from the lines of
the requested models (all lines with ``--report-only``).
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import hashlib
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from csgsynth.csg.evaluate import inside, leaf_count, node_count  # noqa: E402
from csgsynth.output import write_bytes, write_text  # noqa: E402
from csgsynth.problem import Problem  # noqa: E402
from csgsynth.synth import backend as registry  # noqa: E402
from csgsynth.synth.run import optimize_result, synthesize, volume_check  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
CACHE = RESULTS / "cache"
DEFAULT_DATA = ROOT.parent / "shared" / "benchmarks" / "inversecsg"
BACKENDS = ("sat", "smt", "qubo", "ga", "qubo-anneal")
# Registered by this script only: the QUBO backend without its SAT fallback, so that the
# share of SAT's optima that annealing alone reaches is measured, not SAT's own answers.
DIAGNOSTIC_BACKENDS = ("qubo-anneal",)
MINIMIZERS = ("setcover-sat", "setcover-qubo", "ga", "espresso", "qm")


# --- front end, once per model ------------------------------------------------------------


def load_mesh(folder: Path):
    from csgsynth.geometry.io import load_mesh as load

    try:
        return load(folder / "csg_high_res.off")
    except Exception:  # noqa: BLE001 - some benchmark meshes touch themselves along an edge
        import trimesh

        return trimesh.load(folder / "csg_high_res.off", process=False, force="mesh")


def _frontend_key(mesh_path: Path, seed: int) -> str:
    from csgsynth.geometry.frontend import FrontendOptions

    digest = hashlib.sha256(mesh_path.read_bytes())
    digest.update(f"seed={seed};options={FrontendOptions()!r}".encode())
    for source in sorted((ROOT / "csgsynth" / "geometry").glob("*.py")):  # a front-end change invalidates
        digest.update(source.read_bytes())
    return digest.hexdigest()[:32]


def cached_problem(folder: Path, mesh, seed: int) -> tuple[Problem, dict]:
    """The model's Problem and front-end info, from the cache or by running the front end."""
    from csgsynth.synth.run import load_input

    key = _frontend_key(folder / "csg_high_res.off", seed)
    path, info_path = CACHE / f"backends-{folder.name}-{key}.problem.json", CACHE / f"backends-{folder.name}-{key}.frontend.json"
    if path.exists() and info_path.exists():
        return Problem.load(path), {**json.loads(info_path.read_text()), "cached": True}
    start = time.perf_counter()
    problem, _, timing, stats = load_input(mesh, seed=seed)
    info = {"seconds": time.perf_counter() - start, "timing": timing, "stats": stats}
    CACHE.mkdir(parents=True, exist_ok=True)
    write_text(path, json.dumps(problem.to_json(), separators=(",", ":")) + "\n", force=True)
    write_text(info_path, json.dumps(info, default=float) + "\n", force=True)
    return problem, {**info, "cached": False}


# --- one model ----------------------------------------------------------------------------


@contextlib.contextmanager
def logging_backends(logs: dict):
    """``qubo`` and ``ga`` replaced by copies that log their session statistics, and
    ``qubo-anneal`` (no SAT fallback) added; in this process only (synthesize with jobs=1)."""
    from csgsynth.synth.ga_backend import ga_backend
    from csgsynth.synth.qubo_backend import qubo_backend

    saved = {name: registry.get_backend(name) for name in ("qubo", "ga")}
    registry.BACKENDS["qubo"] = qubo_backend(log=logs.setdefault("qubo", []))
    registry.BACKENDS["ga"] = ga_backend(log=logs.setdefault("ga", []))
    registry.BACKENDS["qubo-anneal"] = qubo_backend(fallback=False, log=logs.setdefault("qubo-anneal", []))
    try:
        yield
    finally:
        registry.BACKENDS.update(saved)
        registry.BACKENDS.pop("qubo-anneal", None)


def measure(tree, problem: Problem, mesh, args) -> dict:
    cit_errors = int(np.sum(inside(tree, problem.points) != np.asarray(problem.labels, bool)))
    volume_errors, checked, mesh_errors = volume_check(tree, problem, mesh, args.volume_samples, args.seed) \
        if args.volume_samples > 0 else (0, 0, 0)
    return {"nodes": node_count(tree), "primitives": leaf_count(tree), "valid": cit_errors == 0 and volume_errors == 0,
            "cit_errors": cit_errors, "volume_errors": volume_errors, "volume_samples": checked,
            "volume_mesh_disagreements": mesh_errors}


def segment_summary(records) -> dict:
    used = [r for r in records if r.used]
    return {"parts": len(used), "optimal_segments": sum(r.optimal for r in used),
            "fallback_segments": sum(r.status == "fallback" for r in used),
            # A failed part whose own greedy (Algorithm 1) cover beat its halves' union.
            "greedy_kept": sum(r.status == "split" for r in used),
            "timed_out": any("time budget" in r.reason for r in records)}


def run_model(folder: Path, args, previous: dict | None = None) -> dict:
    """One model's row; methods already in ``previous`` (same settings) are kept, not rerun."""
    row: dict = {"model": folder.name, **_settings(args)}
    mesh = load_mesh(folder)
    problem, front = cached_problem(folder, mesh, args.seed)
    row["frontend"] = {"seconds": front["seconds"], "cached": front["cached"], "cits": len(problem.points),
                       "surfaces": len(problem.surfaces), "solids": len(problem.solids)}
    methods: dict[str, dict] = dict(previous["methods"]) if previous else {}
    segments: dict[str, list] = dict(previous["segments"]) if previous else {}
    todo = [b for b in args.backends if b not in methods]
    if "sat" not in todo and any(f"sat+{m}" not in methods for m in args.minimizers):
        todo.insert(0, "sat")  # the minimizers need the SAT tree: synthesize it again
    logs: dict[str, list] = {}
    sat_tree, sat_seconds = None, None
    with logging_backends(logs):
        for backend in todo:
            before = {k: len(v) for k, v in logs.items()}
            start, cpu = time.perf_counter(), time.process_time()
            result = synthesize(problem, backend=backend, minimizer=None, timeout=args.timeout, seed=args.seed,
                                volume_samples=0, attempt_time=args.attempt_time)
            seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu
            entry = {"kind": "backend", **measure(result.tree, problem, mesh, args), **segment_summary(result.segments),
                     "seconds": seconds, "cpu_seconds": cpu_seconds}
            if backend in logs:
                entry["sessions"] = _session_totals(logs[backend][before.get(backend, 0):])
            methods[backend] = entry
            segments[backend] = [r.to_json() for r in result.segments]
            if backend == "sat":
                sat_tree, sat_seconds = result.tree, seconds
    if sat_tree is not None:
        for name in args.minimizers:  # all of them again when SAT ran again: they start from its tree
            start, cpu = time.perf_counter(), time.process_time()
            try:
                tree, info = optimize_result(sat_tree, problem, name, seed=args.seed, time_limit=args.minimizer_time)
            except Exception as exc:  # noqa: BLE001 - a minimizer failure is a result, not a crash
                methods[f"sat+{name}"] = {"kind": "minimizer", "error": f"{type(exc).__name__}: {exc}"}
                continue
            seconds = time.perf_counter() - start
            methods[f"sat+{name}"] = {"kind": "minimizer", **measure(tree, problem, mesh, args),
                                      "fallback_segments": methods["sat"]["fallback_segments"],
                                      "greedy_kept": methods["sat"]["greedy_kept"],
                                      "seconds": seconds, "total_seconds": sat_seconds + seconds,
                                      "cpu_seconds": time.process_time() - cpu,
                                      "rounds": info.get("nodes")}
    row["methods"] = methods
    row["segments"] = segments
    row["optimum_agreement"] = {b: optimum_agreement(segments["sat"], segments[b])
                                for b in ("qubo", "qubo-anneal", "ga") if b in segments and "sat" in segments}
    row["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return row


def _session_totals(entries: list[dict]) -> dict:
    keys = sorted({k for e in entries for k in e if k != "leaves" and isinstance(e[k], (int, float))})
    return {"sessions": len(entries), **{k: int(sum(e.get(k, 0) for e in entries)) for k in keys}}


def optimum_agreement(sat_records: list[dict], other_records: list[dict]) -> dict:
    """On the parts SAT solved with a proven optimum, how often ``other`` reached its leaf count.

    Parts are matched by path (the same part of the same problem: divide and conquer
    splits identically until a backend fails where the other succeeded).
    """
    other = {r["path"]: r for r in other_records}
    known = [r for r in sat_records if r["status"] == "solved" and r["optimal"] and r["path"] in other]
    reached = [r for r in known if other[r["path"]]["status"] == "solved" and other[r["path"]]["leaves"] == r["leaves"]]
    sat_seconds = sum(r["seconds"] for r in known)
    other_seconds = sum(other[r["path"]]["seconds"] for r in known)
    return {"known_optimal": len(known), "reached": len(reached), "sat_seconds": sat_seconds,
            "seconds": other_seconds, "time_ratio": other_seconds / sat_seconds if sat_seconds > 0 else None}


# --- report -------------------------------------------------------------------------------


def _settings(args) -> dict:
    return {"seed": args.seed, "timeout": args.timeout, "attempt_time": args.attempt_time,
            "minimizer_time": args.minimizer_time, "volume_samples": args.volume_samples}


def _same_settings(row: dict, args) -> bool:
    return all(row.get(k) == v for k, v in _settings(args).items())


def _complete(row: dict, args) -> bool:
    return set(row.get("methods", {})) >= set(args.backends) | {f"sat+{m}" for m in args.minimizers}


def open_results(path: Path, mode: str):
    """The results file as text, through gzip when its name ends in ``.gz``."""
    if path.suffix == ".gz":
        return gzip.open(path, mode + "t", encoding="utf-8")
    return open(path, mode, encoding="utf-8")


def read_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open_results(path, "r") as handle:
        rows = [json.loads(line) for line in handle if line.strip()]
    latest = {r["model"]: r for r in rows}  # a model run again: its last line counts
    return [latest[m] for m in sorted(latest)]


def method_order(rows: list[dict]) -> list[str]:
    names: list[str] = []
    for row in rows:
        names += [n for n in row["methods"] if n not in names]
    return sorted(names, key=lambda n: (n.startswith("sat+"), BACKENDS.index(n) if n in BACKENDS else 99, n))


def totals(rows: list[dict]) -> dict:
    out = {}
    for name in method_order(rows):
        entries = [r["methods"][name] for r in rows if name in r["methods"] and "error" not in r["methods"][name]]
        out[name] = {
            "models": len(entries),
            "errors": sum(1 for r in rows if "error" in r["methods"].get(name, {})),
            "valid": sum(e["valid"] for e in entries),
            "nodes": sum(e["nodes"] for e in entries),
            "fallback_segments": sum(e["fallback_segments"] for e in entries),
            "greedy_kept": sum(e.get("greedy_kept", 0) for e in entries),
            "models_with_fallback": sum(1 for e in entries if e["fallback_segments"] or e.get("greedy_kept", 0)),
            "seconds": sum(e.get("total_seconds", e["seconds"]) for e in entries),
            "cpu_seconds": sum(_cpu(r, name) for r in rows if name in r["methods"] and "error" not in r["methods"][name]),
        }
    for backend in ("qubo", "qubo-anneal", "ga"):
        agreements = [r["optimum_agreement"][backend] for r in rows if backend in r.get("optimum_agreement", {})]
        if agreements:
            known = sum(a["known_optimal"] for a in agreements)
            sat_s, other_s = sum(a["sat_seconds"] for a in agreements), sum(a["seconds"] for a in agreements)
            out[backend]["optimum_agreement"] = {
                "known_optimal": known, "reached": sum(a["reached"] for a in agreements),
                "share": sum(a["reached"] for a in agreements) / known if known else None,
                "sat_seconds": sat_s, "seconds": other_s, "time_ratio": other_s / sat_s if sat_s > 0 else None}
        sessions = [r["methods"][backend].get("sessions") for r in rows if backend in r["methods"]]
        sessions = [s for s in sessions if s]
        if sessions:
            keys = sorted({k for s in sessions for k in s})
            out[backend]["sessions"] = {k: sum(s.get(k, 0) for s in sessions) for k in keys}
    return out


def _cpu(row: dict, name: str) -> float:
    """CPU seconds of a method on a model (a minimizer: SAT synthesis plus the pipeline)."""
    entry = row["methods"][name]
    base = row["methods"]["sat"]["cpu_seconds"] if entry["kind"] == "minimizer" else 0.0
    return base + entry.get("cpu_seconds", 0.0)


def markdown(rows: list[dict], total: dict, args) -> str:
    names = method_order(rows)
    lines = [
        "# Synthesis backends and minimizers on the InverseCSG models",
        "",
        f"`python benchmarks/backends.py {' '.join(args.argv)}`".rstrip() + " — the front end ran once per model; "
        "backends: `synthesize(problem, backend=b, minimizer=None)`; `sat+m`: the optimization pipeline with "
        "minimizer m on the SAT tree (seconds: SAT synthesis + pipeline); `qubo-anneal`: the QUBO backend without "
        "its SAT fallback (a diagnostic: what annealing alone reaches).",
        "",
        "Cell: nodes / seconds; **✗** invalid (CIT or volume-sample errors), **fN** N parts from Algorithm 1 "
        "(fallback parts plus failed parts whose greedy cover was kept).",
        "",
        "| model | " + " | ".join(names) + " |",
        "|---|" + "---:|" * len(names),
    ]
    for row in rows:
        cells = []
        for name in names:
            e = row["methods"].get(name)
            if e is None:
                cells.append("")
            elif "error" in e:
                cells.append("error")
            else:
                falls = e["fallback_segments"] + e.get("greedy_kept", 0)
                cells.append(f"{e['nodes']} / {e.get('total_seconds', e['seconds']):.1f}" + ("" if e["valid"] else " ✗")
                             + (f" f{falls}" if falls else ""))
        lines.append(f"| {row['model']} | " + " | ".join(cells) + " |")
    lines.append("| **total nodes** | " + " | ".join(str(total[n]["nodes"]) for n in names) + " |")
    lines.append("| **valid** | " + " | ".join(f"{total[n]['valid']}/{total[n]['models']}" for n in names) + " |")
    lines.append("| **Algorithm-1 parts** | " + " | ".join(
        f"{total[n]['fallback_segments'] + total[n]['greedy_kept']} ({total[n]['models_with_fallback']} models)" for n in names) + " |")
    lines.append("| **seconds** | " + " | ".join(f"{total[n]['seconds']:.1f}" for n in names) + " |")
    lines.append("| **CPU seconds** | " + " | ".join(f"{total[n]['cpu_seconds']:.1f}" for n in names) + " |")
    lines += ["", "## Against SAT's proven optima (per segment)", "",
              "| backend | segments with a SAT-proven optimum | same leaf count reached | share | seconds (SAT) | seconds | time ratio |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for backend in ("qubo", "qubo-anneal", "ga"):
        a = total.get(backend, {}).get("optimum_agreement")
        if a:
            share = "n/a" if a["share"] is None else f"{a['share']:.0%}"
            ratio = "n/a" if a["time_ratio"] is None else f"{a['time_ratio']:.2f}"
            lines.append(f"| {backend} | {a['known_optimal']} | {a['reached']} | {share} | {a['sat_seconds']:.2f} | {a['seconds']:.2f} | {ratio} |")
    q = total.get("qubo", {}).get("sessions")
    if q:
        lines += ["", f"QUBO sessions (one per part and leaf count): {q.get('sessions', 0)}; annealing solves "
                  f"{q.get('iterations', 0)}, SAT-fallback solves {q.get('fallback', 0)}; the annealer's best raw read was "
                  f"the exact minimum cover of its QUBO in {q.get('exact_hits', 0)} of {q.get('exact_checks', 0)} solves "
                  "where that minimum was known by enumeration."]
    g = total.get("ga", {}).get("sessions")
    if g:
        lines += ["", f"GA sessions: {g.get('sessions', 0)}; solves {g.get('solves', 0)}, answered {g.get('found', 0)}, "
                  f"unknown {g.get('unknown', 0)} (of those cut by the time limit: {g.get('timed_out', 0)}); "
                  f"{g.get('generations', 0)} generations in all."]
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], total: dict, path: Path) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = method_order(rows)
    models = [r["model"] for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), gridspec_kw={"width_ratios": [3, 3, 2]})
    markers = "os^vD<>ph*"
    for k, name in enumerate(names):
        xs, nodes, secs, bad = [], [], [], []
        for i, row in enumerate(rows):
            e = row["methods"].get(name)
            if e and "error" not in e:
                xs.append(i + (k - len(names) / 2) * 0.06)
                nodes.append(e["nodes"])
                secs.append(e.get("total_seconds", e["seconds"]))
                bad.append(not e["valid"])
        axes[0].scatter(xs, nodes, marker=markers[k % len(markers)], label=name, s=28)
        axes[1].scatter(xs, secs, marker=markers[k % len(markers)], label=name, s=28)
        invalid = [(x, n) for x, n, b in zip(xs, nodes, bad) if b]
        if invalid:
            axes[0].scatter(*zip(*invalid), marker="x", color="red", s=60)
    for ax, title in ((axes[0], "nodes (red x: invalid)"), (axes[1], "seconds (log)")):
        ax.set_xticks(range(len(models)), models, rotation=90 if len(models) > 12 else 0)
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[1].set_yscale("log")
    axes[0].legend(fontsize=7, ncol=2)
    y = np.arange(len(names))
    axes[2].barh(y, [total[n]["nodes"] for n in names], color="tab:blue")
    axes[2].set_yticks(y, [f"{n} ({total[n]['valid']}/{total[n]['models']} valid)" for n in names], fontsize=8)
    axes[2].invert_yaxis()
    axes[2].set_title("total nodes")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    write_bytes(path, buffer.getvalue(), force=True)


def report(rows: list[dict], args) -> dict:
    total = totals(rows)
    # The per-part records stay in the JSON lines (they are most of their size); the
    # summary keeps what the tables are made of.
    summary = {"command": "python benchmarks/backends.py " + " ".join(args.argv), "models": [r["model"] for r in rows],
               "totals": total, "rows": [{k: v for k, v in r.items() if k != "segments"} for r in rows]}
    write_text(RESULTS / "backends.json", json.dumps(summary, indent=1, default=float) + "\n", force=True)
    text = markdown(rows, total, args)
    write_text(RESULTS / "backends.md", text, force=True)
    plot(rows, total, RESULTS / "backends.png")
    print(text)
    return summary


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(DEFAULT_DATA) if DEFAULT_DATA.is_dir() else None)
    parser.add_argument("--models", nargs="*", help="model folder names (default: the 50 of the paper)")
    parser.add_argument("--backends", default=",".join(BACKENDS))
    parser.add_argument("--minimizers", default=",".join(MINIMIZERS), help="after SAT synthesis ('' for none)")
    parser.add_argument("--timeout", type=float, default=60.0, help="synthesize() budget per model and backend")
    parser.add_argument("--attempt-time", type=float, default=None,
                        help="seconds per CEGIS attempt (default: synthesize()'s, 2 s, or a 20 s safety net "
                             "beside the sat backend's conflict budget)")
    parser.add_argument("--minimizer-time", type=float, default=30.0, help="seconds per minimizer call")
    parser.add_argument("--volume-samples", type=int, default=200_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--results", default=str(RESULTS / "backends.jsonl.gz"))
    parser.add_argument("--report-only", action="store_true", help="rebuild json/md/png from the results file")
    args = parser.parse_args(argv)
    args.argv = argv
    args.backends = [b for b in args.backends.split(",") if b]
    args.minimizers = [m for m in args.minimizers.split(",") if m]
    for name in args.backends:
        if name not in DIAGNOSTIC_BACKENDS:
            registry.get_backend(name)
    results = Path(args.results)
    if args.report_only:
        report(read_rows(results), args)
        return 0
    if not args.data or not Path(args.data).is_dir():
        parser.error(f"benchmark data not found: {args.data} (pass --data)")
    from csgsynth.bench.inversecsg import MODELS

    models = args.models or list(MODELS)
    earlier = {r["model"]: r for r in read_rows(results) if _same_settings(r, args)}
    for model in models:
        folder = Path(args.data) / model
        if not (folder / "csg_high_res.off").exists():
            print(f"{model}: no csg_high_res.off, skipped", file=sys.stderr)
            continue
        if model in earlier and _complete(earlier[model], args):
            print(f"{model}: already in {results}", file=sys.stderr)
            continue
        start = time.perf_counter()
        row = run_model(folder, args, earlier.get(model))
        with open_results(results, "a") as handle:  # one line per model: an interrupted run resumes
            handle.write(json.dumps(row, default=float) + "\n")
        brief = "  ".join(f"{n} {e.get('nodes', 'err')}{'' if e.get('valid', False) else '!'}" for n, e in row["methods"].items())
        print(f"{model}: {brief}  ({time.perf_counter() - start:.0f}s)", file=sys.stderr, flush=True)
    rows = [r for r in read_rows(results) if r["model"] in set(models)]
    report(rows, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
