"""Model input: closed triangle meshes (OFF, STL, OBJ, PLY) and CSG trees (SCAD, JSON).

Meshes are read through trimesh with ``process=False`` so that nothing is merged or
dropped before it is checked; :func:`~csgsynth.geometry.mesh_check.validate_mesh`
then says exactly what is wrong with a mesh (NaN vertices, open or non-manifold
edges, zero volume, ...) or returns a clean copy, reporting every repair with a
:class:`~csgsynth.geometry.mesh_check.MeshRepairWarning`. Truncated and garbage files
are caught here, by comparing a file's header with what it holds.

Before a file is parsed its face count is read from the header (OFF, PLY, binary STL)
or bounded from the file size (ASCII STL, OBJ), so a model that is too large for the
face limit or for the available memory is refused before it is loaded.
"""

from __future__ import annotations

import io
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import trimesh

from ..errors import InputError
from .mesh_check import MeshRepairWarning, validate_mesh

MESH_FORMATS = ("off", "stl", "obj", "ply")
TREE_FORMATS = ("scad", "json")

# Largest model accepted by default; about 2 GB of peak memory (see BYTES_PER_FACE).
DEFAULT_MAX_FACES = 2_000_000
# Peak resident memory per triangle while a mesh is parsed and validated (measured on
# binary STL, the worst case because it stores three unshared vertices per face).
BYTES_PER_FACE = 1000

# Fewest bytes a triangle can take in each text format (so size // this bounds the
# count): an ASCII STL facet is at least ~80 bytes, an OBJ polygon of k corners
# ("f 1 2 ... k") is at least 2k bytes for its k - 2 triangles.
_MIN_FACE_BYTES = {"stl": 80, "obj": 2}
# Bytes read to find a header.
_HEAD_BYTES = 65536


@dataclass(frozen=True)
class Model:
    """A loaded input model.

    Attributes
    ----------
    path : Path
        The file it came from.
    mesh : trimesh.Trimesh
        A validated closed, outward-oriented triangle mesh.
    tree : Node or None
        The CSG tree for SCAD/JSON inputs (the mesh is made from it); None for meshes.
    """

    path: Path
    mesh: trimesh.Trimesh
    tree: object | None = None


def load_model(path, *, max_faces: int = DEFAULT_MAX_FACES, min_fragments: int | None = None) -> Model:
    """Load a mesh file or a CSG tree file as a :class:`Model`.

    Parameters
    ----------
    path : str or Path
        ``.off``, ``.stl``, ``.obj``, ``.ply`` (a mesh) or ``.scad``, ``.json`` (a tree).
    max_faces : int
        Refuse meshes with more triangles than this.
    min_fragments : int, optional
        For trees: mesh round primitives with at least this many fragments per circle.

    Returns
    -------
    model : Model
    """
    file, fmt = _check_file(path, MESH_FORMATS + TREE_FORMATS)
    if fmt in MESH_FORMATS:
        return Model(path=file, mesh=load_mesh(file, max_faces=max_faces))
    from ..csg.mesh import to_trimesh
    from ..csg.treeio import read_tree

    tree = read_tree(file)
    mesh = to_trimesh(tree, min_fragments=min_fragments)
    if len(mesh.faces) == 0:
        raise InputError(f"{file}: the tree is empty (zero volume)")
    return Model(path=file, mesh=validate_mesh(mesh, str(file)), tree=tree)


def load_mesh(path, *, max_faces: int = DEFAULT_MAX_FACES) -> trimesh.Trimesh:
    """Read a closed triangle mesh and validate it.

    Parameters
    ----------
    path : str or Path
        An ``.off``, ``.stl``, ``.obj`` or ``.ply`` file.
    max_faces : int
        Refuse meshes with more triangles than this (checked before parsing).

    Returns
    -------
    mesh : trimesh.Trimesh
        See :func:`validate_mesh`.

    Raises
    ------
    InputError
        The file is missing, empty, not a mesh of its extension's format, truncated,
        too large, or the mesh is not a valid closed solid.
    """
    file, fmt = _check_file(path, MESH_FORMATS)
    available = _available_memory()
    affordable = max_faces if available is None else min(max_faces, available // BYTES_PER_FACE)
    detail, declared = _declared_faces(file, fmt, affordable)
    _check_budget(file, declared, max_faces, available)
    data = file.read_bytes()
    mesh = _parse(file, fmt, detail, data)
    _check_complete(file, detail, declared, data, mesh)
    return validate_mesh(mesh, str(file))

def _check_file(path, formats: tuple[str, ...]) -> tuple[Path, str]:
    file = Path(path)
    fmt = file.suffix.lower().lstrip(".")
    if fmt not in formats:
        known = ", ".join(f".{f}" for f in formats)
        raise InputError(f"{file}: unknown file extension {file.suffix or '(none)'!r} (expected one of {known})")
    if not file.exists():
        raise InputError(f"{file}: no such file")
    if not file.is_file():
        raise InputError(f"{file}: not a regular file")
    if file.stat().st_size == 0:
        raise InputError(f"{file}: the file is empty")
    return file, fmt


def _declared_faces(file: Path, fmt: str, count_above: int) -> tuple[str, int]:
    """The precise format (``stl_binary``, ``ply_ascii``, ...) and the face count.

    Read from the header where there is one (OFF and PLY count polygons); for ASCII
    STL and OBJ an upper bound from the file size, replaced by a streamed count of
    face records when that bound exceeds ``count_above``. Nothing but the header is
    held in memory.
    """
    size = file.stat().st_size
    with open(file, "rb") as handle:
        head = handle.read(_HEAD_BYTES)
    if fmt == "stl":
        if size >= 84 and size == 84 + 50 * _stl_binary_count(head):
            return "stl_binary", _stl_binary_count(head)
        if head.lstrip()[:5].lower() == b"solid" and b"\0" not in head:
            bound = size // _MIN_FACE_BYTES["stl"]
            return "stl_ascii", bound if bound <= count_above else _count_records(file, b"endfacet")
        if size >= 84:
            count = _stl_binary_count(head)
            raise InputError(
                f"{file}: truncated or not an STL file: it is not ASCII ('solid ...') and its size "
                f"({size} bytes) does not match its binary header ({count} faces = {84 + 50 * count} bytes)"
            )
        raise InputError(f"{file}: not an STL file ({size} bytes, no 'solid' header)")
    if fmt == "ply":
        return _ply_header(file, head)
    _as_text(file, fmt, head[:-4])  # a multi-byte character may straddle the cut
    if fmt == "off":
        return "off", _off_header(file, head.decode("utf-8", errors="replace"))[1]
    bound = size // _MIN_FACE_BYTES["obj"]
    return "obj", bound if bound <= count_above else _count_records(file, b"\nf ")


def _stl_binary_count(head: bytes) -> int:
    return int.from_bytes(head[80:84], "little") if len(head) >= 84 else -1


def _count_records(file: Path, marker: bytes, chunk: int = 1 << 24) -> int:
    """Occurrences of ``marker`` in the file, streamed in chunks."""
    count, tail = 0, b""
    with open(file, "rb") as handle:
        while block := handle.read(chunk):
            window = tail + block  # the tail is too short to hold a whole marker
            count += window.count(marker)
            tail = window[len(window) - len(marker) + 1 :]
    return count


def _ply_header(file: Path, head: bytes) -> tuple[str, int]:
    if not head.startswith(b"ply"):
        raise InputError(f"{file}: not a PLY file (it does not start with 'ply')")
    end = head.find(b"end_header")
    if end < 0:
        raise InputError(f"{file}: malformed PLY: no 'end_header' line")
    header = head[:end].decode("ascii", errors="replace")
    encoding = re.search(r"(?m)^format\s+(\w+)", header)
    face = re.search(r"(?m)^element\s+face\s+(\d+)", header)
    if encoding is None:
        raise InputError(f"{file}: malformed PLY header: no 'format' line")
    if face is None:
        raise InputError(f"{file}: the PLY file has no faces (no 'element face' line; a point cloud?)")
    return ("ply_ascii" if encoding.group(1) == "ascii" else "ply_binary"), int(face.group(1))


def _as_text(file: Path, fmt: str, data: bytes) -> str:
    if b"\0" in data:
        raise InputError(f"{file}: not a valid {fmt.upper()} file: it contains binary data")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{file}: not a valid {fmt.upper()} file: not UTF-8 text (byte {exc.start})") from None


def _off_header(file: Path, text: str) -> tuple[int, int]:
    """``(vertex count, face count)`` from an OFF file's header."""
    tokens = re.sub(r"#[^\n]*", " ", text[:_HEAD_BYTES]).split()
    if not tokens or not tokens[0].upper().endswith("OFF"):
        raise InputError(f"{file}: not an OFF file: it does not start with 'OFF'")
    try:
        n_vertices, n_faces = int(tokens[1]), int(tokens[2])
    except (IndexError, ValueError):
        raise InputError(f"{file}: malformed OFF header: expected 'OFF' then vertex, face and edge counts") from None
    if n_vertices < 0 or n_faces < 0:
        raise InputError(f"{file}: malformed OFF header: negative counts {n_vertices} {n_faces}")
    return n_vertices, n_faces


def _check_budget(file: Path, faces: int, max_faces: int, available: int | None) -> None:
    """Refuse more faces than ``max_faces`` or than ``available`` bytes of memory hold."""
    if faces > max_faces:
        raise InputError(
            f"{file}: {faces:,} faces is more than the limit of {max_faces:,}; "
            "simplify the mesh or raise the limit (--max-faces)"
        )
    need = faces * BYTES_PER_FACE
    if available is not None and need > available:
        raise InputError(
            f"{file}: {faces:,} faces need about {need / 1e9:.1f} GB of memory "
            f"but only {available / 1e9:.1f} GB are available"
        )


def _available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux), or None if unknown."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _parse(file: Path, fmt: str, detail: str, data: bytes) -> trimesh.Trimesh:
    if detail in ("off", "obj", "stl_ascii", "ply_ascii"):
        # trimesh guesses text encodings with an optional package; check UTF-8 here.
        _as_text(file, fmt, data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(io.BytesIO(data), file_type=fmt, process=False, force="mesh")
    except MemoryError:
        raise
    except Exception as exc:  # a parser fed a broken file can fail in any way
        reason = " ".join(str(exc).split()) or type(exc).__name__
        kind = detail.replace("_", " ").upper()
        raise InputError(f"{file}: truncated or malformed {kind}: {reason}") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise InputError(f"{file}: no triangle mesh found in the file")
    return loaded


def _check_complete(file: Path, detail: str, declared: int, data: bytes, mesh: trimesh.Trimesh) -> None:
    """Catch truncated files that trimesh reads without complaint."""
    faces = len(mesh.faces)
    if detail == "off":
        n_vertices, n_faces = _off_header(file, data[:_HEAD_BYTES].decode("utf-8", errors="replace"))
        if len(mesh.vertices) < n_vertices or faces < n_faces:
            raise InputError(
                f"{file}: truncated OFF: the header declares {n_vertices} vertices and {n_faces} faces, "
                f"the file holds {len(mesh.vertices)} and {faces}"
            )
    elif detail == "ply_ascii":
        end = data.find(b"end_header")
        counts = [int(n) for n in re.findall(rb"(?m)^element\s+\w+\s+(\d+)", data[:end])]
        records = sum(1 for line in data[end:].splitlines()[1:] if line.strip())
        if records < sum(counts):
            raise InputError(f"{file}: truncated PLY: the header declares {sum(counts)} records, the file holds {records}")
    elif detail == "stl_ascii":
        facets = data.count(b"endfacet")
        if b"endsolid" not in data[-4096:]:
            raise InputError(f"{file}: truncated ASCII STL: {facets} complete facets and no final 'endsolid'")
        if faces != facets:
            raise InputError(f"{file}: malformed ASCII STL: {facets} facets but {faces} triangles read")
    elif detail == "obj":
        records = len(re.findall(rb"(?m)^[ \t]*f[ \t]", data))
        if faces < records:
            raise InputError(f"{file}: malformed OBJ: {records} face records but {faces} triangles read")
    elif detail == "stl_binary" and faces != declared:
        raise InputError(f"{file}: malformed binary STL: the header declares {declared} faces, {faces} read")
    if faces == 0:
        raise InputError(f"{file}: the file holds no faces")


__all__ = [
    "MESH_FORMATS",
    "TREE_FORMATS",
    "DEFAULT_MAX_FACES",
    "BYTES_PER_FACE",
    "MeshRepairWarning",
    "Model",
    "load_model",
    "load_mesh",
    "validate_mesh",
]
