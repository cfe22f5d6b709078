"""The loop with mock plugins: failures make the robot hold and end the run with the reason."""

from __future__ import annotations

import numpy as np
import pytest

from hgcli import loop, session
from hgcli.core.spatial import Wrench
from hgcli.errors import NonFiniteSampleError
from hgcli.plugin_api import PluginContext, WrenchSample
from hgcli.robot_model import read_limits
from hgcli.testing import MockRobot, MockRobotConfig, ScriptedWrenchConfig, ScriptedWrenchSource


class Collect:
    def __init__(self) -> None:
        self.ticks: list[loop.Tick] = []

    def write(self, tick: loop.Tick) -> None:
        self.ticks.append(tick)

    def close(self) -> None:
        pass


def _setup(tool, guide_config, script, robot_cfg=None):
    ctx = PluginContext(tool=tool)
    robot = MockRobot(robot_cfg or MockRobotConfig(), ctx)
    source = ScriptedWrenchSource(ScriptedWrenchConfig(), ctx, script)
    params = session.control_params(guide_config, tool, read_limits())
    return robot, source, session.make_kinematics(tool), params


def resting_tool_wrench(params):
    from hgcli.core import compensation

    def script(state, kin):
        g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, params.tool)
        if state.time >= 0.05:
            return NonFiniteSampleError("test", [np.nan])
        return g.as_array()

    return script


def test_bad_sample_holds_the_last_command(tool, guide_config) -> None:
    robot, source, kin, params = _setup(tool, guide_config, None)
    source.script = resting_tool_wrench(params)
    sink = Collect()
    with robot, source:
        out = loop.run(robot, source, kin, loop.ControlLaw(kin, params), [sink])
    assert not out.ok and "non-finite test sample" in out.reason
    assert len(robot.holds) == 1
    np.testing.assert_array_equal(robot.holds[0], robot.commands[-2])
    assert sink.ticks[-1].state.time < 0.05


def test_lost_connection_ends_the_run(tool, guide_config) -> None:
    robot, source, kin, params = _setup(tool, guide_config, None, MockRobotConfig(fail_after=20))
    source.script = lambda state, k: (
        resting_tool_wrench(params)(state, k) if state.time < 1 else None
    )
    with robot, source:
        out = loop.run(robot, source, kin, loop.ControlLaw(kin, params), [])
    assert not out.ok and out.reason == "robot: mock connection lost"
    assert out.ticks == 20  # 20 successful reads, one tick each


def test_stop_condition(tool, guide_config) -> None:
    robot, source, kin, params = _setup(tool, guide_config, None)
    source.script = lambda state, k: np.concatenate(
        [
            k.R_base_sensor.T @ (params.tool.mass * params.tool.gravity_in_base),
            np.cross(
                params.tool.com_in_sensor,
                k.R_base_sensor.T @ (params.tool.mass * params.tool.gravity_in_base),
            ),
        ]
    )
    with robot, source:
        out = loop.run(
            robot, source, kin, loop.ControlLaw(kin, params), [],
            lambda s: "enough" if s.time >= 0.1 else None,
        )
    assert out.ok and out.reason == "enough"
    # Nothing touched the tool: every command equals the start.
    np.testing.assert_allclose(robot.commands[-1], robot.commands[0], atol=1e-12)


def test_the_laws_input_low_pass() -> None:
    alpha = loop.low_pass_factor(2.0, 1e-3)
    assert alpha == pytest.approx(1.0 - np.exp(-2.0 * np.pi * 2.0 * 1e-3))
    assert loop.low_pass_factor(0.0, 1e-3) == 1.0  # off
    law = loop.ControlLaw.__new__(loop.ControlLaw)
    law.wrench_alpha, law._wrench = alpha, None
    step = WrenchSample(Wrench.from_array(np.ones(6)), 0.0)
    law._filtered(WrenchSample(Wrench.from_array(np.zeros(6)), 0.0))
    ticks = round(1.0 / (2.0 * np.pi * 2.0) / 1e-3)  # one time constant: 80 ticks
    for _ in range(ticks):
        out = law._filtered(step)
    assert out.wrench.as_array() == pytest.approx(np.full(6, 1.0 - np.exp(-1.0)), abs=0.01)
    law.wrench_alpha = 1.0  # off: the sample itself
    assert law._filtered(step) is step


def test_frozen_heap_nests_and_a_guide_session_collects_the_whole_heap_only_before(
    tmp_path, monkeypatch  # noqa: ANN001
) -> None:
    """A full collection walks the whole heap (80-100 ms with numba, MuJoCo and Pinocchio
    loaded): `hg guide` makes it before the robot is opened; the tool check's loop and the run's
    loop then collect on a frozen heap (an FRI controller at 5 ms saw the stalls as a POOR
    connection and ended the overlay after the tool check)."""
    import gc

    from sim_runs import guide

    with loop.frozen_heap():
        with loop.frozen_heap():
            pass
        assert gc.get_freeze_count() > 0  # the inner block left the outer's heap frozen
    assert gc.get_freeze_count() == 0
    frozen_at_collect: list[int] = []
    collect = gc.collect

    def counting_collect(*args):  # noqa: ANN002, ANN202
        frozen_at_collect.append(gc.get_freeze_count())
        return collect(*args)

    monkeypatch.setattr(gc, "collect", counting_collect)
    summary, _ = guide(tmp_path, scenario="hands-off", duration=0.3)
    assert summary["ok"], summary["reason"]
    assert len(frozen_at_collect) >= 3  # the session, the tool check, the run
    assert frozen_at_collect[0] == 0 and min(frozen_at_collect[1:]) > 0, frozen_at_collect
