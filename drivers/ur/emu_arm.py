"""The emulated UR controller's arm: joints moving at finite speed along movej/movel paths.

Units: rad, rad/s, m, m/s; time is simulated seconds (the emulator advances it by
``tick * speedup``). A move is a path ``q(s)``, ``s`` in [0, 1], timed by a trapezoidal
profile on the path length:

* movej: length = the largest joint travel (rad), speed/accel in rad/s, rad/s^2;
* movel: length = flange travel (m) + ``ROT_M_PER_RAD`` x rotation angle (rad), speed/accel in
  m/s, m/s^2; the path is a straight line with slerped orientation, solved by IK at waypoints
  a few mm apart (each seeded by the previous one) and joint-interpolated between them.

``stop(decel)`` decelerates from the current joint speeds at ``decel`` (rad/s^2) to rest;
``halt()`` stops at once (protective / emergency stop). ``stall_at`` (fault "a move that never
finishes") freezes the arm at that path fraction while the move stays active.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cellcal.geometry import Pose, so3_exp, so3_log
from cellcal.kinematics import UrArm

ROT_M_PER_RAD = 0.1
WAYPOINT_M = 0.005
MAX_WAYPOINTS = 80


def trapezoid(length: float, v: float, a: float) -> tuple[float, float, float]:
    """``(t_acc, t_total, v_peak)`` of a rest-to-rest trapezoidal profile."""
    if length <= 0.0:
        return 0.0, 0.0, 0.0
    v, a = max(v, 1e-9), max(a, 1e-9)
    if length <= v * v / a:
        t_acc = math.sqrt(length / a)
        return t_acc, 2.0 * t_acc, a * t_acc
    t_acc = v / a
    return t_acc, 2.0 * t_acc + (length - v * v / a) / v, v


def trapezoid_position(t: float, length: float, t_acc: float, t_total: float, v_peak: float,
                       a: float) -> float:
    """Distance travelled at time ``t`` along the profile (clamped to [0, length])."""
    if t <= 0.0:
        return 0.0
    if t >= t_total:
        return length
    if t < t_acc:
        return 0.5 * a * t * t
    if t > t_total - t_acc:
        r = t_total - t
        return length - 0.5 * a * r * r
    return 0.5 * a * t_acc * t_acc + v_peak * (t - t_acc)


@dataclass
class _Move:
    kind: str                   # "movej", "movel", "stop"
    waypoints: np.ndarray       # (K, 6) joints along the path, K >= 2
    length: float
    accel: float
    t_acc: float
    t_total: float
    v_peak: float
    t: float = 0.0

    def q_at(self, s: float) -> np.ndarray:
        k = len(self.waypoints) - 1
        x = min(max(s, 0.0), 1.0) * k
        i = min(int(x), k - 1)
        f = x - i
        return self.waypoints[i] * (1.0 - f) + self.waypoints[i + 1] * f

    @property
    def fraction(self) -> float:
        if self.length <= 0.0:
            return 1.0
        d = trapezoid_position(self.t, self.length, self.t_acc, self.t_total, self.v_peak,
                               self.accel)
        return d / self.length


class EmulatedArm:
    """Joint state of the emulated arm. ``EmulatedArm(UrArm("UR5e"), q_start)``."""

    def __init__(self, kin: UrArm, q_start) -> None:
        self.kin = kin
        self.q = np.asarray(q_start, dtype=float).reshape(6).copy()
        self.qd = np.zeros(6)
        self.q_target = self.q.copy()
        self._move: _Move | None = None
        self.stall_at: float | None = None
        self.stalled = False

    # queries ----------------------------------------------------------------------------------
    @property
    def moving(self) -> bool:
        """True while a move (or a stop ramp) is active, stalled moves included."""
        return self._move is not None

    @property
    def fraction(self) -> float:
        """Progress of the active move along its path (0..1); 1 when idle."""
        return 1.0 if self._move is None else self._move.fraction

    @property
    def move_kind(self) -> str | None:
        return None if self._move is None else self._move.kind

    def flange(self) -> Pose:
        return self.kin.fk(self.q)

    # commands ---------------------------------------------------------------------------------
    def start_movej(self, q_target, speed: float, accel: float) -> None:
        q_target = np.asarray(q_target, dtype=float).reshape(6)
        length = float(np.max(np.abs(q_target - self.q)))
        self._start("movej", np.stack([self.q.copy(), q_target]), length, speed, accel)

    def start_movel(self, T_base_flange: Pose, speed: float, accel: float) -> bool:
        """Plan a straight flange line; False (nothing started) if a waypoint has no IK."""
        T0 = self.flange()
        dp = T_base_flange.t - T0.t
        w = so3_log(T0.R.T @ T_base_flange.R)
        length = float(np.linalg.norm(dp) + ROT_M_PER_RAD * np.linalg.norm(w))
        n = int(min(max(math.ceil(length / WAYPOINT_M), 1), MAX_WAYPOINTS))
        qs = [self.q.copy()]
        for i in range(1, n + 1):
            s = i / n
            T = Pose(T0.R @ so3_exp(s * w), T0.t + s * dp)
            q = self.kin.ik_nearest(T, qs[-1])
            if q is None:
                return False
            qs.append(np.asarray(q, dtype=float))
        self._start("movel", np.stack(qs), length, speed, accel)
        return True

    def stop(self, decel: float) -> None:
        """Decelerate to rest at ``decel`` (rad/s^2 on the fastest joint); no-op at rest."""
        speed = float(np.max(np.abs(self.qd)))
        if self._move is None and speed == 0.0:
            return
        if speed < 1e-9 or decel <= 0:
            self.halt()
            return
        t_stop = speed / decel
        direction = self.qd / speed
        length = 0.5 * speed * t_stop
        end = self.q + direction * length
        mv = _Move("stop", np.stack([self.q.copy(), end]), length, decel, 0.0, t_stop, speed)
        self._move = mv
        self.q_target = end
        self.stalled = False

    def halt(self) -> None:
        self._move = None
        self.qd = np.zeros(6)
        self.q_target = self.q.copy()
        self.stalled = False

    def _start(self, kind: str, waypoints: np.ndarray, length: float, v: float, a: float) -> None:
        t_acc, t_total, v_peak = trapezoid(length, v, a)
        self._move = _Move(kind, waypoints, length, a, t_acc, t_total, v_peak)
        self.q_target = waypoints[-1].copy()
        self.stalled = False

    # time ---------------------------------------------------------------------------------------
    def step(self, dt: float) -> bool:
        """Advance ``dt`` simulated seconds; True when a move finished in this step."""
        mv = self._move
        if mv is None:
            return False
        if mv.kind == "stop":
            t = min(mv.t + dt, mv.t_total)
            # decelerating ramp: distance = v0 t - a t^2 / 2
            d = mv.v_peak * t - 0.5 * mv.accel * t * t
            s = d / mv.length if mv.length > 0 else 1.0
        else:
            t = mv.t + dt
            d = trapezoid_position(t, mv.length, mv.t_acc, mv.t_total, mv.v_peak, mv.accel)
            s = d / mv.length if mv.length > 0 else 1.0
            if self.stall_at is not None and s >= self.stall_at:
                s = self.stall_at
                self.stalled = True
        q_new = mv.q_at(s)
        self.qd = (q_new - self.q) / dt if dt > 0 else np.zeros(6)
        self.q = q_new
        mv.t = t
        if self.stalled:
            self.qd = np.zeros(6)
            return False
        if t >= mv.t_total:
            self.q = mv.waypoints[-1].copy()
            self.qd = np.zeros(6)
            self._move = None
            return True
        return False
