"""Check the paths a run will take, not only its end poses.

A run moves from wherever the arm is to home, then from pose to pose (a joint move when the
pose has joints, else a linear move of the flange, as the engine does). Each path is sampled
(``samples`` points, joints interpolated for a joint move, FK from ``cellcal.kinematics``;
position interpolated and orientation slerped for a linear one) and checked:

* the flange and the sensor body (a sphere of ``sensor_radius_m`` around the sensor origin)
  inside the cell's workspace box;
* the sensor body clear of the reference object by ``reference_clearance_m`` (``mount: cell``:
  the reference rides on the flange and the fixed sensor must stay clear of it);
* the sensor's speed within ``sensor_speed_m_s`` at the commanded speed (peak of the cruise
  phase: joint speed for a joint move, tool speed for a linear one).

A first move to home that breaks a rule is reported as such: the operator jogs near home first.

``check_run(...)`` returns one line per problem (empty: all paths are fine). Units: m, rad,
m/s, rad/s; ``T_base_flange`` as ``Pose``; ``T_flange_sensor`` (``mount: flange``) or
``T_base_sensor`` (``mount: cell``) as ``X``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from cellcal.geometry import Pose, so3_exp, so3_log


@dataclass(frozen=True)
class PathRules:
    """``workspace_min`` / ``workspace_max``: the flange box (base frame, m)."""

    workspace_min: np.ndarray
    workspace_max: np.ndarray
    reference_clearance_m: float
    sensor_radius_m: float
    sensor_speed_m_s: float
    speed_m_s: float
    joint_speed_rad_s: float

    @staticmethod
    def from_limits(limits) -> "PathRules":
        """From a cell's ``LimitsConfig``."""
        sensor_speed = getattr(limits, "sensor_speed_m_s", None) or limits.speed_m_s
        return PathRules(np.asarray(limits.workspace.min, float),
                         np.asarray(limits.workspace.max, float),
                         float(getattr(limits, "reference_clearance_m", 0.0)),
                         float(getattr(limits, "sensor_radius_m", 0.0)),
                         float(sensor_speed), float(limits.speed_m_s),
                         float(limits.joint_speed_rad_s))


@dataclass(frozen=True)
class Waypoint:
    """A pose of the run: ``q`` (rad) when known (then a joint move leads to it)."""

    name: str
    T_base_flange: Pose
    q: Optional[np.ndarray] = None


def _samples_joint(kin, q0, q1, n: int) -> tuple[np.ndarray, float]:
    """Flange poses (n, 4, 4) along a joint move and its path parameter rate at cruise (1/s)."""
    s = np.linspace(0.0, 1.0, n)
    Q = q0[None, :] + s[:, None] * (q1 - q0)[None, :]
    travel = float(np.max(np.abs(q1 - q0)))
    return kin.fk_batch(Q), 0.0 if travel == 0 else 1.0 / travel


def _samples_linear(T0: Pose, T1: Pose, n: int) -> tuple[np.ndarray, float]:
    w = so3_log(T0.R.T @ T1.R)
    out = np.empty((n, 4, 4))
    out[:, 3] = [0, 0, 0, 1]
    for i, s in enumerate(np.linspace(0.0, 1.0, n)):
        out[i, :3, :3] = T0.R @ so3_exp(s * w)
        out[i, :3, 3] = T0.t + s * (T1.t - T0.t)
    length = float(np.linalg.norm(T1.t - T0.t))
    return out, 0.0 if length == 0 else 1.0 / length


def _check_path(F: np.ndarray, rate_per_speed: float, speed: float, X: Pose, mount: str,
                reference, rules: PathRules) -> list[str]:
    """Problems along one sampled path ``F`` (n, 4, 4)."""
    problems = []
    flange = F[:, :3, 3]
    lo, hi = rules.workspace_min, rules.workspace_max
    if np.any(flange < lo) or np.any(flange > hi):
        bad = flange[np.argmax(np.any((flange < lo) | (flange > hi), axis=1))]
        problems.append(f"the flange leaves the workspace box (at {np.round(bad * 1e3, 1).tolist()}"
                        " mm)")
    r = rules.sensor_radius_m
    if mount == "flange":
        sensor = F[:, :3, :3] @ X.t + flange
        if np.any(sensor - r < lo) or np.any(sensor + r > hi):
            problems.append("the sensor body leaves the workspace box")
        d = reference.distance(sensor) - r
    else:
        d = np.array([reference.transformed(Pose(Fk[:3, :3], Fk[:3, 3])).distance(X.t[None, :])[0]
                      for Fk in F]) - r
    if reference is not None and np.min(d) < rules.reference_clearance_m:
        problems.append(f"the sensor comes to {np.min(d) * 1e3:.1f} mm of the reference "
                        f"(the cell asks {rules.reference_clearance_m * 1e3:.0f} mm)")
    if mount == "flange" and len(F) > 1 and rate_per_speed > 0:
        ds = 1.0 / (len(F) - 1)
        v_sensor = np.linalg.norm(np.diff(sensor, axis=0), axis=1) / ds * rate_per_speed * speed
        if np.max(v_sensor) > rules.sensor_speed_m_s * (1 + 1e-6):
            problems.append(f"the sensor moves at up to {np.max(v_sensor) * 1e3:.0f} mm/s "
                            f"(the cell allows {rules.sensor_speed_m_s * 1e3:.0f} mm/s)")
    return problems


def check_run(kin, q_now, waypoints: Sequence[Waypoint], X: Pose, mount: str, reference,
              rules: PathRules, samples: int = 60,
              joint_speeds: Optional[Sequence[Optional[float]]] = None) -> list[str]:
    """Every path of the run from joints ``q_now`` through ``waypoints`` (home first), checked as
    the module says; one line per problem naming the move. ``joint_speeds[k]``: the joint speed
    cap (rad/s) of the move to waypoint k, ``None`` for the cell's joint speed."""
    problems = []
    q_prev = np.asarray(q_now, dtype=float).reshape(6)
    T_prev = kin.fk(q_prev)
    for k, wp in enumerate(waypoints):
        if wp.q is not None:
            q1 = np.asarray(wp.q, dtype=float).reshape(6)
            F, rate = _samples_joint(kin, q_prev, q1, samples)
            cap = joint_speeds[k] if joint_speeds is not None else None
            speed = rules.joint_speed_rad_s if cap is None else min(cap, rules.joint_speed_rad_s)
        else:
            q1 = None
            F, rate = _samples_linear(T_prev, wp.T_base_flange, samples)
            speed = rules.speed_m_s
        found = _check_path(F, rate, speed, X, mount, reference, rules)
        end = wp.T_base_flange.t
        if found and k == 0 and (np.any(end < rules.workspace_min)
                                 or np.any(end > rules.workspace_max)):
            problems.append(f"{wp.name} itself is outside the workspace box (the flange at "
                            f"{np.round(end * 1e3, 1).tolist()} mm; limits.workspace): widen "
                            f"limits.workspace or choose another {wp.name}")
        elif found and k == 0:
            problems.append(f"the first move, to {wp.name} from where the arm is now: "
                            + "; ".join(found) + ": jog the arm near home first")
        elif found:
            problems.append(f"the move to {wp.name}: " + "; ".join(found))
        T_prev = wp.T_base_flange
        if q1 is None:
            q1 = kin.ik_nearest(T_prev, q_prev)
        q_prev = q_prev if q1 is None else q1
    return problems


def ask_controller(robot, waypoints: Sequence[Waypoint]) -> list[str]:
    """Where the controller can check for itself (ur_rtde ``isJointsWithinSafetyLimits`` /
    ``isPoseWithinSafetyLimits`` on an open control link), the poses it refuses; an empty list
    when it accepts all, or when the robot cannot be asked (no control link, not a UR)."""
    ask = getattr(robot, "within_safety_limits", None)
    if not callable(ask):
        return []
    problems = []
    for wp in waypoints:
        ok = ask(wp.q, wp.T_base_flange)
        if ok is False:
            problems.append(f"the controller's safety limits refuse {wp.name}")
    return problems


def joint_speed_caps(kin, q_now, waypoints: Sequence[Waypoint], X: Pose, mount: str,
                     rules: PathRules, samples: int = 60) -> list[Optional[float]]:
    """Per waypoint, the joint speed (rad/s) that keeps the sensor within
    ``rules.sensor_speed_m_s`` on the joint move to it (``None``: no cap needed, a linear move,
    or ``mount: cell`` where the sensor does not ride on the arm)."""
    caps: list[Optional[float]] = []
    q_prev = np.asarray(q_now, dtype=float).reshape(6)
    for wp in waypoints:
        cap = None
        if wp.q is not None:
            q1 = np.asarray(wp.q, dtype=float).reshape(6)
            if mount == "flange":
                v = joint_speed_for_sensor_limit(kin, q_prev, q1, X, rules.sensor_speed_m_s,
                                                 samples)
                cap = v if v < rules.joint_speed_rad_s else None
            q_prev = q1
        else:
            q1 = kin.ik_nearest(wp.T_base_flange, q_prev)
            q_prev = q_prev if q1 is None else q1
        caps.append(cap)
    return caps


def check_cell_run(cell, q_now, waypoints: Sequence[Waypoint], samples: int = 60
                   ) -> tuple[list[str], list[Optional[float]]]:
    """``check_run`` with everything taken from a cell config (its robot model, the tool frame
    and reference to start from, the limits), the joint moves slowed so the sensor keeps the
    cell's speed limit. Returns the problems and the joint speed caps per waypoint."""
    from cellcal.cell import start_reference, start_tool_pose  # noqa: PLC0415
    from cellcal.kinematics import UrArm  # noqa: PLC0415

    kin, X = UrArm(cell.robot.model), start_tool_pose(cell)
    rules = PathRules.from_limits(cell.limits)
    caps = joint_speed_caps(kin, q_now, waypoints, X, cell.mount, rules, samples)
    problems = check_run(kin, q_now, waypoints, X, cell.mount, start_reference(cell), rules,
                         samples, joint_speeds=caps)
    return problems, caps


def joint_speed_for_sensor_limit(kin, q0, q1, X: Pose, sensor_speed_m_s: float,
                                 samples: int = 60) -> float:
    """The largest joint speed (rad/s, on the joint that travels most) at which a joint move
    from ``q0`` to ``q1`` keeps the sensor origin (``X`` = ``T_flange_sensor``) within
    ``sensor_speed_m_s``; ``inf`` for a move that does not move the sensor."""
    q0, q1 = np.asarray(q0, float).reshape(6), np.asarray(q1, float).reshape(6)
    F, rate = _samples_joint(kin, q0, q1, samples)
    sensor = F[:, :3, :3] @ X.t + F[:, :3, 3]
    dp_ds = np.linalg.norm(np.diff(sensor, axis=0), axis=1) * (samples - 1)
    peak = float(np.max(dp_ds)) * rate          # sensor m/s per rad/s of joint speed
    return float("inf") if peak == 0 else sensor_speed_m_s / peak
