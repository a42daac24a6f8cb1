"""Debian's OpenSCAD as an oracle: render a .scad file to STL and read its volume.

OpenSCAD is a test and benchmark oracle only, never a runtime dependency of csgsynth.
Renders take seconds to tens of seconds, so results are cached under
``benchmarks/results/cache/`` (git-ignored), keyed by the sha256 of the file's bytes
and the OpenSCAD version (a file that ``include``s others is keyed by itself only).

Tests import this module through ``sys.path``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CACHE_DIR = REPO / "benchmarks" / "results" / "cache"
OPENSCAD = "openscad"
RENDER_TIMEOUT = 900.0  # seconds; the slowest benchmark file takes about 25 s


@dataclass(frozen=True)
class Render:
    """One OpenSCAD render of a file.

    ``volume`` is trimesh's signed volume of the STL (vertices merged). ``closed``:
    every directed edge is matched by its reverse, so the surface bounds a solid and
    the volume is meaningful. ``manifold``: also every edge has exactly two faces
    (OpenSCAD's CGAL output often has edges shared by four faces where two parts
    touch along an edge; such a mesh is closed but not manifold). ``seconds`` and
    ``cpu_seconds`` are the wall and CPU time of the render that produced the cached
    STL (``cpu_seconds`` is None for old cache entries); ``cached`` says whether
    this call found it in the cache.
    """

    source: str
    stl: str | None
    volume: float
    closed: bool
    manifold: bool
    seconds: float
    cpu_seconds: float | None
    cached: bool


def available() -> bool:
    """Whether an ``openscad`` executable is on the PATH."""
    return shutil.which(OPENSCAD) is not None


def version() -> str:
    """OpenSCAD's version line, e.g. ``OpenSCAD version 2021.01``."""
    done = subprocess.run([OPENSCAD, "--version"], capture_output=True, text=True, timeout=60)
    return (done.stdout + done.stderr).strip()


def cache_key(path: Path, openscad_version: str) -> str:
    digest = hashlib.sha256(Path(path).read_bytes())
    digest.update(openscad_version.encode())
    return digest.hexdigest()


def render(path, *, cache_dir: Path = CACHE_DIR, use_cache: bool = True, openscad_version: str | None = None) -> Render:
    """Render ``path`` with OpenSCAD (or read the cached render).

    Parameters
    ----------
    path : str or Path
        A ``.scad`` file.
    cache_dir : Path
    use_cache : bool
        False renders again (to time it) and refreshes the cache.
    openscad_version : str, optional
        :func:`version`, to skip asking OpenSCAD once per file.

    Returns
    -------
    render : Render
    """
    path = Path(path).resolve()
    key = cache_key(path, openscad_version or version())
    cache_dir = Path(cache_dir)
    meta_path = cache_dir / f"{key}.json"
    if use_cache and meta_path.exists():
        meta = json.loads(meta_path.read_text())
        stl = meta["stl"] and str(cache_dir / meta["stl"])
        return Render(
            str(path), stl, meta["volume"], meta["closed"], meta["manifold"], meta["seconds"],
            meta.get("cpu_seconds"), True,
        )
    cache_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache_dir) as tmp:
        out = Path(tmp) / "render.stl"
        log = Path(tmp) / "render.log"
        seconds, cpu_seconds, returncode = _run_timed([OPENSCAD, "-o", str(out), str(path)], path.parent, log)
        if returncode != 0:
            raise RuntimeError(f"openscad failed on {path} (exit {returncode}): {log.read_text()[-2000:]}")
        if out.exists():
            volume, closed, manifold = stl_volume(out)
            stl_name = f"{key}.stl"
            os.replace(out, cache_dir / stl_name)
        else:  # OpenSCAD writes nothing for an empty top-level object
            volume, closed, manifold, stl_name = 0.0, True, True, None
    meta = {
        "source": str(path),
        "stl": stl_name,
        "volume": volume,
        "closed": closed,
        "manifold": manifold,
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
    }
    tmp_meta = meta_path.with_suffix(".json.tmp")
    tmp_meta.write_text(json.dumps(meta, indent=1))
    os.replace(tmp_meta, meta_path)  # atomic: concurrent test workers may share the cache
    return Render(str(path), stl_name and str(cache_dir / stl_name), volume, closed, manifold, seconds, cpu_seconds, False)


def _run_timed(command: list[str], cwd: Path, log: Path) -> tuple[float, float, int]:
    """Run ``command`` with its output in ``log``; (wall seconds, CPU seconds, exit code).

    The CPU time is the child's own (``wait4``), so it does not depend on how busy
    the machine is, unlike the wall time.
    """
    with open(log, "wb") as sink:
        start = time.perf_counter()
        proc = subprocess.Popen(command, stdout=sink, stderr=subprocess.STDOUT, cwd=cwd)
        timer = threading.Timer(RENDER_TIMEOUT, proc.kill)
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            timer.cancel()
        seconds = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
    return seconds, usage.ru_utime + usage.ru_stime, proc.returncode


def render_many(paths, *, jobs: int = 2, use_cache: bool = True, cache_dir: Path = CACHE_DIR) -> list[Render]:
    """:func:`render` for many files with ``jobs`` OpenSCAD processes at a time."""
    v = version()
    with ThreadPoolExecutor(max_workers=max(1, int(jobs))) as pool:
        return list(pool.map(lambda p: render(p, cache_dir=cache_dir, use_cache=use_cache, openscad_version=v), paths))


def stl_volume(path) -> tuple[float, bool, bool]:
    """Signed volume of an STL, whether it is closed and whether it is manifold."""
    import trimesh

    mesh = trimesh.load(str(path), force="mesh")
    return float(mesh.volume), edges_balanced(mesh.faces), bool(mesh.is_watertight)


def edges_balanced(faces) -> bool:
    """Whether every directed edge of ``faces (f, 3)`` occurs as often as its reverse."""
    import numpy as np

    edges = np.asarray(faces, dtype=np.int64)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    edges = edges[edges[:, 0] != edges[:, 1]]
    forward = np.unique(edges, axis=0, return_counts=True)
    backward = np.unique(edges[:, ::-1], axis=0, return_counts=True)
    return len(forward[0]) == len(backward[0]) and bool(
        np.array_equal(forward[0], backward[0]) and np.array_equal(forward[1], backward[1])
    )


def benchmark_files(data: Path) -> list[Path]:
    """The 85 SCAD files of the InverseCSG benchmark: every ``csg.scad`` and every
    ``sketch_final.scad``, sorted."""
    data = Path(data)
    return sorted(data.glob("*/csg.scad")) + sorted(data.glob("*/sketch_final.scad"))


def label(path: Path) -> str:
    """``model/file.scad``, the name a benchmark file is reported under."""
    path = Path(path)
    return f"{path.parent.name}/{path.name}"


__all__ = ["Render", "available", "version", "render", "render_many", "stl_volume", "edges_balanced", "benchmark_files", "label"]


if __name__ == "__main__":  # pragma: no cover - manual use: render files, print volumes
    import sys

    for r in render_many([Path(a) for a in sys.argv[1:]]):
        print(f"{r.source}\t{r.volume:.6f}\tclosed={r.closed}\tmanifold={r.manifold}\t{r.seconds:.2f}s\tcached={r.cached}")
