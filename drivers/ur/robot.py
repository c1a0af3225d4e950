"""A Universal Robots arm over ur_rtde: ``UrRobot`` implements ``cellcal.protocols.Robot``.

* State from ``RTDEReceiveInterface`` (500 Hz on e-Series, 125 Hz on CB3), motion and the TCP
  from ``RTDEControlInterface`` (its uploaded control script), program and safety state, model,
  serial and version from the dashboard server (port 29999).
* ``T_base_flange`` does not depend on the active TCP: the driver reads the active TCP offset
  (``getTCPOffset``) at connect and after each ``set_tcp``, and takes it out of
  ``actual_TCP_pose``: ``T_base_flange = T_base_tcp @ inverse(T_flange_tcp)``.
* Moves are asynchronous on the controller and watched here: every few ms the driver checks the
  link (ur_rtde returns stale data or ``[]`` instead of raising), the safety bits and the
  program, and the move's wall-clock deadline; it returns once the arm has settled (largest
  joint speed below ``settle_speed_rad_s`` for ``settle_packets`` consecutive RTDE packets,
  async operation finished, target reached). Any error or Ctrl-C while moving stops the robot
  (stopL/stopJ, then the script, then the dashboard ``stop``) before the error propagates.
* Speeds and accelerations are capped by the cell's limits; targets outside the workspace box
  are refused.
* ``set_tcp`` sets the active TCP of the running program only (ur_rtde ``setTcp``); it is not
  saved in the installation: see ``cellcal.drivers.ur.pendant`` for the values to enter.
* Links, their failures and the one reconnect: ``cellcal.drivers.ur.ur_links``.

Units: m, rad, m/s, rad/s; poses are ``Pose``, UR ``[x, y, z, rx, ry, rz]`` on the wire.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from cellcal.errors import ConnectionLost, DeviceError, DeviceTimeout, RobotFault
from cellcal.geometry import Pose
from cellcal.protocols import RobotState

from . import ur_status as st
from .pendant import write_back_text
from .ur_links import UrLinks

log = logging.getLogger(__name__)

__all__ = ["UrRobot"]

STOPL_DECEL_M_S2 = 2.0
STOPJ_DECEL_RAD_S2 = 4.0
# ur_rtde 1.6.5 refuses values outside these (rtde_control_interface.h)
UR_TOOL_SPEED_MAX, UR_TOOL_ACCEL_MAX = 3.0, 150.0
UR_JOINT_SPEED_MAX, UR_JOINT_ACCEL_MAX = 3.14, 40.0


def _trapezoid_s(length: float, v: float, a: float) -> float:
    if length <= 0:
        return 0.0
    if length <= v * v / a:
        return 2.0 * (length / a) ** 0.5
    return 2.0 * v / a + (length - v * v / a) / v


class UrRobot(UrLinks):
    """``UrRobot(host, limits=cell.limits, settle_packets=5)``; ``connect()`` before use.

    ``stale_s``: wall seconds without a new RTDE packet that count as a lost link.
    ``move_margin_s``: a move's deadline is its duration at the commanded speed times 1.5 plus
    this many seconds. ``stop_retry_s``: how long a stop through the dashboard is retried
    when the link is gone. ``reached_m`` / ``reached_rad``: how close a settled move must be.
    """

    def __init__(self, host: str, limits=None, settle_packets: int = 5,
                 settle_speed_rad_s: float = 1e-3, stale_s: float = 0.5,
                 move_margin_s: float = 2.0, reached_m: float = 1e-3, reached_rad: float = 5e-3,
                 poll_s: float = 0.002, stop_retry_s: float = 1.0) -> None:
        super().__init__(host, stale_s=stale_s, stop_retry_s=stop_retry_s)
        self.limits = limits
        self.settle_packets = int(settle_packets)
        self.settle_speed_rad_s = float(settle_speed_rad_s)
        self.move_margin_s = float(move_margin_s)
        self.reached_m, self.reached_rad = float(reached_m), float(reached_rad)
        self.poll_s = float(poll_s)
        self._last_move = "l"

    # state ----------------------------------------------------------------------------------
    def _state(self) -> RobotState:
        """One packet's q, qd, TCP pose and safety bits: ur_rtde reads each under its own lock,
        so a read that straddles two packets (the timestamp changed) is taken again."""
        rcv = self._rcv
        ts = self._fresh()
        for _ in range(5):
            q, qd, tcp = rcv.getActualQ(), rcv.getActualQd(), rcv.getActualTCPPose()
            bits = rcv.getSafetyStatusBits()
            ts_after = rcv.getTimestamp()
            if ts_after == ts:
                break
            ts = ts_after
        if len(q) != 6 or len(tcp) != 6:
            raise ConnectionLost(self.name, f"RTDE link to {self.host}:30004 gives no data")
        T_base_flange = Pose.from_ur(tcp) @ self.T_flange_tcp.inverse()
        return RobotState(T_base_flange=T_base_flange, q=np.array(q), T_flange_tcp=self.T_flange_tcp,
                          speed=float(np.max(np.abs(qd))) if len(qd) == 6 else 0.0,
                          safety=st.safety_word(bits))

    def read_state(self) -> RobotState:
        """A snapshot; if the link was lost while idle, one reconnect is tried first."""
        try:
            return self._state()
        except ConnectionLost as first:
            log.warning("%s; reconnecting once", first)
            if not self._reconnect():
                raise
            return self._state()

    def _ready_to_move(self) -> None:
        """Checks before a move; a link lost while idle gets one reconnect (safe: nothing
        moves)."""
        try:
            self._check_can_move()
        except ConnectionLost as e:
            log.warning("%s; reconnecting once (the robot is idle)", e)
            if not self._reconnect():
                raise
            self._check_can_move()

    def _check_can_move(self) -> None:
        state = self._state()
        if self._ctl is None or not self._ctl.isConnected():
            raise ConnectionLost(self.name, f"RTDE control link to {self.host}:30004 lost")
        if state.safety in st.SAFETY_ADVICE:
            raise RobotFault(self.name, st.SAFETY_ADVICE[state.safety])
        runtime = self._rcv.getRuntimeState()
        if runtime != st.RUNTIME_PLAYING:
            raise RobotFault(self.name, "the ur_rtde control program is not running (runtime "
                                        f"state '{st.RUNTIME_WORDS.get(runtime, runtime)}'): it "
                                        "was stopped on the pendant or by another client; "
                                        "reconnect to upload it again")
        if self._dash is not None:
            self._check_dashboard(need_remote=self._has_remote)

    # motion ---------------------------------------------------------------------------------
    def _cap(self, v: float, a: float, joint: bool) -> tuple[float, float]:
        """Speed and acceleration capped by the cell limits (or ur_rtde's own ranges)."""
        if not (v > 0 and a > 0 and np.isfinite(v) and np.isfinite(a)):
            raise DeviceError(self.name, f"speed {v} and acceleration {a} must be > 0")
        if self.limits is None:
            vmax, amax = (UR_JOINT_SPEED_MAX, UR_JOINT_ACCEL_MAX) if joint else \
                (UR_TOOL_SPEED_MAX, UR_TOOL_ACCEL_MAX)
        else:
            vmax = self.limits.joint_speed_rad_s if joint else self.limits.speed_m_s
            amax = self.limits.joint_accel_rad_s2 if joint else self.limits.accel_m_s2
        if v > vmax or a > amax:
            log.info("%s: speed/accel %.3g/%.3g capped to the cell limits %.3g/%.3g",
                     self.name, v, a, min(v, vmax), min(a, amax))
        return min(v, vmax), min(a, amax)

    def _check_workspace(self, T_base_flange: Pose) -> None:
        box = getattr(self.limits, "workspace", None)
        if box is None:
            return
        p = T_base_flange.t
        if np.any(p < np.array(box.min)) or np.any(p > np.array(box.max)):
            mm = np.round(p * 1000.0, 1).tolist()
            raise DeviceError(self.name, f"target flange position {mm} mm is outside the "
                                         "workspace box of the cell limits")

    def move_l(self, T_base_flange: Pose, speed_m_s: float, accel_m_s2: float) -> RobotState:
        """Linear move of the flange to ``T_base_flange`` (m); returns the settled state."""
        v, a = self._cap(speed_m_s, accel_m_s2, joint=False)
        self._check_workspace(T_base_flange)
        self._ready_to_move()
        start = self._state().T_base_flange
        dist, ang = start.distance_to(T_base_flange)
        duration = _trapezoid_s(dist + 0.1 * ang, v, a)
        target_tcp = (T_base_flange @ self.T_flange_tcp).as_ur().tolist()
        self._last_move = "l"

        def reached(s: RobotState) -> bool:
            d, r = s.T_base_flange.distance_to(T_base_flange)
            return d <= self.reached_m and r <= self.reached_rad
        return self._run_move("move_l", lambda: self._ctl.moveL(target_tcp, v, a, True),
                              duration, reached)

    def move_j(self, q, speed_rad_s: float, accel_rad_s2: float) -> RobotState:
        """Joint move to ``q`` (rad); returns the settled state."""
        q = np.asarray(q, dtype=float).reshape(6)
        if not np.all(np.isfinite(q)):
            raise DeviceError(self.name, f"joint target {q.tolist()} is not finite")
        v, a = self._cap(speed_rad_s, accel_rad_s2, joint=True)
        self._ready_to_move()
        duration = _trapezoid_s(float(np.max(np.abs(q - self._state().q))), v, a)
        self._last_move = "j"

        def reached(s: RobotState) -> bool:
            return float(np.max(np.abs(s.q - q))) <= self.reached_rad
        return self._run_move("move_j", lambda: self._ctl.moveJ(q.tolist(), v, a, True),
                              duration, reached)

    def _run_move(self, what: str, send, duration_s: float, reached) -> RobotState:
        deadline_s = 1.5 * duration_s + self.move_margin_s
        settled = False
        try:
            if not send():
                raise self._why_refused(what)
            state = self._wait_settled(what, deadline_s, reached)
            settled = True
            return state
        except ConnectionLost as e:
            raise self._lost_during_move(what, e) from None
        finally:
            if not settled:
                self.stop()

    def _why_refused(self, what: str) -> Exception:
        """ur_rtde returned False: say why (link, safety, program)."""
        time.sleep(0.02)                  # our RTDE link sees the same state a packet later
        try:
            state = self._state()
        except ConnectionLost as e:
            return e
        if state.safety in st.SAFETY_ADVICE:
            return RobotFault(self.name, f"{what} refused: {st.SAFETY_ADVICE[state.safety]}")
        if self._rcv.getRuntimeState() != st.RUNTIME_PLAYING:
            return RobotFault(self.name, f"{what} was refused and stopped the control program: "
                                         "the target is out of reach or outside the joint "
                                         "limits (the pendant's log says which); reconnect to "
                                         "upload the program again")
        return RobotFault(self.name, f"{what} refused by the controller")

    def _wait_settled(self, what: str, deadline_s: float, reached) -> RobotState:
        t0 = time.monotonic()
        quiet, last_ts = 0, None
        while True:
            time.sleep(self.poll_s)
            ts = self._fresh()
            state = self._state()
            if state.safety in st.SAFETY_ADVICE:
                raise RobotFault(self.name, f"{what} interrupted: {st.SAFETY_ADVICE[state.safety]}")
            runtime = self._rcv.getRuntimeState()
            if runtime != st.RUNTIME_PLAYING:
                # a safety stop pauses the program too: the runtime state may come from a
                # newer packet than the safety bits just read, so read those again first
                state = self._state()
                if state.safety in st.SAFETY_ADVICE:
                    raise RobotFault(self.name,
                                     f"{what} interrupted: {st.SAFETY_ADVICE[state.safety]}")
                raise RobotFault(self.name, f"{what} interrupted: the control program stopped "
                                            f"(runtime state '{st.RUNTIME_WORDS.get(runtime, runtime)}')")
            if ts != last_ts:
                last_ts = ts
                busy = self._ctl.getAsyncOperationProgress() >= 0
                quiet = quiet + 1 if (state.speed < self.settle_speed_rad_s and not busy) else 0
                if quiet >= self.settle_packets and reached(state):
                    return state
            elapsed = time.monotonic() - t0
            if elapsed > deadline_s:
                if quiet >= self.settle_packets:
                    raise RobotFault(self.name, f"{what} stopped short of its target")
                raise DeviceTimeout(self.name, deadline_s, f"{what} did not finish")

    def _lost_during_move(self, what: str, err: ConnectionLost) -> ConnectionLost:
        """The link dropped mid-move: stop through the dashboard (its own socket, reconnected
        once if needed), set the RTDE links aside, report. ``read_state`` reconnects later."""
        stopped = self._dashboard_stop()
        self._retire_links()
        why = str(err).split(": ", 1)[-1]
        if stopped:
            return ConnectionLost(self.name, f"{what}: {why}; the robot was stopped through the "
                                             "dashboard")
        return ConnectionLost(self.name, f"{what}: {why}; the dashboard does not answer either: "
                                         "the robot may still be moving, check it")

    def stop(self) -> None:
        """Stop now: stopL/stopJ, else stop the script, else dashboard ``stop``. Never raises."""
        stale = True
        try:
            self._fresh()
            stale = False
        except Exception:
            pass
        if not stale and self._ctl is not None and self._ctl.isConnected():
            try:
                if self._last_move == "j":
                    ok = self._ctl.stopJ(STOPJ_DECEL_RAD_S2, False)
                else:
                    ok = self._ctl.stopL(STOPL_DECEL_M_S2, False)
                if ok is not False:
                    return
            except Exception as e:
                log.warning("%s: stopL/stopJ failed: %s", self.name, e)
            try:
                self._ctl.stopScript()
                return
            except Exception as e:
                log.warning("%s: stopScript failed: %s", self.name, e)
        if self._dashboard_stop():
            return
        log.error("%s: could not send a stop: check the robot", self.name)

    # tool ---------------------------------------------------------------------------------------
    def set_tcp(self, T_flange_tcp: Pose) -> None:
        """Set the active TCP of the running program (not saved in the installation); read it
        back. ``pendant.write_back_text`` gives the values to save it on the pendant."""
        if self._ctl is None:
            raise DeviceError(self.name, "not connected")
        pose = T_flange_tcp.as_ur().tolist()
        if not self._ctl.setTcp(pose):
            raise self._why_refused("set_tcp")
        back = self._ctl.getTCPOffset()
        if len(back) != 6 or np.max(np.abs(np.array(back) - np.array(pose))) > 1e-6:
            raise RobotFault(self.name, f"set_tcp: the controller reports TCP {back}, not {pose}")
        self.T_flange_tcp = Pose.from_ur(back)
        log.info("%s: %s", self.name, write_back_text(self.T_flange_tcp).splitlines()[0])

    def safety(self) -> str:
        """The safety word from RTDE (``normal``, ``protective_stop``, ...)."""
        return self._state().safety
