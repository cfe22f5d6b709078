"""Nominal-path files: every kind in TOML and JSON, and one-line errors for bad ones."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hgcli.core import patherror as pe
from hgcli.evaluate.nominal import (
    NominalFileError,
    Waypoint,
    WaypointsFile,
    load_nominal,
    parse_nominal,
    waypoint_block,
    waypoints_header,
)

WAYPOINTS_TOML = """\
format_version = 1
kind = "waypoints"
name = "taught"

[[waypoints]]
name = "wp1"
position = [0.5, 0.0, 0.4]
quaternion = [0.0, 1.0, 0.0, 0.0]
joints = [0.0, 0.5, 0.0, -1.5, 0.0, 1.0, 0.0]
time = 1.25
group = "y"

[[waypoints]]
name = "wp2"
position = [0.5, 0.25, 0.4]
quaternion = [0.0, 1.0, 0.0, 0.0]
joints = [0.1, 0.5, 0.0, -1.5, 0.0, 1.0, 0.0]
time = 6.5
group = "y"
"""


def test_waypoints_toml(tmp_path: Path) -> None:
    f = tmp_path / "wp.toml"
    f.write_text(WAYPOINTS_TOML)
    nom = load_nominal(f)
    assert nom.kind == "waypoints" and nom.name == "taught"
    assert nom.waypoint_names == ("wp1", "wp2")
    assert isinstance(nom.geometry, pe.Polyline)
    np.testing.assert_array_equal(nom.geometry.points, [[0.5, 0.0, 0.4], [0.5, 0.25, 0.4]])
    np.testing.assert_array_equal(nom.geometry.quaternions[0], [0.0, 1.0, 0.0, 0.0])


def test_the_same_schema_in_json(tmp_path: Path) -> None:
    f = tmp_path / "wp.json"
    f.write_text(json.dumps(tomllib.loads(WAYPOINTS_TOML)))
    assert load_nominal(f).waypoint_names == ("wp1", "wp2")


@pytest.mark.parametrize(
    ("text", "kind", "geometry"),
    [
        (
            'format_version = 1\nkind = "line"\npoints = [[0, 0, 0], [0, 0.25, 0]]\n',
            "line",
            pe.Polyline,
        ),
        (
            'format_version = 1\nkind = "polyline"\n'
            "points = [[0, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]]\n",
            "polyline",
            pe.Polyline,
        ),
        (
            'format_version = 1\nkind = "plane"\npoint = [0, 0, 0.4]\nnormal = [0, 0, 2]\n',
            "plane",
            pe.Plane,
        ),
    ],
)
def test_kinds(tmp_path: Path, text: str, kind: str, geometry: type) -> None:
    f = tmp_path / "n.toml"
    f.write_text(text)
    nom = load_nominal(f)
    assert nom.kind == kind and isinstance(nom.geometry, geometry)
    if kind == "plane":
        np.testing.assert_allclose(nom.geometry.normal, [0, 0, 1])  # normalised


def test_a_single_waypoint_is_a_point() -> None:
    text = (
        '{"format_version": 1, "kind": "waypoints", "waypoints": [{"name": "a", '
        '"position": [1, 2, 3], "quaternion": [1, 0, 0, 0]}]}'
    )
    nom = parse_nominal(text, "one.json", "json")
    proj = nom.geometry.project(np.array([[1.0, 2.0, 3.5]]))
    np.testing.assert_allclose(np.linalg.norm(proj.offset, axis=1), [0.5])


BAD = [
    ("not json at all {", "json", "not valid JSON"),
    ("kind = [", "toml", "not valid TOML"),
    ("[1, 2]", "json", "expected a table"),
    ('{"kind": "line"}', "json", "format_version: missing"),
    ('{"format_version": 2, "kind": "line"}', "json", "format_version 2 is newer"),
    ('{"format_version": "1", "kind": "line"}', "json", "format_version: expected a positive"),
    ('{"format_version": 1, "kind": "circle"}', "json", "kind: expected one of line"),
    ('{"format_version": 1, "kind": "line", "points": [[0, 0, 0]]}', "json", "points:"),
    (
        '{"format_version": 1, "kind": "line", "points": [[0, 0, 0], [0, 0, 0]]}',
        "json",
        "points: .*coincide",
    ),
    (
        '{"format_version": 1, "kind": "polyline", "points": [[0, 0], [1, 1, 1]]}',
        "json",
        "points.0:",
    ),
    (
        '{"format_version": 1, "kind": "polyline", "points": [[0, 0, NaN], [1, 1, 1]]}',
        "json",
        "points: .*not finite",
    ),
    (
        '{"format_version": 1, "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 0]}',
        "json",
        "normal: .*zero vector",
    ),
    (
        '{"format_version": 1, "kind": "plane", "point": [0, 0, 0]}',
        "json",
        "normal: Field required",
    ),
    (
        '{"format_version": 1, "kind": "line", "points": [[0, 0, 0], [1, 0, 0]], "colour": 1}',
        "json",
        "colour: unknown field",
    ),
    ('{"format_version": 1, "kind": "waypoints", "waypoints": []}', "json", "waypoints:"),
    (
        '{"format_version": 1, "kind": "waypoints", "waypoints": [{"name": "a", "position": '
        '[0, 0, 0], "quaternion": [0.5, 0, 0, 0]}]}',
        "json",
        "waypoints.0.quaternion: .*not a unit quaternion",
    ),
    (
        '{"format_version": 1, "kind": "waypoints", "waypoints": [{"name": "a", "position": '
        "[0, 0, 0]}]}",
        "json",
        "waypoints.0.quaternion: Field required",
    ),
]


@pytest.mark.parametrize(("text", "fmt", "message"), BAD)
def test_bad_files_give_one_line_naming_the_problem(text: str, fmt: str, message: str) -> None:
    with pytest.raises(NominalFileError, match=message) as info:
        parse_nominal(text, f"n.{fmt}", fmt)  # type: ignore[arg-type]
    assert "\n" not in str(info.value)
    assert str(info.value).startswith(f"n.{fmt}: ")


def test_missing_directory_and_binary_files(tmp_path: Path) -> None:
    with pytest.raises(NominalFileError, match="no such nominal file"):
        load_nominal(tmp_path / "none.toml")
    with pytest.raises(NominalFileError, match="is a directory"):
        load_nominal(tmp_path)
    (tmp_path / "b.toml").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(NominalFileError, match="not a text file"):
        load_nominal(tmp_path / "b.toml")


def test_json_without_suffix_is_recognised(tmp_path: Path) -> None:
    f = tmp_path / "nominal"
    f.write_text('{"format_version": 1, "kind": "line", "points": [[0, 0, 0], [1, 0, 0]]}')
    assert load_nominal(f).kind == "line"


# --- the waypoint writer the teach feature uses ---------------------------------------------

coordinate = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)


@given(
    st.lists(
        st.tuples(
            st.text(min_size=1, max_size=20),
            st.lists(coordinate, min_size=3, max_size=3),
            arrays(np.float64, 4, elements=st.floats(-1, 1)),
            st.lists(coordinate, min_size=7, max_size=7),
            st.floats(0.0, 1e4),
        ),
        min_size=1,
        max_size=5,
    )
)
def test_appended_waypoint_blocks_read_back_exactly(records) -> None:
    text = waypoints_header("taught", {"recording": "runs/x/recording.csv"})
    written = []
    for name, position, q, joints, time in records:
        n = float(np.linalg.norm(q))
        if n < 0.1:
            continue
        wp = Waypoint(
            name=name,
            position=position,
            quaternion=list(q / n),
            joints=joints,
            time=time,
            group="y",
        )
        written.append(wp)
        text += waypoint_block(wp)
        # After every append the file is complete and valid.
        nom = parse_nominal(text, "wp.toml", "toml")
        assert nom.waypoint_names == tuple(w.name for w in written)
    if not written:
        return
    back = WaypointsFile.model_validate(tomllib.loads(text)).waypoints
    assert back == written  # every float bit for bit


def test_a_torn_last_block_is_dropped_with_a_warning(tmp_path: Path) -> None:
    a = Waypoint(name="a", position=[0.5, 0.0, 0.4], quaternion=[1.0, 0.0, 0.0, 0.0])
    b = Waypoint(name="b", position=[0.5, 0.1, 0.4], quaternion=[1.0, 0.0, 0.0, 0.0])
    text = waypoints_header() + waypoint_block(a) + waypoint_block(b)
    f = tmp_path / "wp.toml"
    f.write_text(text[:-30])  # the crash tore the last write
    with pytest.warns(UserWarning, match="truncated waypoint file, last waypoint dropped"):
        assert load_nominal(f).waypoint_names == ("a",)


def test_a_corrupt_waypoint_file_is_one_line(tmp_path: Path) -> None:
    a = Waypoint(name="a", position=[0.5, 0.0, 0.4], quaternion=[1.0, 0.0, 0.0, 0.0])
    text = waypoints_header() + waypoint_block(a) + waypoint_block(a)
    f = tmp_path / "wp.toml"
    f.write_text(text.replace("position = [0.5, 0.0, 0.4]", "position = [0.5, 0.0,, 0.4]", 1))
    with pytest.raises(NominalFileError, match="not valid TOML") as info:
        load_nominal(f)
    assert "\n" not in str(info.value)
    lines = text.splitlines(keepends=True)
    f.write_text("".join(lines[:-1]))  # ends cleanly but the last block lacks its quaternion
    with pytest.raises(NominalFileError, match="waypoints.1.quaternion: Field required"):
        load_nominal(f)
