"""The model linearised at one state: residuals per point, Gram matrices per pose.

Columns, per point: ``C = [r | J (P freed params) | G (6 flange-error components)]``. What
the GLS needs of them are each pose's weighted Gram matrix ``Z_i = sum_j dinv_j C_j^T C_j``
(``(Q, Q)``, ``Q = 1 + P + 6``) and each point's variance ``sensor^2 + |G_j C^(1/2)|^2``.

* ``DenseLinearization`` holds ``C`` for every point (any reference).
* ``AffineLinearization`` is exact for a plane: there every column is affine in the sensor-frame
  point, ``C_j = [1, p_sensor_j] @ W_i``, so ``W_i (4, Q)`` comes from evaluating the model at four
  virtual points ``0, e_x, e_y, e_z`` and ``Z_i = W_i^T M_i W_i`` from the moments
  ``M_i = sum_j dinv_j phi_j phi_j^T``: a million residuals cost a few passes over the points.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from cellcal import gls
from cellcal.model import Batch, Problem, State, evaluate
from cellcal.noise import NoiseModel

AFFINE_MIN_POINTS = 20000      # below this the dense form is as fast and simpler


class DenseLinearization:
    def __init__(self, problem: Problem, batch: Batch, state: State, jacobian: bool = True):
        self.batch, self.P = batch, (problem.n_params if jacobian else 0)
        if jacobian and problem.n_params == len(problem.all_names):
            # written in place: large batches (a sphere's every point) copy nothing
            self.C = np.empty(batch.mask.shape + (1 + self.P + 6,))
            self.r = evaluate(problem, batch, state, out=self.C)[0]
            return
        r, J, G = evaluate(problem, batch, state, with_jacobian=jacobian)
        self.r = r
        self.C = np.concatenate([r[..., None], J, G], axis=-1) if jacobian else \
            np.concatenate([r[..., None], G], axis=-1)

    def variance(self, noise: NoiseModel) -> np.ndarray:
        """Each point's variance (n, m), m^2: the sensor's and the robot's part."""
        if noise.plain:
            return np.full(self.batch.mask.shape, noise.sensor_m ** 2)
        Gs = self.C[..., 1 + self.P:] * noise.robot_sqrt_cov
        return noise.sensor_m ** 2 + (Gs * Gs).sum(axis=-1)

    def grams(self, dinv: np.ndarray) -> np.ndarray:
        Cd = self.C * dinv[..., None]
        return np.matmul(Cd.transpose(0, 2, 1), self.C)

    def unit_grams(self, noise: NoiseModel) -> np.ndarray:
        """The grams with every real point at full weight (``dinv = mask / sensor^2``)."""
        return self.grams(_unit_dinv(self.batch, noise))

    def cost_grams(self, dinv: np.ndarray, trial=None) -> np.ndarray:
        """The grams of ``[r | G]`` alone (what ``gls.weighted_cost`` needs); with ``trial`` (a
        linearisation on the same batch at another state) its residuals under this state's
        noise covariance (``G`` from here)."""
        C = self.C[..., _cost_columns(self.P)]
        if trial is not None:
            C[..., 0] = trial.C[..., 0]
        return np.matmul((C * dinv[..., None]).transpose(0, 2, 1), C)


def affine(problem: Problem, batch: Batch) -> bool:
    """Whether ``batch`` is solved in the affine form (a plane, many points)."""
    return problem.reference_kind == "plane" and batch.n_points >= AFFINE_MIN_POINTS


def virtual_batch(batch: Batch) -> Batch:
    """``batch``'s poses, each with the four virtual points ``0, e_x, e_y, e_z``."""
    n = len(batch.A_R)
    return Batch(batch.A_R, batch.A_t, np.broadcast_to(
        np.vstack([np.zeros(3), np.eye(3)]), (n, 4, 3)).copy(), np.ones((n, 4), bool),
        batch.pose_index, batch.mount)


def affine_rows(C: np.ndarray) -> np.ndarray:
    """Columns affine in the sensor-frame point, evaluated at ``virtual_batch``'s points
    ``(n, 4, Q)``, as ``W (n, 4, Q)`` with ``C_j = [1, p_sensor_j] @ W``: rows constant,
    d/dx, d/dy, d/dz."""
    W = C.copy()
    W[:, 1:] -= C[:, :1]
    return W


class AffineLinearization:
    def __init__(self, problem: Problem, batch: Batch, state: State, jacobian: bool = True):
        r, J, G = evaluate(problem, virtual_batch(batch), state, with_jacobian=jacobian)
        C = np.concatenate([r[..., None], J, G], axis=-1) if jacobian else \
            np.concatenate([r[..., None], G], axis=-1)
        self.batch, self.P, self.W = batch, (J.shape[-1] if jacobian else 0), affine_rows(C)

    @cached_property
    def r(self) -> np.ndarray:
        """Residuals per point (n, m), computed when asked (a trial step needs only grams)."""
        return np.matmul(self.W[:, None, :, 0], _monomials(self.batch)[:, :4])[:, 0] * \
            self.batch.mask

    def variance(self, noise: NoiseModel) -> np.ndarray:
        """As ``DenseLinearization.variance``."""
        if noise.plain:
            return np.full(self.batch.mask.shape, noise.sensor_m ** 2)
        Ws = self.W[:, :, 1 + self.P:] * noise.robot_sqrt_cov          # (n,4,6)
        Q = np.matmul(Ws, Ws.transpose(0, 2, 1))                       # (n,4,4)
        quad = np.matmul(_quadratic_coefficients(Q)[:, None, :], _monomials(self.batch))[:, 0]
        return noise.sensor_m ** 2 + quad

    def grams(self, dinv: np.ndarray) -> np.ndarray:
        return np.matmul(self.W.transpose(0, 2, 1), np.matmul(moments(self.batch, dinv), self.W))

    def unit_grams(self, noise: NoiseModel) -> np.ndarray:
        """As ``DenseLinearization.unit_grams``."""
        return self.grams(_unit_dinv(self.batch, noise))

    def cost_grams(self, dinv: np.ndarray, trial=None) -> np.ndarray:
        """As ``DenseLinearization.cost_grams``."""
        W = self.W[:, :, _cost_columns(self.P)]
        if trial is not None:
            W[:, :, 0] = trial.W[:, :, 0]
        return np.matmul(W.transpose(0, 2, 1), np.matmul(moments(self.batch, dinv), W))


def _unit_dinv(batch: Batch, noise: NoiseModel) -> np.ndarray:
    """``mask / sensor^2``, one array per batch and sensor noise (its moments are kept)."""
    kept = getattr(batch, "_unit_dinv", None)
    if kept is None or kept[0] != noise.sensor_m:
        kept = batch._unit_dinv = (noise.sensor_m, gls.dinv(batch.mask, batch.mask, noise))
    return kept[1]


def moments(batch: Batch, dinv: np.ndarray) -> np.ndarray:
    """(n, 4, 4) moments ``sum_j dinv_j phi_j phi_j^T`` of ``phi = [1, p_sensor]``. They depend
    on the weights only, not on the state: the last few weights' moments are kept on the batch
    (a trial step reuses the step's, every fit the unit weights')."""
    kept = getattr(batch, "_moments", None)
    if kept is None:
        kept = batch._moments = []
    for d, M in kept:
        if d is dinv:
            return M
    s = np.matmul(_monomials(batch), dinv[..., None])[..., 0]           # (n, 10)
    M = s[:, _MOMENT_INDEX]
    kept.insert(0, (dinv, M))
    del kept[3:]
    return M


def _cost_columns(P: int) -> list[int]:
    return [0] + list(range(1 + P, 7 + P))


# monomials of phi = [1, x, y, z]: 1, x, y, z, xx, xy, xz, yy, yz, zz
_PAIRS = [(0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3)]
_MOMENT_INDEX = np.zeros((4, 4), dtype=int)
for _k, (_a, _b) in enumerate(_PAIRS):
    _MOMENT_INDEX[_a, _b] = _MOMENT_INDEX[_b, _a] = _k


def _monomials(batch: Batch) -> np.ndarray:
    """(n, 10, m) products of ``[1, x, y, z]`` of every point, computed once per batch."""
    cached = getattr(batch, "_monomials", None)
    if cached is None:
        p = batch.p_s
        n, m = p.shape[:2]
        cached = np.empty((n, 10, m))
        cached[:, 0] = 1.0
        cached[:, 1:4] = p.transpose(0, 2, 1)
        for k, (a, b) in enumerate(_PAIRS[4:], start=4):
            np.multiply(cached[:, a], cached[:, b], out=cached[:, k])
        batch._monomials = cached
    return cached


def _quadratic_coefficients(Q: np.ndarray) -> np.ndarray:
    """(n, 10): ``phi^T Q phi`` as a combination of the monomials."""
    return np.stack([Q[:, a, b] * (1.0 if a == b else 2.0) for a, b in _PAIRS], axis=-1)


def linearize(problem: Problem, batch: Batch, state: State, jacobian: bool = True):
    """The fastest exact linearisation for this problem and batch size."""
    if affine(problem, batch):
        return AffineLinearization(problem, batch, state, jacobian)
    return DenseLinearization(problem, batch, state, jacobian)
