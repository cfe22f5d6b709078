"""The path-error result as text tables (terminal) and as a JSON-ready dict (``--json``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hgcli.core.patherror import AXES, DeviationStats, DriftMetrics, SegmentMetrics
from hgcli.evaluate.analysis import PathError

JSON_VERSION = 1


def _mm(v: float) -> str:
    return f"{v * 1e3:.4f}"


def _deg(v: float | None) -> str:
    return "-" if v is None else f"{np.degrees(v):.4f}"


def _axis(a: int) -> str:
    return AXES[a] if a >= 0 else "-"


def table(headers: Sequence[str], rows: Sequence[Sequence[str]], indent: str = "  ") -> list[str]:
    """Columns aligned: the first left, the others right."""
    cells = [list(headers)] + [list(r) for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    out = []
    for r in cells:
        parts = [r[0].ljust(widths[0])] + [
            c.rjust(w) for c, w in zip(r[1:], widths[1:], strict=True)
        ]
        out.append(indent + "  ".join(parts).rstrip())
    return out


def nominal_text(res: PathError) -> str:
    if res.nominal is None:
        return "auto: a straight line from each segment's start along its guided axis"
    return res.nominal.describe()


Rows = tuple[list[str], list[list[str]]]


def segment_rows(res: PathError) -> Rows:
    """The motion segments: headers and one row each."""
    return (
        [
            "seg",
            "start s",
            "end s",
            "time s",
            "path mm",
            "axis",
            "groups",
            "switches",
            "peak mm/s",
            "mean mm/s",
        ],
        [
            [
                str(k),
                f"{s.t_start:.3f}",
                f"{s.t_end:.3f}",
                f"{s.duration:.3f}",
                f"{s.path_length * 1e3:.2f}",
                _axis(s.guided_axis),
                ",".join(s.groups) or "-",
                str(s.switches),
                f"{s.peak_speed * 1e3:.2f}",
                f"{s.mean_speed * 1e3:.2f}",
            ]
            for k, s in enumerate(res.segments, 1)
        ],
    )


def deviation_rows(res: PathError) -> Rows:
    """Max, RMS and final deviation per base axis [mm] and orientation [deg] of each segment."""
    rows = []
    for k, s in enumerate(res.segments, 1):
        dv = s.deviation
        rows.append(
            [f"{k} max", *(_mm(v) for v in dv.max_abs), _mm(dv.max_norm), _deg(s.orientation_max)]
        )
        rows.append([f"{k} rms", *(_mm(v) for v in dv.rms), _mm(dv.rms_norm), ""])
        rows.append(
            [
                f"{k} final",
                *(f"{v * 1e3:+.4f}" for v in dv.final),
                _mm(dv.final_norm),
                _deg(s.orientation_final),
            ]
        )
    return ["seg", "x mm", "y mm", "z mm", "|d| mm", "orient deg"], rows


def drift_rows(res: PathError) -> Rows:
    return (
        ["start s", "end s", "time s", "max mm", "final mm", "rate um/s", "rotation deg"],
        [
            [
                f"{h.t_start:.3f}",
                f"{h.t_end:.3f}",
                f"{h.duration:.3f}",
                _mm(h.max_norm),
                _mm(h.final_norm),
                f"{h.rate * 1e6:.3f}",
                _deg(h.rotation_max),
            ]
            for h in res.hands_off
        ],
    )


def waypoint_rows(res: PathError) -> Rows:
    return (
        ["waypoint", "distance mm", "at s"],
        [[w.name, _mm(w.distance), f"{w.time:.3f}"] for w in res.waypoints],
    )


def no_hands_off_text(res: PathError) -> str:
    return (
        f"none (the hand force never stayed below {res.params.hands_off_force:g} N for "
        f"{res.params.min_hands_off:g} s)"
    )


def timing_text(res: PathError) -> str:
    tm = res.timing
    nominal = f" (nominal {tm.nominal_period * 1e3:g} ms)" if tm.nominal_period else ""
    return (
        f"period median {tm.period_median * 1e3:.3f} ms{nominal}, "
        f"p99 {tm.period_p99 * 1e3:.3f} ms, max {tm.period_max * 1e3:.3f} ms, "
        f"{tm.overruns} over 1.5 periods; compute median {tm.compute_median * 1e3:.3f} ms, "
        f"p99 {tm.compute_p99 * 1e3:.3f} ms"
    )


def format_result(res: PathError) -> str:
    """The terminal report of one recording."""
    d = res.data
    lines = [
        f"run {res.name}: {res.path}",
        f"mode {res.mode}, {len(d.t)} ticks, {d.t[-1] - d.t[0]:.3f} s",
        f"nominal: {nominal_text(res)}",
        "",
        "motion segments",
    ]
    lines += table(*segment_rows(res))
    lines += ["", "deviation from the nominal [mm] (orientation [deg])"]
    lines += table(*deviation_rows(res))
    if res.waypoints:
        lines += ["", "closest approach to the waypoints"]
        lines += table(*waypoint_rows(res))
    lines += ["", "hands-off drift (from the pose where the hands came off)"]
    lines += table(*drift_rows(res)) if res.hands_off else ["  " + no_hands_off_text(res)]
    lines += ["", "control loop: " + timing_text(res)]
    return "\n".join(lines)


def comparison_rows(results: Sequence[PathError]) -> list[list[str]]:
    """Rows (label, one value per run) that compare runs side by side."""
    first = results[0].max_deviation

    def row(label: str, f: Any) -> list[str]:
        return [label, *(f(r) for r in results)]

    return [
        row("mode", lambda r: r.mode),
        row("motion segments", lambda r: str(len(r.segments))),
        row("guided axis (longest segment)", lambda r: _axis(r.main.guided_axis)),
        row("path length [mm]", lambda r: f"{r.main.path_length * 1e3:.2f}"),
        row("max deviation [mm]", lambda r: _mm(r.max_deviation)),
        row("RMS deviation [mm]", lambda r: _mm(r.rms_deviation)),
        row("final deviation [mm]", lambda r: _mm(r.main.deviation.final_norm)),
        *(
            row(
                f"max deviation {a} [mm]",
                lambda r, i=i: _mm(max(s.deviation.max_abs[i] for s in r.segments)),
            )
            for i, a in enumerate(AXES)
        ),
        row(
            f"max deviation / {results[0].name}",
            lambda r: f"{r.max_deviation / first:.1f}" if first > 0 else "-",
        ),
        row(
            "orientation deviation [deg]",
            lambda r: _deg(
                max(
                    (s.orientation_max for s in r.segments if s.orientation_max is not None),
                    default=None,
                )
            ),
        ),
        row("motion-group switches", lambda r: str(sum(s.switches for s in r.segments))),
        row("peak speed [mm/s]", lambda r: f"{max(s.peak_speed for s in r.segments) * 1e3:.2f}"),
        row("mean speed [mm/s]", lambda r: f"{r.main.mean_speed * 1e3:.2f}"),
        row("max hands-off drift [mm]", lambda r: "-" if r.max_drift is None else _mm(r.max_drift)),
        row("loop period p99 [ms]", lambda r: f"{r.timing.period_p99 * 1e3:.3f}"),
    ]


def format_comparison(results: Sequence[PathError]) -> str:
    return "\n".join(table(["", *(r.name for r in results)], comparison_rows(results)))


# --- JSON -------------------------------------------------------------------------------------


def _xyz_mm(v: np.ndarray, norm: float | None = None) -> dict[str, float]:
    out = {a: float(x * 1e3) for a, x in zip(AXES, v, strict=True)}
    if norm is not None:
        out["norm"] = float(norm * 1e3)
    return out


def _deviation_json(dv: DeviationStats) -> dict[str, Any]:
    return {
        "max_mm": _xyz_mm(dv.max_abs, dv.max_norm),
        "rms_mm": _xyz_mm(dv.rms, dv.rms_norm),
        "final_mm": _xyz_mm(dv.final, dv.final_norm),
    }


def _deg_or_none(v: float | None) -> float | None:
    return None if v is None else float(np.degrees(v))


def _segment_json(s: SegmentMetrics) -> dict[str, Any]:
    return {
        "t_start_s": s.t_start,
        "t_end_s": s.t_end,
        "duration_s": s.duration,
        "path_length_mm": s.path_length * 1e3,
        "displacement_mm": _xyz_mm(s.displacement),
        "guided_axis": _axis(s.guided_axis),
        "groups": list(s.groups),
        "switches": s.switches,
        "deviation": _deviation_json(s.deviation),
        "orientation_max_deg": _deg_or_none(s.orientation_max),
        "orientation_final_deg": _deg_or_none(s.orientation_final),
        "peak_speed_mm_s": s.peak_speed * 1e3,
        "mean_speed_mm_s": s.mean_speed * 1e3,
        "peak_angular_speed_deg_s": float(np.degrees(s.peak_angular_speed)),
    }


def _drift_json(h: DriftMetrics) -> dict[str, Any]:
    return {
        "t_start_s": h.t_start,
        "t_end_s": h.t_end,
        "duration_s": h.duration,
        "max_mm": _xyz_mm(h.max_abs, h.max_norm),
        "final_mm": _xyz_mm(h.final, h.final_norm),
        "rate_um_s": h.rate * 1e6,
        "rotation_max_deg": float(np.degrees(h.rotation_max)),
    }


def to_json(res: PathError) -> dict[str, Any]:
    """The result as plain JSON types; lengths in mm, angles in deg, times in s."""
    tm = res.timing
    return {
        "format_version": JSON_VERSION,
        "run": res.name,
        "recording": str(res.path),
        "mode": res.mode,
        "ticks": len(res.data.t),
        "rate_hz": res.rate_hz,
        "nominal": (
            {"kind": "auto"}
            if res.nominal is None
            else {
                "kind": res.nominal.kind,
                "file": str(res.nominal.source),
                "name": res.nominal.name,
            }
        ),
        "summary": {
            "max_deviation_mm": res.max_deviation * 1e3,
            "rms_deviation_mm": res.rms_deviation * 1e3,
            "max_drift_mm": None if res.max_drift is None else res.max_drift * 1e3,
            "switches": sum(s.switches for s in res.segments),
        },
        "segments": [_segment_json(s) for s in res.segments],
        "hands_off": [_drift_json(h) for h in res.hands_off],
        "waypoints": [
            {"name": w.name, "distance_mm": w.distance * 1e3, "time_s": w.time}
            for w in res.waypoints
        ],
        "loop": {
            "nominal_period_ms": None if tm.nominal_period is None else tm.nominal_period * 1e3,
            "period_median_ms": tm.period_median * 1e3,
            "period_p99_ms": tm.period_p99 * 1e3,
            "period_max_ms": tm.period_max * 1e3,
            "compute_median_ms": tm.compute_median * 1e3,
            "compute_p99_ms": tm.compute_p99 * 1e3,
            "compute_max_ms": tm.compute_max * 1e3,
            "overruns": tm.overruns,
        },
    }
