"""Path-error metrics on synthetic paths with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from hgcli.core import patherror as pe
from hgcli.core.spatial import exp_so3, matrix_to_quat_wxyz
from hgcli.evaluate.analysis import analyze
from hgcli.evaluate.synthetic import push_profile, recording_from_path

PARAMS = pe.SegmentParams()
A = 0.09e-3  # the paper's 0.09 mm
L = 0.25  # over 250 mm


def bump(s: np.ndarray, centre: float, amplitude: float, width: float) -> np.ndarray:
    return amplitude * np.exp(-0.5 * ((s - centre) / width) ** 2)


def test_line_with_a_known_bump_gives_its_amplitude() -> None:
    t, s = push_profile(L, 0.05)
    width = 0.01
    p = np.column_stack([0.5 + bump(s, 0.125, A, width), s, np.full_like(s, 0.4)])
    res = analyze(recording_from_path(t, p, axis=1))
    (seg,) = res.segments
    assert seg.guided_axis == 1
    assert seg.groups == ("y",)
    dv = seg.deviation
    # The sampled maximum is within the bump's curvature of the true one.
    assert dv.max_abs[0] == pytest.approx(A, rel=1e-4)
    assert dv.max_abs[1] == 0.0 and dv.max_abs[2] == pytest.approx(0.0, abs=1e-15)
    assert dv.max_norm == pytest.approx(A, rel=1e-4)
    assert p[seg.interval.start + dv.at_max, 1] == pytest.approx(0.125, abs=1e-4)
    assert abs(dv.final[0]) < 1e-12
    # RMS over the segment: the bump's energy over the (time-sampled) segment.
    sl = slice(seg.interval.start, seg.interval.stop)
    expected_rms = np.sqrt(np.mean((p[sl, 0] - p[seg.interval.start, 0]) ** 2))
    assert dv.rms[0] == pytest.approx(expected_rms, rel=1e-12)
    assert seg.path_length == pytest.approx(L, rel=2e-3)  # the bump adds length, the rests none
    assert seg.orientation_max == pytest.approx(0.0, abs=1e-12)
    assert seg.switches == 0
    assert seg.peak_speed == pytest.approx(0.05, rel=0.01)


def test_rotated_line_against_a_file_line() -> None:
    """A path along a diagonal with a known bump across it, against the diagonal nominal."""
    t, s = push_profile(L, 0.05)
    u = np.array([np.cos(np.radians(30)), np.sin(np.radians(30)), 0.0])
    n = np.array([-u[1], u[0], 0.0])
    start = np.array([0.4, -0.1, 0.3])
    p = start + s[:, None] * u + bump(s, 0.1, A, 0.01)[:, None] * n
    nominal = pe.Polyline(np.vstack([start, start + L * u]))
    proj = nominal.project(p)
    assert np.max(np.linalg.norm(proj.offset, axis=1)) == pytest.approx(A, rel=1e-4)
    np.testing.assert_allclose(
        np.max(np.abs(proj.offset), axis=0), A * np.abs(n), rtol=1e-4, atol=1e-15
    )
    np.testing.assert_allclose(proj.along, s, atol=1e-9)
    # An unbounded line gives the same cross-track error.
    line = pe.Line(start, u).project(p)
    np.testing.assert_allclose(line.offset, proj.offset, atol=1e-15)


def test_noisy_line_rms_is_the_noise() -> None:
    rng = np.random.default_rng(7)
    t, s = push_profile(L, 0.05, rest=0.0, ramp=0.05)
    sigma = 5e-6
    noise = rng.normal(0.0, sigma, size=(len(s), 2))
    p = np.column_stack([noise[:, 0], s, noise[:, 1]])
    stats = pe.deviation_stats(pe.auto_line(np.zeros(3), 1).project(p).offset)
    # 5000 samples: the RMS estimate is within a few percent of sigma.
    assert stats.rms[0] == pytest.approx(sigma, rel=0.05)
    assert stats.rms[2] == pytest.approx(sigma, rel=0.05)
    assert stats.rms[1] == 0.0
    assert 3 * sigma < stats.max_abs[0] < 5 * sigma
    assert stats.rms_norm == pytest.approx(np.sqrt(2) * sigma, rel=0.05)


def test_plane_deviation_is_the_height_above_it() -> None:
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, size=(200, 3))
    normal = np.array([0.0, 0.6, 0.8])
    proj = pe.Plane(np.array([0.0, 0.0, 0.1]), normal).project(p)
    h = (p - [0.0, 0.0, 0.1]) @ normal
    np.testing.assert_allclose(np.linalg.norm(proj.offset, axis=1), np.abs(h), atol=1e-12)
    np.testing.assert_allclose((proj.closest - [0.0, 0.0, 0.1]) @ normal, 0.0, atol=1e-12)


def test_polyline_corner_and_clamped_ends() -> None:
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.1, 0.0]])
    q = np.array(
        [
            [0.05, 0.001, 0.0],  # 1 mm off the first piece
            [0.101, 0.05, 0.0],  # 1 mm off the second piece
            [-0.002, 0.0, 0.0],  # 2 mm before the start: clamped
            [0.1, 0.1, 0.003],
        ]
    )  # 3 mm above the end
    proj = pe.Polyline(pts).project(q)
    np.testing.assert_allclose(
        np.linalg.norm(proj.offset, axis=1), [1e-3, 1e-3, 2e-3, 3e-3], atol=1e-12
    )
    np.testing.assert_allclose(proj.along, [0.05, 0.15, 0.0, 0.2], atol=1e-12)


def test_waypoint_orientation_is_interpolated() -> None:
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    q1 = matrix_to_quat_wxyz(exp_so3(np.array([0.0, 0.0, 0.2])))
    proj = pe.Polyline(pts, np.vstack([q0, q1])).project(np.array([[0.05, 0.0, 0.0]]))
    assert pe.rotation_angles(proj.quat_ref)[0] == pytest.approx(0.1, abs=1e-12)


def _q(rotvec: list[float]) -> np.ndarray:
    return matrix_to_quat_wxyz(exp_so3(np.asarray(rotvec, dtype=float)))


def test_orientation_deviation_swing_and_twist() -> None:
    ref = _q([0.3, -0.2, 0.5])
    spin = _q([0.0, 0.0, 0.4])  # about the tool z axis
    tilt = _q([np.radians(2.0), 0.0, 0.0])  # the tool axis tilts by 2 deg
    q = pe.quat_multiply(ref, pe.quat_multiply(tilt, spin))[None, :]
    assert pe.orientation_deviation(q, ref, allow_spin=True)[0] == pytest.approx(
        np.radians(2.0), abs=1e-12
    )
    assert pe.orientation_deviation(q, ref, allow_tilt=True)[0] == pytest.approx(0.4, abs=1e-12)
    full = pe.orientation_deviation(q, ref)[0]
    assert full > 0.4
    assert pe.orientation_deviation(q, ref, allow_tilt=True, allow_spin=True) is None


def test_segments_and_hands_off_of_a_two_move_run() -> None:
    rate = 1000.0
    t = np.arange(0.0, 6.0, 1.0 / rate)
    p = np.zeros((len(t), 3))
    y_move = (t >= 1.0) & (t < 2.0)
    x_move = (t >= 3.0) & (t < 4.0)
    p[:, 1] = np.cumsum(np.where(y_move, 0.05, 0.0)) / rate
    p[:, 0] = np.cumsum(np.where(x_move, 0.03, 0.0)) / rate
    force = np.zeros((len(t), 3))
    force[(t >= 0.9) & (t < 2.0), 1] = 8.0
    force[(t >= 2.9) & (t < 4.0), 0] = 8.0
    segs = pe.motion_segments(t, p, np.tile([1.0, 0, 0, 0], (len(t), 1)), PARAMS)
    assert len(segs) == 2
    for iv, (a, b) in zip(segs, [(1.0, 2.0), (3.0, 4.0)], strict=True):
        assert t[iv.start] == pytest.approx(a, abs=PARAMS.smooth)
        assert t[iv.stop - 1] == pytest.approx(b, abs=PARAMS.smooth)
    off = pe.hands_off_intervals(t, force, np.zeros_like(force), PARAMS)
    assert [(round(t[iv.start], 3), round(t[iv.stop - 1], 3)) for iv in off] == [
        (0.0, 0.899),
        (2.0, 2.899),
        (4.0, 5.999),
    ]


def test_motion_groups_and_switches() -> None:
    axis = np.array([1, 1, 1, 1, 0, 0, 2, 1])
    rot = np.array([0, 0, 0, 1, 1, 0, 0, 0])
    v = np.zeros((8, 3))
    v[[0, 1, 3], 1] = 0.01
    v[[4, 5], 0] = 0.01
    v[7, 1] = 0.01
    w = np.zeros((8, 3))
    w[[3, 4], 0] = 0.1
    codes = pe.group_codes(axis, rot, v, w, PARAMS)
    names = [pe.group_name(int(c)) for c in codes]
    assert names == ["y", "y", "idle", "y+tilt", "x+tilt", "x", "idle", "y"]
    assert pe.count_switches(codes) == 4  # y -> y+tilt -> x+tilt -> x -> y
    free = pe.group_codes(
        np.full(3, -1), np.zeros(3), np.array([[0.01, 0, 0]] * 3), np.zeros((3, 3)), PARAMS
    )
    assert [pe.group_name(int(c)) for c in free] == ["free"] * 3
    assert pe.group_label(1, 0) == "y" and pe.group_label(-1, 2) == "spin"
    assert pe.group_label(-1, 0) == "none" and pe.group_label(2, 1) == "z+tilt"


def test_free_run_uses_the_axis_of_largest_displacement() -> None:
    t, s = push_profile(0.2, 0.05)
    p = np.column_stack([0.1 * s, s, np.zeros_like(s)])  # drifts 10 % sideways
    res = analyze(recording_from_path(t, p, axis=-1, mode="free"))
    (seg,) = res.segments
    assert seg.groups == ("free",)
    assert seg.guided_axis == 1
    assert seg.deviation.max_abs[0] == pytest.approx(0.1 * seg.displacement[1], rel=1e-9)


def test_drift_of_a_slow_creep() -> None:
    t = np.arange(0.0, 10.0, 0.001)
    p = np.column_stack([np.zeros_like(t), 1e-6 * t, np.zeros_like(t)])
    d = pe.drift_metrics(t, p, np.tile([1.0, 0, 0, 0], (len(t), 1)), pe.Interval(0, len(t)))
    assert d.final_norm == pytest.approx(1e-6 * t[-1], rel=1e-9)
    assert d.rate == pytest.approx(1e-6, rel=1e-9)
    assert d.max_abs[1] == pytest.approx(1e-6 * t[-1], rel=1e-9)
    assert d.rotation_max == 0.0


def test_closest_approach() -> None:
    p = np.column_stack([np.linspace(0, 1, 101), np.zeros(101), np.zeros(101)])
    dist, where = pe.closest_approach(p, np.array([[0.5, 0.002, 0.0], [2.0, 0.0, 0.0]]))
    np.testing.assert_allclose(dist, [0.002, 1.0], atol=1e-12)
    assert list(where) == [50, 100]


@pytest.mark.parametrize(("pause", "segments"), [(0.1, 1), (0.6, 2)])
def test_short_pauses_do_not_split_a_segment(pause: float, segments: int) -> None:
    rate = 1000.0
    t = np.arange(0.0, 4.0 + pause, 1.0 / rate)
    moving = ((t >= 0.5) & (t < 1.5)) | ((t >= 1.5 + pause) & (t < 2.5 + pause))
    p = np.zeros((len(t), 3))
    p[:, 1] = np.cumsum(np.where(moving, 0.05, 0.0)) / rate
    found = pe.motion_segments(t, p, np.tile([1.0, 0, 0, 0], (len(t), 1)), PARAMS)
    assert len(found) == segments
    assert t[found[0].start] == pytest.approx(0.5, abs=PARAMS.smooth)
    assert t[found[-1].stop - 1] == pytest.approx(2.5 + pause, abs=PARAMS.smooth)
