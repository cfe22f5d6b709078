"""`hg guide` through FRI: run_guide with robot `iiwa` against the simulated controller."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from fri_link import free_udp_port, sim_config
from hg_fri_sim.controller_sim import ControllerSim

from hgcli import session
from hgcli.cli.common import default_guide_config
from hgcli.config import resolve
from hgcli.guiding import GuideRequest, run_guide
from hgcli.recording import read_recording
from hgcli.toolguard import PRE_CHECK_S

RATE = 200.0  # a 5 ms send period: the loop and the simulator share this process


def _guide(out: Path, sim: ControllerSim, client_port: int, **over: object) -> dict:
    req = GuideRequest(
        robot="iiwa", wrench="joint-torque", tool=session.load_tool("default"),
        # The simulated controller's arm is the ideal one (link-side joints): no link estimate.
        guide=session.load_guide_config(default_guide_config("joint-torque"),
                                        {"rate_hz": RATE, "hold": {"link_estimate": False}}),
        out=out, robot_options={"controller_port": sim.address[1], "client_port": client_port,
                                "client_host": "127.0.0.1", "receive_timeout_s": 0.5},
        **over)  # type: ignore[arg-type]
    return run_guide(req)


def _mujoco_sim(client_port: int, scenario: str | None = None, **cfg: object) -> ControllerSim:
    from hg_fri_sim.sim_mujoco import MujocoBackend

    backend = MujocoBackend(session.load_tool("default"),
                            resolve("scenarios", scenario) if scenario else None, seed=0,
                            options={"profile": "ideal"})
    sim = ControllerSim(sim_config(client_port=client_port, **cfg), backend)
    sim.open()
    return sim


def test_the_controller_ending_the_overlay_ends_the_guide_run_cleanly(tmp_path: Path) -> None:
    port = free_udp_port()
    # lockstep: every cycle of the overlay waits for its answer, so the client misses none
    sim = _mujoco_sim(port, overlay_duration_s=1.0, lockstep=True)
    with sim:
        summary = _guide(tmp_path, sim, port)
    assert summary["ok"]  # a normal end of the session: exit code 0
    assert re.fullmatch(r"robot: controller left COMMANDING_ACTIVE for MONITORING_READY "
                        r"\(quality (GOOD|EXCELLENT)\): the overlay has ended", summary["reason"])
    rec = read_recording(tmp_path / "recording.csv")
    # 1 s of overlay at a 5 ms send period: 200 cycles, each answered in lockstep; the loop
    # commands 199 of them, the first 40 in the check of the tool at rest before its ticks:
    # the run lasted the overlay
    assert len(rec) == summary["ticks"] and 150 <= summary["ticks"] <= 160
    assert json.loads((tmp_path / "summary.json").read_text())["ticks"] == summary["ticks"]
    assert summary["path_length_mm"] < 1.0  # hands off: it held still
    robot = summary["status"]["robot"]
    assert robot["ended"] == summary["reason"].removeprefix("robot: ")
    # one command per tick, and one per tick of the 0.2 s check of the tool at rest before
    check = round(PRE_CHECK_S * RATE)
    assert summary["ticks"] + check - 1 <= robot["commands"] <= summary["ticks"] + check + 1
    assert sim.stats.rejected is None
    assert np.all(np.isfinite(rec["q_cmd_1"]))


def test_a_controller_in_torque_mode_ends_the_run_before_any_command(tmp_path: Path) -> None:
    from hgcli.errors import DriverError

    port = free_udp_port()
    sim = _mujoco_sim(port, client_command_mode="torque")
    with sim, pytest.raises(DriverError, match="client command mode TORQUE"):
        _guide(tmp_path, sim, port)
    assert sim.stats.echoes == 0 and sim.stats.commands == 0


def test_hg_guide_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    from hgcli.cli.main import main

    port = free_udp_port()
    sim = ControllerSim(sim_config(client_port=port, client_command_mode="wrench"))
    sim.open()
    config = tmp_path / "iiwa.toml"
    config.write_text(f"controller_port = {sim.address[1]}\nclient_port = {port}\n"
                      'client_host = "127.0.0.1"\n', encoding="utf-8")
    with sim:
        code = main(["guide", "--robot", "iiwa", "--robot-config", str(config), "--wrench",
                     "joint-torque", "--rate", "200", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("hg: error: ") and "WRENCH" in err[0]
    assert sim.stats.commands == 0 and sim.stats.echoes == 0


def test_hg_guide_robot_options_name_the_controller(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    """--robot-option KEY=VALUE reaches the driver: it talks to the controller they name (and
    refuses its WRENCH overlay); a value the driver's options reject is one line naming it."""
    from hgcli.cli.main import main

    port = free_udp_port()
    sim = ControllerSim(sim_config(client_port=port, client_command_mode="wrench"))
    sim.open()
    options = [f"controller_port={sim.address[1]}", f"client_port={port}",
               "client_host=127.0.0.1", "controller_host=127.0.0.1"]
    args = ["guide", "--robot", "iiwa", "--wrench", "joint-torque", "--rate", "200",
            "--out", str(tmp_path / "run")]
    with sim:
        code = main([*args, *(a for o in options for a in ("--robot-option", o))])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "WRENCH" in err[0]
    assert sim.stats.received > 0  # the driver answered this controller
    code = main([*args, "--robot-option", "controller_host=robot.local"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "controller_host" in err[0]


def test_hg_fri_sim_runs_and_reports(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    from hgcli.cli.main import main

    stats = tmp_path / "stats.json"
    code = main(["fri-sim", "--backend", "kinematic", "--port", "0", "--client-port",
                 str(free_udp_port()), "--send-period", "5", "--duration", "0.2",
                 "--stats-json", str(stats)])
    out = capsys.readouterr().out
    assert code == 0
    assert "fri-sim: controller 127.0.0.1:" in out and "FRI 1.16 (raw), send period 5 ms" in out
    data = json.loads(stats.read_text())
    assert 30 <= data["cycles"] <= 45 and data["commands"] == 0  # nobody answered


def test_hg_fri_sim_bad_options_are_one_line(capsys) -> None:  # noqa: ANN001
    from hgcli.cli.main import main

    assert main(["fri-sim", "--backend", "kinematic", "--send-period", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "send_period_ms" in err[0]
    assert main(["fri-sim", "--backend", "kinematic", "--operator", "paper"]) == 2
    assert "needs --backend mujoco" in capsys.readouterr().err


def test_hg_fri_sim_backend_robot_is_a_robot_plugin_by_name(capsys) -> None:  # noqa: ANN001
    from hgcli.cli.main import main

    code = main(["fri-sim", "--backend-robot", "no-such-robot", "--port", "0", "--client-port",
                 str(free_udp_port()), "--duration", "0.1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "unknown robot plugin 'no-such-robot'" in err[0] and "sim" in err[0]


@pytest.mark.slow
def test_paper_scenario_through_fri_reproduces_the_direct_run(tmp_path: Path) -> None:
    """Same distance (1 mm); deviations off the guided axis within twice the direct run's.

    The simulator runs in lockstep: on a loaded test machine a late answer would make it step
    one cycle with the previous target, a disturbance that is the computer's, not the FRI
    path's (benchmarks/fri_latency.py measures the timing)."""
    direct = run_guide(GuideRequest(
        robot="sim", wrench="joint-torque", tool=session.load_tool("default"),
        guide=session.load_guide_config(default_guide_config("joint-torque"), {"rate_hz": RATE}),
        out=tmp_path / "direct", scenario=resolve("scenarios", "paper"),
        robot_options={"profile": "ideal"}))
    port = free_udp_port()
    sim = _mujoco_sim(port, "paper", lockstep=True)
    with sim:
        fri = _guide(tmp_path / "fri", sim, port)
    assert "the overlay has ended" in fri["reason"]
    assert fri["path_length_mm"] == pytest.approx(direct["path_length_mm"], abs=1.0)
    assert fri["main_axis"] == direct["main_axis"] == "y"
    for axis, dev in direct["max_cross_deviation_mm"].items():
        assert fri["max_cross_deviation_mm"][axis] <= 2 * dev, axis


def test_media_flange_button_records_waypoints(tmp_path: Path) -> None:
    """A press of the button the Sunrise application shares over FRI I/O records the pose."""
    port = free_udp_port()
    sim = _mujoco_sim(port, overlay_duration_s=1.2, button_presses_s=[0.6, 0.9])
    with sim:
        summary = _guide(tmp_path, sim, port, waypoints=tmp_path / "waypoints.toml")
    assert summary["waypoints"] == ["wp1", "wp2"]
    from hgcli.evaluate.nominal import load_nominal

    assert len(load_nominal(tmp_path / "waypoints.toml").waypoint_names) == 2
