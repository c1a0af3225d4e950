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

TUKEY_C = 4.685
HUBER_C = 1.345


@dataclass
class NormalEquations:
    H: np.ndarray        # (P, P) information
    g: np.ndarray        # (P,) gradient J^T Sigma^-1 r
    cost: float          # r^T Sigma^-1 r (weighted)


def _dinv(mask: np.ndarray, weights: np.ndarray, noise: NoiseModel) -> np.ndarray:
    s2 = max(noise.sensor_m, 1e-9) ** 2
    return np.where(mask, weights, 0.0) / s2


def normal_equations(r, J, G, mask, weights, noise: NoiseModel) -> NormalEquations:
    """Batched GLS normal equations. ``r (n,m)``, ``J (n,m,P)``, ``G (n,m,6)``, ``weights (n,m)``."""
    dinv = _dinv(mask, weights, noise)
    Gs = G * noise.robot_sqrt_cov                                   # (n,m,6)
    Jd = J * dinv[..., None]
    Gd = Gs * dinv[..., None]
    A = np.einsum("nmp,nmq->pq", Jd, J)
    b = np.einsum("nmp,nm->p", Jd, r)
    c = float(np.einsum("nm,nm->", r * dinv, r))
    K = np.eye(6) + np.einsum("nmk,nml->nkl", Gd, Gs)               # (n,6,6)
    B = np.einsum("nmp,nmk->npk", Jd, Gs)                           # J^T D^-1 Gs  (n,P,6)
    e = np.einsum("nmk,nm->nk", Gd, r)                              # Gs^T D^-1 r  (n,6)
    rhs = np.concatenate([np.swapaxes(B, 1, 2), e[..., None]], axis=-1)
    sol = np.linalg.solve(K, rhs)                                   # K^-1 [B^T | e]
    KB, Ke = sol[..., :-1], sol[..., -1]
    H = A - np.einsum("npk,nkq->pq", B, KB)
    g = b - np.einsum("npk,nk->p", B, Ke)
    cost = c - float(np.einsum("nk,nk->", e, Ke))
    return NormalEquations(H, g, cost)


def weighted_cost(r, G, mask, weights, noise: NoiseModel) -> float:
    """``r^T Sigma^-1 r`` alone (no Jacobian), for step acceptance."""
    dinv = _dinv(mask, weights, noise)
    Gs = G * noise.robot_sqrt_cov
    Gd = Gs * dinv[..., None]
    K = np.eye(6) + np.einsum("nmk,nml->nkl", Gd, Gs)
    e = np.einsum("nmk,nm->nk", Gd, r)
    Ke = np.linalg.solve(K, e[..., None])[..., 0]
    return float(np.einsum("nm,nm->", r * dinv, r)) - float(np.einsum("nk,nk->", e, Ke))


def standardized(r, G, mask, noise: NoiseModel) -> np.ndarray:
    """Each point's residual over its own one-sigma ``sqrt(Sigma_jj)`` (n, m); 0 where padded."""
    Gs = G * noise.robot_sqrt_cov
    var = noise.sensor_m ** 2 + np.einsum("nmk,nmk->nm", Gs, Gs)
    return np.where(mask, r / np.sqrt(np.maximum(var, 1e-30)), 0.0)


def robust_weights(z: np.ndarray, mask: np.ndarray, loss: str) -> np.ndarray:
    """IRLS weights for standardised residuals ``z``: ``linear``, ``huber`` or ``tukey``."""
    a = np.abs(z)
    if loss == "linear":
        w = np.ones_like(a)
    elif loss == "huber":
        w = np.where(a <= HUBER_C, 1.0, HUBER_C / np.maximum(a, 1e-300))
    elif loss == "tukey":
        w = np.where(a < TUKEY_C, (1.0 - (a / TUKEY_C) ** 2) ** 2, 0.0)
    else:
        raise ValueError(f"unknown loss '{loss}' (linear, huber, tukey)")
    return np.where(mask, w, 0.0)


def estimate_noise(r, G, mask, weights, prior: NoiseModel, n_params: int) -> NoiseModel:
    """Variance components from the residuals: the sensor part from what the robot's rank-6
    subspace of each pose cannot explain, the robot part from the rest. Where the data cannot
    separate them (one point per pose), the prior's ratio is kept and only the scale is fitted."""
    use = mask & (weights > 0.5)
    Gs = G * prior.robot_sqrt_cov
    perp_ss, perp_dof, par_ss, par_dof = 0.0, 0.0, 0.0, 0.0
    tr_robot = 0.0
    for i in range(r.shape[0]):
        rows = use[i]
        m = int(rows.sum())
        if m == 0:
            continue
        Gi = Gs[i, rows]
        ri = r[i, rows]
        U, s, _ = np.linalg.svd(Gi, full_matrices=False)
        k = int((s > s.max() * 1e-6).sum()) if s.size and s.max() > 0 else 0
        Uk = U[:, :k]
        proj = Uk.T @ ri
        perp_ss += float(ri @ ri - proj @ proj)
        perp_dof += m - k
        par_ss += float(proj @ proj)
        par_dof += k
        tr_robot += float(np.sum(s[:k] ** 2))
    total_dof = max(perp_dof + par_dof - n_params, 1.0)
    if perp_dof > n_params + 10:
        frac = max(perp_dof - n_params * perp_dof / (perp_dof + par_dof), 1.0)
        s2_sensor = perp_ss / frac
        # par_ss ~ s2_sensor * par_dof + robot_scale^2 * tr_robot
        robot_scale2 = max((par_ss - s2_sensor * par_dof) / max(tr_robot, 1e-30), 1e-4)
        return NoiseModel(max(np.sqrt(s2_sensor), 1e-7),
                          prior.robot_position_m * np.sqrt(robot_scale2),
                          prior.robot_orientation_rad * np.sqrt(robot_scale2))
    scale2 = (perp_ss + par_ss) / max(prior.sensor_m ** 2 * (perp_dof + par_dof) + tr_robot,
                                      1e-30) * (perp_dof + par_dof) / total_dof
    f = float(np.sqrt(max(scale2, 1e-6)))
    return prior.scaled(f, f)
