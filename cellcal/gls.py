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
    if noise.robot_position_m == 0 and noise.robot_orientation_rad == 0:
        # plain per-point weights: Sigma^-1 = D^-1, nothing per pose to solve
        S = Z.sum(axis=0)
        return NormalEquations(S[1:1 + P, 1:1 + P], S[1:1 + P, 0], float(S[0, 0]))
    K, B, e = _woodbury(Z, P, noise)
    sol = np.linalg.solve(K, np.concatenate([B.transpose(0, 2, 1), e[..., None]], axis=-1))
    KB, Ke = sol[..., :-1], sol[..., -1]
    Bf = B.transpose(1, 0, 2).reshape(P, B.shape[0] * 6)   # (P, n*6): one product over poses
    H = Z[:, 1:1 + P, 1:1 + P].sum(axis=0) - Bf @ KB.reshape(B.shape[0] * 6, P)
    g = Z[:, 1:1 + P, 0].sum(axis=0) - np.einsum("npk,nk->p", B, Ke)
    cost = float(Z[:, 0, 0].sum()) - float(np.einsum("nk,nk->", e, Ke))
    return NormalEquations(H, g, cost)


def weighted_cost(Z: np.ndarray, noise: NoiseModel) -> float:
    """``r^T Sigma^-1 r`` from the grams of ``[r | G]`` (no Jacobian columns)."""
    return normal_equations(Z, 0, noise).cost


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


def estimate_noise(Z1: np.ndarray, counts: np.ndarray, P: int, prior: NoiseModel,
                   n_params: int) -> NoiseModel:
    """Variance components from the inliers' unweighted grams ``Z1`` (``dinv = 1``) of
    ``[r | J | G]``: the sensor part from what the robot's rank-6 subspace of each pose cannot
    explain, the robot part from the rest. Where the data cannot separate them (one point per
    pose), the prior's ratio is kept and only the scale is fitted. ``counts``: inliers per pose."""
    sc = prior.robot_sqrt_cov
    g = slice(1 + P, 7 + P)
    GG = Z1[:, g, g] * np.outer(sc, sc)                       # Gs^T Gs
    Gr = Z1[:, g, 0] * sc                                     # Gs^T r
    rr = Z1[:, 0, 0]
    lam = np.linalg.eigvalsh(GG)
    k = (lam > lam.max(axis=1, keepdims=True) * 1e-6).sum(axis=1)
    k = np.minimum(k, counts)
    proj = np.einsum("nk,nk->n", Gr, np.einsum("nkl,nl->nk", np.linalg.pinv(GG, rcond=1e-6), Gr))
    perp_ss, par_ss = float((rr - proj).sum()), float(proj.sum())
    perp_dof, par_dof = float((counts - k).sum()), float(k.sum())
    tr_robot = float(np.trace(GG, axis1=1, axis2=2).sum())
    total_dof = max(perp_dof + par_dof - n_params, 1.0)
    if perp_dof > n_params + 10:
        # the fitted parameters act mostly like flange errors (they lie in each pose's robot
        # subspace): the robot part loses their degrees of freedom (dof_factor)
        frac = max(perp_dof - n_params * perp_dof / (perp_dof + par_dof), 1.0)
        s2_sensor = perp_ss / frac
        dof_factor = par_dof / max(par_dof - n_params, 0.25 * par_dof, 1.0)
        split = _robot_split(Z1[:, g, g], Z1[:, g, 0], s2_sensor, dof_factor, prior)
        if split is not None:
            return NoiseModel(max(np.sqrt(s2_sensor), 1e-7), *split)
        # par_ss ~ s2_sensor * par_dof + robot_scale^2 * tr_robot
        robot_scale2 = max((par_ss * dof_factor - s2_sensor * par_dof) / max(tr_robot, 1e-30),
                           1e-4)
        return NoiseModel(max(np.sqrt(s2_sensor), 1e-7),
                          prior.robot_position_m * np.sqrt(robot_scale2),
                          prior.robot_orientation_rad * np.sqrt(robot_scale2))
    scale2 = (perp_ss + par_ss) / max(prior.sensor_m ** 2 * (perp_dof + par_dof) + tr_robot,
                                      1e-30) * (perp_dof + par_dof) / total_dof
    f = float(np.sqrt(max(scale2, 1e-6)))
    return prior.scaled(f, f)


def _robot_split(GG: np.ndarray, Gr: np.ndarray, s2: float, dof_factor: float,
                 prior: NoiseModel):
    """The robot's position and orientation variances estimated separately (MINQUE-like):
    with ``Gp, Gw`` the position and rotation columns of each pose's ``G`` (unscaled),
    ``E|Gp^T r|^2 = s2 tr(Gp^T Gp) + a |Gp^T Gp|^2 + b |Gp^T Gw|^2`` and likewise for ``Gw``;
    the two sums over poses give ``a, b`` (m^2, rad^2), corrected by ``dof_factor`` for what
    the fit absorbed. None when the poses cannot separate them (or the prior has no robot
    part); then the prior's ratio is kept."""
    if prior.robot_position_m <= 0 or prior.robot_orientation_rad <= 0:
        return None
    Gpp, Gpw, Gww = GG[:, :3, :3], GG[:, :3, 3:], GG[:, 3:, 3:]
    qp = float(np.einsum("nk,nk->", Gr[:, :3], Gr[:, :3])) * dof_factor
    qw = float(np.einsum("nk,nk->", Gr[:, 3:], Gr[:, 3:])) * dof_factor
    f = lambda A, B: float(np.einsum("nij,nij->", A, B))          # noqa: E731
    M = np.array([[f(Gpp, Gpp), f(Gpw, Gpw)], [f(Gpw, Gpw), f(Gww, Gww)]])
    rhs = np.array([qp - s2 * np.trace(Gpp, axis1=1, axis2=2).sum(),
                    qw - s2 * np.trace(Gww, axis1=1, axis2=2).sum()])
    D = np.sqrt(np.abs(np.diag(M))) + 1e-300
    Ms = M / np.outer(D, D)
    if np.linalg.cond(Ms) > 1e4:
        return None
    ab = np.linalg.solve(Ms, rhs / D) / D
    if not np.all(np.isfinite(ab)) or ab.max() <= 0:
        return None
    floor_p, floor_w = (prior.robot_position_m * 1e-2) ** 2, (prior.robot_orientation_rad * 1e-2) ** 2
    return float(np.sqrt(max(ab[0], floor_p))), float(np.sqrt(max(ab[1], floor_w)))


def per_pose_gradient(Z: np.ndarray, P: int, noise: NoiseModel) -> np.ndarray:
    """(n, P): each pose's gradient ``J_i^T Sigma_i^-1 r_i``; they add up to ``g``."""
    K, B, e = _woodbury(Z, P, noise)
    Ke = np.linalg.solve(K, e[..., None])[..., 0]
    return Z[:, 1:1 + P, 0] - np.einsum("npk,nk->np", B, Ke)
