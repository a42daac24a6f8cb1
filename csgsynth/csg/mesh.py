"""CSG trees to manifold3d solids, triangle meshes and volumes.

Every leaf becomes a closed polyhedron (round solids in OpenSCAD 2021.01's vertex
layout, see :mod:`csgsynth.csg.primitive_mesh`), and the boolean nodes become
manifold3d's robust booleans, the n-ary ones through ``Manifold.batch_boolean``.
The DAG is walked once with one Manifold per distinct node, so a shared subtree is
built once.

Bare halfspaces and complements are unbounded; they are clipped to a box: ``bound``
if given, else the tree's conservative bounds enlarged by 10% on each side.

manifold3d resolves coplanar faces by symbolic perturbation, so where a subtracted
solid shares a face with the solid it cuts, the result may keep a zero-thickness
sheet (two coincident, opposite faces). The mesh is still a closed oriented manifold
and its volume is exact; point containment must then count signed crossings
(:func:`csgsynth.metrics.mesh_contains`), not parity or first hits.
"""

from __future__ import annotations

import manifold3d
import numpy as np

from ..errors import CsgsynthError, InputError
from .evaluate import bounds as tree_bounds
from .primitive_mesh import axis_frame, frustum_mesh, solid_mesh
from .solids import Ball, Polytope, Ring, Solid
from .surfaces import Cone, Cylinder, Plane, Sphere, Surface, Torus
from .tree import Complement, Difference, Intersection, Leaf, Node, Union, walk

BOUND_MARGIN = 0.1  # relative enlargement of the tree's bounds per side
# Leaf vertex coordinates this close (relative to the leaves' extent) are made equal (``_snapped``).
SNAP = 1e-9

_OPS = {
    Union: manifold3d.OpType.Add,
    Intersection: manifold3d.OpType.Intersect,
    Difference: manifold3d.OpType.Subtract,
}


def to_manifold(
    tree: Node,
    *,
    min_fragments: int | None = None,
    default_fragments: int = 64,
    bound=None,
) -> manifold3d.Manifold:
    """The solid of ``tree`` as a manifold3d Manifold.

    Parameters
    ----------
    tree : Node
    min_fragments : int, optional
        Use at least this many fragments per circle (a fine mesh of the same tree).
    default_fragments : int
        Fragments of round primitives that carry no ``fragments`` hint.
    bound : (2, 3) float, optional
        ``[min, max]`` box; if given the result is clipped to it. Unbounded parts
        (bare halfspaces, complements) are clipped to it, or without it to the
        tree's bounds enlarged by 10%.

    Returns
    -------
    solid : manifold3d.Manifold

    Raises
    ------
    InputError
        The tree is unbounded and no ``bound`` is given, or a leaf cannot be meshed.
    CsgsynthError
        manifold3d reports an error for the result.
    """
    if default_fragments < 3:
        raise InputError(f"default_fragments must be at least 3, got {default_fragments}")
    clip = _Clip(tree, bound)
    if clip.empty:
        return manifold3d.Manifold()
    floor = int(min_fragments or 0)
    nodes = list(walk(tree))
    leaves = [node for node in nodes if isinstance(node, Leaf)]
    solids = [_leaf_manifold(node.primitive, clip, default_fragments, floor) for node in leaves]
    if bound is not None or any(isinstance(node, Complement) for node in nodes):
        solids.append(clip.box())  # snapped with the leaves: complements and the clip use it
    solids = _snapped(solids)
    if len(solids) > len(leaves):
        clip.set_box(solids.pop())
    memo: dict[int, manifold3d.Manifold] = {id(node): solid for node, solid in zip(leaves, solids)}
    for node in nodes:
        if isinstance(node, Leaf):
            continue
        if isinstance(node, Complement):
            solid = clip.box() - memo[id(node.child)]
        else:
            kids = [memo[id(c)] for c in node.children]
            if not kids:  # Union() is empty, Intersection() is all of space
                solid = manifold3d.Manifold() if isinstance(node, Union) else clip.box()
            else:
                solid = manifold3d.Manifold.batch_boolean(kids, _OPS[type(node)])
        memo[id(node)] = solid
    result = memo[id(tree)]
    if clip.used or bound is not None:
        result = result ^ clip.box()
    status = result.status()
    if status != manifold3d.Error.NoError:
        raise CsgsynthError(f"manifold3d failed to mesh the tree: {status.name}")
    return result


def to_trimesh(tree, **mesh_opts):
    """The solid of ``tree`` as a ``trimesh.Trimesh`` (options as :func:`to_manifold`).

    Returns
    -------
    mesh : trimesh.Trimesh
        Closed, manifold, outward-oriented; empty for an empty solid.
    """
    return manifold_to_trimesh(to_manifold(tree, **mesh_opts))


def volume(tree: Node, **mesh_opts) -> float:
    """Volume of the meshed solid of ``tree`` (options as :func:`to_manifold`)."""
    return float(to_manifold(tree, **mesh_opts).volume())


def manifold_to_trimesh(solid: manifold3d.Manifold):
    """``trimesh.Trimesh`` with the vertices ``(v, 3)`` and faces ``(f, 3)`` of ``solid``."""
    import trimesh

    mesh = solid.to_mesh64()
    vertices = np.asarray(mesh.vert_properties, dtype=float)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64).reshape(-1, 3)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def manifold_from_arrays(vertices, faces, what: str = "mesh") -> manifold3d.Manifold:
    """A Manifold from ``vertices (v, 3)`` and ``faces (f, 3)``; InputError if it is not
    a closed oriented 2-manifold."""
    # Copies: manifold3d's bindings refuse read-only arrays (trimesh's are read-only).
    v = np.array(vertices, dtype=np.float64, order="C")
    f = np.array(faces, dtype=np.uint64, order="C")
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise InputError(f"{what}: vertices must be (v, 3) and faces (f, 3), got {v.shape} and {f.shape}")
    mesh = manifold3d.Mesh64(vert_properties=v, tri_verts=f)
    mesh.merge()  # join coincident vertices along open edges (triangle soups, STL input)
    solid = manifold3d.Manifold(mesh)
    status = solid.status()
    if status != manifold3d.Error.NoError:
        raise InputError(f"{what} is not a closed oriented manifold: manifold3d says {status.name}")
    return solid


class _Clip:
    """The box that unbounded leaves are clipped to, built only when needed."""

    def __init__(self, tree: Node, bound):
        self.used = False
        self._box: manifold3d.Manifold | None = None
        self._unbounded = False
        if bound is not None:
            box = np.asarray(bound, dtype=float)
            if box.shape != (2, 3) or not np.all(np.isfinite(box)) or np.any(box[1] <= box[0]):
                raise InputError(f"bound must be a finite (2, 3) [min, max] box, got {box.tolist()}")
            self.lo, self.hi = box
            self.empty = False
            return
        box = tree_bounds(tree)
        self.empty = box is not None and bool(np.any(box[1] < box[0]))
        self._unbounded = box is None
        if box is not None and not self.empty:
            size = box[1] - box[0]
            pad = BOUND_MARGIN * np.maximum(size, 1e-9 * max(float(size.max()), 1.0))
            self.lo, self.hi = box[0] - pad, box[1] + pad

    def box(self) -> manifold3d.Manifold:
        if self._box is None:
            if self._unbounded:
                raise InputError("the tree is unbounded (a bare halfspace or complement); pass bound=")
            self._box = manifold3d.Manifold.cube(tuple(self.hi - self.lo)).translate(tuple(self.lo))
        self.used = True
        return self._box

    def set_box(self, box: manifold3d.Manifold) -> None:
        self._box = box

    def corners(self) -> np.ndarray:
        self.box()
        return np.array([[x, y, z] for x in (self.lo[0], self.hi[0]) for y in (self.lo[1], self.hi[1])
                         for z in (self.lo[2], self.hi[2])])


def _snapped(solids: list[manifold3d.Manifold]) -> list[manifold3d.Manifold]:
    """The leaves' meshes with their vertex coordinates snapped, axis by axis: values
    that lie within ``SNAP`` of the leaves' extent of each other (in a chain, over
    all the leaves' vertices) all take the least of them.

    Faces of two leaves that stand on one plane of the tree come out of different
    float arithmetic (a box's centre and half extent, a cylinder's start and height)
    and differ in the last bits; manifold3d's exact booleans then keep the gap between
    them, a crack of 1e-15 that splits the solid into two shells touching over a whole
    face (169: two shells, 13% more surface area than the solid has, all of it inside).
    Snapping the coordinates makes such axis-aligned faces exactly coplanar, and the
    union closes them; a leaf whose snapped mesh manifold3d refuses keeps its own."""
    if len(solids) < 2:
        return solids
    meshes = [solid.to_mesh64() for solid in solids]
    props = [np.array(mesh.vert_properties, dtype=np.float64) for mesh in meshes]
    props = [p if len(p) else np.zeros((0, 3)) for p in props]
    points = np.concatenate([p[:, :3] for p in props])
    if not len(points):
        return solids
    tol = SNAP * max(float(np.ptp(points, axis=0).max()), 1e-300)
    snapped = [p.copy() for p in props]
    for axis in range(3):
        values = np.unique(points[:, axis])
        first = np.r_[True, np.diff(values) > tol]
        representative = values[first][np.cumsum(first) - 1]
        for p in snapped:
            p[:, axis] = representative[np.searchsorted(values, p[:, axis])]
    out = []
    for solid, mesh, before, after in zip(solids, meshes, props, snapped):
        if np.array_equal(before, after):
            out.append(solid)
            continue
        moved = manifold3d.Manifold(manifold3d.Mesh64(vert_properties=np.ascontiguousarray(after),
                                                      tri_verts=np.array(mesh.tri_verts, dtype=np.uint64, order="C")))
        keep = moved.status() == manifold3d.Error.NoError and not moved.is_empty()
        out.append(moved if keep else solid)
    return out


def _leaf_manifold(prim, clip: _Clip, default_fragments: int, floor: int) -> manifold3d.Manifold:
    if isinstance(prim, Solid):
        return _solid_manifold(prim, default_fragments, floor)
    if isinstance(prim, Sphere):
        return _solid_manifold(Ball(prim.center, prim.radius), default_fragments, floor)
    if isinstance(prim, Torus):
        return _solid_manifold(
            Ring(prim.center, prim.axis, prim.major_radius, prim.minor_radius), default_fragments, floor
        )
    if isinstance(prim, Plane):
        return clip.box().trim_by_plane(tuple(-np.asarray(prim.normal)), -prim.offset)
    if isinstance(prim, (Cylinder, Cone)):
        return _round_halfspace(prim, clip, max(default_fragments, floor)) ^ clip.box()
    raise InputError(f"cannot mesh a leaf of kind {type(prim).__name__}")


def _solid_manifold(solid: Solid, default_fragments: int, floor: int) -> manifold3d.Manifold:
    if isinstance(solid, Polytope):
        result = manifold3d.Manifold.hull_points(np.asarray(solid.vertices, dtype=float))
        if result.is_empty():
            raise InputError(f"polytope has no volume: vertices {list(solid.vertices)}")
        return result
    n = max(getattr(solid, "fragments", None) or default_fragments, floor)
    minor = None
    if isinstance(solid, Ring):
        minor = max(solid.minor_fragments or default_fragments, floor)
    vertices, faces = solid_mesh(solid, n, minor)
    return manifold_from_arrays(vertices, faces, f"mesh of {type(solid).__name__}")


def _round_halfspace(surface: Surface, clip: _Clip, fragments: int) -> manifold3d.Manifold:
    """An infinite cylinder or cone cut to a finite piece that covers the clip box."""
    axis = np.asarray(surface.axis)
    origin = np.asarray(surface.point if isinstance(surface, Cylinder) else surface.apex)
    s = (clip.corners() - origin) @ axis
    span = float(s.max() - s.min())
    if isinstance(surface, Cylinder):
        lo, hi = s.min() - 0.1 * span, s.max() + 0.1 * span
        vertices, faces = frustum_mesh(surface.radius, surface.radius, hi - lo, fragments)
        base = origin + lo * axis
    else:
        hi = s.max() + 0.1 * span
        if hi <= 0:
            return manifold3d.Manifold()
        radius = hi * np.tan(surface.half_angle)
        vertices, faces = frustum_mesh(0.0, radius, hi, fragments)
        base = origin
    return manifold_from_arrays(vertices @ axis_frame(axis).T + base, faces, f"mesh of {surface.kind}")


__all__ = ["to_manifold", "to_trimesh", "volume", "manifold_to_trimesh", "manifold_from_arrays", "BOUND_MARGIN"]
