"""Minimal-set fits, batched residuals and least-squares refits for five primitive kinds.

A candidate primitive of a kind is a flat parameter row:

========  ====================================================  ====
kind      parameters                                            size
========  ====================================================  ====
plane     normal (3), offset                                    4
sphere    center (3), radius                                    4
cylinder  axis point (3), unit axis (3), radius                 7
cone      apex (3), unit axis into the nappe (3), half angle    7
torus     center (3), unit axis (3), major, minor radius        8
========  ====================================================  ====

Every function works on a batch of ``B`` candidates at once (numpy broadcasting),
because scoring candidates against samples is the hot loop of RANSAC (Schnabel et al.
2007). Minimal sets use points *and* normals: plane 3 points, sphere and cylinder 2,
cone 3, torus 4 (the tube centres ``p - r n`` of four samples are coplanar only for
the true minor radius ``r``: a cubic in ``r``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from ..csg.surfaces import Cone, Cylinder, Plane, Sphere, Surface, Torus
from ..errors import InputError

MINIMAL_POINTS = {"plane": 3, "sphere": 2, "cylinder": 2, "cone": 3, "torus": 4}
PARAM_SIZE = {"plane": 4, "sphere": 4, "cylinder": 7, "cone": 7, "torus": 8}
# Directions closer to parallel than this (sine) do not define a primitive.
_PARALLEL = 1e-3
# A cone's half angle is at least this (radians, 2 degrees): a narrower one is a
# cylinder to within any tolerance over the faces of a part, and fits of tessellated
# cylinders drift there (056: two cylinders explained by one cone of 0.3 degrees, its
# facet vertices 0.18% of the diagonal off it; 117, 143: 0.1 degrees). The benchmark's
# CAD models have no cone that narrow (InverseCSG writes none).
MIN_HALF_ANGLE = math.radians(2.0)


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.linalg.norm(v, axis=-1)
    safe = np.where(norm > 0, norm, 1.0)
    return v / safe[..., None], norm


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


# --------------------------------------------------------------------------- fits


def fit_plane(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Planes through 3 points, oriented like their normals.

    Parameters
    ----------
    points, normals : (B, 3, 3) float

    Returns
    -------
    params : (B, 4) float
    valid : (B,) bool
    """
    e1 = points[:, 1] - points[:, 0]
    e2 = points[:, 2] - points[:, 0]
    n, norm = _unit(np.cross(e1, e2))
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    valid = norm > _PARALLEL * np.maximum(scale, 1e-300)
    flip = _dot(n, normals.sum(axis=1)) < 0
    n[flip] *= -1
    return np.concatenate([n, _dot(n, points[:, 0])[:, None]], axis=1), valid


def _closest_on_lines(p0, d0, p1, d1):
    """Midpoint of the closest points of lines ``p0 + t d0`` and ``p1 + s d1`` (unit d)."""
    w = p0 - p1
    b = _dot(d0, d1)
    d = _dot(d0, w)
    e = _dot(d1, w)
    denom = 1.0 - b * b
    safe = np.where(denom > _PARALLEL**2, denom, 1.0)
    t = (b * e - d) / safe
    s = (e - b * d) / safe
    return 0.5 * (p0 + t[:, None] * d0 + p1 + s[:, None] * d1), denom > _PARALLEL**2


def fit_sphere(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spheres from 2 points with normals (the normal lines meet at the centre).

    Parameters
    ----------
    points, normals : (B, >=2, 3) float

    Returns
    -------
    params : (B, 4) float
    valid : (B,) bool
    """
    center, valid = _closest_on_lines(points[:, 0], normals[:, 0], points[:, 1], normals[:, 1])
    r = 0.5 * (np.linalg.norm(points[:, 0] - center, axis=1) + np.linalg.norm(points[:, 1] - center, axis=1))
    return np.concatenate([center, r[:, None]], axis=1), valid & (r > 0)


def fit_cylinder(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cylinders from 2 points with normals (axis along ``n0 x n1``).

    Parameters
    ----------
    points, normals : (B, >=2, 3) float

    Returns
    -------
    params : (B, 7) float
    valid : (B,) bool
    """
    axis, norm = _unit(np.cross(normals[:, 0], normals[:, 1]))
    valid = norm > _PARALLEL
    p0 = points[:, 0]
    p1 = points[:, 1] - _dot(points[:, 1] - p0, axis)[:, None] * axis
    d0, _ = _unit(normals[:, 0] - _dot(normals[:, 0], axis)[:, None] * axis)
    d1, _ = _unit(normals[:, 1] - _dot(normals[:, 1], axis)[:, None] * axis)
    center, ok = _closest_on_lines(p0, d0, p1, d1)
    r = 0.5 * (np.linalg.norm(p0 - center, axis=1) + np.linalg.norm(p1 - center, axis=1))
    return np.concatenate([center, axis, r[:, None]], axis=1), valid & ok & (r > 0)


def fit_cone(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cones from 3 points with normals: the apex is the meet of the 3 tangent planes,
    the axis makes equal angles with the 3 normals.

    Parameters
    ----------
    points, normals : (B, >=3, 3) float

    Returns
    -------
    params : (B, 7) float
    valid : (B,) bool
    """
    n = normals[:, :3]
    det = np.linalg.det(n)
    valid = np.abs(det) > 1e-3
    safe_n = np.where(valid[:, None, None], n, np.eye(3))
    rhs = _dot(n, points[:, :3])
    apex = np.linalg.solve(safe_n, rhs[..., None])[..., 0]
    axis, norm = _unit(np.cross(n[:, 1] - n[:, 0], n[:, 2] - n[:, 0]))
    valid &= norm > _PARALLEL
    rel = points[:, :3] - apex[:, None, :]
    flip = _dot(rel, axis[:, None, :]).sum(axis=1) < 0
    axis[flip] *= -1
    unit_rel, dist = _unit(rel)
    cosang = np.clip(_dot(unit_rel, axis[:, None, :]), -1.0, 1.0)
    angle = np.arccos(cosang).mean(axis=1)
    valid &= (angle >= MIN_HALF_ANGLE) & (angle < math.pi / 2 - 0.02) & np.all(dist > 0, axis=1)
    return np.concatenate([apex, axis, angle[:, None]], axis=1), valid


def _circumcircle(a, b, c):
    """Centre, unit normal and radius of circles through three points, (B, 3) each."""
    u = b - a
    v = c - a
    w = np.cross(u, v)
    ww = _dot(w, w)
    safe = np.where(ww > 0, ww, 1.0)
    center = a + (_dot(u, u)[:, None] * np.cross(v, w) + _dot(v, v)[:, None] * np.cross(w, u)) / (2 * safe[:, None])
    normal, _ = _unit(w)
    return center, normal, np.linalg.norm(a - center, axis=1), ww > 0


def fit_torus(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tori from 4 points with normals.

    The tube centres ``c_i = p_i - r n_i`` lie on the major circle, hence in one plane:
    ``det(c_1 - c_0, c_2 - c_0, c_3 - c_0) = 0`` is a cubic in the minor radius ``r``
    (negative ``r``: the normals point into the tube, a toroidal cavity). Of its real
    roots, the one whose fourth centre lies closest to the circle through the first
    three is kept.

    Parameters
    ----------
    points, normals : (B, >=4, 3) float

    Returns
    -------
    params : (B, 8) float
    valid : (B,) bool
    """
    p = points[:, :4]
    n = normals[:, :4]
    bsz = p.shape[0]
    length = np.linalg.norm(p[:, 1:] - p[:, :1], axis=2).mean(axis=1)
    length = np.where(length > 0, length, 1.0)
    du = (p[:, 1:] - p[:, :1]) / length[:, None, None]
    dv = n[:, 1:] - n[:, :1]
    xs = np.array([-1.0, 0.0, 1.0, 2.0])
    dets = np.stack([np.linalg.det(du - x * dv) for x in xs], axis=1)
    coef = np.linalg.solve(np.vander(xs, 4), dets.T).T  # highest power first
    lead = coef[:, 0]
    scale = np.abs(coef).max(axis=1)
    valid_poly = np.abs(lead) > 1e-6 * np.maximum(scale, 1e-300)
    safe_lead = np.where(valid_poly, lead, 1.0)
    companion = np.zeros((bsz, 3, 3))
    companion[:, 0, :] = -coef[:, 1:] / safe_lead[:, None]
    companion[:, 1, 0] = 1.0
    companion[:, 2, 1] = 1.0
    roots = np.linalg.eigvals(companion)
    best = np.full(bsz, np.inf)
    params = np.zeros((bsz, 8))
    for j in range(3):
        root = roots[:, j]
        real = np.abs(root.imag) < 1e-6 * np.maximum(1.0, np.abs(root.real))
        r = root.real * length
        c = p - r[:, None, None] * n
        center, axis, major, ok = _circumcircle(c[:, 0], c[:, 1], c[:, 2])
        d4 = c[:, 3] - center
        h = _dot(d4, axis)
        rho = np.sqrt(np.maximum(_dot(d4, d4) - h * h, 0.0))
        err = np.hypot(rho - major, h)
        good = valid_poly & real & ok & (np.abs(r) > 0) & (err < best)
        best = np.where(good, err, best)
        row = np.concatenate([center, axis, major[:, None], np.abs(r)[:, None]], axis=1)
        params[good] = row[good]
    return params, np.isfinite(best)


FITS = {"plane": fit_plane, "sphere": fit_sphere, "cylinder": fit_cylinder, "cone": fit_cone, "torus": fit_torus}


# ---------------------------------------------------------------------- residuals


def size_of(kind: str, params: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """The radius a round candidate's distance tolerance is relative to.

    Parameters
    ----------
    kind : str
    params : (B, p) float
    radius : (B, m) float
        The local radius of revolution from :func:`residuals` (used for cones).

    Returns
    -------
    size : (B, 1) or (B, m) float
    """
    if kind == "sphere":
        return params[:, 3:4]
    if kind == "cylinder":
        return params[:, 6:7]
    if kind == "torus":
        return params[:, 7:8]
    return radius


def residuals(kind: str, params: np.ndarray, points: np.ndarray, normals: np.ndarray | None = None):
    """Distances and normal agreement of samples to a batch of candidates.

    Parameters
    ----------
    kind : str
    params : (B, PARAM_SIZE[kind]) float
    points : (m, 3) float
    normals : (m, 3) float, optional

    Returns
    -------
    distance : (B, m) float
        Unsigned Euclidean distance to the surface.
    cosine : (B, m) float or None
        ``|n . n_surface|`` at the closest surface point (None without normals).
    radius : (B, m) float
        The local radius of revolution (0 for planes), for the sagitta allowance.
    """
    P = points[None, :, :]
    if kind == "plane":
        nrm = params[:, None, :3]
        dist = np.abs(_dot(P, nrm) - params[:, None, 3])
        cos = None if normals is None else np.abs(normals @ params[:, :3].T).T
        return dist, cos, np.zeros_like(dist)
    if kind == "sphere":
        d = P - params[:, None, :3]
        rad = np.linalg.norm(d, axis=2)
        dist = np.abs(rad - params[:, None, 3])
        cos = None
        if normals is not None:
            cos = np.abs(_dot(d, normals[None])) / np.where(rad > 0, rad, 1.0)
        return dist, cos, np.broadcast_to(params[:, None, 3], dist.shape)
    axis = params[:, None, 3:6]
    d = P - params[:, None, :3]
    s = _dot(d, axis)
    radial = d - s[..., None] * axis
    rho = np.linalg.norm(radial, axis=2)
    safe_rho = np.where(rho > 0, rho, 1.0)
    if kind == "cylinder":
        dist = np.abs(rho - params[:, None, 6])
        cos = None if normals is None else np.abs(_dot(radial, normals[None])) / safe_rho
        return dist, cos, np.broadcast_to(params[:, None, 6], dist.shape)
    if kind == "cone":
        alpha = params[:, None, 6]
        ca, sa = np.cos(alpha), np.sin(alpha)
        along = s * ca + rho * sa
        lateral = np.abs(rho * ca - s * sa)
        dist = np.where(along >= 0, lateral, np.hypot(s, rho))
        cos = None
        if normals is not None:
            rn = _dot(radial, normals[None]) / safe_rho
            an = _dot(normals[None], axis)
            cos = np.abs(ca * rn - sa * an)
        return dist, cos, rho
    if kind == "torus":
        major = params[:, None, 6]
        minor = params[:, None, 7]
        tube = np.hypot(rho - major, s)
        dist = np.abs(tube - minor)
        cos = None
        if normals is not None:
            # Direction from the tube centre: radial part (rho - R) along u, axial part s.
            rn = _dot(radial, normals[None]) / safe_rho
            an = _dot(normals[None], axis)
            cos = np.abs((rho - major) * rn + s * an) / np.where(tube > 0, tube, 1.0)
        return dist, cos, np.broadcast_to(major + minor, dist.shape)
    raise InputError(f"unknown primitive kind {kind!r}")


# ------------------------------------------------------------------------ refits


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _refit_plane(params, points, normals):
    center = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - center, full_matrices=False)
    n = vt[2]
    if n @ params[:3] < 0:
        n = -n
    return np.concatenate([n, [n @ center]])


def _signed(kind: str, row: np.ndarray, points: np.ndarray) -> np.ndarray:
    dist_points = points[None]
    if kind == "sphere":
        return np.linalg.norm(points - row[:3], axis=1) - row[3]
    axis = row[3:6]
    d = dist_points[0] - row[:3]
    s = d @ axis
    rho = np.sqrt(np.maximum(np.einsum("ij,ij->i", d, d) - s * s, 0.0))
    if kind == "cylinder":
        return rho - row[6]
    if kind == "cone":
        return rho * math.cos(row[6]) - s * math.sin(row[6])
    return np.hypot(rho - row[6], s) - row[7]


def _unpack(kind: str, x: np.ndarray, base: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Full parameter row from a local parametrisation about ``base``."""
    row = base.copy()
    if kind == "sphere":
        return x.copy()
    axis = base[3:6] + x[0] * e1 + x[1] * e2
    axis /= np.linalg.norm(axis)
    row[3:6] = axis
    if kind == "cylinder":
        row[:3] = base[:3] + x[2] * e1 + x[3] * e2
        row[6] = x[4]
    elif kind == "cone":
        row[:3] = base[:3] + x[2:5]
        row[6] = x[5]
    else:
        row[:3] = base[:3] + x[2:5]
        row[6:8] = x[5:7]
    return row


def _initial(kind: str, base: np.ndarray) -> np.ndarray:
    if kind == "sphere":
        return base.copy()
    if kind == "cylinder":
        return np.array([0.0, 0.0, 0.0, 0.0, base[6]])
    if kind == "cone":
        return np.array([0.0, 0.0, 0.0, 0.0, 0.0, base[6]])
    return np.array([0.0, 0.0, 0.0, 0.0, 0.0, base[6], base[7]])


def refit(kind: str, params: np.ndarray, points: np.ndarray, normals: np.ndarray, *,
          max_points: int = 5000, evaluations: int = 100) -> np.ndarray:
    """Least-squares refit of one candidate on its inliers (geometric distances).

    Planes are fitted in closed form (total least squares); round kinds by
    ``scipy.optimize.least_squares`` on the signed distances, started at ``params``.

    Parameters
    ----------
    kind : str
    params : (PARAM_SIZE[kind],) float
    points, normals : (m, 3) float
    max_points : int
        Fit an even stride of at most this many points.
    evaluations : int
        Residual evaluations per parameter allowed to the solver.

    Returns
    -------
    params : (PARAM_SIZE[kind],) float
        The refitted row, or ``params`` when the fit fails or leaves the valid range.
    """
    params = np.asarray(params, dtype=float)
    if len(points) > max_points:
        stride = int(math.ceil(len(points) / max_points))
        points = points[::stride]
        normals = normals[::stride]
    if len(points) < MINIMAL_POINTS[kind] + 2:
        return params
    if kind == "plane":
        return _refit_plane(params, points, normals)
    base = params.copy()
    e1, e2 = _frame(base[3:6]) if kind != "sphere" else (None, None)
    x0 = _initial(kind, base)

    def fun(x):
        return _signed(kind, _unpack(kind, x, base, e1, e2), points)

    try:
        result = least_squares(fun, x0, method="lm", max_nfev=evaluations * (len(x0) + 1),
                               ftol=1e-10, xtol=1e-10)
    except (ValueError, np.linalg.LinAlgError):
        return params
    row = _unpack(kind, result.x, base, e1, e2)
    if not np.all(np.isfinite(row)):
        return params
    if kind == "cone":
        if not (0.0 < row[6] < math.pi / 2):
            return params
    elif kind == "torus":
        row[6:8] = np.abs(row[6:8])
        if row[7] <= 0 or row[6] <= 0:
            return params
    elif row[-1] <= 0:
        return params
    return row


def to_surface(kind: str, row: np.ndarray) -> Surface:
    """The :mod:`csgsynth.csg.surfaces` value of a parameter row."""
    row = [float(v) for v in row]
    if kind == "plane":
        return Plane(tuple(row[:3]), row[3])
    if kind == "sphere":
        return Sphere(tuple(row[:3]), row[3])
    if kind == "cylinder":
        return Cylinder(tuple(row[:3]), tuple(row[3:6]), row[6])
    if kind == "cone":
        return Cone(tuple(row[:3]), tuple(row[3:6]), row[6])
    if kind == "torus":
        return Torus(tuple(row[:3]), tuple(row[3:6]), row[6], row[7])
    raise InputError(f"unknown primitive kind {kind!r}")


def surface_row(surface: Surface) -> np.ndarray:
    """The parameter row of a :mod:`csgsynth.csg.surfaces` value (inverse of :func:`to_surface`)."""
    get = {
        "plane": lambda s: (s.normal, (s.offset,)),
        "sphere": lambda s: (s.center, (s.radius,)),
        "cylinder": lambda s: (s.point, s.axis, (s.radius,)),
        "cone": lambda s: (s.apex, s.axis, (s.half_angle,)),
        "torus": lambda s: (s.center, s.axis, (s.major_radius, s.minor_radius)),
    }
    if surface.kind not in get:
        raise InputError(f"unknown primitive kind {surface.kind!r}")
    return np.concatenate([np.asarray(v, dtype=float) for v in get[surface.kind](surface)])


__all__ = [
    "MIN_HALF_ANGLE",
    "MINIMAL_POINTS",
    "PARAM_SIZE",
    "FITS",
    "fit_plane",
    "fit_sphere",
    "fit_cylinder",
    "fit_cone",
    "fit_torus",
    "residuals",
    "size_of",
    "refit",
    "to_surface",
    "surface_row",
]
