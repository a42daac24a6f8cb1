"""The BSH value and its JSON file format (kind ``csgsynth.bsh``, version 1).

A BSH is a list of halfspaces (surfaces) and samples on their boundaries. A sample
names its halfspace and an *orientation*: ``+1`` when the solid lies on the surface's
inside (``f <= 0``) next to the sample, ``-1`` when it lies outside (a hole). All
samples of one halfspace must agree (the paper's halfspaces are oriented); a surface
used both ways is listed twice. The domain (box, grid resolution, 2 or 3
dimensions, and the grid's knots: coordinates per axis where voxel edges are placed,
by default those of the file's axis-aligned planes) fixes the discrete arrangement the
shape is extracted on.

File layout::

    {"kind": "csgsynth.bsh", "version": 1, "dims": 3,
     "domain": {"bbox": [[x0, y0, z0], [x1, y1, z1]], "resolution": 64,
                "knots": [[x, ...], [y, ...], [z, ...]]},
     "halfspaces": [{"kind": "plane", "params": {"normal": [...], "offset": ...}}, ...],
     "samples": [{"point": [x, y, z], "halfspace": 0, "orientation": 1}, ...]}
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..csg.surfaces import Surface, as_vec3, surface_from_params
from ..errors import InputError
from ..output import write_text
from .arrangement import DEFAULT_RESOLUTION, as_knots

KIND = "csgsynth.bsh"
VERSION = 1
# A sample counts as on its halfspace's boundary within this fraction of the domain diagonal.
BOUNDARY_TOLERANCE = 1e-4


@dataclass(frozen=True)
class Sample:
    """A point on a halfspace's boundary and the side the solid is on."""

    point: tuple[float, float, float]
    halfspace: int
    orientation: int

    def __post_init__(self):
        object.__setattr__(self, "point", as_vec3(self.point, "sample point"))
        if isinstance(self.halfspace, bool) or int(self.halfspace) != self.halfspace:
            raise InputError(f"a sample's halfspace must be an integer index, got {self.halfspace!r}")
        object.__setattr__(self, "halfspace", int(self.halfspace))
        if self.orientation not in (1, -1):
            raise InputError(f"a sample's orientation must be +1 or -1, got {self.orientation!r}")
        object.__setattr__(self, "orientation", int(self.orientation))


@dataclass(frozen=True, eq=False)
class Bsh:
    """Boundary-sampled halfspaces.

    Attributes
    ----------
    halfspaces : tuple of Surface, length n
    samples : tuple of Sample
    bbox : (2, 3) float
        Domain of the arrangement (the solid must lie inside).
    resolution : int
        Grid size: about ``resolution ** dims`` voxels (see ``arrangement.grid_for_box``).
    dims : int
        2 (z-invariant halfspaces, samples at z = 0) or 3.
    knots : tuple of three tuples of float, optional
        Voxel edge coordinates per axis (``arrangement.grid_for_box``); None: at the
        axis-aligned planes among the sampled halfspaces.
    """

    halfspaces: tuple[Surface, ...]
    samples: tuple[Sample, ...]
    bbox: np.ndarray
    resolution: int = DEFAULT_RESOLUTION
    dims: int = 3
    knots: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "halfspaces", tuple(self.halfspaces))
        object.__setattr__(self, "samples", tuple(self.samples))
        box = np.asarray(self.bbox, dtype=float)
        if box.shape != (2, 3) or not np.all(np.isfinite(box)) or np.any(box[1, : self.dims] <= box[0, : self.dims]):
            raise InputError(f"BSH domain box must be (2, 3) with min < max, got {np.asarray(self.bbox).tolist()}")
        object.__setattr__(self, "bbox", box)
        if self.knots is not None:
            try:
                object.__setattr__(self, "knots", as_knots(self.knots))
            except InputError as exc:
                raise InputError(f"BSH {exc}") from None
        if self.dims not in (2, 3):
            raise InputError(f"BSH dims must be 2 or 3, got {self.dims!r}")
        for i, h in enumerate(self.halfspaces):
            if not isinstance(h, Surface):
                raise InputError(f"halfspace {i} is not a surface: {h!r}")
        self.orientations()  # validates indices and orientation agreement
        self._check_on_boundary()

    def orientations(self) -> dict[int, int]:
        """Orientation of every sampled halfspace; InputError on a conflict."""
        seen: dict[int, tuple[int, int]] = {}
        for j, s in enumerate(self.samples):
            if not 0 <= s.halfspace < len(self.halfspaces):
                raise InputError(f"sample {j} names halfspace {s.halfspace}, but there are {len(self.halfspaces)}")
            first = seen.setdefault(s.halfspace, (s.orientation, j))
            if first[0] != s.orientation:
                raise InputError(
                    f"orientation conflict on halfspace {s.halfspace}: sample {first[1]} has orientation "
                    f"{first[0]:+d}, sample {j} has {s.orientation:+d} (list the surface twice to use both sides)"
                )
        return {h: o for h, (o, _) in sorted(seen.items())}

    def _check_on_boundary(self) -> None:
        diag = float(np.linalg.norm(self.bbox[1, : self.dims] - self.bbox[0, : self.dims]))
        tol = BOUNDARY_TOLERANCE * diag
        for j, s in enumerate(self.samples):
            p = np.asarray(s.point)
            if self.dims == 2 and p[2] != 0.0:
                raise InputError(f"sample {j} of a 2D BSH must have z = 0, got {list(s.point)}")
            if np.any(p[: self.dims] < self.bbox[0, : self.dims]) or np.any(p[: self.dims] > self.bbox[1, : self.dims]):
                raise InputError(f"sample {j} at {list(s.point)} lies outside the domain box {self.bbox.tolist()}")
            distance = abs(float(self.halfspaces[s.halfspace].f(p[None, :])[0]))
            if distance > tol:
                raise InputError(
                    f"sample {j} at {list(s.point)} is off the boundary of halfspace {s.halfspace} "
                    f"({self.halfspaces[s.halfspace].kind}): distance {distance:.3g} > tolerance {tol:.3g}"
                )

    def to_json(self) -> dict:
        return {
            "kind": KIND,
            "version": VERSION,
            "dims": self.dims,
            "domain": {"bbox": self.bbox.tolist(), "resolution": self.resolution}
            | ({} if self.knots is None else {"knots": [list(axis) for axis in self.knots]}),
            "halfspaces": [{"kind": h.kind, "params": h.params()} for h in self.halfspaces],
            "samples": [
                {"point": list(s.point), "halfspace": s.halfspace, "orientation": s.orientation} for s in self.samples
            ],
        }

    @classmethod
    def from_json(cls, data) -> "Bsh":
        """Inverse of :meth:`to_json`; InputError naming the first bad field."""
        if not isinstance(data, dict):
            raise InputError(f"a BSH file holds a JSON object, got {type(data).__name__}")
        if data.get("kind") != KIND:
            raise InputError(f"not a BSH file: kind is {data.get('kind')!r}, expected {KIND!r}")
        if data.get("version") != VERSION:
            raise InputError(f"unsupported BSH version {data.get('version')!r} (this reader knows {VERSION})")
        domain = _field(data, "domain", dict)
        halfspaces = []
        for i, h in enumerate(_field(data, "halfspaces", list)):
            if not isinstance(h, dict) or not isinstance(h.get("kind"), str) or not isinstance(h.get("params"), dict):
                raise InputError(f"halfspace {i} must be an object with 'kind' and 'params', got {h!r}")
            try:
                halfspaces.append(surface_from_params(h["kind"], h["params"]))
            except InputError as exc:
                raise InputError(f"halfspace {i}: {exc}") from None
        samples = []
        for j, s in enumerate(_field(data, "samples", list)):
            if not isinstance(s, dict) or not {"point", "halfspace", "orientation"} <= set(s):
                raise InputError(f"sample {j} must have 'point', 'halfspace' and 'orientation', got {s!r}")
            try:
                samples.append(Sample(tuple(s["point"]), s["halfspace"], s["orientation"]))
            except (InputError, TypeError) as exc:
                raise InputError(f"sample {j}: {exc}") from None
        resolution = domain.get("resolution", DEFAULT_RESOLUTION)
        if isinstance(resolution, bool) or not isinstance(resolution, int):
            raise InputError(f"domain resolution must be an integer, got {resolution!r}")
        return cls(
            halfspaces=tuple(halfspaces),
            samples=tuple(samples),
            bbox=np.asarray(_field(domain, "bbox", list), dtype=float),
            resolution=resolution,
            dims=data.get("dims", 3),
            knots=domain.get("knots"),
        )

    def dumps(self) -> str:
        return json.dumps(self.to_json(), indent=1) + "\n"

    def save(self, path: str | Path, force: bool = False) -> Path:
        return write_text(path, self.dumps(), force=force)

    @classmethod
    def load(cls, path: str | Path) -> "Bsh":
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise InputError(f"cannot read BSH file {path}: {exc.strerror}") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}:{exc.lineno}:{exc.colno}: not valid JSON: {exc.msg}") from None
        return cls.from_json(data)


def _field(data: dict, name: str, kind: type):
    value = data.get(name)
    if not isinstance(value, kind):
        raise InputError(f"BSH field {name!r} must be a {kind.__name__}, got {value!r}")
    return value


__all__ = ["KIND", "VERSION", "BOUNDARY_TOLERANCE", "Sample", "Bsh"]
