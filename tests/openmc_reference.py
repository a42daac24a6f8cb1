"""An independent reader of OpenMC ``geometry.xml`` for tests.

It checks the structure against OpenMC's documented geometry format (element and
attribute names, coefficient counts per surface type, region grammar) and evaluates
which cell contains a point from the documented surface equations alone, without
any csgsynth code, so an export can be checked against our own ``inside``.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np

COEFFS = {
    "plane": 4, "x-plane": 1, "y-plane": 1, "z-plane": 1, "sphere": 4,
    "x-cylinder": 3, "y-cylinder": 3, "z-cylinder": 3, "x-cone": 4, "y-cone": 4, "z-cone": 4,
    "x-torus": 6, "y-torus": 6, "z-torus": 6, "quadric": 10,
}
TOKEN = re.compile(r"\s*(?:(?P<half>[+-]?\d+)|(?P<op>[|~()]))")


def surface_value(kind: str, c: list[float], p: np.ndarray) -> np.ndarray:
    """OpenMC's surface equation ``f(x, y, z)``; the negative side is ``f < 0``."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    if kind == "plane":
        return c[0] * x + c[1] * y + c[2] * z - c[3]
    if kind == "sphere":
        return (x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2 - c[3] ** 2
    if kind.endswith("-cylinder"):
        u, v = {"x": (y, z), "y": (x, z), "z": (x, y)}[kind[0]]
        return (u - c[0]) ** 2 + (v - c[1]) ** 2 - c[2] ** 2
    if kind.endswith("-cone"):
        dx, dy, dz = x - c[0], y - c[1], z - c[2]
        u, v, w = {"x": (dy, dz, dx), "y": (dx, dz, dy), "z": (dx, dy, dz)}[kind[0]]
        return u * u + v * v - c[3] * w * w
    if kind.endswith("-torus"):
        dx, dy, dz = x - c[0], y - c[1], z - c[2]
        u, v, w = {"x": (dy, dz, dx), "y": (dx, dz, dy), "z": (dx, dy, dz)}[kind[0]]
        a, b, cc = c[3], c[4], c[5]
        return w * w / (b * b) + (np.sqrt(u * u + v * v) - a) ** 2 / (cc * cc) - 1
    if kind == "quadric":
        a, b, cq, d, e, f, g, h, j, k = c
        return a * x * x + b * y * y + cq * z * z + d * x * y + e * y * z + f * x * z + g * x + h * y + j * z + k
    raise ValueError(f"unknown OpenMC surface type {kind!r}")


def _parse_region(text: str, known: set[int]):
    """Region text to a nested tuple AST; raises ValueError on bad grammar."""
    tokens, pos = [], 0
    while pos < len(text.rstrip()):
        m = TOKEN.match(text, pos)
        if not m:
            raise ValueError(f"bad region token at {pos}: {text[pos:pos + 10]!r}")
        tokens.append(("half", int(m["half"])) if m["half"] else ("op", m["op"]))
        pos = m.end()
    i = 0

    def union():
        nonlocal i
        items = [inter()]
        while i < len(tokens) and tokens[i] == ("op", "|"):
            i += 1
            items.append(inter())
        return ("or", items)

    def inter():
        nonlocal i
        items = [unary()]
        while i < len(tokens) and tokens[i] not in (("op", "|"), ("op", ")")):
            items.append(unary())
        return ("and", items)

    def unary():
        nonlocal i
        kind, value = tokens[i]
        i += 1
        if kind == "half":
            if abs(value) not in known:
                raise ValueError(f"region uses undefined surface {abs(value)}")
            return ("half", value)
        if value == "~":
            return ("not", unary())
        if value == "(":
            node = union()
            if tokens[i] != ("op", ")"):
                raise ValueError("unbalanced parentheses")
            i += 1
            return node
        raise ValueError(f"unexpected {value!r}")

    ast = union()
    if i != len(tokens):
        raise ValueError("trailing tokens in region")
    return ast


def _eval(ast, values: dict[int, np.ndarray]) -> np.ndarray:
    kind, arg = ast
    if kind == "half":
        f = values[abs(arg)]
        return f < 0 if arg < 0 else f > 0
    if kind == "not":
        return ~_eval(arg, values)
    parts = [_eval(a, values) for a in arg]
    return np.logical_and.reduce(parts) if kind == "and" else np.logical_or.reduce(parts)


def load_geometry(text: str):
    """Validate ``geometry.xml`` text; return (surfaces {id: (type, coeffs)}, cells {id: (material, ast)})."""
    root = ET.fromstring(text)
    if root.tag != "geometry":
        raise ValueError(f"root element is {root.tag!r}, expected 'geometry'")
    surfaces = {}
    for s in root.findall("surface"):
        sid, kind = int(s.get("id")), s.get("type")
        coeffs = [float(v) for v in s.get("coeffs").split()]
        if kind not in COEFFS or len(coeffs) != COEFFS[kind]:
            raise ValueError(f"surface {sid}: type {kind!r} with {len(coeffs)} coefficients")
        if s.get("boundary") not in (None, "transmission", "vacuum", "reflective", "periodic", "white"):
            raise ValueError(f"surface {sid}: bad boundary {s.get('boundary')!r}")
        if sid in surfaces:
            raise ValueError(f"duplicate surface id {sid}")
        surfaces[sid] = (kind, coeffs)
    cells = {}
    for c in root.findall("cell"):
        cid = int(c.get("id"))
        if cid in cells:
            raise ValueError(f"duplicate cell id {cid}")
        cells[cid] = (c.get("material"), _parse_region(c.get("region"), set(surfaces)))
    return surfaces, cells


def find_cells(text: str, points: np.ndarray) -> np.ndarray:
    """Cell id containing each point (0 where none); ValueError if cells overlap."""
    surfaces, cells = load_geometry(text)
    values = {sid: surface_value(kind, coeffs, points) for sid, (kind, coeffs) in surfaces.items()}
    found = np.zeros(len(points), dtype=int)
    for cid, (_, ast) in cells.items():
        mask = _eval(ast, values)
        if np.any(found[mask] != 0):
            raise ValueError(f"cell {cid} overlaps another cell")
        found[mask] = cid
    return found
