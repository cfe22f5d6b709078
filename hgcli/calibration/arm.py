"""The arm's ``[hold]`` values identified in one go: the joints' stiffness with the tool
clamped (:mod:`.stiffness`), then, where asked, the servos' lag with it free (:mod:`.servolag`).

What `hg calibrate --joint-stiffness` followed by `hg calibrate --servo-lag` identifies, for the
callers that need the values rather than a guide config written: a sweep that identifies each
run's own robot (``identify_stiffness`` of a parameter set), and the precision tests.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from hgcli.calibration import servolag, stiffness
from hgcli.calibration.hold import Bench
from hgcli.config import GuideConfig, merge_tables


@dataclass(frozen=True)
class ArmIdentification:
    """What :func:`identify` found: the joints' (``stiffness``) and, if asked, the servos'
    lag (``lag``, else None)."""

    stiffness: stiffness.StiffnessResult
    lag: servolag.LagResult | None

    def hold_values(self, servo_stiffness: bool = True) -> dict[str, list[float]]:
        """The ``[hold]`` values as a guide config holds them: ``joint_stiffness``, with
        ``servo_stiffness`` unless told not, and the lag's two if it was identified."""
        hold = stiffness.hold_values(self.stiffness)
        if not servo_stiffness:
            del hold["servo_stiffness"]
        if self.lag is not None:
            hold |= servolag.hold_values(self.lag)
        return hold


def identify(
    bench: Bench, guide: GuideConfig, clamped_options: dict[str, Any], servo_lag: bool = True
) -> ArmIdentification:
    """Identify the joints on ``bench`` with ``clamped_options`` merged into its robot options
    (table by table: on the simulator ``{"twin": {"fixture": True}}`` clamps the tool), then,
    with ``servo_lag``, the servos' lag on ``bench`` as it is (the tool free)."""
    clamped = replace(bench, robot_options=merge_tables(bench.robot_options, clamped_options))
    joints = stiffness.identify_on(clamped, guide)
    lag = servolag.identify_on(bench, guide) if servo_lag else None
    return ArmIdentification(joints, lag)
