"""The result of a solve, and its spec form (``docs/format.md``, section Result).

Units m and rad. ``std_position`` (3, m, along the parent frame's axes) and ``std_orientation``
(3, rad, about the sensor's own axes) hold ``None`` for a held or unobservable component.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cellcal.geometry import Pose
from cellcal.noise import NoiseModel
from cellcal.references import Reference


@dataclass
class SolveResult:
    """What a solve found. Units m and rad; ``std_*`` per the spec (None: held/unobservable)."""

    sensor_pose: Pose
    reference: Reference
    converged: bool
    iterations: int
    rms: float
    max_abs: float
    std_position: list
    std_orientation: list
    unobservable: list
    outliers: int
    method: str
    noise: NoiseModel | None
    history: list[float] = field(default_factory=list)
    residuals_per_pose: list[np.ndarray] = field(default_factory=list)
    message: str = ""
    covariance: np.ndarray | None = None
    global_start: bool = False
    # added by issue 10 (docs/format.md, "Solver result fields and exit codes (added)")
    std_position_empirical: list = field(default_factory=lambda: [None] * 3)
    std_orientation_empirical: list = field(default_factory=lambda: [None] * 3)
    warnings: list = field(default_factory=list)
    rejected_share: float = 0.0
    rejected_segmentation: int = 0
    skipped_poses: list = field(default_factory=list)     # [{"id", "reason"}]
    silent_poses: list = field(default_factory=list)      # ids of poses left with no inlier
    residual_patterns: list = field(default_factory=list)  # [{"id", "trend_share", ...}]
    sensor_distortions: list = field(default_factory=list)  # [{"name", "amplitude", ...}]
    radius_check: dict | None = None   # {"stated_m", "fitted_m", "std_m", ..., "wrong"}
    noise_check: dict | None = None
    noise_dof: float | None = None     # behind the noise estimate, when it is used
    prediction_error: dict | None = None
    weights: str = "model"
    starts: list = field(default_factory=list)
    alternatives: list = field(default_factory=list)
    ambiguous: str = ""
    clutter: str = ""
    failure: str = ""                  # a result not to be trusted (exit 1), in words
    model_noise: NoiseModel | None = None  # the per-pose model's estimate (beside plain weights)
    inliers: np.ndarray | None = None     # (n, m) over the solved batch; not in the JSON
    # the fit's own minimum, where held directions were then moved back to the first guess
    # (a ``model.State``; not in the JSON)
    fitted_state: object = None

    @property
    def std_position_larger(self) -> list:
        return _larger(self.std_position, self.std_position_empirical)

    @property
    def std_orientation_larger(self) -> list:
        return _larger(self.std_orientation, self.std_orientation_empirical)

    @property
    def determines_nothing(self) -> bool:
        """Converged, yet none of the sensor pose's six components is determined."""
        return self.converged and all(v is None for v in self.std_position + self.std_orientation)

    @property
    def exit_code(self) -> int:
        """1 not converged or a failure, 5 mostly clutter, 4 ambiguous, 3 unobservable
        direction, else 0."""
        if not self.converged:
            return 1
        if self.clutter:
            return 5
        if self.failure:
            return 1
        if self.ambiguous:
            return 4
        return 3 if self.unobservable else 0

    def to_spec_dict(self) -> dict:
        return _clean({
            "sensor_pose": [float(x) for x in self.sensor_pose.as_ur()],
            "reference": self.reference.to_dict(),
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "rms": float(self.rms),
            "max_abs": float(self.max_abs),
            "std": {"position": self.std_position, "orientation": self.std_orientation},
            "unobservable": [d.to_dict() for d in self.unobservable],
            "outliers": int(self.outliers),
            "exit": self.exit_code,
            "std_empirical": {"position": self.std_position_empirical,
                              "orientation": self.std_orientation_empirical},
            "std_larger": {"position": self.std_position_larger,
                           "orientation": self.std_orientation_larger},
            "weights": self.weights,
            "prediction_error": self.prediction_error,
            "noise": None if self.noise is None else self.noise.to_dict(),
            "noise_model": None if self.model_noise is None else self.model_noise.to_dict(),
            "noise_check": self.noise_check,
            "noise_dof": self.noise_dof,
            "rejected_share": float(self.rejected_share),
            "skipped_poses": self.skipped_poses,
            "silent_poses": self.silent_poses,
            "residual_patterns": self.residual_patterns,
            "sensor_distortions": self.sensor_distortions,
            "radius_check": self.radius_check,
            "warnings": list(self.warnings),
            "ambiguous": self.ambiguous or None,
            "alternatives": self.alternatives,
            "clutter": self.clutter or None,
            "failure": self.failure or None,
        })


def _clean(v):
    """Non-finite floats become None (JSON has no NaN); numpy scalars become Python's."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if np.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def _larger(a: list, b: list) -> list:
    """Elementwise the larger of two one-sigma lists (None stays None)."""
    return [None if x is None else (x if y is None else max(x, y)) for x, y in zip(a, b)]
