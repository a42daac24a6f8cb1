"""``csgsynth bench inversecsg``: the 50-model benchmark, resumable, local or on Dask."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import InputError


def register(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="run a benchmark (resumable; Dask for --jobs > 1)")
    parser.add_argument("suite", choices=("inversecsg",), help="which benchmark")
    parser.add_argument("--data", default=None, help="benchmark folder (default ../shared/benchmarks/inversecsg)")
    parser.add_argument("--models", nargs="*", default=None, help="model folders (default: the 50 numbered ones)")
    parser.add_argument("--jobs", type=int, default=1, help="parallel models (a Dask LocalCluster when > 1)")
    parser.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler, tcp://HOST:PORT")
    parser.add_argument("--results", default="benchmarks/results/inversecsg.jsonl", help="JSON-lines result file")
    parser.add_argument("--timeout", type=float, default=240.0, help="synthesis budget per model, seconds")
    parser.add_argument("--task-time-limit", type=float, default=600.0, help="hard wall limit per model, seconds")
    parser.add_argument("--memory-limit", type=float, default=6000.0, help="memory limit per model, MB")
    parser.add_argument("--backend", default="sat", help="synthesis backend")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--volume-samples", type=int, default=1_000_000)
    split = parser.add_mutually_exclusive_group()
    split.add_argument("--split-parts", dest="split_parts", action="store_true", default=None,
                       help="send a large model's parts to the cluster too (default with --scheduler)")
    split.add_argument("--no-split-parts", dest="split_parts", action="store_false",
                       help="one task per model only (default for a LocalCluster of --jobs workers)")
    parser.add_argument("--slot-planes", action="store_true",
                        help="front end with slot planes (an ablation: write --results to a folder of its own, "
                             "its trees go beside it)")
    parser.add_argument("--restarts", type=int, default=0,
                        help="whole runs again with seeds SEED+1 ... SEED+N on models of at most --restart-max-segments HAC segments, "
                             "the smallest valid tree kept (default 0: one run per model; an ablation: write "
                             "--results to a folder of its own)")
    parser.add_argument("--restart-max-segments", type=int, default=None,
                        help="largest problem, in HAC segments, that --restarts applies to (default 10)")
    parser.add_argument("--rerun-failed", action="store_true", help="also rerun models whose last record failed")
    parser.set_defaults(func=run)


def run(args) -> int:
    from ..bench.inversecsg import benchmark_tasks, default_data_dir, markdown_table
    from ..bench.runner import run_tasks
    from ..bench.store import ResultStore

    data = Path(args.data) if args.data else default_data_dir()
    if data is None or not data.is_dir():
        raise InputError(f"benchmark data folder not found: {args.data or '../shared/benchmarks/inversecsg'} (pass --data)")
    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    results = Path(args.results)
    if not results.parent.is_dir():
        raise InputError(f"results directory does not exist: {results.parent}")
    # On a LocalCluster of --jobs workers (one per core) every worker already runs a
    # model, so parts sent to it only compete for the same cores: off by default there.
    split_parts = bool(args.scheduler) if args.split_parts is None else args.split_parts
    if args.restarts < 0:
        raise InputError(f"--restarts must be 0 or more, got {args.restarts}")
    if args.restart_max_segments is not None and args.restart_max_segments < 1:
        raise InputError(f"--restart-max-segments must be at least 1, got {args.restart_max_segments}")
    extra = {"slot_planes": True} if args.slot_planes else {}
    if args.restarts:  # a task's key holds only the options given, so runs without restarts keep theirs
        extra["restarts"] = args.restarts
        if args.restart_max_segments is not None:
            extra["restart_max_segments"] = args.restart_max_segments
    tasks = benchmark_tasks(data, args.models, seed=args.seed, timeout=args.timeout, backend=args.backend,
                            volume_samples=args.volume_samples, trees_dir=str(results.parent / "trees"),
                            split_parts=split_parts, **extra)
    store = ResultStore(results)
    start = time.perf_counter()
    summary = run_tasks(tasks, store, jobs=args.jobs, scheduler=args.scheduler, time_limit=args.task_time_limit,
                        memory_limit_mb=args.memory_limit, rerun_failed=args.rerun_failed)
    records = store.records()
    chosen = {t.key: records[t.key] for t in tasks if t.key in records}
    table = markdown_table(chosen)
    results.with_suffix(".md").write_text(table)
    print(table)
    print(f"csgsynth: {summary.done} done, {summary.failed} failed, {summary.skipped} skipped (already in "
          f"{results}), wall {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return 0 if not summary.failed else 1
