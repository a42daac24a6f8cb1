"""Tolerances of surface detection, in units relative to the bounding-box diagonal.

One frozen :class:`Tolerances` value holds every threshold the detection stage uses
(sampling density, RANSAC inlier tests per primitive kind, selection weights and the
merge thresholds), so a caller changes the behaviour in one place and a run is fully
described by it. Lengths are fractions of the input's bounding-box diagonal; angles
are in degrees.

Tessellated input (the benchmark's cylinders are 12- to 60-gon prisms) is handled by a
per-facet allowance ``delta`` (``sampling.facet_allowance``: half the facet's dihedral
angle to its smooth neighbours, at most ``facet_angle``): a round surface of radius
``r`` cut into facets whose normals deviate up to ``delta`` from the true normal lies
within ``r (1 - cos delta)`` of the facets (the sagitta), so round kinds get that much
extra distance tolerance and ``delta`` extra normal tolerance on that facet. The
default limit (16 degrees) admits 12-gons (15 degrees) and refuses 8-gons
(22.5 degrees), which the project treats as polytopes
(``csg.fragments.POLYGONAL_MAX_FRAGMENTS``). Under noise (``noise > 0``) dihedral
angles mean nothing and the fitted normals are smooth: no facet gets an allowance.
"""

from __future__ import annotations

import math

import numpy as np
from dataclasses import dataclass, fields

from ..errors import InputError

KINDS = ("plane", "sphere", "cylinder", "cone", "torus")
# Kinds the detector's residual pass fits (``detect.residual_surfaces``).
RESIDUAL_KINDS = ("plane", "cylinder")
# Its default: cylinders only. A patch that passes the cylinder test (at least 4
# facets, normals perpendicular to one axis and spread around it, every vertex within
# the pass's tolerance) is a hole, boss or fillet RANSAC's support missed (160's cross
# holes; the pass keeps no fillet, a concave arc under 180 degrees); the planes it
# finds are mostly single facets of round tessellations (067: 13, 068: 8), which cost
# trees nodes (067: 17 -> 25) for no smaller error.
DEFAULT_RESIDUAL = ("cylinder",)
ROUND_KINDS = ("sphere", "cylinder", "cone", "torus")


@dataclass(frozen=True)
class Tolerances:
    """Every threshold of :func:`csgsynth.geometry.detect.detect_surfaces`.

    Attributes
    ----------
    spacing : float
        Mean distance between surface samples / diagonal (0.006: about 30k samples on a
        cube).
    plane_distance, sphere_distance, cylinder_distance, cone_distance, torus_distance : float
        Inlier distance / diagonal per kind (before the sagitta allowance of round kinds;
        see :meth:`distance`).
    plane_angle, round_angle : float
        Inlier normal deviation in degrees (round kinds add the facet allowance).
    facet_angle : float
        Largest facet normal deviation of a tessellated round surface, degrees.
    noise : float
        Expected vertex noise / diagonal (0 for clean meshes); widens every distance
        tolerance by ``2.5 noise`` and makes sample normals local plane fits
        (``sampling.fitted_normals``) instead of facet normals.
    noise_angle : float
        Extra normal tolerance in degrees when ``noise > 0``.
    min_points : int
        Fewest connected inlier samples a RANSAC primitive needs.
    connect : float
        Inliers closer than ``connect * spacing`` (in diagonal units) are connected.
    scales : tuple of float
        Neighbourhood radius / diagonal of the local minimal-set sampling, one per run
        (cycled when there are more runs).
    max_radius : float
        Largest radius / diagonal of a detected round surface.
    radius_fraction : float
        A round primitive's distance tolerance is at most this fraction of its radius.
    label_cost, smoothness : float
        Selection weights: cost per used primitive and per unit of boundary length
        between facets with different labels, both relative to the unary cost of one
        facet of area ``diag**2`` at the full tolerance (see ``selection``).
    merge_angle, merge_offset, merge_radius : float
        Two primitives of a kind merge when their directions differ by less than
        ``merge_angle`` degrees, their positions by less than ``merge_offset``
        (diagonal units) and their radii by less than ``merge_radius`` (relative).
    """

    spacing: float = 0.006
    plane_distance: float = 0.002
    sphere_distance: float = 0.002
    cylinder_distance: float = 0.002
    cone_distance: float = 0.002
    torus_distance: float = 0.002
    plane_angle: float = 10.0
    round_angle: float = 6.0
    facet_angle: float = 16.0
    noise: float = 0.0
    noise_angle: float = 10.0
    min_points: int = 12
    connect: float = 3.0
    scales: tuple = (0.05, 0.12, 0.3)
    max_radius: float = 2.0
    radius_fraction: float = 0.05
    label_cost: float = 0.01
    smoothness: float = 0.001
    merge_angle: float = 1.0
    merge_offset: float = 0.002
    merge_radius: float = 0.01

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "scales":
                if len(value) == 0 or any(not (0 < float(s) <= 1) for s in value):
                    raise InputError(f"scales must be a non-empty tuple of numbers in (0, 1], got {value!r}")
                object.__setattr__(self, "scales", tuple(float(s) for s in value))
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise InputError(f"tolerance {f.name} must be a finite non-negative number, got {value!r}")
        if self.spacing <= 0 or self.spacing > 0.2:
            raise InputError(f"spacing must be in (0, 0.2], got {self.spacing}")
        if self.min_points < 3:
            raise InputError(f"min_points must be at least 3, got {self.min_points}")
        if not self.facet_angle < 60:
            raise InputError(f"facet_angle must be below 60 degrees, got {self.facet_angle}")

    def distance(self, kind: str, diag: float, size=None):
        """Inlier distance of ``kind`` in length units, before the sagitta allowance.

        Parameters
        ----------
        kind : str
        diag : float
            The bounding-box diagonal.
        size : float or array, optional
            The primitive's own radius (sphere, cylinder, torus minor radius, a cone's
            local radius); round kinds are held to ``radius_fraction`` of it, so that
            small concentric features stay apart.

        Returns
        -------
        limit : float or array
            ``min(kind_distance * diag, radius_fraction * size) + 2.5 * noise * diag``.
        """
        if kind not in KINDS:
            raise InputError(f"unknown primitive kind {kind!r} (known: {', '.join(KINDS)})")
        base = getattr(self, f"{kind}_distance") * diag
        if kind != "plane" and size is not None:
            base = np.minimum(base, self.radius_fraction * np.asarray(size))
        return base + 2.5 * self.noise * diag

    def angle(self, kind: str) -> float:
        """Inlier normal deviation of ``kind`` in radians, before the facet allowance."""
        if kind not in KINDS:
            raise InputError(f"unknown primitive kind {kind!r} (known: {', '.join(KINDS)})")
        base = self.plane_angle if kind == "plane" else self.round_angle
        return math.radians(base + (self.noise_angle if self.noise > 0 else 0.0))


__all__ = ["Tolerances", "KINDS", "ROUND_KINDS"]
