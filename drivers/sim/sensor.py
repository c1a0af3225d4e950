"""A simulated sensor implementing ``cellcal.protocols.Sensor`` on a ``SimWorld``.

``read_points`` returns what the world's sensor sees from the flange's true pose now:
(N, 3) points in the sensor frame (m), N = 0 when nothing is in range. ``averaging`` readings
are averaged beam by beam like a real sensor's on-board averaging (a beam lost in any reading
is lost). Instant; ``fail_after`` makes it time out after that many reads (for tests).
"""

from __future__ import annotations

import numpy as np

from cellcal.errors import DeviceError, DeviceTimeout

from .world import SimWorld

__all__ = ["SimSensor"]


class SimSensor:
    def __init__(self, world: SimWorld, kind: str, name: str | None = None, averaging: int = 1,
                 fail_after: int | None = None):
        self.world = world
        self.kind = kind
        self.name = name or f"simulated {kind} sensor"
        self.averaging = max(1, int(averaging))
        self.fail_after = fail_after
        self.reads = 0
        self._connected = False

    def connect(self) -> None:
        self._connected = True

    def close(self) -> None:
        self._connected = False

    def read_points(self, timeout_s: float) -> np.ndarray:
        if not self._connected:
            raise DeviceError(self.name, "not connected")
        if self.fail_after is not None and self.reads >= self.fail_after:
            raise DeviceTimeout(self.name, timeout_s)
        self.reads += 1
        if self.averaging == 1:
            return self.world.measure_now()
        return self._averaged()

    def _averaged(self) -> np.ndarray:
        """Average ``averaging`` readings ray by ray (matched by their direction)."""
        dirs = self.world.rays.directions
        acc = np.zeros((len(dirs), 3))
        count = np.zeros(len(dirs), dtype=int)
        for _ in range(self.averaging):
            pts = self.world.measure_now()
            if len(pts) == 0:
                continue
            unit = pts / np.linalg.norm(pts, axis=1, keepdims=True)
            idx = np.argmax(unit @ dirs.T, axis=1)
            acc[idx] += pts
            count[idx] += 1
        full = count == self.averaging
        return acc[full] / self.averaging
