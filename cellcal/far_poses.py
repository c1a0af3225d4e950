"""Poses whose points lie far from every other pose's, under the first guess: a flange pose or
points in other units (one line in mm), or another cell's line. Left out before the joint fit:
on a plane such a pose tilts the plane through its far points (a 500 m lever), and no noise
estimate tells it from the rest afterwards.

Units: m. Points are taken into the reference's frame (``frames.points_in_carrier``).
"""

from __future__ import annotations

import numpy as np

from cellcal import frames
from cellcal.dataset import Sample
from cellcal.geometry import Pose
from cellcal.stats import median

FAR_FACTOR = 10.0         # a pose this many times the typical pose's distance from the rest ...
FAR_MIN_M = 1.0           # ... and this far (beyond an arm's reach of the reference) is far
MIN_POSES = 4


def far_poses(samples: list[Sample], mount: str, X0: Pose) -> dict[int, float]:
    """{index into ``samples``: distance (m)} of the poses whose median point (in the
    reference's frame, with the sensor at ``X0``) is more than ``FAR_FACTOR`` times the median
    pose's distance and ``FAR_MIN_M`` from the median of all poses'."""
    centres, idx = [], []
    for i, s in enumerate(samples):
        p = np.asarray(s.points, dtype=float).reshape(-1, 3)
        if len(p):
            q = frames.points_in_carrier(mount, s.flange, X0, p)
            centres.append(np.array([median(q[:, k]) for k in range(3)]))
            idx.append(i)
    if len(centres) < MIN_POSES:
        return {}
    C = np.array(centres)
    mid = np.array([median(C[:, k]) for k in range(3)])
    d = np.linalg.norm(C - mid, axis=1)
    limit = max(FAR_FACTOR * float(median(d)), FAR_MIN_M)
    return {idx[k]: float(d[k]) for k in np.flatnonzero(d > limit)}
