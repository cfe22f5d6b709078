"""The viewer layouts, in code, so that the views open arranged.

Guiding: the 3D scene (robot, TCP frame, wrench arrows, commanded twist, path trace with its
nominal line) above the motion-group timeline on the left; the plots on the right (hand and
measured wrench, commanded twist, TCP displacement, joints against their limits, loop timing).
Calibration: the 3D scene with the pose set, the fit residuals per pose.
"""

from __future__ import annotations

from typing import Any

from hgcli.viz import scene

PLOT_WINDOW_S = 10.0  # time series show the last this many seconds [s]


def _whole_run(timeline: str = scene.TIME) -> Any:
    import rerun.blueprint as rrb

    return rrb.VisibleTimeRanges(timeline=timeline, start=rrb.TimeRangeBoundary.infinite(),
                                 end=rrb.TimeRangeBoundary.cursor_relative())


def _plot(name: str, origin: str, y_range: tuple[float, float] | None = None) -> Any:
    import rerun.blueprint as rrb

    return rrb.TimeSeriesView(
        name=name, origin=origin,
        axis_y=None if y_range is None else rrb.ScalarAxis(range=y_range),
        time_ranges=rrb.VisibleTimeRanges(
            timeline=scene.TIME,
            start=rrb.TimeRangeBoundary.cursor_relative(seconds=-PLOT_WINDOW_S),
            end=rrb.TimeRangeBoundary.cursor_relative()),
    )


def scene_view(name: str = "robot") -> Any:
    """The 3D view of ``world``: the trace shows the whole run up to the time cursor."""
    import rerun.blueprint as rrb

    return rrb.Spatial3DView(
        name=name, origin=scene.WORLD,
        overrides={scene.TRACE: _whole_run()},
        eye_controls=rrb.EyeControls3D(position=(1.25, -0.95, 0.75),
                                       look_target=(0.35, -0.05, 0.35), eye_up=(0.0, 0.0, 1.0)),
    )


def guide_blueprint() -> Any:
    """The layout of a guided run (live or replayed)."""
    import rerun.blueprint as rrb

    left = rrb.Vertical(
        scene_view(),
        rrb.StateTimelineView(name="motion group", origin=scene.GROUP),
        row_shares=[5, 1],
    )
    plots = rrb.Grid(
        _plot("hand wrench (compensated, sensor frame)", scene.WRENCH_HAND),
        _plot("measured wrench (sensor frame)", scene.WRENCH_MEASURED),
        _plot("commanded twist (base frame)", scene.TWIST),
        _plot("TCP displacement from start [mm]", scene.DISPLACEMENT),
        _plot("joints [% of half range, ±100 = limit]", scene.JOINTS_RANGE, (-100.0, 100.0)),
        _plot("loop timing [µs]", scene.TIMING),
        grid_columns=2,
    )
    return rrb.Blueprint(
        rrb.Horizontal(left, plots, column_shares=[1, 1]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )


def calibration_blueprint() -> Any:
    """The layout of a calibration: the pose set in 3D, residuals per pose, the fit."""
    import rerun.blueprint as rrb

    def per_pose(name: str, origin: str) -> Any:
        return rrb.TimeSeriesView(name=name, origin=origin, time_ranges=_whole_run(scene.POSE))

    return rrb.Blueprint(
        rrb.Horizontal(
            scene_view("robot and pose set"),
            rrb.Vertical(
                per_pose("force residual per pose [N]", scene.RESIDUALS_FORCE),
                per_pose("torque residual per pose [N·m]", scene.RESIDUALS_TORQUE),
                rrb.TextDocumentView(name="fit", origin=scene.CALIBRATION_REPORT),
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
