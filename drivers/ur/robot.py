"""A Universal Robots arm over ur_rtde: ``UrRobot`` implements ``cellcal.protocols.Robot``.

* Read-only until motion: ``connect()`` opens the dashboard and RTDE reads (``ur_links``); the
  control interface (which stops a running program and uploads ur_rtde's) opens at the first
  move or ``set_tcp``, i.e. after the operator approved the plan or the write-back.
* ``T_base_flange`` does not depend on the active TCP: ``T_base_flange = T_base_tcp @
  inverse(T_flange_tcp)``, the TCP from RTDE ``tcp_offset`` (or ``getTCPOffset`` once the
  control link is open).
* Moves are asynchronous on the controller and watched here: every few ms the driver checks the
  link (ur_rtde returns stale data or ``[]`` instead of raising), the safety state and the
  program, and the move's deadline. The deadline counts time scaled by the controller's speed
  scaling (speed slider times trajectory limiting), so a low slider stretches it; a slider below
  ``low_slider`` is a warning. A move returns once the arm has settled (largest joint speed below
  ``settle_speed_rad_s`` for ``settle_packets`` packets, async operation finished, target
  reached).
* Stops that hold (``stop``): stopL/stopJ return nothing in ur_rtde 1.6.5, so the stop is
  confirmed from the state (the arm at rest); if not, the script is stopped, then the dashboard
  ``stop``. Then ur_rtde's script is ended (the next move uploads it again), and a program left
  paused (protective or safeguard stop) or any safety state other than normal ends through the
  dashboard, confirmed (``ur_links.end_held_program``).
* ur_rtde's RTDE watchdog is armed at ``watchdog_hz`` with a kicker thread (``ur_watchdog``):
  if this process dies the controller stops the program and the arm.
* Speeds and accelerations are capped by the cell's limits; targets outside the workspace box
  are refused.
* ``set_tcp`` sets the active TCP of the running program only (ur_rtde ``setTcp``); it is not
  saved in the installation: see ``cellcal.drivers.ur.pendant`` for the lasting ways.

Units: m, rad, m/s, rad/s; poses are ``Pose``, UR ``[x, y, z, rx, ry, rz]`` on the wire.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from cellcal import safety as sf
from cellcal.errors import ConnectionLost, DeviceError, DeviceTimeout, RobotFault
from cellcal.geometry import Pose, so3_exp, so3_log
from cellcal.protocols import RobotState

from . import ur_status as st
from .pendant import write_back_text
from .ur_links import CONFIRM_S, UrLinks
from .ur_watchdog import DEFAULT_WATCHDOG_HZ, control_up

log = logging.getLogger(__name__)

__all__ = ["UrRobot"]

STOPL_DECEL_M_S2 = 2.0
STOPJ_DECEL_RAD_S2 = 4.0
# ur_rtde 1.6.5 refuses values outside these (rtde_control_interface.h)
UR_TOOL_SPEED_MAX, UR_TOOL_ACCEL_MAX = 3.0, 150.0
UR_JOINT_SPEED_MAX, UR_JOINT_ACCEL_MAX = 3.14, 40.0
LOW_SLIDER = 0.5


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
    this many seconds, of time scaled by the controller's speed scaling. ``stop_retry_s``: how
    long a stop through the dashboard is retried when the link is gone. ``reached_m`` /
    ``reached_rad``: how close a settled move must be. ``watchdog_hz``: ur_rtde's watchdog
    (0: off). ``expected_model`` / ``known_serial`` / ``allow_reduced``: from the cell
    (``robot.model``, ``robot.serial``, ``robot.allow_reduced_mode``).
    """

    def __init__(self, host: str, limits=None, settle_packets: int = 5,
                 settle_speed_rad_s: float = 1e-3, stale_s: float = 0.5,
                 move_margin_s: float = 2.0, reached_m: float = 1e-3, reached_rad: float = 5e-3,
                 poll_s: float = 0.002, stop_retry_s: float = 1.0, *,
                 watchdog_hz: float = DEFAULT_WATCHDOG_HZ, upper_registers: bool = False,
                 expected_model: str | None = None, known_serial: str | None = None,
                 allow_reduced: bool = False, low_slider: float = LOW_SLIDER,
                 settle_s: float = 0.3, pose_window_s: float = 0.2,
                 max_pose_spread_m: float = 2e-5, pose_retries: int = 3) -> None:
        super().__init__(host, stale_s=stale_s, stop_retry_s=stop_retry_s,
                         watchdog_hz=watchdog_hz, upper_registers=upper_registers,
                         expected_model=expected_model, known_serial=known_serial,
                         allow_reduced=allow_reduced)
        self.limits = limits
        self.settle_packets = int(settle_packets)
        self.settle_speed_rad_s = float(settle_speed_rad_s)
        self.move_margin_s = float(move_margin_s)
        self.reached_m, self.reached_rad = float(reached_m), float(reached_rad)
        self.poll_s = float(poll_s)
        self.low_slider = float(low_slider)
        self._last_move = "l"
        self._moved = False
        self._slider_warned = False
        self.settle_s, self.pose_window_s = float(settle_s), float(pose_window_s)
        self.max_pose_spread_m, self.pose_retries = float(max_pose_spread_m), int(pose_retries)
        self.last_pose_spread_m: float | None = None
        self.last_pose_tries = 0
        self._steady: RobotState | None = None
        self._foreign_stop: int | None = None   # the runtime state of a stop not ours

    # state ----------------------------------------------------------------------------------
    def _state(self) -> RobotState:
        """One packet's q, qd, TCP pose and safety: ur_rtde reads each under its own lock, so a
        read that straddles two packets (the timestamp changed) is taken again."""
        rcv = self._rcv
        ts = self._fresh()
        for _ in range(5):
            q, qd, tcp = rcv.getActualQ(), rcv.getActualQd(), rcv.getActualTCPPose()
            word = self.safety_word()
            ts_after = rcv.getTimestamp()
            if ts_after == ts:
                break
            ts = ts_after
        if len(q) != 6 or len(tcp) != 6:
            raise ConnectionLost(self.name, f"RTDE link to {self.host}:30004 gives no data")
        if not self.tcp_known:
            raise DeviceError(self.name, f"the active TCP is unknown: PolyScope {self.info.version} "
                                         "does not stream tcp_offset (3.12 / 5.5.1 and later "
                                         "do), and the control link opens only for motion")
        T_base_flange = Pose.from_ur(tcp) @ self.T_flange_tcp.inverse()
        return RobotState(T_base_flange=T_base_flange, q=np.array(q), T_flange_tcp=self.T_flange_tcp,
                          speed=float(np.max(np.abs(qd))) if len(qd) == 6 else 0.0,
                          safety=word)

    def read_state(self) -> RobotState:
        """A snapshot; if the link was lost while idle, one reconnect is tried first. After
        ``steady_state`` and until the next move, the pose is that averaged one (the safety
        word and speed are read live; a moving arm drops it)."""
        try:
            live = self._state()
            steady = self._steady
            if steady is not None and live.speed < self.settle_speed_rad_s:
                return RobotState(T_base_flange=steady.T_base_flange, q=steady.q,
                                  T_flange_tcp=steady.T_flange_tcp, speed=live.speed,
                                  safety=live.safety)
            self._steady = None
            return live
        except ConnectionLost as first:
            log.warning("%s; reconnecting once", first)
            if not self._reconnect(control=self._ctl is not None or self._moved):
                raise
            return self._state()

    def steady_state(self, timeout_s: float = 10.0) -> RobotState:
        """The settled pose: wait ``settle_s`` of controller time after the arm is still, then
        average ``actual_TCP_pose`` over ``pose_window_s`` of packets (all of them, 500 Hz on
        e-Series). The spread (largest distance of one packet's position from the mean, m) is
        kept in ``last_pose_spread_m``; above ``max_pose_spread_m`` the pose is measured again,
        up to ``pose_retries`` times (then kept, with a warning)."""
        if not self._at_rest(timeout_s):
            raise DeviceTimeout(self.name, timeout_s, "did not come to rest")
        reader = self._reader
        for attempt in range(self.pose_retries + 1):
            t0 = reader.latest()["timestamp"]
            window = self._window(reader, t0 + self.settle_s, self.pose_window_s, timeout_s)
            state, spread = self._average(window)
            self.last_pose_spread_m, self.last_pose_tries = spread, attempt + 1
            if spread <= self.max_pose_spread_m:
                self._steady = state
                return state
            log.info("%s: pose spread %.4f mm above %.4f mm: measuring again", self.name,
                     spread * 1e3, self.max_pose_spread_m * 1e3)
        self._warn(f"the pose still rings after {self.pose_retries + 1} measurements: spread "
                   f"{spread * 1e3:.4f} mm (limit {self.max_pose_spread_m * 1e3:.4f} mm)")
        self._steady = state
        return state

    def _window(self, reader, ts_start: float, length_s: float, timeout_s: float) -> list[dict]:
        """The packets of ``length_s`` of controller time from the first packet at or after
        ``ts_start`` (a stream that skipped past ``ts_start`` - a stalled client, a controller
        clock running fast - starts the window at its next packet instead of leaving it
        empty)."""
        t_end = time.monotonic() + timeout_s + length_s + self.settle_s
        while time.monotonic() < t_end:
            after = reader.since(ts_start - 1e-9)
            if after and after[-1]["timestamp"] >= after[0]["timestamp"] + length_s:
                start = after[0]["timestamp"]
                return [p for p in after if p["timestamp"] <= start + length_s + 1e-9]
            time.sleep(0.005)
        raise DeviceTimeout(self.name, timeout_s, "no RTDE packets for the pose window")

    def _average(self, packets: list[dict]) -> tuple[RobotState, float]:
        T0 = Pose.from_ur(packets[0]["actual_TCP_pose"])
        ps = np.array([p["actual_TCP_pose"][:3] for p in packets])
        ws = np.array([so3_log(T0.R.T @ Pose.from_ur(p["actual_TCP_pose"]).R) for p in packets])
        mean_t = ps.mean(axis=0)
        T_tcp = Pose(T0.R @ so3_exp(ws.mean(axis=0)), mean_t)
        spread = float(np.max(np.linalg.norm(ps - mean_t, axis=1)))
        words = {sf.strictest(sf.from_status_bits(p["safety_status_bits"]),
                              sf.from_safety_mode(p["safety_mode"]),
                              sf.from_robot_mode(p["robot_mode"])) for p in packets}
        q = np.mean([p["actual_q"] for p in packets], axis=0)
        speed = float(np.max(np.abs(packets[-1]["actual_qd"])))
        T_base_flange = T_tcp @ self.T_flange_tcp.inverse()
        return RobotState(T_base_flange=T_base_flange, q=q, T_flange_tcp=self.T_flange_tcp,
                          speed=speed, safety=sf.strictest(*words)), spread

    def check_before_motion(self) -> tuple[list[str], np.ndarray]:
        """Read-only: ``(problems, q)``; problems empty when the arm may move (nothing is
        uploaded or opened for this)."""
        self._fresh()
        q = np.asarray(self._rcv.getActualQ(), dtype=float)
        problems = self.motion_problems(started=self._moved)
        runtime = self._rcv.getRuntimeState()
        if runtime in st.RUNTIME_HELD:
            problems.append(f"a program is {st.RUNTIME_WORDS[runtime]} on the controller: "
                            "Play would resume it; stop it on the pendant first")
        if not self.tcp_known and self._ctl is None:
            # said before the plan is shown: the flange pose needs the active TCP, which this
            # version sends only through the control link, and that opens only for motion
            problems.append(f"the active TCP is unknown: PolyScope {self.info.version} does "
                            "not stream tcp_offset (3.12 / 5.5.1 and later do): update "
                            "PolyScope")
        return problems, q

    def _ready_to_move(self) -> None:
        """Open the control link on the first move (the plan was approved), then the checks; a
        link lost while idle gets one reconnect (safe: nothing moves)."""
        if self._ctl is None and not self._lost:
            if self._foreign_stop is not None:
                raise RobotFault(self.name, self._not_running(self._foreign_stop))
            self.open_control()
        self._warn_slider()
        try:
            self._check_can_move()
        except ConnectionLost as e:
            log.warning("%s; reconnecting once (the robot is idle)", e)
            if not self._reconnect(control=True):
                raise
            self._check_can_move()

    def open_control(self) -> None:
        """The control link (see ``UrLinks.open_control``), asked for explicitly."""
        self._foreign_stop = None
        super().open_control(started=self._moved)

    def _warn_slider(self) -> None:
        fraction = float(self._rcv.getTargetSpeedFraction())
        if fraction < self.low_slider and not self._slider_warned:
            self._slider_warned = True
            self._warn(f"the speed slider is at {fraction * 100:.0f} %: moves take "
                       f"{1 / max(fraction, 1e-3):.1f} times as long (the deadlines stretch)")

    def _check_can_move(self) -> None:
        self._state()
        if self._ctl is None or not self._ctl.isConnected():
            raise ConnectionLost(self.name, f"RTDE control link to {self.host}:30004 lost")
        problems = self.motion_problems(started=self._moved)
        if problems:
            raise RobotFault(self.name, "; ".join(problems))
        runtime = self._rcv.getRuntimeState()
        if runtime != st.RUNTIME_PLAYING:
            raise RobotFault(self.name, self._not_running(runtime))

    def _not_running(self, runtime: int) -> str:
        return (f"the ur_rtde control program is not running (runtime state "
                f"'{st.RUNTIME_WORDS.get(runtime, runtime)}'): it was stopped on the pendant, by "
                f"a safety stop or by another client{self._or_the_watchdog(runtime)}; reconnect "
                "to upload it again")

    def _or_the_watchdog(self, runtime) -> str:
        """The watchdog as a possible cause of a stopped program, where it is armed."""
        if self.watchdog_hz > 0 and runtime == st.RUNTIME_STOPPED:
            return (f", or by the RTDE watchdog (cellcal did not refresh it within "
                    f"{1 / self.watchdog_hz:.2f} s: was this computer too busy?)")
        return ""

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
        self._steady = None
        try:
            self._moved = True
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

    def _not_allowed(self, state: RobotState) -> str | None:
        ok, why = sf.motion_allowed(state.safety, allow_reduced=self.allow_reduced, started=True)
        return None if ok else why

    def _why_refused(self, what: str) -> Exception:
        """ur_rtde returned False: say why (link, safety, program)."""
        time.sleep(0.02)                  # our RTDE link sees the same state a packet later
        try:
            state = self._state()
        except ConnectionLost as e:
            return e
        why = self._not_allowed(state)
        if why:
            return RobotFault(self.name, f"{what} refused: {why}")
        if self._rcv.getRuntimeState() != st.RUNTIME_PLAYING:
            return RobotFault(self.name, f"{what} was refused and stopped the control program: "
                                         "the target is out of reach or outside the joint "
                                         "limits (the pendant's log says which); reconnect to "
                                         "upload the program again")
        return RobotFault(self.name, f"{what} refused by the controller")

    def _wait_settled(self, what: str, deadline_s: float, reached) -> RobotState:
        """Wait for the arm to settle on target. ``deadline_s`` counts time scaled by the
        controller's speed scaling (slider x trajectory limiting), so a lowered slider stretches
        it; ``10 x deadline_s`` of wall time is the limit whatever the slider."""
        t0 = last = time.monotonic()
        scaled = 0.0
        quiet, last_ts = 0, None
        while True:
            time.sleep(self.poll_s)
            ts = self._fresh()
            state = self._state()
            why = self._not_allowed(state)
            if why:
                raise RobotFault(self.name, f"{what} interrupted: {why}")
            runtime = self._rcv.getRuntimeState()
            if runtime != st.RUNTIME_PLAYING:
                # a safety stop pauses the program too: the runtime state may come from a
                # newer packet than the safety state just read, so read that again first
                why = self._not_allowed(self._state())
                if why:
                    raise RobotFault(self.name, f"{what} interrupted: {why}")
                why = (f"the control program stopped (runtime state "
                       f"'{st.RUNTIME_WORDS.get(runtime, runtime)}'): stopped on the pendant or "
                       f"by another client{self._or_the_watchdog(runtime)}")
                raise RobotFault(self.name, f"{what} interrupted: {why}")
            now = time.monotonic()
            scaling = min(max(float(self._rcv.getSpeedScalingCombined()), 0.0), 1.0)
            scaled += (now - last) * scaling
            last = now
            if ts != last_ts:
                last_ts = ts
                busy = self._ctl.getAsyncOperationProgress() >= 0
                quiet = quiet + 1 if (state.speed < self.settle_speed_rad_s and not busy) else 0
                if quiet >= self.settle_packets and reached(state):
                    return state
            if scaled > deadline_s or now - t0 > 10 * deadline_s:
                if quiet >= self.settle_packets:
                    raise RobotFault(self.name, f"{what} stopped short of its target")
                raise DeviceTimeout(self.name, deadline_s, f"{what} did not finish",
                                    ": it is stopped now; check what holds the arm back (a "
                                    "collision, the speed slider, a joint limit)")

    def _lost_during_move(self, what: str, err: ConnectionLost) -> ConnectionLost:
        """The link dropped mid-move: stop through the dashboard (its own socket, reconnected
        once if needed), set the RTDE links aside, report. ``read_state`` reconnects later."""
        stopped = self._dashboard_stop()
        self._retire_links()
        why = str(err).split(": ", 1)[-1]
        if stopped:
            return ConnectionLost(self.name, f"{what}: {why}; the robot was stopped through the "
                                             "dashboard")
        if self.watchdog_hz > 0:
            return ConnectionLost(self.name, f"{what}: {why}; the dashboard does not answer "
                                             "either: the RTDE watchdog stops the program "
                                             f"{1 / self.watchdog_hz:.2f} s after the last "
                                             "refresh; check the robot")
        return ConnectionLost(self.name, f"{what}: {why}; the dashboard does not answer either: "
                                         "the robot may still be moving, check it")

    def _at_rest(self, timeout_s: float) -> bool:
        """True once fresh packets show the arm still (``settle_packets`` in a row)."""
        t_end = time.monotonic() + timeout_s
        quiet, last_ts = 0, None
        while time.monotonic() < t_end:
            try:
                ts = self._fresh()
                qd = self._rcv.getActualQd()
            except Exception:  # noqa: BLE001 - no data: cannot confirm
                return False
            if ts != last_ts and len(qd) == 6:
                last_ts = ts
                quiet = quiet + 1 if float(np.max(np.abs(qd))) < self.settle_speed_rad_s else 0
                if quiet >= self.settle_packets:
                    return True
            time.sleep(0.002)
        return False

    def stop(self) -> None:
        """Stop now, and make it hold; never raises.

        stopL/stopJ (they return nothing: the stop is confirmed from the state, the arm at
        rest within ``CONFIRM_S``), else the script is stopped, else the dashboard ``stop``.
        Then a program left paused or pausing, or any safety state but normal, is ended
        through the dashboard and confirmed stopped (Play must not resume the last move)."""
        self._steady = None
        if self._ctl is None and not self._moved:
            return                        # read-only: nothing of ours runs, leave it alone
        confirmed = False
        if self._ctl is not None and self._rcv is not None:
            try:
                self._fresh()
                # a command on a link that is gone never returns: ur_rtde waits for the stale
                # state to say "ready", then reconnects and sends again, over and over, holding
                # the GIL (no Ctrl-C; a controller killed mid-move hung a run for minutes)
                if not (control_up(self._ctl) and self._rcv.isConnected()):
                    raise ConnectionLost(self.name, f"RTDE link to {self.host}:30004 lost")
                runtime = self._rcv.getRuntimeState()
                if runtime != st.RUNTIME_PLAYING:   # not our stop: no silent re-upload later
                    self._foreign_stop = runtime
                elif self._last_move == "j":
                    self._ctl.stopJ(STOPJ_DECEL_RAD_S2, False)
                else:
                    self._ctl.stopL(STOPL_DECEL_M_S2, False)
                confirmed = self._at_rest(CONFIRM_S)
                if not confirmed:
                    log.warning("%s: stopL/stopJ did not bring the arm to rest: stopping the "
                                "control script", self.name)
                    self._ctl.stopScript()
                    confirmed = self._at_rest(CONFIRM_S)
            except Exception as e:  # noqa: BLE001 - fall through to the dashboard
                log.warning("%s: stopping through the control link failed: %s", self.name, e)
        if not confirmed:
            if not self._dashboard_stop():
                log.error("%s: could not send a stop: check the robot", self.name)
            elif self._rcv is not None and not self._at_rest(CONFIRM_S):
                log.error("%s: the arm is not confirmed at rest after the dashboard stop: "
                          "check the robot", self.name)
        self._end_control()
        try:
            self.end_held_program()
        except Exception as e:  # noqa: BLE001
            log.error("%s: ending a held program failed: %s", self.name, e)

    def _end_control(self) -> None:
        """After a stop: end ur_rtde's script (and with it the watchdog) and set the control
        interface aside; the next move or ``set_tcp`` uploads it again. So nothing of ours is
        left running while cellcal is idle (solving, asking), when a busy process could miss
        the watchdog's period. Never raises."""
        if self._kicker is not None:
            self._kicker.stop()
            self._kicker = None
        ctl, self._ctl = self._ctl, None
        if ctl is None:
            return
        try:
            if control_up(ctl) and self._playing():     # never a command on a lost link
                ctl.stopScript()
        except Exception as e:  # noqa: BLE001 - the dashboard stop below still runs
            log.warning("%s: stopping the control script failed: %s", self.name, e)
        self._retired.append((time.monotonic(), ctl.raw))   # released at close (its
        # destructor holds the GIL 0.5 s: harmless now that no watchdog is armed)

    # tool ---------------------------------------------------------------------------------------
    def set_tcp(self, T_flange_tcp: Pose) -> None:
        """Set the active TCP of the running program (not saved in the installation); read it
        back. Opens the control link if needed (the write-back was approved).
        ``pendant.write_back_text`` says what persists and offers the lasting ways."""
        if self._rcv is None:
            raise DeviceError(self.name, "not connected")
        if self._ctl is None:
            self.open_control()
        pose = T_flange_tcp.as_ur().tolist()
        if not self._ctl.setTcp(pose):
            raise self._why_refused("set_tcp")
        back = self._ctl.getTCPOffset()
        if len(back) != 6 or np.max(np.abs(np.array(back) - np.array(pose))) > 1e-6:
            raise RobotFault(self.name, f"set_tcp: the controller reports TCP {back}, not {pose}")
        self.T_flange_tcp = Pose.from_ur(back)
        self._await_tcp_in_stream(np.array(back))
        log.info("%s: %s", self.name, write_back_text(self.T_flange_tcp).splitlines()[0])

    def _await_tcp_in_stream(self, tcp: np.ndarray) -> None:
        """Until RTDE packets carry the new TCP, ``actual_TCP_pose`` is still the old TCP's:
        wait for a packet whose ``tcp_offset`` is the new one, then for ur_rtde's receive
        interface to be at least that far (without ``tcp_offset``: one packet later)."""
        reader = self._reader
        t_end = time.monotonic() + CONFIRM_S
        ts = None
        while time.monotonic() < t_end:
            p = reader.latest()
            if "tcp_offset" not in p or np.max(np.abs(np.array(p["tcp_offset"]) - tcp)) < 1e-9:
                ts = p["timestamp"]
                break
            time.sleep(0.002)
        while ts is not None and time.monotonic() < t_end and self._rcv.getTimestamp() < ts:
            time.sleep(0.002)

    def within_safety_limits(self, q=None, T_base_flange: Pose | None = None) -> bool | None:
        """Ask the controller (its own calibrated kinematics and safety configuration):
        ``isJointsWithinSafetyLimits(q)`` when joints are given, else
        ``isPoseWithinSafetyLimits`` of the TCP pose. None when the control link is not open
        (it opens only after the operator approved motion)."""
        if self._ctl is None:
            return None
        if q is not None:
            return bool(self._ctl.isJointsWithinSafetyLimits(np.asarray(q, float).tolist()))
        pose = (T_base_flange @ self.T_flange_tcp).as_ur().tolist()
        return bool(self._ctl.isPoseWithinSafetyLimits(pose))

    def load_installation(self, name: str) -> None:
        """Dashboard ``load installation NAME`` (a lasting TCP: an installation saved with
        it). The reply is checked (PolyScope may refuse while a program runs)."""
        dash = self._dashboard(False)
        try:
            dash.send(f"load installation {name}\n")
            reply = dash.receive().strip()
        except RuntimeError as e:
            raise ConnectionLost(self.name, f"dashboard of {self.host}: {e}") from None
        if not reply.lower().startswith("loading installation"):
            raise RobotFault(self.name, f"load installation {name}: the controller answered "
                                        f"'{reply}'")

    def safety(self) -> str:
        """The safety word (``cellcal.safety``) from RTDE."""
        return self._state().safety
