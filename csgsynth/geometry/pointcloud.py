"""Point-cloud input (the optional ``[scan]`` extra, open3d).

A point cloud has no inside; the route to a Problem is:

1. read ``.ply`` (vertices only), ``.pcd`` or ``.xyz`` points (normals if present);
2. estimate normals from the ``k`` nearest neighbours and orient them consistently
   (open3d's tangent-plane propagation), unless the file has normals;
3. screened Poisson reconstruction (open3d) of a closed surface, flipped outward if
   its volume is negative, cleaned to a single closed component;
4. the same front end as for meshes on that surface: detection, CIT labels by its
   winding number. The surface rounds sharp edges and ripples, so detection treats
   it as a mesh with vertex noise of :data:`RECONSTRUCTION_NOISE` of the diagonal
   (unless the options give their own tolerances). Measured on 20,000 points sampled
   from benchmark meshes 011, 096 and 145 (Algorithm 1's error against the mesh):
   2.0%, 4.6% and 4.0% at 0.2%; 2.5%, 2.3% and 2.8% at 0.5%; with a clean mesh's
   tolerances 096 gave 498 surfaces and 49%. The Poisson surface itself is 0.9%,
   3.1% and 2.2% off the mesh.

Without open3d installed every entry point raises an InputError naming the extra.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError

POINT_CLOUD_FORMATS = ("ply", "pcd", "xyz")
MIN_POINTS = 100
# Vertex noise (fraction of the diagonal) the detector assumes on a Poisson surface of
# octree depth 8 (see the module docstring).
RECONSTRUCTION_NOISE = 0.005
SCAN_EXTRA_MESSAGE = (
    "point-cloud input needs the optional [scan] extra (open3d): "
    "pip install 'csgsynth[scan]'  (or: pip install open3d)"
)


def require_open3d():
    """The open3d module, or InputError saying which extra to install (or, when it is
    installed but does not load, which library it misses)."""
    try:
        import open3d
    except ModuleNotFoundError:
        raise InputError(SCAN_EXTRA_MESSAGE) from None
    except ImportError as exc:  # installed, but a shared library it links is missing
        hint = " (on Debian/Ubuntu: apt install libusb-1.0-0)" if "libusb" in str(exc) else ""
        raise InputError(f"open3d (the [scan] extra) is installed but does not load: {exc}{hint}") from None
    return open3d


def is_point_cloud_file(path) -> bool:
    """True for ``.pcd`` / ``.xyz`` files and for ``.ply`` files without faces."""
    file = Path(path)
    suffix = file.suffix.lower().lstrip(".")
    if suffix in ("pcd", "xyz"):
        return True
    if suffix != "ply" or not file.is_file():
        return False
    with open(file, "rb") as handle:
        head = handle.read(65536)
    if not head.startswith(b"ply"):
        return False  # not PLY at all: the mesh reader names the problem
    end = head.find(b"end_header")
    header = head[: end if end >= 0 else len(head)].decode("ascii", "replace")
    for line in header.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == "element" and parts[1] == "face":
            return int(parts[2]) == 0
    return True


def read_point_cloud(path) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (and normals, when the file has them) of a point-cloud file.

    Returns
    -------
    points : (n, 3) float
    normals : (n, 3) float or None
    """
    o3d = require_open3d()
    file = Path(path)
    if not file.is_file():
        raise InputError(f"no such file: {file}")
    suffix = file.suffix.lower().lstrip(".")
    if suffix not in POINT_CLOUD_FORMATS:
        raise InputError(f"{file}: not a point-cloud format (expected {', '.join(POINT_CLOUD_FORMATS)})")
    if suffix == "ply":
        with open(file, "rb") as handle:
            head = handle.read(65536)
        if not head.startswith(b"ply") or b"end_header" not in head:
            raise InputError(f"{file}: not a PLY file (no 'ply' ... 'end_header' header)")
    cloud = o3d.io.read_point_cloud(str(file), format=suffix)
    points = np.asarray(cloud.points, dtype=float)
    if len(points) == 0:
        raise InputError(f"{file}: no points could be read from this {suffix.upper()} file")
    normals = np.asarray(cloud.normals, dtype=float) if cloud.has_normals() else None
    return points, normals


def check_points(points) -> np.ndarray:
    """``(n, 3)`` finite points with ``n >= MIN_POINTS`` and a non-flat extent."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {pts.shape}")
    if len(pts) < MIN_POINTS:
        raise InputError(f"a point cloud needs at least {MIN_POINTS} points, got {len(pts)}")
    if not np.all(np.isfinite(pts)):
        raise InputError(f"point cloud has {int(np.count_nonzero(~np.isfinite(pts).all(axis=1)))} non-finite points")
    if np.min(np.ptp(pts, axis=0)) <= 1e-9 * max(float(np.max(np.ptp(pts, axis=0))), 1e-300):
        raise InputError("point cloud is flat (zero extent along some axis): it bounds no volume")
    return pts


def reconstruct_surface(points, normals=None, *, neighbours: int = 30, depth: int = 8):
    """Closed triangle mesh through ``points`` by screened Poisson reconstruction.

    Parameters
    ----------
    points : (n, 3) float
    normals : (n, 3) float, optional
        Outward normals; estimated and oriented from the points if not given.
    neighbours : int
        Neighbours for normal estimation and orientation.
    depth : int
        Octree depth of the Poisson solve (8: cells of 1/256 of the extent).

    Returns
    -------
    mesh : trimesh.Trimesh
        Closed, outward-oriented (the largest closed component is kept).
    """
    import trimesh

    pts = check_points(points)
    o3d = require_open3d()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    if normals is None:
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=int(neighbours)))
        cloud.orient_normals_consistent_tangent_plane(int(neighbours))
    else:
        cloud.normals = o3d.utility.Vector3dVector(np.asarray(normals, dtype=float))
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        # One thread: PoissonRecon's parallel accumulation rounds differently from run
        # to run, and the same points gave other surfaces (011's problem: 2.1% to 2.8% off).
        surface, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=int(depth), n_threads=1)
    mesh = trimesh.Trimesh(np.asarray(surface.vertices), np.asarray(surface.triangles), process=True)
    parts = [p for p in mesh.split(only_watertight=True)]
    if not parts:
        raise InputError("Poisson reconstruction of the point cloud is not a closed surface")
    mesh = max(parts, key=lambda p: abs(float(p.volume)))
    # Propagated normals are only consistent, not outward: a negative volume means
    # the whole surface came out inside-out.
    if float(mesh.volume) < 0:
        mesh.invert()
    return mesh


def scan_surface(points, normals=None, *, depth: int = 8, progress=None):
    """:func:`reconstruct_surface` of checked ``points``, announced on ``progress``."""
    pts = check_points(points)
    (progress or (lambda stage, message: None))("reconstruct", f"Poisson reconstruction of {len(pts)} points")
    return reconstruct_surface(pts, normals, depth=depth)


def scan_options(options=None):
    """``options`` (default ``FrontendOptions()``) for a Poisson surface: unless they
    give tolerances, those of a mesh with :data:`RECONSTRUCTION_NOISE` vertex noise."""
    from dataclasses import replace

    from .frontend import FrontendOptions
    from .tolerances import Tolerances

    options = options or FrontendOptions()
    if options.tolerances is None:
        options = replace(options, tolerances=Tolerances(noise=RECONSTRUCTION_NOISE))
    return options


def build_problem_from_points(points, normals=None, *, seed: int = 0, options=None, progress=None, depth: int = 8):
    """Point cloud -> closed surface -> :func:`~.frontend.build_problem`.

    ``options.tolerances`` None (the default): detection assumes vertex noise of
    :data:`RECONSTRUCTION_NOISE` of the diagonal.

    Returns
    -------
    result : FrontendResult
        ``result.stats["reconstruction_faces"]`` gives the size of the Poisson mesh,
        ``result.stats["detection_noise"]`` the noise level detection assumed.
    """
    from .frontend import build_problem

    mesh = scan_surface(points, normals, depth=depth, progress=progress)
    options = scan_options(options)
    result = build_problem(mesh, seed=seed, options=options, progress=progress)
    result.stats["reconstruction_faces"] = int(len(mesh.faces))
    result.stats["detection_noise"] = float(options.tolerances.noise)
    return result


__all__ = [
    "POINT_CLOUD_FORMATS",
    "MIN_POINTS",
    "RECONSTRUCTION_NOISE",
    "SCAN_EXTRA_MESSAGE",
    "require_open3d",
    "is_point_cloud_file",
    "read_point_cloud",
    "check_points",
    "reconstruct_surface",
    "scan_surface",
    "scan_options",
    "build_problem_from_points",
]
