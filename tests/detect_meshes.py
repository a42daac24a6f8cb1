"""Known-answer meshes for the detection tests, made with manifold3d directly."""

from __future__ import annotations

import manifold3d
import numpy as np
import trimesh


def to_trimesh(solid: manifold3d.Manifold) -> trimesh.Trimesh:
    mesh = solid.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts), process=True)


def box(size=(2.0, 3.0, 4.0)) -> trimesh.Trimesh:
    return to_trimesh(manifold3d.Manifold.cube(list(size), True))


def capped_cylinder(radius=1.5, height=4.0, segments=96) -> trimesh.Trimesh:
    return to_trimesh(manifold3d.Manifold.cylinder(height, radius, radius, segments, True))


def frustum(r_bottom=2.0, r_top=0.5, height=4.0, segments=96) -> trimesh.Trimesh:
    return to_trimesh(manifold3d.Manifold.cylinder(height, r_bottom, r_top, segments, True))


def ball(radius=2.0, segments=128) -> trimesh.Trimesh:
    return to_trimesh(manifold3d.Manifold.sphere(radius, segments))


def ring(major=2.0, minor=0.6, segments=96, minor_segments=64) -> trimesh.Trimesh:
    section = manifold3d.CrossSection.circle(minor, minor_segments).translate([major, 0.0])
    return to_trimesh(manifold3d.Manifold.revolve(section, segments))


def moved(mesh: trimesh.Trimesh, seed: int) -> tuple[trimesh.Trimesh, np.ndarray]:
    """``mesh`` under a seeded random rotation and translation, and the 4x4 matrix."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    matrix = np.eye(4)
    matrix[:3, :3] = q
    matrix[:3, 3] = rng.uniform(-3, 3, size=3)
    out = mesh.copy()
    out.apply_transform(matrix)
    return out, matrix
