"""Fuzz suites (``make fuzz``: 10,000 examples each; the ``ci`` profile: a few dozen).

- SCAD parser on random token streams, random bytes and deep nesting: only
  :class:`~csgsynth.errors.InputError` (and its subclasses) may escape.
- Random valid SCAD programs: parse -> write -> parse keeps every sample's label; and
  random trees (halfspaces, solids, complements) written and read back keep labels.
- Simplification: labels at the given samples never change, ``node_count`` never
  grows, and without samples the simplified tree is equivalent on fresh points.
- SAT and SMT encodings on small random labelled problems: a decoded program
  classifies every constrained sample correctly, and the minimal template size is
  satisfiable.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from csgsynth.csg.evaluate import inside, node_count
from csgsynth.csg.scad import parse_scad, write_scad
from csgsynth.csg.solids import Solid
from csgsynth.csg.surfaces import Plane
from csgsynth.csg.tree import Difference, Intersection, Leaf, Union, walk
from csgsynth.encodings import sat, smt
from csgsynth.encodings.template import Template, program_tree, program_values
from csgsynth.errors import InputError
from csgsynth.synth.simplify import simplify
from strategies import WORLD, trees

pytestmark = [pytest.mark.fuzz, pytest.mark.filterwarnings("ignore::hypothesis.errors.HypothesisWarning")]


def _points(seed: int, n: int = 400, box=WORLD) -> np.ndarray:
    return np.random.default_rng(seed).uniform(box[0], box[1], (n, 3))


# ------------------------------------------------------------------ parser: bad input

WORDS = [
    "cube", "sphere", "cylinder", "translate", "rotate", "scale", "mirror", "multmatrix",
    "union", "difference", "intersection", "module", "function", "if", "else", "for",
    "let", "each", "echo", "assert", "children", "x", "y", "n", "r", "h", "d", "center",
    "size", "true", "false", "undef", "$fn", "$fa", "$fs", "$children", "PI", "len",
    "concat", "sin", "cos", "hull", "minkowski", "import", "text", "polyhedron",
    "include", "use", "<a.scad>", "circle", "square", "linear_extrude",
]
PUNCT = list("()[]{};,=+-*/%!?:<>.#^&|") + ["<=", ">=", "==", "!=", "&&", "||", "//", "/*", "*/", "\n", '"']
NUMBERS = st.one_of(
    st.integers(-5, 20).map(str),
    st.floats(allow_nan=False, allow_infinity=True).map(repr),
    st.sampled_from(["1e308", "1e-308", "0x10", "1.", ".5", "1e", "-0", "nan", "inf", "9" * 400]),
)
STRINGS = st.text(max_size=8).map(lambda s: '"' + s.replace('"', '\\"') + '"')
TOKENS = st.one_of(st.sampled_from(WORDS), st.sampled_from(PUNCT), NUMBERS, STRINGS)


def _parses_or_input_error(text: str) -> None:
    try:
        tree = parse_scad(text)
    except InputError:
        return
    inside(tree, _points(0, 20))  # whatever parsed must also evaluate


@given(st.lists(TOKENS, max_size=60), st.sampled_from([" ", "", "\n"]))
def test_parser_random_token_streams(tokens, sep):
    _parses_or_input_error(sep.join(tokens))


@given(st.text(max_size=200))
def test_parser_random_text(text):
    _parses_or_input_error(text)


@given(st.integers(1, 3000), st.sampled_from(["(", "[", "{", "translate([1,0,0]) ", "union() {", "-", "!", "x = "]))
def test_parser_deep_nesting(depth, opener):
    _parses_or_input_error(opener * depth + "cube(1);")


# ------------------------------------------------------------------ parser: valid programs

SIZES = st.floats(0.2, 3.0, allow_nan=False).map(lambda x: round(x, 3))
COORDS = st.floats(-4.0, 4.0, allow_nan=False).map(lambda x: round(x, 3))
ANGLES = st.floats(-180, 180, allow_nan=False).map(lambda x: round(x, 2))


def _vec(values) -> str:
    return "[" + ", ".join(repr(v) for v in values) + "]"


_primitive_sources = st.one_of(
    st.builds(lambda s, c: f"cube({_vec(s)}, center = {str(c).lower()});", st.tuples(SIZES, SIZES, SIZES), st.booleans()),
    st.builds(lambda r, fn: f"sphere(r = {r!r}, $fn = {fn});", SIZES, st.integers(3, 24)),
    st.builds(
        lambda h, r1, r2, c, fn: f"cylinder(h = {h!r}, r1 = {r1!r}, r2 = {r2!r}, center = {str(c).lower()}, $fn = {fn});",
        SIZES, SIZES, st.one_of(st.just(0.0), SIZES), st.booleans(), st.integers(3, 24),
    ),
)

_transforms = st.one_of(
    st.builds(lambda v: f"translate({_vec(v)})", st.tuples(COORDS, COORDS, COORDS)),
    st.builds(lambda v: f"rotate({_vec(v)})", st.tuples(ANGLES, ANGLES, ANGLES)),
    st.builds(lambda a, v: f"rotate(a = {a!r}, v = {_vec(v)})", ANGLES, st.sampled_from([(0, 0, 1), (1, 1, 0), (1, 2, 3)])),
    # Uniform (possibly mirroring) only: a non-uniform scale of a round primitive is
    # outside the supported subset.
    st.builds(lambda k, signs: f"scale({_vec([k * sign for sign in signs])})", SIZES,
              st.sampled_from([(1, 1, 1), (-1, 1, 1), (1, -1, -1)])),
    st.builds(lambda v: f"mirror({_vec(v)})", st.sampled_from([(1, 0, 0), (0, 1, 0), (1, 1, 0)])),
)


def _compose(children):
    return st.one_of(
        st.builds(lambda t, c: f"{t} {c}", _transforms, children),
        st.builds(
            lambda op, cs: f"{op}() {{ {' '.join(cs)} }}",
            st.sampled_from(["union", "difference", "intersection"]),
            st.lists(children, min_size=1, max_size=3),
        ),
    )


PROGRAMS = st.recursive(_primitive_sources, _compose, max_leaves=8)


@given(PROGRAMS, st.integers(0, 2**32 - 1))
def test_valid_program_parse_write_parse_keeps_labels(source, seed):
    tree = parse_scad(source)
    again = parse_scad(write_scad(tree))
    points = _points(seed)
    assert np.array_equal(inside(tree, points), inside(again, points)), source


@given(trees(max_leaves=6), st.integers(0, 2**32 - 1))
def test_random_tree_write_parse_keeps_labels(tree, seed):
    try:
        source = write_scad(tree, bound=WORLD)
    except InputError:
        return  # e.g. a tree deeper than SCAD output allows: refused cleanly
    again = parse_scad(source)
    points = _points(seed)
    assert np.array_equal(inside(tree, points), inside(again, points)), source


# ------------------------------------------------------------------ simplification


def _solids_of(tree) -> list[Solid]:
    return [n.primitive for n in walk(tree) if isinstance(n, Leaf) and isinstance(n.primitive, Solid)]


@given(trees(max_leaves=8), st.integers(0, 2**32 - 1))
def test_simplify_keeps_sample_labels(tree, seed):
    points = _points(seed)
    labels = inside(tree, points)
    simple = simplify(tree, points, labels, solids=_solids_of(tree))
    assert np.array_equal(inside(simple, points), labels)
    assert node_count(simple) <= node_count(tree)


@given(trees(max_leaves=8), st.integers(0, 2**32 - 1))
def test_simplify_without_samples_is_equivalent(tree, seed):
    simple = simplify(tree, merge_tol=0.0)
    fresh = _points(seed)
    assert np.array_equal(inside(simple, fresh), inside(tree, fresh))
    assert node_count(simple) <= node_count(tree)


# ------------------------------------------------------------------ encodings

OPS = (Union, Intersection, Difference)


@st.composite
def labelled_problems(draw, max_leaves: int = 4):
    """Random planes, a random tree over their halfspaces, samples labelled by it."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n_planes = draw(st.integers(1, 4))
    planes = [Plane(tuple(rng.normal(size=3)), float(rng.normal() * 0.3)) for _ in range(n_planes)]
    nodes = [Leaf(p) for p in planes] + [Leaf(p.flipped()) for p in planes]
    picks = draw(st.lists(st.integers(0, len(nodes) - 1), min_size=2, max_size=max_leaves))
    parts = [nodes[i] for i in picks]
    while len(parts) > 1:
        a = parts.pop(draw(st.integers(0, len(parts) - 1)))
        b = parts.pop(draw(st.integers(0, len(parts) - 1)))
        parts.append(OPS[draw(st.integers(0, 2))](a, b))
    points = rng.uniform(-1, 1, (draw(st.integers(5, 40)), 3))
    values = np.stack([inside(n, points) for n in nodes], axis=1)
    labels = inside(parts[0], points)
    return tuple(nodes), points, values, labels, len(picks)


def _session(backend: str, template: Template, seed: int):
    return sat.SatSession(template) if backend == "sat" else smt.SmtSession(template, seed=seed)


def _check_encoding(backend: str, problem) -> None:
    nodes, points, values, labels, generator_leaves = problem
    assume(labels.any() and not labels.all())
    # A function equal to one literal on the samples may need no 2-leaf tree.
    single = any(np.array_equal(values[:, j], labels) for j in range(values.shape[1]))
    found = False
    for leaves in range(2, generator_leaves + 1):
        session = _session(backend, Template(values.shape[1], leaves), seed=leaves)
        try:
            for p in range(len(labels)):
                session.add_sample(p, values[p], bool(labels[p]))
            result = session.solve(60)
            assert result is not None, "a tiny problem timed out"
            if result:
                program = session.program()
                assert np.array_equal(program_values(values, program), labels)
                tree = program_tree(nodes, program)
                assert np.array_equal(inside(tree, points), labels)
                assert node_count(tree) == 2 * leaves - 1
                found = True
                break
        finally:
            session.close()
    # The generator tree has generator_leaves leaves, so some template up to its size
    # (the minimal one, which the symmetry cuts keep) is satisfiable.
    assert found or single


@given(labelled_problems())
def test_sat_decoded_trees_satisfy_the_samples(problem):
    _check_encoding("sat", problem)


@given(labelled_problems(max_leaves=3))
def test_smt_decoded_trees_satisfy_the_samples(problem):
    _check_encoding("smt", problem)
