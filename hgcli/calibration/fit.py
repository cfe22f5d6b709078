"""From pose measurements to the identified tool, with the checks that refuse a bad fit.

Before moving, :func:`check_pose_set` judges the planned poses (distinct gravity directions and
the column-scaled condition number of the regressor, which depend on the poses only). After
sampling, :func:`check_rest` refuses a pose where the robot moved or the wrench varied (touched),
and every fit refuses residuals far above the sensor noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from hgcli.core import payload
from hgcli.core.compensation import STANDARD_GRAVITY

from .errors import IllConditionedError, NotAtRestError, ResidualError
from .procedure import PoseMeasurement

Array = NDArray[np.float64]
Model = Literal["wrench", "joint"]


@dataclass(frozen=True)
class AcceptanceLimits:
    """When a pose set or a fit is refused.

    Attributes:
        max_condition: largest column-scaled condition number of the regressor.
        min_distinct: fewest distinct gravity directions (3 make the 10 parameters identifiable).
        max_residual_sigma: largest residual RMS of an axis, in units of its noise sigma...
        force_floor, torque_floor, joint_floor: ...unless the RMS is below this [N, N·m, N·m]
            (what the model leaves unexplained on a good sensor)...
        gain_floor: ...or below this fraction of the mean reading's magnitude (a real F/T
            sensor's calibration is off by 1-2 % per axis, which the 10-parameter model cannot
            explain; a touch or a pulling cable is far above it).
        max_std_ratio: largest spread of the samples at a pose relative to the typical pose...
        std_floor_force, std_floor_torque: ...unless below this [N, N·m].
        max_rest_speed: fastest a joint may move while sampling [rad/s].
    """

    max_condition: float = 20.0
    min_distinct: int = 3
    max_residual_sigma: float = 6.0
    force_floor: float = 0.05
    torque_floor: float = 0.005
    joint_floor: float = 0.2
    gain_floor: float = 0.02
    max_std_ratio: float = 4.0
    std_floor_force: float = 0.2
    std_floor_torque: float = 0.02
    max_rest_speed: float = 0.01


def check_pose_set(gravity_in_sensor: Array, limits: AcceptanceLimits, model: Model = "wrench",
                   J_base_sensor: Array | None = None, R_base_sensor: Array | None = None,
                   when: str = "before moving") -> payload.GravityCoverage:
    """Refuse a pose set that cannot identify the tool.

    Args:
        gravity_in_sensor: N x 3 gravity vectors in the sensor frame at the poses.
        limits: the thresholds.
        model: ``wrench`` (F/T sensor) or ``joint`` (joint torques; needs the Jacobians and
            orientations at the poses).

    Raises:
        IllConditionedError: too few distinct directions or a condition number above the limit.
    """
    g = np.asarray(gravity_in_sensor, dtype=float).reshape(-1, 3)
    coverage = payload.gravity_coverage(g)
    if model == "joint":
        if J_base_sensor is None or R_base_sensor is None:
            raise ValueError("the joint model needs the Jacobians and orientations")
        A = payload.stack_joint_regressor(J_base_sensor, R_base_sensor)
    else:
        A = payload.stack_wrench_regressor(g)
    cond = payload.column_scaled_condition(A) if len(g) else float("inf")
    detail = ""
    if coverage.distinct < limits.min_distinct:
        detail = (f"only {coverage.distinct} distinct gravity direction"
                  f"{'s' if coverage.distinct != 1 else ''} in the sensor frame over {len(g)} "
                  f"pose{'s' if len(g) != 1 else ''} (need {limits.min_distinct})")
    if detail or cond > limits.max_condition:
        raise IllConditionedError(cond, limits.max_condition, coverage.missing, detail, when)
    return coverage


def check_rest(measurements: Sequence[PoseMeasurement], limits: AcceptanceLimits,
               wrench: bool = True) -> None:
    """Refuse a pose where the robot moved or (``wrench``) the wrench varied far more than at
    the other poses.

    Raises:
        NotAtRestError: naming the pose, the axis and the values.
    """
    for m in measurements:
        if m.max_joint_speed > limits.max_rest_speed:
            raise NotAtRestError(
                f"{m.label}: the robot moved while sampling (joint speed up to "
                f"{m.max_joint_speed:.3g} rad/s, allowed {limits.max_rest_speed:g}): lengthen the "
                "settle time; nothing was written")
    if not wrench or len(measurements) < 3:
        return
    std = np.array([m.wrench_std for m in measurements])
    typical = np.median(std, axis=0)
    floors = np.repeat([limits.std_floor_force, limits.std_floor_torque], 3)
    bad = (std > limits.max_std_ratio * typical) & (std > floors)
    if np.any(bad):
        i, a = np.argwhere(bad)[0]
        unit = "N" if a < 3 else "N·m"
        raise NotAtRestError(
            f"{measurements[i].label}: the wrench varied while sampling ({payload.WRENCH_AXES[a]} "
            f"std {std[i, a]:.3g} {unit}, typical {typical[a]:.3g} {unit}): the tool was touched "
            "or moving; nothing was written")


def wrench_sigma(measurements: Sequence[PoseMeasurement]) -> Array:
    """N x 6 standard deviations of the pose averages: the pooled sample spread per axis over
    the square root of each pose's sample count."""
    std = np.array([m.wrench_std for m in measurements])
    n = np.array([m.wrench_samples for m in measurements], dtype=float)
    pooled = np.sqrt(np.mean(std**2, axis=0))
    return np.maximum(pooled[None, :] / np.sqrt(n)[:, None], 1e-9)


def joint_sigma(measurements: Sequence[PoseMeasurement]) -> Array:
    """N x n standard deviations of the averaged joint torques (as :func:`wrench_sigma`)."""
    std = np.array([m.tau_std for m in measurements])
    n = np.array([m.ticks for m in measurements], dtype=float)
    pooled = np.sqrt(np.mean(std**2, axis=0))
    return np.maximum(pooled[None, :] / np.sqrt(n)[:, None], 1e-9)


def _check_residuals(residuals: Array, sigma: Array, floors: Array, axes: Sequence[str],
                     units: Sequence[str], labels: Sequence[str],
                     limits: AcceptanceLimits, hint: str = "") -> None:
    rms = np.sqrt(np.mean(residuals**2, axis=0))
    in_sigma = np.sqrt(np.mean((residuals / sigma) ** 2, axis=0))
    bad = (in_sigma > limits.max_residual_sigma) & (rms > floors)
    if np.any(bad):
        worst = int(np.argmax(np.linalg.norm(residuals / sigma, axis=1)))
        raise ResidualError(
            [f"{axes[a]} {rms[a]:.3g} {units[a]} = {in_sigma[a]:.1f} sigma"
             for a in map(int, np.flatnonzero(bad))],
            labels[worst], hint)


def _gravity(measurements: Sequence[PoseMeasurement]) -> Array:
    return np.array([m.gravity_in_sensor for m in measurements])


def fit_wrench(measurements: Sequence[PoseMeasurement],
               limits: AcceptanceLimits) -> payload.PayloadEstimate:
    """The 10-parameter fit of F/T readings, checked.

    Raises:
        IllConditionedError, NotAtRestError, ResidualError.
    """
    g = _gravity(measurements)
    check_pose_set(g, limits, when="as measured")
    check_rest(measurements, limits)
    sigma = wrench_sigma(measurements)
    wrenches = np.array([m.wrench_mean for m in measurements])
    est = payload.identify_wrench_model(g, wrenches, sigma)
    typical = np.array([np.linalg.norm(wrenches[:, :3], axis=1).mean(),
                        np.linalg.norm(wrenches[:, 3:], axis=1).mean()])
    floors = np.maximum([limits.force_floor, limits.torque_floor], limits.gain_floor * typical)
    _check_residuals(est.residuals, sigma, np.repeat(floors, 3), payload.WRENCH_AXES,
                     ["N"] * 3 + ["N·m"] * 3, [m.label for m in measurements], limits)
    return est


def fit_joint(measurements: Sequence[PoseMeasurement], limits: AcceptanceLimits,
              joint_names: Sequence[str] = ()) -> payload.JointPayloadEstimate:
    """The joint-space fit of external joint torques (mass, centre of mass, one offset per
    joint), checked; ``joint_names`` name the joints in messages (numbered without them).

    Raises:
        IllConditionedError, NotAtRestError, ResidualError.
    """
    J = np.array([m.J_base_sensor for m in measurements])
    R = np.array([m.R_base_sensor for m in measurements])
    check_pose_set(_gravity(measurements), limits, "joint", J, R, when="as measured")
    check_rest(measurements, limits, wrench=False)
    sigma = joint_sigma(measurements)
    tau = np.array([m.tau_mean for m in measurements])
    est = payload.identify_joint_model(J, R, tau, sigma, STANDARD_GRAVITY)
    n = tau.shape[1]
    names = list(joint_names) or [f"J{i + 1}" for i in range(n)]
    _check_residuals(est.residuals, sigma, np.full(n, limits.joint_floor), names,
                     ["N·m"] * n, [m.label for m in measurements], limits)
    return est


def fit_bias(measurements: Sequence[PoseMeasurement], mass: float, com_in_sensor: Array,
             limits: AcceptanceLimits) -> payload.BiasEstimate:
    """f0 and tau0 with the mass and centre of mass known, checked (two poses or more: the
    per-pose estimates must agree).

    Raises:
        NotAtRestError, ResidualError (the known mass or centre of mass is wrong, or touched).
    """
    check_rest(measurements, limits)
    sigma = wrench_sigma(measurements)
    est = payload.estimate_bias(_gravity(measurements),
                                np.array([m.wrench_mean for m in measurements]), mass,
                                np.asarray(com_in_sensor, dtype=float), sigma)
    if len(measurements) > 1:
        per_pose = (np.array([m.wrench_mean for m in measurements])
                    - payload.tool_wrench_in_sensor(_gravity(measurements), mass, com_in_sensor,
                                                    est.force_bias, est.torque_bias))
        _check_residuals(per_pose, sigma, np.repeat([limits.force_floor, limits.torque_floor], 3),
                         payload.WRENCH_AXES, ["N"] * 3 + ["N·m"] * 3,
                         [m.label for m in measurements], limits,
                         hint="the poses disagree: the known mass or centre of mass is out of "
                              "date (run a full calibration), or the tool was touched or moving")
    return est


def fit_joint_bias(measurements: Sequence[PoseMeasurement], mass: float, com_in_sensor: Array,
                   limits: AcceptanceLimits,
                   joint_names: Sequence[str] = ()) -> payload.JointBiasEstimate:
    """The joints' torque offsets with the mass and centre of mass known (``--bias-only`` on
    the joint-torque source), checked: with two poses or more, the per-pose estimates must
    agree.

    Raises:
        NotAtRestError, ResidualError (the known mass or centre of mass is wrong, or touched).
    """
    check_rest(measurements, limits, wrench=False)
    sigma = joint_sigma(measurements)
    est = payload.estimate_joint_bias(
        np.array([m.J_base_sensor for m in measurements]),
        np.array([m.R_base_sensor for m in measurements]),
        np.array([m.tau_mean for m in measurements]), mass,
        np.asarray(com_in_sensor, dtype=float), sigma)
    if len(measurements) > 1:
        n = est.joint_offsets.size
        names = list(joint_names) or [f"J{i + 1}" for i in range(n)]
        per_pose = np.array([m.tau_mean for m in measurements]) - est.joint_offsets
        per_pose -= np.array([
            payload.joint_regressor(m.J_base_sensor, m.R_base_sensor)[:, :4]
            @ np.concatenate([[mass], mass * np.asarray(com_in_sensor, dtype=float)])
            for m in measurements])
        _check_residuals(per_pose, sigma, np.full(n, limits.joint_floor), names, ["N·m"] * n,
                         [m.label for m in measurements], limits,
                         hint="the poses disagree: the known mass or centre of mass is out of "
                              "date (run a full calibration), or the tool was touched or moving")
    return est
