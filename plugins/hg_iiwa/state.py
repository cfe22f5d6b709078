"""The robot state a monitoring message reports, in hgcli's conventions. Pure: no socket, no clock.

- time [s]: 0 at the first state the driver returns (the anchor); then the controller's time
  stamp since the anchor's, or, without stamps, the message counter since the anchor's times
  the send period.
- torques [N·m]: ``measuredTorque`` and ``externalTorque`` times ``torque_sign``, so that
  ``tau_external = J^T w_ext`` (docs/fri.md, "Torque sign").
- ``q_commanded`` [rad]: the interpolator (ipo) position, the position hold's target.
- events: ``("record",)`` on a rising edge (past 0.5) of the input named ``record_input``.
"""

from __future__ import annotations

import numpy as np

from hgcli.api import RobotState

from .messages import Monitoring

__all__ = ["StateReader"]

_U32 = 1 << 32
_F64 = np.dtype(np.float64)


class StateReader:
    """Turns monitoring messages into :class:`~hgcli.api.RobotState` values.

    Args:
        n_joints: the arm's number of joints (arrays a message lacks are zeros).
        torque_sign: 1 or -1, applied to both torques.
        record_input: the name of the FRI input whose press records a pose, or None.
    """

    def __init__(self, n_joints: int, torque_sign: int, record_input: str | None) -> None:
        self.n_joints = n_joints
        self.torque_sign = float(torque_sign)
        self.record_input = record_input
        self._seq0: int | None = None
        self._stamp0: tuple[int, int] | None = None
        self._button = 0.0  # the record input's last value

    def state(self, msg: Monitoring, send_period_s: float, anchor: bool = True) -> RobotState:
        """The state ``msg`` reports; the first call with ``anchor`` sets time 0.

        Args:
            msg: the message.
            send_period_s: the controller's send period [s] (time without stamps).
            anchor: False for a look before the first state (time 0, no anchor set).
        """
        if self._seq0 is None:
            if not anchor:
                return self._state_at(msg, 0.0)
            self._seq0, self._stamp0 = msg.sequence, msg.timestamp
        if msg.timestamp is not None and self._stamp0 is not None:
            t = (msg.timestamp[0] - self._stamp0[0]) + 1e-9 * (msg.timestamp[1] - self._stamp0[1])
        else:
            t = ((msg.sequence - self._seq0) % _U32) * send_period_s
        return self._state_at(msg, t)

    def _state_at(self, msg: Monitoring, t: float) -> RobotState:
        q, tau_m, tau_e = msg.q_measured, msg.tau_measured, msg.tau_external
        if q is None or tau_m is None or tau_e is None:
            zeros = np.zeros(self.n_joints)
            q = zeros if q is None else q.copy()
            tau_m = zeros if tau_m is None else tau_m
            tau_e = zeros if tau_e is None else tau_e
        else:
            q = q.copy()
        sign = self.torque_sign
        if sign == 1.0 and tau_m.dtype is _F64 and tau_e.dtype is _F64:
            # a copy: the same float64 values as 1.0 * tau, without the multiplication
            tau_m, tau_e = tau_m.copy(), tau_e.copy()
        else:
            tau_m, tau_e = sign * tau_m, sign * tau_e
        ipo = msg.ipo
        q_ipo = ipo.q_ipo if ipo is not None else None
        events: tuple[str, ...] = ()
        if self.record_input is not None:
            value = dict(msg.io).get(self.record_input)
            if value is not None:
                if value > 0.5 >= self._button:
                    events = ("record",)
                self._button = value
        return RobotState(
            time=t,
            q=q,
            tau_measured=tau_m,
            tau_external=tau_e,
            q_commanded=None if q_ipo is None else q_ipo.copy(),
            events=events,
        )
