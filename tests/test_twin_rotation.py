"""Rotation on the faithful twin, by the simulation's truth: a push off the grip point is not a
twist, a deliberate twist still starts at once, and a bent tool's spin stays a spin.

Each figure is the truth (the physics' TCP), not the robot's reading; each test has a negative
control that switches the feature off and fails the same assertion.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hgcli.core import controller
from hgcli.core.spatial import matrix_to_quat_wxyz, quat_wxyz_to_matrix, rotation_angle
from hgcli.recording import Recording
from tests.sim_runs import guide

pytestmark = pytest.mark.slow

REALISTIC = {"profile": "realistic"}
CLAMPED = {"twin": {"fixture": True}}  # merged into REALISTIC: the tool in a fixture
#: The realistic hand (hg_sim.hand.HandConfig.REALISTIC) with the contact point moved.
HAND = """
[hand]
model = "compliant"
contact_offset = {offset}
wander = 0.005
involuntary_moment = 0.2
tremor_band = [8.0, 12.0]
"""


def _scenario(tmp_path: Path, base: str, replace: dict[str, str], hand: str = "") -> str:
    text = (Path("configs/scenarios") / f"{base}.toml").read_text(encoding="utf-8")
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{base}-variant.toml"
    path.write_text(text + hand, encoding="utf-8")
    return str(path)


def _true_rotation_deg(rec: Recording, mask: np.ndarray | None = None) -> np.ndarray:
    """The true tool rotation from the start [deg], per row (or the rows of ``mask``)."""
    q = rec.true_tcp_quaternion if mask is None else rec.true_tcp_quaternion[mask]
    R0 = quat_wxyz_to_matrix(rec.true_tcp_quaternion[0])
    return np.degrees([rotation_angle(R0.T @ quat_wxyz_to_matrix(x)) for x in q])


def _axis_swing_deg(rec: Recording) -> float:
    """How far the true tool axis (TCP z) leaves its start direction [deg]."""
    z0 = quat_wxyz_to_matrix(rec.true_tcp_quaternion[0])[:, 2]
    z = np.array([quat_wxyz_to_matrix(x)[:, 2] for x in rec.true_tcp_quaternion[::5]])
    return float(np.degrees(np.arccos(np.clip(z @ z0, -1.0, 1.0))).max())


def test_a_push_three_centimetres_off_the_grip_does_not_tilt_the_tool(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, "paper", {}, HAND.format(offset=0.03))
    summary, rec = guide(tmp_path / "now", scenario=scenario, robot_options=REALISTIC)
    assert summary["reason"] == "scenario complete"
    rotation = _true_rotation_deg(rec).max()
    assert rotation < 0.15, rotation  # measured 0.064 deg (0.05 deg needs identification, below)
    # Negative control: the paper's fixed rotation dead-band reads the 0.45 N·m of the
    # off-centre push as a twist (measured 0.81 deg).
    _, before = guide(
        tmp_path / "fixed",
        scenario=scenario,
        robot_options=REALISTIC,
        guide_overrides={"rotation": {"grip_uncertainty": 0.0}},
    )
    assert _true_rotation_deg(before).max() > 0.4


def test_with_the_arm_identified_a_push_off_the_grip_turns_the_tool_under_the_goal(
    tmp_path: Path,
) -> None:
    """The twin's joints and servos identified with the tool clamped (`hg calibrate
    --joint-stiffness`), then its servos' lags with the tool free (`--servo-lag`), on seed 0's
    own twin: the hand 3 cm off the grip turns the tool less than the 0.05 deg goal (measured
    0.032 deg; at the angular gain of 10 /s, seeds 0-4: 0.027-0.036 deg, docs/control.md).
    Negative control: the same identified arm without the lag fed forward turns it more than
    the goal."""
    from hgcli import session
    from hgcli.calibration import arm, stiffness
    from hgcli.calibration.hold import Bench
    from hgcli.config import guide_config_path

    guide_cfg = session.load_guide_config(guide_config_path("ft"))
    bench = Bench("sim", "ft", session.load_tool("default"), REALISTIC, {}, seed=0)
    found = arm.identify(bench, guide_cfg, CLAMPED)
    hold, lagged = stiffness.hold_values(found.stiffness), found.hold_values()
    scenario = _scenario(tmp_path, "paper", {}, HAND.format(offset=0.03))
    summary, rec = guide(tmp_path / "identified", scenario=scenario, robot_options=REALISTIC,
                         guide_overrides={"hold": lagged})  # fmt: skip
    assert summary["reason"] == "scenario complete"
    rotation = _true_rotation_deg(rec).max()
    assert rotation < 0.05, rotation  # measured 0.034 deg
    _, without = guide(tmp_path / "no-lag", scenario=scenario, robot_options=REALISTIC,
                       guide_overrides={"hold": hold})  # fmt: skip
    assert _true_rotation_deg(without).max() > 0.05  # measured 0.058 deg


def _rotation_start_s(rec: Recording, level: float) -> tuple[float, float]:
    """When the true hand moment first reaches ``level`` [N·m], and when the tool has turned
    by 0.5 deg [s]: a deliberate rotation, not the elastic give of the wrist (under 0.07 deg)."""
    moment = np.linalg.norm(rec.true_hand_wrench_base[:, 3:], axis=1)
    reached = rec.time[np.argmax(moment >= level)]
    turned = _true_rotation_deg(rec) > 0.5
    return float(reached), float(rec.time[np.argmax(turned)]) if turned.any() else np.inf


def test_a_deliberate_twist_starts_within_a_third_of_a_second(tmp_path: Path) -> None:
    # A 0.8 N·m twist about the tool axis, applied within 0.1 s, with the realistic hand.
    scenario = _scenario(
        tmp_path, "spin", {"magnitude = 1.5": "magnitude = 0.8", "onset = 0.5": "onset = 0.1"}
    )
    summary, rec = guide(tmp_path / "now", scenario=scenario, robot_options=REALISTIC, duration=2.5)
    reached, turned = _rotation_start_s(rec, 0.75)
    # measured 0.107 s (0.050 s without the rotation's inertia, whose time constant is 0.1 s)
    assert turned - reached < 0.3, (reached, turned)
    # Negative control: a rotation dead-band of 1 N·m never lets the 0.8 N·m twist through.
    _, deaf = guide(
        tmp_path / "deaf",
        scenario=scenario,
        robot_options=REALISTIC,
        duration=2.5,
        guide_overrides={"rotation": {"threshold": 1.0}},
    )
    reached, turned = _rotation_start_s(deaf, 0.75)
    assert turned - reached > 0.3


def test_a_bent_tools_spin_keeps_its_axis(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The bent tool: TCP z along the flange x, 10 cm out; a 60 deg spin about that axis.
    scenario = _scenario(tmp_path, "spin", {"target = 90.0": "target = 60.0"})
    summary, rec = guide(
        tmp_path / "bent", scenario=scenario, tool=str(BENT_TOOL), robot_options=REALISTIC
    )
    assert summary["reason"] == "scenario complete"
    spun = _true_rotation_deg(rec).max()
    assert spun > 40.0, spun
    swing = _axis_swing_deg(rec)
    # measured 0.076 deg on the shipped arm (the 0.05 deg goal is met once the arm is
    # identified: the next test). The bound lies between it and the negative control's 0.127
    # deg: the twin is deterministic, and a 2x margin either way would not part them.
    assert swing < 0.10, swing
    assert summary["group_switches"] == 0
    # Negative control of the rotation's inertia (eq. (13), ``rotation.inertia``): without it
    # the angular velocity follows every change of the hand's moment at once, and the jolts
    # ring the arm (measured 0.127 deg).
    plain = {"rotation": {"inertia": 0.0}}
    latched, rec = guide(tmp_path / "no-inertia", scenario=scenario, tool=str(BENT_TOOL),
                         robot_options=REALISTIC, guide_overrides=plain)
    assert _axis_swing_deg(rec) > 0.10 and latched["group_switches"] == 0
    # The latched group, without the inertia (which smooths the dip away): unlatched, the
    # hand's tilt moment takes over through a one-tick dip of the tapering spin under its
    # dead-band (measured 0.236 deg, 2 switches; the numpy engine reads the module's constant
    # at every step).
    monkeypatch.setattr(controller, "LATCH_FRACTION", np.inf)
    unlatched, rec = guide(tmp_path / "unlatched", scenario=scenario, tool=str(BENT_TOOL),
                           robot_options=REALISTIC, guide_overrides={**plain, "engine": "numpy"})
    assert _axis_swing_deg(rec) > 0.18 and unlatched["group_switches"] > 0
    # The negative control of the split about the tool's axis is the unit test
    # tests/test_true_precision.py::test_a_bent_tools_spin_is_a_spin_about_its_axis (about the
    # sensor's z the spin reads as a tilt: about 9 deg of swing on the ideal arm).


def test_with_the_arm_identified_a_bent_tools_spin_keeps_its_axis_under_the_goal(
    tmp_path: Path,
) -> None:
    """Seed 3's twin identified as in the test of the push off the grip: the 60 deg spin of
    the bent tool swings its axis less than the 0.05 deg goal (measured 0.029 deg; seeds 0-4
    0.026-0.034 deg, docs/control.md). Negative control: the same arm without the rotation's
    inertia swings it past the goal (measured 0.061 deg)."""
    from hgcli import session
    from hgcli.calibration import arm
    from hgcli.calibration.hold import Bench
    from hgcli.config import guide_config_path

    guide_cfg = session.load_guide_config(guide_config_path("ft"))
    bench = Bench("sim", "ft", session.load_tool("default"), REALISTIC, {}, seed=3)
    hold = arm.identify(bench, guide_cfg, CLAMPED).hold_values()
    scenario = _scenario(tmp_path, "spin", {"target = 90.0": "target = 60.0"})
    summary, rec = guide(tmp_path / "identified", scenario=scenario, tool=str(BENT_TOOL),
                         robot_options=REALISTIC, guide_overrides={"hold": hold}, seed=3)
    assert summary["reason"] == "scenario complete"
    assert _true_rotation_deg(rec).max() > 40.0
    swing = _axis_swing_deg(rec)
    assert swing < 0.045, swing  # measured 0.029 deg
    _, rec = guide(tmp_path / "no-inertia", scenario=scenario, tool=str(BENT_TOOL),
                   robot_options=REALISTIC, seed=3,
                   guide_overrides={"hold": hold, "rotation": {"inertia": 0.0}})
    assert _axis_swing_deg(rec) > 0.05  # measured 0.061 deg


BENT_TOOL = Path(__file__).parent / "data" / "tool_bent.toml"


def _twist_deg(rec: Recording) -> float:
    """The largest true turn of the tool about its own axis (TCP z) since the start [deg]:
    the twist of the swing-twist decomposition of the relative rotation."""
    R0 = quat_wxyz_to_matrix(rec.true_tcp_quaternion[0])
    twists = []
    for q in rec.true_tcp_quaternion[::5]:
        w, _, _, z = matrix_to_quat_wxyz(R0.T @ quat_wxyz_to_matrix(q))
        twists.append(np.degrees(2.0 * np.arctan2(abs(z), abs(w))))
    return float(max(twists))


def _tilt_twist(tmp_path: Path, name: str, tool: str, direction: str,
                overrides: dict | None = None) -> float:
    replace = {"target = 30.0": "target = 25.0",
               "direction = [1.0, 0.0, 0.0]": f"direction = {direction}"}
    scenario = _scenario(tmp_path, "tilt", replace)
    summary, rec = guide(tmp_path / name, scenario=scenario, tool=tool, robot_options=REALISTIC,
                         guide_overrides=overrides)
    assert summary["reason"] == "scenario complete"
    return _twist_deg(rec)


def test_a_bent_tools_tilt_twists_it_no_more_than_a_straight_tools(tmp_path: Path) -> None:
    # 25 deg tilts about the two base axes perpendicular to each tool's axis at the start
    # (straight: down, -z; bent: along -x). Measured: straight 0.087 deg (about x) and 0.418
    # (about y); bent 0.019 (about y) and 0.050 (about z).
    straight = max(_tilt_twist(tmp_path, f"straight{i}", "default", d)
                   for i, d in enumerate(["[1.0, 0.0, 0.0]", "[0.0, 1.0, 0.0]"]))
    bent = max(_tilt_twist(tmp_path, f"bent{i}", str(BENT_TOOL), d)
               for i, d in enumerate(["[0.0, 1.0, 0.0]", "[0.0, 0.0, 1.0]"]))
    assert bent <= straight, (bent, straight)
    assert bent < 0.2  # measured 0.050 deg (0.189 without the rotation's inertia)
    # Negative control: the plain admittance turns the bent tool with the hand's stray moments
    # (measured 2.02 deg about its axis during the same tilt about z).
    free = _tilt_twist(tmp_path, "free", str(BENT_TOOL), "[0.0, 0.0, 1.0]", {"mode": "free"})
    assert free > 1.0
