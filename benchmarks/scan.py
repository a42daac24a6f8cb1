"""Point-cloud input: scans sampled from meshes, closed, detected and (optionally) synthesized.

For every model and point count, seeded points are sampled from the mesh's surface
(no normals) and go through ``csgsynth.geometry.pointcloud``: normals estimated and
oriented, Poisson surface, snapping, the front end on that surface.
Recorded per row, all against the mesh the points came from (uniform points of the
problem's box, seeded): Algorithm 1's relative volume error, the (snapped) Poisson
surface's and the points' winding-number labels' errors, the normals that came out inward
(against the sampled faces' normals), surfaces per kind, Poisson faces, seconds; with
``--synthesize T``, also ``synthesize(..., timeout=T)``'s nodes, validity and volume
error. Models are benchmark folders (``--data``) or the bundled examples
(``examples/NAME.scad``, meshed by our own code).

    python benchmarks/scan.py [--models 011 096 145 bracket] [--points 20000 100000]
        [--seeds 0 1] [--synthesize 120] [--out benchmarks/results/scan.json]

Needs the ``[scan]`` extra (open3d). Prints a table and writes ``--out`` (JSON: rows
and the command).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DATA = ROOT.parent / "shared" / "benchmarks" / "inversecsg"
ERROR_POINTS = 200_000


def model_mesh(name: str, data: Path):
    """The mesh of a benchmark folder or of ``examples/NAME.scad``."""
    from csgsynth.geometry.io import load_mesh

    example = ROOT / "examples" / f"{name}.scad"
    if example.is_file():
        from csgsynth.csg.mesh import to_trimesh
        from csgsynth.csg.treeio import read_tree

        return to_trimesh(read_tree(example))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the benchmark meshes' repair notes
        return load_mesh(data / name / "csg_high_res.off")


def error(truth: np.ndarray, other: np.ndarray) -> float:
    return float(np.count_nonzero(truth != other) / max(int(truth.sum()), 1))


def run(name: str, mesh, count: int, seed: int, synth_time: float | None) -> dict:
    import trimesh

    from csgsynth.geometry.frontend import build_problem, naive_inside
    from csgsynth.geometry.labels import label_points
    from csgsynth.geometry.pointcloud import scan_options, scan_surface

    points, faces = trimesh.sample.sample_surface(mesh, count, seed=seed)
    start = time.perf_counter()
    scan = scan_surface(points)
    closed = time.perf_counter() - start
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        front = build_problem(scan.mesh, seed=0, options=scan_options())
    seconds = time.perf_counter() - start
    problem = front.problem
    box = np.asarray(problem.bbox, float)
    q = box[0] + np.random.default_rng([seed, 1]).random((ERROR_POINTS, 3)) * (box[1] - box[0])
    truth = label_points(mesh, q)
    inward = int(np.count_nonzero(np.einsum("ij,ij->i", scan.normals, mesh.face_normals[faces]) < 0))
    row = {
        "model": name, "points": count, "seed": seed,
        "algorithm1_error": round(error(truth, naive_inside(problem, q)), 5),
        "poisson_error": round(error(truth, label_points(scan.mesh, q)), 5),
        "point_label_error": round(error(truth, scan.labels(q)), 5),
        "inward_normals": inward,
        "surfaces": dict(sorted(front.stats["surfaces"].items())),
        "auxiliary_planes": int(front.stats["auxiliary_planes"]),
        "poisson_faces": int(len(scan.mesh.faces)),
        "cits": int(len(problem.labels)),
        "close_seconds": round(closed, 2),
        "seconds": round(seconds, 2),
    }
    if synth_time:
        import tempfile

        from csgsynth.csg.evaluate import inside
        from csgsynth.synth.run import synthesize

        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / f"{name}.xyz"
            np.savetxt(path, points)
            begin = time.perf_counter()
            result = synthesize(path, timeout=synth_time, seed=0)
            row.update(nodes=int(result.metrics["nodes"]), valid=bool(result.metrics["valid"]),
                       tree_error=round(error(truth, inside(result.tree, q)), 5),
                       synth_seconds=round(time.perf_counter() - begin, 2))
    return row


def table(rows: list[dict]) -> str:
    head = "| model | points | seed | Alg. 1 err | Poisson err | point-label err | inward normals | surfaces | faces | s | nodes | tree err | synth s |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        kinds = " ".join(f"{v}{k[:3]}" for k, v in r["surfaces"].items())
        synth = (f"{r['nodes']}{'' if r['valid'] else ' (invalid)'} | {100 * r['tree_error']:.2f}% | {r['synth_seconds']}"
                 if "nodes" in r else "- | - | -")
        lines.append(f"| {r['model']} | {r['points']} | {r['seed']} | {100 * r['algorithm1_error']:.2f}% | "
                     f"{100 * r['poisson_error']:.2f}% | {100 * r['point_label_error']:.2f}% | {r['inward_normals']} | "
                     f"{kinds} | {r['poisson_faces']} | {r['seconds']} | {synth} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the inversecsg benchmark folder")
    parser.add_argument("--models", nargs="+", default=["011", "096", "145", "bracket"])
    parser.add_argument("--points", type=int, nargs="+", default=[20_000])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--synthesize", type=float, default=None, metavar="T",
                        help="also synthesize from each scan with --timeout T")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "scan.json")
    args = parser.parse_args(argv)
    from csgsynth.errors import InputError
    from csgsynth.geometry.pointcloud import require_open3d

    try:
        require_open3d()
        meshes = {}
        for name in args.models:
            if not (ROOT / "examples" / f"{name}.scad").is_file() and not (args.data / name).is_dir():
                raise InputError(f"no model {name}: neither examples/{name}.scad nor {args.data / name}")
            meshes[name] = model_mesh(name, args.data)
    except InputError as exc:
        print(f"scan: {exc}", file=sys.stderr)
        return 2
    rows = []
    for name, mesh in meshes.items():
        for count in args.points:
            for seed in args.seeds:
                rows.append(run(name, mesh, count, seed, args.synthesize))
                print(table(rows[-1:]).splitlines()[-1], flush=True)
    print(table(rows))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"command": "python benchmarks/scan.py " + " ".join(argv or sys.argv[1:]),
                                    "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
