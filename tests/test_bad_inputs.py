"""The reliability issue's bad-input matrix, end to end through the real CLI.

Every bad input is run as ``python -m csgsynth.cli COMMAND ...`` in a subprocess and
must give exit code 2, exactly one ``csgsynth: error:`` line naming the problem (other
stderr lines may only be ``csgsynth:`` notes), no traceback, and no file left in the
(fresh, otherwise empty) output directory. Each mesh input runs through ``info`` and
one of detect / synthesize (in turn); each tree input (SCAD, JSON) through ``info``,
``render`` and one of convert / detect / synthesize / bsh / minimize (in turn), so that
every command meets several cases within the CPU budget. The output-path cases
(missing directory, existing output without ``--force``) run through every
output-writing command.

Inputs that legitimately succeed are checked on their success path instead: inverted
normals are repaired (exit 0, a note on stderr, volume +1), coordinates of 1e9 work
(volume 1e27 for a cube of side 1e9; a unit cube translated to 1e9 keeps volume 1).
The 2-million-face mesh runs under a 3 GB address-space cap and must finish (exit 0
with the right volume, or exit 2 with a message), never be killed.
"""

from __future__ import annotations

import json
import os
import re
import resource
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
CUBE_F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                   [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])


# ------------------------------------------------------------------ file builders


def off_text(vertices, faces) -> str:
    head = f"OFF\n{len(vertices)} {len(faces)} 0\n"
    body = "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in np.asarray(vertices, float).tolist())
    return head + body + "".join(f"3 {a} {b} {c}\n" for a, b, c in np.asarray(faces).tolist())


def binary_stl(vertices, faces) -> bytes:
    faces = np.asarray(faces)
    records = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    records["v"] = np.asarray(vertices, float)[faces]
    return b"\0" * 80 + struct.pack("<I", len(faces)) + records.tobytes()


def torus_mesh(nu: int, nv: int, major: float = 3.0, minor: float = 1.0):
    """A closed grid torus of ``2 nu nv`` triangles, outward wound."""
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = major + minor * np.cos(vv)
    points = np.stack([ring * np.cos(uu), ring * np.sin(uu), minor * np.sin(vv)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a, b = i * nv + j, ((i + 1) % nu) * nv + j
    c, d = ((i + 1) % nu) * nv + (j + 1) % nv, i * nv + (j + 1) % nv
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return points, faces


def tree_json(**overrides) -> str:
    """A valid one-box csgsynth tree document, with top-level fields overridden."""
    doc = {
        "kind": "csgsynth.tree",
        "version": 1,
        "nodes": [{"kind": "leaf", "primitive": {"kind": "box", "center": [0, 0, 0],
                                                  "axes": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}}],
        "root": 0,
    }
    doc.update(overrides)
    return json.dumps(doc)


SYNTAX_SCAD = "cube(1);\ntranslate([1, 2) sphere(1);\n"


def _syntax_position() -> str:
    """``line:column`` of the stray ``)`` in SYNTAX_SCAD, computed from the text."""
    lines = SYNTAX_SCAD.splitlines()
    return f"2:{lines[1].index(')') + 1}"


def _mesh_cases():
    v, f = CUBE_V, CUBE_F
    nan_v, inf_v = v.copy(), v.copy()
    nan_v[3, 1] = np.nan
    inf_v[5, 2] = -np.inf
    # Two unit cubes sharing the edge x = y = 1: after merging coincident vertices the
    # edge has four faces.
    two = np.vstack([v, v + [1, 1, 0]])
    cube_off = off_text(v, f)
    cube_stl = binary_stl(v, f)
    # A flat tetrahedron: closed, edge-manifold, all four corners in z = 0.
    flat_v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.25, 0.25, 0]]
    flat_f = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]]
    return {
        # name: (file name, content, regex the error line must match)
        "empty-off": ("empty.off", b"", r"empty"),
        "empty-stl": ("empty.stl", b"", r"empty"),
        "garbage-stl": ("garbage.stl", np.random.default_rng(1).bytes(1000), r"STL"),
        "garbage-off": ("garbage.off", np.random.default_rng(2).bytes(1000), r"OFF"),
        "garbage-ply": ("garbage.ply", np.random.default_rng(3).bytes(1000), r"PLY"),
        "truncated-off": ("truncated.off", cube_off[: len(cube_off) * 2 // 3].encode(), r"truncated"),
        "truncated-stl": ("truncated.stl", cube_stl[:-100], r"truncated"),
        "nan-vertex": ("nan.off", off_text(nan_v, f).encode(), r"vertex 3 .*not finite"),
        "inf-vertex": ("inf.off", off_text(inf_v, f).encode(), r"vertex 5 .*not finite"),
        # Removing the two triangles of the face x = 0 leaves its 4 edges open.
        "open-mesh": ("open.off", off_text(v, f[:-2]).encode(), r"open.*\b4\b.*edge"),
        "non-manifold": ("nonmanifold.off", off_text(two, np.vstack([f, f + 8])).encode(), r"\b1\b non-manifold edge"),
        "zero-volume": ("flat.off", off_text(flat_v, flat_f).encode(), r"zero volume"),
    }


def _tree_cases():
    return {
        "empty-scad": ("empty.scad", b"", r"empty|no geometry"),
        "empty-json": ("empty.json", b"", r"empty|JSON"),
        "binary-scad": ("garbage.scad", b"\xff\xfe\x00" + np.random.default_rng(4).bytes(500), r"utf-8|UTF-8|binary"),
        "syntax-error": ("syntax.scad", SYNTAX_SCAD.encode(), rf"syntax\.scad:{_syntax_position()}:"),
        "unknown-module": ("unknown.scad", b"cube(1);\nfoo(3);\n", r":2:1: unknown module 'foo'"),
        "module-recursion": ("recursion.scad", b"module r(n) { r(n + 1); }\nr(0);\n", r"recursion"),
        "function-recursion": ("recfun.scad", b"function f(n) = f(n + 1);\ncube(f(1));\n", r"recursion"),
        "hull": ("hull.scad", b"hull() { cube(1); sphere(1); }\n", r":1:1: unsupported construct 'hull'"),
        "minkowski": ("minkowski.scad", b"cube(1);\nminkowski() { cube(1); sphere(1); }\n", r":2:1: unsupported construct 'minkowski'"),
        "import": ("import.scad", b'import("part.stl");\n', r"unsupported construct 'import'"),
        "text": ("text.scad", b'text("hi");\n', r"unsupported construct 'text'"),
        "polyhedron": ("polyhedron.scad",
                       b"polyhedron(points = [[0,0,0],[1,0,0],[0,1,0],[0,0,1]], faces = [[0,1,2],[0,3,1],[0,2,3],[1,3,2]]);\n",
                       r"unsupported construct 'polyhedron'"),
        "json-wrong-kind": ("kind.json", tree_json(kind="csgsynth.banana").encode(), r"kind.*csgsynth\.banana"),
        "json-wrong-version": ("version.json", tree_json(version=99).encode(), r"version 99"),
        "json-not-json": ("notjson.json", b'{"kind": "csgsynth.tree", ', r"JSON"),
    }


MESH_CASES = _mesh_cases()
TREE_CASES = _tree_cases()

# Output-writing commands: argv after the input, given an output directory.
WRITERS = {
    "render": lambda out: ["-o", str(out / "out.stl")],
    "convert": lambda out: [str(out / "out.json")],
    "detect": lambda out: ["-o", str(out / "problem.json"), "--quiet"],
    "synthesize": lambda out: ["-o", str(out / "out.scad"), "--timeout", "20", "--volume-samples", "0"],
    "bsh": lambda out: ["-o", str(out / "out.bsh.json"), "--resolution", "8"],
    "minimize": lambda out: ["-o", str(out / "out.scad"), "--samples", "500"],
    "inflate": lambda out: ["-o", str(out / "out.scad"), "--iterations", "1"],
    "bsh-extract": lambda out: ["-o", str(out / "out.scad")],
}
MESH_WRITERS = ("detect", "synthesize")
TREE_WRITERS = ("render", "convert", "detect", "synthesize", "bsh", "minimize")


# ------------------------------------------------------------------ running

# Lines allowed on stderr besides the one error: notes and synthesize's progress.
NOTE = re.compile(r"csgsynth: note: |\[\s*[0-9.]+s\] \w+: ")


def run_cli(args, *, timeout: float = 120, preexec_fn=None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONWARNINGS="default")
    return subprocess.run(
        [sys.executable, "-m", "csgsynth.cli", *map(str, args)],
        capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=env, preexec_fn=preexec_fn,
    )


def assert_refused(proc: subprocess.CompletedProcess, pattern: str, outdir: Path | None = None) -> str:
    """Exit 2, one error line matching ``pattern``, only notes besides it, no output."""
    detail = f"exit {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    assert "Traceback" not in proc.stderr, detail
    assert proc.returncode == 2, detail
    lines = proc.stderr.splitlines()
    errors = [line for line in lines if line.startswith("csgsynth: error:")]
    assert len(errors) == 1, detail
    others = [line for line in lines if line not in errors and not NOTE.match(line)]
    assert others == [], detail
    assert re.search(pattern, errors[0]), f"{errors[0]!r} does not match {pattern!r}"
    if outdir is not None:
        assert sorted(os.listdir(outdir)) == [], f"left behind: {os.listdir(outdir)}"
    return errors[0]


def _write(tmp_path: Path, name: str, content: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(content)
    return path


# ------------------------------------------------------------------ the matrix


def _matrix(cases: dict, always: tuple[str, ...], rotating: tuple[str, ...]) -> list[tuple[str, str]]:
    """``(case, command)`` pairs: every case through ``always``, plus one command of
    ``rotating`` per case in turn (so every command meets several cases; the CPU
    budget does not allow the full product)."""
    pairs = []
    for i, case in enumerate(sorted(cases)):
        pairs += [(case, command) for command in always]
        pairs.append((case, rotating[i % len(rotating)]))
    return pairs


# Pairs outside the rotation that once failed (kept so that a fix is noticed).
GARBAGE_PLY_DETECT = pytest.param("garbage-ply", "detect")


@pytest.mark.parametrize("case, command", _matrix(MESH_CASES, ("info",), MESH_WRITERS) + [GARBAGE_PLY_DETECT])
def test_bad_mesh_is_refused(tmp_path, case, command):
    name, content, pattern = MESH_CASES[case]
    model = _write(tmp_path, name, content)
    outdir = tmp_path / "out"
    outdir.mkdir()
    extra = WRITERS[command](outdir) if command != "info" else []
    error = assert_refused(run_cli([command, model, *extra]), pattern, outdir)
    assert name in error  # the message names the file


@pytest.mark.parametrize("case, command", _matrix(TREE_CASES, ("info", "render"), TREE_WRITERS[1:]))
def test_bad_tree_is_refused(tmp_path, case, command):
    name, content, pattern = TREE_CASES[case]
    model = _write(tmp_path, name, content)
    outdir = tmp_path / "out"
    outdir.mkdir()
    extra = WRITERS[command](outdir) if command != "info" else []
    assert_refused(run_cli([command, model, *extra]), pattern, outdir)


# ------------------------------------------------------------------ legitimate successes


def _info_json(path: Path) -> tuple[dict, str]:
    proc = run_cli(["info", "--json", path])
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    return json.loads(proc.stdout), proc.stderr


def test_inverted_normals_are_repaired_with_a_note(tmp_path):
    # Succeeds: the winding is flipped outward and a note says so; volume is +1.
    model = _write(tmp_path, "inverted.off", off_text(CUBE_V, CUBE_F[:, ::-1]).encode())
    facts, stderr = _info_json(model)
    assert re.search(r"csgsynth: note: .*inverted\.off.*(inward|flipped)", stderr), stderr
    assert facts["mesh"]["volume"] == pytest.approx(1.0, rel=1e-12)
    assert facts["mesh"]["closed"] is True


def test_inverted_normals_detect_writes_the_same_problem_as_outward(tmp_path):
    # Succeeds: detect on the inverted cube gives the problem of the outward cube.
    good = _write(tmp_path, "cube.off", off_text(CUBE_V, CUBE_F).encode())
    bad = _write(tmp_path, "inverted.off", off_text(CUBE_V, CUBE_F[:, ::-1]).encode())
    problems = []
    for model in (good, bad):
        out = tmp_path / f"{model.stem}.json"
        proc = run_cli(["detect", model, "-o", out, "--quiet"])
        assert proc.returncode == 0, proc.stderr
        problems.append(json.loads(out.read_text()))
    for doc in problems:
        doc.get("meta", {}).pop("source", None)
        doc.get("meta", {}).pop("timings", None)
    assert problems[0]["surfaces"] == problems[1]["surfaces"]
    assert problems[0]["labels"] == problems[1]["labels"]


@pytest.mark.parametrize("scale, shift, volume", [(1e9, 0.0, 1e27), (1.0, 1e9, 1.0)])
def test_coordinates_of_1e9_work(tmp_path, scale, shift, volume):
    # Succeeds: a cube of side 1e9, and a unit cube at 1e9 (float64 still resolves it).
    model = _write(tmp_path, "big.off", off_text(CUBE_V * scale + shift, CUBE_F).encode())
    facts, _ = _info_json(model)
    assert facts["mesh"]["volume"] == pytest.approx(volume, rel=1e-9)
    assert facts["mesh"]["bbox"]["min"] == pytest.approx([shift] * 3)
    assert facts["mesh"]["bbox"]["size"] == pytest.approx([scale] * 3)


def test_coordinates_of_1e9_detect(tmp_path):
    # Succeeds: detect finds the six planes of the big cube, and one box candidate.
    model = _write(tmp_path, "big.off", off_text(CUBE_V * 1e9, CUBE_F).encode())
    out = tmp_path / "problem.json"
    proc = run_cli(["detect", model, "-o", out, "--quiet"])
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    from csgsynth.problem import Problem

    problem = Problem.load(out)
    planes = [s for s in problem.surfaces if type(s).__name__ == "Plane"]
    assert len(planes) == 6
    offsets = sorted(abs(float(p.offset)) for p in planes)
    assert offsets[:3] == pytest.approx([0, 0, 0], abs=1e-3 * 1e9)
    assert offsets[3:] == pytest.approx([1e9] * 3, rel=1e-6)


MEMORY_CAP = 3 << 30  # bytes of address space for the 2-million-face runs


@pytest.fixture(scope="module")
def torus_2m(tmp_path_factory) -> Path:
    """A closed binary-STL torus (R = 3, r = 1) of exactly 2,000,000 triangles."""
    points, faces = torus_mesh(1000, 1000)
    assert len(faces) == 2_000_000
    return _write(tmp_path_factory.mktemp("big"), "torus.stl", binary_stl(points, faces))


def _capped():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def _check_finished(proc: subprocess.CompletedProcess) -> bool:
    """Exit 0 (True) or a clean refusal with exit 2 (False); anything else fails."""
    tail = proc.stderr[-2000:]
    assert proc.returncode in (0, 2), f"exit {proc.returncode} (killed or failed)\n{tail}"
    assert "Traceback" not in proc.stderr, tail
    if proc.returncode == 2:
        assert_refused(proc, r"faces|memory")
    return proc.returncode == 0


@pytest.mark.slow
def test_two_million_faces_info_within_memory_budget(torus_2m):
    # Works: the volume is the torus's 2 pi^2 R r^2 up to the 1000 x 1000 grid's
    # inscribed-polygon error (about 2e-5 relative); or a clean refusal.
    proc = run_cli(["info", "--json", torus_2m], timeout=600, preexec_fn=_capped)
    if _check_finished(proc):
        facts = json.loads(proc.stdout)
        assert facts["mesh"]["faces"] == 2_000_000
        assert facts["mesh"]["volume"] == pytest.approx(2 * np.pi**2 * 3.0 * 1.0**2, rel=1e-4)


@pytest.mark.slow
def test_two_million_faces_detect_within_memory_budget(torus_2m, tmp_path):
    out = tmp_path / "problem.json"
    proc = run_cli(["detect", torus_2m, "-o", out, "--quiet"], timeout=900, preexec_fn=_capped)
    if _check_finished(proc):
        assert json.loads(out.read_text())["kind"] == "csgsynth.problem"
    else:
        assert not out.exists()


# ------------------------------------------------------------------ output paths


@pytest.fixture(scope="module")
def valid_inputs(tmp_path_factory) -> dict[str, Path]:
    """A valid tree (for every writer) and the BSH made from it (for bsh-extract)."""
    folder = tmp_path_factory.mktemp("valid")
    tree = _write(folder, "cube.scad", b"cube(2, center = true);\n")
    bsh = folder / "cube.bsh.json"
    proc = run_cli(["bsh", tree, "-o", bsh, "--resolution", "8"])
    assert proc.returncode == 0, proc.stderr
    return {"tree": tree, "bsh": bsh}


def _valid_input(valid_inputs, command: str) -> Path:
    return valid_inputs["bsh" if command == "bsh-extract" else "tree"]


def _output_of(argv: list[str]) -> Path:
    return Path(argv[argv.index("-o") + 1] if "-o" in argv else argv[0])


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_output_directory_missing(tmp_path, valid_inputs, command):
    model = _valid_input(valid_inputs, command)
    missing = tmp_path / "no" / "such"
    argv = WRITERS[command](missing)
    assert_refused(run_cli([command, model, *argv]), r"director|no such|does not exist")
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_existing_output_needs_force(tmp_path, valid_inputs, command):
    model = _valid_input(valid_inputs, command)
    outdir = tmp_path / "out"
    outdir.mkdir()
    argv = WRITERS[command](outdir)
    target = _output_of(argv)
    target.write_bytes(b"precious\n")
    assert_refused(run_cli([command, model, *argv]), r"exists.*--force|--force")
    assert target.read_bytes() == b"precious\n"
    assert sorted(os.listdir(outdir)) == [target.name]
