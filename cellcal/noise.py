"""The noise model of one measurement: sensor noise per point plus the robot's repeatability.

All one-sigma: ``sensor_m`` (m, per point, along the surface normal), ``robot_position_m`` (m,
per axis of the flange pose), ``robot_orientation_rad`` (rad, per axis). The robot's error is
shared by every point of a pose, so a pose's residuals have the covariance
``sensor_m**2 * I + G C G^T`` with ``G`` the residuals' derivative by the flange pose (6 columns,
translation then rotation) and ``C = diag(robot_position_m**2 * 3, robot_orientation_rad**2 * 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEFAULT_SENSOR_M = 1e-5
DEFAULT_ROBOT_POSITION_M = 3e-5
DEFAULT_ROBOT_ORIENTATION_RAD = 2e-5


@dataclass(frozen=True)
class NoiseModel:
    sensor_m: float = DEFAULT_SENSOR_M
    robot_position_m: float = DEFAULT_ROBOT_POSITION_M
    robot_orientation_rad: float = DEFAULT_ROBOT_ORIENTATION_RAD

    def __post_init__(self):
        for name in ("sensor_m", "robot_position_m", "robot_orientation_rad"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"noise {name} must be a finite number >= 0, got {v}")
        if self.sensor_m <= 0 and self.robot_position_m <= 0:
            raise ValueError("noise: sensor_m or robot_position_m must be positive")

    @property
    def plain(self) -> bool:
        """No robot part: plain per-point weights (nothing shared within a pose)."""
        return self.robot_position_m == 0 and self.robot_orientation_rad == 0

    @property
    def robot_sqrt_cov(self) -> np.ndarray:
        """``C^(1/2)`` as a (6,) diagonal: translation (m) then rotation (rad)."""
        return np.array([self.robot_position_m] * 3 + [self.robot_orientation_rad] * 3)

    def scaled(self, sensor_factor: float, robot_factor: float) -> "NoiseModel":
        return NoiseModel(self.sensor_m * sensor_factor, self.robot_position_m * robot_factor,
                          self.robot_orientation_rad * robot_factor)

    @staticmethod
    def from_header(noise: dict | None) -> "NoiseModel | None":
        """From a dataset header's ``noise`` object (missing keys take the defaults); None
        when there is none, or when it says the sensor is exact (``sensor: 0``, which no sensor
        is: no statement to weight by, the noise is estimated)."""
        if not noise or noise.get("sensor", DEFAULT_SENSOR_M) == 0:
            return None
        return NoiseModel(noise.get("sensor", DEFAULT_SENSOR_M),
                          noise.get("robot_position", DEFAULT_ROBOT_POSITION_M),
                          noise.get("robot_orientation", DEFAULT_ROBOT_ORIENTATION_RAD))

    def to_dict(self) -> dict:
        return {"sensor": self.sensor_m, "robot_position": self.robot_position_m,
                "robot_orientation": self.robot_orientation_rad}
