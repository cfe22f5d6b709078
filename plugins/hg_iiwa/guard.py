"""The target guard: may this joint command be sent? Pure numpy: no socket, no clock.

A target ``q`` [rad] passes when it has one finite value per joint, lies inside every joint
range less a margin, ``q_min + m <= q <= q_max - m``, and moves no joint faster than a fraction
of its speed limit over one command period ``dt`` [s] from the last target sent,
``|q - q_last| <= f * qdot_max * dt``. The ranges and speed limits come from the robot model
(:func:`hgcli.api.read_robot_model`). The answer is the reason in one line, or None.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import isfinite

import numpy as np
from numpy.typing import NDArray

from hgcli.api import RobotModel

Array = NDArray[np.float64]

__all__ = ["TargetGuard"]


@dataclass(frozen=True)
class TargetGuard:
    """The bounds a joint target must respect.

    Attributes:
        joint_names: the joints, in order (named in the reasons).
        q_min, q_max: the allowed ranges [rad], margin included.
        qdot_max: the allowed joint speeds [rad/s], fraction included.
        margin_deg: the margin inside the model's ranges [deg] (named in the reasons).
    """

    joint_names: tuple[str, ...]
    q_min: Array
    q_max: Array
    qdot_max: Array
    margin_deg: float = 0.0
    #: (dt, [(q_min, q_max, qdot_max * dt), ...]) as Python floats: the pass test of
    #: :meth:`check` on 7 values is faster in plain Python than in numpy calls.
    _bounds: list[tuple[float, list[tuple[float, float, float]]]] = field(
        default_factory=list, init=False, repr=False, compare=False)

    @classmethod
    def from_model(cls, model: RobotModel, margin_deg: float = 0.0,
                   speed_fraction: float = 1.0) -> TargetGuard:
        """Ranges shrunk by ``margin_deg`` [deg] on each side; speeds times ``speed_fraction``."""
        margin = np.deg2rad(margin_deg)
        limits = model.limits
        return cls(model.joint_names, limits.q_min + margin, limits.q_max - margin,
                   limits.qdot_max * speed_fraction, margin_deg)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def check(self, q: Array, last: Array | None, dt: float) -> str | None:
        """Why ``q`` [rad] must not be sent, or None.

        Args:
            q: the joint target [rad].
            last: the last target sent [rad], or None (no speed check).
            dt: the command period [s].
        """
        q = np.asarray(q, dtype=float)
        if q.ndim == 1 and self._passes(q.tolist(), last, dt):
            return None
        return self._reason(q, last, dt)

    def _passes(self, q: list[float], last: Array | None, dt: float) -> bool:
        """Whether ``q`` passes, in plain float arithmetic (the same IEEE operations as the
        numpy form of :meth:`_reason`, which says why not)."""
        cache = self._bounds
        if not cache or cache[0][0] != dt:
            steps = (self.qdot_max * dt).tolist()
            limits = zip(self.q_min.tolist(), self.q_max.tolist(), steps, strict=False)
            cache[:] = [(dt, list(limits))]
        bounds = cache[0][1]
        if len(q) != len(bounds):
            return False
        if last is None:
            for x, (lo, hi, _) in zip(q, bounds, strict=False):
                if not (lo <= x <= hi and isfinite(x)):
                    return False
            return True
        previous = last.tolist() if isinstance(last, np.ndarray) else list(last)
        if len(previous) != len(q):
            return False
        for x, p, (lo, hi, step) in zip(q, previous, bounds, strict=False):
            if not (lo <= x <= hi and abs(x - p) <= step and isfinite(x)):
                return False
        return True

    def _reason(self, q: Array, last: Array | None, dt: float) -> str | None:
        """The numpy form of :meth:`check` (the reason, in one line)."""
        if q.shape != (self.n_joints,) or not np.isfinite(q).all():
            return (f"joint command must be {self.n_joints} finite values [rad], "
                    f"got {q.tolist()}")
        in_range = (q >= self.q_min).all() and (q <= self.q_max).all()
        if in_range and (last is None or (np.abs(q - last) <= self.qdot_max * dt).all()):
            return None
        outside = np.flatnonzero((q < self.q_min) | (q > self.q_max))
        names = self.joint_names
        if outside.size:
            i = int(outside[0])
            return (f"joint command {names[i]} = {np.degrees(q[i]):.2f} deg is outside "
                    f"[{np.degrees(self.q_min[i]):.1f}, {np.degrees(self.q_max[i]):.1f}] deg "
                    f"(joint range less {self.margin_deg:g} deg)")
        assert last is not None
        speed = np.abs(q - last) / dt
        i = int(np.flatnonzero(speed > self.qdot_max)[0])
        return (f"joint command {names[i]} moves {np.degrees(abs(q[i] - last[i])):.3f} deg "
                f"in {dt * 1e3:g} ms: {np.degrees(speed[i]):.0f} deg/s > "
                f"{np.degrees(self.qdot_max[i]):.0f} deg/s")
