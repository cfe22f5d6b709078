"""`hg guide --robot iiwa` takes its rate from the controller's send period."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fri_link import free_udp_port, sim_config
from hg_fri_sim.controller_sim import ControllerSim
from hg_iiwa.driver import IiwaDriver
from hg_iiwa.options import IiwaConfig

from hgcli.api import DriverError

OPTIONS = {"client_host": "127.0.0.1", "connect_timeout_s": 2.0}


def _sim(port: int, **cfg: object) -> ControllerSim:
    sim = ControllerSim(sim_config(client_port=port, **cfg))
    sim.open()
    return sim


#: A tool of negligible weight: the kinematic servo reports no external torque, so the
#: compensated wrench at rest is (almost) zero.
LIGHT_TOOL = """name = "feather"
mass = 0.01
com = [0.0, 0.0, 0.0]
grip = [0.0, 0.0, 0.05]

[sensor]
position = [0.0, 0.0, 0.0]
rpy_deg = [0.0, 0.0, 0.0]

[tcp]
position = [0.0, 0.0, 0.1]
rpy_deg = [0.0, 0.0, 0.0]
"""


def _config(tmp: Path, sim: ControllerSim, port: int) -> Path:
    path = tmp / "iiwa.toml"
    path.write_text(f"controller_port = {sim.address[1]}\nclient_port = {port}\n"
                    'client_host = "127.0.0.1"\nreceive_timeout_s = 1.0\n', encoding="utf-8")
    return path


@pytest.mark.parametrize(("period_ms", "multiplier", "expected_s"), [(5, 1, 0.005),
                                                                     (2, 3, 0.006)])
def test_the_probe_reads_the_command_period(period_ms: int, multiplier: int,
                                            expected_s: float) -> None:
    port = free_udp_port()
    sim = _sim(port, send_period_ms=period_ms, receive_multiplier=multiplier)
    with sim:
        cfg = IiwaConfig.model_validate({**OPTIONS, "controller_port": sim.address[1],
                                         "client_port": port})
        assert IiwaDriver.probe_period(cfg) == pytest.approx(expected_s)


def test_the_probe_without_a_controller_is_the_open_error() -> None:
    cfg = IiwaConfig.model_validate({**OPTIONS, "client_port": free_udp_port(),
                                     "controller_port": free_udp_port(),
                                     "connect_timeout_s": 0.2})
    with pytest.raises(DriverError, match="no FRI datagram from 127.0.0.1:.* for 0.2 s"):
        IiwaDriver.probe_period(cfg)


def test_hg_guide_without_rate_runs_at_the_send_period(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    from hgcli.cli.main import main

    port = free_udp_port()
    # lockstep: every cycle of the overlay is a tick, however this computer schedules the loop
    sim = _sim(port, send_period_ms=5, overlay_duration_s=0.5, lockstep=True)
    tool = tmp_path / "feather.toml"
    tool.write_text(LIGHT_TOOL, encoding="utf-8")
    with sim:
        code = main(["guide", "--robot", "iiwa", "--robot-config",
                     str(_config(tmp_path, sim, port)), "--wrench", "joint-torque",
                     "--tool", str(tool), "--rerun", "off", "--out", str(tmp_path / "run")])
    out = capsys.readouterr().out
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert code == 0, out
    assert summary["rate_hz"] == pytest.approx(200.0) and 30 <= summary["ticks"] <= 105
    assert "ticks at 200 Hz" in out and "% of the answers late" in out
    assert summary["status"]["robot"]["late_fraction"] is not None


def test_an_explicit_rate_that_differs_is_refused_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hgcli.cli.main import main

    port = free_udp_port()
    sim = _sim(port, send_period_ms=5)
    with sim:
        code = main(["guide", "--robot", "iiwa", "--robot-config",
                     str(_config(tmp_path, sim, port)), "--wrench", "joint-torque",
                     "--rate", "1000", "--rerun", "off", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "command period 5 ms" in err[0]
    assert sim.stats.commands == 0


@pytest.mark.parametrize("threshold", [0.01, 0.5])
def test_a_warning_once_late_answers_pass_the_threshold(threshold: float,
                                                        caplog: pytest.LogCaptureFixture
                                                        ) -> None:
    """One answer in ten is held 7 ms at a 5 ms period: 10 % late, past 1 % but not 50 %."""
    import logging
    import time

    from fri_link import link

    caplog.set_level(logging.WARNING, logger="hg_iiwa.driver")
    with link(sim={"lockstep": True, "quality": {"good": 0.3, "fair": 0.1,
                                                  "max_consecutive_misses": 100}},
              driver={"late_warning": threshold}) as (drv, _):
        for i in range(300):
            s = drv.read()
            if i % 10 == 5:
                time.sleep(0.007)
            drv.command(s.q_commanded)
        status = drv.status()
    assert 0.09 <= status["late_fraction"] < 0.5
    warned = [r for r in caplog.records if "later than the command period" in r.message]
    assert len(warned) == (1 if threshold == 0.01 else 0)
