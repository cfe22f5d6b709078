"""Batched rotation helpers for logging in columns (numpy only).

Rerun stores quaternions as (x, y, z, w); the recording stores them as (w, x, y, z).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def wxyz_to_xyzw(q: Array) -> Array:
    """Reorder N x 4 quaternions from (w, x, y, z) to (x, y, z, w)."""
    q = np.atleast_2d(q)
    return np.ascontiguousarray(q[:, [1, 2, 3, 0]])


def matrices_to_xyzw(R: Array) -> Array:
    """Unit quaternions (N x 4, x y z w, w >= 0) of N x 3 x 3 rotation matrices."""
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    # Squared magnitudes of each component; take the largest for the stable branch.
    sq = np.stack([1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22,
                   1 + m00 + m11 + m22], axis=1) / 4.0
    k = np.argmax(sq, axis=1)
    q = np.empty((len(R), 4))
    big = np.sqrt(np.maximum(sq[np.arange(len(R)), k], 1e-300))
    d = 4.0 * big
    r21_m_r12 = R[:, 2, 1] - R[:, 1, 2]
    r02_m_r20 = R[:, 0, 2] - R[:, 2, 0]
    r10_m_r01 = R[:, 1, 0] - R[:, 0, 1]
    r01_p_r10 = R[:, 0, 1] + R[:, 1, 0]
    r02_p_r20 = R[:, 0, 2] + R[:, 2, 0]
    r12_p_r21 = R[:, 1, 2] + R[:, 2, 1]
    cand = {
        0: np.stack([big, r01_p_r10 / d, r02_p_r20 / d, r21_m_r12 / d], axis=1),
        1: np.stack([r01_p_r10 / d, big, r12_p_r21 / d, r02_m_r20 / d], axis=1),
        2: np.stack([r02_p_r20 / d, r12_p_r21 / d, big, r10_m_r01 / d], axis=1),
        3: np.stack([r21_m_r12 / d, r02_m_r20 / d, r10_m_r01 / d, big], axis=1),
    }
    for i, value in cand.items():
        q[k == i] = value[k == i]
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def multiply_xyzw(a: Array, b: Array) -> Array:
    """Hamilton products a ⊗ b of (N x 4 or 4) quaternions in (x, y, z, w) order."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=1)


def rotate_xyzw(q: Array, v: Array) -> Array:
    """Vectors ``v`` (N x 3 or 3) rotated by the quaternions ``q`` (N x 4, x y z w)."""
    q = np.atleast_2d(q)
    v = np.broadcast_to(np.atleast_2d(v), (len(q), 3))
    u, w = q[:, :3], q[:, 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)
