"""What is screened before the joint fit: a dataset in other units, poses whose points lie far
from every other pose's (a flange pose or points in other units, one line in mm: on a plane
such a pose tilts the plane through its far points, a 500 m lever, and no noise estimate tells
it from the rest afterwards), and poses recorded twice (the same flange pose and points: a run
appended twice shrank every one-sigma by 1/sqrt(2)).

Units: m. Points are taken into the reference's frame (``model.points_in_reference_frame``).
"""

from __future__ import annotations

import numpy as np

from cellcal.dataset import Sample
from cellcal.geometry import Pose
from cellcal.model import Batch, points_in_reference_frame
from cellcal.references import SPHERE_RADIUS_MAX_M
from cellcal.stats import median

POINTS_MAX_M = 20.0       # no sensor here measures farther: a median point beyond is in mm
FAR_FACTOR = 10.0         # a pose this many times the typical pose's distance from the rest ...
FAR_MIN_M = 1.0           # ... and this far (beyond an arm's reach of the reference) is far
MIN_POSES = 4
FAR_POINTS = 16           # points a pose these judgements look at (spread over the pose)


def far_poses(batch: Batch, X0: Pose) -> dict[int, float]:
    """{row of ``batch``: distance (m)} of the poses whose median point (of at most
    ``FAR_POINTS``, in the reference's frame, with the sensor at ``X0``) is more than
    ``FAR_FACTOR`` times the median pose's distance and ``FAR_MIN_M`` from the median of all
    poses'."""
    n = len(batch.A_R)
    if n < MIN_POSES:
        return {}
    few = batch.subset(np.arange(n), FAR_POINTS)
    C = _row_medians(points_in_reference_frame(few, X0), few.mask)    # (n, 3)
    mid = np.array([median(C[:, k]) for k in range(3)])
    d = np.linalg.norm(C - mid, axis=1)
    limit = max(FAR_FACTOR * float(median(d)), FAR_MIN_M)
    return {int(k): float(d[k]) for k in np.flatnonzero(d > limit)}


def _row_medians(p: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(n, 3) per row the median of ``p`` (n, m, 3) over the entries ``mask`` (n, m) keeps
    (each row keeps at least one)."""
    q = np.sort(np.where(mask[..., None], p, np.inf), axis=1)
    c = mask.sum(axis=1)
    rows = np.arange(len(p))
    return 0.5 * (q[rows, (c - 1) // 2] + q[rows, c // 2])


def unit_slip(dataset) -> str:
    """A sentence when the dataset's points or sphere are in millimetres (the median of each
    pose's first ``FAR_POINTS`` points farther than ``POINTS_MAX_M`` from the sensor, a radius
    over ``SPHERE_RADIUS_MAX_M``), else ""."""
    ref = dataset.header.reference
    radius = getattr(ref, "radius", 0.0)
    if radius > SPHERE_RADIUS_MAX_M:
        return (f"the reference sphere's radius is {radius:g} m (none is larger than "
                f"{SPHERE_RADIUS_MAX_M:g} m): metres expected (millimetres given?)")
    pts = [np.asarray(s.points, dtype=float).reshape(-1, 3)[:FAR_POINTS]
           for s in dataset.samples if len(s.points)]
    far = float(median(np.linalg.norm(np.concatenate(pts), axis=1))) if pts else 0.0
    if far > POINTS_MAX_M:
        return (f"the points lie a median {far:g} m from the sensor (no sensor here measures "
                f"beyond {POINTS_MAX_M:g} m): metres expected (millimetres given?)")
    return ""


def repeated_poses(samples: list[Sample]) -> dict[int, int]:
    """{index: index of the earlier sample it repeats} for samples whose flange pose and points
    are those of an earlier one, number for number (a measurement is never repeated exactly:
    a run recorded twice)."""
    seen: dict[bytes, list[int]] = {}
    out = {}
    for i, s in enumerate(samples):
        p = np.asarray(s.points, dtype=float).reshape(-1, 3)
        if not len(p):
            continue
        # a key of the flange pose and the first and last points; the rest compared on a match
        key = s.flange.R.tobytes() + s.flange.t.tobytes() + p[0].tobytes() + \
            p[-1].tobytes() + len(p).to_bytes(8, "little")
        same = next((j for j in seen.get(key, ()) if np.array_equal(
            np.asarray(samples[j].points, dtype=float).reshape(-1, 3), p)), None)
        if same is None:
            seen.setdefault(key, []).append(i)
        else:
            out[i] = same
    return out


def report_screened(res, dataset, repeats: dict[int, int], far: dict[int, float]) -> None:
    """The poses left out before the fit, in ``res.skipped_poses`` (with the reason) and in
    one warning each kind (``repeats``: ``repeated_poses``; ``far``: ``far_poses``' distances
    keyed by sample index)."""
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
