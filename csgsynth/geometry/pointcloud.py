"""Point-cloud input (the optional ``[scan]`` extra, open3d).

A point cloud has no inside; the route to a Problem is:

1. read ``.ply`` (vertices only), ``.pcd`` or ``.xyz`` points (normals if present);
2. estimate normals from the ``k`` nearest neighbours (open3d) and orient them
   consistently (:func:`orient_normals`), unless the file has normals;
3. screened Poisson reconstruction (open3d) of a closed surface, flipped outward if
   its volume is negative, cleaned to a single closed component;
4. every vertex of the surface moved onto the tangent plane of its nearest point
   (:func:`snap_to_points`: the Poisson solve smooths flat regions off the samples);
5. the same front end as for meshes on that surface. The surface still rounds sharp
   edges, so detection treats it as a mesh with vertex noise of
   :data:`RECONSTRUCTION_NOISE` of the diagonal (unless the options give their own
   tolerances). Measured on 20,000 points sampled from benchmark meshes 011, 096 and
   145 (seed 0; Algorithm 1's error against the mesh, 200,000 points): 2.2%, 0.3% and
   0.8% (seed 1 of the points: 2.0%, 0.3%, 1.5%); unsnapped, with open3d's
   orientation, 2.6%, 2.2% and 3.0% (and 3.04% on 145 on another machine: the solve's
   rounding differs between CPUs); with a clean mesh's tolerances 096 gave 498
   surfaces and 49%. The points' own winding number (:meth:`Scan.labels`) as the
   inside test instead of the snapped surface's gave 2.2%, 0.3% and 1.0% (seed 1: 2.0%,
   0.3%, 1.6%), so the surface labels the volume.

Without open3d installed every entry point raises an InputError naming the extra.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import InputError

POINT_CLOUD_FORMATS = ("ply", "pcd", "xyz")
MIN_POINTS = 100
# Vertex noise (fraction of the diagonal) the detector assumes on a Poisson surface of
# octree depth DEFAULT_DEPTH (see the module docstring).
RECONSTRUCTION_NOISE = 0.005
DEFAULT_DEPTH = 8
# Neighbours whose disc gives a point's share of the surface (point winding numbers).
AREA_NEIGHBOURS = 8
# Faces a Poisson surface is decimated to when it has more (the detector's memory
# budget allows about 420,000 faces by default; 100,000 points of the bundled bracket
# gave 438,532 faces at depth 8).
MAX_SCAN_FACES = 200_000
# Cost of a neighbour edge along the normals in the orientation's spanning tree
# (see orient_normals; 0.5 left 407 of 145's 20,000 normals inward, 1 left 32, 3 left 42).
ACROSS_WEIGHT = 1.0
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


def oriented_normals(points, normals=None, *, neighbours: int = 30) -> np.ndarray:
    """Unit normals of ``points``: ``normals`` when given, else estimated from the
    ``neighbours`` nearest points (open3d) and oriented consistently by
    :func:`orient_normals` (consistent, not necessarily outward)."""
    pts = check_points(points)
    if normals is not None:
        given = np.asarray(normals, dtype=float)
        if given.shape != pts.shape or not np.all(np.isfinite(given)):
            raise InputError(f"normals must be finite and of shape {pts.shape}, got {given.shape}")
        length = np.linalg.norm(given, axis=1, keepdims=True)
        return given / np.where(length > 0, length, 1.0)
    o3d = require_open3d()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=int(neighbours)))
    return orient_normals(pts, np.asarray(cloud.normals, dtype=float), neighbours=neighbours)


def orient_normals(points, normals, *, neighbours: int = 30) -> np.ndarray:
    """``normals`` flipped so that neighbours agree (Hoppe et al. 1992).

    The orientation is propagated along a minimum spanning tree of the
    ``neighbours``-nearest-neighbour graph weighted by ``1 - |n_i . n_j|`` (scipy), so
    it crosses between points of nearly parallel normals first, and (weighted by
    ``ACROSS_WEIGHT``) along the surface rather than across it; each connected part
    starts from its highest point, whose normal is turned up (outward on a closed
    surface). open3d's ``orient_normals_consistent_tangent_plane`` does the same over a
    Delaunay graph, whose construction did not finish in 15 minutes on 100,000 points of
    the bundled bracket. On 20,000 points of benchmark mesh 145 (thin walls), 1,041
    normals came out inward without the across term, 32 with it (open3d's: 1,097).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=float)
    out = np.array(normals, dtype=float)
    n = len(pts)
    k = min(int(neighbours), n - 1)
    _, index = cKDTree(pts).query(pts, k=k + 1)
    rows = np.repeat(np.arange(n), k)
    cols = index[:, 1:].ravel()
    step = pts[cols] - pts[rows]
    step /= np.maximum(np.linalg.norm(step, axis=1, keepdims=True), 1e-300)
    # An edge along the normals (across a thin wall, between the two faces' points,
    # whose normals are parallel too but must come out opposite) costs as much as a
    # right-angle turn; strictly positive weights, as csgraph drops explicit zeros.
    across = np.abs(np.einsum("ij,ij->i", out[rows], step)) + np.abs(np.einsum("ij,ij->i", out[cols], step))
    weight = 1.0 - np.abs(np.einsum("ij,ij->i", out[rows], out[cols])) + ACROSS_WEIGHT * across + 1e-9
    graph = coo_matrix((weight, (rows, cols)), shape=(n, n)).tocsr()
    tree = minimum_spanning_tree(graph.maximum(graph.T))
    tree = tree + tree.T
    _, part = connected_components(tree, directed=False)
    # each part's highest point (the first in index order among equals)
    by_height = np.argsort(-pts[:, 2], kind="stable")
    _, first = np.unique(part[by_height], return_index=True)
    flip = [False] * n
    for root in by_height[first].tolist():
        order, parent = breadth_first_order(tree, root, directed=False, return_predecessors=True)
        flip[root] = bool(out[root, 2] < 0)
        child = order[1:]
        against = np.einsum("ij,ij->i", out[child], out[parent[child]]) < 0
        # a child's flip is its parent's, toggled where their normals disagree; the
        # breadth-first order settles every parent before its children
        for c, p, a in zip(child.tolist(), parent[child].tolist(), against.tolist()):
            flip[c] = flip[p] != a
    out[np.asarray(flip, dtype=bool)] *= -1.0
    return out


def reconstruct_surface(points, normals=None, *, neighbours: int = 30, depth: int = DEFAULT_DEPTH,
                        snap: bool = True):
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
    snap : bool
        Move the vertices onto the points' tangent planes (:func:`snap_to_points`).

    Returns
    -------
    mesh : trimesh.Trimesh
        Closed, outward-oriented (the largest closed component is kept).
    """
    return scan_surface(points, normals, neighbours=neighbours, depth=depth, snap=snap).mesh


@dataclass(frozen=True)
class Scan:
    """A point cloud closed by :func:`scan_surface`.

    ``mesh`` is the Poisson surface (the front end runs on it); ``points``,
    ``normals`` (outward, as the surface's orientation says) and ``areas`` (the share
    of the surface each point stands for) give :meth:`labels`, the inside test of the
    points themselves (a diagnostic: ``benchmarks/scan.py`` compares both with the
    mesh the points came from).
    """

    mesh: object
    points: np.ndarray
    normals: np.ndarray

    @cached_property
    def areas(self) -> np.ndarray:
        """:func:`point_areas` of the points (computed when first asked for)."""
        return point_areas(self.points)

    def winding_numbers(self, query, *, chunk: int = 200_000) -> np.ndarray:
        """Winding number of the oriented points at ``query`` (Barill et al. 2018,
        libigl's ``fast_winding_number`` for point clouds): about 1 inside, 0 outside."""
        import igl

        q = np.asarray(query, dtype=float)
        if len(q) == 0:
            return np.zeros(0)
        p = np.ascontiguousarray(self.points)
        n = np.ascontiguousarray(self.normals)
        a = np.ascontiguousarray(self.areas)
        return np.concatenate([igl.fast_winding_number(p, n, a, np.ascontiguousarray(q[i : i + chunk]))
                               for i in range(0, len(q), chunk)])

    def labels(self, query) -> np.ndarray:
        """Inside test of ``query`` by the points' winding number at 1/2 (sharper than
        the unsnapped Poisson surface at rounded edges, noisier where points are
        sparse; figures in the module docstring)."""
        return self.winding_numbers(query) >= 0.5


def point_areas(points, *, neighbours: int = AREA_NEIGHBOURS) -> np.ndarray:
    """Surface area each point stands for: the disc out to its ``neighbours``-th
    nearest neighbour shared by that many points (density-adaptive)."""
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=float)
    k = min(int(neighbours), len(pts) - 1)
    distance, _ = cKDTree(pts).query(pts, k=k + 1)
    return np.pi * distance[:, -1] ** 2 / k


def scan_surface(points, normals=None, *, neighbours: int = 30, depth: int = DEFAULT_DEPTH, snap: bool = True,
                 max_faces: int = MAX_SCAN_FACES, progress=None) -> Scan:
    """Close a point cloud: Poisson surface (see :func:`reconstruct_surface`) and the
    points' own inside test, announced on ``progress``. A surface of more than
    ``max_faces`` faces is decimated to that many (open3d's quadric decimation, kept
    only when it stays closed) before it is snapped."""
    import trimesh

    pts = check_points(points)
    o3d = require_open3d()
    (progress or (lambda stage, message: None))("reconstruct", f"Poisson reconstruction of {len(pts)} points")
    normal = oriented_normals(pts, normals, neighbours=neighbours)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    cloud.normals = o3d.utility.Vector3dVector(normal)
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
    # the whole surface came out inside-out, and so were the normals.
    if float(mesh.volume) < 0:
        mesh.invert()
        normal = -normal
    if len(mesh.faces) > max_faces:
        mesh = _decimated(mesh, int(max_faces), o3d)
    if snap:
        mesh = snap_to_points(mesh, pts, normal)
    return Scan(mesh=mesh, points=pts, normals=normal)


def _decimated(mesh, faces: int, o3d):
    """``mesh`` decimated to ``faces`` faces, or ``mesh`` itself if the result is not
    closed."""
    import trimesh

    surface = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices, dtype=float)),
                                        o3d.utility.Vector3iVector(np.asarray(mesh.faces, dtype=np.int32)))
    small = surface.simplify_quadric_decimation(target_number_of_triangles=faces)
    out = trimesh.Trimesh(np.asarray(small.vertices), np.asarray(small.triangles), process=True)
    if not out.is_watertight or float(out.volume) <= 0:
        return mesh
    return out


def snap_to_points(mesh, points, normals):
    """``mesh`` with every vertex moved onto the tangent plane of its nearest point.

    Poisson reconstruction smooths: its surface lies off flat regions by a fraction of
    an octree cell and rounds edges. Projecting each vertex along the nearest point's
    normal puts it back on the sampled surface (a vertex moves by at most its distance
    to that point; the connectivity stays, so the mesh stays closed). Measured on
    20,000 points of benchmark meshes 011, 096 and 145 (volume samples labelled by the
    points' winding number, open3d's orientation), Algorithm 1's error went from 2.6%,
    2.1% and 2.5% unsnapped to 2.2%, 0.3% and 2.2%.
    """
    import trimesh
    from scipy.spatial import cKDTree

    vertices = np.asarray(mesh.vertices, dtype=float)
    _, nearest = cKDTree(points).query(vertices)
    n = normals[nearest]
    offset = np.einsum("ij,ij->i", vertices - points[nearest], n)
    return trimesh.Trimesh(vertices - offset[:, None] * n, np.asarray(mesh.faces), process=False)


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


def build_problem_from_points(points, normals=None, *, seed: int = 0, options=None, progress=None,
                              depth: int = DEFAULT_DEPTH):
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

    scan = scan_surface(points, normals, depth=depth, progress=progress)
    options = scan_options(options)
    result = build_problem(scan.mesh, seed=seed, options=options, progress=progress)
    result.stats["reconstruction_faces"] = int(len(scan.mesh.faces))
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
    "DEFAULT_DEPTH",
    "MAX_SCAN_FACES",
    "Scan",
    "oriented_normals",
    "orient_normals",
    "point_areas",
    "snap_to_points",
    "reconstruct_surface",
    "scan_surface",
    "scan_options",
    "build_problem_from_points",
]
