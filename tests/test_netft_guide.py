"""`--wrench netft-sim` on the MuJoCo simulation: through real sockets, end to end; and the
`netft` source's start-up errors through `hg guide`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import tomli_w
from sim_runs import guide, max_abs_deviation_mm

from hgcli import session
from hgcli.cli.main import main
from hgcli.core import compensation


def test_stream_stop_during_guiding_holds_and_ends_the_run(tmp_path: Path) -> None:
    # no tool check at rest first: its 0.2 s would take records of the count below
    summary, rec = guide(tmp_path, wrench="netft-sim", tool_check=False,
                         wrench_options={"sim": {"faults": {"stop_after": 1500}}})
    assert not summary["ok"]
    assert summary["reason"].startswith("wrench source: no new RDT record")
    assert "after rdt_sequence 1500" in summary["reason"]
    fresh = rec["wrench_fresh"]
    assert fresh[-1] == 0.0 and np.all(fresh[:-1] == 1.0)  # one reused tick, then the hold
    # Record 1 at start-up, 2 for the loop's initial state, 3..1500 one per tick, one reused.
    assert len(rec) == 1499
    w = summary["status"]["wrench"]
    assert w["embedded_sim"] and w["records"] == 1500 and w["max_missed_in_row"] == 2


def test_rotated_and_offset_sensor_frame_compensates_at_rest(tmp_path: Path) -> None:
    # The sensor mounted 12 mm off the flange and turned 90 deg about z and 10 deg about x:
    # the wrench is delivered in that frame, and the kinematics apply the transform before
    # the gravity compensation, so a tool at rest reads no hand wrench.
    tool = session.load_tool("default").model_dump(exclude_none=True)
    tool["sensor"] = {"position": [0.0, 0.0, 0.012], "rpy_deg": [10.0, 0.0, 90.0]}
    tool_file = tmp_path / "rotated.toml"
    tool_file.write_text(tomli_w.dumps(tool))
    summary, rec = guide(tmp_path, scenario=None, wrench="netft-sim", tool=str(tool_file),
                         duration=0.3, wrench_options={"sim": {
                             "force_noise": 0.0, "torque_noise": 0.0}})
    assert summary["ok"], summary["reason"]
    raw = rec.block("raw_", ["fx", "fy", "fz"])
    hand = rec.block("hand_", ["fx", "fy", "fz", "tx", "ty", "tz"])
    assert np.abs(hand[:, :3]).max() < 0.01 and np.abs(hand[:, 3:]).max() < 0.001
    # The raw reading is the weight in the rotated frame: not along the sensor's z axis.
    params = session.load_tool(str(tool_file)).parameters()
    kin = session.make_kinematics(session.load_tool(str(tool_file)))
    q0 = rec.block("q_meas_", [str(i) for i in range(1, 8)])[0]
    expected = compensation.tool_weight_in_sensor(kin.compute(q0).R_base_sensor, params)
    np.testing.assert_allclose(raw[0], expected, atol=0.05)
    assert np.abs(expected[:2]).max() > 1.0


def test_guide_command_with_netft_sim_on_the_simulation(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    code = main(["guide", "--robot", "sim", "--robot-option", "profile=ideal",
                 "--wrench", "netft-sim", "--operator", "none",
                 "--duration", "0.2", "--out", str(tmp_path / "run")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "duration 0.2 s reached" in out


def test_guide_command_wrench_option_host(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    # `--wrench-option host=ADDRESS` replaces the former `--netft-host`.
    import socket

    with socket.socket() as closed:
        closed.bind(("127.0.0.1", 0))
        port = closed.getsockname()[1]
        line = _cli_error(tmp_path, capsys, None, ("--wrench-option", "host=127.0.0.1",
                                                   "--wrench-option", f"http_port={port}"))
    assert f"cannot read the sensor's scale from http://127.0.0.1:{port}/" in line


def _cli_error(tmp_path: Path, capsys, toml: str | None, extra: tuple[str, ...] = ()) -> str:  # type: ignore[no-untyped-def]
    """`hg guide --wrench netft` with the wrench config ``toml`` (if any) and ``extra``
    arguments; its one line on stderr."""
    options = list(extra)
    if toml is not None:
        cfg = tmp_path / "netft.toml"
        cfg.write_text(toml)
        options += ["--wrench-config", str(cfg)]
    code = main(["guide", "--robot", "sim", "--robot-option", "profile=ideal",
                 "--wrench", "netft", *options, "--operator", "none",
                 "--duration", "0.2", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_cli_no_sensor_at_the_address(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    # On the simulation (a flange sensor) and a loopback host: `netft` looks for a real sensor
    # there and reports that there is none; it never serves a simulated one (that is netft-sim).
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as silent:
        silent.bind(("127.0.0.1", 0))
        port = silent.getsockname()[1]
        line = _cli_error(tmp_path, capsys, f'''host = "127.0.0.1"
port = {port}
timeout = 0.2
[scale]
counts_per_force = 1e6
counts_per_torque = 1e6
force_units = "N"
torque_units = "N-m"
''')
    assert line.startswith("hg: error: no RDT record from 127.0.0.1:")


def test_cli_http_unreachable_without_override(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    import socket

    with socket.socket() as closed:
        closed.bind(("127.0.0.1", 0))
        port = closed.getsockname()[1]
        line = _cli_error(tmp_path, capsys, f'host = "127.0.0.1"\nhttp_port = {port}\n')
    assert "cannot read the sensor's scale" in line and "[scale]" in line


def test_cli_unknown_unit(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    line = _cli_error(tmp_path, capsys, '''host = "127.0.0.1"
[scale]
counts_per_force = 1e6
counts_per_torque = 1e6
force_units = "N"
torque_units = "Nmm2"
''')
    assert "scale.torque_units" in line and "unknown torque unit 'Nmm2'" in line


@pytest.mark.slow
def test_paper_scenario_netft_as_precise_as_ft(tmp_path: Path) -> None:
    ft_summary, ft_rec = guide(tmp_path / "ft", wrench="ft")
    nf_summary, nf_rec = guide(tmp_path / "netft", wrench="netft-sim")
    assert ft_summary["ok"] and nf_summary["ok"], (ft_summary["reason"], nf_summary["reason"])
    ft_dev, nf_dev = max_abs_deviation_mm(ft_rec), max_abs_deviation_mm(nf_rec)
    for axis in (0, 2):  # x and z: off the guided y axis
        assert nf_dev[axis] <= 0.09  # the paper's 0.09 mm
        assert abs(nf_dev[axis] - ft_dev[axis]) <= 0.01, (ft_dev, nf_dev)
    net = (nf_rec.tcp_position[-1] - nf_rec.tcp_position[0]) * 1e3
    assert 245.0 <= net[1] <= 255.0
    w = nf_summary["status"]["wrench"]
    assert w["dropped"] == w["stale"] == w["missed_ticks"] == 0
    # a real push is far from the implausible-jump bounds (20 N, 2 N·m; measured 1.2 N, 0.09)
    assert w["largest_jump"]["force_N"] < 2.5 and w["largest_jump"]["torque_Nm"] < 0.2


def test_guide_command_netft_sim_fault_as_a_wrench_option(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    code = main(["guide", "--robot", "sim", "--robot-option", "profile=ideal",
                 "--wrench", "netft-sim",
                 "--wrench-option", "sim.faults.stop_after=400", "--operator", "none",
                 "--duration", "1.0", "--out", str(tmp_path / "run")])
    out = capsys.readouterr().out
    assert code == 1, out  # after the 0.2 s check of the tool at rest (200 records)
    assert "wrench source: no new RDT record" in out and "after rdt_sequence 400" in out
