"""Forward kinematics and Jacobians through Pinocchio: the one module that imports it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import skew
from hgcli.errors import KinematicsError
from hgcli.robot_model import default_model_path

Array = NDArray[np.float64]

_joint_jacobians = pin.computeJointJacobians
_frame_placement = pin.updateFramePlacement
_frame_jacobian = pin.getFrameJacobian


class Kinematics:
    """The arm's kinematics with the tool's TCP and sensor frames attached to the flange.

    Args:
        T_flange_tcp: 4x4 pose of the TCP in the flange frame.
        T_flange_sensor: 4x4 pose of the F/T sensor frame in the flange frame.
        model_path: the MJCF; defaults to the shipped iiwa 7 R800.
        flange_frame: name of the flange frame (an MJCF site).
    """

    def __init__(
        self,
        T_flange_tcp: Array | None = None,
        T_flange_sensor: Array | None = None,
        model_path: Path | None = None,
        flange_frame: str = "flange",
    ) -> None:
        path = model_path or default_model_path()
        try:
            self.model = pin.buildModelFromMJCF(str(path))
        except Exception as err:  # Pinocchio raises bare RuntimeError/ValueError
            raise KinematicsError(f"Pinocchio cannot load {path}: {err}") from err
        self.data = self.model.createData()
        if not self.model.existFrame(flange_frame):
            names = [f.name for f in self.model.frames]
            raise KinematicsError(f"no frame {flange_frame!r} in {path}; frames: {names}")
        self._flange = self.model.getFrameId(flange_frame)
        self.T_flange_tcp = np.eye(4) if T_flange_tcp is None else np.asarray(T_flange_tcp)
        self.T_flange_sensor = np.eye(4) if T_flange_sensor is None else np.asarray(T_flange_sensor)
        self.nq = self.model.nq
        self._world_aligned = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def flange(self, q: Array) -> tuple[Array, Array]:
        """Flange pose (4x4) and its 6 x n Jacobian (base frame, at the flange origin).

        The pose is the one ``updateFramePlacement`` returns (``data.oMf[frame]``, the same
        object: indexing ``data.oMf`` from Python costs 2 us, a third of this call). Both are
        new arrays (Pinocchio's copies): the next call does not change them. The model, data
        and the reference frame are read once into locals (this runs up to 3 times a tick)."""
        model, data, frame = self.model, self.data, self._flange
        _joint_jacobians(model, data, q)
        T = _frame_placement(model, data, frame).homogeneous
        return T, _frame_jacobian(model, data, frame, self._world_aligned)

    def compute(self, q: Array) -> KinematicsSnapshot:
        """The snapshot the control law reads, at joint positions ``q`` [rad]."""
        q = np.asarray(q, dtype=float)
        T_base_flange, J_flange = self.flange(q)
        T_base_tcp = T_base_flange @ self.T_flange_tcp
        T_base_sensor = T_base_flange @ self.T_flange_sensor
        offset = T_base_tcp[:3, 3] - T_base_flange[:3, 3]
        J = J_flange.copy()
        J[:3] -= skew(offset) @ J_flange[3:]
        return KinematicsSnapshot(
            q=q.copy(),
            p_base_tcp=T_base_tcp[:3, 3].copy(),
            R_base_tcp=T_base_tcp[:3, :3].copy(),
            p_base_sensor=T_base_sensor[:3, 3].copy(),
            R_base_sensor=T_base_sensor[:3, :3].copy(),
            J_base_tcp=J,
        )

    def frame_placements(self, q: Array, names: list[str]) -> Array:
        """Poses (len(names) x 4 x 4, base frame) of named model frames (bodies, sites) at ``q``.

        For viewers and reports; the control law reads :meth:`compute`. Not thread-safe: a
        caller on another thread keeps its own :class:`Kinematics`.
        """
        ids = []
        for name in names:
            if not self.model.existFrame(name):
                frames = [f.name for f in self.model.frames]
                raise KinematicsError(f"no frame {name!r} in the robot model; frames: {frames}")
            ids.append(self.model.getFrameId(name))
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return np.stack([self.data.oMf[i].homogeneous for i in ids])
