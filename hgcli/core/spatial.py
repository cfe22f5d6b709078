"""Small spatial algebra: skew matrices, rotation exponential and logarithm, wrench shifts."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

Vec3 = NDArray[np.float64]
Mat3 = NDArray[np.float64]


class Wrench(NamedTuple):
    """A force [N] and a moment [N·m], both in the same frame, moment about its origin."""

    force: Vec3
    torque: Vec3

    def as_array(self) -> NDArray[np.float64]:
        return np.concatenate([self.force, self.torque])

    @staticmethod
    def from_array(w: NDArray[np.float64]) -> Wrench:
        w = np.asarray(w, dtype=float)
        return Wrench(w[:3].copy(), w[3:6].copy())


class Twist(NamedTuple):
    """A linear velocity [m/s] and an angular velocity [rad/s] in the base frame."""

    linear: Vec3
    angular: Vec3

    def as_array(self) -> NDArray[np.float64]:
        return np.concatenate([self.linear, self.angular])


ZERO3 = np.zeros(3)


def cross(a: Vec3, b: Vec3) -> Vec3:
    """a x b for 3-vectors (numpy.cross is an order of magnitude slower on small arrays)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def norm(v: Vec3) -> float:
    """Euclidean norm of a small vector."""
    return float(np.sqrt(np.dot(v, v)))


def skew(v: Vec3) -> Mat3:
    """The matrix [v]x with [v]x u = v x u (the matrix of the paper's eq. (6))."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def exp_so3(omega: Vec3) -> Mat3:
    """Rotation matrix of the rotation vector ``omega`` [rad] (Rodrigues)."""
    theta = norm(omega)
    K = skew(omega)
    if theta < 1e-9:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(theta) / theta * K + (1.0 - np.cos(theta)) / theta**2 * K @ K


def log_so3(R: Mat3) -> Vec3:
    """Rotation vector [rad] of the rotation matrix ``R``; the inverse of :func:`exp_so3`."""
    cos_theta = min(1.0, max(-1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0))
    theta = float(np.arccos(cos_theta))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < 1e-6:
        return 0.5 * w
    if np.pi - theta < 1e-4:
        # Near pi: take the axis from the symmetric part.
        B = (R + np.eye(3)) / 2.0
        axis = np.sqrt(np.clip(np.diag(B), 0.0, None))
        k = int(np.argmax(axis))
        axis = B[k] / axis[k]
        axis /= np.linalg.norm(axis)
        if np.dot(axis, w) < 0:
            axis = -axis
        return theta * axis
    return theta / (2.0 * np.sin(theta)) * w


def rotation_angle(R: Mat3) -> float:
    """Angle [rad] of the rotation ``R``."""
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


def rpy_to_matrix(rpy: Vec3) -> Mat3:
    """Rotation from roll, pitch, yaw [rad] about fixed x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_quat_wxyz(R: Mat3) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z) with w >= 0 of the rotation matrix ``R``.

    Computed on Python floats (IEEE doubles, as numpy's scalars), the operations in the order of
    :func:`_matrix_to_quat_wxyz_numpy` and the normalisation by the square root of numpy's own
    dot: bit for bit its result, at a fraction of its cost on one matrix (it runs a few times a
    control tick). A matrix with a non-finite entry, or whose branch would take the root of a
    number <= 0, is left to the numpy form."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    t = r00 + r11 + r22
    if not math.isfinite(t):
        return _matrix_to_quat_wxyz_numpy(R)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s]
    elif r00 > r11 and r00 > r22:
        a = 1.0 + r00 - r11 - r22
        if not 0.0 < a < math.inf:
            return _matrix_to_quat_wxyz_numpy(R)
        s = math.sqrt(a) * 2
        q = [(r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s]
    elif r11 > r22:
        a = 1.0 + r11 - r00 - r22
        if not 0.0 < a < math.inf:
            return _matrix_to_quat_wxyz_numpy(R)
        s = math.sqrt(a) * 2
        q = [(r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s]
    else:
        a = 1.0 + r22 - r00 - r11
        if not 0.0 < a < math.inf:
            return _matrix_to_quat_wxyz_numpy(R)
        s = math.sqrt(a) * 2
        q = [(r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s]
    out = np.array(q)
    out /= math.sqrt(out.dot(out))  # np.linalg.norm of a vector: sqrt of its dot
    return out if out[0] >= 0 else -out


def _matrix_to_quat_wxyz_numpy(R: Mat3) -> NDArray[np.float64]:
    """:func:`matrix_to_quat_wxyz` on numpy scalars: its older form, and its answer for the
    matrices the float form hands over (a non-finite entry, a branch's root of a number <= 0)."""
    t = np.trace(R)
    if t > 0:
        s = np.sqrt(t + 1.0) * 2
        q = np.array(
            [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
        )
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = np.array(
            [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
        )
    elif R[1, 1] > R[2, 2]:
        s = np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = np.array(
            [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
        )
    else:
        s = np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = np.array(
            [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
        )
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_wxyz_to_matrix(q: NDArray[np.float64]) -> Mat3:
    """Rotation matrix of the unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def shift_moment(wrench: Wrench, point: Vec3) -> Wrench:
    """The same wrench with its moment taken about ``point`` (same frame) instead of the origin.

    tau_point = tau_origin - point x f.
    """
    return Wrench(wrench.force, wrench.torque - cross(point, wrench.force))


def rotate_wrench(R_a_b: Mat3, wrench_in_b: Wrench) -> Wrench:
    """Express a wrench given in frame b in frame a (same reference point)."""
    return Wrench(R_a_b @ wrench_in_b.force, R_a_b @ wrench_in_b.torque)
