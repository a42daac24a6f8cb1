"""BSH JSON: round trip and clear errors on bad input."""

import json

import numpy as np
import pytest

from csgsynth.bsh.format import KIND, VERSION, Bsh, Sample
from csgsynth.csg.surfaces import Cylinder, Plane, Sphere
from csgsynth.errors import InputError

BOX = [[-2.0, -2.0, -2.0], [2.0, 2.0, 2.0]]


def _bsh():
    return Bsh(
        [Sphere((0, 0, 0), 1.0), Plane((0, 0, 1), 0.5), Cylinder((0, 0, 0), (0, 0, 1), 0.3)],
        [Sample((1, 0, 0), 0, 1), Sample((0.1, 0.2, 0.5), 1, 1), Sample((0.3, 0, 0), 2, -1)],
        bbox=BOX,
        resolution=32,
    )


def test_json_round_trip_is_identity():
    bsh = _bsh()
    again = Bsh.from_json(json.loads(bsh.dumps()))
    assert again.dumps() == bsh.dumps()
    assert again.halfspaces == bsh.halfspaces and again.samples == bsh.samples
    data = bsh.to_json()
    assert data["kind"] == KIND and data["version"] == VERSION


def test_knots_survive_the_round_trip_and_fix_the_grid():
    from csgsynth.bsh.solid import sampled_graph

    # One knot that no halfspace of the file has: a reader must still put an edge there.
    bsh = Bsh(_bsh().halfspaces, _bsh().samples, bbox=BOX, resolution=32, knots=((0.123,), (), (0.5, -0.7)))
    again = Bsh.from_json(json.loads(bsh.dumps()))
    assert again.knots == ((0.123,), (), (0.5, -0.7))
    grid = sampled_graph(again).graph.arrangement.grid
    assert np.any(np.isclose(grid.edges[0], 0.123, rtol=0, atol=1e-12))
    assert np.any(np.isclose(grid.edges[2], -0.7, rtol=0, atol=1e-12))
    # without knots, the file's own axis-aligned plane (z = 0.5) is one
    plain = sampled_graph(_bsh()).graph.arrangement.grid
    assert np.any(np.isclose(plain.edges[2], 0.5, rtol=0, atol=1e-12))
    assert not np.any(np.isclose(plain.edges[0], 0.123, rtol=0, atol=1e-6))


def test_save_refuses_to_overwrite(tmp_path):
    path = tmp_path / "s.bsh.json"
    _bsh().save(path)
    with pytest.raises(InputError, match="exists"):
        _bsh().save(path)
    assert Bsh.load(path).dumps() == _bsh().dumps()


def test_sample_off_its_boundary_is_rejected():
    with pytest.raises(InputError, match="off the boundary of halfspace 0"):
        Bsh([Sphere((0, 0, 0), 1.0)], [Sample((0.9, 0, 0), 0, 1)], bbox=BOX)


def test_orientation_conflict_is_rejected():
    with pytest.raises(InputError, match="orientation conflict on halfspace 0"):
        Bsh([Sphere((0, 0, 0), 1.0)], [Sample((1, 0, 0), 0, 1), Sample((-1, 0, 0), 0, -1)], bbox=BOX)


def test_unknown_halfspace_kind_is_rejected():
    data = _bsh().to_json()
    data["halfspaces"][1] = {"kind": "paraboloid", "params": {}}
    with pytest.raises(InputError, match="halfspace 1: unknown surface kind 'paraboloid'"):
        Bsh.from_json(data)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.update(kind="csgsynth.tree"), "not a BSH file"),
        (lambda d: d.update(version=2), "unsupported BSH version 2"),
        (lambda d: d["samples"][0].update(halfspace=7), "names halfspace 7"),
        (lambda d: d["samples"][0].update(orientation=0), "orientation must be \\+1 or -1"),
        (lambda d: d["samples"][0].update(point=[9, 0, 0]), "outside the domain box"),
        (lambda d: d["samples"][0].pop("point"), "must have 'point'"),
        (lambda d: d["halfspaces"][0]["params"].update(radius=-1), "halfspace 0: sphere radius"),
        (lambda d: d["domain"].update(bbox=[[0, 0, 0], [0, 1, 1]]), "min < max"),
        (lambda d: d["domain"].update(knots=[[0.1], [0.2]]), "knots must be three lists"),
        (lambda d: d["domain"].update(knots=[[0.1], ["a"], []]), "knots must be three lists"),
        (lambda d: d["domain"].update(knots=[[float("nan")], [], []]), "finite"),
    ],
)
def test_bad_fields_name_the_problem(edit, message):
    data = _bsh().to_json()
    edit(data)
    with pytest.raises(InputError, match=message):
        Bsh.from_json(data)


def test_2d_samples_must_lie_in_the_plane():
    with pytest.raises(InputError, match="z = 0"):
        Bsh([Plane((1, 0, 0), 1)], [Sample((1, 0, 0.5), 0, 1)], bbox=[[-2, -2, 0], [2, 2, 0]], dims=2)


def test_invalid_json_file_reports_position(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"kind": ')
    with pytest.raises(InputError, match="not valid JSON"):
        Bsh.load(path)
