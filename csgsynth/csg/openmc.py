"""Export a CSG tree as OpenMC constructive solid geometry (``geometry.xml``).

Neutronics users convert CAD models to CSG for Monte Carlo transport; OpenMC describes
geometry as surfaces (each with a negative and a positive side) and cells whose
regions are Boolean expressions over those sides. The mapping:

* ``Plane(n, d)`` -> ``plane`` with coefficients ``A B C D`` (``Ax + By + Cz = D``);
  our inside ``n.x <= d`` is its negative side.
* ``Sphere`` -> ``sphere``; axis-aligned ``Cylinder`` -> ``x/y/z-cylinder``, any other
  -> ``quadric``; ``Cone`` -> ``x/y/z-cone`` or ``quadric`` (a double cone) intersected
  with the plane through the apex, since our cone is a single nappe; axis-aligned
  ``Torus`` -> ``x/y/z-torus`` (OpenMC has no tilted torus: a tilted one is an error).
* Solid primitives expand into the intersection of their halfspaces; ``Complement`` is
  ``~( )``, intersection is juxtaposition, union ``|``, as OpenMC's region grammar says.

The geometry has two cells in universe 0: the solid (``material`` configurable, default
material id 1) and the rest of a bounding sphere (void), whose surface has a vacuum
boundary, so OpenMC can load and track it as it stands.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .evaluate import bounds as tree_bounds
from .solids import Solid
from .surfaces import Cone, Cylinder, Plane, Sphere, Surface, Torus
from .tree import Complement, Difference, Intersection, Leaf, Node, Union, walk

# Number of coefficients of each OpenMC surface type we emit (OpenMC's documented order).
OPENMC_COEFFS = {
    "plane": 4,
    "sphere": 4,
    "x-cylinder": 3,
    "y-cylinder": 3,
    "z-cylinder": 3,
    "x-cone": 4,
    "y-cone": 4,
    "z-cone": 4,
    "x-torus": 6,
    "y-torus": 6,
    "z-torus": 6,
    "quadric": 10,
}

_AXES = "xyz"


@dataclass(frozen=True)
class OpenmcSurface:
    """One OpenMC surface: its type and coefficients."""

    type: str
    coeffs: tuple[float, ...]


def _aligned_axis(axis, tol: float = 1e-12) -> int | None:
    a = np.abs(np.asarray(axis, float))
    k = int(np.argmax(a))
    return k if abs(a[k] - 1.0) <= tol else None


def _quadric(matrix: np.ndarray, point: np.ndarray, constant: float) -> OpenmcSurface:
    """``(x - p)^T M (x - p) + constant`` as OpenMC's ``quadric`` coefficients."""
    m = matrix
    mp = m @ point
    return OpenmcSurface(
        "quadric",
        (
            m[0, 0], m[1, 1], m[2, 2],
            2 * m[0, 1], 2 * m[1, 2], 2 * m[0, 2],
            -2 * mp[0], -2 * mp[1], -2 * mp[2],
            float(point @ mp) + constant,
        ),
    )


def halfspace_terms(surface: Surface) -> list[tuple[OpenmcSurface, int]]:
    """The OpenMC (surface, side) pairs whose intersection is ``surface``'s inside.

    Side ``-1`` is OpenMC's negative side, ``+1`` the positive one.
    """
    if isinstance(surface, Plane):
        return [(OpenmcSurface("plane", (*surface.normal, surface.offset)), -1)]
    if isinstance(surface, Sphere):
        return [(OpenmcSurface("sphere", (*surface.center, surface.radius)), -1)]
    if isinstance(surface, Cylinder):
        k = _aligned_axis(surface.axis)
        if k is not None:
            others = [surface.point[j] for j in range(3) if j != k]
            return [(OpenmcSurface(f"{_AXES[k]}-cylinder", (*others, surface.radius)), -1)]
        a = np.asarray(surface.axis)
        return [(_quadric(np.eye(3) - np.outer(a, a), np.asarray(surface.point), -surface.radius**2), -1)]
    if isinstance(surface, Cone):
        a = np.asarray(surface.axis)
        apex = np.asarray(surface.apex)
        nappe = Plane(tuple(-a), float(-a @ apex))  # keeps the nappe the axis points into
        k = _aligned_axis(surface.axis)
        if k is not None:
            double = OpenmcSurface(f"{_AXES[k]}-cone", (*surface.apex, math.tan(surface.half_angle) ** 2))
        else:
            c2, s2 = math.cos(surface.half_angle) ** 2, math.sin(surface.half_angle) ** 2
            double = _quadric(c2 * (np.eye(3) - np.outer(a, a)) - s2 * np.outer(a, a), apex, 0.0)
        return [(double, -1), *halfspace_terms(nappe)]
    if isinstance(surface, Torus):
        k = _aligned_axis(surface.axis)
        if k is None:
            raise InputError(
                f"OpenMC supports only axis-aligned tori; this torus has axis {list(surface.axis)}"
            )
        r = surface.minor_radius
        return [(OpenmcSurface(f"{_AXES[k]}-torus", (*surface.center, surface.major_radius, r, r)), -1)]
    raise InputError(f"no OpenMC surface for {type(surface).__name__}")


class _Builder:
    def __init__(self):
        self.ids: dict[OpenmcSurface, int] = {}

    def side(self, surface: OpenmcSurface, sign: int) -> str:
        sid = self.ids.setdefault(surface, len(self.ids) + 1)
        return f"{'-' if sign < 0 else '+'}{sid}"

    def primitive(self, prim) -> str:
        halfspaces = prim.halfspaces() if isinstance(prim, Solid) else (prim,)
        terms = [self.side(s, sign) for h in halfspaces for s, sign in halfspace_terms(h)]
        return terms[0] if len(terms) == 1 else "(" + " ".join(terms) + ")"

    def region(self, tree: Node) -> str:
        memo: dict[int, str] = {}
        for node in walk(tree):
            if isinstance(node, Leaf):
                text = self.primitive(node.primitive)
            else:
                kids = [memo[id(c)] for c in node.children]
                if isinstance(node, Complement):
                    text = f"~({kids[0]})"
                elif isinstance(node, Union):
                    text = "(" + " | ".join(kids) + ")" if kids else None
                    if text is None:
                        raise InputError("cannot export an empty solid to OpenMC")
                elif isinstance(node, Intersection):
                    if not kids:
                        raise InputError("cannot export all of space to OpenMC")
                    text = "(" + " ".join(kids) + ")"
                elif isinstance(node, Difference):
                    text = "(" + " ".join([kids[0], *(f"~({k})" for k in kids[1:])]) + ")"
                else:  # pragma: no cover
                    raise TypeError(type(node).__name__)
            memo[id(node)] = text
        return memo[id(tree)]


def _fmt(value: float) -> str:
    value = float(value)
    return "0" if value == 0 else repr(value)


def to_openmc_xml(tree: Node, *, material: int = 1, bound: np.ndarray | None = None) -> str:
    """The OpenMC ``geometry.xml`` text of ``tree``.

    Parameters
    ----------
    tree : Node
    material : int
        Material id of the solid's cell; the outside cell is void.
    bound : (2, 3) float, optional
        Region of interest; the vacuum bounding sphere encloses it. Default: the tree's
        bounds (InputError if the tree is unbounded and no bound is given).

    Returns
    -------
    xml : str
    """
    box = tree_bounds(tree) if bound is None else np.asarray(bound, float)
    if box is None or not np.all(np.isfinite(box)):
        raise InputError("the tree is unbounded: pass a bound for the OpenMC bounding sphere")
    builder = _Builder()
    region = builder.region(tree)
    center = box.mean(axis=0)
    radius = 1.05 * float(np.linalg.norm(box[1] - box[0])) / 2 + 1e-9
    outer = OpenmcSurface("sphere", (*center, radius))
    outer_id = builder.ids.setdefault(outer, len(builder.ids) + 1)

    root = ET.Element("geometry")
    ET.SubElement(root, "cell", id="1", material=str(int(material)), universe="0", region=f"-{outer_id} {region}")
    ET.SubElement(root, "cell", id="2", material="void", universe="0", region=f"-{outer_id} ~({region})")
    for surface, sid in sorted(builder.ids.items(), key=lambda item: item[1]):
        attrs = {"id": str(sid), "type": surface.type, "coeffs": " ".join(_fmt(c) for c in surface.coeffs)}
        if surface == outer:
            attrs["boundary"] = "vacuum"
        ET.SubElement(root, "surface", **attrs)
    ET.indent(root)
    return "<?xml version='1.0' encoding='utf-8'?>\n" + ET.tostring(root, encoding="unicode") + "\n"


__all__ = ["to_openmc_xml", "halfspace_terms", "OpenmcSurface", "OPENMC_COEFFS"]
