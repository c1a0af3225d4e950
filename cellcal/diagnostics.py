"""Plain warnings about the data after a solve: clutter, poses that gave nothing, residual trends.

* Rejected share: points left out by the per-pose segmentation plus points the joint fit
  rejected (Tukey weight 0), over all points. Above ``limit``, or above half when what is
  left determines none of the sensor pose, the result is "mostly clutter" (exit 5).
* Undetermined: all poses one flange pose; none of the sensor pose's six components
  determined (the pose is then the first guess's, and is not printed as a result).
* Skipped poses: the segmentation found no shape there (by id, with the reason). Silent poses:
  kept, but every point rejected by the joint fit.
* Residual patterns: per pose, the share of the residuals' variance a straight trend along the
  stripe (sensor x; for a cloud x and y) explains, and whether that trend is larger than the
  noise model's robot part allows. A trend in most poses points to a wrong sensor model (a scale
  error or a tilt of the laser plane). Units m.
* Sensor distortions: a scale or shear of the sensor's points shared by every pose, tested
  against the per-pose noise model (``cellcal.distortion``).
"""

from __future__ import annotations

import numpy as np

from cellcal import noise_check
from cellcal.distortion import sensor_distortions
from cellcal.linearization import AffineLinearization, affine, linearize, moments
from cellcal.model import Batch, Problem, State
from cellcal.segment import EMPTY_POSE
from cellcal.units_check import ROBOT_LIMIT_M, ROBOT_LIMIT_RAD, SENSOR_LIMIT_M

TREND_SHARE = 0.5       # a trend explaining more than half the variance ...
TREND_EXCESS = 3.0      # ... and larger than this many times the model's robot part
TREND_POINTS = 200      # points per pose the trend is judged on (spread along the stripe)


def _ids(dataset, rows) -> list:
    out = []
    for i in rows:
        s = dataset.samples[i]
        out.append(s.id if s.id is not None else int(i))
    return out


def _trend_sums(problem: Problem, batch: Batch, state: State, noise, inliers, axes):
    """Per pose over its inliers: (count, Sxx (a, a), Sxr (a,), the residuals' centred sum of
    squares, the robot variance summed), with X the sensor coordinates ``axes`` and r the
    residuals; a plane's many points through their moments (``cellcal.linearization``)."""
    w = (inliers & batch.mask).astype(float)                     # (n, m) 1 for inliers
    if affine(problem, batch):
        lin = AffineLinearization(problem, batch, state, jacobian=False)
        M = moments(batch, w)                                    # (n, 4, 4) of [1, p]
        Wr = lin.W[:, :, 0]                                      # r = [1, p] @ Wr
        Ws = lin.W[:, :, 1:] * noise.robot_sqrt_cov
        cnt = M[:, 0, 0]
        c = np.maximum(cnt, 1.0)
        MWr = np.einsum("nij,nj->ni", M, Wr)
        ix = [1 + a for a in axes]
        Sxx = M[:, ix][:, :, ix] - M[:, 0, ix][:, :, None] * M[:, 0, ix][:, None, :] / \
            c[:, None, None]
        Sxr = MWr[:, ix] - M[:, 0, ix] * MWr[:, :1] / c[:, None]
        tot = np.einsum("ni,ni->n", Wr, MWr) - MWr[:, 0] ** 2 / c
        robot = np.einsum("nij,nik,njk->n", M, Ws, Ws)
        return cnt, Sxx, Sxr, tot, robot
    lin = linearize(problem, batch, state, jacobian=False)
    robot_var = np.maximum(lin.variance(noise) - noise.sensor_m ** 2, 0.0)
    cnt = w.sum(axis=1)
    c = np.maximum(cnt, 1.0)
    r, X = lin.r, batch.p_s[:, :, axes]                          # (n, m, a) along the stripe
    # centred on the inliers' means
    Xc = X - np.matmul(w[:, None, :], X) / c[:, None, None]
    rc = r - (w * r).sum(axis=1)[:, None] / c[:, None]
    XcwT = (Xc * w[..., None]).transpose(0, 2, 1)                 # (n, a, m)
    return (cnt, np.matmul(XcwT, Xc), np.matmul(XcwT, rc[..., None])[..., 0],
            np.einsum("km,km->k", w, rc * rc), np.einsum("km,km->k", w, robot_var))


def residual_patterns(problem: Problem, batch: Batch, state: State, noise, inliers,
                      dataset) -> list[dict]:
    if problem.sensor_kind == "point" or inliers is None:
        return []
    if not affine(problem, batch):
        batch, inliers = batch.thin(TREND_POINTS, inliers)    # a trend shows in fewer points
    axes = [0, 1] if problem.sensor_kind == "cloud" else [0]
    cnt, Sxx, Sxr, tot, robot = _trend_sums(problem, batch, state, noise, inliers, axes)
    rows = np.flatnonzero(cnt >= 10)
    if not len(rows):
        return []
    # per pose: r regressed on a straight trend in X
    cnt, Sxx, Sxr, tot, robot = cnt[rows], Sxx[rows], Sxr[rows], tot[rows], robot[rows]
    explained = np.einsum("ka,kab,kb->k", Sxr, np.linalg.pinv(Sxx, hermitian=True), Sxr)
    share = np.where(tot > 0, explained / np.where(tot > 0, tot, 1.0), 0.0)
    size = np.sqrt(np.maximum(explained, 0.0) / cnt)
    allowed = np.sqrt(robot / cnt + noise.sensor_m ** 2 / cnt)
    out = []
    for k in np.flatnonzero((share > TREND_SHARE) & (size > TREND_EXCESS * allowed)):
        i = int(batch.pose_index[rows[k]])
        out.append({"id": _ids(dataset, [i])[0], "trend_share": float(share[k]),
                    "trend_rms_m": float(size[k]), "allowed_m": float(allowed[k])})
    return out


def finish_diagnostics(res, problem: Problem, batch: Batch, n_total: int, shapes, dataset,
                       limit: float) -> None:
    """Fill the result's warning fields in place."""
    inl = res.inliers
    n_seg = (n_total - batch.n_points) // batch.per_point          # counted in points
    n_fit = int((batch.per_point_view(batch.mask) & ~batch.per_point_view(inl)).sum()) \
        if inl is not None else 0
    res.rejected_segmentation = int(n_seg)
    res.outliers = int(n_seg + n_fit)
    res.rejected_share = (n_seg + n_fit) / max(n_total // batch.per_point, 1)
    res.skipped_poses = [{"id": s.id, "reason": s.reason} for s in (shapes or []) if not s.found]
    empty = [str(d["id"]) for d in res.skipped_poses if d["reason"] == EMPTY_POSE]
    missed = [str(d["id"]) for d in res.skipped_poses if d["reason"] != EMPTY_POSE]
    if missed:
        res.warnings.append(f"{len(missed)} pose(s) left out, the expected "
                            f"{shapes[0].shape} not found: {', '.join(missed)}")
    if empty:
        res.warnings.append(f"{len(empty)} pose(s) left out, the sensor gave no points: "
                            f"{', '.join(empty)}")
    if inl is not None:
        silent = np.flatnonzero(~(inl & batch.mask).any(axis=1))
        res.silent_poses = _ids(dataset, batch.pose_index[silent])
        if res.silent_poses:
            res.warnings.append("pose(s) with every point rejected by the joint fit: "
                                + ", ".join(map(str, res.silent_poses)))
    if res.rejected_share > 0.2:
        res.warnings.append(f"{res.rejected_share:.0%} of the points were rejected as clutter "
                            f"or outliers ({n_seg} by the per-pose shape search, {n_fit} by the "
                            "joint fit)")
    if res.rejected_share > limit or (res.determines_nothing
                                      and res.rejected_share > UNDETERMINED_CLUTTER):
        why = f"limit {limit:.0%}" if res.rejected_share > limit else \
            "and what is left determines none of the sensor pose"
        res.clutter = (f"mostly clutter: {_share(res.rejected_share, limit)} of the points are "
                       f"not on the reference ({why}); aim the sensor at the reference and let "
                       "it fill more of the view (closer, or the view cropped to it)")
        res.warnings.append(res.clutter)
        # no one-sigma for a pose fitted to clutter, nor a noise estimated from its fit: a
        # number there would be trusted (a robot noise of 66 m was printed)
        res.std_position = res.std_orientation = [None] * 3
        res.std_position_empirical = res.std_orientation_empirical = [None] * 3
        res.noise_check = res.noise = res.model_noise = res.prediction_error = None
        res.noise_dof = None
        res.warnings = [w for w in res.warnings if not w.startswith(noise_check.WARNINGS)]
    noise = res.model_noise or res.noise
    if noise is not None:
        res.residual_patterns = residual_patterns(problem, batch, State(res.sensor_pose,
                                                                        res.reference),
                                                  noise, inl, dataset)
        held = np.array([d.vector for d in res.unobservable]).T if res.unobservable else None
        # nothing determined: nothing a distortion could be told from. Judged at the fit's
        # own minimum: a held direction moved back to the first guess leaves a misfit there
        # (a turn barely seen at the solution is seen 3 degrees off it) that a depth scale
        # would otherwise take up
        res.sensor_distortions = sensor_distortions(
            problem, batch, res.fitted_state or State(res.sensor_pose, res.reference), noise, inl,
            res.std_position_larger + res.std_orientation_larger, held) \
            if inl is not None and not res.determines_nothing else []
        for d in res.sensor_distortions:
            sh = d["shift"]
            pos = max((abs(v) for v in sh[:3] if v is not None), default=0.0)
            rot = max((abs(v) for v in sh[3:] if v is not None), default=0.0)
            res.warnings.append(
                f"the sensor model looks wrong: {d['name']} of about {-d['amplitude']:+.2%} "
                f"({d['z']:.0f} sigma), the same in every pose, which robot noise does not "
                f"explain; it accounts for {d['rms_explained']:.0%} of the residuals' rms, and "
                f"allowing for it moves the result by up to {pos * 1e3:.3f} mm / "
                f"{np.degrees(rot):.3f} deg ({d['shift_sigmas']:.1f} times its one-sigma): "
                "check the sensor's own calibration before trusting this result")
        n_rows = len(batch.A_R)
        if n_rows >= 3 and len(res.residual_patterns) >= max(2, n_rows // 2):
            along = "along the stripe" if problem.sensor_kind == "stripe" else "across the image"
            res.warnings.append(
                f"the residuals follow a straight trend {along} in {len(res.residual_patterns)} "
                f"of {n_rows} poses, larger than the robot noise explains: the sensor model may "
                "be wrong (a scale error or a tilt of the laser plane)")
    _undetermined(res, batch)
    _disagreement(res)
    if res.failure and not res.clutter:
        res.warnings.append(res.failure)
        # no one-sigma for a pose not to be trusted (a robot error of 8 mm / 24 deg per pose
        # gave a confident pose 260 mm off with exit 0); the diagnostics above were judged
        # with it (a scale along the stripe is also a radius that looks wrong)
        res.std_position = res.std_orientation = [None] * 3
        res.std_position_empirical = res.std_orientation_empirical = [None] * 3


UNDETERMINED_CLUTTER = 0.5   # rejected share above which an undetermined result is clutter
SAME_POSE_M = 1e-3        # flange poses closer than this (and SAME_POSE_RAD) count as one: a
SAME_POSE_RAD = 0.0087    # robot's noise (0.03 mm / 0.01 deg) spreads one pose repeated


def _undetermined(res, batch: Batch) -> None:
    """Say so when the poses are all one, and when the data determine none of the sensor
    pose's six components (the pose given then is the first guess's)."""
    n = len(batch.A_R)
    if n >= 2:
        # every pose's known transform against the first (the same test for either mount)
        moved = np.linalg.norm(batch.A_t - batch.A_t[0], axis=1).max()
        cos = (np.einsum("ij,nij->n", batch.A_R[0], batch.A_R) - 1.0) / 2.0
        turned = float(np.arccos(np.clip(cos.min(), -1.0, 1.0)))
        if moved <= SAME_POSE_M and turned <= SAME_POSE_RAD:
            res.warnings.append(
                f"all {n} poses with points are the same flange pose (within "
                f"{SAME_POSE_M * 1e3:.1f} mm / {np.degrees(SAME_POSE_RAD):.2f} deg): a "
                "calibration needs poses that differ in position and orientation")
    if res.determines_nothing and not res.clutter:
        res.warnings.append("the data determine none of the sensor pose's six components: "
                            "the pose and the reference given are the first guess's, not a "
                            "result")
    elif res.clutter:
        res.warnings.append("no result: the pose and the reference given are the first "
                            "guess's")


def _share(share: float, limit: float) -> str:
    """``share`` as a percentage, with up to two decimals where fewer would read as the
    ``limit`` itself ("95% (limit 95%)")."""
    for digits in (0, 1, 2):
        text = f"{share:.{digits}%}"
        if float(text[:-1]) != round(limit * 100, digits):
            break
    return text


JACKKNIFE_POSES = 6       # fewer poses: the jackknife's disagreement names no robot error


def _disagreement(res) -> None:
    model = [v for v in res.std_position + res.std_orientation]
    emp = [v for v in res.std_position_empirical + res.std_orientation_empirical]
    ratios = [e / m for m, e in zip(model, emp) if m is not None and e is not None and m > 0]
    if not ratios:
        return
    hi = max(ratios)
    n_poses = len(res.residuals_per_pose)
    if hi > 2.0 and n_poses < JACKKNIFE_POSES:
        res.warnings.append(
            f"with {n_poses} poses the leave-one-pose-out one-sigma (up to {hi:.1f} times the "
            "model's) says little about the robot; tolerances are judged on the larger figure")
    elif hi > 2.0:
        rn = res.model_noise or res.noise
        size = (f" of about {rn.robot_position_m * 1e3:.2f} mm / "
                f"{np.degrees(rn.robot_orientation_rad):.3f} deg per pose (the per-pose model's "
                "estimate)") if rn is not None and rn.robot_position_m > 0 else ""
        res.warnings.append(
            f"the residuals are not explained by the noise model (the leave-one-pose-out "
            f"one-sigma is up to {hi:.1f} times the model's): expect systematic robot error"
            f"{size}; tolerances are judged on the larger figure")
    elif hi < 0.5 and len(res.residuals_per_pose) >= 8:
        # in every component: a pessimistic model makes them all too large, while one
        # component below half is common by chance with 8-20 poses (and in a third to two
        # thirds of 8-10-pose sets whose header stated the true noise; an outside audit)
        res.warnings.append("the leave-one-pose-out one-sigma is below half the model's in "
                            "every component: the noise model may be pessimistic")




def implausible_noise(noise, sensor_kind: str) -> str:
    """The failure when an estimated noise (``noise``, m and rad) is beyond any arm's or
    sensor's: the flange poses and the points do not belong together; else "". A point
    sensor's robot part is not judged: one reading a pose cannot tell it from the sensor's
    (there it is a floor, not a reading)."""
    if noise is None:
        return ""
    robot = sensor_kind != "point" and (noise.robot_position_m > ROBOT_LIMIT_M
                                        or noise.robot_orientation_rad > ROBOT_LIMIT_RAD)
    if not robot and noise.sensor_m <= SENSOR_LIMIT_M[sensor_kind]:
        return ""
    need = (f"a robot error of {noise.robot_position_m * 1e3:.2f} mm / "
            f"{np.degrees(noise.robot_orientation_rad):.2f} deg per pose, where an arm repeats "
            "to about 0.03-0.1 mm" if robot else
            f"a sensor noise of {noise.sensor_m * 1e3:.2f} mm per point, more than any "
            f"{sensor_kind} sensor's ({SENSOR_LIMIT_M[sensor_kind] * 1e3:g} mm)")
    return (f"the flange poses do not fit the points: the residuals need {need}: check the "
            "flange poses (metres, a rotation vector in radians), that each pose's points are "
            "its own (a recorder one line off), the points' units (metres) and the "
            "reference's size; no result is given")
