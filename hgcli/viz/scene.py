"""What the viewer shows, by name: entity paths, timelines, arrow scales, motion-group colours.

Shared by the live sink, the replay and the blueprint, so that they agree. No rerun import.

The 3D scene is in the robot's base frame under ``world``; plots are top-level entities.
"""

from __future__ import annotations

from hgcli.core.groups import NO_AXIS, Rotation

# Timelines.
TIME = "time"  # the robot's clock [s] (duration timeline)
TICK = "tick"  # control tick index (sequence timeline)
POSE = "pose"  # calibration pose index (sequence timeline)

# 3D scene, base frame.
WORLD = "world"
ROBOT = "world/robot"  # one child per model body, posed over time; geometry static below it
TOOL_COM = "world/robot/tool/com"  # the tool's centre of mass (static, in the flange frame)
TCP = "world/tcp"  # TCP pose over time, with axes
SENSOR = "world/sensor"  # F/T sensor pose over time
WRENCH_MEASURED_ARROWS = "world/sensor/wrench/measured"  # raw wrench, sensor frame
WRENCH_HAND_ARROWS = "world/sensor/wrench/hand"  # compensated hand wrench, sensor frame
TWIST_ARROWS = "world/twist"  # commanded twist at the TCP, base frame
TRACE = "world/path/trace"  # TCP positions, one point per tick, coloured by motion group
NOMINAL = "world/path/nominal"  # straight line from the start along the guided axis
CALIBRATION_POSES = "world/calibration/poses"  # TCP of every calibration pose (static)

# Plots.
WRENCH_MEASURED = "wrench/measured"  # fx fy fz [N], tx ty tz [N·m], sensor frame
WRENCH_HAND = "wrench/hand"  # the same after gravity and bias compensation
GROUP = "control/group"  # state timeline: the active motion group, on every change
SELECTION = "control/selection"  # axis (-1 none, 0 x, 1 y, 2 z) and rotation (0, 1 tilt, 2 spin)
TWIST = "control/twist"  # vx vy vz [mm/s], wx wy wz [deg/s], base frame
JOINTS_RANGE = "joints/range"  # position as % of the half range: ±100 % is the limit
JOINTS_POSITION = "joints/position"  # [deg]
TIMING = "timing"  # compute and period of the tick [µs]
DISPLACEMENT = "path/displacement"  # TCP position minus the start, base frame [mm]
RESIDUALS_FORCE = "calibration/residuals/force"  # [N] per pose
RESIDUALS_TORQUE = "calibration/residuals/torque"  # [N·m] per pose
CALIBRATION_REPORT = "calibration/report"  # the fit as text

WRENCH_SERIES = ("fx [N]", "fy [N]", "fz [N]", "tx [N·m]", "ty [N·m]", "tz [N·m]")
TWIST_SERIES = ("vx [mm/s]", "vy [mm/s]", "vz [mm/s]", "wx [deg/s]", "wy [deg/s]", "wz [deg/s]")
TIMING_SERIES = ("compute [µs]", "period [µs]")
DISPLACEMENT_SERIES = ("x [mm]", "y [mm]", "z [mm]")
SELECTION_SERIES = ("axis", "rotation")

# Arrow lengths in the 3D view.
FORCE_SCALE = 0.01  # [m/N]: 10 N is a 10 cm arrow
TORQUE_SCALE = 0.2  # [m/(N·m)]: 1 N·m is a 20 cm arrow
LINEAR_SPEED_SCALE = 2.0  # [m/(m/s)]: 50 mm/s is a 10 cm arrow
ANGULAR_SPEED_SCALE = 0.2  # [m/(rad/s)]

RGB = tuple[int, int, int]
AXIS_COLORS: dict[int, RGB] = {0: (230, 60, 60), 1: (60, 200, 80), 2: (70, 120, 240)}
ROTATION_COLORS: dict[int, RGB] = {int(Rotation.TILT): (245, 160, 30),
                                   int(Rotation.SPIN): (180, 90, 220)}
HOLD_COLOR: RGB = (150, 150, 150)
MEASURED_COLOR: RGB = (200, 200, 200)
TORQUE_COLOR: RGB = (90, 220, 220)
NOMINAL_COLOR: RGB = (255, 255, 255)
#: The nominal line is a wide translucent white band, the TCP trace narrow dots coloured by
#: motion group on top of it: with the trace within a tenth of a millimetre of the line (the
#: precision mode's case), both stay visible in the default view, the band around the dots.
NOMINAL_RGBA: tuple[int, int, int, int] = (*NOMINAL_COLOR, 90)
NOMINAL_RADIUS = 0.003  # [m]
SERIES_COLORS: tuple[RGB, ...] = ((230, 60, 60), (60, 200, 80), (70, 120, 240),
                                  (245, 160, 30), (180, 90, 220), (90, 220, 220),
                                  (230, 230, 90))


def group_name(axis: int, rotation: int) -> str:
    """The motion group in words: "translate y", "tilt", "translate x + spin" or "hold"."""
    parts = []
    if axis != NO_AXIS:
        parts.append(f"translate {'xyz'[axis]}")
    if rotation != int(Rotation.NONE):
        parts.append(Rotation(rotation).name.lower())
    return " + ".join(parts) if parts else "hold"


def group_color(axis: int, rotation: int) -> RGB:
    """The colour of a motion group: the translation axis's, the rotation's, their mean when
    both act, grey on hold."""
    if axis != NO_AXIS and rotation in ROTATION_COLORS:
        a, r = AXIS_COLORS[axis], ROTATION_COLORS[rotation]
        return (a[0] + r[0]) // 2, (a[1] + r[1]) // 2, (a[2] + r[2]) // 2
    if axis != NO_AXIS:
        return AXIS_COLORS[axis]
    return ROTATION_COLORS.get(rotation, HOLD_COLOR)


def all_groups() -> list[tuple[int, int]]:
    """Every (axis, rotation) pair the controller can select."""
    return [(a, int(r)) for r in Rotation for a in (NO_AXIS, 0, 1, 2)]


def body_path(body: str) -> str:
    return f"{ROBOT}/{body}"
