"""The command line as a user meets it: ``python -m csgsynth.cli ...`` in a subprocess.

Bad input must give exit code 2, one line on stderr naming the problem, no traceback
and no output file; outputs are never overwritten without --force; info and render
agree with independent volume oracles (OpenSCAD's render, a Monte Carlo estimate
with the analytic ``inside``).
"""

from __future__ import annotations

import importlib.metadata
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from mesh_cases import BAD_CASES, box, write_mesh

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((REPO / "examples").glob("*.scad"))


def cli(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "csgsynth.cli", *map(str, args)],
        capture_output=True, text=True, timeout=300, cwd=cwd or REPO,
    )


def assert_bad_input(done: subprocess.CompletedProcess, pattern: str) -> None:
    """Exit code 2, one stderr line matching ``pattern``, no traceback, nothing on stdout."""
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("csgsynth: error: ")
    assert re.search(pattern, lines[0]), lines[0]
    assert done.stdout == ""


def listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_version():
    done = cli("--version")
    assert done.returncode == 0
    assert done.stdout.strip() == f"csgsynth {importlib.metadata.version('csgsynth')}"


@pytest.mark.parametrize("name, write, pattern", BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_info_refuses_bad_meshes(tmp_path, name, write, pattern):
    path = write(tmp_path)
    before = listing(tmp_path)
    assert_bad_input(cli("info", path), pattern)
    assert listing(tmp_path) == before  # nothing written, nothing changed


def test_info_face_limit_option(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=1)  # 80 faces
    path = write_mesh(tmp_path / "sphere.stl", sphere.vertices, sphere.faces)
    assert_bad_input(cli("info", path, "--max-faces", 79), r"80 faces is more than the limit of 79")
    assert cli("info", path, "--max-faces", 80).returncode == 0


def test_info_of_a_mesh_agrees_with_trimesh(tmp_path):
    source = trimesh.creation.annulus(r_min=1.0, r_max=2.5, height=1.5, sections=48)
    path = write_mesh(tmp_path / "ring.ply", source.vertices, source.faces)
    done = cli("info", path, "--json")
    assert done.returncode == 0, done.stderr
    facts = json.loads(done.stdout)["mesh"]
    reference = trimesh.load(path, process=True)
    assert facts["volume"] == pytest.approx(reference.volume, rel=1e-12)
    assert facts["faces"] == len(reference.faces)
    assert np.allclose([facts["bbox"]["min"], facts["bbox"]["max"]], reference.bounds)
    assert facts["closed"] and facts["shells"] == 1
    assert facts["euler_number"] == 0  # a ring is a torus topologically


def test_repairs_are_notes_on_stderr(tmp_path):
    m = box()
    path = write_mesh(tmp_path / "inside_out.stl", m.vertices, m.faces[:, ::-1])
    done = cli("info", path, "--json")
    assert done.returncode == 0
    assert re.fullmatch(r"csgsynth: note: .*pointed inward.*flipped the winding\n", done.stderr)
    assert json.loads(done.stdout)["mesh"]["volume"] == pytest.approx(1.0)


def test_info_of_a_tree_counts_nodes_and_primitives(tmp_path):
    path = tmp_path / "part.scad"
    path.write_text(
        "difference() {\n"
        "  cube([10, 10, 4]);\n"
        "  translate([5, 5, -1]) cylinder(h = 6, r = 2, $fn = 6);\n"
        "  translate([2, 2, 4]) sphere(r = 1.5, $fn = 24);\n"
        "}\n"
    )
    done = cli("info", path, "--json")
    assert done.returncode == 0, done.stderr
    facts = json.loads(done.stdout)
    # 3 leaves + a 3-child difference counted as 2 operators.
    assert facts["kind"] == "tree" and facts["tree"]["nodes"] == 5 and facts["tree"]["leaves"] == 3
    assert sum(facts["tree"]["primitives"].values()) == 3
    # Exact volume of the box less a hexagonal prism (inscribed in r = 2) fully inside
    # it, less the part of the sphere below z = 4, which the mesh approximates.
    hexagon = 3 * np.sqrt(3) / 2 * 2**2
    cap = 2 / 3 * np.pi * 1.5**3
    assert facts["mesh"]["volume"] == pytest.approx(400 - hexagon * 4 - cap, rel=2e-2)
    assert facts["mesh"]["volume"] < 400 - hexagon * 4


BAD_TREES = [
    ("syntax error", "cube([1, 2, 3]\n", r"bad\.scad:\d+:\d+"),
    ("unknown module", "cuboid([1, 2, 3]);\n", r"cuboid"),
    ("empty tree", "difference() { cube(1); cube(3, center = true); }\n", r"empty"),
]


@pytest.mark.parametrize("name, source, pattern", BAD_TREES, ids=[c[0] for c in BAD_TREES])
def test_render_refuses_bad_trees_and_writes_nothing(tmp_path, name, source, pattern):
    path = tmp_path / "bad.scad"
    path.write_text(source)
    before = listing(tmp_path)
    assert_bad_input(cli("render", path, "-o", tmp_path / "out.stl"), pattern)
    assert listing(tmp_path) == before  # no output, no temporary file


def test_render_refuses_a_missing_tree(tmp_path):
    assert_bad_input(cli("render", tmp_path / "nope.scad", "-o", tmp_path / "out.stl"), r"no such file")
    assert not (tmp_path / "out.stl").exists()


def test_render_keeps_an_existing_output_without_force(tmp_path):
    out = tmp_path / "out.stl"
    out.write_bytes(b"precious")
    scad = tmp_path / "cube.scad"
    scad.write_text("cube([1, 2, 3]);\n")
    assert_bad_input(cli("render", scad, "-o", out), r"output exists: .*out\.stl.*--force")
    assert out.read_bytes() == b"precious"
    done = cli("render", scad, "-o", out, "--force")
    assert done.returncode == 0, done.stderr
    assert trimesh.load(out).volume == pytest.approx(6.0)


def test_render_checks_the_output_before_reading_the_tree(tmp_path):
    # Both the tree and the output are bad; the output is checked first, before any work.
    done = cli("render", tmp_path / "nope.scad", "-o", tmp_path / "no" / "such" / "dir" / "out.stl")
    assert_bad_input(done, r"output directory does not exist")
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("args, pattern", [
    (["-o", "{tmp}/out.xyz"], r"unknown output extension '\.xyz'"),
    (["-o", "{tmp}/out.stl", "--tree-from-mesh"], None),
])
def test_render_argument_errors(tmp_path, args, pattern):
    scad = tmp_path / "cube.scad"
    scad.write_text("cube(1);\n")
    done = cli("render", scad, *[a.format(tmp=tmp_path) for a in args])
    assert done.returncode == 2 and "Traceback" not in done.stderr
    if pattern:
        assert_bad_input(done, pattern)
    assert listing(tmp_path) == {"cube.scad": b"cube(1);\n"}


def test_render_refuses_a_mesh_as_input(tmp_path):
    mesh = write_mesh(tmp_path / "box.stl", box().vertices, box().faces)
    assert_bad_input(cli("render", mesh, "-o", tmp_path / "out.obj"), r"render takes a CSG tree")
    assert not (tmp_path / "out.obj").exists()


@pytest.fixture(scope="module")
def example_facts():
    """``info --json`` of every example, run once."""
    facts = {}
    for path in EXAMPLES:
        done = cli("info", path, "--json")
        assert done.returncode == 0, done.stderr
        facts[path.name] = json.loads(done.stdout)
    return facts


def test_the_examples_exist():
    assert {"flange.scad", "bracket.scad", "pulley.scad"} <= {p.name for p in EXAMPLES}


@pytest.mark.parametrize("example", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_volume_agrees_with_monte_carlo(example, example_facts):
    from csgsynth.csg.evaluate import inside
    from csgsynth.csg.treeio import read_tree

    facts = example_facts[example.name]["mesh"]
    lo, hi = np.array(facts["bbox"]["min"]), np.array(facts["bbox"]["max"])
    n = 200_000
    points = np.random.default_rng(2026).uniform(lo, hi, size=(n, 3))
    fraction = inside(read_tree(example), points).mean()
    box_volume = float(np.prod(hi - lo))
    estimate = fraction * box_volume
    sigma = np.sqrt(fraction * (1 - fraction) / n) * box_volume
    # inside() is analytic, the mesh uses polygons: allow 1% for that besides 4 sigma.
    assert abs(facts["volume"] - estimate) < 4 * sigma + 0.01 * estimate


@pytest.mark.openscad
@pytest.mark.skipif(shutil.which("openscad") is None, reason="needs Debian's openscad")
@pytest.mark.parametrize("example", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_render_agrees_with_openscad(tmp_path, example, example_facts):
    oracle = tmp_path / "openscad.stl"
    done = subprocess.run(["openscad", "-o", str(oracle), str(example)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    expected = trimesh.load(oracle, process=True).volume

    out = tmp_path / f"{example.stem}.stl"
    rendered = cli("render", example, "-o", out)
    assert rendered.returncode == 0, rendered.stderr
    assert trimesh.load(out, process=True).volume == pytest.approx(expected, rel=1e-4)
    assert example_facts[example.name]["mesh"]["volume"] == pytest.approx(expected, rel=1e-4)


def test_render_formats_round_trip_through_info(tmp_path):
    scad = tmp_path / "plate.scad"
    scad.write_text("difference() { cube([20, 10, 2]); translate([10, 5, -1]) cylinder(h = 4, r = 3, $fn = 4); }\n")
    # A square hole of circumradius 3 has area 2 * 3^2 = 18.
    expected = 20 * 10 * 2 - 18 * 2
    for ext in ("stl", "obj", "off", "ply"):
        out = tmp_path / f"plate.{ext}"
        assert cli("render", scad, "-o", out).returncode == 0
        done = cli("info", out, "--json")
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout)["mesh"]["volume"] == pytest.approx(expected, rel=1e-9)


def test_a_closed_pipe_is_no_traceback(tmp_path):
    """``csgsynth info part.scad | true``: the reader is gone before csgsynth writes."""
    example = EXAMPLES[0]
    done = subprocess.run(f'"{sys.executable}" -m csgsynth.cli info "{example}" 2>"{tmp_path / "err"}" | true',
                          shell=True, cwd=REPO, timeout=300)
    assert done.returncode == 0  # the pipeline's status is true's
    assert "Traceback" not in (tmp_path / "err").read_text()
