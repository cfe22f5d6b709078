"""Does the tool file match the tool on the flange? Two pure checks on the compensated wrench.

Before guiding: with the robot holding still and nobody touching the tool, the compensated
hand wrench (eq. (1)-(3)) must be zero within what the wrench source's noise and the dead-band
allow. A tool file for another tool, a sensor bias that drifted, or something touching the
tool all leave a wrench there, and the dead-band law (eq. (18)-(19)) would move the arm with
it.

During guiding: a hand is never perfectly steady. A hand wrench whose standard deviation over a
window stays near the sensor's noise while the tool keeps moving is an offset, not a hand (the
runaway of a wrong tool file: the arm sinks under the weight the file does not know).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: standard gravity [m/s^2]
G = 9.80665


@dataclass(frozen=True)
class RestCheck:
    """The result of :func:`check_at_rest`.

    Attributes:
        ok: the compensated wrench at rest is within both limits.
        reason: one line saying what is wrong and what to run ("" when ok).
        force_N, torque_Nm: norm of the mean compensated force [N] and moment [N·m].
        force_noise_N, torque_noise_Nm: the samples' standard deviation (norm over the axes).
        force_limit_N, torque_limit_Nm: the limits the means were held to.
        mass_error_kg: the mean force along gravity as a mass [kg] (positive: the tool is
            heavier than its file says); None without the gravity direction.
    """

    ok: bool
    reason: str
    force_N: float
    torque_Nm: float
    force_noise_N: float
    torque_noise_Nm: float
    force_limit_N: float
    torque_limit_Nm: float
    mass_error_kg: float | None = None


def check_at_rest(
    hand_wrenches: Array,
    force_deadband: float,
    torque_deadband: float,
    gravity_dir: Array | None = None,
    n_sigma: float = 6.0,
    deadband_fraction: float = 0.8,
    min_force_noise: float = 0.0,
    min_torque_noise: float = 0.0,
    calibrate: str = "hg calibrate",
) -> RestCheck:
    """Check the compensated wrenches of the first ticks at rest against noise and dead-band.

    The mean force ``|mean(f)|`` [N] must stay below
    ``max(n_sigma * sigma_f, deadband_fraction * f_r)``, and the mean moment likewise with
    ``tau_r``; ``sigma_f`` is the samples' standard deviation (norm over x, y, z), at least
    ``min_force_noise`` (the source's declared noise, when it has one). A wrench below the
    dead-band cannot start a motion by itself; the default fraction 0.8 keeps a fifth of it as
    margin. (Measured on the simulator with the right tool: 0.13 N, 0.001 N·m at rest for the
    flange sensor; for the joint-torque estimate, whose dead-band is 1 N·m, 0.05 to 0.92 N·m
    over 20 seeds with its joint offsets unknown, 0.01 to 0.11 N·m with them identified.)

    Args:
        hand_wrenches: (N, 6) compensated hand wrenches [N, N·m], any one frame (the means'
            norms and the standard deviations do not depend on it).
        force_deadband, torque_deadband: the law's thresholds f_r [N], tau_r [N·m] (eq. (18)).
        gravity_dir: unit vector of gravity in the wrenches' frame, to tell a wrong mass from
            a bias; None: not told apart.
        calibrate: the calibration command the advice names (with the run's wrench source).
        n_sigma: how many noise standard deviations a mean may reach.
        deadband_fraction: the fraction of the dead-band a mean may reach.
        min_force_noise, min_torque_noise: floors of the noise estimates [N, N·m].
    """
    w = np.asarray(hand_wrenches, dtype=float)
    if w.ndim != 2 or w.shape[1] != 6 or len(w) < 2:
        raise ValueError(f"expected (N >= 2, 6) wrenches, got shape {w.shape}")
    mean = w.mean(axis=0)
    std = w.std(axis=0)
    f, t = float(np.linalg.norm(mean[:3])), float(np.linalg.norm(mean[3:]))
    sf = max(float(np.linalg.norm(std[:3])), min_force_noise)
    st = max(float(np.linalg.norm(std[3:])), min_torque_noise)
    f_lim = max(n_sigma * sf, deadband_fraction * force_deadband)
    t_lim = max(n_sigma * st, deadband_fraction * torque_deadband)
    mass = None
    if gravity_dir is not None:
        g = np.asarray(gravity_dir, dtype=float)
        mass = float((mean[:3] @ g) / (G * np.linalg.norm(g)))
    ok = f <= f_lim and t <= t_lim
    reason = ""
    if not ok:
        what = (
            f"the compensated wrench at rest is {f:.2f} N, {t:.3f} N·m (limits {f_lim:.2f} N, "
            f"{t_lim:.3f} N·m; noise {sf:.3f} N, {st:.4f} N·m)"
        )
        along = mass is not None and abs(mass) * G > 0.8 * f and f > f_lim
        if along:
            assert mass is not None
            heavier = "heavier" if mass > 0 else "lighter"
            reason = (
                f"{what}: the tool weighs {abs(mass):.2f} kg {heavier} than the tool file says "
                "(another tool mounted?): give its file with --tool or identify it with "
                f"{calibrate}"
            )
        else:
            reason = (
                f"{what}: a drifted sensor bias, another tool, or something touching the tool: "
                f"run {calibrate} --bias-only (the bias) or {calibrate} (the tool)"
            )
    return RestCheck(ok, reason, f, t, sf, st, f_lim, t_lim, mass)


class SlidingMoments:
    """The mean and (population) standard deviation of the last ``window`` vectors pushed, per
    component, in O(1) a push: running sums of the values and of their squares, recomputed
    from the stored window once per ``window`` pushes so that rounding cannot accumulate.

    ``np.std`` of the whole window every tick costs O(window) (a 300 x 3 array at 1 kHz: the
    unattended-motion monitor's share of the tick was larger than the control law's). The sums
    are kept on Python floats: for a 3-vector a dozen numpy calls cost more than the arithmetic.
    """

    def __init__(self, window: int, size: int) -> None:
        if window < 1:
            raise ValueError("window must be at least 1")
        self._window = window
        self._size = size
        self._values: list[list[float]] = [[0.0] * size for _ in range(window)]
        self._sum = [0.0] * size
        self._sq = [0.0] * size
        self._next = 0
        self._count = 0

    @property
    def full(self) -> bool:
        """Whether ``window`` vectors have been pushed."""
        return self._count == self._window

    def push(self, value: Array) -> None:
        """Add one vector; once full, the oldest leaves."""
        new = np.asarray(value, dtype=float).tolist()
        if len(new) != self._size:
            raise ValueError(f"a vector of {len(new)} values for {self._size} components")
        i = self._next
        s, q = self._sum, self._sq
        if self._count == self._window:
            for k, old in enumerate(self._values[i]):
                s[k] -= old
                q[k] -= old * old
        else:
            self._count += 1
        self._values[i] = new
        for k, v in enumerate(new):
            s[k] += v
            q[k] += v * v
        self._next = (i + 1) % self._window
        if self._next == 0:  # once a window: the exact sums again
            rows = self._values
            self._sum = [sum(row[k] for row in rows) for k in range(self._size)]
            self._sq = [sum(row[k] * row[k] for row in rows) for k in range(self._size)]

    def mean(self) -> Array:
        """Per component, over the vectors in the window (at least one pushed)."""
        return np.array(self._mean())

    def std(self) -> Array:
        """Per component, ``np.std(window, axis=0)`` (ddof 0) up to rounding."""
        return np.array(self._std())

    def _mean(self) -> list[float]:
        n = self._count
        return [x / n for x in self._sum]

    def _std(self) -> list[float]:
        n = self._count
        out = []
        for x, xx in zip(self._sum, self._sq, strict=True):
            m = x / n
            d = xx / n - m * m
            out.append(math.sqrt(d) if d > 0.0 else (d if d != d else 0.0))  # nan stays nan
        return out


def _norm(values: list[float]) -> float:
    return math.sqrt(sum(v * v for v in values))


class UnattendedMotion:
    """Detects motion that no hand is causing: the tool moved more than ``max_distance`` [m]
    since the hand wrench last varied as a hand's does.

    Every tick, :meth:`update` takes the compensated hand force [N] and the TCP position [m].
    Over the last ``window`` ticks the force's standard deviation (norm over x, y, z) is taken;
    while it is at or above ``min_std`` [N] a hand is there and the anchor moves with the tool
    (the first ``window`` ticks leave the anchor where the run started).
    Once the tool is farther than ``max_distance`` from the anchor, :attr:`reason` names it.
    A human hand's tremor (8-12 Hz, about 0.5 N) is many times a flange sensor's noise (0.03
    to 0.05 N).

    With ``rest_force`` [N] (the translation dead-band), a hand must also have been *off*:
    the anchor moves only after the force has been below ``rest_force`` at least once. A hand
    takes hold of a tool at rest, so its push starts from nothing; the weight a wrong tool file
    leaves uncompensated is there from the first tick, and the tool's own shaking while it
    sinks (newtons, 0-40 Hz, measured) varies like a hand. Without this, a wrong tool with the
    tool check overridden re-anchored on that shaking and sank 48 mm past a 20 mm limit.
    """

    def __init__(
        self, max_distance: float, window: int, min_std: float, rest_force: float | None = None
    ) -> None:
        if window < 2:
            raise ValueError("window must be at least 2 ticks")
        self.max_distance = max_distance
        self.min_std = min_std
        self.rest_force = rest_force
        self._hands_off_seen = rest_force is None
        self._window = SlidingMoments(window, 3)
        self._anchor: list[float] | None = None
        self.reason: str | None = None
        self.distance = 0.0  # [m] from the anchor, last update

    def update(self, hand_force: Array, p_tcp: Array) -> str | None:
        """One tick; returns the reason once tripped (and keeps it), else None."""
        p = np.asarray(p_tcp, dtype=float).tolist()
        force = np.asarray(hand_force, dtype=float)
        self._window.push(force)
        if not self._hands_off_seen and self.rest_force is not None:
            self._hands_off_seen = _norm(force.tolist()) < self.rest_force
        if self._anchor is None:
            self._anchor = p
        self.distance = _norm([a - b for a, b in zip(p, self._anchor, strict=True)])
        if not self._window.full:
            return None  # not a window yet: no evidence either way, the anchor stays
        std = _norm(self._window._std())
        if std >= self.min_std and self._hands_off_seen:
            self._anchor = p
            self.distance = 0.0
        if self.reason is None and self.distance > self.max_distance:
            self.reason = self._trip_reason(std, _norm(self._window._mean()))
        return self.reason

    def _trip_reason(self, std: float, mean: float) -> str:
        """Why it tripped: the window's force std and mean [N] (norms over x, y, z)."""
        if self._hands_off_seen:
            why = (
                f"under a steady {mean:.2f} N hand force (std {std:.3f} N, below "
                f"{self.min_std:g} N: no hand varies this little)"
            )
        else:
            why = (
                f"under a {mean:.2f} N hand force that was never below "
                f"{self.rest_force:g} N since the start (no hand took hold of a tool "
                "at rest)"
            )
        return (
            f"unattended motion: the tool moved {1e3 * self.distance:.1f} mm (limit "
            f"{1e3 * self.max_distance:g} mm) {why}; a tool file that does not match the "
            "tool, or a drifted sensor bias: run hg calibrate --bias-only (the bias) or "
            "hg calibrate (the tool)"
        )


__all__ = ["G", "RestCheck", "SlidingMoments", "UnattendedMotion", "check_at_rest"]
