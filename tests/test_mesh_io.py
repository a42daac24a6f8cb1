"""csgsynth.geometry.io: reading meshes, refusing bad ones with the reason, repairs."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
import trimesh

from csgsynth.errors import InputError
from csgsynth.geometry import io, mesh_check
from csgsynth.geometry.io import MeshRepairWarning, load_mesh, load_model, validate_mesh

from mesh_cases import BAD_CASES, box, write_mesh, write_off


def _no_repairs(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshRepairWarning)
        return load_mesh(path)


@pytest.mark.parametrize("file_type", ["off", "stl", "stl_ascii", "obj", "ply"])
def test_every_format_reads_a_closed_solid(tmp_path, file_type):
    # A box with unequal sides, off the origin: volume and bounds are known exactly.
    source = trimesh.creation.box(extents=[2.0, 3.0, 5.0]).apply_translation([1.0, -2.0, 0.5])
    data = source.export(file_type=file_type)
    path = tmp_path / f"box.{file_type.split('_')[0]}"
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    mesh = _no_repairs(path)
    assert mesh.volume == pytest.approx(30.0)
    assert np.allclose(mesh.bounds, source.bounds)
    # Shared vertices even from STL, which stores each face's corners apart.
    assert (len(mesh.vertices), len(mesh.faces)) == (8, 12)
    assert mesh.is_volume  # trimesh's own independent check


@pytest.mark.parametrize("name, write, pattern", BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_bad_meshes_are_refused_with_the_reason(tmp_path, name, write, pattern):
    path = write(tmp_path)
    with pytest.raises(InputError) as caught:
        load_mesh(path)
    message = str(caught.value)
    assert re.search(pattern, message), message
    assert "\n" not in message
    assert str(path) in message


def test_inverted_mesh_is_flipped_with_a_warning(tmp_path):
    source = trimesh.creation.icosphere(subdivisions=2)
    path = write_mesh(tmp_path / "inside_out.stl", source.vertices, source.faces[:, ::-1])
    with pytest.warns(MeshRepairWarning, match="pointed inward"):
        mesh = load_mesh(path)
    assert mesh.volume == pytest.approx(source.volume)
    assert mesh.is_volume


def test_a_few_faces_wound_the_wrong_way_are_reoriented(tmp_path):
    source = trimesh.creation.icosphere(subdivisions=2)
    faces = source.faces.copy()
    wrong = np.random.default_rng(3).choice(len(faces), size=10, replace=False)
    faces[wrong] = faces[wrong, ::-1]
    with pytest.warns(MeshRepairWarning, match=r"\b10 faces were wound against"):
        mesh = load_mesh(write_mesh(tmp_path / "patchy.off", source.vertices, faces))
    assert mesh.volume == pytest.approx(source.volume)
    assert mesh.is_winding_consistent


def test_faces_that_repeat_a_vertex_are_removed(tmp_path):
    m = box()
    faces = np.vstack([m.faces, [[0, 0, 1], [2, 3, 3]]])
    with pytest.warns(MeshRepairWarning, match=r"removed 2 degenerate faces"):
        mesh = load_mesh(write_off(tmp_path / "degenerate.off", m.vertices, faces))
    assert len(mesh.faces) == 12
    assert mesh.volume == pytest.approx(1.0)


def test_a_zero_area_sliver_that_closes_the_mesh_is_kept(tmp_path):
    # Split one side of edge (a, b) at its midpoint m and close the crack with the
    # collinear sliver (m, a, b): closed, manifold, one face of zero area.
    m = box()
    face = 0
    a, b, c = m.faces[face]
    mid = len(m.vertices)
    vertices = np.vstack([m.vertices, (m.vertices[a] + m.vertices[b]) / 2])
    faces = np.vstack([np.delete(m.faces, face, axis=0), [[a, mid, c], [mid, b, c], [mid, a, b]]])
    with pytest.warns(MeshRepairWarning, match=r"\b1 faces have zero area"):
        mesh = load_mesh(write_off(tmp_path / "sliver.off", vertices, faces))
    assert len(mesh.faces) == 14
    assert mesh.volume == pytest.approx(1.0)


def _nested_boxes(sizes, inward):
    """Concentric cubes of the given edge lengths; ``inward[i]`` flips cube i's winding."""
    vertices, faces = [], []
    for i, (size, flip) in enumerate(zip(sizes, inward)):
        cube = trimesh.creation.box(extents=[size] * 3)
        vertices.append(cube.vertices)
        faces.append((cube.faces[:, ::-1] if flip else cube.faces) + 8 * i)
    return np.vstack(vertices), np.vstack(faces)


def test_a_cavity_stays_a_cavity(tmp_path):
    # A 3-cube with a 1-cube hollow inside, stored correctly (the hollow wound inward).
    path = write_mesh(tmp_path / "hollow.off", *_nested_boxes([3, 1], [False, True]))
    mesh = _no_repairs(path)
    assert mesh.volume == pytest.approx(27 - 1)


@pytest.mark.parametrize("inward", [(False, False, False), (True, False, True), (True, True, True)])
def test_shells_are_oriented_by_nesting(tmp_path, inward):
    # 5-cube, hollow 3-cube inside it, solid 1-cube inside the hollow: 125 - 27 + 1.
    path = write_mesh(tmp_path / "nested.off", *_nested_boxes([5, 3, 1], inward))
    correct = inward == (False, True, False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh = load_mesh(path)
    assert any(issubclass(w.category, MeshRepairWarning) for w in caught) != correct
    assert mesh.volume == pytest.approx(125 - 27 + 1)


def test_winding_numbers_agree_with_containment():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    points = np.random.default_rng(11).uniform(-1.2, 1.2, size=(400, 3))
    radius = np.linalg.norm(points, axis=1)
    clear = np.abs(radius - 1.0) > 0.05  # away from the polygonal surface
    winding = mesh_check._winding_numbers(sphere.vertices[sphere.faces], points[clear])
    assert np.allclose(winding, np.round(winding), atol=1e-6)
    assert np.array_equal(np.round(winding).astype(int), (radius[clear] < 1.0).astype(int))


def test_large_scale_is_fine(tmp_path):
    path = write_off(tmp_path / "big.off", box().vertices * 1e9, box().faces)
    assert _no_repairs(path).volume == pytest.approx(1e27)


def test_face_limit_is_checked_before_parsing(tmp_path, monkeypatch):
    sphere = trimesh.creation.icosphere(subdivisions=1)  # 80 faces
    path = write_mesh(tmp_path / "sphere.stl", sphere.vertices, sphere.faces)
    parsed = []
    monkeypatch.setattr(io, "_parse", lambda *a: parsed.append(a))
    with pytest.raises(InputError, match=r"80 faces is more than the limit of 79"):
        load_mesh(path, max_faces=79)
    assert not parsed


def test_memory_budget_refuses_before_parsing(tmp_path, monkeypatch):
    sphere = trimesh.creation.icosphere(subdivisions=1)
    path = write_mesh(tmp_path / "sphere.ply", sphere.vertices, sphere.faces)
    monkeypatch.setattr(io, "_available_memory", lambda: 80 * io.BYTES_PER_FACE - 1)
    with pytest.raises(InputError, match=r"80 faces need about .* GB of memory"):
        load_mesh(path)


@pytest.mark.parametrize("file_type, ext", [("stl_ascii", "stl"), ("obj", "obj")])
def test_text_formats_are_counted_when_the_size_bound_is_too_high(tmp_path, file_type, ext):
    sphere = trimesh.creation.icosphere(subdivisions=2)  # 320 faces
    path = tmp_path / f"sphere.{ext}"
    path.write_text(sphere.export(file_type=file_type))
    assert path.stat().st_size // io._MIN_FACE_BYTES[ext] > 320  # the cheap bound alone would refuse
    assert len(load_mesh(path, max_faces=320).faces) == 320
    with pytest.raises(InputError, match=r"more than the limit of 319"):
        load_mesh(path, max_faces=319)


def test_streamed_count_matches_across_chunk_boundaries(tmp_path):
    data = np.random.default_rng(5).choice(list(b"ab\nf "), size=20000).astype(np.uint8).tobytes()
    path = tmp_path / "records.bin"
    path.write_bytes(data)
    for chunk in (3, 7, 64, 1 << 20):
        assert io._count_records(path, b"\nf ", chunk=chunk) == data.count(b"\nf ")


def test_face_index_out_of_range_names_the_face():
    faces = box().faces.copy()
    faces[4, 2] = 99
    with pytest.raises(InputError, match=r"face 4 references vertex 99 but the mesh has 8 vertices"):
        validate_mesh(trimesh.Trimesh(box().vertices, faces, process=False, validate=False), "bad")


def test_validate_mesh_leaves_its_input_alone():
    m = box()
    inverted = trimesh.Trimesh(m.vertices, m.faces[:, ::-1], process=False)
    before = inverted.faces.copy()
    with pytest.warns(MeshRepairWarning):
        fixed = validate_mesh(inverted, "inverted")
    assert np.array_equal(inverted.faces, before)
    assert fixed.volume == pytest.approx(1.0)


def test_load_model_of_a_mesh_has_no_tree(tmp_path):
    path = write_mesh(tmp_path / "box.ply", box().vertices, box().faces)
    model = load_model(path)
    assert model.tree is None and model.path == path
    assert model.mesh.volume == pytest.approx(1.0)


def test_load_model_of_a_scad_tree(tmp_path):
    pytest.importorskip("csgsynth.csg.treeio")
    path = tmp_path / "part.scad"
    path.write_text("difference() { cube([4, 4, 2]); translate([1, 1, -1]) cube([2, 2, 4]); }\n")
    model = load_model(path)
    assert model.tree is not None
    assert model.mesh.volume == pytest.approx(4 * 4 * 2 - 2 * 2 * 2)


def test_load_model_refuses_an_empty_tree(tmp_path):
    pytest.importorskip("csgsynth.csg.treeio")
    path = tmp_path / "nothing.scad"
    path.write_text("difference() { cube(1); cube(2, center = true); }\n")
    with pytest.raises(InputError, match="empty"):
        load_model(path)
