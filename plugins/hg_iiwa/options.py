"""Options of the `iiwa` robot (``--robot-config`` TOML; docs/fri.md explains each)."""

from __future__ import annotations

import ipaddress
from typing import Literal

from pydantic import Field, field_validator

from hgcli.api import Strict

__all__ = ["IiwaConfig"]


class IiwaConfig(Strict):
    """Options of the `iiwa` robot (``--robot-config`` TOML); docs/fri.md explains each."""

    controller_host: str = Field(
        "127.0.0.1", description="IPv4 address of the Sunrise controller (KONI port); the "
                                 "default is the loopback simulator of `hg fri-sim`")
    controller_port: int = Field(30200, ge=1, le=65535,
                                 description="port the controller sends from")
    client_host: str = Field("0.0.0.0", description="local address to bind (0.0.0.0: all)")
    client_port: int = Field(30200, ge=0, le=65535,
                             description="local port the controller sends to (0: any free)")
    fri_version: Literal["auto", "1.11", "1.14", "1.15", "1.16", "2.5", "2.7"] = Field(
        "auto", description="controller FRI version; 'auto' detects the framing from the "
                            "first datagram (2.7: length + CRC-32, earlier: raw)")
    connect_timeout_s: float = Field(10.0, gt=0.0, le=600.0,
                                     description="wait this long for the first datagram [s]")
    start_timeout_s: float = Field(120.0, gt=0.0, le=3600.0,
                                   description="wait this long for COMMANDING_ACTIVE [s]")
    receive_timeout_s: float = Field(0.1, gt=0.0, le=10.0,
                                     description="stop if nothing arrives for this long [s]")
    record_input: str | None = Field(
        "MediaFlange.UserButton",
        description="an input the Sunrise application shares over FRI (readIORequest): a "
                    "press (rising edge) records the pose (hg guide --waypoints); None: off")
    torque_sign: Literal[1, -1] = Field(
        1, description="multiplies measuredTorque and externalTorque so that "
                       "tau_external = J^T w_ext (docs/fri.md, 'Torque sign')")
    joint_limit_margin_deg: float = Field(
        1.0, ge=0.0, le=10.0, description="commands stay this far inside the joint ranges [deg]")
    joint_speed_fraction: float = Field(
        1.0, gt=0.0, le=1.0, description="commands move at most this fraction of the joint "
                                         "speed limits")
    stop_output: str | None = Field(
        "HgClient.StopRequest",
        description="a boolean output the Sunrise application shares over FRI I/O and "
                    "watches: when the client ends the session it brings the motion to rest, "
                    "then sets it to 1 in every answer until the application ends the overlay "
                    "(docs/fri.md, 'Ending a session'); None: never asks, only holds")
    end_timeout_s: float = Field(
        2.0, gt=0.0, le=60.0,
        description="at close, how long to keep answering, at rest, for the controller to "
                    "leave COMMANDING_ACTIVE [s] (the braking itself comes on top)")
    stop_deceleration_deg_s2: float = Field(
        100.0, gt=0.0, le=2000.0,
        description="a stop decelerates no joint faster [deg/s^2] (assumed: about the guide "
                    "loop's own 1 m/s^2 at 0.6 m; KUKA publishes no joint acceleration limit)")
    late_warning: float = Field(
        0.01, ge=0.0, le=1.0,
        description="warn once when this fraction of the answers is later than the command "
                    "period (after 200 answers)")
    realtime_priority: int | None = Field(
        None, ge=1, le=99, description="run the control thread SCHED_FIFO at this priority "
                                       "while open (Linux; needs CAP_SYS_NICE or an rtprio "
                                       "limit); None: normal scheduling")
    busy_poll_us: float = Field(
        0.0, ge=0.0, le=1000.0,
        description="[us] spin on the socket from this long before the next datagram's "
                    "expected arrival to this long after it (at most 40 % of the send period "
                    "either side), instead of sleeping in the kernel (0: off); for a core kept "
                    "for the loop: it costs up to twice this of every send period in CPU")

    @field_validator("controller_host", "client_host")
    @classmethod
    def _ipv4(cls, value: str) -> str:
        try:
            return str(ipaddress.IPv4Address(value))
        except ValueError as err:
            raise ValueError(f"{value!r} is not an IPv4 address (FRI uses IPv4 literals)") \
                from err
