"""What is screened before the joint fit: a dataset in other units, poses whose points lie far
from every other pose's (a flange pose or points in other units, one line in mm: on a plane
such a pose tilts the plane through its far points, a 500 m lever, and no noise estimate tells
it from the rest afterwards), and poses recorded twice (the same flange pose and points: a run
appended twice shrank every one-sigma by 1/sqrt(2)).

Units: m. Points are taken into the reference's frame (``frames.points_in_carrier``).
"""

from __future__ import annotations

import numpy as np

from cellcal import frames
from cellcal.dataset import Sample
from cellcal.geometry import Pose
from cellcal.stats import median

POINTS_MAX_M = 20.0       # no sensor here measures farther: a median point beyond is in mm
RADIUS_MAX_M = 1.0        # no reference sphere is larger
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


def unit_slip(dataset) -> str:
    """A sentence when the dataset's points or sphere are in millimetres (a median point
    farther than ``POINTS_MAX_M`` from the sensor, a radius over ``RADIUS_MAX_M``), else ""."""
    ref = dataset.header.reference
    radius = getattr(ref, "radius", 0.0)
    if radius > RADIUS_MAX_M:
        return (f"the reference sphere's radius is {radius:g} m (none is larger than "
                f"{RADIUS_MAX_M:g} m): metres expected (millimetres given?)")
    dist = [float(median(np.linalg.norm(np.asarray(s.points, dtype=float).reshape(-1, 3),
                                        axis=1))) for s in dataset.samples if len(s.points)]
    if dist and median(np.array(dist)) > POINTS_MAX_M:
        return (f"the points lie a median {median(np.array(dist)):g} m from the sensor (no "
                f"sensor here measures beyond {POINTS_MAX_M:g} m): metres expected "
                "(millimetres given?)")
    return ""


def repeated_poses(samples: list[Sample]) -> dict[int, int]:
    """{index: index of the earlier sample it repeats} for samples whose flange pose and points
    are those of an earlier one, number for number (a measurement is never repeated exactly:
    a run recorded twice)."""
    seen: dict[bytes, int] = {}
    out = {}
    for i, s in enumerate(samples):
        p = np.asarray(s.points, dtype=float)
        if not len(p):
            continue
        key = np.asarray(s.flange.as_ur(), dtype=float).tobytes() + p.tobytes()
        if key in seen:
            out[i] = seen[key]
        else:
            seen[key] = i
    return out


def report_screened(res, dataset, repeats: dict[int, int], far: dict[int, float]) -> None:
    """The poses left out before the fit, in ``res.skipped_poses`` (with the reason) and in
    one warning each kind (``repeats``: ``repeated_poses``; ``far``: ``far_poses``)."""
    ids = [s.id for s in dataset.samples]
    if repeats:
        res.skipped_poses += [{"id": ids[i], "reason": f"the same flange pose and points as "
                               f"pose {ids[j]}"} for i, j in repeats.items()]
        res.warnings.append(f"{len(repeats)} pose(s) repeat an earlier one number for number (a "
                            "run recorded twice?), counted once: "
                            + ", ".join(str(ids[i]) for i in repeats))
    if far:
        res.skipped_poses += [{"id": ids[i], "reason": f"its points lie {d:.1f} m from the "
                               "other poses'"} for i, d in far.items()]
        res.warnings.append(f"{len(far)} pose(s) left out, their points lie far from every other "
                            f"pose's ({', '.join(f'{d:.1f} m' for d in far.values())}: a flange "
                            "pose or points in other units?): "
                            + ", ".join(str(ids[i]) for i in far))
