"""Which directions the data determine, the covariance of the rest, and words for the others.

Input: the information matrix ``H (P, P)`` over the freed parameters (``Problem.free`` order; m,
rad). It is Jacobi-scaled (``S H S`` with ``S = diag(1/sqrt(H_kk))``) and its eigenvectors with
eigenvalue below ``RELATIVE_TOL`` times the largest are the unobservable directions. They are
held (not moved by a solve step), the covariance is the pseudo-inverse on the rest, and a
parameter with a share of a null direction gets a ``None`` std.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from cellcal import frames
from cellcal.model import Problem

RELATIVE_TOL = 1e-9
STD_LIMIT_M = 0.005       # a direction known worse than 5 mm (metre-equivalent) is undetermined
NEW_DIRECTION = 0.1       # a direction this far outside the held ones (unit vectors) is new
ZERO_COLUMN = 1e-10       # a parameter's sqrt information below this times the best's: none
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
    unobservable: list[Direction]
    std_position: list            # 3 x (float | None), m, sensor position (None if held)
    std_orientation: list         # 3 x (float | None), rad

    @cached_property
    def observable_basis(self) -> np.ndarray:
        """(P, P - k) orthonormal basis of the complement of the null space."""
        return complement(self.null_space, self.covariance.shape[0])

    def damped_step(self, H: np.ndarray, g: np.ndarray, lam: float) -> np.ndarray:
        """The Levenberg-Marquardt step ``-(H + lam diag H)^-1 g`` within the observable
        subspace: the unobservable directions are held where they are."""
        B = self.observable_basis
        d = np.diag(H).copy()
        Hd = H + lam * np.diag(np.where(d > 0, d, 0.0))
        A = B.T @ Hd @ B
        try:
            y = np.linalg.solve(A, -(B.T @ g))
        except np.linalg.LinAlgError:
            y = np.linalg.lstsq(A, -(B.T @ g), rcond=None)[0]
        return B @ y


_AXES = "xyz"


def describe(problem: Problem, v_all: np.ndarray) -> str:
    """Words for a null direction given over ``all_names`` (held entries zero)."""
    parent = frames.parent_name(problem.mount)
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
        parts.append(f"translation of the sensor along the {parent}'s {'/'.join(main)} "
                     + ("axis" if len(main) == 1 else "axes"))
    names = problem.reference_names
    for k, name in enumerate(names):
        if abs(ref[k]) > 0.3 * scale:
            parts.append(f"the reference's {name.split(' ', 1)[1]}")
    if not parts:
        parts = ["a combination of parameters"]
    if len(parts) == 1:
        return parts[0]
    return parts[0] + " together with " + ", ".join(parts[1:])


def canonical_basis(N: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """A basis of the null space ``N (P, k)`` in which each direction moves one pivot
    parameter and none of the others' pivots (column-pivoted QR in metre-equivalent units,
    ``lengths`` m per unit of each parameter); columns unit in metre-equivalent units."""
    Ne = N * lengths[:, None]
    k = Ne.shape[1]
    piv = _pivot_rows(Ne, k)
    B = Ne @ np.linalg.inv(Ne[piv, :])
    B /= np.linalg.norm(B, axis=0, keepdims=True)
    return B / lengths[:, None]


def _pivot_rows(A: np.ndarray, k: int) -> list[int]:
    """The first ``k`` pivots of a column-pivoted QR of ``A.T`` (Businger-Golub): each time the
    row of ``A`` with the most left once the rows already chosen are projected out (numpy
    only; scipy.linalg costs a tenth of a second to import)."""
    R = np.array(A, dtype=float)
    piv: list[int] = []
    for _ in range(k):
        norms = np.einsum("ij,ij->i", R, R)
        norms[piv] = -1.0
        j = int(np.argmax(norms))
        piv.append(j)
        q = R[j] / max(np.sqrt(norms[j]), 1e-300)
        R -= np.outer(R @ q, q)
    return piv


def _joined(held: np.ndarray, more: np.ndarray) -> np.ndarray:
    """An orthonormal basis of ``held``'s span and of each column of ``more`` that lies more
    than ``NEW_DIRECTION`` outside it (held directions judged at another state are not
    exactly the null directions found here: their small differences are no new directions)."""
    out: list[np.ndarray] = []
    for v in list(held.T) + list(more.T):
        v = v / max(np.linalg.norm(v), 1e-300)
        for u in out:
            v = v - (u @ v) * u
        if np.linalg.norm(v) > NEW_DIRECTION:
            out.append(v / np.linalg.norm(v))
    return np.array(out).T if out else np.zeros((held.shape[0], 0))


def complement(N: np.ndarray, P: int) -> np.ndarray:
    """An orthonormal basis (P, P - k) of the complement of the span of ``N (P, k)``."""
    if not N.shape[1]:
        return np.eye(P)
    Q, _ = np.linalg.qr(np.hstack([N, np.eye(P)]))
    return Q[:, N.shape[1]:P]


def _add_held_turns(cov: np.ndarray, share: np.ndarray, free: list, guess_std: np.ndarray):
    """Two held rotations of the sensor, off by ``a`` and ``b`` (their first guess's), turn the
    third axis' component of the result by ``a b / 2`` (the Baker-Campbell-Hausdorff term
    ``[a e_i, b e_j] / 2``): a second-order effect a linear covariance cannot hold, added to
    that component's variance (in place; ``share``: each parameter's share of the held
    directions; ``free``: ``all_names`` indices of the freed parameters)."""
    where = {name: free.index(name) for name in (3, 4, 5) if name in free}
    for k in (3, 4, 5):
        i, j = [a for a in (3, 4, 5) if a != k]
        if k not in where or i not in where or j not in where:
            continue
        hi, hj = share[where[i]], share[where[j]]
        extra = 0.5 * guess_std[where[i]] * guess_std[where[j]] * np.sqrt(hi * hj)
        cov[where[k], where[k]] += extra ** 2


def analyse(H: np.ndarray, problem: Problem, lengths: np.ndarray | None = None,
            std_limit_m: float | None = None,
            guess_std: np.ndarray | None = None,
            held: np.ndarray | None = None) -> Observability:
    """``lengths``: metres per unit of each freed parameter (rotations compared with
    translations through them); 1 where not given. ``std_limit_m``: a direction whose one-sigma
    exceeds this (in metre-equivalent units) counts as undetermined too. ``guess_std``: the
    first guess's one-sigma per freed parameter (m, rad). A held direction (unobservable, or
    weak) stays where the first guess put it: its spread, and what the other parameters do with
    it, is added to their covariance (a held direction is not known exactly, and its
    neighbours' one-sigma must say so); a parameter with a large share of it has no one-sigma
    at all. ``held (P, k)``: directions (physical units, as ``Observability.null_space``)
    held whatever the information says (a fit moved them back to the first guess)."""
    free = problem.free
    P = len(free)
    L = np.ones(P) if lengths is None else np.asarray(lengths, dtype=float)
    He = H / np.outer(L, L)                                        # metre-equivalent units
    d = np.sqrt(np.clip(np.diag(He), 0.0, None))
    # a column this far below the best holds rounding, not information (a point sensor's
    # reading written as [1e-17, 0, d] gives the turn about the beam such a column)
    zero_cols = d <= ZERO_COLUMN * (d.max() if d.size else 1.0)
    S = np.where(zero_cols, 0.0, 1.0 / np.where(zero_cols, 1.0, d))
    null = [np.eye(P)[k] for k in np.where(zero_cols)[0]]        # no information at all
    live = np.where(~zero_cols)[0]
    if live.size:
        Hl = He[np.ix_(live, live)] * np.outer(S[live], S[live])
        lam, V = np.linalg.eigh(Hl)
        for k in np.where(lam <= RELATIVE_TOL * max(lam.max(), 1e-300))[0]:
            v = np.zeros(P)
            v[live] = S[live] * V[:, k]
            null.append(v / np.linalg.norm(v))
    Ne = np.array(null).T if null else np.zeros((P, 0))
    if held is not None and held.shape[1]:
        Ne = _joined(held * L[:, None], Ne)
    B = complement(Ne, P)
    if Ne.shape[1]:
        A_inv = np.linalg.pinv(B.T @ He @ B, hermitian=True)
        Ce = B @ A_inv @ B.T
    else:                               # all determined: the inverse from the eigenpairs above
        SV = S[:, None] * V
        Ce = (SV / lam) @ SV.T
    # weak directions are held one at a time, the worst first: held, a direction no longer
    # takes the information it shares with the rest (all at once, a barely-seen turn would
    # drag a well-determined translation it is correlated with into the held set)
    while std_limit_m is not None and B.shape[1]:
        ev, EV = np.linalg.eigh(Ce)
        if ev[-1] <= std_limit_m ** 2:
            break
        Ne = np.hstack([Ne, EV[:, -1:]])
        B = complement(Ne, P)
        if not B.shape[1]:
            Ce = np.zeros((P, P))
            break
        A_inv = np.linalg.pinv(B.T @ He @ B, hermitian=True)
        Ce = B @ A_inv @ B.T
    if guess_std is not None and Ne.shape[1]:
        # a held direction n stays where the first guess put it, off by a along it; the
        # rest answers with -B A^-1 B^T He n a (nothing for an exact null direction)
        D = Ne - B @ A_inv @ (B.T @ He @ Ne) if B.shape[1] else Ne
        G = np.linalg.pinv(Ne) * (np.asarray(guess_std, dtype=float) * L)  # metre-equivalent
        Ce = Ce + D @ (G @ G.T) @ D.T
    cov = Ce / np.outer(L, L)
    share = (complement(B, P) ** 2).sum(axis=1) if Ne.shape[1] else np.zeros(P)
    if guess_std is not None and Ne.shape[1]:
        _add_held_turns(cov, share, list(free), np.asarray(guess_std, dtype=float))
    std = [None if share[k] > SHARE_TOL else float(np.sqrt(max(cov[k, k], 0.0)))
           for k in range(P)]
    N = Ne / L[:, None]
    N = N / np.linalg.norm(N, axis=0, keepdims=True) if N.shape[1] else N
    directions = []
    basis = canonical_basis(N, L) if N.shape[1] else N
    for v in basis.T:
        v_eq = np.zeros(len(problem.all_names))
        v_eq[free] = v * L
        v = v / np.linalg.norm(v)
        v_all = np.zeros(len(problem.all_names))
        v_all[free] = v
        v_all = np.where(np.abs(v_all) < 1e-9, 0.0, v_all)
        directions.append(Direction(v, v_all[:3].tolist(), v_all[3:6].tolist(),
                                    describe(problem, v_eq)))
    std_all: list = [None] * len(problem.all_names)
    for k, i in enumerate(free):
        std_all[i] = std[k]
    return Observability(cov, std, N, directions, std_all[:3], std_all[3:6])
