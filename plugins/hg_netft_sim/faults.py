"""Faults the simulated sensor injects, and the pure part of injecting them into datagrams.

Per-datagram faults are probabilities drawn from a seeded generator (reproducible); the others
take effect after a number of records of the stream (``*_after``: records since the start
request), so that a test can place them exactly. What the driver does with each fault is in
docs/netft.md.
"""

from __future__ import annotations

import numpy as np
from hg_netft.codec import RECORD_SIZE
from pydantic import Field

from hgcli.api import Strict


class SimFaults(Strict):
    """Faults of the simulated sensor (all off by default)."""

    drop: float = Field(0.0, ge=0.0, le=1.0, description="probability a datagram is lost")
    duplicate: float = Field(0.0, ge=0.0, le=1.0, description="probability it is sent twice")
    reorder: float = Field(0.0, ge=0.0, le=1.0,
                           description="probability it is held back and sent after the next one")
    truncate: float = Field(0.0, ge=0.0, le=1.0, description="probability it is cut short")
    oversize: float = Field(0.0, ge=0.0, le=1.0, description="probability bytes are appended")
    status: int = Field(0, ge=0, lt=1 << 32, description="status bits set in records")
    status_after: int = Field(0, ge=0, description="records before the status bits appear")
    stall_after: int | None = Field(None, ge=0, description="records after which ft_sequence "
                                                            "and the reading freeze")
    rewind_after: int | None = Field(None, ge=0, description="records after which ft_sequence "
                                                             "restarts from 1 (a device restart)")
    stop_after: int | None = Field(None, ge=0, description="records after which nothing is sent")
    steal_after: int | None = Field(None, ge=0, description="records after which a second client "
                                                            "takes the stream")
    http_error: int | None = Field(None, ge=400, le=599, description="HTTP status of every "
                                                                     "configuration request")
    ignore_requests: int = Field(0, ge=0, description="the first this many RDT requests are "
                                                      "lost on the way to the sensor")
    restart_rdt_after: int | None = Field(
        None, ge=1, description="records after which rdt_sequence starts again at 1 while the "
                                "stream goes on (what a late copy of a start request does)")
    forge_after: int | None = Field(
        None, ge=0, description="records after which every record carries forge_wrench on top "
                                "of the reading: records forged from the sensor's address, "
                                "which RDT cannot tell from the sensor's")
    forge_wrench: list[float] = Field(
        [0.0, 30.0, 0.0, 0.0, 0.0, 0.0], min_length=6, max_length=6,
        description="what the forged records add to the reading, sensor frame [N, N·m]")


class DatagramFaults:
    """Applies the per-datagram faults (drop, duplicate, reorder, truncate, oversize).

    Args:
        faults: the probabilities.
        seed: of the random draws.
    """

    def __init__(self, faults: SimFaults, seed: int = 0) -> None:
        self.faults = faults
        self.rng = np.random.default_rng(seed)
        self._held: bytes | None = None
        self.injected = {"drop": 0, "duplicate": 0, "reorder": 0, "truncate": 0, "oversize": 0}

    def apply(self, datagram: bytes) -> list[bytes]:
        """The datagrams to send, in order, for one datagram the sensor produced."""
        f = self.faults
        draw = self.rng.random(5)
        if draw[0] < f.drop:
            self.injected["drop"] += 1
            return self._release([])
        if draw[3] < f.truncate:
            self.injected["truncate"] += 1
            datagram = datagram[: int(self.rng.integers(0, RECORD_SIZE))]
        elif draw[4] < f.oversize:
            self.injected["oversize"] += 1
            datagram = datagram + bytes(int(self.rng.integers(1, RECORD_SIZE)))
        out = [datagram]
        if draw[1] < f.duplicate:
            self.injected["duplicate"] += 1
            out.append(datagram)
        if self._held is None and draw[2] < f.reorder:
            self.injected["reorder"] += 1
            self._held = out.pop()
            return out
        return self._release(out)

    def _release(self, out: list[bytes]) -> list[bytes]:
        if self._held is not None:
            out.append(self._held)
            self._held = None
        return out
