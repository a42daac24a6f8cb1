"""The CSG data model: surfaces, solid primitives, immutable trees, evaluation, IO."""

from .evaluate import bounds, inside, leaf_count, node_count, primitives, surfaces
from .solids import Ball, Box, CappedCone, Polytope, Ring, Solid
from .surfaces import Cone, Cylinder, Plane, Sphere, Surface, Torus
from .tree import EMPTY, EVERYTHING, Complement, Difference, Intersection, Leaf, Node, Union

__all__ = [
    "Surface", "Plane", "Sphere", "Cylinder", "Cone", "Torus",
    "Solid", "Box", "CappedCone", "Ball", "Ring", "Polytope",
    "Node", "Leaf", "Complement", "Union", "Intersection", "Difference", "EMPTY", "EVERYTHING",
    "inside", "node_count", "leaf_count", "primitives", "surfaces", "bounds",
]
