"""The discrete problem synthesis consumes: the output of the geometry front end.

A :class:`Problem` is plain data (numpy arrays and frozen primitives): the surfaces
(whose halfspaces are the literals), the solid primitive candidates (leaves that count
as one node), and the canonical intersection terms (CITs): one representative point per
distinct sign vector with its label.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .csg.solids import Solid, solid_from_params
from .csg.surfaces import Surface, surface_from_params
from .errors import InputError

PROBLEM_KIND = "csgsynth.problem"
PROBLEM_VERSION = 1


@dataclass(frozen=True, eq=False)
class Problem:
    """Surfaces, solid candidates and labelled CIT representatives.

    Attributes
    ----------
    surfaces : tuple of Surface, length k
    solids : tuple of Solid, length s
        Candidate solid primitives (each one leaf).
    points : (m, 3) float
        One representative point per CIT.
    signs : (m, k) bool
        ``signs[i, j]``: representative ``i`` lies in the halfspace of surface ``j``.
    labels : (m,) bool
        Inside the target shape (majority vote of the CIT's samples).
    counts : (m,) int
        Number of volume samples that fell into each CIT (a volume weight).
    impurity : (m,) float
        Fraction of the CIT's samples that disagree with its label.
    segments : (m,) int
        HAC segment id of each positive CIT, -1 for negatives (and when unsegmented).
    bbox : (2, 3) float
        The sampled domain ``[min, max]``.
    meta : dict
        Provenance (model path, seed, parameters); JSON-serialisable.
    """

    surfaces: tuple[Surface, ...]
    solids: tuple[Solid, ...]
    points: np.ndarray
    signs: np.ndarray
    labels: np.ndarray
    counts: np.ndarray
    impurity: np.ndarray
    segments: np.ndarray
    bbox: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        m = len(self.points)
        k = len(self.surfaces)
        if np.shape(self.points) != (m, 3):
            raise InputError(f"problem points must be (m, 3), got {np.shape(self.points)}")
        if np.shape(self.signs) != (m, k):
            raise InputError(f"problem signs must be ({m}, {k}), got {np.shape(self.signs)}")
        for name in ("labels", "counts", "impurity", "segments"):
            if np.shape(getattr(self, name)) != (m,):
                raise InputError(f"problem {name} must have shape ({m},), got {np.shape(getattr(self, name))}")

    @classmethod
    def from_cits(cls, surfaces, solids, cits, bbox, *, segments=None, meta=None) -> "Problem":
        """A problem from grouped samples (:class:`~csgsynth.geometry.cit.Cits`);
        ``segments`` defaults to -1 (unsegmented) for every CIT."""
        m = len(cits.labels)
        return cls(
            surfaces=tuple(surfaces),
            solids=tuple(solids),
            points=cits.points,
            signs=cits.signs,
            labels=cits.labels,
            counts=cits.counts,
            impurity=cits.impurity,
            segments=np.full(m, -1, dtype=int) if segments is None else np.asarray(segments, dtype=int),
            bbox=np.asarray(bbox, dtype=float),
            meta={} if meta is None else meta,
        )

    @property
    def positive(self) -> np.ndarray:
        """Indices of the positive CITs."""
        return np.flatnonzero(self.labels)

    @property
    def negative(self) -> np.ndarray:
        return np.flatnonzero(~self.labels)

    def to_json(self) -> dict:
        """Plain JSON data; floats as ``repr`` round-trip exactly, so output is byte-stable."""
        return {
            "kind": PROBLEM_KIND,
            "version": PROBLEM_VERSION,
            "surfaces": [{"kind": s.kind, **s.params()} for s in self.surfaces],
            "solids": [{"kind": s.kind, **s.params()} for s in self.solids],
            "points": np.asarray(self.points, float).tolist(),
            "signs": ["".join("1" if b else "0" for b in row) for row in np.asarray(self.signs, bool)],
            "labels": np.asarray(self.labels, bool).astype(int).tolist(),
            "counts": np.asarray(self.counts, int).tolist(),
            "impurity": np.asarray(self.impurity, float).tolist(),
            "segments": np.asarray(self.segments, int).tolist(),
            "bbox": np.asarray(self.bbox, float).tolist(),
            "meta": self.meta,
        }

    @classmethod
    def from_json(cls, data: dict) -> "Problem":
        if not isinstance(data, dict) or data.get("kind") != PROBLEM_KIND:
            raise InputError(f"not a csgsynth problem: kind is {data.get('kind') if isinstance(data, dict) else None!r}, expected {PROBLEM_KIND!r}")
        if data.get("version") != PROBLEM_VERSION:
            raise InputError(f"unsupported problem version {data.get('version')!r} (this csgsynth reads {PROBLEM_VERSION})")
        try:
            surfaces = tuple(surface_from_params(d["kind"], {k: v for k, v in d.items() if k != "kind"}) for d in data["surfaces"])
            solids = tuple(solid_from_params(d["kind"], {k: v for k, v in d.items() if k != "kind"}) for d in data["solids"])
            m = len(data["points"])
            signs = np.array([[c == "1" for c in row] for row in data["signs"]], dtype=bool).reshape(m, len(surfaces))
            return cls(
                surfaces=surfaces,
                solids=solids,
                points=np.asarray(data["points"], float).reshape(m, 3),
                signs=signs,
                labels=np.asarray(data["labels"], bool).reshape(m),
                counts=np.asarray(data["counts"], int).reshape(m),
                impurity=np.asarray(data["impurity"], float).reshape(m),
                segments=np.asarray(data["segments"], int).reshape(m),
                bbox=np.asarray(data["bbox"], float).reshape(2, 3),
                meta=dict(data.get("meta", {})),
            )
        except KeyError as exc:
            raise InputError(f"malformed problem JSON: missing field {exc}") from None
        except (TypeError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(f"malformed problem JSON: {exc}") from None

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), separators=(",", ":")) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> "Problem":
        try:
            data = json.loads(Path(path).read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}:{exc.colno})") from None
        except OSError as exc:
            raise InputError(f"{path}: cannot read ({exc.strerror})") from None
        try:
            return cls.from_json(data)
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None


__all__ = ["Problem", "PROBLEM_KIND", "PROBLEM_VERSION"]
