"""Reading and meshing the InverseCSG benchmark's SCAD files, against OpenSCAD 2021.01.

For every ``csg.scad`` and ``sketch_final.scad`` under ``--data``: parse time
(``read_scad``), mesh time (manifold3d booleans to the triangle arrays), volume, node
count, whether our output is a closed manifold, the speed of the analytic ``inside``
(point-leaf tests per second), and, in the same run, Debian OpenSCAD's render time and
volume of the same file. Writes ``benchmarks/results/io_eval.json`` and prints a table.

Our files run one after another in this process first; the OpenSCAD renders run
afterwards with ``--jobs`` processes (at most 2 on the shared machine), so the two
never compete for the cores.

    python benchmarks/io_eval.py [--data DIR] [--models 144 torus ...] [--no-openscad] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
sys.path.insert(0, str(REPO))

import openscad_oracle as oracle  # noqa: E402

from csgsynth.csg.evaluate import inside, leaf_count, node_count  # noqa: E402
from csgsynth.csg.mesh import to_manifold  # noqa: E402
from csgsynth.csg.scad import read_scad  # noqa: E402
from csgsynth.output import write_text  # noqa: E402

DEFAULT_DATA = REPO.parent / "shared" / "benchmarks" / "inversecsg"
DEFAULT_OUT = REPO / "benchmarks" / "results" / "io_eval.json"
MAX_JOBS = 2


def measure_ours(path: Path, inside_points: int, seed: int) -> dict:
    """Parse, mesh and evaluate one file; wall and CPU times in seconds."""
    start, start_cpu = time.perf_counter(), time.process_time()
    tree = read_scad(path)
    parsed, parsed_cpu = time.perf_counter(), time.process_time()
    solid = to_manifold(tree)
    vol = solid.volume()  # manifold3d is lazy: the volume forces the booleans
    status = solid.status().name
    mesh = solid.to_mesh64()  # the triangles, as OpenSCAD's time includes writing its STL
    meshed, meshed_cpu = time.perf_counter(), time.process_time()
    faces = np.asarray(mesh.tri_verts).reshape(-1, 3)
    closed = status == "NoError" and oracle.edges_balanced(faces) and _two_faces_per_edge(faces)
    box = np.array(solid.bounding_box()).reshape(2, 3)
    points = np.random.default_rng(seed).uniform(box[0], box[1], size=(inside_points, 3))
    t0 = time.process_time()
    inside(tree, points)
    inside_s = time.process_time() - t0
    leaves = leaf_count(tree)
    return {
        "file": oracle.label(path),
        "parse_s": parsed - start,
        "mesh_s": meshed - parsed,
        "parse_cpu_s": parsed_cpu - start_cpu,
        "mesh_cpu_s": meshed_cpu - parsed_cpu,
        "volume": vol,
        "nodes": node_count(tree),
        "leaves": leaves,
        "triangles": int(len(faces)),
        "manifold": bool(closed),
        "status": status,
        "inside_points": inside_points,
        "inside_s": inside_s,
        "leaf_tests_per_s": inside_points * leaves / inside_s if inside_s > 0 else None,
    }


def _two_faces_per_edge(faces: np.ndarray) -> bool:
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="InverseCSG benchmark folder")
    parser.add_argument("--models", nargs="+", help="only these model folders (e.g. 144 torus)")
    parser.add_argument("--no-openscad", action="store_true", help="do not render with OpenSCAD")
    parser.add_argument("--jobs", type=int, default=MAX_JOBS, help=f"OpenSCAD processes (1..{MAX_JOBS})")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON results file (overwritten)")
    parser.add_argument("--inside-points", type=int, default=100_000, help="points per file for inside()")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if not 1 <= args.jobs <= MAX_JOBS:
        parser.error(f"--jobs must be between 1 and {MAX_JOBS}, got {args.jobs}")
    if not args.data.is_dir():
        parser.error(f"benchmark data not found: {args.data}")
    files = oracle.benchmark_files(args.data)
    if args.models:
        wanted = set(args.models)
        files = [f for f in files if f.parent.name in wanted]
    if not files:
        parser.error("no SCAD files selected")

    rows = []
    for path in files:
        try:
            row = measure_ours(path, args.inside_points, args.seed)
        except Exception as exc:  # a benchmark reports every failure and goes on
            row = {"file": oracle.label(path), "error": f"{type(exc).__name__}: {exc}"}
        rows.append(row)
        print(f"ours  {row['file']:36s} {row.get('mesh_s', float('nan')):8.3f}s", file=sys.stderr, flush=True)

    openscad_info = None
    if not args.no_openscad:
        if not oracle.available():
            parser.error("openscad is not installed (use --no-openscad)")
        openscad_info = oracle.version()
        start = time.perf_counter()
        renders = oracle.render_many(files, jobs=args.jobs, use_cache=False)
        wall = time.perf_counter() - start
        for row, render in zip(rows, renders):
            row["openscad_s"] = render.seconds
            row["openscad_cpu_s"] = render.cpu_seconds
            row["openscad_volume"] = render.volume
            row["openscad_closed"] = render.closed
            row["openscad_manifold"] = render.manifold
            if "volume" in row and render.volume > 0:
                row["volume_rel_diff"] = abs(row["volume"] - render.volume) / render.volume
    totals = _totals(rows)
    if openscad_info:
        totals["openscad_wall_s"] = wall
    result = {
        "benchmark": "io_eval",
        "data": str(args.data),
        "openscad": openscad_info,
        "jobs": args.jobs,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "totals": totals,
        "files": rows,
    }
    write_text(args.out, json.dumps(result, indent=1) + "\n", force=True)
    print(_table(rows, totals))
    print(f"wrote {args.out}")
    return 0


def _totals(rows: list[dict]) -> dict:
    ok = [r for r in rows if "error" not in r]
    totals = {
        "files": len(rows),
        "errors": len(rows) - len(ok),
        "non_manifold": sum(not r["manifold"] for r in ok),
        "parse_s": sum(r["parse_s"] for r in ok),
        "mesh_s": sum(r["mesh_s"] for r in ok),
        "inside_leaf_tests_per_s": sum(r["inside_points"] * r["leaves"] for r in ok) / sum(r["inside_s"] for r in ok)
        if ok
        else None,
    }
    totals["ours_s"] = totals["parse_s"] + totals["mesh_s"]
    totals["parse_cpu_s"] = sum(r["parse_cpu_s"] for r in ok)
    totals["mesh_cpu_s"] = sum(r["mesh_cpu_s"] for r in ok)
    totals["ours_cpu_s"] = totals["parse_cpu_s"] + totals["mesh_cpu_s"]
    timed = [r for r in ok if "openscad_s" in r]
    if timed:
        totals["openscad_s"] = sum(r["openscad_s"] for r in timed)
        totals["openscad_cpu_s"] = sum(r["openscad_cpu_s"] for r in timed)
        ours = sum(r["parse_s"] + r["mesh_s"] for r in timed)
        ours_cpu = sum(r["parse_cpu_s"] + r["mesh_cpu_s"] for r in timed)
        totals["speedup"] = totals["openscad_s"] / ours if ours > 0 else None
        totals["speedup_cpu"] = totals["openscad_cpu_s"] / ours_cpu if ours_cpu > 0 else None
        totals["volume_rel_diff_max"] = max(r.get("volume_rel_diff", 0.0) for r in timed)
    return totals


def _table(rows: list[dict], totals: dict) -> str:
    """Per-file CPU seconds (ours: parse + mesh; OpenSCAD: its whole render)."""
    head = (
        f"{'file':34s} {'nodes':>6s} {'parse':>8s} {'mesh':>8s} {'volume':>11s} {'openscad':>9s} "
        f"{'speedup':>8s} {'dvol %':>8s}"
    )
    lines = ["CPU seconds per file", head, "-" * len(head)]
    for r in rows:
        if "error" in r:
            lines.append(f"{r['file']:34s} ERROR {r['error'][:80]}")
            continue
        ours = r["parse_cpu_s"] + r["mesh_cpu_s"]
        oscad = r.get("openscad_cpu_s")
        speed = f"{oscad / ours:8.1f}" if oscad is not None and ours > 0 else f"{'-':>8s}"
        dvol = f"{100 * r['volume_rel_diff']:8.4f}" if "volume_rel_diff" in r else f"{'-':>8s}"
        flag = "" if r["manifold"] else "  NON-MANIFOLD"
        lines.append(
            f"{r['file']:34s} {r['nodes']:6d} {r['parse_cpu_s']:8.3f} {r['mesh_cpu_s']:8.3f} {r['volume']:11.4f} "
            + (f"{oscad:9.2f}" if oscad is not None else f"{'-':>9s}")
            + f" {speed} {dvol}{flag}"
        )
    lines.append("-" * len(head))
    lines.append(
        f"{len(rows)} files, {totals['errors']} errors, {totals['non_manifold']} non-manifold; "
        f"ours {totals['ours_s']:.2f} s wall, {totals['ours_cpu_s']:.2f} s CPU "
        f"(parse {totals['parse_cpu_s']:.2f} + mesh {totals['mesh_cpu_s']:.2f} CPU)"
    )
    if "openscad_s" in totals:
        lines.append(
            f"OpenSCAD {totals['openscad_s']:.1f} s wall, {totals['openscad_cpu_s']:.1f} s CPU summed over files; "
            f"speedup {totals['speedup']:.1f}x wall, {totals['speedup_cpu']:.1f}x CPU; "
            f"max volume difference {100 * totals['volume_rel_diff_max']:.3f}%"
        )
    if totals.get("inside_leaf_tests_per_s"):
        lines.append(f"inside(): {totals['inside_leaf_tests_per_s']:.3g} point-leaf tests per CPU second")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
