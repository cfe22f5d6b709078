"""The arm's elastic joints, from what a real robot measures.

An LBR iiwa measures its joint positions on the motor side of an elastic transmission, and its
joint torque sensors are that elastic element (Chawda and Niemeyer, "Toward torque control of a
KUKA LBR iiwa for physical human-robot interaction", IROS 2017). So the link side, where the
tool really is, follows from two readings the robot does give:

    q_link = q_motor + tau / K                                                       (E1)

with ``tau`` the transmission torque (load on the link side) [N·m] and ``K`` the joint's
stiffness [N·m/rad]. The controller's K is an estimate: an error e in K / K_hat leaves an error
e * tau / K in q_link. Only its change along a guided path moves the tool off the line; the arm's
own weight changes slowly with the pose, so most of that error is a constant offset of the
absolute pose (see docs/control.md, "Where the tool really is").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def link_positions(q_motor: Array, tau_transmission: Array, stiffness: Array) -> Array:
    """Eq. (E1): the link-side joint positions [rad] from the motor side [rad], the
    transmission torques [N·m] and the joints' stiffness [N·m/rad]."""
    return np.asarray(q_motor, dtype=float) + np.asarray(tau_transmission, dtype=float) / stiffness


def lowpass_gain(cutoff_hz: float, dt: float) -> float:
    """The gain a of y += a (x - y): a first-order low-pass of ``cutoff_hz`` sampled every
    ``dt`` [s]."""
    return float(1.0 - np.exp(-2.0 * np.pi * cutoff_hz * dt))


def butterworth_coefficients(cutoff_hz: float, dt: float) -> tuple[float, float, float, float]:
    """The transition matrix ``Phi`` (row by row: p11, p12, p21, p22) of a second-order
    Butterworth low-pass of ``cutoff_hz`` sampled every ``dt`` [s], exact for an input held over
    the period (zero-order hold).

    The filter is y'' + 2 zeta w y' + w^2 y = w^2 u with w = 2 pi cutoff and zeta = 1 / sqrt(2)
    (maximally flat: no peak in its gain; a step overshoots by e^{-pi}, 4.3 %), its state
    x = (y, y'). With A its matrix, Phi = e^{A dt}
    = e^{-zeta w dt} (cos(w_d dt) I + sin(w_d dt) / w_d (A + zeta w I)), w_d = w sqrt(1 - zeta^2),
    and, since a held input u is the state (u, 0) at rest, one period is

        x_{k+1} = (u_k, 0) + Phi (x_k - (u_k, 0))                                         (E2)
    """
    w = 2.0 * np.pi * cutoff_hz
    zeta = 1.0 / np.sqrt(2.0)
    wd = w * np.sqrt(1.0 - zeta * zeta)
    decay = np.exp(-zeta * w * dt)
    c, s = np.cos(wd * dt), np.sin(wd * dt) / wd
    # A + zeta w I = [[zeta w, 1], [-w^2, -zeta w]]
    return (
        float(decay * (c + s * zeta * w)),
        float(decay * s),
        float(-decay * s * w * w),
        float(decay * (c - s * zeta * w)),
    )


def butterworth_step(
    y: Array, rate: Array, u: Array, phi: tuple[float, float, float, float]
) -> tuple[Array, Array]:
    """One period of eq. (E2) for each element of ``u``: the filtered value ``y`` and its rate
    of change ``rate`` after the input ``u`` was held for the period."""
    p11, p12, p21, p22 = phi
    e = y - u
    return u + p11 * e + p12 * rate, p21 * e + p22 * rate


def filtered_link_positions(
    q_motor: Array, tau_filtered: Array, tau_transmission: Array, stiffness: Array, gain: float
) -> tuple[Array, Array]:
    """Eq. (E1) with the deflection low-passed: ``q_motor + lowpass(tau) / K``.

    Fed back at full bandwidth, the link side is non-collocated: the transmission's resonance
    (about 10 Hz on an iiwa carrying its arm) sits inside the loop and a hold gain of 30 /s
    rings it up. Low-passed below the resonance, the estimate is the motor side at high
    frequency (collocated, stable) and the link side at low frequency (where the tool is).

    Returns:
        The estimate [rad] and the new filter state [N·m].
    """
    tau = np.asarray(tau_filtered) + gain * (np.asarray(tau_transmission) - tau_filtered)
    return link_positions(q_motor, tau, stiffness), tau
