"""The joints' stiffness, identified with the tool held in a fixture.

With the tool clamped, the link side cannot move the TCP: whatever the motors do, the link-side
joint motion stays in the null space of the Jacobian. Step the motor of one joint (the robot's
position servo holds the others) and read, at rest before and after, the motor-side positions
theta and the transmission torques tau (the iiwa's torque sensors are the elastic element).
With eq. (E1) of :mod:`hgcli.core.elasticity`, q = theta + C tau with C = diag(1 / K):

    J (d_theta + C d_tau) = 0                                                          (S1)

six equations per step, linear in the seven compliances c = 1 / K:

    J diag(d_tau) c = -J d_theta                                                       (S2)

Steps of every joint, stacked, give an over-determined linear system: least squares gives c.
Nothing but the robot's own readings and its kinematic model enter; the tool's mass, the arm's
weight and the fixture's wrench cancel in the differences. The fixture must be stiff against
the arm (a tool that moves by u under the step's wrench adds J^+ u to the link motion: the
error is the fixture's compliance over the arm's, seen at the TCP).

The translational rows of J are divided by a length (``length_scale``, the arm's reach), so that
a radian and a metre of TCP error weigh alike.

The same rests give the position servo's own stiffness. At rest the stepped motor holds the
transmission's torque with what its servo's error produces (the robot's gravity feed-forward
does not change across a step), so from the command's step d_cmd of that joint:

    K_servo = -d_tau / (d_cmd - d_theta)                                               (S3)

A servo with integral action keeps no error at rest: d_theta = d_cmd, K_servo infinite.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FixtureStep:
    """One motor step with the tool clamped: the change between two rests.

    Attributes:
        J: the 6 x n TCP Jacobian (base frame) at the clamped pose [m/rad; 1].
        d_theta: change of the motor-side joint positions [rad].
        d_tau: change of the transmission torques [N·m].
    """

    J: Array
    d_theta: Array
    d_tau: Array
    d_command: Array | None = None  # change of the joint command [rad]; None: not known


#: A servo error under this fraction of the commanded step is taken as none (integral action).
SERVO_ERROR_FLOOR = 1e-3


def servo_stiffness(d_command: Array, d_theta: Array, d_tau: Array) -> Array:
    """Eq. (S3), per joint from the step of that joint: the position servo's stiffness against
    a load [N·m/rad]; ``inf`` where the motor reached its command (an error under
    :data:`SERVO_ERROR_FLOOR` of the step: a servo with integral action) or where the error
    does not oppose the load (friction, not the servo, held it).

    Args:
        d_command, d_theta, d_tau: for each joint, the change of its command, of its
            motor-side position [rad] and of its transmission torque [N·m] across its own
            step.
    """
    d_command = np.asarray(d_command, dtype=float)
    error = d_command - np.asarray(d_theta, dtype=float)
    load = -np.asarray(d_tau, dtype=float)
    held = (np.abs(error) > SERVO_ERROR_FLOOR * np.abs(d_command)) & (error * load > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(held, load / np.where(held, error, 1.0), np.inf)


def servo_lag_fit(speeds: Array, lag: Array, smoothing: float) -> tuple[Array, Array]:
    """Eq. (S5): the servo-lag model of eq. (S4), lag(v) = c tanh(v / v_s) + d v, fitted per
    joint by least squares to the lags measured at constant joint speeds.

    ``lag`` is each joint's half difference of its servo error (command the robot executes
    minus the motor position) between the runs at +v and at -v over the same stretch of
    joint: the load of the arm's weight is the same both ways and cancels, what is left
    turns sign with the motion (friction, damping).

    Args:
        speeds: (k,) the joint speeds of the runs [rad/s], k >= 2, distinct, > 0.
        lag: (k, n) per speed and joint, the half difference [rad].
        smoothing: v_s of eq. (S4) [rad/s].

    Returns:
        (c [rad], d [s]) per joint, each clipped at 0 (a negative lag is noise: the servo is
        not ahead of its command).
    """
    v = np.asarray(speeds, dtype=float)
    A = np.column_stack([np.tanh(v / smoothing), v])
    coef, *_ = np.linalg.lstsq(A, np.asarray(lag, dtype=float), rcond=None)
    return np.maximum(coef[0], 0.0), np.maximum(coef[1], 0.0)


@dataclass(frozen=True)
class StiffnessFit:
    """Result of :func:`identify`.

    Attributes:
        stiffness: K per joint [N·m/rad].
        stiffness_std: its standard error from the fit's residual [N·m/rad].
        residual_rms: RMS of the weighted residual of (S2) [rad].
        condition: condition number of the stacked system.
    """

    stiffness: Array
    stiffness_std: Array
    residual_rms: float
    condition: float


def equations(step: FixtureStep, length_scale: float = 1.0) -> tuple[Array, Array]:
    """Eq. (S2) for one step: the rows ``A`` (6 x n) and right-hand side ``b`` (6)."""
    J = np.array(step.J, dtype=float)
    J[:3] /= length_scale
    return J * np.asarray(step.d_tau, dtype=float)[None, :], -J @ np.asarray(step.d_theta)


def identify(steps: Sequence[FixtureStep], length_scale: float = 1.0) -> StiffnessFit:
    """Least squares of eq. (S2) over every step: each joint's stiffness [N·m/rad].

    Raises:
        ValueError: fewer than one step per joint, or a joint the steps do not excite (its
            compliance is not determined), or a compliance that comes out non-positive.
    """
    if not steps:
        raise ValueError("no fixture steps")
    rows = [equations(s, length_scale) for s in steps]
    A = np.vstack([r[0] for r in rows])
    b = np.concatenate([r[1] for r in rows])
    n = A.shape[1]
    # Each column in units of its own size, so the condition number says what is determined.
    scale = np.linalg.norm(A, axis=0)
    if not np.all(scale > 0.0):
        idle = [int(i) + 1 for i in np.flatnonzero(~(scale > 0.0))]
        raise ValueError(f"the steps do not excite joint(s) {idle}")
    As = A / scale
    c_scaled, _, rank, sv = np.linalg.lstsq(As, b, rcond=None)
    if rank < n:
        raise ValueError(f"the steps determine {rank} of {n} compliances")
    c = c_scaled / scale
    if not np.all(c > 0.0):
        bad = [int(i) + 1 for i in np.flatnonzero(~(c > 0.0))]
        raise ValueError(
            f"joint(s) {bad} come out with a non-positive compliance: the tool is not held "
            "rigidly, or the readings are not at rest"
        )
    r = b - A @ c
    dof = max(A.shape[0] - n, 1)
    sigma2 = float(r @ r) / dof
    cov = sigma2 * np.linalg.inv(As.T @ As) / np.outer(scale, scale)
    c_std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    K = 1.0 / c
    return StiffnessFit(
        stiffness=K,
        stiffness_std=K * c_std / c,
        residual_rms=float(np.sqrt(np.mean(r**2))),
        condition=float(sv[0] / sv[-1]),
    )


def clamped_response(J: Array, stiffness: Array, d_theta: Array) -> tuple[Array, Array]:
    """What a clamped arm of joint stiffness K does when its motors step by ``d_theta``: the
    link-side motion d_q (in the null space of J) and the torque change d_tau = K (d_q - d_theta)
    at which the link side is in equilibrium with the fixture (N^T d_tau = 0, N spanning the
    null space). The forward model of (S1), for tests and for planning step sizes.
    """
    J = np.asarray(J, dtype=float)
    K = np.asarray(stiffness, dtype=float)
    _, s, Vt = np.linalg.svd(J)
    rank = int(np.sum(s > 1e-12 * s[0]))
    N = Vt[rank:].T  # n x (n - rank)
    if N.shape[1] == 0:
        return np.zeros_like(d_theta), -K * d_theta
    # N^T K (N s - d_theta) = 0
    coef = np.linalg.solve(N.T @ (K[:, None] * N), N.T @ (K * d_theta))
    d_q = N @ coef
    return d_q, K * (d_q - d_theta)
