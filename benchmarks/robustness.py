"""Robustness of the synthesized trees to noise, remeshing and fewer primitives (issue 9, item 4).

Usage::

    python benchmarks/robustness.py [--data ../shared/benchmarks/inversecsg] [--models 011 041 ...]
        [--variants clean noise1 noise2 remesh primitives] [--timeout 60] [--out benchmarks/results/robustness.json]

Per model a CSG tree is synthesized (``seed=0``, ``jobs=1``, ``--timeout`` per run) for
each variant of its mesh, as in the InverseCSG paper's robustness section (8.4):

``clean``
    The mesh as is.
``noise1``, ``noise2``
    Seeded Gaussian vertex noise of RMS displacement 1% and 2% of the bbox diagonal
    (``detect.noisy``), detected with ``Tolerances(noise=L)``.
``remesh``
    A 1-to-4 subdivision of the mesh (``trimesh.remesh.subdivide``).
``primitives``
    On model 039 only (its paper version has 57 surface primitives, varied to
    10/20/40/57 in 8.4.2): the surfaces are detected once, and synthesis runs with the
    K of largest support (mesh area assigned to them) kept, K in 10, 20, 40 and all,
    passed to the front end as :class:`~csgsynth.geometry.frontend.GivenSurfaces`.

Recorded per run: validity (``Result.metrics["valid"]``: every CIT of the run's own
problem classified as labelled and no seeded volume sample in a pure CIT against its
label), nodes, surfaces detected (or kept), the relative volume error and Hausdorff
distance against the *clean* mesh, seconds, the fallback and time-out flags and the
peak RSS of the process. The table is printed and written to ``--out`` (JSON: the
records and the command) and beside it as ``.md``.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from csgsynth.bench.inversecsg import noisy_mesh as noisy  # noqa: E402
from csgsynth.geometry.detect import detect_surfaces  # noqa: E402
from csgsynth.geometry.frontend import FrontendOptions, GivenSurfaces, build_problem  # noqa: E402
from csgsynth.geometry.io import load_mesh  # noqa: E402
from csgsynth.geometry.tolerances import Tolerances  # noqa: E402
from csgsynth.metrics import hausdorff_rel, rel_volume_error  # noqa: E402
from csgsynth.synth.run import synthesize, volume_check  # noqa: E402

MODELS = "011 041 067 096 101 112 128 145 159 161".split()
MESH_VARIANTS = ("clean", "noise1", "noise2", "remesh")
NOISE = {"noise1": 0.01, "noise2": 0.02}
PRIMITIVE_MODEL = "039"
PRIMITIVE_COUNTS = (10, 20, 40, None)  # None: every detected surface
DEFAULT_DATA = ROOT.parent / "shared" / "benchmarks" / "inversecsg"
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "robustness.json"


def load_clean(folder: Path) -> trimesh.Trimesh:
    """The benchmark mesh of ``folder``; meshes touching themselves along an edge load unvalidated."""
    path = folder / "csg_high_res.off"
    try:
        return load_mesh(path)
    except Exception:  # noqa: BLE001 - as csgsynth.bench.inversecsg.run_model does
        return trimesh.load(path, process=False, force="mesh")


def variant_mesh(mesh: trimesh.Trimesh, variant: str, seed: int) -> tuple[trimesh.Trimesh, float]:
    """``(mesh, noise level)`` of one mesh variant of ``MESH_VARIANTS``."""
    if variant == "clean":
        return mesh, 0.0
    if variant in NOISE:
        return noisy(mesh, NOISE[variant], seed), NOISE[variant]
    if variant == "remesh":
        return trimesh.Trimesh(*trimesh.remesh.subdivide(mesh.vertices, mesh.faces), process=False), 0.0
    raise ValueError(f"unknown mesh variant {variant!r} (known: {', '.join(MESH_VARIANTS)})")


def largest_surfaces(detection, mesh: trimesh.Trimesh, k: int | None) -> GivenSurfaces:
    """The ``k`` detected surfaces with the most mesh area assigned to them (all for None).

    Kept surfaces stay in detection order; their face labels are renumbered and the
    faces of dropped surfaces become unassigned (-1).
    """
    labels = np.asarray(detection.face_labels, dtype=int)
    n = len(detection.surfaces)
    area = np.bincount(labels[labels >= 0], weights=np.asarray(mesh.area_faces)[labels >= 0], minlength=n)
    keep = np.sort(np.argsort(-area, kind="stable")[: n if k is None else k])
    renumber = np.full(n + 1, -1)
    renumber[keep] = np.arange(len(keep))
    return GivenSurfaces(tuple(detection.surfaces[i] for i in keep), face_labels=renumber[labels])


def error_metrics(tree, clean: trimesh.Trimesh, seed: int) -> dict:
    """``rel_volume_error`` and ``hausdorff_rel`` of ``tree`` against ``clean``; a failure is recorded."""
    out = {}
    for key, compute in (("rel_volume_error", lambda: rel_volume_error(tree, clean)),
                         ("hausdorff_rel", lambda: hausdorff_rel(tree, clean, seed=seed))):
        try:
            out[key] = float(compute())
        except Exception as exc:  # noqa: BLE001 - a metric failure is reported, not fatal
            out[key] = None
            out[f"{key}_error"] = f"{type(exc).__name__}: {exc}"
    return out


def _record(model: str, variant: str, result, metrics: dict, surfaces: int, seconds: float,
            clean: trimesh.Trimesh, seed: int) -> dict:
    return {
        "model": model,
        "variant": variant,
        "valid": bool(metrics["valid"]),
        "nodes": int(metrics["nodes"]),
        "surfaces": int(surfaces),
        **error_metrics(result.tree, clean, seed),
        "seconds": seconds,
        "timing": {k: float(v) for k, v in result.info.get("timing", {}).items()},
        "fallback_segments": int(metrics["fallback_segments"]),
        "greedy_parts": int(metrics.get("greedy_parts", 0)),
        "timed_out": bool(metrics["timed_out"]),
        "cit_errors": int(metrics["cit_errors"]),
        "volume_errors": int(metrics["volume_errors"]),
        "volume_samples": int(metrics["volume_samples"]),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def run_variant(folder: Path, variant: str, *, seed: int = 0, timeout: float = 60.0,
                volume_samples: int = 1_000_000) -> dict:
    """Synthesize one mesh variant of the model in ``folder``; a JSON-able record.

    Parameters
    ----------
    folder : Path
        A benchmark model folder (holding ``csg_high_res.off``).
    variant : str
        One of ``MESH_VARIANTS``.
    seed, timeout, volume_samples
        Passed to :func:`~csgsynth.synth.run.synthesize` (``jobs=1``); ``seed`` also
        seeds the noise and the Hausdorff samples.
    """
    clean = load_clean(folder)
    mesh, noise = variant_mesh(clean, variant, seed)
    options = FrontendOptions(tolerances=replace(Tolerances(), noise=noise))
    start = time.perf_counter()
    result = synthesize(mesh, seed=seed, timeout=timeout, jobs=1, volume_samples=volume_samples,
                        frontend_options=options)
    seconds = time.perf_counter() - start
    surfaces = result.info["frontend"]["detected_surfaces"]
    return _record(folder.name, variant, result, result.metrics, surfaces, seconds, clean, seed)


def run_primitive_counts(folder: Path, counts=PRIMITIVE_COUNTS, *, seed: int = 0, timeout: float = 60.0,
                         volume_samples: int = 1_000_000) -> list[dict]:
    """Synthesize the model in ``folder`` with only its ``k`` largest surfaces, per ``k`` in ``counts``.

    The surfaces are detected once (as the front end would); each run's front end gets
    the kept ones, and its seconds and time budget include that front end (not the
    shared detection, recorded as ``detect_seconds``). ``synthesize`` on a prebuilt
    problem has no mesh to check against, so the volume-sample check
    (:func:`~csgsynth.synth.run.volume_check`) runs here on the mesh.
    """
    mesh = load_clean(folder)
    clock = time.perf_counter()
    detection = detect_surfaces(mesh, seed=seed)
    detect_seconds = time.perf_counter() - clock
    records = []
    for k in counts:
        given = largest_surfaces(detection, mesh, k)
        start = time.perf_counter()
        front = build_problem(mesh, seed=seed, detection=given)
        left = max(timeout - (time.perf_counter() - start), 1.0)
        result = synthesize(front.problem, seed=seed, timeout=left, jobs=1, volume_samples=0)
        errors, checked, _ = volume_check(result.tree, result.problem, mesh, volume_samples, seed)
        seconds = time.perf_counter() - start
        metrics = {**result.metrics, "volume_errors": errors, "volume_samples": checked,
                   "valid": result.metrics["cit_errors"] == 0 and errors == 0}
        record = _record(folder.name, f"top{k}" if k else "all", result, metrics,
                         len(given.surfaces), seconds, mesh, seed)
        record.update(detected=len(detection.surfaces), detect_seconds=detect_seconds,
                      auxiliary_planes=front.stats["auxiliary_planes"])
        records.append(record)
    return records


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def markdown_table(records: list[dict]) -> str:
    """One row per run and a summary line."""
    head = "| model | variant | valid | nodes | surfaces | rel. vol. err | Hausdorff | s | fallback | timed out |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in records:
        lines.append(
            f"| {r['model']} | {r['variant']} | {r['valid']} | {r['nodes']} | {r['surfaces']} "
            f"| {_fmt(r['rel_volume_error'], '.3%')} | {_fmt(r['hausdorff_rel'], '.3%')} | {r['seconds']:.1f} "
            f"| {r['fallback_segments']}" + (f" + {r['greedy_parts']} greedy" if r["greedy_parts"] else "")
            + f" | {r['timed_out']} |")
    lines += ["", (f"{len(records)} runs: valid {sum(r['valid'] for r in records)}, "
                   f"timed out {sum(r['timed_out'] for r in records)}, "
                   f"with fallback parts {sum(r['fallback_segments'] > 0 for r in records)}, "
                   f"total {sum(r['seconds'] for r in records):.0f} s, "
                   f"peak RSS {max((r['peak_rss_mb'] for r in records), default=0):.0f} MB")]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--models", nargs="*", default=MODELS)
    parser.add_argument("--variants", nargs="*", default=[*MESH_VARIANTS, "primitives"],
                        choices=[*MESH_VARIANTS, "primitives"])
    parser.add_argument("--timeout", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        parser.error(f"benchmark data folder {args.data} not found (--data)")
    records = []
    command = " ".join(["python benchmarks/robustness.py", *(sys.argv[1:] if argv is None else argv)])
    args.out.parent.mkdir(parents=True, exist_ok=True)

    def show(record):
        records.append(record)
        # Rewritten after every run, so an interrupted benchmark keeps what it measured.
        args.out.write_text(json.dumps({"command": command, "seed": args.seed, "timeout": args.timeout,
                                        "records": records}, indent=1) + "\n")
        args.out.with_suffix(".md").write_text(f"`{command}`\n\n{markdown_table(records)}")
        print(f"{record['model']:>5} {record['variant']:>7} valid {record['valid']!s:5} nodes {record['nodes']:5d} "
              f"surfaces {record['surfaces']:3d} vol {_fmt(record['rel_volume_error'], '8.3%')} "
              f"haus {_fmt(record['hausdorff_rel'], '7.3%')} {record['seconds']:6.1f} s "
              f"fallback {record['fallback_segments']} timed out {record['timed_out']}", flush=True)

    if "primitives" in args.variants:
        for record in run_primitive_counts(args.data / PRIMITIVE_MODEL, seed=args.seed, timeout=args.timeout):
            show(record)
    for model in args.models:
        for variant in (v for v in args.variants if v in MESH_VARIANTS):
            show(run_variant(args.data / model, variant, seed=args.seed, timeout=args.timeout))
    print(markdown_table(records))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
