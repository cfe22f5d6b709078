"""Reading a .rrd back with rerun.chunk.RrdReader, for the viz tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hgcli.recording import Recording


def entities(rrd: Path) -> dict[str, bool]:
    """Entity path (without the leading /) -> has static data."""
    from rerun.chunk import RrdReader

    out: dict[str, bool] = {}
    for chunk in RrdReader(rrd).stream():
        path = chunk.entity_path.lstrip("/")
        out[path] = out.get(path, False) or chunk.is_static
    return out


def column(rrd: Path, entity: str, component: str, timeline: str = "tick") -> tuple[np.ndarray,
                                                                                    list]:
    """The temporal values of one component of an entity, sorted by ``timeline``.

    Returns the timeline values and one Python list (the row's batch) per row.
    """
    from rerun.chunk import RrdReader

    keys: list[int] = []
    values: list = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path.lstrip("/") != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names or timeline not in batch.schema.names:
            continue
        keys.extend(int(v) for v in batch.column(timeline).cast("int64").to_pylist())
        values.extend(batch.column(component).to_pylist())
    order = np.argsort(keys, kind="stable")
    return np.asarray(keys)[order], [values[i] for i in order]


def static_value(rrd: Path, entity: str, component: str) -> list:
    from rerun.chunk import RrdReader

    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path.lstrip("/") == entity and chunk.is_static:
            batch = chunk.to_record_batch()
            if component in batch.schema.names:
                return batch.column(component).to_pylist()[-1]
    raise KeyError(f"{entity} has no static {component}")


def scalars(rrd: Path, entity: str) -> np.ndarray:
    """N x k array of a multi-series Scalars entity, in tick order."""
    _, rows = column(rrd, entity, "Scalars:scalars")
    return np.array(rows, dtype=float)


def check_matches_recording(rrd: Path, rec: Recording) -> None:
    """The logged wrench, positions and joints equal the recording's, row for row."""
    from hgcli.viz import scene

    n = len(rec)
    ticks, _ = column(rrd, scene.WRENCH_MEASURED, "Scalars:scalars")
    assert np.array_equal(ticks, np.arange(n))
    raw = rec.block("raw_", ["fx", "fy", "fz", "tx", "ty", "tz"])
    hand = rec.block("hand_", ["fx", "fy", "fz", "tx", "ty", "tz"])
    np.testing.assert_array_equal(scalars(rrd, scene.WRENCH_MEASURED), raw)
    np.testing.assert_array_equal(scalars(rrd, scene.WRENCH_HAND), hand)
    q = rec.block("q_meas_", [str(i) for i in range(1, 8)])
    np.testing.assert_allclose(scalars(rrd, scene.JOINTS_POSITION), np.degrees(q), rtol=1e-12)
    p = rec.tcp_position
    np.testing.assert_allclose(scalars(rrd, scene.DISPLACEMENT), (p - p[0]) * 1e3,
                               rtol=1e-12, atol=1e-12)
    # Rerun stores poses and vectors as float32.
    _, tcp = column(rrd, scene.TCP, "Transform3D:translation")
    np.testing.assert_allclose(np.array([r[0] for r in tcp]), p, atol=1e-6)
    _, quat = column(rrd, scene.TCP, "Transform3D:quaternion")
    q_xyzw = np.array([r[0] for r in quat])
    q_rec = rec.tcp_quaternion[:, [1, 2, 3, 0]]
    np.testing.assert_allclose(np.abs(np.sum(q_xyzw * q_rec, axis=1)), 1.0, atol=1e-6)
    _, arrows = column(rrd, scene.WRENCH_MEASURED_ARROWS, "Arrows3D:vectors")
    force = np.array([r[0] for r in arrows]) / scene.FORCE_SCALE
    np.testing.assert_allclose(force, raw[:, :3], rtol=1e-6, atol=1e-5)
    _, trace = column(rrd, scene.TRACE, "Points3D:positions")
    np.testing.assert_allclose(np.array([r[0] for r in trace]), p, atol=1e-6)
