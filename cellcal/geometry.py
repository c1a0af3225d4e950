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

Numpy only (scipy.spatial costs a tenth of a second to import); the conversions are checked
against ``scipy.spatial.transform.Rotation`` in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["Pose", "skew", "so3_exp", "so3_log", "left_jacobian_so3", "quat_from_matrix",
           "matrix_from_quat", "euler_zyx_from_matrix", "matrix_from_euler_zyx"]


def skew(w: Sequence[float]) -> np.ndarray:
    """The 3x3 matrix with ``skew(w) @ v == cross(w, v)``."""
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def so3_exp(w: Sequence[float]) -> np.ndarray:
    """Rotation matrix of the rotation vector ``w`` (rad), Rodrigues' formula
    ``I + a W + b W^2`` written out (scalar arithmetic: it is called once per pose read)."""
    x, y, z = np.asarray(w, dtype=float).reshape(3).tolist()
    theta2 = x * x + y * y + z * z
    if theta2 < 1e-12:  # Taylor series, exact to double precision below 1e-6 rad
        a, b = 1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0
    else:
        theta = math.sqrt(theta2)
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta2
    bxy, bxz, byz = b * x * y, b * x * z, b * y * z
    return np.array([[1.0 - b * (y * y + z * z), bxy - a * z, bxz + a * y],
                     [bxy + a * z, 1.0 - b * (x * x + z * z), byz - a * x],
                     [bxz - a * y, byz + a * x, 1.0 - b * (x * x + y * y)]])


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` (``w >= 0``) of the rotation matrix ``R``.

    Shepperd's method (starts from the largest of the four squared components), accurate at
    every angle including half turns; a slightly non-orthonormal ``R`` gives the normalised
    quaternion of a nearby rotation.
    """
    R = np.asarray(R, dtype=float).reshape(3, 3)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    k = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        q = np.array([1.0 + tr, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    elif k == 1:
        q = np.array([R[2, 1] - R[1, 2], 1.0 + 2 * R[0, 0] - tr, R[0, 1] + R[1, 0],
                      R[0, 2] + R[2, 0]])
    elif k == 2:
        q = np.array([R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], 1.0 + 2 * R[1, 1] - tr,
                      R[1, 2] + R[2, 1]])
    else:
        q = np.array([R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1],
                      1.0 + 2 * R[2, 2] - tr])
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def matrix_from_quat(q_wxyz: Sequence[float]) -> np.ndarray:
    """Rotation matrix of the quaternion ``[w, x, y, z]`` (normalised first)."""
    q = np.asarray(q_wxyz, dtype=float).reshape(4)
    n = float(np.linalg.norm(q))
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError("a quaternion must be finite and non-zero")
    w, x, y, z = q / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, angle in [0, pi]) of the rotation matrix ``R``."""
    w, x, y, z = quat_from_matrix(R)
    s = np.sqrt(x * x + y * y + z * z)  # sin(angle / 2)
    scale = 2.0 / w if s < 1e-8 else 2.0 * np.arctan2(s, w) / s  # angle / sin(angle / 2)
    return scale * np.array([x, y, z])


def matrix_from_euler_zyx(abc_rad: Sequence[float]) -> np.ndarray:
    """``Rz(a) @ Ry(b) @ Rx(c)`` of ``[a, b, c]`` (rad): intrinsic Z-Y'-X''."""
    a, b, c = (float(v) for v in abc_rad)
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    return np.array([
        [ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
        [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
        [-sb, cb * sc, cb * cc]])


def euler_zyx_from_matrix(R: np.ndarray) -> np.ndarray:
    """``[a, b, c]`` (rad) with ``R = Rz(a) Ry(b) Rx(c)``, ``a, c`` in (-pi, pi], ``b`` in
    [-pi/2, pi/2]. At gimbal lock (``|b| = pi/2``) only ``a -+ c`` is defined: ``c`` is 0."""
    R = np.asarray(R, dtype=float).reshape(3, 3)
    cb = np.hypot(R[0, 0], R[1, 0])
    b = np.arctan2(-R[2, 0], cb)
    if cb < 1e-9:
        return np.array([np.arctan2(-R[0, 1], R[1, 1]), b, 0.0])
    return np.array([np.arctan2(R[1, 0], R[0, 0]), b, np.arctan2(R[2, 1], R[2, 2])])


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
        R = matrix_from_euler_zyx(np.radians(v[3:]))
        return Pose(R, v[:3] / 1000.0)

    @staticmethod
    def from_rpy(xyz_m: Sequence[float], rpy_rad: Sequence[float]) -> "Pose":
        """From a position (m) and ``[roll, pitch, yaw]`` (rad), ``Rz(yaw) Ry(pitch) Rx(roll)``."""
        roll, pitch, yaw = rpy_rad
        R = matrix_from_euler_zyx([yaw, pitch, roll])
        return Pose(R, xyz_m)

    @staticmethod
    def from_abb(xyz_mm: Sequence[float], quat_wxyz: Sequence[float]) -> "Pose":
        """From ABB ``trans`` (mm) and ``rot`` quaternion ``[w, x, y, z]``."""
        R = matrix_from_quat(quat_wxyz)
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
        abc = np.degrees(euler_zyx_from_matrix(self.R))
        return np.concatenate([self.t * 1000.0, abc])

    def as_rpy(self) -> np.ndarray:
        """``[roll, pitch, yaw]`` in rad, ``Rz(yaw) Ry(pitch) Rx(roll)``."""
        yaw, pitch, roll = euler_zyx_from_matrix(self.R)
        return np.array([roll, pitch, yaw])

    def as_abb(self) -> tuple[np.ndarray, np.ndarray]:
        """ABB ``(trans_mm, [w, x, y, z])`` with ``w >= 0``."""
        return self.t * 1000.0, quat_from_matrix(self.R)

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
