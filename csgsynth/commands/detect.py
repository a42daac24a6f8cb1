"""``csgsynth detect MODEL -o problem.json``: run the geometry front end.

MODEL is a closed mesh (``.off .stl .obj .ply``), a CSG tree (``.scad .json``, meshed
first) or a point cloud (``.xyz .pcd`` or a ``.ply`` without faces; needs the
``[scan]`` extra). The output is the :class:`~csgsynth.problem.Problem` as JSON
(byte-identical for the same ``--seed``); progress goes to stderr, a summary to
stdout.
"""

from __future__ import annotations

import argparse
import sys
import time


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def noise_level(text: str) -> float:
    """``--noise``: a fraction of the bounding-box diagonal in [0, 0.1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not 0.0 <= value <= 0.1:
        raise argparse.ArgumentTypeError(f"must be a fraction of the diagonal in [0, 0.1], got {text}")
    return value


NOISE_HELP = ("expected vertex noise of the input as a fraction of its bounding-box diagonal, e.g. 0.005 "
              "(default: 0 for a mesh, a clean CAD tessellation; 0.005 for a point cloud's Poisson surface)")


RESIDUAL_CHOICES = {"none": False, "cylinders": ("cylinder",), "all": True}
RESIDUAL_HELP = ("what to fit to the small face patches the primitive selection leaves unlabelled, on clean "
                 "meshes: cylinders (the default: small holes and bosses RANSAC missed; concave arcs under "
                 "180 degrees, fillets, are left), all (planes too: on "
                 "tessellated round surfaces these are mostly single facets, and they cost nodes) or none")


SLOT_HELP = ("also add the planes through cylinder axes where a plane is tangent to the cylinder (where a "
             "slot's or an arm's straight part ends); off by default: smaller trees for slotted parts and arms "
             "ending in bosses, larger ones for many other parts")


def frontend_options(noise: float | None, residual: str | None = None, slot_planes: bool = False):
    """The front end's options for ``--noise`` (None: the input's default),
    ``--residual-surfaces`` (None: the default) and ``--slot-planes``."""
    from dataclasses import replace

    from ..errors import InputError
    from ..geometry.frontend import FrontendOptions
    from ..geometry.tolerances import Tolerances

    options = FrontendOptions(slot_planes=bool(slot_planes))
    if residual is not None:
        if noise and residual != "none":
            raise InputError(f"--residual-surfaces {residual} fits exact patches of a clean mesh; it does not apply "
                             "with --noise")
        options = replace(options, residual_surfaces=RESIDUAL_CHOICES[residual])
    return options if noise is None else replace(options, tolerances=Tolerances(noise=noise))


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "detect",
        help="surfaces, auxiliary planes, solid candidates and CITs of a model (a problem.json)",
        description=(
            "Run the front end (InverseCSG 4.1-4.2): detect surface primitives, add auxiliary planes, "
            "build solid candidates, sample and label CITs, segment the positive CITs."
        ),
    )
    parser.add_argument("model", help="mesh (.off .stl .obj .ply), tree (.scad .json) or point cloud (.xyz .pcd .ply)")
    parser.add_argument("-o", "--output", required=True, help="problem JSON to write")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random step (default 0)")
    parser.add_argument("--force", action="store_true", help="overwrite the output")
    parser.add_argument("--segment-size", type=_positive_int, default=None, metavar="N", help="most positive CITs per segment (default 24)")
    parser.add_argument("--max-memory", type=_positive_int, default=None, metavar="MB", help="memory budget of sampling in MB (default 1024)")
    parser.add_argument("--noise", type=noise_level, default=None, metavar="FRACTION", help=NOISE_HELP)
    parser.add_argument("--residual-surfaces", choices=tuple(RESIDUAL_CHOICES), default=None, help=RESIDUAL_HELP)
    parser.add_argument("--slot-planes", action="store_true", help=SLOT_HELP)
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..output import atomic_output, check_output_path

    check_output_path(args.output, args.force)
    options = frontend_options(args.noise, args.residual_surfaces, args.slot_planes)
    if args.segment_size is not None:
        options = replace(options, max_segment_size=args.segment_size)
    if args.max_memory is not None:
        options = replace(options, max_memory=args.max_memory << 20)
    start = time.perf_counter()

    def progress(stage: str, message: str) -> None:
        if not args.quiet:
            print(f"[{time.perf_counter() - start:7.2f}s] {stage}: {message}", file=sys.stderr, flush=True)

    result = detect(args.model, seed=args.seed, options=options, progress=progress)
    with atomic_output(args.output, args.force) as tmp:
        result.problem.save(tmp)
    print(summary(result, args.output))
    return 0


def detect(model, *, seed: int = 0, options=None, progress=None):
    """Python entry point of ``csgsynth detect``: a path in, a FrontendResult out."""
    from ..geometry.frontend import FrontendOptions, build_problem
    from ..geometry.pointcloud import build_problem_from_points, is_point_cloud_file, read_point_cloud

    options = options or FrontendOptions()
    if is_point_cloud_file(model):
        points, normals = read_point_cloud(model)
        return build_problem_from_points(points, normals, seed=seed, options=options, progress=progress)
    from ..geometry.io import load_model

    mesh = load_model(model).mesh
    return build_problem(mesh, seed=seed, options=options, progress=progress)


def summary(result, output) -> str:
    """A few lines: counts per stage and seconds."""
    s = result.stats
    kinds = ", ".join(f"{v} {k}" for k, v in s["surfaces"].items()) or "none"
    solids = ", ".join(f"{v} {k}" for k, v in s["solids"].items()) or "none"
    times = " ".join(f"{k} {v:.2f}s" for k, v in result.timings.items())
    return "\n".join(
        [
            f"wrote {output}",
            f"surfaces: {kinds}; auxiliary planes: {s['auxiliary_planes']}; solid candidates: {solids}",
            f"CITs: {s['cits']} ({s['positive_cits']} positive, {s['impure_cits']} impure, "
            f"impure volume {100 * s['impure_volume_fraction']:.2f}%); segments: {s['segments']}",
            f"time: {times}",
        ]
    )


__all__ = ["register", "run", "detect", "summary"]
