"""Benchmark of surface detection (InverseCSG 4.1.1) on the InverseCSG models.

Usage::

    python benchmarks/detect.py --data ../shared/benchmarks/inversecsg [--models 011 145]
        [--noise 0.01 0.02] [--remesh] [--runs 3] [--seed 0]

Prints a table of detected surfaces per kind and seconds per model and writes
``benchmarks/results/detect.json``. On models with a ground-truth ``csg.scad``, every
ground-truth surface that carries mesh area (facets whose vertices all lie on it) is
matched against the detected surfaces (plane: angle < 1 deg, offset < 0.2% of the
diagonal; radii within 1%) and the misses are listed.

``--noise L`` adds seeded Gaussian vertex noise of RMS displacement ``L * diag`` and
detects with ``Tolerances(noise=L)``; ``--remesh`` detects on a 1-to-4 subdivision.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from csgsynth.bench.inversecsg import noisy_mesh as noisy  # noqa: E402
from csgsynth.csg.evaluate import bounds as tree_bounds  # noqa: E402
from csgsynth.csg.evaluate import surfaces as tree_surfaces  # noqa: E402
from csgsynth.csg.scad import read_scad  # noqa: E402
from csgsynth.csg.surfaces import Plane  # noqa: E402
from csgsynth.errors import InputError  # noqa: E402
from csgsynth.geometry.detect import detect_surfaces  # noqa: E402
from csgsynth.geometry.io import load_model  # noqa: E402
from csgsynth.geometry.ransac_fit import residuals  # noqa: E402
from csgsynth.geometry.sampling import bbox_diagonal  # noqa: E402
from csgsynth.geometry.selection import same_surface  # noqa: E402
from csgsynth.geometry.tolerances import KINDS, Tolerances  # noqa: E402

BENCHMARK_MODELS = (
    "011 039 041 056 060 067 068 081 082 091 096 101 107 109 112 114 117 123 126 127 128 "
    "129 130 131 133 139 140 142 143 144 145 146 147 148 150 152 153 155 156 157 158 159 "
    "160 161 162 167 168 169 170 176"
).split()
# A ground-truth surface carries area when its facets hold this fraction of the total.
CARRIES_AREA = 1e-4
# Facet vertices this close (/ diag) to a ground-truth surface lie on it.
ON_SURFACE = 1e-4


def _row(surface) -> np.ndarray:
    p = surface.params()
    if surface.kind == "plane":
        return np.array([*p["normal"], p["offset"]])
    if surface.kind == "sphere":
        return np.array([*p["center"], p["radius"]])
    if surface.kind == "cylinder":
        return np.array([*p["point"], *p["axis"], p["radius"]])
    if surface.kind == "cone":
        return np.array([*p["apex"], *p["axis"], p["half_angle"]])
    return np.array([*p["center"], *p["axis"], p["major_radius"], p["minor_radius"]])


def ground_truth_check(folder: Path, mesh: trimesh.Trimesh, detected, diag: float) -> dict:
    """Match the ground-truth surfaces that carry mesh area against ``detected``."""
    scad = folder / "csg.scad"
    if not scad.exists():
        return {}
    tree = read_scad(scad)
    truth = tree_surfaces(tree)
    tri = np.asarray(mesh.triangles, dtype=float)
    area = np.asarray(mesh.area_faces, dtype=float)
    flat = tri.reshape(-1, 3)

    def carried_by(surfaces):
        out = []
        for surface in surfaces:
            dist, _, _ = residuals(surface.kind, _row(surface)[None], flat)
            on = np.all(dist[0].reshape(-1, 3) <= ON_SURFACE * diag, axis=1)
            out.append(float(area[on].sum() / area.sum()))
        return np.array(out)

    carried = carried_by(truth)
    # Some meshes are the program rescaled to a longest side of 10: try that frame too.
    box = tree_bounds(tree)
    if box is not None:
        scale = float(np.max(mesh.extents) / np.max(box[1] - box[0]))
        matrix = np.eye(4)
        matrix[:3, :3] *= scale
        matrix[:3, 3] = mesh.bounds.mean(axis=0) - scale * box.mean(axis=0)
        moved = [s.transformed(matrix) for s in truth]
        moved_carried = carried_by(moved)
        if moved_carried.sum() > carried.sum():
            truth, carried = moved, moved_carried
    carrying, misses = [], []
    for surface, fraction in zip(truth, carried):
        if fraction < CARRIES_AREA:
            continue
        carrying.append(surface)
        if not any(same_surface(surface, d, diag=diag) for d in detected):
            misses.append({"kind": surface.kind, "params": surface.params(), "area_fraction": fraction})
    return {"truth_surfaces": len(truth), "carrying_area": len(carrying), "misses": misses}


def run_model(folder: Path, *, seed: int, runs: int, noise: float, remesh: bool, tolerances: Tolerances) -> dict:
    path = folder / "csg_high_res.off"
    try:
        mesh = load_model(path).mesh
    except InputError as exc:  # e.g. non-manifold edges: detection still applies
        print(f"note: {exc}; loading it with trimesh as is", file=sys.stderr)
        mesh = trimesh.load(path, process=True)
    diag = bbox_diagonal(mesh)
    clean = mesh
    if remesh:
        mesh = trimesh.Trimesh(*trimesh.remesh.subdivide(mesh.vertices, mesh.faces), process=False)
    if noise > 0:
        mesh = noisy(mesh, noise, seed)
    start = time.perf_counter()
    cpu = time.process_time()
    det = detect_surfaces(mesh, seed=seed, runs=runs, tolerances=replace(tolerances, noise=noise))
    cpu = time.process_time() - cpu
    seconds = time.perf_counter() - start
    counts = Counter(s.kind for s in det.surfaces)
    out = {
        "model": folder.name,
        "noise": noise,
        "remesh": remesh,
        "faces": int(len(mesh.faces)),
        "samples": det.stats["samples"],
        "per_kind": {k: counts.get(k, 0) for k in KINDS},
        "surfaces": len(det.surfaces),
        "unassigned_area": det.stats["unassigned_area"],
        "candidates": det.stats["candidates"],
        "seconds": seconds,
        "cpu_seconds": cpu,
        "timings": det.timings,
        "planes_oriented": all(
            float(np.dot(np.asarray(mesh.face_normals)[det.face_labels == i].sum(axis=0), s.normal)) >= 0
            for i, s in enumerate(det.surfaces) if isinstance(s, Plane)
        ),
    }
    out.update(ground_truth_check(folder, clean, det.surfaces, diag))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared/benchmarks/inversecsg")
    parser.add_argument("--models", nargs="*", default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--noise", type=float, nargs="*", default=[0.0])
    parser.add_argument("--remesh", action="store_true")
    parser.add_argument("--output", type=Path, default=ROOT / "benchmarks/results/detect.json")
    parser.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                        help="override a Tolerances field, e.g. --set min_points=12")
    args = parser.parse_args(argv)
    tolerances = Tolerances(**{k: type(getattr(Tolerances(), k))(v) for k, v in (x.split("=") for x in args.set)})
    models = args.models or BENCHMARK_MODELS
    rows = []
    header = f"{'model':>22} {'noise':>5} {'faces':>6} " + " ".join(f"{k[:5]:>5}" for k in KINDS)
    header += f" {'unas%':>6} {'sec':>6} {'cpu':>6} {'miss':>5}"
    print(header)
    for name in models:
        for level in args.noise:
            row = run_model(args.data / name, seed=args.seed, runs=args.runs, noise=level, remesh=args.remesh,
                            tolerances=tolerances)
            rows.append(row)
            miss = len(row["misses"]) if "misses" in row else "-"
            print(f"{name:>22} {level:5.3f} {row['faces']:6d} "
                  + " ".join(f"{row['per_kind'][k]:5d}" for k in KINDS)
                  + f" {100 * row['unassigned_area']:6.2f} {row['seconds']:6.2f} {row['cpu_seconds']:6.2f} {miss!s:>5}",
                  flush=True)
            for m in row.get("misses", []):
                print(f"{'':>22}   missed {m['kind']} {m['params']} area {m['area_fraction']:.4f}")
    total = {k: sum(r["per_kind"][k] for r in rows) for k in KINDS}
    seconds = sum(r["seconds"] for r in rows)
    cpu = sum(r["cpu_seconds"] for r in rows)
    slowest = max(rows, key=lambda r: r["cpu_seconds"])
    print(f"{'total':>22} {'':5} {sum(r['faces'] for r in rows):6d} "
          + " ".join(f"{total[k]:5d}" for k in KINDS) + f" {'':6} {seconds:6.1f} {cpu:6.1f}")
    print(f"slowest: {slowest['model']} {slowest['seconds']:.2f} s ({slowest['cpu_seconds']:.2f} s CPU); "
          f"ground-truth misses: {sum(len(r.get('misses', [])) for r in rows)} "
          f"of {sum(r.get('carrying_area', 0) for r in rows)} area-carrying surfaces")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps({"seed": args.seed, "runs": args.runs, "models": rows,
                                       "total_seconds": seconds, "total_cpu_seconds": cpu,
                                       "tolerances": asdict(tolerances),
                                       "per_kind": total}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
