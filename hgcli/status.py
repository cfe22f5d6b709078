"""The live status line of `hg guide` on a terminal: what the robot is doing, while it does it.

A sink of the control loop (:class:`hgcli.loop.Sink`). Every ``period_s`` of robot time it
rewrites one line: the active motion group, the commanded TCP speed, the hand force, the
distance moved, the largest deviation so far off the axis moved along most, the late ticks and
the keys that do something. :meth:`StatusLine.note` prints a line above it (a recorded
waypoint). The CLI switches it on only when stdout is a terminal.

:class:`CalibrationStatusLine` is `hg calibrate`'s: the pose being visited of how many, the
phase (moving, settling, measuring), the robot time done, and the residual of a fit to the
poses measured so far.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

if TYPE_CHECKING:
    from hgcli.loop import Tick

GROUPS = {-1: "-", 0: "x", 1: "y", 2: "z"}
ROTATIONS = {1: "tilt", 2: "spin"}


@dataclass(frozen=True)
class Status:
    """One status line's values. Lengths [mm], speed [mm/s], force [N]."""

    group: str
    speed_mm_s: float
    hand_force_n: float
    moved_mm: float
    deviation_mm: float
    late_ticks: int
    keys: str


def format_status(s: Status) -> str:
    """The line, units visible."""
    return (
        f"group {s.group:<6} speed {s.speed_mm_s:6.1f} mm/s  hand {s.hand_force_n:5.1f} N  "
        f"moved {s.moved_mm:7.2f} mm  off-axis {s.deviation_mm:6.3f} mm  late {s.late_ticks}"
        + (f"  |  {s.keys}" if s.keys else "")
    )


def enabled(stream: TextIO) -> bool:
    """Whether a live line belongs on ``stream``: a terminal, not a file or a pipe."""
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


class StatusLine:
    """Rewrites one line on ``stream`` every ``period_s`` of robot time.

    Args:
        stream: a terminal (stdout).
        period: the control period [s] (a tick later than 1.5 of it counts as late).
        keys: the hint of the keys that do something ("" for none).
        period_s: how often the line is rewritten [s of robot time].
    """

    def __init__(self, stream: TextIO, period: float, keys: str = "Ctrl-C: stop",
                 period_s: float = 0.1) -> None:
        self.stream = stream
        self.period = period
        self.keys = keys
        self.period_s = period_s
        self._p0: np.ndarray | None = None
        self._previous: np.ndarray | None = None
        self._moved = 0.0
        self._late = 0
        self._next = -np.inf
        self._width = 0
        self._points: list[np.ndarray] = []

    def write(self, tick: Tick) -> None:
        p = tick.kin.p_base_tcp
        if self._p0 is None:
            self._p0 = p.copy()
        if self._previous is not None:
            self._moved += float(np.linalg.norm(p - self._previous))
        self._previous = p.copy()
        if tick.number > 0 and tick.period_s > 1.5 * self.period:
            self._late += 1
        if tick.state.time < self._next:
            return
        self._next = tick.state.time + self.period_s
        self._points.append(p - self._p0)
        self._show(tick)

    def _show(self, tick: Tick) -> None:
        r = tick.result
        group, speed, force = "-", 0.0, 0.0
        if r is not None:
            group = ROTATIONS.get(int(r.rotation), GROUPS.get(int(r.axis), "-"))
            if group == "-" and np.any(r.twist.linear) and r.axis < 0 and int(r.rotation) == 0:
                group = "free" if np.linalg.norm(r.twist.linear) > 1e-4 else "-"
            speed = float(np.linalg.norm(r.twist.linear)) * 1e3
            force = float(np.linalg.norm(r.hand_in_sensor.force))
        d = np.array(self._points)
        main = int(np.argmax(np.abs(d[-1]))) if len(d) else 0
        off = [i for i in range(3) if i != main]
        deviation = float(np.abs(d[:, off]).max()) * 1e3 if len(d) else 0.0
        line = format_status(Status(group, speed, force, self._moved * 1e3, deviation,
                                    self._late, self.keys))
        pad = max(0, self._width - len(line))
        self._width = len(line)
        self.stream.write("\r" + line + " " * pad)
        self.stream.flush()

    def note(self, text: str) -> None:
        """A line above the status line (e.g. a recorded waypoint)."""
        self.stream.write("\r" + text.ljust(self._width) + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0


# -- hg calibrate ----------------------------------------------------------------------------

_PHASE = re.compile(r"^(?P<label>.*) \((?P<k>\d+)/(?P<n>\d+)\): (?P<phase>\w+)$")
PHASES = {"moving": "moving", "settling": "settling", "sampling": "measuring"}


@dataclass(frozen=True)
class CalibrationStatus:
    """One status line of `hg calibrate`. Robot time [s]; residual RMS [N, N·m] or None.

    Attributes:
        pose, poses: the pose being visited (1-based) and how many there are (0: planning).
        label: the pose's name.
        phase: planning, moving, settling, measuring or done.
        done_s, total_s: robot time done and in all.
        measured: poses measured so far.
        residual: RMS residual of a fit to the poses measured so far: (force [N], torque [N·m])
            for the wrench model, (joint torque [N·m],) for the joint model; None before
            there are enough poses for a fit.
    """

    pose: int
    poses: int
    label: str
    phase: str
    done_s: float
    total_s: float
    measured: int
    residual: tuple[float, ...] | None


def format_calibration_status(s: CalibrationStatus) -> str:
    """The line, units visible."""
    if s.residual is None:
        residual = "-"
    elif len(s.residual) == 2:
        residual = f"{s.residual[0]:.4f} N, {s.residual[1] * 1e3:.3f} mN·m"
    else:
        residual = f"{s.residual[0] * 1e3:.2f} mN·m"
    where = f"pose {s.pose}/{s.poses} {s.phase:<9}" if s.poses else f"{s.phase:<19}"
    return (f"{where}  robot time {s.done_s:5.1f}/{s.total_s:.1f} s  measured {s.measured}  "
            f"residual so far {residual}  |  Ctrl-C: stop")


def residual_so_far(measurements: Sequence[Any], model: str) -> tuple[float, ...] | None:
    """RMS residual of the model fitted to the poses measured so far (no acceptance checks):
    force [N] and torque [N·m] (wrench model), joint torque [N·m] (joint model); None with
    fewer than 3 poses or a fit that cannot be made yet."""
    from hgcli.calibration import fit
    from hgcli.core import payload
    from hgcli.core.compensation import STANDARD_GRAVITY

    if len(measurements) < 3 or model == "bias":
        return None
    try:
        if model == "joint":
            tau = np.array([m.tau_mean for m in measurements])
            sigma = fit.joint_sigma(measurements)
            est = payload.identify_joint_model(
                np.array([m.J_base_sensor for m in measurements]),
                np.array([m.R_base_sensor for m in measurements]), tau, sigma, STANDARD_GRAVITY)
            return (float(np.sqrt(np.mean(np.square(est.residuals)))),)
        g = np.array([m.gravity_in_sensor for m in measurements])
        w = np.array([m.wrench_mean for m in measurements])
        sigma = fit.wrench_sigma(measurements)
        r = np.asarray(payload.identify_wrench_model(g, w, sigma).residuals).reshape(-1, 6)
        return (float(np.sqrt(np.mean(np.square(r[:, :3])))),
                float(np.sqrt(np.mean(np.square(r[:, 3:])))))
    except (ValueError, np.linalg.LinAlgError):
        return None


class CalibrationStatusLine:
    """Rewrites one line on ``stream`` as `hg calibrate` goes: fed by the procedure's progress
    reports (:data:`hgcli.calibration.procedure.ProgressFn`) and by every pose measured.

    Args:
        stream: a terminal (stdout).
        model: ``wrench``, ``joint`` or ``bias`` (which fit the residual is of).
        period_s: how often the line is rewritten within one phase [s of robot time].
    """

    def __init__(self, stream: TextIO, model: str, period_s: float = 0.1) -> None:
        self.stream = stream
        self.model = model
        self.period_s = period_s
        self._width = 0
        self._shown: tuple[str, float] = ("", -np.inf)
        self._measured = 0
        self._residual: tuple[float, ...] | None = None

    def progress(self, done: float, total: float, what: str) -> None:
        m = _PHASE.match(what)
        if m is not None:
            pose, poses, label = int(m["k"]), int(m["n"]), m["label"]
            phase = PHASES.get(m["phase"], m["phase"])
        else:
            pose, poses, label, phase = 0, 0, "", what
        key = f"{pose}:{phase}"
        if key == self._shown[0] and done - self._shown[1] < self.period_s:
            return
        self._shown = (key, done)
        self._show(CalibrationStatus(pose, poses, label, phase, done, total, self._measured,
                                     self._residual))

    def measured(self, measurements: Sequence[Any]) -> None:
        """Every pose measured so far (called after each)."""
        self._measured = len(measurements)
        self._residual = residual_so_far(measurements, self.model)

    def _show(self, status: CalibrationStatus) -> None:
        line = format_calibration_status(status)
        pad = max(0, self._width - len(line))
        self._width = len(line)
        self.stream.write("\r" + line + " " * pad)
        self.stream.flush()

    def close(self) -> None:
        """End the line (the report is printed below it)."""
        if self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0
