"""True precision: the control law on the faithful twin (sim profile "realistic"), measured by
the simulation's truth, with what each feature buys shown by switching it off.

Measured figures (seed 0 unless said; docs/control.md has the sweep): paper push, ft: true max
cross-axis 0.112 mm (5 seeds 0.091-0.173, median 0.112), reported 0.055 mm; the same twin with
the controller as it was before the link-side estimate and the grip uncertainty: 0.377 mm true.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from sim_runs import guide

from hgcli import session
from hgcli.core import controller, groups
from hgcli.core.controller import AdmittanceParams, Deadband, rotation_threshold
from hgcli.core.spatial import rpy_to_matrix

REALISTIC = {"profile": "realistic"}
#: The control law as it was before this twin: no link-side estimate, a fixed rotation
#: dead-band, the hold gain of the ideal arm.
BEFORE = {"hold": {"link_estimate": False, "gain_linear": 30.0, "gain_angular": 30.0},
          "rotation": {"threshold": 0.4, "damping": 2.0, "grip_uncertainty": 0.0}}


def true_cross(summary: dict) -> float:
    return max(summary["true_max_cross_deviation_mm"].values())


# -- the rotation groups about the tool's axis (eq. (7)-(10)) ---------------------------------
def _spin_command(R_base_tcp_arg: np.ndarray | None) -> groups.RotationCommand:
    R_base_sensor = rpy_to_matrix(np.array([0.3, -0.2, 0.5]))
    R_sensor_tcp = rpy_to_matrix(np.array([0.0, np.pi / 2, 0.0]))  # TCP z along sensor x
    moment_sensor = R_sensor_tcp @ np.array([0.0, 0.0, 1.0])  # 1 N·m about the tool axis
    state = controller.ControlState(np.zeros(7), np.zeros(3), np.eye(3), np.zeros(6))
    params = controller.GroupParams(mode=controller.Mode.PRECISION)
    _, rot, _, _ = controller.select_motion(
        np.zeros(3), moment_sensor, R_base_sensor, params, state, 1e-3, 0.4, R_base_tcp_arg
    )
    return rot


def test_a_bent_tools_spin_is_a_spin_about_its_axis() -> None:
    R_base_sensor = rpy_to_matrix(np.array([0.3, -0.2, 0.5]))
    tool_axis = R_base_sensor @ rpy_to_matrix(np.array([0.0, np.pi / 2, 0.0]))[:, 2]
    rot = _spin_command(R_base_sensor @ rpy_to_matrix(np.array([0.0, np.pi / 2, 0.0])))
    assert rot.group is groups.Rotation.SPIN
    np.testing.assert_allclose(rot.moment, tool_axis, atol=1e-12)
    # Negative control: split about the sensor's z (as before): the spin reads as a tilt.
    assert _spin_command(None).group is groups.Rotation.TILT


# -- a push off the grip point is not a twist ------------------------------------------------
def test_the_rotation_dead_band_grows_with_the_push() -> None:
    params = AdmittanceParams(Deadband(3.0, 200.0), Deadband(0.4, 2.0), grip_uncertainty=0.03)
    off_grip = 15.0 * 0.03  # a 15 N push 3 cm off the grip point: 0.45 N·m
    assert rotation_threshold(params, 15.0) == pytest.approx(0.4 + 0.45)
    _, w = controller.admittance_twist(np.zeros(3), np.array([0, 0, off_grip]), np.zeros(6),
                                       params, 1e-3, rotation_threshold(params, 15.0))
    assert not w.any()
    # A deliberate 0.8 N·m twist with no push: the paper's dead-band, it rotates.
    _, w = controller.admittance_twist(np.zeros(3), np.array([0, 0, 0.8]), np.zeros(6), params,
                                       1e-3, rotation_threshold(params, 0.0))
    assert w[2] > 0.0
    # Negative control: the fixed dead-band takes the off-grip push for a twist.
    fixed = AdmittanceParams(Deadband(3.0, 200.0), Deadband(0.4, 2.0))
    _, w = controller.admittance_twist(np.zeros(3), np.array([0, 0, off_grip]), np.zeros(6),
                                       fixed, 1e-3, rotation_threshold(fixed, 15.0))
    assert w[2] > 0.0


# -- the whole law on the twin ---------------------------------------------------------------
@pytest.mark.slow
def test_paper_push_is_precise_by_the_truth(tmp_path: Path) -> None:
    summary, _ = guide(tmp_path / "now", robot_options=REALISTIC)
    assert summary["reason"] == "scenario complete"
    assert summary["truth"] is True
    assert true_cross(summary) < 0.25  # measured 0.120 mm
    assert summary["true_max_rotation_deg"] < 0.15  # measured 0.063 deg
    before, _ = guide(tmp_path / "before", robot_options=REALISTIC, guide_overrides=BEFORE)
    assert true_cross(before) > 0.3  # negative control: measured 0.377 mm


@pytest.mark.slow
def test_free_mode_strays_a_hundred_times_further(tmp_path: Path) -> None:
    precise, _ = guide(tmp_path / "p", robot_options=REALISTIC)
    free, _ = guide(tmp_path / "f", robot_options=REALISTIC, guide_overrides={"mode": "free"})
    assert true_cross(free) > 100 * true_cross(precise)


@pytest.mark.slow
@pytest.mark.parametrize(("gain", "bandwidth", "delay"),
                         [(10.0, 10.0, 1), (10.0, 50.0, 1), (10.0, 20.0, 3), (5.0, 10.0, 3)])
def test_the_hold_is_stable_across_servo_bandwidth_and_delay(
    tmp_path: Path, gain: float, bandwidth: float, delay: int
) -> None:
    """Hands off on the twin with the link-side estimate: no limit cycle, the tool stays."""
    twin = {"servo_bandwidth_hz": bandwidth, "delay_cycles": delay}
    summary, rec = guide(tmp_path, scenario="hands-off", duration=3.0,
                         robot_options={**REALISTIC, "twin": twin},
                         guide_overrides={"hold": {"gain_linear": gain, "gain_angular": gain}})
    p = rec.true_tcp_position
    assert np.abs(p - p[0]).max() < 0.02e-3  # measured below 0.005 mm


@pytest.mark.slow
@pytest.mark.parametrize(("angular", "bandwidth", "delay"),
                         [(None, 10.0, 3), (None, 50.0, 1), (50.0, 10.0, 3)])
def test_the_shipped_angular_hold_is_stable_and_more_rings(
    tmp_path: Path, angular: float | None, bandwidth: float, delay: int
) -> None:
    """The guide config's angular hold gain (20 /s) hands off at the worst corner (a 10 Hz
    servo, 3 cycles of delay: measured 0.0057 mm) and at a 50 Hz servo; the negative control,
    50 /s at the worst corner, rings (measured 1.25 mm; 40 /s: 0.025 mm)."""
    twin = {"servo_bandwidth_hz": bandwidth, "delay_cycles": delay}
    hold = {} if angular is None else {"hold": {"gain_angular": angular}}
    summary, rec = guide(tmp_path, scenario="hands-off", duration=3.0,
                         robot_options={**REALISTIC, "twin": twin}, guide_overrides=hold)
    assert rec.meta["guide"]["hold"]["gain_angular"] == (angular or 20.0)
    motion = np.abs(rec.true_tcp_position - rec.true_tcp_position[0]).max()
    if angular is None:
        assert motion < 0.02e-3
    else:
        assert motion > 0.5e-3


@pytest.mark.slow
@pytest.mark.parametrize("bandwidth", [10.0, 50.0])
def test_the_hold_with_the_servo_lag_fed_forward_is_stable(
    tmp_path: Path, bandwidth: float
) -> None:
    """The same, with eq. (S4)'s lead on the command: at rest the hold loop's corrections pass
    through c tanh(qdot / v_s) + d qdot, a gain of c / v_s + d [s] on the joint speed (0.4 s on
    a 10 Hz wrist: the lags as hg calibrate --servo-lag identifies them there, 4x those of
    20 Hz). Delay 3 cycles; measured below 0.005 mm."""
    scale = (20.0 / bandwidth) ** 2  # the Coulomb lag grows as the servo's stiffness falls
    wrist = [8e-4 * scale, 9e-4 * scale, 1.9e-3 * scale]
    lag = {"servo_lag_coulomb": [2.5e-5 * scale] * 4 + wrist,
           "servo_lag_velocity": 2.0 / (2.0 * np.pi * bandwidth)}  # fmt: skip
    twin = {"servo_bandwidth_hz": bandwidth, "delay_cycles": 3}
    summary, rec = guide(tmp_path, scenario="hands-off", duration=3.0,
                         robot_options={**REALISTIC, "twin": twin},
                         guide_overrides={"hold": lag})  # fmt: skip
    p = rec.true_tcp_position
    assert np.abs(p - p[0]).max() < 0.02e-3


def _ring_mm(rec, window: float = 0.25) -> float:  # type: ignore[no-untyped-def]
    """The largest peak-to-peak motion of the true TCP along a base axis over the run's last
    ``window`` seconds [mm]: what is left of a ring after the hand let go."""
    last = rec.time >= rec.time[-1] - window
    return float(np.ptp(rec.true_tcp_position[last], axis=0).max() * 1e3)


@functools.cache
def _seed0_identified() -> dict:
    """Seed 0's twin: its joints, servos and lags identified (`hg calibrate --joint-stiffness
    --servo-lag`, the tool in the twin's fixture), as the sweep worst-case does; the `[hold]`
    values found."""
    from hgcli.calibration import arm
    from hgcli.calibration.hold import Bench
    from hgcli.config import guide_config_path

    guide_cfg = session.load_guide_config(guide_config_path("ft"))
    bench = Bench("sim", "ft", session.load_tool("default"), REALISTIC, {}, seed=0)
    return arm.identify(bench, guide_cfg, {"twin": {"fixture": True}}).hold_values()


def _spring_back_mm(rec) -> float:  # type: ignore[no-untyped-def]
    """How far the true TCP moves across the push in the 1 s after the hand's last contact
    (its true force over 0.5 N), from where it was 0.1 s before it [mm]."""
    t, p = rec.time, rec.true_tcp_position * 1e3
    hand = np.linalg.norm(rec.true_hand_wrench_base[:, :3], axis=1)
    main = int(np.argmax(np.abs(p[-1] - p[0])))
    cross = [i for i in range(3) if i != main]
    last = int(np.flatnonzero(hand > 0.5)[-1]) + 1
    before = int(np.searchsorted(t, t[last] - 0.1))
    after = (t >= t[last]) & (t <= t[last] + 1.0)
    return float(np.linalg.norm(p[after][:, cross] - p[before, cross], axis=1).max())


#: Eq. (F1) on, with the cutoffs it was measured with (docs/control.md, "The release"): off as
#: shipped, since it jolts a stiff servo at the release.
RELEASE = {"feedforward_hand_force": 0.5, "feedforward_rest_cutoff_hz": 2.0,
           "feedforward_cutoff_hz": 3.0}


@pytest.mark.slow
def test_a_hand_that_lets_go_takes_its_deflection_with_it(tmp_path: Path) -> None:
    """The paper push on seed 0's identified twin: the hand's last 2.3 N fade in about 25 ms,
    and the arm springs back from the deflection they caused. With eq. (F1) on, at rest the
    feed-forward takes the tool's weight and none of the hand once its force is under 0.5 N:
    the true TCP moves 0.053 mm across the push in the second after the release. Negative
    control: the feed-forward as shipped (eq. (F1) off, the measured wrench low-passed at
    0.2 Hz at rest), which keeps compensating the hand that has gone for seconds: 0.116 mm
    (0.262 against 0.153 mm on the push along -y)."""
    hold = _seed0_identified()
    summary, rec = guide(tmp_path / "f1", robot_options=REALISTIC,
                         guide_overrides={"hold": {**hold, **RELEASE}})  # fmt: skip
    assert summary["reason"] == "scenario complete"
    assert rec.meta["guide"]["hold"]["feedforward_hand_force"] == 0.5
    assert _spring_back_mm(rec) < 0.08  # measured 0.053 mm
    _, slow = guide(tmp_path / "shipped", robot_options=REALISTIC,
                    guide_overrides={"hold": hold})  # fmt: skip
    assert slow.meta["guide"]["hold"]["feedforward_hand_force"] == 0.0
    assert _spring_back_mm(slow) > 0.09  # measured 0.116 mm


@pytest.mark.slow
def test_the_hold_is_stable_with_the_arm_stretched_out(tmp_path: Path) -> None:
    """The 200 mm push along +x ends with the elbow stretched (A4 -37 deg, sigma_min 0.10),
    where the arm's lowest mode falls to 5.3 Hz; the hand lets go, and for 1.5 s the hold alone
    keeps the tool, on seed 0's twin with its joints, servos and lags identified (as the sweep
    worst-case does). With the link-side estimate's Butterworth 3 Hz low-pass the release's
    ring dies out: measured 0.057 mm peak to peak just after the release, 0.013 mm in the run's
    last 0.25 s. Negative control: the first-order 2 Hz low-pass shipped before passes 0.35 of
    the mode's motion with 69 deg of lag, and the ring grows, 0.272 to 0.346 mm."""
    hold = _seed0_identified()
    summary, rec = guide(tmp_path / "shipped", scenario="push-x", robot_options=REALISTIC,
                         guide_overrides={"hold": hold})  # fmt: skip
    assert summary["reason"] == "scenario complete"
    assert rec.meta["guide"]["hold"]["link_estimate_filter"] == "butterworth"
    assert _ring_mm(rec) < 0.03  # measured 0.013 mm
    first_order = {**hold, "link_estimate_filter": "first-order", "link_estimate_cutoff_hz": 2.0}
    _, ringing = guide(tmp_path / "first-order", scenario="push-x", robot_options=REALISTIC,
                       guide_overrides={"hold": first_order})  # fmt: skip
    assert _ring_mm(ringing) > 0.15  # measured 0.346 mm


@pytest.mark.slow
def test_a_hold_gain_beyond_the_margin_rings(tmp_path: Path) -> None:
    """Negative control of the stability test: at 80 /s the link-side loop rings up under the
    paper push (measured 2.71 mm true, 13 group switches; 60 /s: 0.385 mm, 40 /s: 0.145 mm,
    10 /s: 0.12 mm). With the first-order 2 Hz low-pass of the link-side estimate shipped
    before, 30 /s rang already (2.7 mm)."""
    summary, _ = guide(tmp_path, robot_options=REALISTIC,
                       guide_overrides={"hold": {"gain_linear": 80.0, "gain_angular": 80.0}})
    assert true_cross(summary) > 1.0


@pytest.mark.slow
def test_the_joint_torque_source_guides_the_paper_push(tmp_path: Path) -> None:
    """On the elastic twin the joint-torque estimate carries the arm's own inertial torques;
    through the admittance they ring at about 8 Hz unless the law's input is low-passed
    (``wrench_cutoff_hz`` 2 Hz) and damped twice as much as the flange sensor's
    (``configs/guide-joint-torque.toml``). Measured, seeds 0-4: 0.122-0.196 mm true, 0
    switches; the joint offsets identified first (``hg calibrate --bias-only``)."""
    from hgcli.calibration import run as calibration_run

    tool = session.load_tool("default")
    cal = calibration_run.run_calibrate(calibration_run.CalibrateRequest(
        robot="sim", wrench="joint-torque", tool=tool, out=tmp_path / "cal", bias_only=True,
        robot_options=REALISTIC, seed=0))
    tool_file = str(cal.tool_file)
    summary, _ = guide(tmp_path / "now", wrench="joint-torque", tool=tool_file,
                       robot_options=REALISTIC)
    assert summary["reason"] == "scenario complete"
    assert true_cross(summary) < 0.3  # measured 0.134 mm
    assert summary["group_switches"] == 0
    # negative control: the flange sensor's filtering and damping ring and stray by millimetres
    ringing, _ = guide(tmp_path / "ringing", wrench="joint-torque", tool=tool_file,
                       robot_options=REALISTIC,
                       guide_overrides={"wrench_cutoff_hz": 0.0,
                                        "translation": {"threshold": 6.0, "damping": 200.0}})
    assert true_cross(ringing) > 1.0, summary["reason"]


@pytest.mark.slow
def test_the_servos_give_is_fed_forward_too(tmp_path: Path) -> None:
    """Under the hand's load the motor-sensing arm yields at two springs in series: the
    transmission and the position servo (the twin's wrist servos are 535-1243 N·m/rad, ten
    times softer than the transmissions). With the servo's stiffness in the deflection
    feed-forward (``hold.servo_stiffness``, identified by ``hg calibrate --joint-stiffness``
    within 0.8 %, eq. (S3)), seed 1's paper push: measured 0.108 mm true; without it (the
    negative control) 0.173 mm."""
    from hgcli import api

    ctx = api.PluginContext(tool=session.load_tool("default"), period=0.001, seed=1)
    robot = api.load_robot("sim", REALISTIC, ctx)
    with robot:
        servo = robot.true_servo_stiffness.tolist()
    fed, _ = guide(tmp_path / "fed", robot_options=REALISTIC, seed=1,
                   guide_overrides={"hold": {"servo_stiffness": servo}})
    assert fed["reason"] == "scenario complete"
    without, _ = guide(tmp_path / "without", robot_options=REALISTIC, seed=1)
    assert true_cross(fed) < 0.8 * true_cross(without)  # measured 0.63x
    assert true_cross(fed) < 0.2


@pytest.mark.slow
def test_the_servos_lag_is_identified_and_fed_forward(tmp_path: Path) -> None:
    """The twin's servos stay behind a moving command by the gears' friction over their
    stiffness (1 N·m on a 535 N·m/rad wrist servo: 1.9 mrad, 0.1 deg) and by their damping
    (16 ms). ``hg calibrate --servo-lag`` (eq. (S5)) identifies both from the robot's own
    readings; fed forward (eq. (S4)) on top of the identified joints and servos, seed 0's paper
    push turns the tool less. Measured: the wrist's Coulomb lags within 2.4 % of the twin's
    (A5-A7), the velocity lags within 4 %; true orientation change 0.031 deg against 0.060 deg
    without the lag (the negative control; at the angular gain of 10 /s 0.035 against 0.077;
    the sweep worst-case, docs/control.md)."""
    from hgcli import api
    from hgcli.calibration import arm, stiffness
    from hgcli.calibration.hold import Bench
    from hgcli.config import guide_config_path

    tool = session.load_tool("default")
    guide_cfg = session.load_guide_config(guide_config_path("ft"))
    found = arm.identify(Bench("sim", "ft", tool, REALISTIC, {}, seed=0), guide_cfg,
                         {"twin": {"fixture": True}})  # fmt: skip
    lag = found.lag
    assert lag is not None
    ctx = api.PluginContext(tool=tool, period=0.001, seed=0)
    robot = api.load_robot("sim", REALISTIC, ctx)
    with robot:
        kp = robot.true_servo_stiffness
        twin = robot._twin
        kv, cfg = twin.kv, twin.cfg
    coulomb = cfg.coulomb_friction / kp
    velocity = (kv + cfg.viscous_friction) / kp
    assert np.all(np.abs(lag.coulomb[4:] / coulomb[4:] - 1.0) < 0.1)  # measured < 2.4 %
    assert np.all(np.abs(lag.coulomb[:4] - coulomb[:4]) < 1e-5)  # tiny on the stiff joints
    assert np.all(np.abs(lag.velocity / velocity - 1.0) < 0.1)  # measured < 4 %

    hold, lagged = stiffness.hold_values(found.stiffness), found.hold_values()
    fed, _ = guide(tmp_path / "fed", robot_options=REALISTIC, seed=0,
                   guide_overrides={"hold": lagged})  # fmt: skip
    assert fed["reason"] == "scenario complete"
    without, _ = guide(tmp_path / "without", robot_options=REALISTIC, seed=0,
                       guide_overrides={"hold": hold})  # fmt: skip
    assert fed["true_max_rotation_deg"] < 0.6 * without["true_max_rotation_deg"]  # 0.51x
    assert fed["true_max_rotation_deg"] < 0.06
    assert true_cross(fed) < 1.5 * true_cross(without)  # the line no worse for it
