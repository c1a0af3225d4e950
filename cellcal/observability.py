"""Which directions the data determine, the covariance of the rest, and words for the others.

Input: the information matrix ``H (P, P)`` over the freed parameters (``Problem.free`` order; m,
rad). It is Jacobi-scaled (``S H S`` with ``S = diag(1/sqrt(H_kk))``) and its eigenvectors with
eigenvalue below ``RELATIVE_TOL`` times the largest are the unobservable directions. They are
held (not moved by a solve step), the covariance is the pseudo-inverse on the rest, and a
parameter with a share of a null direction gets a ``None`` std.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellcal.model import Problem

RELATIVE_TOL = 1e-9
SHARE_TOL = 0.05          # a parameter with more than this share of a null direction: std None


@dataclass
class Direction:
    """A unit null direction; ``position``/``orientation`` are its sensor-pose part."""

    vector: np.ndarray            # over the freed parameters (m, rad), unit
    position: list[float]
    orientation: list[float]
    text: str

    def to_dict(self) -> dict:
        return {"position": self.position, "orientation": self.orientation, "text": self.text}


@dataclass
class Observability:
    covariance: np.ndarray        # (P, P) over freed params; pseudo-inverse on the observable part
    std: list                     # per freed param: float or None
    null_space: np.ndarray        # (P, k) basis of unobservable directions (physical units)
    projector: np.ndarray         # (P, P) maps a step onto the observable subspace
    unobservable: list[Direction]
    std_position: list            # 3 x (float | None), m, sensor position (None if held)
    std_orientation: list         # 3 x (float | None), rad

    def damped_step(self, H: np.ndarray, g: np.ndarray, lam: float) -> np.ndarray:
        """The Levenberg-Marquardt step ``-(H + lam diag H)^-1 g`` within the observable
        subspace: the unobservable directions are held where they are."""
        P = len(g)
        if self.null_space.shape[1]:
            Q, _ = np.linalg.qr(np.hstack([self.null_space, np.eye(P)]))
            B = Q[:, self.null_space.shape[1]:P]
        else:
            B = np.eye(P)
        d = np.diag(H).copy()
        Hd = H + lam * np.diag(np.where(d > 0, d, 0.0))
        A = B.T @ Hd @ B
        y = np.linalg.lstsq(A, -(B.T @ g), rcond=None)[0]
        return B @ y


_AXES = "xyz"


def describe(problem: Problem, v_all: np.ndarray) -> str:
    """Words for a null direction given over ``all_names`` (held entries zero)."""
    parent = "flange" if problem.mount == "flange" else "base"
    pos, rot, ref = v_all[:3], v_all[3:6], v_all[6:]
    scale = max(np.abs(v_all).max(), 1e-300)
    parts = []
    for k in range(3):
        if abs(rot[k]) > 0.3 * scale:
            extra = " (the beam)" if (k == 2 and problem.sensor_kind == "point") else ""
            parts.append(f"rotation about the sensor's {_AXES[k]} axis{extra}")
    if np.linalg.norm(pos) > 0.3 * scale:
        d = pos / np.linalg.norm(pos)
        main = [f"{'-' if d[k] < 0 else ''}{_AXES[k]}" for k in range(3) if abs(d[k]) > 0.3]
        parts.append(f"translation of the sensor along the {parent}'s {'/'.join(main)} axis"
                     + ("" if len(main) == 1 else "es"))
    names = problem.reference_names
    for k, name in enumerate(names):
        if abs(ref[k]) > 0.3 * scale:
            parts.append(f"the reference's {name.split(' ', 1)[1]}")
    if not parts:
        parts = ["a combination of parameters"]
    if len(parts) == 1:
        return parts[0]
    return parts[0] + " together with " + ", ".join(parts[1:])


def analyse(H: np.ndarray, problem: Problem) -> Observability:
    free = problem.free
    P = len(free)
    d = np.sqrt(np.clip(np.diag(H), 0.0, None))
    zero_cols = d <= 1e-300 * (d.max() if d.size else 1.0) if P else np.zeros(0, bool)
    S = np.where(zero_cols, 0.0, 1.0 / np.where(zero_cols, 1.0, d))
    Hs = H * S[:, None] * S[None, :]
    lam, V = np.linalg.eigh(Hs) if P else (np.zeros(0), np.zeros((0, 0)))
    top = lam.max() if lam.size else 0.0
    bad = lam <= RELATIVE_TOL * max(top, 1e-300)
    good = ~bad
    # covariance = S V_good diag(1/lam) V_good^T S
    Vg = V[:, good]
    cov = (S[:, None] * Vg) @ np.diag(1.0 / lam[good]) @ (Vg.T * S[None, :]) if P else H
    # null directions in physical units; zero columns are null on their own
    null = [S * V[:, k] if not np.allclose(S * V[:, k], 0) else V[:, k] for k in np.where(bad)[0]]
    null_phys = []
    for v in null:
        v = v / np.linalg.norm(v)
        null_phys.append(v)
    N = np.array(null_phys).T if null_phys else np.zeros((P, 0))
    if N.shape[1]:
        Q, _ = np.linalg.qr(N)
        proj = np.eye(P) - Q @ Q.T
        share = (Q ** 2).sum(axis=1)
    else:
        proj = np.eye(P)
        share = np.zeros(P)
    std = [None if share[k] > SHARE_TOL else float(np.sqrt(max(cov[k, k], 0.0)))
           for k in range(P)]
    directions = []
    for v in null_phys:
        v_all = np.zeros(len(problem.all_names))
        v_all[free] = v
        v_all = np.where(np.abs(v_all) < 1e-9, 0.0, v_all)
        directions.append(Direction(v, v_all[:3].tolist(), v_all[3:6].tolist(),
                                    describe(problem, v_all)))
    std_all: list = [None] * len(problem.all_names)
    for k, i in enumerate(free):
        std_all[i] = std[k]
    return Observability(cov, std, N, proj, directions, std_all[:3], std_all[3:6])
