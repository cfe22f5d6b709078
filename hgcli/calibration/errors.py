"""Why a calibration was refused or aborted: one line each, naming the pose and the value."""

from __future__ import annotations

from collections.abc import Iterable

from hgcli.errors import HgError


class CalibrationError(HgError):
    """Root of the calibration errors: nothing was written."""


class UnreachablePoseError(CalibrationError):
    """A pose of the set cannot be reached, or only too close to a joint limit.

    Attributes:
        pose: the pose's label (``pose 3`` or its name).
        reason: what is wrong with it.
    """

    def __init__(self, pose: str, reason: str) -> None:
        self.pose = pose
        self.reason = reason
        super().__init__(f"{pose}: {reason}; nothing was moved or written")


class IllConditionedError(CalibrationError):
    """The pose set cannot tell the parameters apart.

    Attributes:
        condition_number: the column-scaled condition number found.
        limit: the largest accepted.
        missing: the gravity directions (sensor frame half-axes) no pose comes near.
        detail: what else is wrong (e.g. too few distinct directions).
    """

    def __init__(self, condition_number: float, limit: float, missing: Iterable[str],
                 detail: str = "", when: str = "before moving") -> None:
        self.condition_number = condition_number
        self.limit = limit
        self.missing = tuple(missing)
        self.detail = detail
        gaps = (f"no pose has gravity near sensor {', '.join(self.missing)}" if self.missing
                else "the gravity directions are too close together")
        what = f"{detail}; " if detail else ""
        super().__init__(
            f"ill-conditioned pose set ({when}): {what}column-scaled condition number "
            f"{condition_number:.3g} > {limit:g}; {gaps}; add poses that tilt and roll the tool "
            "towards those directions")


class NotAtRestError(CalibrationError):
    """The robot or the tool was not at rest while a pose was sampled."""


class ResidualError(CalibrationError):
    """The fitted model does not explain the measurements: the tool was touched or moving, a
    cable pulls, the sensor mounting is wrong, or the sensor drifted.

    Attributes:
        axes: ``axis: rms`` descriptions of the axes above their limit.
        worst_pose: label of the pose with the largest normalized residual.
    """

    def __init__(self, axes: Iterable[str], worst_pose: str, hint: str = "") -> None:
        self.axes = list(axes)
        self.worst_pose = worst_pose
        causes = hint or ("the tool was touched or moving, a cable pulls on it, or the sensor "
                          "mounting rotation is wrong")
        super().__init__(
            "residuals far above the sensor noise (" + "; ".join(self.axes) + f"), worst at "
            f"{worst_pose}: {causes}; nothing was written")


class CalibrationAborted(CalibrationError):
    """The robot or the wrench source failed while moving or sampling: the robot holds where it
    is and nothing was written."""
