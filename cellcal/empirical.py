"""Uncertainty from the data: a leave-one-pose-out jackknife, and which weights predict better.

Everything is linearised at the solution ``theta`` (one linearisation, no refits): leaving pose
group ``k`` out moves the estimate by the Newton step ``D_k = -(H - H_k)^-1 (g - g_k)`` (within
the observable subspace; ``H_k, g_k`` that group's information and gradient under the weights
being judged). The jackknife variance is ``(K-1)/K sum_k (D_k - mean D)^2``; the held-out
group's residuals are predicted as ``r_k + J_k D_k`` and their rms over all groups is the
leave-one-pose-out prediction error (m). Poses are grouped into at most ``MAX_GROUPS`` groups
(a delete-a-group jackknife) so that thousands of poses stay cheap. Units m, rad; orientation
components about the sensor's own axes, as ``SolveResult.std_orientation``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellcal import gls
from cellcal.noise import NoiseModel

MAX_GROUPS = 30


@dataclass
class Jackknife:
    std_free: np.ndarray           # (P,) empirical one-sigma per freed parameter
    prediction_error_m: float      # leave-one-pose-out rms of the held-out residuals
    groups: int
    group_ss: np.ndarray | None = None     # (K,) held-out squared residual sums per group
    group_counts: np.ndarray | None = None


def _group_sums(A: np.ndarray, K: int, order: np.ndarray | None = None) -> np.ndarray:
    """(K, ...) sums of the rows of ``A`` over K pose groups: the row ``order[j]`` in group
    ``j % K`` (default order: as given)."""
    if order is not None:
        A = A[order]
    n = len(A)
    full = -(-n // K) * K
    if full != n:
        A = np.concatenate([A, np.zeros((full - n,) + A.shape[1:])])
    return A.reshape((full // K, K) + A.shape[1:]).sum(axis=0)


def pose_order(batch) -> np.ndarray:
    """The poses of ``batch`` sorted by their flange pose (translation, then rotation): pose
    groups that do not depend on the order of the file's lines."""
    key = np.concatenate([batch.A_t, batch.A_R.reshape(len(batch.A_R), 9)], axis=1)
    return np.lexsort(key.T[::-1])


def jackknife(lin, hard: np.ndarray, mask: np.ndarray, noise: NoiseModel, P: int,
              basis: np.ndarray) -> Jackknife | None:
    """``lin``: the linearisation at the solution; ``hard (n, m)`` 1 for inlier points;
    ``noise``: the weights judged (robot 0 for plain per-point least squares); ``basis (P, q)``
    orthonormal basis of the observable subspace. None with fewer than 3 poses."""
    counts = np.where(mask, hard, 0.0).sum(axis=1)
    return jackknife_of_grams(lin.grams(gls.dinv(mask, hard, noise)), counts, noise, P, basis,
                              pose_order(lin.batch))


def jackknife_of_grams(Zw: np.ndarray, counts: np.ndarray, noise: NoiseModel, P: int,
                       basis: np.ndarray, order: np.ndarray | None = None) -> Jackknife | None:
    """The jackknife from the per-pose grams ``Zw (n, Q, Q)`` of ``[r | J | G]`` weighted with
    ``gls.dinv`` (``counts``: inlier points per pose; ``order``: the poses' order when grouped,
    ``pose_order``)."""
    n = len(Zw)
    if n < 3 or basis.shape[1] == 0:
        return None
    K = min(n, MAX_GROUPS)
    info, grad = gls.per_pose_information_and_gradient(Zw, P, noise)
    Hk, gk = _group_sums(info, K, order), _group_sums(grad, K, order)
    H, g = Hk.sum(axis=0), gk.sum(axis=0)
    # unit weights: the same grams without the 1 / sensor^2 of ``gls.dinv``
    Z1 = _group_sums(Zw[:, :1 + P, :1 + P], K, order) * max(noise.sensor_m, 1e-9) ** 2
    counts = _group_sums(np.asarray(counts, dtype=float), K, order)
    Hb = basis.T @ H @ basis
    Hkb = basis.T @ Hk @ basis                                   # (K, q, q)
    A = Hb - Hkb                                                 # without group k
    try:
        A_inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        A_inv = np.linalg.pinv(A, hermitian=True)
    Hb_inv = np.linalg.pinv(Hb, hermitian=True)
    Y = -np.matmul(A_inv, ((g - gk) @ basis)[..., None])[..., 0]   # (K, q) leave-k-out steps
    U = A_inv @ Hkb
    S1, SU = (U @ A_inv).sum(axis=0), U.sum(axis=0)
    UHU = (U @ Hb_inv @ U.transpose(0, 2, 1)).sum(axis=0)
    d = Y @ basis.T                                              # (K, P)
    gss = Z1[:, 0, 0] + 2 * np.einsum("kp,kp->k", d, Z1[:, 1:, 0]) + \
        np.einsum("kp,kpq,kq->k", d, Z1[:, 1:, 1:], d)
    Yc = Y - Y.mean(axis=0)
    V = (K - 1) / K * Yc.T @ Yc
    # what V would be on average if the weights were the truth: with few poses, each carrying
    # much of some direction, the jackknife overstates the spread (its leverage bias)
    E = (K - 1) / K * (S1 - UHU - (S1 - SU @ Hb_inv @ SU.T) / K)
    V = _calibrated(V, E, Hb)
    var = np.maximum(np.einsum("pi,ij,pj->p", basis, V, basis), 0.0)
    pe = float(np.sqrt(max(float(gss.sum()), 0.0) / max(counts.sum(), 1.0)))
    return Jackknife(np.sqrt(var), pe, K, gss, counts)


def _calibrated(V: np.ndarray, E: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``L V L^T`` with ``L E L^T = H^-1``: the jackknife freed of the bias it would have if
    the weights were the truth (``E``: its expectation then, ``H^-1`` the model covariance);
    a spread the model does not explain stays in it. ``V`` unchanged when ``E`` is not
    positive definite."""
    d = np.sqrt(np.maximum(np.diag(H), 1e-300))          # Jacobi scaling (m and rad mixed)
    dd = np.outer(d, d)
    w, U = np.linalg.eigh(0.5 * (H + H.T) / dd)
    if w.min() <= 1e-12 * w.max():
        return V
    H_half = (U * np.sqrt(w)) @ U.T
    H_mhalf = (U / np.sqrt(w)) @ U.T
    T = H_half @ (0.5 * (E + E.T) * dd) @ H_half
    wt, Ut = np.linalg.eigh(T)
    if wt.min() <= 1e-12 * max(wt.max(), 1e-300):
        return V
    L = H_mhalf @ ((Ut / np.sqrt(wt)) @ Ut.T) @ H_half
    return (L @ (V * dd) @ L.T) / dd
