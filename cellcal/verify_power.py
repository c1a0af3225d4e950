"""Verify plans chosen for detection, their stated power, and the shift test on verify data.

A verify knows the stored sensor pose ``X`` and reference; the question is whether the sensor
has moved by a shift ``delta`` (6: m along the mount frame's axes as ``Problem`` orders them,
then rad about the sensor's axes). Linearised, the verify's residuals are ``r = J delta + e``,
``e ~ N(0, Sigma)`` with the per-pose noise model (``cellcal.gls``), so with the information
``H = J^T Sigma^-1 J`` (reference held: it is known) and ``g = J^T Sigma^-1 r`` the
generalised likelihood-ratio statistic ``T = g^T H^-1 g`` is chi-square with ``df`` degrees of
freedom when nothing moved, and non-central chi-square with ``lambda = delta^T H delta`` when the
sensor moved by ``delta``. ``df`` is 6, or 5 for a point sensor (its rotation about the beam is
invisible and left out).

At a false-alarm rate ``alpha`` the test rejects above ``chi2.ppf(1 - alpha, df)``; it catches a
shift with probability ``power`` when ``lambda >= lambda_star(df, alpha, power)``. The smallest
pure translation caught in every direction is ``sqrt(lambda_star / eigmin(H_pp))``, the smallest
pure rotation ``sqrt(lambda_star / eigmin(H_rr))``. Verify poses are chosen to maximise the
smallest eigenvalue of ``D H D`` with ``D = diag(detect_m, detect_rad)`` (``detect``: the
cell's ``tolerances.verify_detect_mm`` / ``_deg``, by default its ``position_std_mm`` /
``orientation_std_deg``): every shift of the size that matters gets the most non-centrality
(E-optimal for detection, not for estimation). The plan has ``tolerances.verify_poses`` poses,
more (up to ``MAX_FACTOR`` times as many) when that few cannot detect the shift that matters.

The verdict's test: the stored frame is itself known only to its calibration's one-sigma
(``tool.calibrated.std_position_mm`` / ``std_orientation_deg``; the tolerances' where none is
stored or a component was held), so the estimated shift ``delta = -H^-1 g`` has the covariance
``H^-1 + C`` (``C`` diagonal) and ``T = delta^T (H^-1 + C)^-1 delta``: an unchanged sensor is
called moved at the rate ``alpha``. A sensor has moved when that test rejects and the estimated
shift is at least half the shift that matters (a significant shift smaller than that is
reported, not failed). The plan's detection limit (above) is for an exact stored frame.
Units: m, rad inside; mm, degrees in ``text``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy import optimize, stats

from cellcal import gls
from cellcal.config import CellConfig
from cellcal.dataset import Dataset
from cellcal.geometry import Pose
from cellcal.linearization import DenseLinearization
from cellcal.model import Batch, Problem, State
from cellcal.noise import NoiseModel
from cellcal.observability import analyse
from cellcal.references import Reference

MAX_FACTOR = 3
MOVED_SHARE = 0.5         # a detected shift this share of the one that matters fails a verify

__all__ = ["detect", "lambda_star", "DetectionLimit", "detection_limit", "select_for_detection",
           "ShiftTest", "shift_test", "stored_covariance", "verify_shift", "visible_axes",
           "verify_plan"]


def lambda_star(df: int, alpha: float, power: float) -> float:
    """Non-centrality at which a chi-square(df) test at level ``alpha`` has ``power``."""
    c = stats.chi2.ppf(1.0 - alpha, df)
    return float(optimize.brentq(lambda lam: stats.ncx2.sf(c, df, lam) - power, 1e-6, 1e4))


def visible_axes(sensor_kind: str) -> np.ndarray:
    """Indices of the sensor pose components a verify can see (a point: not about its beam)."""
    return np.array([0, 1, 2, 3, 4] if sensor_kind == "point" else [0, 1, 2, 3, 4, 5])


@dataclass(frozen=True)
class DetectionLimit:
    """Smallest shift caught with ``power`` at ``alpha``: translation (m), rotation (rad)."""

    n_poses: int
    position_m: float
    orientation_rad: float
    power: float
    alpha: float
    df: int

    def text(self) -> str:
        return (f"this {self.n_poses}-pose verify detects a shift of "
                f"{self.position_m * 1e3:.3f} mm or {np.degrees(self.orientation_rad):.3f} "
                f"degrees with {self.power:.0%} probability at a {self.alpha:.0%} "
                f"false-alarm rate")

    def meets(self, cell: CellConfig) -> bool:
        m, rad = detect(cell)
        return (self.position_m <= m * (1 + 1e-9) and self.orientation_rad <= rad * (1 + 1e-9))


def detect(cell: CellConfig) -> tuple[float, float]:
    """The shift a verify must detect: (m, rad)."""
    t = cell.tolerances
    mm = t.position_std_mm if t.verify_detect_mm is None else t.verify_detect_mm
    deg = t.orientation_std_deg if t.verify_detect_deg is None else t.verify_detect_deg
    return mm / 1e3, float(np.radians(deg))


def _blocks(H: np.ndarray, vis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    Hv = H[np.ix_(vis, vis)]
    rot = [i for i in vis if i >= 3]
    return Hv, H[:3, :3], H[np.ix_(rot, rot)]


def detection_limit(H: np.ndarray, sensor_kind: str, n_poses: int, power: float = 0.95,
                    alpha: float = 0.01) -> DetectionLimit:
    """The detection limit of a verify whose information over the sensor pose is ``H (6, 6)``
    (reference held)."""
    vis = visible_axes(sensor_kind)
    _, Hp, Hr = _blocks(H, vis)
    lam = lambda_star(len(vis), alpha, power)
    ep = max(float(np.linalg.eigvalsh(Hp)[0]), 1e-300)
    er = max(float(np.linalg.eigvalsh(Hr)[0]), 1e-300)
    return DetectionLimit(n_poses, float(np.sqrt(lam / ep)), float(np.sqrt(lam / er)), power,
                          alpha, len(vis))


def _scale(cell: CellConfig) -> np.ndarray:
    m, rad = detect(cell)
    return np.array([m] * 3 + [rad] * 3)


def select_for_detection(H: np.ndarray, cell: CellConfig, n: int) -> list[int]:
    """``n`` poses of a pool ``H (K, 6, 6)`` (reference held) maximising the smallest eigenvalue
    of the tolerance-scaled information over the visible axes: greedy (log det until full
    rank), then exchanges until none helps. Deterministic."""
    vis = visible_axes(cell.sensor.kind)
    D = _scale(cell)[vis]
    Hs = H[:, vis][:, :, vis] * D[None, :, None] * D[None, None, :]
    K, r = Hs.shape[0], Hs.shape[1]
    eps = np.eye(r) * 1e-12 * float(np.trace(Hs.sum(axis=0)))

    def emin(M):
        return np.linalg.eigvalsh(M)[:, 0]
    S: list[int] = []
    A = eps.copy()
    avail = np.ones(K, bool)
    for k in range(min(n, K)):
        M = A[None] + Hs
        score = np.linalg.slogdet(M)[1] if k < r else emin(M)
        j = int(np.argmax(np.where(avail, score, -np.inf)))
        S.append(j)
        avail[j] = False
        A = A + Hs[j]
    cur = float(emin(A[None])[0])
    for _ in range(50):
        improved = False
        for pos in range(len(S)):
            base = A - Hs[S[pos]]
            vals = emin(base[None] + Hs)
            vals[S] = -np.inf
            j = int(np.argmax(vals))
            if vals[j] > cur * (1 + 1e-9):
                S[pos], A, cur, improved = j, base + Hs[j], float(vals[j]), True
        if not improved:
            break
    return S


def verify_plan(cell: CellConfig, *, n_poses: Optional[int] = None,
                n_min: Optional[int] = None, T_base_flange_home: Optional[Pose] = None,
                q_home=None, seed: Optional[int] = None, n_candidates: Optional[int] = None):
    """A verify plan chosen for detection: ``(planning.Plan, DetectionLimit)``. ``n_poses``:
    exactly that many; else from ``n_min`` (default ``tolerances.verify_poses``) up to
    ``MAX_FACTOR`` times as many, the fewest that detect the shift that matters. The
    candidates' seed defaults to ``plan.seed + 1``."""
    from cellcal import planning, tour

    n = n_poses or n_min or cell.tolerances.verify_poses
    pool = planning.build_pool(cell, n_candidates=n_candidates,
                               T_base_flange_home=T_base_flange_home, q_home=q_home,
                               seed=cell.plan.seed + 1 if seed is None else seed,
                               hold=["reference"])
    # (with fewer candidates than poses asked the growth below never ended: 100 % CPU)
    planning.check_pool(cell, pool, n)
    H = _sensor_information(pool)
    t = cell.tolerances
    kind = cell.sensor.kind

    def limit_of(S):
        return detection_limit(H[S].sum(axis=0), kind, len(S), t.verify_power,
                               t.verify_false_alarm)
    chosen = select_for_detection(H, cell, n)
    if n_poses is None:              # grow until the shift that matters is detected
        n_max = MAX_FACTOR * n
        m, rad = detect(cell)
        while not limit_of(chosen).meets(cell) and len(chosen) < n_max:
            lim0 = limit_of(chosen)
            ratio = min(max(lim0.position_m / m, lim0.orientation_rad / rad), 1e3)
            n_next = min(n_max, len(H), max(len(chosen) + 1,
                                            int(np.ceil(len(chosen) * ratio ** 2))))
            if n_next <= len(chosen):
                break                   # every candidate taken: the plan says it falls short
            chosen = select_for_detection(H, cell, n_next)
        while len(chosen) > n and limit_of(
                select_for_detection(H, cell, len(chosen) - 1)).meets(cell):
            chosen = select_for_detection(H, cell, len(chosen) - 1)
    lim = cell.limits
    order = tour.order_poses(pool.home.q, pool.q[chosen], lim.joint_speed_rad_s,
                             lim.joint_accel_rad_s2)
    chosen = [chosen[k] for k in order]
    obs = analyse(pool.information[chosen].sum(axis=0), pool.problem)
    poses = [planning.PlannedPose(i, Pose.from_matrix(pool.T_base_flange[k]), pool.q[k].copy())
             for i, k in enumerate(chosen)]
    limit = limit_of(chosen)
    p = planning.Plan(poses, list(obs.std_position), list(obs.std_orientation),
                      list(obs.unobservable), pool.rejected, pool.generated, len(pool.q),
                      "detection", limit.meets(cell), pool.home, obs)
    return p, limit


def _sensor_information(pool) -> np.ndarray:
    """(K, 6, 6) information over the sensor pose (pool built with the reference held; a held
    position or orientation gets zero rows)."""
    K = len(pool.information)
    H = np.zeros((K, 6, 6))
    free = pool.problem.free
    idx = [j for j, i in enumerate(free) if i < 6]
    comp = [int(free[j]) for j in idx]
    H[np.ix_(np.arange(K), comp, comp)] = pool.information[:, idx][:, :, idx]
    return H


@dataclass(frozen=True)
class ShiftTest:
    statistic: float          # T = g^T H^-1 g (or with the stored frame's covariance)
    df: int
    p_value: float
    detected: bool            # p_value < alpha
    limit: DetectionLimit
    delta: tuple              # the estimated shift (6: m, rad; 0 about a point sensor's beam)

    @property
    def shift_m(self) -> float:
        """|estimated translation| (m)."""
        return float(np.linalg.norm(self.delta[:3]))

    @property
    def shift_rad(self) -> float:
        """|estimated rotation| (rad, the visible axes)."""
        return float(np.linalg.norm(self.delta[3:]))

    def moved(self, cell: CellConfig) -> bool:
        """Detected, and at least ``MOVED_SHARE`` of the shift that matters (``detect``)."""
        m, rad = detect(cell)
        return self.detected and (self.shift_m >= MOVED_SHARE * m
                                  or self.shift_rad >= MOVED_SHARE * rad)

    def moved_text(self, cell: CellConfig) -> str:
        """The verdict's sentence for a sensor that has ``moved``."""
        m, rad = detect(cell)
        return (f"the sensor has moved: estimated shift {self.shift_m * 1e3:.3f} mm / "
                f"{np.degrees(self.shift_rad):.3f} deg (p = {self.p_value:.2g} with the stored "
                f"frame's own one-sigma counted), a verify must catch {m * 1e3:g} mm / "
                f"{np.degrees(rad):g} deg")

    def to_dict(self, cell: CellConfig) -> dict:
        """The verify JSON's ``shift``: the estimate (m, rad), the test, whether the sensor
        moved and the shift that matters."""
        m, rad = detect(cell)
        return {"position_m": self.shift_m, "orientation_rad": self.shift_rad,
                "delta": list(self.delta), "p_value": self.p_value,
                "detected": bool(self.detected), "moved": bool(self.moved(cell)),
                "matters_m": m, "matters_rad": rad}

    def text(self) -> str:
        word = "a shift detected" if self.detected else "no shift detected"
        return (f"{word} (estimated {self.shift_m * 1e3:.3f} mm / "
                f"{np.degrees(self.shift_rad):.3f} deg, p = {self.p_value:.3g}); "
                + self.limit.text())


def _inliers(r: np.ndarray, floor_m: float) -> np.ndarray:
    med = float(np.median(r))
    sigma = max(1.4826 * float(np.median(np.abs(r - med))), floor_m)
    return np.abs(r - med) <= 6.0 * sigma


def stored_covariance(cell: CellConfig) -> np.ndarray:
    """(6, 6) diagonal covariance of the stored frame (m^2, rad^2; position along the parent
    frame's axes, rotation about the sensor's): its calibration's one-sigma
    (``tool.calibrated``), the tolerances' where none is stored or a component was held."""
    t, cal = cell.tolerances, cell.tool.calibrated
    pos = list(getattr(cal, "std_position_mm", None) or [None] * 3)
    ori = list(getattr(cal, "std_orientation_deg", None) or [None] * 3)
    std = [(t.position_std_mm if v is None else v) / 1e3 for v in pos] + \
        [np.radians(t.orientation_std_deg if v is None else v) for v in ori]
    return np.diag(np.square(std))


def shift_test(cell: CellConfig, dataset: Dataset, X: Pose, reference: Reference,
               noise: Optional[NoiseModel] = None,
               stored: Optional[np.ndarray] = None) -> ShiftTest:
    """The GLR shift test on verify data at the stored ``X`` and ``reference`` (see the module
    doc); isolated spikes (beyond 6 robust sigmas of the median error, at least the sensor's
    noise) are left out. ``noise``: default the header's, else the data sheet's. ``stored``:
    the stored frame's covariance (6, 6; ``stored_covariance``), None for an exact one."""
    from cellcal.plan_noise import design_noise

    noise = noise or NoiseModel.from_header(dataset.header.noise) or design_noise(cell).noise
    problem = Problem(cell.mount, cell.sensor.kind, reference.kind, False,
                      frozenset({"reference"}))
    batch = Batch.from_samples(cell.mount, dataset.samples).for_reference(reference)
    lin = DenseLinearization(problem, batch, State(X, reference))
    keep = batch.mask.copy()
    if keep.any():
        keep[batch.mask] = _inliers(lin.r[batch.mask], noise.sensor_m)
    Z = lin.grams(gls.dinv(keep, np.ones(keep.shape), noise))
    ne = gls.normal_equations(Z, problem.n_params, noise)
    H = np.zeros((6, 6))
    g = np.zeros(6)
    free = problem.free
    H[np.ix_(free, free)] = ne.H
    g[free] = ne.g
    vis = visible_axes(cell.sensor.kind)
    Hv, gv = H[np.ix_(vis, vis)], g[vis]
    delta = -np.linalg.lstsq(Hv, gv, rcond=None)[0]
    if stored is None:
        T = float(-gv @ delta)
    else:
        cov = np.linalg.pinv(Hv, hermitian=True) + stored[np.ix_(vis, vis)]
        T = float(delta @ np.linalg.solve(cov, delta))
    df = len(vis)
    t = cell.tolerances
    alpha = t.verify_false_alarm
    limit = detection_limit(H, cell.sensor.kind, len(dataset.samples), t.verify_power, alpha)
    p = float(stats.chi2.sf(T, df))
    full = np.zeros(6)
    full[vis] = delta
    return ShiftTest(T, df, p, p < alpha, limit, tuple(float(v) for v in full))


def verify_rows(cell: CellConfig, test: Optional[ShiftTest]) -> list[tuple[str, str]]:
    """Rows for ``cellcal verify``'s table: the detection limit of the poses measured and the
    shift test (``None``: it could not be computed)."""
    if test is None:
        return [("detection limit", "not computed (the verify's information is singular)")]
    ok = "meets" if test.limit.meets(cell) else "does NOT meet"
    m, rad = detect(cell)
    word = "the sensor has moved" if test.moved(cell) else (
        "a shift detected, smaller than half the one that matters" if test.detected
        else "no shift detected")
    return [("detection limit", f"{test.limit.text()} ({ok} the tolerances' "
                                f"{m * 1e3:g} mm / {np.degrees(rad):g} deg)"),
            ("estimated shift",
             f"{test.shift_m * 1e3:.3f} mm / {np.degrees(test.shift_rad):.3f} deg: {word} "
             f"(p = {test.p_value:.3g}, the stored frame's own one-sigma counted)")]


def verify_shift(cell: CellConfig, dataset: Dataset, X: Pose,
                 reference: Reference) -> Optional[ShiftTest]:
    """The verdict's shift test (the stored frame's covariance counted), None when the verify's
    information is singular."""
    try:
        return shift_test(cell, dataset, X, reference, stored=stored_covariance(cell))
    except (np.linalg.LinAlgError, ValueError):
        return None
