"""The InverseCSG benchmark: one task per model, run isolated, results resumable.

``run_model`` is the task (it runs in a child interpreter, see :mod:`.isolate`);
``benchmark_tasks`` lists the models; ``markdown_table`` renders the results beside
InverseCSG's own trees (counted by the same counter) and the ground truth.
"""

from __future__ import annotations

import time
from pathlib import Path

# The 50 models the paper counts (README of the data folder).
MODELS = (
    "011 039 041 056 060 067 068 081 082 091 096 101 107 109 112 114 117 123 126 127 128 129 130 131 133 "
    "139 140 142 143 144 145 146 147 148 150 152 153 155 156 157 158 159 160 161 162 167 168 169 170 176"
).split()

TASK = "csgsynth.bench.inversecsg:run_model"


def default_data_dir() -> Path | None:
    """``../shared/benchmarks/inversecsg`` beside the source checkout, when it exists."""
    here = Path(__file__).resolve().parents[2]
    candidate = here.parent / "shared" / "benchmarks" / "inversecsg"
    return candidate if candidate.is_dir() else None


def run_model(folder: str, *, seed: int = 0, timeout: float = 240.0, jobs: int = 1, backend: str = "sat",
              volume_samples: int = 1_000_000, trees_dir: str | None = None, scheduler: str | None = None,
              slot_planes: bool = False, restarts: int = 0,
              restart_max_segments: int | None = None) -> dict:
    """Synthesize one benchmark model and measure it; returns a JSON-able row.

    ``scheduler``: the address of the Dask scheduler the benchmark runs on (the runner
    passes it, see :attr:`~csgsynth.bench.runner.Task.scheduler_arg`); a large model's
    parts then run on the same cluster (:func:`~csgsynth.synth.run.synthesize` decides
    by its number of HAC segments) and ``cluster_parts`` counts them. ``slot_planes``:
    the front end's :attr:`~csgsynth.geometry.frontend.FrontendOptions.slot_planes`.
    ``restarts``: :func:`~csgsynth.synth.run.synthesize`'s (whole runs with further seeds
    on small problems, the smallest valid tree kept); ``restart_max_segments``: the largest
    problem, in HAC segments, they run on (None: synthesize's default).
    """
    import resource

    from ..csg.evaluate import node_count
    from ..csg.scad import read_scad
    from ..csg.serialize import dumps
    from ..geometry.frontend import FrontendOptions
    from ..metrics import hausdorff_rel, rel_volume_error
    from ..synth.run import synthesize

    folder = Path(folder)
    row: dict = {"model": folder.name, "seed": seed, "timeout": timeout, "backend": backend, "jobs": jobs}
    for name, key in (("sketch_final.scad", "inversecsg_nodes"), ("csg.scad", "gt_nodes")):
        if (folder / name).exists():
            row[key] = node_count(read_scad(folder / name))
    mesh, note = benchmark_mesh(folder)
    if note:
        row["mesh_note"] = note
    start = time.perf_counter()
    result = synthesize(mesh, seed=seed, timeout=timeout, jobs=jobs, backend=backend, volume_samples=volume_samples,
                        scheduler=scheduler, frontend_options=FrontendOptions(slot_planes=slot_planes),
                        restarts=restarts, **({} if restart_max_segments is None
                                              else {"restart_max_segments": restart_max_segments}))
    row["seconds"] = time.perf_counter() - start
    row.update(result.metrics)
    row["timing"] = result.info["timing"]
    if slot_planes:
        row["slot_planes"] = result.info["frontend"].get("slot_planes", 0)
    row["fallback_parts"] = result.fallback_segments
    merge = result.info.get("merge") or {}
    if merge:  # how far term merging got: attempts, and "tries" or "deadline" if it was cut off
        row["merge_tried"], row["merge_stopped"] = merge.get("tried", 0), merge.get("stopped", "")
    for key, compute in (("rel_volume_error", lambda: rel_volume_error(result.tree, mesh)),
                         ("hausdorff_rel", lambda: hausdorff_rel(result.tree, mesh, seed=seed))):
        try:
            row[key] = float(compute())
        except Exception as exc:  # noqa: BLE001 - a metric failure is reported, not fatal
            row[key] = None
            row[f"{key}_error"] = f"{type(exc).__name__}: {exc}"
    if (folder / "sketch_final.scad").exists():
        row.update(inversecsg_tree_errors(folder, mesh))
    if trees_dir:
        path = Path(trees_dir) / f"{folder.name}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(dumps(result.tree))
        row["tree_path"] = str(Path("trees") / path.name)
    row["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return row


def noisy_mesh(mesh, level: float, seed: int):
    """A copy of ``mesh`` with seeded Gaussian vertex noise of RMS displacement
    ``level`` times its bounding-box diagonal (the noise rows of the detection and
    front-end benchmarks)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    sigma = level * float(np.linalg.norm(np.ptp(np.asarray(mesh.bounds, float), axis=0))) / np.sqrt(3.0)
    out = mesh.copy()
    out.vertices = np.asarray(mesh.vertices) + rng.normal(0.0, sigma, mesh.vertices.shape)
    return out


def benchmark_mesh(folder) -> tuple:
    """A model's ``csg_high_res.off`` and a note: validated by ``load_mesh``, or, for the
    meshes it refuses (some touch themselves along an edge), as trimesh reads it."""
    from ..geometry.io import load_mesh

    path = Path(folder) / "csg_high_res.off"
    try:
        return load_mesh(path), None
    except Exception:  # noqa: BLE001 - some benchmark meshes touch themselves along an edge
        import trimesh

        return trimesh.load(path, process=False, force="mesh"), "loaded without validation (non-manifold edges)"


def inversecsg_tree_errors(folder, mesh) -> dict:
    """Relative volume error of InverseCSG's own tree (``sketch_final.scad``) against the mesh.

    A count from a tree further from the mesh than ours is not the same quality bar.
    Two readings: ``inversecsg_rel_volume_error``, the program as OpenSCAD draws it
    (its cylinders and spheres are ``$fn = 12`` polygons), and
    ``inversecsg_rel_volume_error_round``, every cylinder and sphere meshed with at
    least 64 fragments, as our own trees are (their ``$fn`` taken as a display
    setting; the fairer figure for InverseCSG's solver, which works with round
    primitives). A failure is reported, not raised.
    """
    from ..csg.scad import read_scad
    from ..metrics import rel_volume_error

    readings = (("inversecsg_rel_volume_error", None), ("inversecsg_rel_volume_error_round", 64))
    row: dict = {}
    try:
        tree = read_scad(Path(folder) / "sketch_final.scad")
    except Exception as exc:  # noqa: BLE001 - a metric failure is reported, not fatal
        for key, _ in readings:
            row[key], row[f"{key}_error"] = None, f"{type(exc).__name__}: {exc}"
        return row
    for key, fragments in readings:
        try:
            row[key] = float(rel_volume_error(tree, mesh, min_fragments=fragments))
        except Exception as exc:  # noqa: BLE001 - a metric failure is reported, not fatal
            row[key], row[f"{key}_error"] = None, f"{type(exc).__name__}: {exc}"
    return row


def tree_validity(tree, problem, *, volume_samples: int = 1_000_000, seed: int = 0) -> dict:
    """Our validity test applied to any tree: the CIT representatives it classifies
    against their label (``cit_errors`` of ``cits``) and, of ``volume_samples`` seeded
    points, those in pure CITs it classifies against their CIT's label
    (``volume_errors`` of ``volume_checked``; ``synth.run.volume_check``, the check
    ``synthesize`` runs). Our trees pass it by construction; InverseCSG's were not
    asked to (read with round primitives, as ``inside`` evaluates them)."""
    import numpy as np

    from ..csg.evaluate import inside
    from ..synth.run import volume_check

    labels = np.asarray(problem.labels, bool)
    row = {"cit_errors": int(np.sum(inside(tree, problem.points) != labels)), "cits": int(len(labels))}
    if volume_samples:
        errors, checked, _ = volume_check(tree, problem, None, volume_samples, seed, mesh_samples=0)
        row.update(volume_errors=errors, volume_checked=checked)
    return row


def foreign_surfaces(tree, problem, *, min_cits: int = 3) -> list:
    """The halfspace surfaces of ``tree``'s leaves that none of ``problem``'s surfaces
    stands for: those whose inside, on the CIT representatives, differs from that of
    every problem surface and of its complement in at least ``min_cits`` of them (an
    offset rounded to 0.001 moves few representatives; a surface we did not detect
    moves many). Surfaces with every representative on one side are left out, and
    repeats (the same inside) are given once."""
    import numpy as np

    from ..csg.solids import Solid
    from ..csg.tree import Leaf, walk

    points = np.asarray(problem.points, float)
    ours = np.asarray(problem.signs, dtype=bool).T  # (k, m): each surface's inside on the representatives
    found, seen = [], set()
    for node in walk(tree):
        if not isinstance(node, Leaf):
            continue
        primitive = node.primitive
        for surface in (primitive.halfspaces() if isinstance(primitive, Solid) else (primitive,)):
            side = surface.inside(points)
            if side.all() or not side.any():
                continue
            key = side.tobytes() if side[0] else (~side).tobytes()
            if key in seen:
                continue
            seen.add(key)
            distance = min(int((ours != side).sum(axis=1).min(initial=len(points))),
                           int((ours == side).sum(axis=1).min(initial=len(points))))
            if distance >= min_cits:
                found.append(surface)
    return found


def benchmark_tasks(data: Path, models: list[str] | None, *, split_parts: bool = True, **options):
    """One runner task per model folder that exists under ``data``."""
    from ..errors import InputError
    from .runner import Task

    chosen = models or MODELS
    missing = [m for m in chosen if not (data / m / "csg_high_res.off").exists()]
    if missing:
        raise InputError(f"models not found under {data}: {' '.join(missing)}")
    arg = "scheduler" if split_parts else None  # split_parts: large models' parts go to the cluster too
    return [Task(m, TASK, {"folder": str(data / m), **options}, scheduler_arg=arg) for m in chosen]


def markdown_table(records: dict[str, dict]) -> str:
    """The per-model table and a totals line."""
    def fmt(value, spec):
        return "–" if value is None else format(value, spec)

    head = ("| model | status | nodes | plane leaves | InverseCSG | its vol. err (round) | truth | valid | rel. vol. err | Hausdorff "
            "| front s | synth s "
            "| opt s | greedy s | merge s | restarts s | total s | path | optimal / parts | fallback |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    done = []
    for model, r in records.items():
        if r.get("status") != "ok":
            lines.append(f"| {model} | {r.get('status')}: {str(r.get('error', ''))[:50]} |" + " |" * (head.count("|") - 3))
            continue
        done.append(r)
        t = r.get("timing", {})
        front = sum(v for k, v in t.items() if k not in ("synth", "simplify", "optimize", "contract", "validate", "total",
                                                          "greedy", "literals", "merge", "restarts"))
        restarts = fmt(t.get("restarts") if r.get("restarts") else None, ".1f")
        lines.append(
            f"| {model} | ok | {r['nodes']} | {fmt(r.get('nodes_before_contract'), 'd')} "
            f"| {fmt(r.get('inversecsg_nodes'), 'd')} | {fmt(r.get('inversecsg_rel_volume_error_round'), '.3%')} "
            f"| {fmt(r.get('gt_nodes'), 'd')} "
            f"| {r.get('valid')} | {fmt(r.get('rel_volume_error'), '.3%')} | {fmt(r.get('hausdorff_rel'), '.3%')} "
            f"| {front:.1f} | {t.get('synth', 0):.1f} | {t.get('optimize', 0):.1f} | {t.get('greedy', 0):.1f} | {t.get('merge', 0):.1f} | {restarts} "
            f"| {t.get('total', 0):.1f} "
            f"| {r.get('path', 'cegis')} "
            f"| {r.get('optimal_segments')} / {r.get('parts')} | {r.get('fallback_segments')}"
            + (f" + {r['greedy_parts']} greedy" if r.get("greedy_parts") else "") + " |")
    if done:
        paired = [r for r in done if r.get("inversecsg_nodes")]
        lines += ["", (
            f"{len(done)} models: mean nodes {sum(r['nodes'] for r in done) / len(done):.1f}"
            + (f" ({sum(r['nodes_before_contract'] for r in done) / len(done):.1f} with one leaf per plane)"
               if all("nodes_before_contract" in r for r in done) else "")
            + (f" (InverseCSG {sum(r['inversecsg_nodes'] for r in paired) / len(paired):.1f})" if paired else "")
            + f", above InverseCSG: {sum(r['nodes'] > r['inversecsg_nodes'] for r in paired)}"
            + (f" ({sum(r['nodes'] > r['inversecsg_nodes'] and (r.get('inversecsg_rel_volume_error_round') or 0) > 0.01 for r in paired)}"
               " of them where InverseCSG's tree, with its round primitives meshed finely, is more than 1% off the mesh in volume)"
               if any("inversecsg_rel_volume_error_round" in r for r in paired) else "")
            + (f", a restart's tree kept on {sum(r['restart_seed'] != r.get('seed', 0) for r in done if 'restart_seed' in r)}"
               f" of the {sum(len(r['restart_nodes']) > 1 for r in done if 'restart_nodes' in r)} restarted"
               if any(r.get("restarts") for r in done) else "")
            + f", valid: {sum(bool(r.get('valid')) for r in done)}"
            + f", rel. volume error > 1%: {sum((r.get('rel_volume_error') or 0) > 0.01 for r in done)}"
            + f", slowest {max(r['timing'].get('total', 0) for r in done):.0f} s"
            + f", peak RSS {max(r.get('peak_rss_mb') or 0 for r in done):.0f} MB")]
    return "\n".join(lines) + "\n"


__all__ = ["MODELS", "run_model", "benchmark_tasks", "inversecsg_tree_errors", "markdown_table", "default_data_dir"]
