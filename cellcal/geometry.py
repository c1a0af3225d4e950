"""SE(3) poses and the conversions users meet.

Conventions
-----------
* ``Pose`` stores a rotation matrix ``R`` (3x3) and a translation ``t`` (3,), metres.
  ``T_a_b`` is the pose of frame b in frame a: a point p given in b is ``T_a_b @ p`` in a,
  and ``T_a_b @ T_b_c == T_a_c``.
* UR pose: ``[x, y, z, rx, ry, rz]``, metres and a rotation vector (axis times angle, rad).
  This is the wire and file format of every pose in cellcal.
* KUKA A/B/C: rotation ``Rz(A) @ Ry(B) @ Rx(C)`` (Z-Y'-X'' intrinsic), position in mm, angles in
  degrees, order ``[X, Y, Z, A, B, C]``.
* Roll-pitch-yaw: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``, radians, order ``[roll, pitch, yaw]``
  (the UR pendant's RPY view; the same matrix as KUKA's A=yaw, B=pitch, C=roll).
* ABB quaternion: ``[q1, q2, q3, q4] = [w, x, y, z]``, unit, with ``w >= 0``.
* Small-angle tangent ``xi = [v (3), w (3)]``: ``Pose.exp(xi)`` with the rotation part
  ``w`` in rad and the translation part ``v`` in m; right perturbation is ``T @ Pose.exp(xi)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["Pose", "skew", "so3_exp", "so3_log", "left_jacobian_so3"]


def skew(w: Sequence[float]) -> np.ndarray:
    """The 3x3 matrix with ``skew(w) @ v == cross(w, v)``."""
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def so3_exp(w: Sequence[float]) -> np.ndarray:
    """Rotation matrix of the rotation vector ``w`` (rad)."""
    return Rotation.from_rotvec(np.asarray(w, dtype=float)).as_matrix()


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, angle in [0, pi]) of the rotation matrix ``R``."""
    return Rotation.from_matrix(R).as_rotvec()


def left_jacobian_so3(w: Sequence[float]) -> np.ndarray:
    """Left Jacobian of SO(3) at the rotation vector ``w``."""
    w = np.asarray(w, dtype=float)
    theta = float(np.linalg.norm(w))
    W = skew(w)
    if theta < 1e-8:
        return np.eye(3) + 0.5 * W + W @ W / 6.0
    a = (1.0 - np.cos(theta)) / theta**2
    b = (theta - np.sin(theta)) / theta**3
    return np.eye(3) + a * W + b * (W @ W)


@dataclass(frozen=True)
class Pose:
    """A rigid transform ``T_a_b``: rotation ``R`` (3x3) and translation ``t`` (m)."""

    R: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        R = np.asarray(self.R, dtype=float).reshape(3, 3)
        t = np.asarray(self.t, dtype=float).reshape(3)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)

    # constructors ---------------------------------------------------------------------------
    @staticmethod
    def identity() -> "Pose":
        return Pose(np.eye(3), np.zeros(3))

    @staticmethod
    def from_ur(pose: Sequence[float]) -> "Pose":
        """From UR ``[x, y, z, rx, ry, rz]`` (m, rotation vector in rad)."""
        p = np.asarray(pose, dtype=float)
        if p.shape != (6,):
            raise ValueError(f"a UR pose has 6 numbers, got {p.size}")
        return Pose(so3_exp(p[3:]), p[:3])

    @staticmethod
    def from_matrix(T: np.ndarray) -> "Pose":
        """From a 4x4 homogeneous matrix (its rotation block is re-orthonormalised)."""
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4):
            raise ValueError(f"a homogeneous matrix is 4x4, got {T.shape}")
        U, _, Vt = np.linalg.svd(T[:3, :3])
        R = U @ Vt
        if np.linalg.det(R) < 0:
            raise ValueError("the rotation block is a reflection")
        return Pose(R, T[:3, 3])

    @staticmethod
    def from_kuka(xyzabc_mm_deg: Sequence[float]) -> "Pose":
        """From KUKA ``[X, Y, Z, A, B, C]``: mm and degrees, ``Rz(A) Ry(B) Rx(C)``."""
        v = np.asarray(xyzabc_mm_deg, dtype=float)
        R = Rotation.from_euler("ZYX", v[3:], degrees=True).as_matrix()
        return Pose(R, v[:3] / 1000.0)

    @staticmethod
    def from_rpy(xyz_m: Sequence[float], rpy_rad: Sequence[float]) -> "Pose":
        """From a position (m) and ``[roll, pitch, yaw]`` (rad), ``Rz(yaw) Ry(pitch) Rx(roll)``."""
        roll, pitch, yaw = rpy_rad
        R = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        return Pose(R, xyz_m)

    @staticmethod
    def from_abb(xyz_mm: Sequence[float], quat_wxyz: Sequence[float]) -> "Pose":
        """From ABB ``trans`` (mm) and ``rot`` quaternion ``[w, x, y, z]``."""
        w, x, y, z = quat_wxyz
        R = Rotation.from_quat([x, y, z, w]).as_matrix()
        return Pose(R, np.asarray(xyz_mm, dtype=float) / 1000.0)

    @staticmethod
    def exp(xi: Sequence[float]) -> "Pose":
        """Group exponential of ``xi = [v, w]`` (m, rad)."""
        xi = np.asarray(xi, dtype=float)
        v, w = xi[:3], xi[3:]
        return Pose(so3_exp(w), left_jacobian_so3(w) @ v)

    # conversions ----------------------------------------------------------------------------
    def as_ur(self) -> np.ndarray:
        """UR ``[x, y, z, rx, ry, rz]`` (m, rad)."""
        return np.concatenate([self.t, so3_log(self.R)])

    def as_matrix(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.t
        return T

    def as_kuka(self) -> np.ndarray:
        """KUKA ``[X, Y, Z, A, B, C]`` in mm and degrees."""
        abc = Rotation.from_matrix(self.R).as_euler("ZYX", degrees=True)
        return np.concatenate([self.t * 1000.0, abc])

    def as_rpy(self) -> np.ndarray:
        """``[roll, pitch, yaw]`` in rad, ``Rz(yaw) Ry(pitch) Rx(roll)``."""
        yaw, pitch, roll = Rotation.from_matrix(self.R).as_euler("ZYX")
        return np.array([roll, pitch, yaw])

    def as_abb(self) -> tuple[np.ndarray, np.ndarray]:
        """ABB ``(trans_mm, [w, x, y, z])`` with ``w >= 0``."""
        x, y, z, w = Rotation.from_matrix(self.R).as_quat()
        q = np.array([w, x, y, z])
        if q[0] < 0:
            q = -q
        return self.t * 1000.0, q

    def log(self) -> np.ndarray:
        """Group logarithm ``[v, w]`` (m, rad); inverse of ``Pose.exp``."""
        w = so3_log(self.R)
        v = np.linalg.solve(left_jacobian_so3(w), self.t)
        return np.concatenate([v, w])

    # group operations -----------------------------------------------------------------------
    def inverse(self) -> "Pose":
        return Pose(self.R.T, -self.R.T @ self.t)

    def __matmul__(self, other):
        """``T_a_b @ T_b_c -> T_a_c``; ``T_a_b @ p_b -> p_a`` for points (3,) or (N, 3)."""
        if isinstance(other, Pose):
            return Pose(self.R @ other.R, self.R @ other.t + self.t)
        p = np.asarray(other, dtype=float)
        if p.ndim == 1:
            return self.R @ p + self.t
        return p @ self.R.T + self.t

    def distance_to(self, other: "Pose") -> tuple[float, float]:
        """``(translation distance m, rotation angle rad)`` between two poses."""
        d = self.inverse() @ other
        return float(np.linalg.norm(other.t - self.t)), float(np.linalg.norm(so3_log(d.R)))

    def __repr__(self) -> str:
        x, y, z, rx, ry, rz = self.as_ur()
        return f"Pose(ur=[{x:.6g}, {y:.6g}, {z:.6g}, {rx:.6g}, {ry:.6g}, {rz:.6g}])"
