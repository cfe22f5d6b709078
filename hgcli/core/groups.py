"""The three motion groups of the paper, eq. (4) and (7)-(11).

1st group: translate along the one base axis with the largest hand-force component (eq. (4)).
2nd group ("tilt"): rotate the tool axis, driven by the moment in the tool's xy plane
(eq. (7), (8)).
3rd group ("spin"): rotate about the tool axis, driven by the moment along it (eq. (9), (10)).
Only one of the 2nd and 3rd groups acts at a time, the larger one (eq. (11)).

The paper's selection uses strict inequalities; an exact tie selects nothing. Hysteresis
(``hysteresis`` > 0) keeps the current choice until a rival exceeds it by that ratio, so two
nearly equal components do not make the selection chatter.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

from hgcli.core.spatial import ZERO3, Mat3, Vec3, norm

_XY = np.diag([1.0, 1.0, 0.0])


class Rotation(IntEnum):
    """Which rotation group is selected (eq. (11))."""

    NONE = 0
    TILT = 1
    SPIN = 2


NO_AXIS = -1


class TranslationCommand(NamedTuple):
    """Eq. (4): the force command f [N] in the base frame and the selected axis (0, 1, 2 or -1)."""

    force: Vec3
    axis: int


class RotationCommand(NamedTuple):
    """Eq. (11): the moment command m [N·m] in the base frame and the selected group."""

    moment: Vec3
    group: Rotation


def select_translation(
    force_in_base: Vec3, previous_axis: int = NO_AXIS, hysteresis: float = 0.0
) -> TranslationCommand:
    """Eq. (4): keep only the largest component of the hand force f^b.

    Args:
        force_in_base: the hand force f^b in the base frame [N] (eq. (3)).
        previous_axis: the axis selected at the previous tick, for hysteresis.
        hysteresis: a rival axis takes over only if |f_rival| > (1 + hysteresis) |f_previous|.
    """
    magnitudes = np.abs(force_in_base)
    ax, ay, az = magnitudes
    if ax > ay and ax > az:
        axis = 0
    elif ay > ax and ay > az:
        axis = 1
    elif az > ax and az > ay:
        axis = 2
    else:
        axis = NO_AXIS
    if hysteresis > 0.0 and previous_axis != NO_AXIS and axis != previous_axis:
        if axis == NO_AXIS or magnitudes[axis] <= (1.0 + hysteresis) * magnitudes[previous_axis]:
            axis = previous_axis
    command = np.zeros(3)
    if axis != NO_AXIS:
        command[axis] = force_in_base[axis]
    return TranslationCommand(command, axis)


def split_moment(moment_in_sensor: Vec3, R_base_sensor: Mat3) -> tuple[Vec3, Vec3]:
    """Eq. (7)-(10): the tilt moment m_xy and the spin moment m_z, both in the base frame.

    m_xy^e = diag(1, 1, 0) m^e (eq. (7)), m_xy = R_e^b m_xy^e (eq. (8)),
    m_z^e = m^e - m_xy^e (eq. (9)), m_z = R_e^b m_z^e (eq. (10)).
    """
    m_xy_e = _XY @ moment_in_sensor
    m_z_e = moment_in_sensor - m_xy_e
    return R_base_sensor @ m_xy_e, R_base_sensor @ m_z_e


def select_rotation(
    m_xy: Vec3, m_z: Vec3, previous: Rotation = Rotation.NONE, hysteresis: float = 0.0
) -> RotationCommand:
    """Eq. (11): the larger of the tilt and spin moments, in the base frame [N·m]."""
    n_xy, n_z = norm(m_xy), norm(m_z)
    if n_xy > n_z:
        group = Rotation.TILT
    elif n_z > n_xy:
        group = Rotation.SPIN
    else:
        group = Rotation.NONE
    if hysteresis > 0.0 and previous != Rotation.NONE and group != previous:
        kept, rival = (n_xy, n_z) if previous == Rotation.TILT else (n_z, n_xy)
        if rival <= (1.0 + hysteresis) * kept:
            group = previous
    if group == Rotation.TILT:
        return RotationCommand(m_xy, group)
    if group == Rotation.SPIN:
        return RotationCommand(m_z, group)
    return RotationCommand(ZERO3.copy(), group)
