"""The measurement model: per-point point-to-surface residuals and their analytic Jacobians.

Frames. ``mount == "flange"``: the unknown is ``X = T_flange_sensor`` and the reference stands
in the base frame; a point is ``p_ref = T_base_flange @ X @ p_sensor``. ``mount == "cell"``: the
unknown is ``X = T_base_sensor`` and the reference rides on the flange;
``p_ref = inv(T_base_flange) @ X @ p_sensor``. Both are ``p_ref = A_i @ X @ p_sensor`` with
``A_i`` the pose's known transform.

Parameters, in this order (held ones left out): sensor position ``dt`` (3, m, along the parent
frame's axes: flange for ``flange``, base for ``cell``), sensor orientation ``dw`` (3, rad, small
rotations about the sensor's own axes, ``R <- R @ exp(dw)``), then the reference: a plane's
normal tilt ``a`` (2, rad, about the tangent axes ``b1, b2``) and offset (m); a sphere's centre
(3, m) and, when not known, its radius (m).

The robot's error is a right perturbation of the flange pose, ``T_base_flange @ exp(delta)`` with
``delta = [v (m), w (rad)]``; ``G = d residual / d delta`` feeds the noise model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from cellcal import frames
from cellcal.dataset import Header, Sample
from cellcal.geometry import Pose, so3_exp, so3_log
from cellcal.references import Plane, Reference, Sphere
from cellcal.stats import median, spread_rows


def cross3(a, b) -> np.ndarray:
    """``cross(a, b)`` of two 3-vectors (numpy's general ``cross`` is slow for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def tangent_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``n`` to a right-handed frame."""
    helper = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    b1 = cross3(n, helper)
    b1 /= np.sqrt(b1 @ b1)
    return b1, cross3(n, b1)


@dataclass(frozen=True)
class Problem:
    """What is solved: the mount, the sensor kind, the reference kind and what is held."""

    mount: str
    sensor_kind: str
    reference_kind: str
    radius_free: bool = False
    hold: frozenset = field(default_factory=frozenset)

    @staticmethod
    def from_header(header: Header) -> "Problem":
        ref = header.reference
        return Problem(header.mount, header.sensor.get("kind", "point"), ref.kind,
                       isinstance(ref, Sphere) and not ref.radius_known, frozenset(header.hold))

    @property
    def reference_names(self) -> list[str]:
        if self.reference_kind == "plane":
            return ["plane tilt b1", "plane tilt b2", "plane offset"]
        return ["sphere x", "sphere y", "sphere z"] + (["sphere radius"] if self.radius_free else [])

    @property
    def all_names(self) -> list[str]:
        return ["x", "y", "z", "rx", "ry", "rz"] + self.reference_names

    @cached_property
    def free(self) -> np.ndarray:
        """Indices into ``all_names`` of the freed parameters (read-only)."""
        idx = []
        if "position" not in self.hold:
            idx += [0, 1, 2]
        if "orientation" not in self.hold:
            idx += [3, 4, 5]
        if "reference" not in self.hold:
            idx += list(range(6, len(self.all_names)))
        out = np.array(idx, dtype=int)
        out.flags.writeable = False
        return out

    @cached_property
    def n_params(self) -> int:
        return len(self.free)


@dataclass(frozen=True)
class State:
    """The current estimate: sensor pose ``X`` and the reference (in the mount's frame)."""

    X: Pose
    reference: Reference


def retract(problem: Problem, state: State, dx_all: np.ndarray) -> State:
    """Apply a step given over ``all_names`` (held entries are zero)."""
    X = Pose(state.X.R @ so3_exp(dx_all[3:6]), state.X.t + dx_all[:3])
    ref = state.reference
    d = dx_all[6:]
    if isinstance(ref, Plane):
        b1, b2 = tangent_basis(ref.normal)
        n = so3_exp(d[0] * b1 + d[1] * b2) @ ref.normal
        ref = Plane(n, ref.offset + d[2])
    else:
        radius = ref.radius + (d[3] if problem.radius_free else 0.0)
        ref = Sphere(ref.center + d[:3], max(radius, 1e-9) if problem.radius_free else radius,
                     ref.radius_known)
    return State(X, ref)


def local_coordinates(problem: Problem, state: State, target: State) -> np.ndarray:
    """The step over ``all_names`` that ``retract`` takes from ``state`` to ``target`` (a plane's
    tilt: the rotation of ``state``'s normal onto ``target``'s, in its tangent basis)."""
    dx = np.zeros(len(problem.all_names))
    dx[:3] = target.X.t - state.X.t
    dx[3:6] = so3_log(state.X.R.T @ target.X.R)
    ref, goal = state.reference, target.reference
    if isinstance(ref, Plane) and isinstance(goal, Plane):
        b1, b2 = tangent_basis(ref.normal)
        axis = cross3(ref.normal, goal.normal)
        s = float(np.sqrt(axis @ axis))
        w = axis * (np.arctan2(s, float(ref.normal @ goal.normal)) / s) if s > 1e-15 else axis
        dx[6:9] = w @ b1, w @ b2, goal.offset - ref.offset
    elif isinstance(ref, Sphere) and isinstance(goal, Sphere):
        dx[6:9] = goal.center - ref.center
        if problem.radius_free:
            dx[9] = goal.radius - ref.radius
    return dx


@dataclass
class Batch:
    """Samples packed as padded arrays: ``n`` poses, up to ``m`` points each.

    ``A_R (n,3,3)``, ``A_t (n,3)``: the known transform of each pose (see module doc);
    ``p_s (n,m,3)`` points in the sensor frame; ``mask (n,m)`` True for real points;
    ``pose_index`` maps rows back to the dataset's samples. ``axes (m,3)``: set for a fixed
    point (a sphere of radius 0, ``components``): each column is one component of a point's
    offset from it, along the reference frame's axis ``axes[j]``; None otherwise.
    """

    A_R: np.ndarray
    A_t: np.ndarray
    p_s: np.ndarray
    mask: np.ndarray
    pose_index: np.ndarray
    mount: str
    axes: np.ndarray | None = None

    def length_sample(self) -> tuple["Batch", float]:
        """(a few poses' points: at most 200 poses x 50 points, spread over the batch; their
        median distance from the sensor, m, at least 1 mm: the lever that makes a turn of the
        sensor metres), worked out once and kept on the batch."""
        kept = getattr(self, "_length_sample", None)
        if kept is None:
            few = self.subset(spread_rows(len(self.A_R), 200), 50)
            kept = few, max(float(median(np.linalg.norm(few.p_s[few.mask], axis=1))), 1e-3)
            self._length_sample = kept
        return kept

    @staticmethod
    def from_samples(mount: str, samples: list[Sample]) -> "Batch":
        rows = [i for i, s in enumerate(samples) if len(s.points)]
        n = len(rows)
        m = max((len(samples[i].points) for i in rows), default=0)
        A_R = np.empty((n, 3, 3))
        A_t = np.empty((n, 3))
        p_s = np.zeros((n, m, 3))
        mask = np.zeros((n, m), dtype=bool)
        for k, i in enumerate(rows):
            T = frames.T_carrier_parent(mount, samples[i].flange)
            A_R[k], A_t[k] = T.R, T.t
            pts = np.asarray(samples[i].points, dtype=float).reshape(-1, 3)
            p_s[k, :len(pts)] = pts
            mask[k, :len(pts)] = True
        return Batch(A_R, A_t, p_s, mask, np.array(rows, dtype=int), mount)

    @property
    def n_points(self) -> int:
        return int(self.mask.sum())

    @property
    def per_point(self) -> int:
        """Residuals per measured point: 3 for a fixed point's components, else 1."""
        return 1 if self.axes is None else 3

    def components(self) -> "Batch":
        """The batch for a fixed point: every point three times, one residual per axis of the
        reference frame (``p_ref - c`` has three components; its norm alone is not smooth at
        the solution, and its Gauss-Newton information misses two of them)."""
        if self.axes is not None:
            return self
        m = self.mask.shape[1]
        return Batch(self.A_R, self.A_t, np.repeat(self.p_s, 3, axis=1),
                     np.repeat(self.mask, 3, axis=1), self.pose_index, self.mount,
                     np.tile(np.eye(3), (m, 1)))

    def for_reference(self, ref: Reference) -> "Batch":
        """``components()`` for a fixed point (a sphere of known radius 0), else this batch."""
        fixed = isinstance(ref, Sphere) and ref.radius == 0 and ref.radius_known
        return self.components() if fixed else self

    def per_point_view(self, a: np.ndarray, how=np.all) -> np.ndarray:
        """A per-residual ``(n, M)`` array as ``(n, m)`` per measured point (``how`` over a
        fixed point's three components)."""
        return a if self.axes is None else how(a.reshape(len(a), -1, 3), axis=2)

    def subset(self, rows: np.ndarray, max_points: int | None = None) -> "Batch":
        p_s, mask, axes = self.p_s[rows], self.mask[rows], self.axes
        if max_points is not None and p_s.shape[1] > max_points:
            cols = self._kept_columns(max_points)
            p_s, mask = p_s[:, cols], mask[:, cols]
            axes = None if axes is None else axes[cols]
        return Batch(self.A_R[rows], self.A_t[rows], p_s, mask, self.pose_index[rows],
                     self.mount, axes)

    def thin(self, max_points: int, *per_point: np.ndarray) -> tuple:
        """(this batch with at most ``max_points`` a pose, as ``subset`` picks them, and each
        per-point ``(n, m)`` array of ``per_point`` cut to the same columns)."""
        if self.mask.shape[1] <= max_points:
            return (self, *per_point)
        cols = self._kept_columns(max_points)
        return (self.subset(np.arange(len(self.A_R)), max_points),
                *(a[:, cols] for a in per_point))

    def _kept_columns(self, max_points: int) -> np.ndarray:
        """The columns ``subset`` keeps: spread over the pose, whole points (all three of a
        fixed point's components)."""
        if self.axes is None:
            return _spread_columns(self.mask.shape[1], max_points)
        pts = np.unique(_spread_columns(self.mask.shape[1] // 3, max(max_points // 3, 1)))
        return (3 * pts[:, None] + np.arange(3)).ravel()


def _spread_columns(m: int, k: int) -> np.ndarray:
    return np.linspace(0, m - 1, k).round().astype(int)


def _cross(out: np.ndarray, a: np.ndarray, b: np.ndarray, sign: float = 1.0) -> None:
    """``out = sign * cross(a, b)`` over the last axis, broadcasting, written in place (numpy's
    generic cross and a stack of the components cost several times more)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    for k, (x, y, u, v) in enumerate(((a1, b2, a2, b1), (a2, b0, a0, b2), (a0, b1, a1, b0))):
        o = x * y                   # contiguous: ``out`` is often a strided slice
        o -= u * v
        if sign != 1.0:
            o *= sign
        out[..., k] = o


def _parent_and_reference(batch: Batch, X: Pose) -> tuple[np.ndarray, np.ndarray]:
    """(``q = X @ p_sensor`` in the parent frame of X, ``p_ref = A_i @ q``), both (n, m, 3).
    Contiguous transposes: numpy's matmul on a transposed view is several times slower."""
    q = batch.p_s @ np.ascontiguousarray(X.R.T)
    q += X.t
    A_RT = getattr(batch, "_A_RT", None)
    if A_RT is None:
        A_RT = batch._A_RT = np.ascontiguousarray(batch.A_R.transpose(0, 2, 1))
    p = np.matmul(q, A_RT)
    p += batch.A_t[:, None, :]
    return q, p


def points_in_reference_frame(batch: Batch, X: Pose) -> np.ndarray:
    """``p_ref = A_i @ X @ p_sensor`` for every point, (n, m, 3); padded entries are junk."""
    return _parent_and_reference(batch, X)[1]


def residuals(batch: Batch, state: State) -> np.ndarray:
    """Signed point-to-surface distances (n, m), m; padded entries are 0."""
    ref = state.reference
    X = state.X
    if isinstance(ref, Plane):
        # n . (A (R p + t) + a) - d, folded per pose: (R^T A^T n) . p + const
        An = np.einsum("nji,j->ni", batch.A_R, ref.normal)            # A^T n, (n,3)
        v = An @ X.R                                                  # R^T A^T n
        c = An @ X.t + batch.A_t @ ref.normal - ref.offset
        return (np.matmul(batch.p_s, v[:, :, None])[..., 0] + c[:, None]) * batch.mask
    d = points_in_reference_frame(batch, X) - ref.center
    if batch.axes is not None:
        return (d * batch.axes).sum(axis=-1) * batch.mask
    return (np.sqrt(np.einsum("nmi,nmi->nm", d, d)) - ref.radius) * batch.mask


def point_gradient_sensor(batch: Batch, state: State) -> np.ndarray:
    """``d r / d p_sensor`` of every point (n, m, 3): how a residual moves with the point the
    sensor reported."""
    X, ref = state.X, state.reference
    if isinstance(ref, Plane):
        g_parent = (ref.normal @ batch.A_R)[:, None, :]
        return np.broadcast_to(g_parent @ X.R, batch.p_s.shape)
    _, p = _parent_and_reference(batch, X)
    grad = _sphere_residual_and_gradient(batch, p, ref)[1]
    return np.matmul(grad, batch.A_R) @ X.R


def _sphere_residual_and_gradient(batch: Batch, p: np.ndarray, ref: Sphere):
    """(r (n,m), d r / d p_ref (n,m,3)): the distance from the surface, or for a fixed point's
    components (``batch.axes``) the offset along each axis."""
    diff = p - ref.center
    if batch.axes is not None:
        grad = np.broadcast_to(batch.axes, diff.shape)
        return (diff * grad).sum(axis=-1) * batch.mask, grad
    dist = np.sqrt(np.einsum("nmi,nmi->nm", diff, diff))
    return (dist - ref.radius) * batch.mask, diff / np.maximum(dist, 1e-12)[..., None]


def evaluate(problem: Problem, batch: Batch, state: State, with_noise_jacobian: bool = True,
             with_jacobian: bool = True, out: np.ndarray | None = None):
    """Residuals ``r (n,m)`` (0 where padded), Jacobian ``J (n,m,P)`` over the freed
    parameters and, optionally, ``G (n,m,6)``: the residuals' derivative by the robot's flange
    error ``delta``. ``J`` and ``G`` are junk at padded entries: weight them by the mask.
    ``out (n, m, 1+P+6)``: written as ``[r | J | G]``, the three returned as its views (only
    with both Jacobians asked for and every parameter freed)."""
    if out is not None and not (with_jacobian and with_noise_jacobian
                                and len(problem.free) == len(problem.all_names)):
        raise ValueError("evaluate(out=...) needs both Jacobians and every parameter freed")
    X, ref = state.X, state.reference
    q, p = _parent_and_reference(batch, X)                            # (n,m,3) each
    plane = isinstance(ref, Plane)
    if plane:
        r = (p @ ref.normal - ref.offset) * batch.mask
        grad = ref.normal[None, None, :]                              # d r / d p_ref
        g_parent = (ref.normal @ batch.A_R)[:, None, :]               # d r / d q, (n,1,3)
    else:
        r, grad = _sphere_residual_and_gradient(batch, p, ref)
        g_parent = np.matmul(grad, batch.A_R)
    J = None
    if with_jacobian:
        n, m = r.shape
        J_all = out[..., 1:1 + len(problem.all_names)] if out is not None else \
            np.empty((n, m, len(problem.all_names)))
        J_all[..., 0:3] = g_parent
        # d q / d dw = -R [p_s]x  =>  d r / d dw = p_s x (R^T g)
        _cross(J_all[..., 3:6], batch.p_s, g_parent @ X.R)
        if plane:
            b1, b2 = tangent_basis(ref.normal)
            J_all[..., 6] = p @ cross3(b1, ref.normal)
            J_all[..., 7] = p @ cross3(b2, ref.normal)
            J_all[..., 8] = -1.0
        else:
            J_all[..., 6:9] = -grad
            if problem.radius_free:
                J_all[..., 9] = -1.0
        free = problem.free
        J = J_all if len(free) == J_all.shape[-1] else J_all[..., free]
    if not with_noise_jacobian:
        return r, J, None
    n, m = r.shape
    G = out[..., -6:] if out is not None else np.empty((n, m, 6))
    if frames.sensor_is_tool(batch.mount):
        # p = T_bf exp(delta) q: d p = R_bf (v + w x q)  => dr/dv = g R_bf, dr/dw = q x (g R_bf)
        G[..., :3] = g_parent
        _cross(G[..., 3:], q, g_parent)
    else:
        # p = exp(-delta) T_fb X p_s: d p = -(v + w x p)  => dr/dv = -g, dr/dw = -(p x g)
        G[..., :3] = -grad
        _cross(G[..., 3:], p, grad, -1.0)
    if out is not None:
        out[..., 0] = r
        r = out[..., 0]
    return r, J, G
