"""Tool payload identification: mass, centre of mass and sensor bias by weighted least squares.

The static model of ``docs/calibration.md`` (the tool at rest, nobody touching it). With
g_s = R_base_sensor^T g_base the gravity in the sensor frame at one pose, the sensor reads the
wrench the tool exerts on it, as the paper's eq. (1) and (6) model it plus a bias:

    f   = m g_s + f0
    tau = c x (m g_s) + tau0 = -[g_s]x (m c) + tau0

The 10 unknowns phi = [m, m c (3), f0 (3), tau0 (3)] enter linearly; every pose gives six rows.
From joint torques instead (no flange sensor), the same tool seen through the Jacobian at the
sensor origin gives seven rows per pose, with a constant offset per joint:

    tau_ext = J_lin^T g_base m + J_ang^T (-[g_base]x R_base_sensor (m c)) + tau_offset

Both are solved by SVD of the column-scaled, row-weighted regressor (rows weighted by 1/sigma,
never the normal equations), which also gives the column-scaled condition number that judges a
pose set. Everything here is pure: numpy arrays in, frozen results out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hgcli.core.compensation import STANDARD_GRAVITY
from hgcli.core.spatial import skew

Array = NDArray[np.float64]

WRENCH_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
HALF_AXES = ("+x", "-x", "+y", "-y", "+z", "-z")


# -- weighted least squares ------------------------------------------------------------------
@dataclass(frozen=True)
class LeastSquares:
    """Solution of min ||W (A x - y)||^2, W = diag(1 / sigma).

    Attributes:
        x: the parameters (minimum-norm where the problem is rank deficient).
        covariance: their covariance (A^T W^2 A)^-1, scaled by ``chi2_reduced`` when above 1.
        residual: y - A x, in the units of y.
        chi2_reduced: sum((residual / sigma)^2) / (rows - rank).
        condition_number: s_max / s_min of W A with its columns scaled to unit norm.
        rank: numerical rank of the column-scaled W A.
        singular_values: of the column-scaled W A, largest first.
        right_vectors: right singular vectors of the column-scaled W A (rows of V^T).
    """

    x: Array
    covariance: Array
    residual: Array
    chi2_reduced: float
    condition_number: float
    rank: int
    singular_values: Array
    right_vectors: Array


def column_scaled_condition(A: Array, sigma: Array | None = None) -> float:
    """The condition number of diag(1 / sigma) A with every column scaled to unit norm."""
    Aw = A if sigma is None else A / np.asarray(sigma, dtype=float)[:, None]
    norms = np.linalg.norm(Aw, axis=0)
    scale = np.where(norms > 1e-12 * norms.max(initial=0.0), norms, 1.0)
    return _ratio(np.linalg.svd(Aw / scale, compute_uv=False))


def _ratio(s: NDArray[np.floating]) -> float:
    """s_max / s_min; infinite for a singular matrix (no overflow warning)."""
    with np.errstate(over="ignore", divide="ignore"):
        return float(s[0] / s[-1]) if s[-1] > 0.0 else float("inf")


def weighted_least_squares(A: Array, y: Array, sigma: Array, rcond: float = 1e-9) -> LeastSquares:
    """Solve min ||diag(1/sigma) (A x - y)||^2 by SVD of the column-scaled weighted matrix.

    Args:
        A: m x n regressor.
        y: m measurements.
        sigma: m standard deviations of the measurements (same units as y), > 0.
        rcond: singular values below ``rcond * s_max`` count as zero.
    """
    A = np.asarray(A, dtype=float)
    y = np.asarray(y, dtype=float)
    w = 1.0 / np.asarray(sigma, dtype=float)
    Aw, yw = A * w[:, None], y * w
    norms = np.linalg.norm(Aw, axis=0)
    # A column (almost) zero is a parameter the data does not see: left unscaled, it counts
    # towards the rank deficiency instead of being blown up.
    scale = np.where(norms > 1e-12 * norms.max(initial=0.0), norms, 1.0)
    U, s, Vt = np.linalg.svd(Aw / scale, full_matrices=False)
    keep = s > rcond * s[0] if s[0] > 0.0 else np.zeros_like(s, dtype=bool)
    inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    x = (Vt.T @ (inv * (U.T @ yw))) / scale
    rank = int(keep.sum())
    residual = y - A @ x
    dof = max(len(y) - rank, 1)
    chi2 = float(np.sum((residual * w) ** 2) / dof)
    cov = (Vt.T * inv**2) @ Vt / np.outer(scale, scale)
    cov = cov * max(chi2, 1.0)
    return LeastSquares(x, cov, residual, chi2, _ratio(s), rank, s, Vt)


# -- wrench-space model (flange F/T sensor) ----------------------------------------------------
def wrench_regressor(gravity_in_sensor: Array) -> Array:
    """The 6 x 10 rows of one pose: [f; tau] = Y(g_s) [m, m c, f0, tau0].

    Args:
        gravity_in_sensor: g_s = R_base_sensor^T g_base [m/s^2].
    """
    g = np.asarray(gravity_in_sensor, dtype=float)
    Y = np.zeros((6, 10))
    Y[:3, 0] = g
    Y[:3, 4:7] = np.eye(3)
    Y[3:, 1:4] = -skew(g)
    Y[3:, 7:10] = np.eye(3)
    return Y


def stack_wrench_regressor(gravity_in_sensor: Array) -> Array:
    """The 6N x 10 regressor of N poses (rows pose by pose: fx, fy, fz, tx, ty, tz)."""
    return np.vstack([wrench_regressor(g) for g in np.asarray(gravity_in_sensor, dtype=float)])


@dataclass(frozen=True)
class PayloadEstimate:
    """The tool identified from F/T readings (sensor frame; SI units).

    Attributes:
        mass: m [kg]. com_in_sensor: c [m]. force_bias: f0 [N]. torque_bias: tau0 [N·m].
        mass_std, com_std, force_bias_std, torque_bias_std: one standard deviation of each.
        residual_rms: RMS over the poses of measured minus model, per axis fx..tz [N, N·m].
        residual_sigma: ``residual_rms`` divided by the axis' measurement sigma.
        condition_number: column-scaled condition number of the weighted regressor.
        rank: its numerical rank (10 when every parameter is identifiable).
        n_poses: poses used.
        residuals: the N x 6 residuals [N, N·m].
    """

    mass: float
    com_in_sensor: Array
    force_bias: Array
    torque_bias: Array
    mass_std: float
    com_std: Array
    force_bias_std: Array
    torque_bias_std: Array
    residual_rms: Array
    residual_sigma: Array
    condition_number: float
    rank: int
    n_poses: int
    residuals: Array


def _com_from_moment(mass: float, first_moment: Array, cov: Array) -> tuple[Array, Array]:
    """c = (m c) / m and its standard deviation from the 4 x 4 covariance of [m, m c].

    A degenerate fit (m near 0, rank deficient) gives infinite or huge values, no warnings:
    the caller refuses it by its rank and condition number.
    """
    with np.errstate(all="ignore"):
        com = first_moment / mass
        # dc/dm = -(m c) / m^2, dc/d(m c) = I / m.
        G = np.hstack([-first_moment[:, None] / mass**2, np.eye(3) / mass])
        return com, np.sqrt(np.clip(np.diag(G @ cov @ G.T), 0.0, None))


def _per_pose_sigma(sigma: Array, n_poses: int, width: int) -> Array:
    s = np.asarray(sigma, dtype=float)
    s = np.broadcast_to(s, (n_poses, width)) if s.ndim == 1 else s
    if s.shape != (n_poses, width) or not np.all(s > 0.0):
        raise ValueError(f"sigma must be {width} or {n_poses} x {width} values > 0")
    return s


def identify_wrench_model(
    gravity_in_sensor: Array, wrench_in_sensor: Array, sigma: Array
) -> PayloadEstimate:
    """Mass, centre of mass and bias from resting F/T readings in N poses (10-parameter model).

    Args:
        gravity_in_sensor: N x 3 gravity vectors in the sensor frame [m/s^2].
        wrench_in_sensor: N x 6 averaged readings [fx, fy, fz, tx, ty, tz] [N, N·m].
        sigma: standard deviation of those averages: 6 values (every pose) or N x 6.
    """
    g = np.asarray(gravity_in_sensor, dtype=float).reshape(-1, 3)
    w = np.asarray(wrench_in_sensor, dtype=float).reshape(-1, 6)
    n = len(g)
    s = _per_pose_sigma(sigma, n, 6)
    ls = weighted_least_squares(stack_wrench_regressor(g), w.reshape(-1), s.reshape(-1))
    mass = float(ls.x[0])
    com, com_std = _com_from_moment(mass, ls.x[1:4], ls.covariance[:4, :4])
    std = np.sqrt(np.clip(np.diag(ls.covariance), 0.0, None))
    res = ls.residual.reshape(n, 6)
    rms = np.sqrt(np.mean(res**2, axis=0))
    return PayloadEstimate(
        mass=mass,
        com_in_sensor=com,
        force_bias=ls.x[4:7].copy(),
        torque_bias=ls.x[7:10].copy(),
        mass_std=float(std[0]),
        com_std=com_std,
        force_bias_std=std[4:7],
        torque_bias_std=std[7:10],
        residual_rms=rms,
        residual_sigma=np.sqrt(np.mean((res / s) ** 2, axis=0)),
        condition_number=ls.condition_number,
        rank=ls.rank,
        n_poses=n,
        residuals=res,
    )


def tool_wrench_in_sensor(
    gravity_in_sensor: Array,
    mass: float,
    com_in_sensor: Array,
    force_bias: Array,
    torque_bias: Array,
) -> Array:
    """The model's N x 6 readings of the resting tool: [m g_s + f0, c x m g_s + tau0]."""
    g = np.asarray(gravity_in_sensor, dtype=float).reshape(-1, 3)
    weight = mass * g
    return np.hstack([weight + force_bias, np.cross(com_in_sensor, weight) + torque_bias])


@dataclass(frozen=True)
class BiasEstimate:
    """Sensor bias re-estimated with known mass and centre of mass.

    Attributes:
        force_bias, torque_bias: f0 [N], tau0 [N·m] (sensor frame).
        force_bias_std, torque_bias_std: their standard deviations.
        residual_rms: spread of the per-pose estimates around their mean, per axis fx..tz
            (zero with one pose).
        residual_sigma: ``residual_rms`` over the measurement sigma.
        n_poses: poses used.
    """

    force_bias: Array
    torque_bias: Array
    force_bias_std: Array
    torque_bias_std: Array
    residual_rms: Array
    residual_sigma: Array
    n_poses: int


def estimate_bias(
    gravity_in_sensor: Array,
    wrench_in_sensor: Array,
    mass: float,
    com_in_sensor: Array,
    sigma: Array,
) -> BiasEstimate:
    """f0 = f - m g_s, tau0 = tau - c x (m g_s), weighted mean over one or more poses.

    Args:
        gravity_in_sensor: N x 3 [m/s^2]. wrench_in_sensor: N x 6 averaged readings.
        mass: known m [kg]. com_in_sensor: known c [m].
        sigma: standard deviation of the averages, 6 values or N x 6.
    """
    g = np.asarray(gravity_in_sensor, dtype=float).reshape(-1, 3)
    w = np.asarray(wrench_in_sensor, dtype=float).reshape(-1, 6)
    n = len(g)
    s = _per_pose_sigma(sigma, n, 6)
    per_pose = w - tool_wrench_in_sensor(
        g, mass, np.asarray(com_in_sensor, dtype=float), np.zeros(3), np.zeros(3)
    )
    weights = 1.0 / s**2
    bias = np.sum(per_pose * weights, axis=0) / np.sum(weights, axis=0)
    std = 1.0 / np.sqrt(np.sum(weights, axis=0))
    res = per_pose - bias
    rms = np.sqrt(np.mean(res**2, axis=0))
    return BiasEstimate(
        bias[:3], bias[3:], std[:3], std[3:], rms, np.sqrt(np.mean((res / s) ** 2, axis=0)), n
    )


# -- joint-space model (joint torques) -----------------------------------------------------------
def joint_regressor(
    J_base_sensor: Array, R_base_sensor: Array, gravity_in_base: Array = STANDARD_GRAVITY
) -> Array:
    """The n x (4 + n) rows of one pose: tau_ext = Y [m, m c, tau_offset].

    tau_ext = J^T [g_base m ; -[g_base]x R_base_sensor (m c)] + tau_offset, the tool's weight
    at its centre of mass seen at the joints (``docs/calibration.md``).

    Args:
        J_base_sensor: 6 x n Jacobian at the sensor origin, rows [linear; angular], base frame.
        R_base_sensor: orientation of the sensor frame in the base frame.
        gravity_in_base: g_base [m/s^2].
    """
    J = np.asarray(J_base_sensor, dtype=float)
    g = np.asarray(gravity_in_base, dtype=float)
    n = J.shape[1]
    Y = np.zeros((n, 4 + n))
    Y[:, 0] = J[:3].T @ g
    Y[:, 1:4] = -J[3:].T @ skew(g) @ np.asarray(R_base_sensor, dtype=float)
    Y[:, 4:] = np.eye(n)
    return Y


def stack_joint_regressor(
    J_base_sensor: Array, R_base_sensor: Array, gravity_in_base: Array = STANDARD_GRAVITY
) -> Array:
    """The N n x (4 + n) regressor of N poses."""
    return np.vstack(
        [
            joint_regressor(J, R, gravity_in_base)
            for J, R in zip(J_base_sensor, R_base_sensor, strict=True)
        ]
    )


@dataclass(frozen=True)
class JointPayloadEstimate:
    """The tool identified from external joint torques.

    Attributes:
        mass: m [kg]. com_in_sensor: c [m] in the sensor frame.
        mass_std, com_std: their standard deviations.
        joint_offsets: constant torque offset per joint [N·m]; joint_offsets_std likewise.
        residual_rms: RMS of measured minus model per joint [N·m].
        residual_sigma: ``residual_rms`` over the joint's measurement sigma.
        condition_number, rank, n_poses, residuals: as for :class:`PayloadEstimate`.
    """

    mass: float
    com_in_sensor: Array
    mass_std: float
    com_std: Array
    joint_offsets: Array
    joint_offsets_std: Array
    residual_rms: Array
    residual_sigma: Array
    condition_number: float
    rank: int
    n_poses: int
    residuals: Array


def identify_joint_model(
    J_base_sensor: Array,
    R_base_sensor: Array,
    tau_external: Array,
    sigma: Array,
    gravity_in_base: Array = STANDARD_GRAVITY,
) -> JointPayloadEstimate:
    """Mass and centre of mass (and joint offsets) from resting external joint torques.

    Args:
        J_base_sensor: N x 6 x n Jacobians at the sensor origin (base frame).
        R_base_sensor: N x 3 x 3 sensor orientations.
        tau_external: N x n averaged external joint torques [N·m].
        sigma: standard deviation of those averages, n values or N x n [N·m].
        gravity_in_base: g_base [m/s^2].
    """
    tau = np.asarray(tau_external, dtype=float)
    n_poses, n = tau.shape
    s = _per_pose_sigma(sigma, n_poses, n)
    A = stack_joint_regressor(J_base_sensor, R_base_sensor, gravity_in_base)
    ls = weighted_least_squares(A, tau.reshape(-1), s.reshape(-1))
    mass = float(ls.x[0])
    com, com_std = _com_from_moment(mass, ls.x[1:4], ls.covariance[:4, :4])
    std = np.sqrt(np.clip(np.diag(ls.covariance), 0.0, None))
    res = ls.residual.reshape(n_poses, n)
    return JointPayloadEstimate(
        mass=mass,
        com_in_sensor=com,
        mass_std=float(std[0]),
        com_std=com_std,
        joint_offsets=ls.x[4:].copy(),
        joint_offsets_std=std[4:],
        residual_rms=np.sqrt(np.mean(res**2, axis=0)),
        residual_sigma=np.sqrt(np.mean((res / s) ** 2, axis=0)),
        condition_number=ls.condition_number,
        rank=ls.rank,
        n_poses=n_poses,
        residuals=res,
    )


@dataclass(frozen=True)
class JointBiasEstimate:
    """The joints' torque offsets re-estimated with the tool's mass and centre of mass known.

    Attributes:
        joint_offsets: one offset per joint [N·m]; joint_offsets_std their standard deviations.
        residual_rms: spread of the per-pose estimates around their mean, per joint (zero with
            one pose); residual_sigma: over the measurement sigma.
        n_poses: poses used.
    """

    joint_offsets: Array
    joint_offsets_std: Array
    residual_rms: Array
    residual_sigma: Array
    n_poses: int


def estimate_joint_bias(
    J_base_sensor: Array,
    R_base_sensor: Array,
    tau_external: Array,
    mass: float,
    com_in_sensor: Array,
    sigma: Array,
    gravity_in_base: Array = STANDARD_GRAVITY,
) -> JointBiasEstimate:
    """tau_offset = tau_ext - Y_tool [m, m c] per pose (:func:`joint_regressor`), weighted
    mean over one or more poses: one pose determines all n offsets.

    Args:
        J_base_sensor: N x 6 x n Jacobians at the sensor origin (base frame).
        R_base_sensor: N x 3 x 3 sensor orientations.
        tau_external: N x n averaged external joint torques [N·m].
        mass: known m [kg]. com_in_sensor: known c [m] (sensor frame).
        sigma: standard deviation of the averages, n values or N x n [N·m].
    """
    tau = np.asarray(tau_external, dtype=float)
    n_poses, n = tau.shape
    s = _per_pose_sigma(sigma, n_poses, n)
    theta = np.concatenate([[mass], mass * np.asarray(com_in_sensor, dtype=float)])
    per_pose = np.array([
        t - joint_regressor(J, R, gravity_in_base)[:, :4] @ theta
        for J, R, t in zip(J_base_sensor, R_base_sensor, tau, strict=True)
    ])
    weights = 1.0 / s**2
    offsets = np.sum(per_pose * weights, axis=0) / np.sum(weights, axis=0)
    res = per_pose - offsets
    return JointBiasEstimate(
        offsets, 1.0 / np.sqrt(np.sum(weights, axis=0)), np.sqrt(np.mean(res**2, axis=0)),
        np.sqrt(np.mean((res / s) ** 2, axis=0)), n_poses,
    )


# -- pose-set quality ----------------------------------------------------------------------------
@dataclass(frozen=True)
class GravityCoverage:
    """How the gravity directions of a pose set cover the sphere, in the sensor frame.

    Attributes:
        distinct: number of directions more than ``distinct_deg`` apart.
        missing: the half-axes (+x, -x, ... of the sensor frame) with no pose's gravity within
            ``cone_deg`` of them.
        spread: eigenvalues of the scatter of the unit directions about their mean, largest first.
        weakest: unit direction (sensor frame) along which the gravity directions vary least.
    """

    distinct: int
    missing: tuple[str, ...]
    spread: Array
    weakest: Array


def gravity_coverage(
    gravity_in_sensor: Array, distinct_deg: float = 10.0, cone_deg: float = 60.0
) -> GravityCoverage:
    """Which gravity directions a pose set has and which it lacks (sensor frame)."""
    g = np.asarray(gravity_in_sensor, dtype=float).reshape(-1, 3)
    u = g / np.linalg.norm(g, axis=1, keepdims=True)
    reps: list[Array] = []
    for d in u:
        if all(np.dot(d, r) < np.cos(np.deg2rad(distinct_deg)) for r in reps):
            reps.append(d)
    axes = np.vstack([np.eye(3)[i // 2] * (1 if i % 2 == 0 else -1) for i in range(6)])
    nearest = (u @ axes.T).max(axis=0)
    missing = tuple(
        name for name, c in zip(HALF_AXES, nearest, strict=True) if c < np.cos(np.deg2rad(cone_deg))
    )
    d = u - u.mean(axis=0)
    evals, evecs = np.linalg.eigh(d.T @ d / len(u))
    order = np.argsort(evals)[::-1]
    return GravityCoverage(len(reps), missing, evals[order], evecs[:, order[-1]])
