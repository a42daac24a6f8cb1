"""Front-end benchmark over the InverseCSG models.

For every model: surfaces per kind, auxiliary planes, solid candidates, CITs, positive
CITs, impure-CIT volume fraction, segments and seconds per stage; the describability
check (Algorithm 1's tree against the mesh, Monte Carlo on ``--mc`` seeded points; again
with the unseen cells sampled, ``err%r``, and with Algorithm 1's terms grown, ``err%g``);
for the 9 models with a ``csg.scad``, the ground-truth surfaces that bound the solid
and are not matched by a problem surface (also with the detector's residual pass
fitting planes too, not only cylinders);
noise rows (vertex noise of ``--levels``, default 1% and 2% of the diagonal, errors
against the clean mesh, with :func:`noise_oracle`'s reference: the clean mesh's own
surfaces on the noisy mesh) and a remeshed row (trimesh subdivision) for
``--noise-models``.

Usage::

    .venv/bin/python benchmarks/frontend.py --data ../shared/benchmarks/inversecsg --noise-models
    .venv/bin/python benchmarks/frontend.py --models --noise-models 011 096 145 160 \
        --levels 0.0025 0.005 0.01 0.02 --out benchmarks/results/frontend_noise.json

write ``benchmarks/results/frontend.json`` (the 50 models) and ``frontend_noise.json``
(noise and remeshed rows) and print a table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from csgsynth.bench.inversecsg import noisy_mesh as noisy  # noqa: E402
from csgsynth.csg.evaluate import inside as tree_inside, node_count  # noqa: E402
from csgsynth.csg.surfaces import Cone, Cylinder, Plane, Sphere, Torus  # noqa: E402
from csgsynth.encodings.template import literals_from_problem  # noqa: E402
from csgsynth.geometry.auxiliary import surface_faces  # noqa: E402
from csgsynth.geometry.cit import match_signs, sign_matrix  # noqa: E402
from csgsynth.geometry.frontend import FrontendOptions, build_problem, naive_inside  # noqa: E402
from csgsynth.geometry.io import load_mesh  # noqa: E402
from csgsynth.geometry.labels import label_points  # noqa: E402
from csgsynth.synth.divide import greedy_cover  # noqa: E402

MODELS = (
    "011 039 041 056 060 067 068 081 082 091 096 101 107 109 112 114 117 123 126 127 128 129 130 131 133 "
    "139 140 142 143 144 145 146 147 148 150 152 153 155 156 157 158 159 160 161 162 167 168 169 170 176"
).split()
GT_MODELS = "144 145 153 157 158 159 160 161 162".split()
NOISE_MODELS = "011 096 145 160".split()
ROUND_KINDS = ("sphere", "cylinder", "cone", "torus")
GT_TOL = 1e-3
GT_MIN_AREA = 1e-6
GT_PLANE_ANGLE = 1.0  # degrees
REFINE_ROUNDS = 4  # the describability check's rounds of sampling for unseen cells


def diagonal(mesh) -> float:
    return float(np.linalg.norm(np.ptp(np.asarray(mesh.bounds, float), axis=0)))


def same_surface(a, b, diag: float, angle_deg: float = 1.0, offset: float = 0.002, radius: float = 0.01) -> bool:
    """Plane: angle < 1 deg, offset < 0.2% of diag; round: axis/centre as planes, radii within 1%."""
    if a.kind != b.kind:
        return False
    cos_limit = math.cos(math.radians(angle_deg))
    tol = offset * diag
    if isinstance(a, Plane):
        dot = float(np.dot(a.normal, b.normal))
        return abs(dot) >= cos_limit and abs(a.offset - math.copysign(1.0, dot) * b.offset) <= tol
    if isinstance(a, Sphere):
        return np.linalg.norm(np.subtract(a.center, b.center)) <= tol and abs(a.radius - b.radius) <= radius * a.radius
    axis_a, axis_b = np.asarray(a.axis), np.asarray(b.axis)
    if abs(float(axis_a @ axis_b)) < cos_limit:
        return False
    if isinstance(a, Cylinder):
        d = np.subtract(a.point, b.point)
        off_axis = np.linalg.norm(d - (d @ axis_a) * axis_a)
        return off_axis <= tol and abs(a.radius - b.radius) <= radius * a.radius
    if isinstance(a, Cone):
        return (
            np.linalg.norm(np.subtract(a.apex, b.apex)) <= tol
            and float(axis_a @ axis_b) > 0
            and abs(a.half_angle - b.half_angle) <= radius * a.half_angle
        )
    if isinstance(a, Torus):
        return (
            np.linalg.norm(np.subtract(a.center, b.center)) <= tol
            and abs(a.major_radius - b.major_radius) <= radius * a.major_radius
            and abs(a.minor_radius - b.minor_radius) <= radius * a.minor_radius
        )
    return False


def unmatched(reference, found, diag: float) -> list:
    return [s for s in reference if not any(same_surface(s, f, diag) for f in found)]


def error_cells(problem, points) -> tuple[float, float]:
    """Of ``points`` (those Algorithm 1 gets wrong): the share in cells no CIT sample
    reached (their sign vector is no CIT's, so Algorithm 1 leaves them out: a sampling
    limit, not a missing surface) and the share in impure CITs (inside and outside
    samples in one cell: a surface the detector did not find)."""
    if not len(points):
        return 0.0, 0.0
    index = match_signs(np.asarray(problem.signs, bool), sign_matrix(problem.surfaces, points))
    seen = index >= 0
    impure = np.zeros(len(points), bool)
    impure[seen] = np.asarray(problem.impurity)[index[seen]] > 0
    return float(np.mean(~seen)), float(np.mean(impure))


def describability(problem, mesh, n: int, seed: int, tree=None) -> dict:
    """Algorithm 1's error against the mesh on ``n`` seeded points of the box, with the
    share of the error within 0.5% of the diagonal of a round surface (tessellation)
    and the shares in unsampled cells and impure CITs (:func:`error_cells`); of
    ``tree`` instead of Algorithm 1's when given."""
    rng = np.random.default_rng(seed)
    box = np.asarray(problem.bbox, float)
    pts = box[0] + rng.random((n, 3)) * (box[1] - box[0])
    truth = label_points(mesh, pts)
    values = naive_inside(problem, pts) if tree is None else tree_inside(tree, pts)
    wrong = np.flatnonzero(truth != values)
    rounds = [s for s in problem.surfaces if s.kind in ROUND_KINDS]
    near_round = 0
    if rounds and len(wrong):
        dist = np.min(np.abs(np.stack([s.f(pts[wrong]) for s in rounds], axis=1)), axis=1)
        near_round = int(np.count_nonzero(dist <= 0.005 * diagonal(mesh)))
    inside = int(truth.sum())
    unseen, impure = error_cells(problem, pts[wrong])
    return {
        "rel_volume_error": len(wrong) / inside,
        "error_near_round_fraction": near_round / len(wrong) if len(wrong) else 0.0,
        "error_unsampled_fraction": unseen,
        "error_impure_fraction": impure,
        "mc_points": n,
    }


def grown_terms(problem, mesh, n: int, seed: int) -> dict:
    """The describability check with Algorithm 1's terms grown: the greedy cover of the
    positive CITs (``synth.divide.greedy_cover``: each term drops literals while it
    covers no negative CIT), which reaches into cells no sample reached as the naive
    union of full sign vectors cannot. Same surfaces, same CITs; its error is what the
    surfaces can describe without resampling."""
    clock = time.perf_counter()
    cover = greedy_cover(problem, literals_from_problem(problem))
    seconds = time.perf_counter() - clock
    return {"nodes": node_count(cover), "seconds": seconds, **describability(problem, mesh, n, seed, tree=cover)}


def row(mesh, result, mc: int, seed: int, reference_mesh=None) -> dict:
    out = {
        "faces": int(len(mesh.faces)),
        "stats": result.stats,
        "timings": result.timings,
    }
    out.update(describability(result.problem, reference_mesh if reference_mesh is not None else mesh, mc, seed + 1))
    return out


def ground_truth(model_dir: Path, mesh, problem) -> dict:
    from csgsynth.csg.evaluate import surfaces
    from csgsynth.csg.scad import read_scad

    diag = diagonal(mesh)
    truth = list(dict.fromkeys(surfaces(read_scad(model_dir / "csg.scad"))))
    # A surface bounds the solid where mesh faces lie on it (vertices within GT_TOL of
    # the diagonal; normals within GT_PLANE_ANGLE of a plane's, as a flat face's are,
    # and within 26 degrees of a round surface's, as a tessellation's facets are) and
    # their area is not nil (162's tessellated sphere touches the planes of the cube it
    # was cut by in zero-area slivers). A looser angle for planes took the small facets
    # of 153's cylinders that pass within GT_TOL of a plane of its csg.scad (normals
    # 6 to 24 degrees off) for faces on that plane.
    round_patches = surface_faces(truth, mesh, tol=GT_TOL * diag)
    plane_patches = surface_faces(truth, mesh, tol=GT_TOL * diag, angle=math.radians(GT_PLANE_ANGLE))
    # A facet on a round surface of the csg.scad (its vertices on it, its normal
    # following it) is that surface's even where a plane tangent to it passes within
    # GT_TOL (153: strips of fillet-cylinder facets beside the planes they round off,
    # whose solid touches those planes along a line only).
    on_round = np.zeros(len(mesh.faces), dtype=bool)
    for s, r in zip(truth, round_patches):
        if not isinstance(s, Plane):
            on_round[r] = True
    plane_patches = [p[~on_round[p]] for p in plane_patches]
    patches = [p if isinstance(s, Plane) else r for s, p, r in zip(truth, plane_patches, round_patches)]
    area = np.asarray(mesh.area_faces)
    keep = [i for i, p in enumerate(patches) if len(p) and area[p].sum() > GT_MIN_AREA * area.sum()]
    bounding = [truth[i] for i in keep]
    missing = unmatched(bounding, problem.surfaces, diag)
    # Where an unmatched surface bounds the mesh: its share of the mesh area, and the
    # share of that lying on a problem surface as well (vertices within GT_TOL, normals
    # following it): 153's unmatched planes touch the mesh only in strips of facets of
    # a fillet cylinder the detector found, tangent to them.
    on_found = np.zeros(len(mesh.faces), dtype=bool)
    if missing:
        for patch in surface_faces(problem.surfaces, mesh, tol=GT_TOL * diag):
            on_found[patch] = True
    patch_of = {truth[i]: patches[i] for i in keep}  # truth holds each surface once
    rows = []
    for s in missing:
        patch = patch_of[s]
        share = float(area[patch].sum())
        rows.append({"kind": s.kind, **s.params(), "area_fraction": share / float(area.sum()),
                     "on_problem_surfaces": float(area[patch][on_found[patch]].sum()) / share})
    return {
        "gt_surfaces": len(truth),
        "gt_bounding": len(bounding),
        "gt_unmatched": rows,
    }


def noise_oracle(mesh, noisy_mesh, mc: int, seed: int, options, clean=None) -> dict:
    """A reference for a detector on ``noisy_mesh`` (``mesh`` with its vertices moved):
    Algorithm 1's error against the clean ``mesh`` when the problem is built on the
    noisy mesh from (a) the clean mesh's own detected surfaces, so that only the noisy
    inside/outside labels differ, and (b) those surfaces refitted by least squares on
    the noisy vertices of the facets the clean detection gave each. Not a bound: fewer,
    larger cells can average the label noise better (011 at 1%).

    ``clean``: ``detect_surfaces(mesh, seed=seed)``, when the caller has it already.
    """
    from csgsynth.geometry.detect import detect_surfaces
    from csgsynth.geometry.ransac_fit import refit, surface_row, to_surface

    clean = detect_surfaces(mesh, seed=seed) if clean is None else clean
    faces = np.asarray(noisy_mesh.faces)
    vertices = np.asarray(noisy_mesh.vertices, float)
    refitted = []
    for i, surface in enumerate(clean.surfaces):
        points = vertices[np.unique(faces[clean.face_labels == i])]
        row = refit(surface.kind, surface_row(surface), points, np.zeros_like(points))
        fitted = to_surface(surface.kind, row)
        if surface.kind == "plane" and float(np.dot(fitted.normal, surface.normal)) < 0:
            fitted = fitted.flipped()
        refitted.append(fitted)
    out = {}
    for name, surfaces in (("oracle_clean_surfaces", clean.surfaces), ("oracle_refitted", refitted)):
        built = build_problem(noisy_mesh, seed=seed, options=options, detection=surfaces)
        out[name] = describability(built.problem, mesh, mc, seed + 1)["rel_volume_error"]
    return out


def read_mesh(path: Path):
    """The project's validated mesh; for meshes it refuses for non-manifold edges
    (closed solids touching themselves along an edge, e.g. 146), trimesh's own load."""
    from csgsynth.errors import InputError

    try:
        return load_mesh(path)
    except InputError as exc:
        if "non-manifold" not in str(exc):
            raise
        import trimesh

        return trimesh.load(path, process=True)


def save(out: Path, results: dict) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(results, indent=1, default=float) + "\n")
    tmp.replace(out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(ROOT.parent / "shared/benchmarks/inversecsg"))
    parser.add_argument("--models", nargs="*", default=MODELS)
    parser.add_argument("--mc", type=int, default=1_000_000, help="Monte Carlo points of the describability check")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise-models", nargs="*", default=NOISE_MODELS)
    parser.add_argument("--levels", nargs="*", type=float, default=[0.01, 0.02],
                        help="vertex noise levels of the noise rows (none: only the subdivided rows)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/frontend.json"))
    parser.add_argument("--resume", action="store_true", help="keep the models already in --out")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    data = Path(args.data)
    options = FrontendOptions()
    out = Path(args.out)
    results = {"models": {}, "noise": {}, "remesh": {}, "errors": {}, "seed": args.seed, "mc": args.mc}
    if out.exists() and args.resume:
        results.update(json.loads(out.read_text()))
    bench_start = time.perf_counter()
    for model in args.models:
        if model in results["models"]:
            continue
        try:
            mesh = read_mesh(data / model / "csg_high_res.off")
            result = build_problem(mesh, seed=args.seed, options=options)
        except Exception as exc:  # a model that fails is reported, the others still run
            results["errors"][model] = f"{type(exc).__name__}: {exc}"
            print(f"{model}: {results['errors'][model]}", flush=True)
            continue
        entry = row(mesh, result, args.mc, args.seed)
        entry["greedy"] = grown_terms(result.problem, mesh, args.mc, args.seed + 1)
        # Algorithm 1 again once the cells no sample reached are sampled (the same
        # surfaces, refine_rounds on; off in the problem synthesis gets, see README).
        refined = build_problem(mesh, seed=args.seed, options=replace(options, refine_rounds=REFINE_ROUNDS),
                                detection=result.detection)
        entry["refined"] = {"cits": refined.stats["cits"], "added_samples": refined.stats["samples"] - result.stats["samples"],
                            **describability(refined.problem, mesh, args.mc, args.seed + 1)}
        if (data / model / "csg.scad").exists():
            entry.update(ground_truth(data / model, mesh, result.problem))
            # Again with the detector's residual pass fitting planes too (by default it
            # fits cylinders only to the small face patches its selection left unlabelled).
            with_residual = build_problem(mesh, seed=args.seed, options=replace(options, residual_surfaces=True))
            entry["gt_residual"] = ground_truth(data / model, mesh, with_residual.problem)
            entry["gt_residual"]["residual_surfaces"] = with_residual.stats["residual_surfaces"]
        results["models"][model] = entry
        save(out, results)
        print(format_row(model, entry), flush=True)
    frontend_total = sum(e["timings"]["total"] for e in results["models"].values())

    from csgsynth.geometry.tolerances import Tolerances

    for model in args.noise_models:
        if model in results["remesh"]:
            continue
        mesh = read_mesh(data / model / "csg_high_res.off")
        # The clean mesh's problem: its detection is the noise rows' reference, its
        # detected surfaces the remeshed row's.
        base = build_problem(mesh, seed=args.seed, options=options)
        clean = base.detection
        for level in args.levels:
            noisy_mesh = noisy(mesh, level, args.seed)
            opts = replace(options, tolerances=Tolerances(noise=level))
            result = build_problem(noisy_mesh, seed=args.seed, options=opts)
            entry = row(noisy_mesh, result, args.mc, args.seed, reference_mesh=mesh)
            entry.update(noise_oracle(mesh, noisy_mesh, args.mc, args.seed, options, clean=clean))
            results["noise"][f"{model}@{level}"] = entry
            print(format_row(f"{model} noise {100 * level:g}%", entry) + oracle_note(entry), flush=True)
        fine = mesh.subdivide()
        result = build_problem(fine, seed=args.seed, options=options)
        entry = row(fine, result, args.mc, args.seed, reference_mesh=mesh)
        diag = diagonal(mesh)
        detected_base = base.problem.surfaces[: base.stats["detected_surfaces"]]
        detected_fine = result.problem.surfaces[: result.stats["detected_surfaces"]]
        entry["remesh_missing"] = len(unmatched(detected_base, detected_fine, diag))
        entry["remesh_extra"] = len(unmatched(detected_fine, detected_base, diag))
        results["remesh"][model] = entry
        save(out, results)
        print(format_row(f"{model} subdivided", entry) + f"  missing {entry['remesh_missing']} extra {entry['remesh_extra']}", flush=True)

    results["frontend_seconds_total"] = frontend_total
    results["wall_seconds"] = time.perf_counter() - bench_start
    save(out, results)
    print(summary(results))
    print(f"wrote {out}")
    return 0


HEADER = (
    f"{'model':<18}{'faces':>6} {'pl':>4}{'sp':>3}{'cy':>4}{'co':>3}{'to':>3}{'aux':>4}{'sol':>5}"
    f"{'CITs':>7}{'pos':>6}{'impV%':>7}{'seg':>5}{'err%':>7}{'rnd%':>5}"
    f"{'det':>6}{'samp':>6}{'aux':>6}{'cit':>6}{'sol':>6}{'seg':>6}{'tot':>7}{'err%r':>7}{'err%g':>7}  GT unmatched"
)


def format_row(name: str, e: dict) -> str:
    s, t = e["stats"], e["timings"]
    kinds = s["surfaces"]
    gt = ""
    if "gt_unmatched" in e:
        gt = f"  {len(e['gt_unmatched'])}/{e['gt_bounding']}"
    return (
        f"{name:<18}{e['faces']:>6} {kinds.get('plane', 0):>4}{kinds.get('sphere', 0):>3}{kinds.get('cylinder', 0):>4}"
        f"{kinds.get('cone', 0):>3}{kinds.get('torus', 0):>3}{s['auxiliary_planes']:>4}{sum(s['solids'].values()):>5}"
        f"{s['cits']:>7}{s['positive_cits']:>6}{100 * s['impure_volume_fraction']:>7.2f}{s['segments']:>5}"
        f"{100 * e['rel_volume_error']:>7.3f}{100 * e['error_near_round_fraction']:>5.0f}"
        f"{t['detect']:>6.1f}{t['sample']:>6.1f}{t['auxiliary']:>6.1f}{t['cit']:>6.1f}{t['solids']:>6.1f}"
        f"{t['segment']:>6.1f}{t['total']:>7.1f}"
        + (f"{100 * e['refined']['rel_volume_error']:>7.3f}" if "refined" in e else f"{'':>7}")
        + (f"{100 * e['greedy']['rel_volume_error']:>7.3f}" if "greedy" in e else f"{'':>7}") + gt
    )


def oracle_note(e: dict) -> str:
    """The noise row's oracle errors (:func:`noise_oracle`), when measured."""
    if "oracle_refitted" not in e:
        return ""
    return (f"  oracle: clean surfaces {100 * e['oracle_clean_surfaces']:.2f}%, "
            f"refitted on noisy vertices {100 * e['oracle_refitted']:.2f}%")


def describe_unmatched(s: dict) -> str:
    """One unmatched ground-truth surface: its parameters, where it bounds the mesh."""
    params = {k: (np.round(v, 4).tolist() if isinstance(v, (list, tuple)) else round(v, 4)) for k, v in s.items()
              if k not in ("kind", "area_fraction", "on_problem_surfaces")}
    text = f"{s['kind']} {params}"
    if "area_fraction" in s:  # results written before these figures lack them
        text += (f": {s['area_fraction']:.1e} of the mesh area, {100 * s['on_problem_surfaces']:.0f}% of it "
                 f"on problem surfaces too")
    return text


def summary(results: dict) -> str:
    models = results["models"]
    lines = [HEADER]
    lines += [format_row(k, v) for k, v in models.items()]
    lines += [format_row(f"{k.split('@')[0]} noise {100 * float(k.split('@')[1]):g}%", v) + oracle_note(v)
              for k, v in results["noise"].items()]
    lines += [format_row(f"{k} subdivided", v) for k, v in results["remesh"].items()]
    if models:
        errors = {k: v["rel_volume_error"] for k, v in models.items()}
        over = {k: round(100 * v, 3) for k, v in errors.items() if v > 0.01}
        split = {k: f"{100 * models[k]['error_near_round_fraction']:.0f}% near round, "
                    f"{100 * models[k].get('error_unsampled_fraction', 0):.0f}% in unsampled cells, "
                    f"{100 * models[k].get('error_impure_fraction', 0):.0f}% in impure CITs" for k in over}
        slowest = max(models.items(), key=lambda kv: kv[1]["timings"]["total"])
        lines.append(
            f"front end: {results['frontend_seconds_total']:.1f} s over {len(models)} models; "
            f"slowest {slowest[0]} ({slowest[1]['faces']} faces) {slowest[1]['timings']['total']:.1f} s"
        )
        lines.append(f"describability error > 1%: {over or 'none'}")
        lines += [f"  {k}: of its error {v}" for k, v in split.items()]
        refined = {k: v["refined"]["rel_volume_error"] for k, v in models.items() if "refined" in v}
        if refined:
            over_r = {k: round(100 * v, 3) for k, v in refined.items() if v > 0.01}
            lines.append(f"with the unseen cells sampled (err%r, refine_rounds={REFINE_ROUNDS}): > 1%: {over_r or 'none'}"
                         + "".join(f"; {k} {100 * models[k]['error_near_round_fraction']:.0f}% near round surfaces"
                                   for k in over_r if k in models))
        grown = {k: v["greedy"] for k, v in models.items() if "greedy" in v}
        if grown:
            over_g = {k: round(100 * v["rel_volume_error"], 3) for k, v in grown.items() if v["rel_volume_error"] > 0.01}
            lines.append(f"with Algorithm 1's terms grown (err%g, the greedy cover of the positive CITs): > 1%: "
                         f"{over_g or 'none'}; its slowest cover {max(v['seconds'] for v in grown.values()):.1f} s")
        gt = {k: v["gt_unmatched"] for k, v in models.items() if "gt_unmatched" in v}
        for k, missing in gt.items():
            for s in missing:
                lines.append(f"  GT {k} unmatched {describe_unmatched(s)}")
        for k, v in models.items():
            if "gt_residual" in v:
                r = v["gt_residual"]
                lines.append(f"  GT {k} with residual planes too ({r['residual_surfaces']} residual surfaces): "
                             f"{len(r['gt_unmatched'])} of {r['gt_bounding']} unmatched"
                             + "".join(f"\n    {describe_unmatched(s)}" for s in r["gt_unmatched"]))
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
