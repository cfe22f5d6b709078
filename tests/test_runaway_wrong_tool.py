"""The runaway case of a wrong tool file: `hg guide --no-tool-check` on the simulator with the
heavy tool (3 kg, tests/data/tool_heavy.toml) on the flange and the default tool file (1.2 kg),
nobody touching it. The 1.8 kg nobody compensates pulls the tool down as a steady hand force;
the unattended-motion monitor must stop the run within ``watchdog.max_unattended_mm`` (and the
braking after it). The negative control: the monitor's variability condition off, the same run
sinks on past the limit.

Measured (ideal arm, seed 0): the tool sinks 39.6 mm in the first second while the hand
force's spread over the 0.3 s window is 1.8-4.9 N (the heavy tool shaking as it sinks), enough
to pass for a hand's variability; a monitor that looked only at the spread re-anchored on it
and let the tool sink 48 mm past a 20 mm limit in 4 s. Now a hand must also have been off once
(the force below the dead-band: a hand takes hold of a tool at rest) before any variability
moves the anchor: the run stops at 20.0 mm (the negative control, the monitor off: 47.8 mm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sim_runs import guide

HEAVY = str(Path(__file__).parent / "data" / "tool_heavy.toml")
LIMIT_MM = 20.0  # watchdog.max_unattended_mm (default 50 mm: the tool sinks 48 mm in 4 s)


def _sink(out: Path, min_std: float | None) -> tuple[dict, float, float]:
    out.mkdir()
    watchdog: dict = {"max_unattended_mm": LIMIT_MM}
    if min_std is not None:
        watchdog["unattended_min_std"] = min_std
    summary, rec = guide(
        out,
        scenario="hands-off",
        duration=4.0,
        tool="default",
        guide_overrides={"watchdog": watchdog},
        robot_options={"tool": HEAVY},
        tool_check=False,
    )
    moved = float(np.linalg.norm(rec.tcp_position - rec.tcp_position[0], axis=1).max()) * 1e3
    down = float(rec.tcp_position[-1, 2] - rec.tcp_position[0, 2]) * 1e3
    return summary, moved, down


@pytest.mark.slow
def test_a_wrong_tool_file_sinks_and_stops_within_the_distance(tmp_path: Path) -> None:
    summary, moved, down = _sink(tmp_path / "on", None)
    print(f"wrong tool: {summary['reason']}; moved {moved:.1f} mm (down {down:.1f} mm)")
    assert not summary["ok"] and summary["reason"].startswith("unattended motion"), summary
    assert down < -0.5 * LIMIT_MM  # it sank: the weight nobody compensates
    assert LIMIT_MM <= moved <= LIMIT_MM + 5.0, moved
    summary_off, moved_off, _ = _sink(tmp_path / "off", 0.0)
    print(f"monitor off: {summary_off['reason']}; moved {moved_off:.1f} mm")
    assert not summary_off["reason"].startswith("unattended motion")
    assert moved_off > 1.5 * LIMIT_MM, moved_off
