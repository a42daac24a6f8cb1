"""The geometry front end: a closed mesh in, a :class:`~csgsynth.problem.Problem` out.

Stages (InverseCSG 4.1-4.2, 6), each timed:

``detect``
    Surface primitives (D1's RANSAC + graph cut), unless the caller passes them;
    then their directions are regularized (:mod:`.regularize`).
``sample``
    Stratified samples of the enlarged bounding box plus near-surface samples
    (surface samples pushed along +-normal), labelled by the generalized winding
    number of the mesh (:mod:`.labels`).
``auxiliary``
    Hidden planes at anchors, added greedily while they lower CIT impurity.
``cit``
    One representative per distinct sign vector, majority labels, impurity.
``solids``
    Solid primitive candidates from the surfaces.
``segment``
    HAC segments of the positive CITs.

The result is deterministic: every random step draws from ``seed``, and the Problem
holds no timings, so ``problem.save`` is byte-identical for the same seed.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import asdict, dataclass, field

import numpy as np

from ..csg.surfaces import Surface
from ..errors import InputError
from ..problem import Problem
from .auxiliary import auxiliary_planes, slot_planes, surface_faces
from .cit import VolumeSamples, cits_from_samples, impure_volume_fraction, sign_matrix, unseen_cell_samples, volume_samples
from .labels import label_points
from .regularize import regularize
from .segment import segment_positive_cits
from .solids import solid_candidates
from .tolerances import DEFAULT_RESIDUAL

FRONTEND_VERSION = 5
# Seed stream of the unseen-cell rounds (apart from the sampling's and from the
# Monte Carlo checks', which draw from the bare seed).
REFINE_STREAM = 11

# Bytes of detector state per mesh face (RANSAC's per-face arrays, the face graph of
# the selection, the patch lists), a bound rather than a measurement: the largest
# benchmark mesh has 36,002 faces, and 2,000,000 faces exhausted 3 GB after minutes.
DETECT_BYTES_PER_FACE = 2560


@dataclass(frozen=True)
class FrontendOptions:
    """Parameters of the front end; lengths are fractions of the bbox diagonal.

    Attributes
    ----------
    margin : float
        Enlargement of the sampled box around the mesh.
    cell : float
        Edge of the stratification cells of the box samples (1% of the diagonal
        gives about 10^5 box samples for a cube-shaped model).
    surface_spacing : float
        Mean spacing of the near-surface samples (two per surface sample).
    jitter : (float, float)
        Range of the normal offsets of the near-surface samples.
    max_memory : int
        Bytes the sampling and sign matrices may use (default 1 GiB): it caps the
        sample count and sets the chunk size of every (n, k) evaluation; detection
        refuses meshes of more than ``max_memory / DETECT_BYTES_PER_FACE`` faces
        (419,430 for 1 GiB) with a clear error rather than running out of memory.
    max_aux_planes, aux_min_gain : int
        At most this many auxiliary planes, each lowering the misclassified sample
        count by at least ``aux_min_gain``.
    angle_tol_deg : float
        Degrees for "parallel"/"perpendicular" (auxiliary planes, solids).
    regularize : bool
        Make directions within ``angle_tol_deg`` of each other exactly equal
        (:mod:`.regularize`), so solid candidates are bounded by problem surfaces.
    on_surface_tol : float
        Distance for a mesh face to lie on a surface (without detector labels).
    max_solids : int
        Cap on solid candidates.
    max_segment_size : int
        Most positive CITs per HAC segment.
    segment_distance : str
        ``"hamming"`` (sign vectors) or ``"euclidean"`` (representatives).
    impurity_threshold : float
        A CIT counts as impure in the reported volume fraction when more than this
        fraction of its samples disagree with its label.
    tolerances : Tolerances, optional
        Detection tolerances (``geometry.tolerances``); default ``Tolerances()``.
    detect_runs : int, optional
        RANSAC runs of the detector; default the detector's.
    residual_surfaces : bool or tuple of str
        Kinds the detector fits to the small face patches its selection leaves
        unlabelled (:func:`.detect.residual_surfaces`; clean meshes): True for planes
        and cylinders, False for none, default cylinders only
        (:data:`.tolerances.DEFAULT_RESIDUAL`). Cylinders are holes and bosses RANSAC's
        support missed (160's two cross holes; concave arcs under 180 degrees, fillets,
        are left unlabelled); the planes are mostly facets of round
        tessellations, and as literals and cuts they cost synthesis (067: 17 -> 25
        nodes, 068: 330 -> 365, 039: 157 -> 163).
    refine_rounds, refine_min_share : int, float
        After the auxiliary planes, up to ``refine_rounds`` rounds of as many uniform
        points as the box samples look for cells of the arrangement no sample reached
        (:func:`.cit.unseen_cell_samples`); those points are labelled and added (not
        as volume-uniform samples). Rounds stop when a round finds new cells in less
        than ``refine_min_share`` of its points. Off (0) by default: the cells it
        adds are slivers one sample wide, which the describability check needs (068's
        Algorithm 1 error 1.74% -> 0.42%) but which trees must then carve (011 15 ->
        19 nodes, 068 323 -> 338, for no smaller volume error).
    slot_planes : bool
        After the auxiliary planes, add the planes through cylinder axes where a
        plane is tangent to the cylinder (:func:`.auxiliary.slot_planes`: where a
        slot's or an arm's straight part ends), which no impurity test asks for but
        which let a tree write the slot as a box and cylinders. Off by default: on
        the benchmark they shrink 130's tree (29 -> 17 nodes) but the extra cells
        cost more models than they help (041 39 -> 49, 081 81 -> 103;
        ``benchmarks/results/slot/inversecsg.md``).
    """

    margin: float = 0.02
    cell: float = 0.01
    surface_spacing: float = 0.005
    jitter: tuple[float, float] = (0.0005, 0.01)
    max_memory: int = 1 << 30
    max_aux_planes: int = 64
    aux_min_gain: int = 4
    angle_tol_deg: float = 0.5
    regularize: bool = True
    on_surface_tol: float = 1e-3
    max_solids: int = 512
    max_segment_size: int = 24
    segment_distance: str = "hamming"
    impurity_threshold: float = 0.01
    tolerances: object | None = None
    detect_runs: int | None = None
    residual_surfaces: bool | tuple[str, ...] = DEFAULT_RESIDUAL
    refine_rounds: int = 0
    refine_min_share: float = 1e-4
    slot_planes: bool = False


@dataclass(frozen=True, eq=False)
class GivenSurfaces:
    """Surfaces supplied by the caller instead of a detector run (e.g. ground truth)."""

    surfaces: tuple[Surface, ...]
    face_labels: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class FrontendResult:
    """What :func:`build_problem` returns.

    Attributes
    ----------
    problem : Problem
    detection : object
        The detector's result (or :class:`GivenSurfaces`).
    timings : dict of str to float
        Seconds per stage and ``total``.
    stats : dict
        Counts for reports (surfaces per kind, auxiliary planes, CITs, ...).
    """

    problem: Problem
    detection: object
    timings: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)


def check_mesh(mesh) -> None:
    """InputError unless ``mesh`` is a closed triangle mesh with at least 4 faces.

    Closed means every edge is shared by an even number of faces: a solid that touches
    itself along an edge (four faces there) is closed, and its winding number, which
    labels the CITs, is still exact.
    """
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))))
    if faces.ndim != 2 or len(faces) < 4:
        raise InputError(f"a closed mesh needs at least 4 faces, got {len(faces)}")
    _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    odd = int(np.count_nonzero(counts % 2))
    if odd:
        raise InputError(f"mesh is not closed: {odd} edges are not shared by an even number of faces")
    if float(mesh.volume) <= 0:
        raise InputError(f"mesh encloses no volume (signed volume {float(mesh.volume):.6g}); are its faces inverted?")


def _as_detection(detection):
    if detection is None or hasattr(detection, "surfaces"):
        return detection
    surfaces = tuple(detection)
    if not all(isinstance(s, Surface) for s in surfaces):
        raise InputError("detection must be a Detection or a sequence of surfaces")
    return GivenSurfaces(surfaces)


def _run_detector(mesh, seed: int, options: FrontendOptions, deadline: float | None = None,
                  cutoff: float | None = None):
    from .detect import detect_surfaces
    from .tolerances import Tolerances

    kwargs = {} if options.detect_runs is None else {"runs": options.detect_runs}
    return detect_surfaces(mesh, seed=seed, tolerances=options.tolerances or Tolerances(),
                           residual=options.residual_surfaces, deadline=deadline, cutoff=cutoff, **kwargs)


def build_problem(
    mesh,
    *,
    seed: int = 0,
    options: FrontendOptions = FrontendOptions(),
    detection=None,
    progress=None,
    deadline: float | None = None,
    cutoff: float | None = None,
) -> FrontendResult:
    """Run the front end on a closed mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Closed, consistently oriented triangle mesh.
    seed : int
        Seed of every random step (detection, sampling).
    options : FrontendOptions
    detection : Detection or sequence of Surface, optional
        Surfaces to use instead of running the detector.
    progress : callable ``(stage: str, message: str) -> None``, optional
        Called when a stage starts (the CLI prints it on stderr).
    deadline : float, optional
        ``time.time()`` after which the detector starts no further RANSAC run
        (``stats["ransac_runs"]``); not part of the problem, which stays a function of
        the mesh, the seed and ``options`` whenever the deadline is not reached.
    cutoff : float, optional
        ``time.time()`` after which a RANSAC run in progress stops once it has found a
        candidate (``stats["ransac_deadline_reached"]``), likewise.

    Returns
    -------
    FrontendResult
    """
    check_mesh(mesh)
    if detection is None and len(mesh.faces) * DETECT_BYTES_PER_FACE > options.max_memory:
        limit = int(options.max_memory // DETECT_BYTES_PER_FACE)
        raise InputError(
            f"the mesh has {len(mesh.faces)} faces; surface detection handles at most {limit} within the memory "
            f"budget of {options.max_memory >> 20} MB (--max-memory): decimate the mesh or raise the budget")
    report = progress or (lambda stage, message: None)
    timings: dict[str, float] = {}
    start = clock = time.perf_counter()

    def lap(name):
        nonlocal clock
        now = time.perf_counter()
        timings[name] = now - clock
        clock = now

    diag = float(np.linalg.norm(np.ptp(np.asarray(mesh.bounds, float), axis=0)))
    angle_tol = math.radians(options.angle_tol_deg)
    detection = _as_detection(detection)
    if detection is None:
        report("detect", f"detecting surfaces on {len(mesh.faces)} faces")
        detection = _run_detector(mesh, seed, options, deadline, cutoff)
    detected = tuple(detection.surfaces)
    face_labels = getattr(detection, "face_labels", None)
    patches = surface_faces(detected, mesh, tol=options.on_surface_tol * diag, face_labels=face_labels)
    if options.regularize:
        detected = regularize(detected, mesh, patches, angle_tol=angle_tol)
    lap("detect")

    k_est = len(detected) + options.max_aux_planes
    max_points = max(int(options.max_memory) // (4 * (k_est + 64)), 10_000)
    report("sample", "sampling and labelling the volume")
    samples = volume_samples(
        mesh,
        lambda pts: label_points(mesh, pts),
        margin=options.margin,
        cell=options.cell,
        surface_spacing=options.surface_spacing,
        jitter=tuple(options.jitter),
        max_points=max_points,
        seed=seed,
    )
    lap("sample")

    report("auxiliary", f"auxiliary planes for {len(detected)} surfaces")
    detected_signs = sign_matrix(detected, samples.points, max_memory=options.max_memory)
    aux = auxiliary_planes(
        detected,
        mesh,
        points=samples.points,
        labels=samples.labels,
        signs=detected_signs,
        patches=patches,
        max_planes=options.max_aux_planes,
        min_gain=options.aux_min_gain,
        angle_tol=angle_tol,
        max_memory=options.max_memory,
        seed=seed,
        uniform=samples.uniform,
    )
    slots: tuple = ()
    if options.slot_planes:
        slots = tuple(slot_planes(detected + aux, tol=options.on_surface_tol * diag, angle_tol=angle_tol,
                                  offset_tol=1e-4 * diag))
        aux = aux + slots
    surfaces = detected + aux
    lap("auxiliary")

    report("cit", f"CITs over {len(surfaces)} surfaces")
    signs = np.hstack([detected_signs, sign_matrix(aux, samples.points, max_memory=options.max_memory)])
    del detected_signs
    if options.refine_rounds > 0:
        extra, extra_signs = unseen_cell_samples(
            surfaces, signs, samples.bbox, count=int(samples.uniform.sum()), rounds=options.refine_rounds,
            min_share=options.refine_min_share, seed=[int(seed), REFINE_STREAM], max_memory=options.max_memory)
        if len(extra):
            report("cit", f"{len(extra)} samples in cells the first samples missed")
            samples = VolumeSamples(
                points=np.concatenate([samples.points, extra]),
                labels=np.concatenate([samples.labels, np.asarray(label_points(mesh, extra), dtype=bool)]),
                uniform=np.concatenate([samples.uniform, np.zeros(len(extra), dtype=bool)]),
                bbox=samples.bbox,
            )
            signs = np.concatenate([signs, extra_signs])
    cits = cits_from_samples(surfaces, samples.points, samples.labels, signs=signs)
    del signs
    lap("cit")

    report("solids", "solid primitive candidates")
    solids = solid_candidates(
        surfaces,
        mesh,
        patches=list(patches) + [np.zeros(0, int)] * len(aux),
        angle_tol=angle_tol,
        tol=options.on_surface_tol * diag,
        max_solids=options.max_solids,
    )
    lap("solids")

    report("segment", f"segmenting {int(cits.labels.sum())} positive CITs")
    segments = segment_positive_cits(
        (cits.points, cits.signs, cits.labels),
        max_size=options.max_segment_size,
        seed=seed,
        distance=options.segment_distance,
    )
    lap("segment")
    timings["total"] = time.perf_counter() - start

    meta = {
        "frontend_version": FRONTEND_VERSION,
        "seed": int(seed),
        "options": _jsonable(asdict(options)),
        "detected_surfaces": len(detected),
        "auxiliary_planes": len(aux),
        "slot_planes": len(slots),
        "samples": int(len(samples.points)),
        "uniform_samples": int(samples.uniform.sum()),
    }
    problem = Problem.from_cits(surfaces, solids, cits, samples.bbox, segments=segments, meta=meta)
    kinds = Counter(s.kind for s in detected)
    detector_stats = getattr(detection, "stats", {})  # given surfaces have none
    stats = {
        "faces": int(len(mesh.faces)),
        "surfaces": {k: int(kinds[k]) for k in sorted(kinds)},
        "detected_surfaces": len(detected),
        "residual_surfaces": int(detector_stats.get("residual_surfaces", 0)),
        "ransac_runs": int(detector_stats.get("runs", 0)),
        "ransac_deadline_reached": bool(detector_stats.get("deadline_reached", False)),
        "auxiliary_planes": len(aux),
        "slot_planes": len(slots),
        "solids": {k: int(v) for k, v in sorted(Counter(s.kind for s in solids).items())},
        "samples": int(len(samples.points)),
        "cits": int(len(cits.points)),
        "positive_cits": int(cits.labels.sum()),
        "impure_cits": int(np.count_nonzero(cits.impurity > 0)),
        "impure_volume_fraction": impure_volume_fraction(cits, samples.uniform, options.impurity_threshold),
        "misclassified_volume_fraction": _misclassified_volume(cits, samples),
        "segments": int(segments.max()) + 1 if len(segments) and segments.max() >= 0 else 0,
    }
    return FrontendResult(problem=problem, detection=detection, timings=timings, stats=stats)


def _misclassified_volume(cits, samples) -> float:
    """Fraction of the uniform samples whose label differs from their CIT's label."""
    uniform = samples.uniform
    if not uniform.any():
        return 0.0
    wrong = cits.labels[cits.sample_cit[uniform]] != samples.labels[uniform]
    return float(np.count_nonzero(wrong) / np.count_nonzero(uniform))


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def naive_inside(problem: Problem, points, *, max_memory: int = 1 << 28) -> np.ndarray:
    """Inside test of Algorithm 1's tree (``naive_tree(problem)``) without building it.

    The naive tree is the union of the positive CITs' sign-vector terms, so a point
    is inside exactly when its sign vector over ``problem.surfaces`` is the sign
    vector of a positive CIT. This is the same set as ``inside(naive_tree(problem),
    points)`` (tests check it) at the cost of one sign matrix instead of
    ``positives x surfaces`` boolean arrays.

    Parameters
    ----------
    problem : Problem
    points : (n, 3) float
    max_memory : int
        Bytes per chunk of the sign matrix.

    Returns
    -------
    inside : (n,) bool
    """
    pts = np.asarray(points, dtype=float)
    k = len(problem.surfaces)
    positive = {bytes(np.packbits(row)) for row in problem.signs[problem.labels]}
    out = np.empty(len(pts), dtype=bool)
    rows = max(1024, int(max_memory) // (8 * (k + 8) * 4))
    for start in range(0, len(pts), rows):
        packed = np.packbits(sign_matrix(problem.surfaces, pts[start : start + rows]), axis=1)
        out[start : start + rows] = [bytes(r) in positive for r in packed]
    return out


def describability_error(problem: Problem, mesh, *, n: int = 1_000_000, seed: int = 0) -> float:
    """Relative volume error of Algorithm 1's tree against the mesh (Monte Carlo).

    ``vol(naive xor mesh) / vol(mesh)`` estimated on ``n`` seeded uniform points of
    ``problem.bbox``; the mesh side is :func:`~.labels.label_points`.
    """
    rng = np.random.default_rng(seed)
    box = np.asarray(problem.bbox, dtype=float)
    pts = box[0] + rng.random((int(n), 3)) * (box[1] - box[0])
    truth = label_points(mesh, pts)
    naive = naive_inside(problem, pts)
    inside_count = int(np.count_nonzero(truth))
    if inside_count == 0:
        raise InputError("no Monte Carlo point fell inside the mesh")
    return float(np.count_nonzero(truth != naive) / inside_count)


__all__ = [
    "FRONTEND_VERSION",
    "FrontendOptions",
    "FrontendResult",
    "GivenSurfaces",
    "check_mesh",
    "build_problem",
    "naive_inside",
    "describability_error",
]
