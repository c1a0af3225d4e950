"""The starts' fits compared: one robust score for all of them, and the verdict when two
distinct solutions fit about equally well (exit 4), with what the data cannot see (a turn about
an unobservable axis) taken out first. Units: m and rad; a candidate's ``fit`` is a
``cellcal.local_fit.LocalFit`` (state, IRLS weights per point, observability)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cellcal.geometry import Pose, so3_exp, so3_log
from cellcal.model import Batch, Problem, State, residuals
from cellcal.result import SolveResult

if TYPE_CHECKING:
    from cellcal.local_fit import LocalFit

SAME_RESIDUALS = 0.05     # rivals whose residuals differ by less than this share are one
AMBIGUITY_RATIO = 1.25    # a distinct solution whose robust score is within this factor
INLIER_SIGMAS = 3.0       # the best fit's inliers, for comparing a rival on them: within this
                          # many robust sigma; a rival whose squared sum there exceeds the
WORSE_CHI2 = 25.0         # best's by this many variances fits them worse than chance


@dataclass
class Candidate:
    label: str
    fit: LocalFit
    score: float = np.inf


def robust_score(fit: LocalFit, batch: Batch) -> float:
    """Lower is better: rms of inliers, penalised by the fraction of points rejected."""
    rms, n = inlier_rms(fit, batch)
    return rms * (1.0 + 20.0 * (1.0 - n / max(batch.n_points, 1))) if n else np.inf


def inlier_rms(fit: LocalFit, batch: Batch) -> tuple[float, int]:
    """(rms of the inliers m, their number)."""
    inl = fit.weights > 0.5
    r = residuals(batch, fit.state)
    return (float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else np.inf), int(inl.sum())


def score_all(cands: list[Candidate], batch: Batch) -> None:
    """A common truncated-quadratic score (m): each candidate's residuals clipped at four
    times the best inlier rms among the candidates that keep at least half the points, so
    all are judged on one scale (a fit of a few points alone can fit them exactly)."""
    rs = [residuals(batch, c.fit.state)[batch.mask] for c in cands]
    kept = [float(np.sqrt(np.mean(r[w] ** 2))) for r, w in
            ((r, c.fit.weights[batch.mask] > 0.5) for r, c in zip(rs, cands))
            if w.any() and w.sum() >= 0.5 * w.size]
    clip = 4 * (min(kept) if kept else min(robust_score(c.fit, batch) for c in cands))
    for c, r in zip(cands, rs):
        c.score = float(np.sqrt(np.mean(np.minimum(r ** 2, clip ** 2)))) if r.size else np.inf
        if not np.all(np.isfinite(c.fit.state.X.t)):
            c.score = np.inf


def turned_like(X: Pose, like: Pose, unobservable: list) -> Pose:
    """``X`` turned about each sensor axis along which ``unobservable`` holds a pure rotation,
    to ``like``'s angle about it (the same solution, as the data see it)."""
    for d in unobservable:
        o = np.abs(np.asarray(d.orientation))
        if np.linalg.norm(d.position) > 1e-6 or o.max() < 1 - 1e-6:
            continue
        k = int(np.argmax(o))
        i, j = (k + 1) % 3, (k + 2) % 3
        Q = X.R.T @ like.R
        phi = np.arctan2(Q[j, i] - Q[i, j], Q[i, i] + Q[j, j])
        axis = np.zeros(3)
        axis[k] = phi
        X = Pose(X.R @ so3_exp(axis), X.t)
    return X


def along_the_seen(X: Pose, Y: Pose, unobservable: list, lever_m: float) -> tuple[float, float]:
    """``(m, rad)`` between two sensor poses once the part of their difference along the
    ``unobservable`` directions' sensor-pose parts is taken out (least squares in
    metre-equivalent units, a turn times ``lever_m``): two fits apart only along what the data
    cannot see are one solution, however far apart."""
    d = np.concatenate([X.t - Y.t, so3_log(Y.R.T @ X.R) * lever_m])
    N = np.array([np.concatenate([u.position, np.asarray(u.orientation) * lever_m])
                  for u in unobservable]).T if unobservable else np.zeros((6, 0))
    N = N[:, np.linalg.norm(N, axis=0) > 1e-9] if N.size else N
    if N.shape[1]:
        d = d - N @ np.linalg.lstsq(N, d, rcond=None)[0]
    return float(np.linalg.norm(d[:3])), float(np.linalg.norm(d[3:])) / lever_m


def hold_pure_rotations(res: SolveResult, state0: State) -> None:
    """An unobservable direction that is a pure rotation about one of the sensor's axes (the
    beam of a point sensor) stays where the first guess put it: a search over orientations
    may have turned it anywhere, and the data cannot tell."""
    res.sensor_pose = turned_like(res.sensor_pose, state0.X, res.unobservable)


def ambiguity(res: SolveResult, best: Candidate, cands: list, problem: Problem,
               refine=None, anchor: State | None = None, batch: Batch | None = None) -> None:
    """A start that reached a distinct solution (farther than three of the larger one-sigma,
    and 0.5 mm / 0.5 degrees) scoring within ``AMBIGUITY_RATIO`` of the best: ambiguous.
    ``refine`` (state -> state): a rival's search fit carried to convergence under the weights
    of ``anchor``, the best start's own converged fit, and judged against it: two search fits
    that stopped early along one flat valley are not two solutions. Nor are two whose residuals
    on ``batch`` are the same point by point (``SAME_RESIDUALS`` of their rms): the data cannot
    tell them apart at all (a turn about an unobservable axis, by any angle)."""
    sp = [v for v in res.std_position_larger if v is not None]
    so = [v for v in res.std_orientation_larger if v is not None]
    if not sp and not so:
        return                  # nothing of the sensor pose is determined: no two solutions
    lim_p = max(3 * float(np.linalg.norm(sp)) if sp else 0.0, 5e-4)
    lim_r = max(3 * float(np.linalg.norm(so)) if so else 0.0, np.radians(0.5))

    def distinct(X: Pose, Y: Pose) -> bool:
        """Apart by more than the limits, once turned alike about what the data cannot see
        and with the difference along the other unobservable directions taken out."""
        X = turned_like(X, Y, res.unobservable)
        dp, dr = along_the_seen(X, Y, res.unobservable, lever_m)
        return dp > lim_p or dr > lim_r

    lever_m = batch.length_sample()[1] if batch is not None and batch.mask.any() else 0.1

    ra = residuals(batch, anchor)[batch.mask] if batch is not None and anchor is not None \
        else None
    rivals = []
    for c in cands:
        if c is best or not np.isfinite(c.score) or \
                c.score > AMBIGUITY_RATIO * max(best.score, 1e-12) or \
                not distinct(c.fit.state.X, res.sensor_pose):
            continue
        st = c.fit.state
        if refine is not None and anchor is not None:
            st = refine(st)
            if not distinct(st.X, anchor.X):
                continue
        if ra is not None:
            rb = residuals(batch, st)[batch.mask]
            if np.sqrt(np.mean((ra - rb) ** 2)) < SAME_RESIDUALS * np.sqrt(np.mean(ra ** 2)):
                continue
            # judged on the best's own inliers: with many outliers the clipped scores of all
            # starts are alike, whatever their fit of the points that count; a rival that fits
            # them worse by more than chance (chi-square over the points) is none
            keep = np.abs(ra) <= INLIER_SIGMAS * 1.4826 * max(float(np.median(np.abs(ra))),
                                                              1e-12)
            ss_a, ss_b = float(np.sum(ra[keep] ** 2)), float(np.sum(rb[keep] ** 2))
            if keep.sum() > 1 and (ss_b - ss_a) / max(ss_a / keep.sum(), 1e-30) > WORSE_CHI2:
                continue
        rivals.append((c, st))
    if not rivals:
        return
    rival, st = min(rivals, key=lambda cs: cs[0].score)
    st = State(turned_like(st.X, res.sensor_pose, res.unobservable), st.reference)
    res.alternatives = [{"sensor_pose": [float(v) for v in st.X.as_ur()],
                         "reference": st.reference.to_dict(),
                         "score": rival.score, "start": rival.label}]
    dp, dr = st.X.distance_to(res.sensor_pose)
    res.ambiguous = (f"ambiguous: two distinct solutions fit about equally well, "
                     f"{dp * 1e3:.2f} mm / {np.degrees(dr):.2f} deg apart: "
                     f"[{', '.join(f'{v:.5f}' for v in res.sensor_pose.as_ur())}] "
                     f"(from the {best.label}, score {best.score * 1e3:.4f} mm) and "
                     f"[{', '.join(f'{v:.5f}' for v in st.X.as_ur())}] "
                     f"(from the {rival.label}, score {rival.score * 1e3:.4f} mm); more poses "
                     f"with different tilts {separating_hint(problem)} would separate them")


def separating_hint(problem: Problem) -> str:
    if problem.sensor_kind == "stripe" and problem.reference_kind == "sphere":
        return "across the laser plane (the sphere seen on both sides of the stripe)"
    return "about all three axes"
