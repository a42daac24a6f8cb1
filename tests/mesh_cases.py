"""Bad and repairable mesh files, written into a test's tmp_path.

Shared by test_mesh_io.py (the library) and test_cli.py (the same files through the
command line). Each bad case is ``(name, write, pattern)``: ``write(tmp_path)`` makes
the file and returns its path, ``pattern`` is a regex the error message must match.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import trimesh


def box() -> trimesh.Trimesh:
    """Unit cube centred at the origin, 8 vertices and 12 outward faces."""
    return trimesh.creation.box()


def write_mesh(path: Path, vertices, faces) -> Path:
    trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), process=False).export(str(path))
    return path


def write_off(path: Path, vertices, faces) -> Path:
    """Plain ASCII OFF written by hand, so NaN and bad indices survive as written."""
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0"]
    lines += [" ".join(repr(float(c)) for c in v) for v in vertices]
    lines += [f"{len(f)} " + " ".join(str(int(i)) for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def two_boxes_sharing_an_edge() -> tuple[np.ndarray, np.ndarray]:
    a, b = box(), box().apply_translation([1.0, 1.0, 0.0])
    return np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + 8])


def projective_plane() -> tuple[np.ndarray, np.ndarray]:
    """The 6-vertex triangulation of the real projective plane (closed, non-orientable)."""
    faces = np.array(
        [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5], [0, 5, 1],
         [1, 2, 4], [2, 3, 5], [3, 4, 1], [4, 5, 2], [5, 1, 3]]
    )
    vertices = np.random.default_rng(7).normal(size=(6, 3))
    return vertices, faces


def _garbage(path: Path, seed: int = 0) -> Path:
    path.write_bytes(np.random.default_rng(seed).bytes(5000))
    return path


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _truncated(path: Path, file_type: str, fraction: float) -> Path:
    data = box().export(file_type=file_type)
    data = data.encode() if isinstance(data, str) else data
    return _write(path, data[: int(len(data) * fraction)])


def _truncated_lines(path: Path, drop: int) -> Path:
    text = box().export(file_type=path.suffix.lstrip("."))
    path.write_text("\n".join(text.splitlines()[:-drop]) + "\n")
    return path


def _ply_binary_truncated(path: Path) -> Path:
    return _write(path, box().export(file_type="ply")[:-20])


def _nan_vertex(path: Path) -> Path:
    v = box().vertices.copy()
    v[5] = [np.nan, 0.0, 0.0]
    return write_off(path, v, box().faces)


def _inf_vertex_stl(path: Path) -> Path:
    # Binary STL by hand: trimesh's exporter recomputes normals, which is fine, but
    # write the vertex directly so the inf is exactly where we say.
    m = box()
    tri = m.vertices[m.faces].astype(np.float32)
    tri[2, 1, 0] = np.inf  # face 2, corner 1 -> unmerged vertex 2 * 3 + 1 = 7
    records = b"".join(struct.pack("<3f", 0, 0, 0) + t.tobytes() + b"\0\0" for t in tri)
    path.write_bytes(b"\0" * 80 + struct.pack("<I", len(tri)) + records)
    return path


def _bad_index(path: Path) -> Path:
    faces = box().faces.copy()
    faces[4, 2] = 99
    return write_off(path, box().vertices, faces)


def _open_box(path: Path) -> Path:
    m = box()
    # Drop both triangles of the +x side: the square hole has 4 boundary edges.
    side = np.flatnonzero(np.all(m.vertices[m.faces][:, :, 0] > 0.4, axis=1))
    assert len(side) == 2
    return write_mesh(path, m.vertices, np.delete(m.faces, side, axis=0))


def _too_few_faces(path: Path) -> Path:
    return write_off(path, box().vertices, box().faces[:3])


def _flat_tetrahedron(path: Path) -> Path:
    # Four faces of a tetrahedron on four coplanar points: closed, manifold, no volume.
    vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
    return write_off(path, vertices, [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])


def _point_cloud(path: Path) -> Path:
    points = "\n".join(" ".join(map(str, v)) for v in box().vertices)
    header = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    path.write_text(header + points + "\n")
    return path


def _huge_header(path: Path) -> Path:
    # The header claims 3e9 faces; the limit must refuse it before any parsing.
    path.write_text("OFF\n8 3000000000 0\n0 0 0\n")
    return path


BAD_CASES = [
    ("missing", lambda d: d / "missing.stl", r"no such file"),
    ("empty", lambda d: _write(d / "empty.stl", b""), r"file is empty"),
    ("unknown extension", lambda d: _write(d / "model.xyz", b"1 2 3\n"), r"unknown file extension '\.xyz'"),
    ("garbage stl", lambda d: _garbage(d / "garbage.stl"), r"not an STL file"),
    ("garbage off", lambda d: _garbage(d / "garbage.off"), r"not a valid OFF file"),
    ("garbage obj", lambda d: _garbage(d / "garbage.obj"), r"not a valid OBJ file"),
    ("garbage ply", lambda d: _garbage(d / "garbage.ply"), r"not a PLY file"),
    ("point cloud ply", lambda d: _point_cloud(d / "cloud.ply"), r"has no faces"),
    ("truncated off", lambda d: _truncated_lines(d / "short.off", 2), r"truncated OFF: the header declares 8 vertices and 12 faces"),
    ("truncated off mid-vertex", lambda d: _truncated(d / "cut.off", "off", 0.3), r"truncated or malformed OFF"),
    ("truncated binary stl", lambda d: _truncated(d / "cut.stl", "stl", 0.7), r"truncated or not an STL file.*12 faces"),
    ("truncated ascii stl", lambda d: _truncated(d / "cut_ascii.stl", "stl_ascii", 0.6), r"truncated ASCII STL"),
    ("truncated binary ply", lambda d: _ply_binary_truncated(d / "cut.ply"), r"truncated or malformed PLY"),
    ("nan vertex", lambda d: _nan_vertex(d / "nan.off"), r"vertex 5 is not finite"),
    ("inf vertex", lambda d: _inf_vertex_stl(d / "inf.stl"), r"vertex 7 is not finite"),
    ("index out of range", lambda d: _bad_index(d / "index.off"), r"face index outside the range of its vertices"),
    ("open mesh", lambda d: _open_box(d / "open.stl"), r"mesh is open: 4 boundary edges"),
    ("non-manifold edge", lambda d: write_mesh(d / "edge.stl", *two_boxes_sharing_an_edge()), r"\b1 non-manifold edges"),
    ("too few faces", lambda d: _too_few_faces(d / "few.off"), r"only 3 faces"),
    ("zero volume", lambda d: _flat_tetrahedron(d / "flat.off"), r"zero volume"),
    ("non-orientable", lambda d: write_off(d / "rp2.off", *projective_plane()), r"not orientable"),
    ("absurd coordinates", lambda d: write_off(d / "huge.off", box().vertices * 1e40, box().faces), r"beyond the supported"),
    ("far from the origin", lambda d: write_off(d / "far.off", box().vertices + 1e12, box().faces), r"too far from the origin"),
    ("header beyond the face limit", lambda d: _huge_header(d / "huge_header.off"), r"3,000,000,000 faces is more than the limit"),
]


def benchmark_folder(root: Path, name: str, tree, sketch: str | None = None) -> Path:
    """A model folder of our own laid out as the InverseCSG benchmark's are:
    ``root/data/name/csg_high_res.off`` meshed from ``tree``, and ``sketch_final.scad``
    holding ``sketch`` when given. Returns ``root/data`` (what the scripts' ``--data`` takes)."""
    from csgsynth.csg.mesh import to_trimesh

    folder = Path(root) / "data" / name
    folder.mkdir(parents=True)
    to_trimesh(tree).export(folder / "csg_high_res.off")
    if sketch is not None:
        (folder / "sketch_final.scad").write_text(sketch)
    return folder.parent
