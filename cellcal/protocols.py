"""The small protocols every robot and sensor driver implements (real, emulated or simulated).

Units: metres and radians. Poses are ``cellcal.geometry.Pose``; on the wire UR ``[x,y,z,rx,ry,rz]``.
Nothing above a driver can tell a real device from an emulated or simulated one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from cellcal.geometry import Pose


@dataclass(frozen=True)
class RobotInfo:
    model: str
    serial: str
    version: str


@dataclass(frozen=True)
class RobotState:
    """A snapshot of the robot.

    ``T_base_flange`` is the flange pose, independent of any active TCP. ``T_flange_tcp`` is the
    TCP the controller has active. ``q`` are joint positions (rad). ``speed`` is the largest
    absolute joint speed (rad/s), used for settle detection. ``safety`` is a word such as
    ``"normal"``, ``"protective_stop"``, ``"emergency_stop"``.
    """

    T_base_flange: Pose
    q: np.ndarray
    T_flange_tcp: Pose = field(default_factory=Pose.identity)
    speed: float = 0.0
    safety: str = "normal"


@runtime_checkable
class Robot(Protocol):
    """A robot arm. ``name`` identifies it in messages (for example ``"UR5e at 127.0.0.5"``)."""

    name: str

    def connect(self) -> RobotInfo: ...

    def close(self) -> None: ...

    def read_state(self) -> RobotState: ...

    def move_l(self, T_base_flange: Pose, speed_m_s: float, accel_m_s2: float) -> RobotState:
        """Linear move of the flange to ``T_base_flange``; returns the settled state."""
        ...

    def move_j(self, q: np.ndarray, speed_rad_s: float, accel_rad_s2: float) -> RobotState:
        """Joint move to ``q`` (rad); returns the settled state."""
        ...

    def stop(self) -> None:
        """Stop any motion now. Never raises: failures are logged."""
        ...

    def set_tcp(self, T_flange_tcp: Pose) -> None: ...


@runtime_checkable
class Sensor(Protocol):
    """A contactless sensor giving points in its own frame (m).

    ``kind`` is ``"point"``, ``"stripe"`` or ``"cloud"``. ``read_points`` returns an (N, 3) array;
    N may be 0 when nothing is in range. It raises ``DeviceTimeout`` naming the port and seconds.
    """

    name: str
    kind: str

    def connect(self) -> None: ...

    def close(self) -> None: ...

    def read_points(self, timeout_s: float) -> np.ndarray: ...
