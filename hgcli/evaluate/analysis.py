"""From a recording to its path-error result: the columns, the segments, the metrics."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hgcli.core import patherror as pe
from hgcli.errors import RecordingError
from hgcli.evaluate.nominal import NominalPath
from hgcli.recording import Recording

Array = NDArray[np.float64]

_W = ["fx", "fy", "fz", "tx", "ty", "tz"]


class NoMotionError(RecordingError):
    """The recording has no interval in which the TCP moved."""


@dataclass(frozen=True, eq=False)
class RunData:
    """The columns of a recording that the evaluation uses (base frame unless named).

    Attributes:
        t: [s]. p: TCP position N x 3 [m]. quat: TCP orientation N x 4 (w, x, y, z).
        hand_base: compensated hand wrench in the base frame N x 6 [N, N·m].
        hand_sensor, raw_sensor: compensated and raw wrench in the sensor frame N x 6.
        v, w: commanded twist N x 3 [m/s], [rad/s]. axis, rotation: the selected groups.
        codes: the active motion group of each tick (:func:`hgcli.core.patherror.group_codes`).
        tick_period, tick_compute: control-loop period and compute time [s].
    """

    t: Array
    p: Array
    quat: Array
    hand_base: Array
    hand_sensor: Array
    raw_sensor: Array
    v: Array
    w: Array
    axis: Array
    rotation: Array
    codes: NDArray[np.int_]
    tick_period: Array
    tick_compute: Array


def run_data(rec: Recording, params: pe.SegmentParams) -> RunData:
    """Extract and check the columns.

    Raises:
        RecordingError: a column is missing, a value is not finite, time does not increase.
    """
    if len(rec) == 0:
        raise RecordingError(f"{rec.path}: recording has no complete row")
    t = rec.time
    for name in ("t", "tcp_x", "tcp_y", "tcp_z", "tcp_qw", "tcp_qx", "tcp_qy", "tcp_qz"):
        bad = np.flatnonzero(~np.isfinite(rec[name]))
        if len(bad):
            raise RecordingError(f"{rec.path}: column {name} is not finite at row {bad[0] + 1}")
    back = np.flatnonzero(np.diff(t) <= 0)
    if len(back):
        raise RecordingError(
            f"{rec.path}: time does not increase at row {back[0] + 2} (t = {t[back[0] + 1]:g} s)"
        )
    v, w = rec.block("", ["vx", "vy", "vz"]), rec.block("", ["wx", "wy", "wz"])
    axis, rotation = rec["axis"], rec["rotation"]
    return RunData(
        t=t,
        p=rec.tcp_position,
        quat=rec.tcp_quaternion,
        hand_base=rec.block("hand_base_", _W),
        hand_sensor=rec.block("hand_", _W),
        raw_sensor=rec.block("raw_", _W),
        v=v,
        w=w,
        axis=axis,
        rotation=rotation,
        codes=pe.group_codes(axis, rotation, np.nan_to_num(v), np.nan_to_num(w), params),
        tick_period=rec["tick_period"],
        tick_compute=rec["tick_compute"],
    )


@dataclass(frozen=True)
class LoopTiming:
    """Control-loop timing [s]: the period between ticks and the compute time of a tick.

    ``overruns`` counts periods longer than 1.5 nominal periods.
    """

    nominal_period: float | None
    period_median: float
    period_p99: float
    period_max: float
    compute_median: float
    compute_p99: float
    compute_max: float
    overruns: int


def loop_timing(period: Array, compute: Array, rate_hz: float | None) -> LoopTiming:
    # The first period is measured from the loop's start, not from a previous tick.
    per = period[1:] if len(period) > 1 else period
    nominal = 1.0 / rate_hz if rate_hz else None
    over = int(np.count_nonzero(per > 1.5 * nominal)) if nominal else 0
    return LoopTiming(
        nominal,
        float(np.median(per)),
        float(np.percentile(per, 99)),
        float(np.max(per)),
        float(np.median(compute)),
        float(np.percentile(compute, 99)),
        float(np.max(compute)),
        over,
    )


@dataclass(frozen=True)
class WaypointReach:
    """How close the guided path came to a taught waypoint: distance [m] at time [s]."""

    name: str
    distance: float
    time: float


@dataclass(frozen=True, eq=False)
class PathError:
    """The evaluation of one recording.

    Attributes:
        name: a short run name (the run folder). path: the recording.
        meta: the recording's metadata. mode: precision, exclusive, free or unknown.
        rate_hz: the control rate, if recorded. translation_threshold: f_r [N], if recorded.
        nominal: the nominal file, None for auto.
        segments, hands_off: the motion segments and the hands-off intervals with their drift.
        waypoints: closest approach to each waypoint of a waypoints file.
        timing: control-loop timing. data: the columns. params: the thresholds used.
    """

    name: str
    path: Path
    meta: dict[str, Any]
    mode: str
    rate_hz: float | None
    translation_threshold: float | None
    nominal: NominalPath | None
    segments: tuple[pe.SegmentMetrics, ...]
    hands_off: tuple[pe.DriftMetrics, ...]
    waypoints: tuple[WaypointReach, ...]
    timing: LoopTiming
    data: RunData
    params: pe.SegmentParams

    @property
    def main(self) -> pe.SegmentMetrics:
        """The segment with the longest path."""
        return max(self.segments, key=lambda s: s.path_length)

    @property
    def max_deviation(self) -> float:
        """The largest deviation from the nominal over all segments [m]."""
        return max(s.deviation.max_norm for s in self.segments)

    @property
    def rms_deviation(self) -> float:
        """RMS of the deviation over all samples of all segments [m]."""
        off = np.vstack([s.projection.offset for s in self.segments])
        return float(np.sqrt(np.mean(np.sum(off**2, axis=1))))

    @property
    def max_drift(self) -> float | None:
        return max((h.max_norm for h in self.hands_off), default=None)


def _get(meta: dict[str, Any], *keys: str) -> Any:
    for k in keys:
        if not isinstance(meta, dict) or k not in meta:
            return None
        meta = meta[k]
    return meta


def run_name(path: Path) -> str:
    """``runs/<stamp>-guide/recording.csv`` -> ``<stamp>-guide``; other files: their stem."""
    path = Path(path)
    return path.parent.name if path.name == "recording.csv" and path.parent.name else path.stem


def analyze(
    rec: Recording,
    nominal: NominalPath | None = None,
    params: pe.SegmentParams | None = None,
    name: str | None = None,
) -> PathError:
    """Segment a recording and measure each segment against the nominal path (None: auto).

    Raises:
        RecordingError: bad columns or values (see :func:`run_data`).
        NoMotionError: the TCP never moved.
    """
    params = params or pe.SegmentParams()
    d = run_data(rec, params)
    intervals = pe.motion_segments(d.t, d.p, d.quat, params)
    if not intervals:
        peak = float(np.max(pe.tcp_speed(d.t, d.p, params.smooth))) if len(d.t) > 1 else 0.0
        raise NoMotionError(
            f"{rec.path}: no motion to evaluate (peak TCP speed {peak * 1e3:.3g} mm/s, a segment "
            f"needs {params.speed_on * 1e3:g} mm/s for {params.min_motion:g} s)"
        )
    geometry = nominal.geometry if nominal is not None else None
    segments = tuple(
        pe.segment_metrics(d.t, d.p, d.quat, d.codes, iv, params, geometry) for iv in intervals
    )
    hands_off = tuple(
        pe.drift_metrics(d.t, d.p, d.quat, iv)
        for iv in pe.hands_off_intervals(d.t, d.hand_base[:, :3], d.hand_base[:, 3:], params)
    )
    reach: tuple[WaypointReach, ...] = ()
    if nominal is not None and nominal.waypoint_positions is not None:
        dist, where = pe.closest_approach(d.p, nominal.waypoint_positions)
        reach = tuple(
            WaypointReach(n, float(r), float(d.t[k]))
            for n, r, k in zip(nominal.waypoint_names, dist, where, strict=True)
        )
    rate = _get(rec.meta, "rate_hz")
    rate = float(rate) if isinstance(rate, (int, float)) and rate > 0 else None
    thr = _get(rec.meta, "guide", "translation", "threshold")
    return PathError(
        name=name or run_name(rec.path),
        path=rec.path,
        meta=rec.meta,
        mode=str(_get(rec.meta, "guide", "mode") or "unknown"),
        rate_hz=rate,
        translation_threshold=float(thr) if isinstance(thr, (int, float)) else None,
        nominal=nominal,
        segments=segments,
        hands_off=hands_off,
        waypoints=reach,
        timing=loop_timing(d.tick_period, d.tick_compute, rate),
        data=d,
        params=params,
    )
