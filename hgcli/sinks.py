"""Sinks of the control loop: the recording writer (rerun lives in ``hgcli.viz``)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hgcli.core.spatial import matrix_to_quat_wxyz
from hgcli.loop import Tick
from hgcli.plugin_api import Truth
from hgcli.recording import TRUTH_COLUMNS, RecordingWriter, columns

_NO_TRUTH = np.full(len(TRUTH_COLUMNS), np.nan)
_NO_HAND = np.full(6, np.nan)


def truth_values(truth: Truth | None) -> np.ndarray:
    """The :data:`~hgcli.recording.TRUTH_COLUMNS` of one tick: the true TCP position [m], its
    quaternion (w, x, y, z, w >= 0 as ``tcp_q*``) and the operator's wrench [N, N·m]; ``nan``
    for what the robot does not know."""
    if truth is None:
        return _NO_TRUTH
    q = np.asarray(truth.quat_base_tcp, dtype=float)
    # np.linalg.norm of a vector is the square root of its dot with itself: the same number.
    q = q / (math.sqrt(q.dot(q)) if q.ndim == 1 else np.linalg.norm(q))
    hand = _NO_HAND if truth.hand_wrench_base is None else truth.hand_wrench_base
    return np.concatenate([truth.p_base_tcp, q if q[0] >= 0 else -q, hand])


def tick_row(tick: Tick) -> np.ndarray:
    """One recording row (:func:`hgcli.recording.columns` of the arm's joints) from a tick.

    The row of the last tick asked for is kept, so that the sinks of one tick (the recording,
    rerun) build it once; a caller reads the row and never changes it."""
    global _last_row
    last = _last_row
    if last[0] is tick:
        return last[1]
    row = _make_row(tick)
    _last_row = (tick, row)
    return row


#: the tick :func:`tick_row` was last asked for, and its row
_last_row: tuple[Tick | None, np.ndarray] = (None, _NO_TRUTH)


def _make_row(tick: Tick) -> np.ndarray:
    r = tick.result
    kin = tick.kin
    R = kin.R_base_sensor
    hand_base = np.concatenate([R @ r.hand_in_sensor.force, R @ r.hand_in_sensor.torque])
    row = np.concatenate(
        [
            [tick.state.time, tick.compute_s, tick.period_s],
            tick.state.q,
            r.q_command,
            kin.p_base_tcp,
            matrix_to_quat_wxyz(kin.R_base_tcp),
            tick.sample.wrench.force,
            tick.sample.wrench.torque,
            r.hand_in_sensor.force,
            r.hand_in_sensor.torque,
            hand_base,
            [float(r.axis), float(int(r.rotation))],
            r.twist.linear,
            r.twist.angular,
            [
                r.sigma_min,
                r.speed_scale,
                1.0 if tick.sample.fresh else 0.0,
                1.0 if "record" in tick.state.events else 0.0,
            ],
            truth_values(tick.state.truth),
        ]
    )
    return row


class RecordingSink:
    """Writes every tick to ``recording.csv``."""

    def __init__(self, path: Path, meta: dict[str, Any], n_joints: int = 7) -> None:
        self.writer = RecordingWriter(path, meta, columns=columns(n_joints))
        self.path = path

    def write(self, tick: Tick) -> None:
        self.writer.write(tick_row(tick))

    def close(self) -> None:
        self.writer.close()
