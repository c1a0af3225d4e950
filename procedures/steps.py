"""The steps a procedure yields, and the poses of a plan they refer to.

A procedure is a generator: it yields a step, the engine carries it out and sends the result
back (``result = yield Move(...)``). Units: metres and radians; poses are
``cellcal.geometry.Pose`` (``T_base_flange``: the flange in the robot base frame).

=========  ===========================================  =================================
step       what the engine does                          what it sends back
=========  ===========================================  =================================
Move       moves the robot (joints ``q`` when given,     the settled ``RobotState``
           else a linear move of the flange)
Settle     reads the state until the robot is still,     the ``RobotState``
           then waits ``dwell_s``
Measure    reads the robot state, then the sensor        ``Measurement`` (points, state)
           (``averaging`` reads, outliers rejected)
Prompt     asks the user (yes/no, or "press Enter")      ``bool`` (Enter counts as yes)
Record     appends the last measurement as one sample     the ``Sample`` written
           to the dataset (flushed and fsynced)
=========  ===========================================  =================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from cellcal.geometry import Pose
from cellcal.protocols import RobotState


@dataclass(frozen=True)
class Move:
    """Move to a plan pose. ``q`` (rad) when known: a joint move; otherwise a linear one."""

    pose_id: Any
    T_base_flange: Pose
    q: Optional[np.ndarray] = None


@dataclass(frozen=True)
class Settle:
    """Wait for the robot to be still (speed below ``speed_rad_s``), then ``dwell_s`` more."""

    dwell_s: float = 0.0
    speed_rad_s: float = 1e-3
    timeout_s: float = 10.0


@dataclass(frozen=True)
class Measure:
    """Read the sensor ``averaging`` times (timeout per read ``timeout_s``)."""

    averaging: int = 1
    timeout_s: float = 1.0


@dataclass(frozen=True)
class Prompt:
    """Ask the user. ``enter=True``: wait for Enter (e.g. after jogging), otherwise yes/no."""

    text: str
    enter: bool = False
    default: bool = False


@dataclass(frozen=True)
class Record:
    """Write the last measurement as the sample ``pose_id`` of the dataset."""

    pose_id: Any


@dataclass
class Measurement:
    """Points in the sensor frame (N, 3), m, and the robot state read just before them."""

    points: np.ndarray
    state: RobotState
    spread_m: Optional[float] = None
    reads: int = 1
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class PlannedPose:
    """One pose of a plan: ``id`` is its index in the plan (the dataset sample's ``id``)."""

    id: int
    T_base_flange: Pose
    q: Optional[np.ndarray] = None

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"id": self.id,
                             "flange": [float(x) for x in self.T_base_flange.as_ur()]}
        if self.q is not None:
            d["q"] = [float(x) for x in self.q]
        return d

    @staticmethod
    def from_dict(d: dict) -> "PlannedPose":
        q = d.get("q")
        return PlannedPose(int(d["id"]), Pose.from_ur(d["flange"]),
                           None if q is None else np.asarray(q, dtype=float))


@dataclass
class RunPlan:
    """The poses a run will visit, in order, with the home pose it was planned from."""

    poses: list[PlannedPose]
    home: PlannedPose
    predicted: dict = field(default_factory=dict)


def measure_poses(poses: list[PlannedPose], done_ids: set, averaging: int = 1,
                  timeout_s: float = 1.0, dwell_s: float = 0.0):
    """The procedure of a calibration or verification run: every pose not yet in ``done_ids``
    is visited, measured and recorded, in plan order. Returns the number of poses recorded."""
    recorded = 0
    for pose in poses:
        if pose.id in done_ids:
            continue
        yield Move(pose.id, pose.T_base_flange, pose.q)
        yield Settle(dwell_s=dwell_s)
        yield Measure(averaging=averaging, timeout_s=timeout_s)
        yield Record(pose.id)
        recorded += 1
    return recorded
