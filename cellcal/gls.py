"""Generalised least squares with the per-pose noise model, and robust per-point weights.

A pose's residuals ``r_i (m)`` have covariance ``Sigma_i = D_i + Gs_i Gs_i^T`` with
``D_i = diag(sensor_m**2 / w_j)`` (``w_j`` the robust weight of point j, 0 drops it) and
``Gs_i = G_i C^(1/2)`` (rank <= 6, the robot's repeatability). Woodbury gives
``Sigma^-1 = D^-1 - D^-1 Gs K^-1 Gs^T D^-1`` with ``K = I_6 + Gs^T D^-1 Gs``, so every pose
costs O(m) and the normal equations ``H = sum J^T Sigma^-1 J``, ``g = sum J^T Sigma^-1 r`` are
batched over poses. Units: residuals in m; ``H`` in the parameters' units (m, rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellcal.noise import NoiseModel
from cellcal.stats import spread_rows

TUKEY_C = 4.685
HUBER_C = 1.345


@dataclass
class NormalEquations:
    H: np.ndarray        # (P, P) information
    g: np.ndarray        # (P,) gradient J^T Sigma^-1 r
    cost: float          # r^T Sigma^-1 r (weighted)
    K_inv: np.ndarray | None = None   # (n, 6, 6) per pose: a trial's cost on the same weights


def dinv(mask: np.ndarray, weights: np.ndarray, noise: NoiseModel) -> np.ndarray:
    """Per-point ``w_j / sensor^2`` (0 where padded or rejected)."""
    out = np.multiply(weights, 1.0 / max(noise.sensor_m, 1e-9) ** 2, dtype=float)
    np.copyto(out, 0.0, where=~mask)
    return out


def _woodbury(Z: np.ndarray, P: int, noise: NoiseModel):
    """Split the grams ``Z (n, 1+P+6, 1+P+6)`` of ``[r | J | G]`` into the pieces of
    ``Sigma^-1 = D^-1 - D^-1 Gs K^-1 Gs^T D^-1``: returns (K, B = J^T D^-1 Gs, e = Gs^T D^-1 r)."""
    sc = noise.robot_sqrt_cov
    g = slice(1 + P, 7 + P)
    K = Z[:, g, g] * np.outer(sc, sc)
    K[:, np.arange(6), np.arange(6)] += 1.0
    B = Z[:, 1:1 + P, g] * sc
    e = Z[:, g, 0] * sc
    return K, B, e


def normal_equations(Z: np.ndarray, P: int, noise: NoiseModel) -> NormalEquations:
    """GLS normal equations from the per-pose grams (weights already in ``Z``)."""
    if noise.plain:
        # plain per-point weights: Sigma^-1 = D^-1, nothing per pose to solve
        S = Z.sum(axis=0)
        return NormalEquations(S[1:1 + P, 1:1 + P], S[1:1 + P, 0], float(S[0, 0]))
    K, B, e = _woodbury(Z, P, noise)
    K_inv = np.linalg.inv(K)                   # K = I + Gs^T D^-1 Gs: symmetric, >= I
    sol = np.matmul(K_inv, np.concatenate([B.transpose(0, 2, 1), e[..., None]], axis=-1))
    KB, Ke = sol[..., :-1], sol[..., -1]
    Bf = B.transpose(1, 0, 2).reshape(P, B.shape[0] * 6)   # (P, n*6): one product over poses
    H = Z[:, 1:1 + P, 1:1 + P].sum(axis=0) - Bf @ KB.reshape(B.shape[0] * 6, P)
    g = Z[:, 1:1 + P, 0].sum(axis=0) - np.einsum("npk,nk->p", B, Ke)
    cost = float(Z[:, 0, 0].sum()) - float(np.einsum("nk,nk->", e, Ke))
    return NormalEquations(H, g, cost, K_inv)


def weighted_cost(Z: np.ndarray, noise: NoiseModel, K_inv: np.ndarray | None = None) -> float:
    """``r^T Sigma^-1 r`` from the grams of ``[r | G]`` (no Jacobian columns). ``K_inv``: the
    normal equations' per-pose ``K^-1`` when ``Z``'s G block and weights are theirs (a trial
    step judged under the step's covariance), which saves solving for it again."""
    if K_inv is None or noise.plain:
        return normal_equations(Z, 0, noise).cost
    e = Z[:, 1:7, 0] * noise.robot_sqrt_cov
    return float(Z[:, 0, 0].sum()) - float(np.einsum("nk,nkl,nl->", e, K_inv, e))


def per_pose_information(Z: np.ndarray, P: int, noise: NoiseModel) -> np.ndarray:
    """(n, P, P): each pose's information ``J_i^T Sigma_i^-1 J_i``; they add up over poses,
    which is what experiment design needs."""
    K, B, _ = _woodbury(Z, P, noise)
    return Z[:, 1:1 + P, 1:1 + P] - B @ np.linalg.solve(K, B.transpose(0, 2, 1))


def standardized(r: np.ndarray, variance: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Each point's residual over its own one-sigma (n, m); 0 where padded."""
    z = np.maximum(variance, 1e-30)                     # in place from here: large arrays
    np.sqrt(z, out=z)
    np.divide(r, z, out=z)
    np.copyto(z, 0.0, where=~mask)
    return z


def tukey_weights(r: np.ndarray, variance: np.ndarray, mask: np.ndarray,
                  scale: float = 1.0) -> np.ndarray:
    """``robust_weights(standardized(r, variance, mask) / scale, mask, "tukey")`` in fewer
    passes over large arrays (Tukey's weight needs only ``z^2``)."""
    w = np.maximum(variance, 1e-30)
    w *= (TUKEY_C * scale) ** 2
    np.divide(np.square(r), w, out=w)                   # (z / c)^2
    np.subtract(1.0, w, out=w)
    np.fmax(w, 0.0, out=w)
    np.square(w, out=w)
    np.multiply(w, mask, out=w)
    return w


def robust_weights(z: np.ndarray, mask: np.ndarray, loss: str) -> np.ndarray:
    """IRLS weights for standardised residuals ``z``: ``linear``, ``huber`` or ``tukey``."""
    w = np.abs(z)                                       # in place from here: large arrays
    if loss == "linear":
        w[...] = 1.0
    elif loss == "huber":                               # 1 inside, c / |z| outside
        np.maximum(w, HUBER_C, out=w)
        np.divide(HUBER_C, w, out=w)
    elif loss == "tukey":                               # (1 - (z/c)^2)^2 inside, 0 outside
        w *= 1.0 / TUKEY_C
        np.square(w, out=w)
        np.subtract(1.0, w, out=w)
        np.fmax(w, 0.0, out=w)
        np.square(w, out=w)
    else:
        raise ValueError(f"unknown loss '{loss}' (linear, huber, tukey)")
    np.copyto(w, 0.0, where=~mask)
    return w


FLOOR_SE = 0.3    # a robot variance estimated below this many of its standard errors is set there
VC_ITERATIONS = 2
MAX_INFLATION = 2.0   # the most a variance is raised for its own uncertainty
SENSOR_FLOOR_M = 1e-7  # a sensor part set at its floor is at least this (m, one-sigma)
MAX_VC_POSES = 120    # poses whose quadratic forms estimate the noise (all absorb the fit)


def estimate_noise(Z1: np.ndarray, counts: np.ndarray, P: int, prior: NoiseModel,
                   n_params: int, start: NoiseModel | None = None) -> NoiseModel:
    """Variance components from the inliers' unweighted grams ``Z1`` (``dinv = 1``) of
    ``[r | J | G]`` at a fit weighted with ``prior`` (``counts``: inliers per pose). With a
    robot part in ``prior`` and enough points per pose, the sensor, robot position and robot
    orientation variances are estimated separately (``variance_components``); otherwise (one
    point per pose, or plain per-point weights) the prior's ratio is kept: plain weights get
    the sensor part from what each pose's robot subspace cannot explain, one point per pose
    only a common scale. ``start``: where the variance components' iteration starts (default
    ``prior``); with a robot part it asks for them after a plain fit too."""
    first = start or prior
    if not first.plain:
        est = variance_components(Z1, counts, P, prior, start=start)
        if est is not None:
            return est
    sc = prior.robot_sqrt_cov
    g = slice(1 + P, 7 + P)
    GG = Z1[:, g, g] * np.outer(sc, sc)                       # Gs^T Gs
    Gr = Z1[:, g, 0] * sc                                     # Gs^T r
    rr = Z1[:, 0, 0]
    lam = np.linalg.eigvalsh(GG)
    k = (lam > lam.max(axis=1, keepdims=True) * 1e-6).sum(axis=1)
    k = np.minimum(k, counts)
    GG_pinv = np.linalg.pinv(GG, rcond=1e-6, hermitian=True)
    proj = np.einsum("nk,nk->n", Gr, np.einsum("nkl,nl->nk", GG_pinv, Gr))
    perp_ss, par_ss = float((rr - proj).sum()), float(proj.sum())
    perp_dof, par_dof = float((counts - k).sum()), float(k.sum())
    tr_robot = float(np.trace(GG, axis1=1, axis2=2).sum())
    total_dof = max(perp_dof + par_dof - n_params, 1.0)
    if perp_dof > n_params + 10:
        frac = max(perp_dof - n_params * perp_dof / (perp_dof + par_dof), 1.0)
        s2_sensor = perp_ss / frac
        dof_factor = par_dof / max(par_dof - n_params, 0.25 * par_dof, 1.0)
        robot_scale2 = max((par_ss * dof_factor - s2_sensor * par_dof) / max(tr_robot, 1e-30),
                           1e-4)
        return NoiseModel(max(np.sqrt(s2_sensor), 1e-7),
                          prior.robot_position_m * np.sqrt(robot_scale2),
                          prior.robot_orientation_rad * np.sqrt(robot_scale2))
    scale2 = (perp_ss + par_ss) / max(prior.sensor_m ** 2 * (perp_dof + par_dof) + tr_robot,
                                      1e-30) * (perp_dof + par_dof) / total_dof
    f = float(np.sqrt(max(scale2, 1e-6)))
    return prior.scaled(f, f)


def variance_components(Z1: np.ndarray, counts: np.ndarray, P: int, fit_noise: NoiseModel,
                        iterations: int = VC_ITERATIONS,
                        start: NoiseModel | None = None) -> NoiseModel | None:
    """Sensor, robot position and robot orientation variances ``theta = (s2, a, b)`` (m^2, m^2,
    rad^2) from the residuals of a fit weighted with ``fit_noise``, unbiased for the degrees of
    freedom the fit took (MINQUE, iterated towards REML without refitting; the quadratic forms
    are ``_quadratic_forms``'). A robot variance below ``FLOOR_SE`` of its standard error
    (``sqrt(2 (F^-1)_kk)``) is set there (it is not seen, which is not "none"), the others
    refitted. The iteration starts at ``start`` (default ``fit_noise``). None when the data
    cannot separate them."""
    forms = _quadratic_forms(Z1, counts, P, fit_noise)
    if forms is None:
        return None
    noise = start or fit_noise
    several = bool(np.max(counts, initial=0) > 1)
    for _ in range(iterations):
        sol = _floored_solve(*forms(noise), several=several)
        if sol is None:
            return None
        theta, se = sol
        noise = NoiseModel(float(np.sqrt(theta[0])), float(np.sqrt(theta[1])),
                           float(np.sqrt(theta[2])))
    # the sensor and robot position variances as their posterior means, nu / (nu - 2) times
    # the estimate (nu = 2 theta^2 / var(theta), Satterthwaite; at most MAX_INFLATION): with
    # few poses the estimate itself is uncertain and a one-sigma from it alone is too small on
    # average (Student's t). The orientation part, seldom well determined, is floored instead.
    with np.errstate(over="ignore"):    # a variance known exactly: nu = inf, f = 1
        nu = 2.0 * theta[:2] ** 2 / np.maximum(se[:2] ** 2, 1e-300)
    f = np.where(nu > 2.0, 1.0 + 2.0 / np.maximum(nu - 2.0, 1e-300), np.inf)
    f = np.where(np.isfinite(se[:2]), np.minimum(f, MAX_INFLATION), 1.0)
    return NoiseModel(float(np.sqrt(theta[0] * f[0])), float(np.sqrt(theta[1] * f[1])),
                      float(np.sqrt(theta[2])))


def minque_step(Z1: np.ndarray, counts: np.ndarray, P: int,
                noise: NoiseModel) -> tuple[np.ndarray, np.ndarray] | None:
    """One MINQUE step at ``noise`` on the residuals of a fit weighted with it: the variance
    components ``theta~ = F^-1 y`` (sensor, robot position, robot orientation; m^2, m^2,
    rad^2) and their standard errors ``sqrt(2 (F^-1)_kk)``, exact second moments if ``noise``
    is the truth (a score test of it, with standard errors that come from ``noise`` and not
    from an estimate). A standard error is NaN where the component is known no better than a
    million times its size; None when the data cannot separate the components at all (no
    robot part, or no robot columns)."""
    if noise.plain:
        return None
    forms = _quadratic_forms(Z1, counts, P, noise)
    if forms is None:
        return None
    F, y = forms(noise)
    D = np.sqrt(np.abs(np.diag(F))) + 1e-300
    try:
        F_inv = np.linalg.inv(F / np.outer(D, D)) / np.outer(D, D)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(F_inv)):
        return None
    se = np.sqrt(np.maximum(2.0 * np.diag(F_inv), 0.0))
    theta0 = np.array([noise.sensor_m, noise.robot_position_m, noise.robot_orientation_rad]) ** 2
    return F_inv @ y, np.where(se < np.maximum(theta0, 1e-300) * 1e6, se, np.nan)


def stated_scale(Z1: np.ndarray, counts: np.ndarray, P: int, stated: NoiseModel,
                 n_params: int) -> tuple[float, float]:
    """One common scale of ``stated`` (where the data cannot separate the components): the
    inliers' residual sum of squares of a fit weighted with it over its expectation under it
    (less the degrees of freedom the fit took), and that ratio's degrees of freedom
    ``2 expectation^2 / variance``."""
    sc = stated.robot_sqrt_cov
    g = slice(1 + P, 7 + P)
    GGs = Z1[:, g, g] * np.outer(sc, sc)                      # Gs^T Gs per pose
    counts = np.asarray(counts, dtype=float)
    s2 = stated.sensor_m ** 2
    tr = np.trace(GGs, axis1=1, axis2=2)
    N = float(counts.sum())
    expected = (s2 * N + float(tr.sum())) * max(N - n_params, 1.0) / max(N, 1.0)
    # a pose's covariance s2 I + Gs Gs^T: the variance of r^T r is 2 |Sigma|_F^2
    frob2 = s2 ** 2 * counts + 2.0 * s2 * tr + np.einsum("nij,nij->n", GGs, GGs)
    sd = float(np.sqrt(2.0 * frob2.sum()))
    if sd <= 0 or expected <= 0:
        return float("nan"), float("nan")
    return float(Z1[:, 0, 0].sum()) / expected, 2.0 * (expected / sd) ** 2


def _quadratic_forms(Z1: np.ndarray, counts: np.ndarray, P: int, fit_noise: NoiseModel):
    """``forms(noise) -> (F (3, 3), y (3,))`` of the variance components (``theta = (s2, a,
    b)``): a pose's covariance is ``s2 I + a Gp Gp^T + b Gw Gw^T``, the fitted residuals (of a
    fit weighted with ``fit_noise``) are ``r = M e`` with ``M = I - J H^+ J^T Sf^-1``, and each
    quadratic form ``y_k = r^T A_k r`` (``A_k = S^-1 V_k S^-1`` at ``noise``) has the
    expectation ``sum_l theta_l F_kl``, ``F_kl = tr(A_k M V_l M^T)``. Every product is a
    per-pose operator ``alpha I + G X G^T`` (X 6 x 6), so all of it runs on the per-pose grams
    ``Z1`` (unweighted, inliers only; ``counts`` inliers per pose). None without the robot
    columns."""
    n, Q, _ = Z1.shape
    if n == 0 or P + 7 != Q:
        return None
    g = slice(1 + P, 7 + P)
    GG_all, GJ_all = Z1[:, g, g], Z1[:, g, 1:1 + P]
    # the fit's covariance and what it absorbs, over every pose
    a_f, X_f = _inverse_op(GG_all, fit_noise)
    W = X_f @ GJ_all                                             # (n, 6, P)
    H = np.einsum("n,nij->ij", a_f, Z1[:, 1:1 + P, 1:1 + P]) + \
        np.einsum("nki,nkj->ij", GJ_all, W)
    try:
        Hp = _observable_pinv(H)
    except np.linalg.LinAlgError:       # a pose in other units makes it numerically singular
        return None
    SJ = a_f[:, None, None] * GJ_all + GG_all @ W                # G^T Sf J
    Nf = [_sfsf(a_f, Z1, P, W, GG_all, GJ_all),                   # sum J^T Sf V_l Sf J
          np.einsum("nki,nkj->ij", SJ[:, :3], SJ[:, :3]),
          np.einsum("nki,nkj->ij", SJ[:, 3:], SJ[:, 3:])]
    # the quadratic forms on at most MAX_VC_POSES poses (still unbiased; cheap for thousands)
    rows = spread_rows(n, MAX_VC_POSES)
    Z = Z1[rows]
    m = len(rows)
    GG, GJ, Gr = Z[:, g, g], Z[:, g, 1:1 + P], Z[:, g, 0]
    counts = np.asarray(counts, dtype=float)[rows]
    zero, one = np.zeros(m), np.ones(m)
    Ep, Ew = np.diag([1.0, 1, 1, 0, 0, 0]), np.diag([0.0, 0, 0, 1, 1, 1])
    V = [(one, np.zeros((m, 6, 6))), (zero, np.broadcast_to(Ep, (m, 6, 6))),
         (zero, np.broadcast_to(Ew, (m, 6, 6)))]
    Qh = GJ @ Hp @ GJ.transpose(0, 2, 1)                          # G^T J Hp J^T G
    hJ = np.einsum("ij,nji->n", Hp, Z[:, 1:1 + P, 1:1 + P])      # tr(Hp J^T J)

    def mul(x, y):
        return x[0] * y[0], x[0][:, None, None] * y[1] + y[0][:, None, None] * x[1] + \
            x[1] @ GG @ y[1]

    def sandwich(op):                                            # sum_i J^T O_i J
        return np.einsum("n,nij->ij", op[0], Z[:, 1:1 + P, 1:1 + P]) + \
            np.einsum("nki,nkj->ij", GJ, op[1] @ GJ)

    Sf = (a_f[rows], X_f[rows])
    SfV = [mul(Sf, v) for v in V]
    aV = np.stack([v[0] for v in V])                             # (3, m)
    XGV = np.stack([v[1] @ GG for v in V])                       # (3, m, 6, 6)
    aSV = np.stack([sv[0] for sv in SfV])
    XSV = np.stack([sv[1] for sv in SfV])
    XSG = XSV @ GG
    HNH = Hp @ np.stack(Nf) @ Hp                                 # (3, P, P)
    trGV = np.einsum("jnii->jn", XGV)
    trSQ = np.einsum("jnab,nba->jn", XSV, Qh)

    def forms(noise: NoiseModel):
        S = _inverse_op(GG, noise)
        A = [mul(mul(S, v), S) for v in V]
        aA = np.stack([x[0] for x in A])
        XA = np.stack([x[1] for x in A])
        XGA = XA @ GG
        y = aA @ Z[:, 0, 0] + np.einsum("ni,knij,nj->k", Gr, XA, Gr)
        # sum_i tr(A_k V_j)
        T1 = np.einsum("kn,jn,n->kj", aA, aV, counts) + np.einsum("jn,knii->kj", aV, XGA) + \
            np.einsum("kn,jn->kj", aA, trGV) + np.einsum("knab,jnba->kj", XGA, XGV)
        # tr(Hp sum_i J^T Sf V_j A_k J)
        T2 = np.einsum("jn,kn,n->kj", aSV, aA, hJ) + \
            np.einsum("jn,knab,nba->kj", aSV, XA, Qh) + np.einsum("kn,jn->kj", aA, trSQ) + \
            np.einsum("jnab,knba->kj", XSG, XA @ Qh)
        B = np.stack([sandwich(x) for x in A])
        T3 = np.einsum("jad,kda->kj", HNH, B)
        return T1 - 2.0 * T2 + T3, y

    return forms


def _sfsf(a, Z1, P, W, GG, GJ):
    """``sum_i J^T Sf^-2 J`` with ``Sf^-1 = a I + G X G^T`` and ``W = X G^T J``."""
    JJ = Z1[:, 1:1 + P, 1:1 + P]
    GJW = np.einsum("n,nki,nkj->ij", a, GJ, W)
    return np.einsum("n,nij->ij", a ** 2, JJ) + GJW + GJW.T + np.einsum("nki,nkj->ij", W, GG @ W)


def _floored_solve(F: np.ndarray, y: np.ndarray, several: bool = False):
    """``F theta = y`` with each robot variance (entries 1, 2) at least ``FLOOR_SE`` of its
    standard error (and, with ``several`` points a pose, a sensor variance below 0 at its
    floor); (theta, its standard errors, inf where set) or None when ``F`` is singular or the
    sensor variance is not positive."""
    D = np.sqrt(np.abs(np.diag(F))) + 1e-300
    with np.errstate(divide="ignore", invalid="ignore"):       # a zero row: None below
        Fs = F / np.outer(D, D)
    if not np.all(np.isfinite(Fs)):
        return None
    try:
        Fs_inv = np.linalg.inv(Fs)
    except np.linalg.LinAlgError:
        return None
    if np.abs(Fs).sum(axis=0).max() * np.abs(Fs_inv).sum(axis=0).max() > 1e10:
        return None                                     # condition number (1-norm)
    cov = 2.0 * Fs_inv / np.outer(D, D)
    floor = FLOOR_SE * np.sqrt(np.maximum(np.diag(cov), 0.0))
    theta, fixed = _set_low(F, y, 0.5 * cov @ y, floor)     # F^-1 y, then the floors
    if several and np.isfinite(theta[0]) and theta[0] <= 0:
        # a sensor part the robot's leaves nothing of (a robot error ten times the sensor's
        # noise: the sensor variance, a small difference of large numbers, came out below 0,
        # the estimate was given up and the robot's 0.1 mm with it) is set at its floor and
        # the robot parts solved beside it; only with several points a pose (one reading a
        # pose, turned nowhere, gave a point sensor a robot error of 45 mm this way)
        sensor = max(floor[0], SENSOR_FLOOR_M ** 2)
        theta, fixed = _set_low(F, y, theta, floor, {0: sensor})
    if not np.all(np.isfinite(theta)) or theta[0] <= 0:
        return None
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    for k in fixed:
        se[k] = np.inf                                  # set, not estimated
    return theta, se


def _set_low(F: np.ndarray, y: np.ndarray, theta: np.ndarray, floor: np.ndarray,
             fixed: dict | None = None):
    """(``F theta = y`` with each robot variance below its ``floor`` set there, one at a
    time, the rest solved again; the set ones {index: value}, starting from ``fixed``);
    ``theta``: the solve with ``fixed`` alone."""
    fixed = dict(fixed or {})
    while fixed or (theta[1:] < floor[1:]).any():
        free = [k for k in range(3) if k not in fixed]
        rhs = y[free] - sum((F[free, k] * v for k, v in fixed.items()), np.zeros(len(free)))
        sol = np.linalg.solve(F[np.ix_(free, free)], rhs)
        theta = np.zeros(3)
        theta[free] = sol
        for k, v in fixed.items():
            theta[k] = v
        low = [k for k in free if k > 0 and theta[k] < floor[k]]
        if not low:
            break
        k = min(low, key=lambda j: theta[j] - floor[j])
        fixed[k] = float(floor[k])
    return theta, fixed


def _inverse_op(GG: np.ndarray, noise: NoiseModel):
    """Every pose's ``Sigma^-1 = (1/s2) I + G X G^T`` (Woodbury) as an operator ``(alpha, X)``
    (``GG = G^T G`` per pose, X (n, 6, 6))."""
    n = len(GG)
    s2 = max(noise.sensor_m, 1e-12) ** 2
    ss = np.outer(noise.robot_sqrt_cov, noise.robot_sqrt_cov)
    K = GG * ss / s2 + np.eye(6)
    return np.full(n, 1.0 / s2), -np.linalg.inv(K) * ss / s2 ** 2


def _observable_pinv(H: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """The pseudo-inverse of a Jacobi-scaled information matrix (what the fit could move)."""
    d = np.sqrt(np.maximum(np.diag(H), 1e-300))
    with np.errstate(over="ignore", invalid="ignore"):
        w, U = np.linalg.eigh(H / np.outer(d, d))
    keep = w > tol * max(w.max(), 1e-300)
    return (U[:, keep] / w[keep]) @ U[:, keep].T / np.outer(d, d)


def per_pose_information_and_gradient(Z: np.ndarray, P: int, noise: NoiseModel):
    """((n, P, P), (n, P)): ``per_pose_information`` and ``per_pose_gradient`` in one solve."""
    JJ, Jr = Z[:, 1:1 + P, 1:1 + P], Z[:, 1:1 + P, 0]
    if noise.plain:
        return JJ.copy(), Jr.copy()
    K, B, e = _woodbury(Z, P, noise)
    sol = np.linalg.solve(K, np.concatenate([B.transpose(0, 2, 1), e[..., None]], axis=-1))
    return JJ - B @ sol[..., :-1], Jr - np.matmul(B, sol[..., -1:])[..., 0]
