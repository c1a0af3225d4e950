"""The emulated UR controller's state: arm, registers, TCP, program, safety, faults, truth.

One ``Controller`` per emulator process; every network session and the ticker use it under
``Controller.lock``. ``tick(n)`` advances simulated time by ``n * tick_s * speedup`` seconds
(the arm one period at a time, armed faults checked after each), then runs one pass of the
control script; ``outputs()`` gives every RTDE output variable by name (this tick's values).

Faults (``arm_fault``): each fires once, when an active move reaches the path fraction ``at``
(default 0.5), or at once with ``at=None`` (or when no move is needed):

* ``drop``: every client connection is closed and the ports refuse connections for ``down_s``
  seconds (default 1); the arm keeps executing its move (a real controller does not stop when
  the link drops). With ``down_s=0`` ur_rtde 1.6.5's control interface reconnects at once and
  then again on every pass of its receive loop (it never resets its reconnect flag), which
  ends in a crash of the client: keep ``down_s`` above 0;
* ``protective_stop`` / ``emergency_stop``: the arm halts, the safety bits say so, the program
  pauses (protective) or stops (emergency);
* ``stall``: the next move freezes at ``at`` (0 with ``at=None``) while it stays active: a move
  that never finishes;
* ``data_stop``: RTDE data stops flowing on the connections open at that moment (they stay
  open) and port 30004 refuses new connections for ``down_s`` seconds (default 3, longer than
  ur_rtde's 2.5 s read deadline, so its own reconnect attempt fails cleanly); the dashboard
  keeps answering;
* ``program_stop``: the program stops (as if stopped on the pendant); the arm decelerates;
* ``not_remote``: the dashboard reports that the robot is not in remote control.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from cellcal.geometry import Pose
from cellcal.kinematics import UrArm

from .emu_arm import EmulatedArm
from .emu_script import ControlScript
from .rtde_wire import INPUT_TYPES, OUTPUT_TYPES

log = logging.getLogger(__name__)

FAULT_KINDS = ("drop", "protective_stop", "emergency_stop", "stall", "data_stop",
               "program_stop", "not_remote")
MOVE_FAULTS = ("drop", "protective_stop", "emergency_stop", "stall", "data_stop", "program_stop")

# runtime_state
STOPPING, STOPPED, PLAYING, PAUSING, PAUSED = 0, 1, 2, 3, 4
# safety_mode
SAFETY_MODES = {"normal": 1, "protective_stop": 3, "emergency_stop": 7}
# safety_status_bits: bit 0 normal, 2 protective stop, 6 robot e-stop, 7 e-stopped, 10 stopped
SAFETY_BITS = {"normal": 1 << 0, "protective_stop": (1 << 2) | (1 << 10),
               "emergency_stop": (1 << 6) | (1 << 7) | (1 << 10)}
DASHBOARD_SAFETY = {"normal": "NORMAL", "protective_stop": "PROTECTIVE_STOP",
                    "emergency_stop": "ROBOT_EMERGENCY_STOP"}
ROBOT_MODE_RUNNING, ROBOT_MODE_IDLE = 7, 5
DEFAULT_DOWN_S = {"drop": 1.0, "data_stop": 3.0}
_OUT_INT_KEYS = [f"output_int_register_{i}" for i in range(48)]
_OUT_DOUBLE_KEYS = [f"output_double_register_{i}" for i in range(48)]
PROGRAM_STOP_DECEL = 4.0  # rad/s^2


@dataclass
class ArmedFault:
    kind: str
    at: Optional[float] = 0.5
    down_s: Optional[float] = None


def _version_tuple(text: str) -> tuple[int, int, int, int]:
    parts = [int(p) for p in text.split(".")]
    parts += [0] * (4 - len(parts))
    return tuple(parts[:4])  # type: ignore[return-value]


class Controller:
    """``Controller(model="UR5e", version="5.11.1.108318", speedup=1.0)``; see the module doc."""

    def __init__(self, model: str = "UR5e", version: str = "5.11.1.108318",
                 serial: str = "20235500042", speedup: float = 1.0, q_start=None,
                 world=None) -> None:
        self.lock = threading.RLock()
        self.model = model
        self.version = _version_tuple(version)
        self.serial = serial
        self.speedup = float(speedup)
        self.rate_hz = 125.0 if self.version[0] <= 3 else 500.0
        self.tick_s = 1.0 / self.rate_hz
        self.kin = UrArm(model)
        q0 = [0.0, -1.3, 1.6, -1.87, -1.57, 0.0] if q_start is None else q_start
        self.arm = EmulatedArm(self.kin, q0)
        self.world = world
        self.tcp = Pose.identity()
        self.inputs: dict = {n: (0 if t != "VECTOR6D" else [0.0] * 6) for n, t in INPUT_TYPES.items()}
        self.out_int = [0] * 48
        self.out_double = [0.0] * 48
        self.runtime_state = STOPPED
        self.program_name = "<unnamed>"
        self.safety = "normal"
        self.remote = True
        self.script: ControlScript | None = None
        self.sim_time = 0.0
        self.faults: list[ArmedFault] = []
        self.events: list[str] = []
        self.on_drop: Callable[[float], None] = lambda down_s: None
        self.on_data_stop: Callable[[float], None] = lambda down_s: None
        self._base = {n: self._zero(t) for n, t in OUTPUT_TYPES.items()}
        self._base.update(joint_mode=[253] * 6, joint_temperatures=[30.0] * 6,
                          actual_main_voltage=48.0, actual_robot_voltage=48.0,
                          actual_robot_current=0.5, actual_joint_voltage=[48.0] * 6,
                          speed_scaling=1.0, target_speed_fraction=1.0,
                          actual_tool_accelerometer=[0.0, 0.0, 9.81])
        self._fk_cache: tuple[bytes, tuple] | None = None
        self._last_tcp_pose: np.ndarray | None = None
        self._last_dt = self.tick_s * self.speedup
        if world is not None:
            world.settle(self.arm.flange())

    @staticmethod
    def _zero(t: str):
        return {"VECTOR6D": [0.0] * 6, "VECTOR3D": [0.0] * 3, "VECTOR6INT32": [0] * 6,
                "VECTOR6UINT32": [0] * 6, "DOUBLE": 0.0}.get(t, 0)

    def _log(self, text: str) -> None:
        log.info(text)
        self.events.append(f"{self.sim_time:.3f} {text}")
        del self.events[:-50]

    # inputs and program ---------------------------------------------------------------------
    def write_inputs(self, values: dict) -> None:
        with self.lock:
            self.inputs.update(values)

    def load_program(self, name: str, text: str) -> None:
        """A program arrived on port 30003: replaces the running one and plays."""
        with self.lock:
            if self.safety != "normal":
                self._log(f"program '{name}' refused: {self.safety}")
                return
            if self.script is not None:
                self.script.terminate()
            self.program_name = name
            if name == "rtde_control":
                self.script = ControlScript(self)
            else:
                self.script = None
                self._log(f"program '{name}' is not the ur_rtde control script: not run")
                return
            self.runtime_state = PLAYING
            self._log(f"program '{name}' playing")

    def stop_program(self, why: str) -> None:
        with self.lock:
            if self.script is not None:
                self.script.terminate()
                self.script = None
            if self.runtime_state != STOPPED:
                self._log(f"program stopped ({why})")
            self.runtime_state = STOPPED
            self.arm.stall_at = None
            self.arm.stop(PROGRAM_STOP_DECEL)

    def program_error(self, text: str) -> None:
        self._log(f"runtime error: {text}")
        self.stop_program("runtime error")

    def tcp_pose_at(self, q) -> Pose:
        return self.kin.fk(q) @ self.tcp

    def start_move(self, kind: str, target, speed: float, accel: float) -> str | None:
        """movej (q), movej_pose / movel (a TCP pose ``Pose``); the reason if it cannot start."""
        arm = self.arm
        stall = next((f for f in self.faults if f.kind == "stall"), None)
        lower, upper = self.kin.joint_limits
        if kind == "movej":
            q = np.asarray(target, dtype=float)
            if np.any(q < lower) or np.any(q > upper) or not np.all(np.isfinite(q)):
                return "movej: target outside the joint limits"
            arm.start_movej(q, speed, accel)
        else:
            T_base_flange = target @ self.tcp.inverse()
            if kind == "movej_pose":
                q = self.kin.ik_nearest(T_base_flange, arm.q)
                if q is None:
                    return "movej: no inverse kinematics solution for the target"
                arm.start_movej(q, speed, accel)
            elif not arm.start_movel(T_base_flange, speed, accel):
                return "movel: no inverse kinematics solution along the line"
        if stall is not None:
            self.faults.remove(stall)
            arm.stall_at = stall.at if stall.at is not None else 0.0
            self._log(f"fault stall armed at {arm.stall_at:.2f} of this move")
        else:
            arm.stall_at = None
        return None

    # faults -----------------------------------------------------------------------------------
    def arm_fault(self, kind: str, at: Optional[float] = 0.5,
                  down_s: Optional[float] = None) -> None:
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault '{kind}' (known: {', '.join(FAULT_KINDS)})")
        with self.lock:
            if kind == "not_remote":
                self.remote = False
                self._log("fault not_remote: robot in local control")
                return
            if at is None and kind != "stall":
                self.fire_fault(kind, down_s)
                return
            self.faults.append(ArmedFault(kind, at, down_s))
            self._log(f"fault {kind} armed at {at}")

    def clear_faults(self) -> None:
        """Disarm faults, release stops, back to remote control (the program stays stopped)."""
        with self.lock:
            self.faults.clear()
            self.remote = True
            self.safety = "normal"
            self.arm.stall_at = None
            self._log("faults cleared")

    def unlock_protective_stop(self) -> bool:
        with self.lock:
            if self.safety != "protective_stop":
                return False
            self.safety = "normal"
            self._log("protective stop released")
            return True

    def fire_fault(self, kind: str, down_s: Optional[float] = None) -> None:
        if down_s is None:
            down_s = DEFAULT_DOWN_S.get(kind, 0.0)
        with self.lock:
            self._log(f"fault {kind} fired at fraction {self.arm.fraction:.2f}")
            if kind in ("protective_stop", "emergency_stop"):
                self.arm.halt()
                self.safety = kind
                if self.script is not None:
                    self.script.kill_async_move()
                if kind == "emergency_stop":
                    self.stop_program("emergency stop")
                    self.arm.halt()
                else:
                    self.runtime_state = PAUSED
                    if self.script is not None:
                        self.script.running = False
            elif kind == "program_stop":
                self.stop_program("stopped on the pendant")
            elif kind == "drop":
                self.on_drop(down_s)
            elif kind == "data_stop":
                self.on_data_stop(down_s)

    # time ---------------------------------------------------------------------------------------
    def tick(self, n_ticks: int = 1) -> None:
        """Advance ``n_ticks`` controller periods of simulated time (``tick_s * speedup``),
        moving the arm one period at a time so that late ticks do not jump over a fault."""
        with self.lock:
            dt = self.tick_s * self.speedup
            self._last_dt = dt * n_ticks
            arm = self.arm
            for i in range(n_ticks):
                self.sim_time += dt
                kind = arm.move_kind
                if kind is None:                       # at rest: the other periods at once
                    self.sim_time += dt * (n_ticks - 1 - i)
                    break
                if arm.step(dt):
                    if self.script is not None:
                        self.script.move_finished()
                    if self.world is not None:
                        self.world.settle(arm.flange())
                if arm.moving and kind in ("movej", "movel") and self.faults:
                    frac = arm.fraction
                    for f in list(self.faults):
                        if f.kind != "stall" and f.at is not None and frac >= f.at:
                            self.faults.remove(f)
                            self.fire_fault(f.kind, f.down_s)
            if self.script is not None and self.runtime_state == PLAYING:
                self.script.step()

    # outputs ------------------------------------------------------------------------------------
    def _poses(self) -> tuple[np.ndarray, list]:
        """``(actual TCP pose, TCP offset)`` as UR poses, recomputed only when q or TCP change
        (the rotation-vector conversion is the costly part of a tick)."""
        key = self.arm.q.tobytes() + self.tcp.R.tobytes() + self.tcp.t.tobytes()
        if self._fk_cache is None or self._fk_cache[0] != key:
            tcp_pose = (self.arm.flange() @ self.tcp).as_ur()
            self._fk_cache = (key, (tcp_pose, self.tcp.as_ur().tolist()))
        return self._fk_cache[1]

    def outputs(self) -> dict:
        """Every RTDE output variable by name, for this tick."""
        with self.lock:
            arm = self.arm
            tcp_pose, tcp_offset = self._poses()
            if arm.moving and self._last_tcp_pose is not None:
                tcp_speed = ((tcp_pose - self._last_tcp_pose) / self._last_dt).tolist()
            else:
                tcp_speed = [0.0] * 6
            self._last_tcp_pose = tcp_pose
            q, qd = arm.q.tolist(), arm.qd.tolist()
            running = self.runtime_state == PLAYING
            out = dict(self._base)
            out.update(
                timestamp=self.sim_time, target_q=q, actual_q=q, target_qd=qd, actual_qd=qd,
                actual_TCP_pose=tcp_pose.tolist(), target_TCP_pose=tcp_pose.tolist(),
                actual_TCP_speed=tcp_speed, target_TCP_speed=tcp_speed,
                robot_mode=ROBOT_MODE_RUNNING if self.safety != "emergency_stop" else ROBOT_MODE_IDLE,
                safety_mode=SAFETY_MODES[self.safety],
                safety_status_bits=SAFETY_BITS[self.safety],
                runtime_state=self.runtime_state,
                robot_status_bits=1 | (2 if running else 0),
                tcp_offset=tcp_offset,
                actual_execution_time=0.1,
            )
            out.update(zip(_OUT_INT_KEYS, self.out_int))
            out.update(zip(_OUT_DOUBLE_KEYS, self.out_double))
            return out

    def truth(self) -> dict:
        """What the emulator knows for sure: joints, reported and true flange pose, TCP, state.

        ``flange_true`` is the world's settled truth (repeatability) when a ``world`` was given
        and the arm is at rest, else the reported pose."""
        with self.lock:
            T_reported = self.arm.flange()
            T_true = T_reported
            if (self.world is not None and self.world.T_base_flange_true is not None
                    and not self.arm.moving):
                T_true = self.world.T_base_flange_true
            return {
                "q": self.arm.q.tolist(),
                "flange_reported": T_reported.as_ur().tolist(),
                "flange_true": T_true.as_ur().tolist(),
                "q_target": self.arm.q_target.tolist(),
                "tcp": self.tcp.as_ur().tolist(),
                "moving": self.arm.moving,
                "stalled": self.arm.stalled,
                "safety": self.safety,
                "runtime_state": self.runtime_state,
                "program": self.program_name,
                "remote": self.remote,
                "armed_faults": [f.kind for f in self.faults],
                "sim_time": self.sim_time,
                "events": list(self.events[-10:]),
            }
