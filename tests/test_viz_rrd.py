"""A guided run streamed to a .rrd, read back with rerun.chunk.RrdReader: the entities exist and
the logged wrench and positions equal the recording's; the replay of the recording too."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from viz_rrd import check_matches_recording, column, entities, static_value

from hgcli import session
from hgcli.cli import common
from hgcli.guiding import GuideRequest, run_guide
from hgcli.kinematics import Kinematics
from hgcli.recording import read_recording
from hgcli.viz import replay, scene
from hgcli.viz.options import RerunMode, RerunOptions
from hgcli.viz.sink import open_sink

DURATION = 0.5  # [s] of robot time: some 500 ticks


def _run(out: Path, where: str, tool) -> tuple[Path, dict]:
    sink = open_sink(RerunOptions(RerunMode.SAVE), out, tool, "test", where=where,
                     batch_ticks=64)
    assert sink is not None
    req = GuideRequest(robot="sim", wrench="ft", tool=tool,
                       guide=session.load_guide_config(common.default_guide_config("ft")),
                       out=out, scenario=common.default_scenario("sim", None),
                       duration=DURATION, extra_sinks=[sink])
    summary = run_guide(req)
    assert summary["ok"], summary["reason"]
    return out / "rerun.rrd", sink.summary()


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    tool = session.load_tool("default")
    out = tmp_path_factory.mktemp("live")
    rrd, summary = _run(out, "inline", tool)
    return rrd, out / "recording.csv", summary


EXPECTED = [
    scene.WORLD, scene.TCP, scene.SENSOR, scene.TOOL_COM, scene.WRENCH_MEASURED_ARROWS,
    scene.WRENCH_HAND_ARROWS, scene.TWIST_ARROWS, scene.TRACE, scene.NOMINAL,
    scene.WRENCH_MEASURED, scene.WRENCH_HAND, scene.GROUP, scene.SELECTION, scene.TWIST,
    scene.JOINTS_RANGE, scene.JOINTS_POSITION, scene.TIMING, scene.DISPLACEMENT,
    *[scene.body_path(f"link{i}") for i in range(8)], scene.body_path("tool"),
]


def test_the_entities_exist_and_the_model_is_static(live: tuple[Path, Path, dict]) -> None:
    rrd, csv, summary = live
    found = entities(rrd)
    missing = [e for e in EXPECTED if e not in found]
    assert not missing
    for geometry in ("link1/capsules", "link2/cylinders", "tool/cylinders"):
        assert found[f"{scene.ROBOT}/{geometry}"] is True
    assert summary["file"] == str(rrd) and not summary["warnings"]
    assert summary["rows"] == len(read_recording(csv)) > 400


def test_logged_wrench_and_positions_equal_the_recording(live: tuple[Path, Path, dict]) -> None:
    rrd, csv, _ = live
    check_matches_recording(rrd, read_recording(csv))


def test_body_poses_follow_the_joints(live: tuple[Path, Path, dict]) -> None:
    rrd, csv, _ = live
    rec = read_recording(csv)
    ticks, translations = column(rrd, scene.body_path("link7"), "Transform3D:translation")
    assert 10 <= len(ticks) <= 40  # decimated to 50 Hz over 0.5 s
    kin = Kinematics()
    q = rec.block("q_meas_", [str(i) for i in range(1, 8)])
    for tick, row in zip(ticks, translations, strict=True):
        T = kin.frame_placements(q[tick], ["link7"])[0]
        np.testing.assert_allclose(row[0], T[:3, 3], atol=1e-6)


def test_tool_centre_of_mass_is_where_the_config_says(live: tuple[Path, Path, dict]) -> None:
    rrd, _, _ = live
    com = static_value(rrd, scene.TOOL_COM, "Points3D:positions")
    tool = session.load_tool("default")
    np.testing.assert_allclose(com[0], np.asarray(tool.com), atol=1e-7)


def test_motion_group_is_named(live: tuple[Path, Path, dict]) -> None:
    rrd, csv, _ = live
    rec = read_recording(csv)
    _, states = column(rrd, scene.GROUP, "StateChange:state")
    first = scene.group_name(int(rec["axis"][0]), int(rec["rotation"][0]))
    assert states[0] == [first]
    changes = np.count_nonzero(np.any(np.diff(rec.block("", ["axis", "rotation"]), axis=0),
                                      axis=1))
    assert len(states) == changes + 1


def test_the_file_carries_the_layout(live: tuple[Path, Path, dict]) -> None:
    from rerun.chunk import RrdReader

    rrd, _, _ = live
    assert RrdReader(rrd).blueprints()


def test_replay_of_the_recording_equals_it(live: tuple[Path, Path, dict], tmp_path: Path) -> None:
    _, csv, _ = live
    rrd = replay.write_rrd(csv, tmp_path / "replay.rrd")
    assert rrd == tmp_path / "replay.rrd"
    check_matches_recording(rrd, read_recording(csv))
    assert all(e in entities(rrd) for e in EXPECTED)


def test_replay_defaults_beside_the_recording(live: tuple[Path, Path, dict],
                                              tmp_path: Path) -> None:
    _, csv, _ = live
    copy = tmp_path / "recording.csv"
    copy.write_bytes(csv.read_bytes())
    assert replay.write_rrd(copy) == tmp_path / "recording.rrd"


def test_logging_thread_gives_the_same_rows(tmp_path: Path) -> None:
    tool = session.load_tool("default")
    rrd, summary = _run(tmp_path, "thread", tool)
    assert summary["rows"] == len(read_recording(tmp_path / "recording.csv"))
    check_matches_recording(rrd, read_recording(tmp_path / "recording.csv"))


def test_report_replays_each_recording_into_its_file(live: tuple[Path, Path, dict],
                                                     tmp_path: Path) -> None:
    _, csv, _ = live
    runs = []
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        runs.append(tmp_path / name / "recording.csv")
        runs[-1].write_bytes(csv.read_bytes())
    streams = replay.replay_recordings(runs, RerunOptions(RerunMode.SAVE), tmp_path / "report")
    assert [s.file for s in streams] == [tmp_path / "report" / "a.rrd",
                                         tmp_path / "report" / "b.rrd"]
    check_matches_recording(tmp_path / "report" / "b.rrd", read_recording(runs[1]))


def test_replay_of_a_foreign_file_is_one_line(tmp_path: Path) -> None:
    from hgcli.errors import RecordingError

    bad = tmp_path / "recording.csv"
    bad.write_text("t,x\n1,2\n")
    with pytest.raises(RecordingError, match="not an hgcli recording"):
        replay.write_rrd(bad)


def _last(rrd: Path, entity: str, component: str) -> list:
    from rerun.chunk import RrdReader

    found: list = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path.lstrip("/") == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            if component in batch.schema.names:
                found.extend(v for v in batch.column(component).to_pylist() if v)
    return found[-1]


def test_the_trace_is_seen_on_the_nominal_line(live: tuple[Path, Path, dict]) -> None:
    """The default view draws the nominal line as a wide translucent band and the TCP trace as
    narrower coloured dots: the trace on the line is seen (before, dots of 1.5 mm hid the
    0.8 mm line under them)."""
    rrd, _, _ = live
    nominal_radius = _last(rrd, scene.NOMINAL, "LineStrips3D:radii")[0]
    trace_radius = _last(rrd, scene.TRACE, "Points3D:radii")[0]
    assert trace_radius < nominal_radius
    nominal_rgba = _last(rrd, scene.NOMINAL, "LineStrips3D:colors")[0]
    trace_rgba = set(_last(rrd, scene.TRACE, "Points3D:colors"))
    assert nominal_rgba not in trace_rgba and nominal_rgba & 0xFF < 255  # translucent


@pytest.mark.parametrize("asked", [False, True])
def test_the_reports_rrd_copies_only_when_asked(live: tuple[Path, Path, dict], tmp_path: Path,
                                                asked: bool) -> None:
    from hgcli.cli.main import main

    _, csv, _ = live
    out = tmp_path / "report"
    args = ["evaluate", "report", str(csv), "-o", str(out)]
    assert main([*args, "--rerun", "save"] if asked else args) == 0
    assert (out / "report.html").exists()
    assert len(list(out.rglob("*.rrd"))) == (1 if asked else 0)
