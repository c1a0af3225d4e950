"""The links to a UR controller: dashboard (29999), RTDE receive (ur_rtde and the project's own
read-only ``RtdeReader``), and the control interface, opened only for motion.

Read-only by default: ``connect()`` opens the dashboard and RTDE reads only; nothing is
uploaded, a running production program is left alone. The active TCP comes from the RTDE
output ``tcp_offset`` (PolyScope 3.12 / 5.5.1 on), so ``T_base_flange = T_base_tcp @
inverse(T_flange_tcp)`` is known without the control script. ``open_control()`` (the driver
calls it at the first move, after the operator approved the plan) constructs ur_rtde's
``RTDEControlInterface``, which stops whatever program runs and uploads its own; it then arms
ur_rtde's RTDE watchdog with a kicker thread (``ur_watchdog``).

Checks before motion (``motion_problems``): safety (``cellcal.safety``, from RTDE bits, safety
mode and robot mode and from the dashboard, the strictest wins), remote control, the model the
cell plans for (``expected_model``). A serial number different from the cell's (``known_serial``)
is a warning (the arm was swapped or repaired: recalibrate).

Held programs: after a protective or safeguard stop the program is paused, and Play on the
pendant would finish cellcal's last move. ``end_held_program`` ends it through the dashboard's
``stop`` whenever the program is paused / pausing or safety is not normal, and confirms from the
state that it stopped (a ``stop`` that returned nothing proves nothing) - only once cellcal
uploaded its own program: a pendant program that a status read or a refused run finds held is
left as it is (the checks say to stop it on the pendant). No command goes out on a link ur_rtde
sees lost: it would wait for the stale state, reconnect and send again without end.

What ur_rtde 1.6.5 does on a broken link, and how this module lives with it: the receive
interface keeps its last values (``_fresh`` watches packet timestamps and calls a link lost
after ``stale_s``); the control interface reconnects by itself on its own thread, and
destroying it meanwhile crashes the process, so after a failure the interfaces are set aside
(``_retire_links``) and released ``RETIRE_SETTLE_S`` later; destructors disconnect (sleeping
0.5 s each), so interfaces are released, not disconnected twice.
"""

from __future__ import annotations

import logging
import time

from cellcal import safety as sf
from cellcal.errors import ConnectionLost, DeviceError, RobotFault
from cellcal.geometry import Pose
from cellcal.protocols import RobotInfo

from . import ur_status as st
from .rtde_reader import RtdeReader
from .ur_watchdog import DEFAULT_WATCHDOG_HZ, Kicker, LockedControl, control_up

log = logging.getLogger(__name__)

RETIRE_SETTLE_S = 3.0  # ur_rtde's 2.5 s read deadline, then its own reconnect
CONFIRM_S = 2.0        # how long a stop is confirmed from the state before it counts as failed


class UrLinks:
    """The links to the controller at ``host``; ``UrRobot`` builds on it."""

    def __init__(self, host: str, stale_s: float = 0.5, stop_retry_s: float = 1.0, *,
                 watchdog_hz: float = DEFAULT_WATCHDOG_HZ, upper_registers: bool = False,
                 expected_model: str | None = None, known_serial: str | None = None,
                 allow_reduced: bool = False) -> None:
        self.host = host
        self.name = f"UR at {host}"
        self.stale_s = float(stale_s)
        self.stop_retry_s = float(stop_retry_s)
        self.watchdog_hz = float(watchdog_hz)
        self.upper_registers = bool(upper_registers)
        self.expected_model = expected_model
        self.known_serial = known_serial
        self.allow_reduced = bool(allow_reduced)
        self.info: RobotInfo | None = None
        self.version: tuple = (0, 0, 0, 0)
        self.T_flange_tcp = Pose.identity()
        self.tcp_known = False
        self.warnings: list[str] = []
        self._rcv = None
        self._ctl: LockedControl | None = None
        self._dash = None
        self._reader: RtdeReader | None = None
        self._kicker: Kicker | None = None
        self._last_ts: float | None = None
        self._last_ts_wall = 0.0
        self._retired: list = []
        self._lost = False
        self._owned = False           # cellcal uploaded a program: a held one may be ours
        self._unanswered_said = False
        self._has_remote = True

    # connecting -------------------------------------------------------------------------------
    def connect(self, control: bool = False) -> RobotInfo:
        """Dashboard (model, serial, version) and RTDE reads; ``control=True`` opens the control
        interface too (after the checks before motion). Read-only never raises for a safety
        state: ``motion_problems()`` says what stands in the way."""
        import dashboard_client
        self._dash = dashboard_client.DashboardClient(self.host)
        try:
            self._dash.connect(1500)
        except RuntimeError:
            self._dash = None
            raise ConnectionLost(self.name, self._why_no_dashboard()) from None
        try:
            version_text = self._dash.polyscopeVersion()
            version = st.parse_version(version_text)
            if version is None:
                raise DeviceError(self.name, f"unexpected PolyscopeVersion reply '{version_text}'")
            serial = "unknown"
            if st.has_serial_and_remote(version):
                serial = self._dash.getSerialNumber().strip() or "unknown"
            model = st.model_name(self._dash.getRobotModel(), version[0])
        except RuntimeError as e:
            raise ConnectionLost(self.name, f"dashboard of {self.host} failed: {e}") from None
        self.version = version
        self.info = RobotInfo(model=model, serial=serial, version=".".join(map(str, version)))
        self.name = f"{model} at {self.host}"
        self._has_remote = st.has_serial_and_remote(version)
        if self.known_serial and serial != "unknown" and serial != self.known_serial:
            self._warn(f"serial number {serial} differs from the cell's {self.known_serial}: "
                       "a different (or repaired) arm; recalibrate before trusting the stored "
                       "tool frame")
        self._open_receive()
        if control:
            self.open_control()
        return self.info

    def _why_no_dashboard(self) -> str:
        """The dashboard refused: say whether a controller answers RTDE, and which."""
        try:
            probe = RtdeReader(self.host, variables=("timestamp",), timeout_s=1.0).start()
        except ConnectionLost:
            return (f"cannot connect to {self.host}:29999 (dashboard) nor 30004 (RTDE): no "
                    "controller answers at this address")
        version = probe.version
        probe.close()
        v = ".".join(map(str, version))
        if version[0] >= 10:
            return (f"{self.host} is PolyScope X {v}: it has no dashboard server (port 29999), "
                    "which cellcal needs to read the model and end held programs; not supported")
        return (f"{self.host} (PolyScope {v}) answers RTDE but its dashboard server (port 29999) "
                "refuses connections: enable it on the pendant (Settings > Security > "
                "Services > Dashboard Server) and retry")

    def _warn(self, text: str) -> None:
        log.warning("%s: %s", self.name, text)
        self.warnings.append(text)

    def _open_receive(self) -> None:
        import rtde_receive
        try:
            self._rcv = rtde_receive.RTDEReceiveInterface(
                self.host, -1.0, [], False, self.upper_registers)
        except RuntimeError as e:
            raise ConnectionLost(self.name, f"RTDE {self.host}:30004: {e}") from None
        if not self._rcv.isConnected() or len(self._rcv.getActualQ()) != 6:
            raise ConnectionLost(self.name, f"no RTDE data from {self.host}:30004 "
                                            "(connected, but the controller sends nothing)")
        if self._reader is None:
            self._reader = RtdeReader(self.host).start()
        self._read_tcp_offset()
        self._last_ts = None

    def _read_tcp_offset(self) -> None:
        if self._reader is not None and "tcp_offset" in self._reader.names:
            self.T_flange_tcp = Pose.from_ur(self._reader.latest()["tcp_offset"])
            self.tcp_known = True

    def open_control(self, started: bool = False) -> None:
        """The control interface (stops a running program, uploads ur_rtde's), the watchdog
        and its kicker. Only after the operator approved motion. ``started``: the run has
        moved already (reduced mode that came later does not end it: ``motion_problems``)."""
        if self._ctl is not None:
            return
        problems = self.motion_problems(started=started)
        if problems:
            raise RobotFault(self.name, "; ".join(problems))
        import rtde_control
        if self._rcv is None:
            self._open_receive()
        flags = rtde_control.RTDEControlInterface.FLAG_UPLOAD_SCRIPT
        if self.upper_registers:
            flags |= rtde_control.RTDEControlInterface.FLAG_UPPER_RANGE_REGISTERS
        try:
            raw = rtde_control.RTDEControlInterface(self.host, -1.0, flags)
        except RuntimeError as e:
            kind = st.classify_connect_error(str(e))
            if kind == "remote":
                raise RobotFault(self.name, "not in remote control: switch the pendant to "
                                            "Remote Control and retry") from None
            if kind == "program":
                raise RobotFault(self.name, f"the ur_rtde control script does not run: {e}") from None
            raise ConnectionLost(self.name, f"RTDE control at {self.host}: {e}") from None
        self._ctl = LockedControl(raw)
        self._owned = True            # from now on a held program is cellcal's own
        # ur_rtde returns once its own RTDE session sees the script play; ours may still hold
        # an older packet (a loaded machine): wait until it agrees before anyone checks it
        t_end = time.monotonic() + CONFIRM_S
        while self._rcv.getRuntimeState() != st.RUNTIME_PLAYING and time.monotonic() < t_end:
            time.sleep(0.005)
        tcp = self._ctl.getTCPOffset()
        if len(tcp) != 6:
            raise ConnectionLost(self.name, f"no answer to getTCPOffset from {self.host}")
        self.T_flange_tcp, self.tcp_known = Pose.from_ur(tcp), True
        if self.watchdog_hz > 0:
            if not self._ctl.setWatchdog(self.watchdog_hz):
                raise RobotFault(self.name, "the control script refused setWatchdog")
            self._kicker = Kicker(self._ctl, self._playing, self.watchdog_hz).start()
        self._last_ts = None
        self._lost = False

    def _playing(self) -> bool:
        """Our program plays, as far as links that are still up say: a command sent on a link
        that is gone never returns (ur_rtde waits for the stale state, then reconnects and
        sends again, holding the GIL), so a lost link is never "playing"."""
        rcv, ctl = self._rcv, self._ctl
        if rcv is None or not rcv.isConnected() or (ctl is not None and not control_up(ctl)):
            return False
        return rcv.getRuntimeState() == st.RUNTIME_PLAYING

    # reading ----------------------------------------------------------------------------------
    def safety_word(self) -> str:
        """The strictest of RTDE safety bits, safety mode and robot mode (``cellcal.safety``)."""
        rcv = self._rcv
        return sf.strictest(sf.from_status_bits(rcv.getSafetyStatusBits()),
                            sf.from_safety_mode(rcv.getSafetyMode()),
                            sf.from_robot_mode(rcv.getRobotMode()))

    def dashboard_safety_word(self) -> str:
        """``safetystatus``; a controller that does not know it is asked ``safetymode``; a
        reply that is neither known word is ``unknown`` (not safe)."""
        try:
            word = sf.from_dashboard(self._dash.safetystatus())
            if word == "unknown":
                word = sf.from_dashboard(self._dash.safetymode())
            return word
        except RuntimeError as e:
            raise ConnectionLost(self.name, f"dashboard of {self.host} stopped answering: {e}") from None

    def motion_problems(self, started: bool) -> list[str]:
        """Why the arm may not move now (empty: it may): model, safety (RTDE and dashboard),
        remote control. ``started``: the run has moved already (reduced mode rule)."""
        problems = []
        if self.expected_model and self.info and self.info.model.upper() != self.expected_model.upper():
            problems.append(f"the controller reports a {self.info.model}, the cell plans for a "
                            f"{self.expected_model}: refusing to move (a plan for one model "
                            "brings the sensor to the wrong place on another)")
        self._fresh()
        word = sf.strictest(self.safety_word(), self.dashboard_safety_word())
        ok, why = sf.motion_allowed(word, allow_reduced=self.allow_reduced, started=started)
        if not ok:
            problems.append(why)
        if self._has_remote and self._dash is not None:
            try:
                if not self._dash.isInRemoteControl():
                    problems.append("not in remote control: switch the pendant to Remote "
                                    "Control and retry")
            except RuntimeError as e:
                raise ConnectionLost(self.name, f"dashboard of {self.host} stopped answering: "
                                                f"{e}") from None
        return problems

    def status(self) -> dict:
        """``{"flange", "q", "tcp", "model", "version", "serial", "safety", "program",
        "robot_mode", "speed_fraction", "tcp_source"}`` (m, rad; UR poses). ``flange`` and
        ``tcp`` are None when the active TCP is unknown (no ``tcp_offset`` on this version and
        no control link)."""
        self._fresh()
        rcv = self._rcv
        q, tcp_pose = rcv.getActualQ(), rcv.getActualTCPPose()
        if len(q) != 6 or len(tcp_pose) != 6:
            raise ConnectionLost(self.name, f"RTDE link to {self.host}:30004 gives no data")
        if self._ctl is None:
            self._read_tcp_offset()
        known = self.tcp_known
        T_base_flange = Pose.from_ur(tcp_pose) @ self.T_flange_tcp.inverse()
        runtime = rcv.getRuntimeState()
        source = ("control script" if self._ctl is not None else
                  "RTDE tcp_offset" if known else None)
        return {"flange": T_base_flange.as_ur().tolist() if known else None, "q": list(q),
                "tcp": self.T_flange_tcp.as_ur().tolist() if known else None,
                "model": self.info.model, "version": self.info.version,
                "serial": self.info.serial,
                "safety": sf.strictest(self.safety_word(), self.dashboard_safety_word()),
                "robot_mode": sf.from_robot_mode(rcv.getRobotMode()),
                "program": st.RUNTIME_WORDS.get(runtime, str(runtime)),
                "speed_fraction": float(rcv.getTargetSpeedFraction()),
                "tcp_source": source}

    def _fresh(self) -> float:
        """The newest packet's timestamp; ConnectionLost if the link is down or data is stale."""
        rcv = self._rcv
        if rcv is None:
            if self._lost:
                raise ConnectionLost(self.name, f"the RTDE link to {self.host} was lost")
            raise DeviceError(self.name, "not connected")
        if not rcv.isConnected():
            raise ConnectionLost(self.name, f"RTDE link to {self.host}:30004 lost")
        ts = rcv.getTimestamp()
        now = time.monotonic()
        if self._last_ts is None or ts != self._last_ts:
            self._last_ts, self._last_ts_wall = ts, now
        elif now - self._last_ts_wall > self.stale_s:
            raise ConnectionLost(self.name, f"no RTDE data from {self.host}:30004 for "
                                            f"{now - self._last_ts_wall:.1f} s")
        return ts

    # ending -----------------------------------------------------------------------------------
    def _runtime_now(self) -> int | None:
        """The runtime state from a fresh RTDE packet, else from the dashboard, else None."""
        try:
            self._fresh()
            return int(self._rcv.getRuntimeState())
        except Exception:  # noqa: BLE001 - fall back to the dashboard
            pass
        try:
            reply = self._dashboard(False).programState().strip().upper()
        except Exception:  # noqa: BLE001
            return None
        for word, code in (("PLAYING", 2), ("PAUSED", 4), ("STOPPED", 1)):
            if reply.startswith(word):
                return code
        return None

    def end_held_program(self) -> bool:
        """If the program is paused / pausing or safety is not normal, end it with the
        dashboard's ``stop`` and confirm from the state. True when nothing is left that Play
        could resume (or nothing was held). Never raises."""
        runtime = self._runtime_now()
        try:
            word = self.safety_word() if self._rcv is not None else "unknown"
        except Exception:  # noqa: BLE001
            word = "unknown"
        if runtime == st.RUNTIME_STOPPED:
            return True
        if runtime not in st.RUNTIME_HELD and runtime is not None and word == "normal":
            return True
        what = st.RUNTIME_WORDS.get(runtime, "unknown") if runtime is not None else "unknown"
        log.info("%s: program %s, safety %s: ending it through the dashboard", self.name,
                 what, word)
        if not self._dashboard_stop():
            if not self._unanswered_said:       # said once: a stop and the close both ask
                self._unanswered_said = True
                log.error("%s: the program is %s and the dashboard does not answer: Play on "
                          "the pendant would resume cellcal's last move; stop the program on "
                          "the pendant", self.name, what)
            return False
        t_end = time.monotonic() + CONFIRM_S
        while time.monotonic() < t_end:
            if self._runtime_now() == st.RUNTIME_STOPPED:
                return True
            time.sleep(0.01)
        log.error("%s: the dashboard took 'stop' but the program is still not stopped: stop "
                  "it on the pendant (Play would resume cellcal's last move)", self.name)
        return False

    def close(self) -> None:
        """Stop the kicker and the control script, end a held program, close every link;
        never raises."""
        if self._kicker is not None:
            self._kicker.stop()
            self._kicker = None
        try:
            if self._ctl is not None and self._playing():     # (a lost link is not playing)
                self._ctl.stopScript()
        except Exception as e:  # closing must not hide the error that led here
            log.warning("%s: stopping the control script failed: %s", self.name, e)
        # a program cellcal never started is not its to end: a status read or a run refused
        # or declined before motion leaves the pendant's program as it was
        if self._owned and (self._ctl is not None or self._dash is not None):
            try:
                self.end_held_program()
            except Exception as e:  # noqa: BLE001
                log.warning("%s: ending a held program failed: %s", self.name, e)
        try:
            if self._dash is not None:
                self._dash.disconnect()
        except Exception as e:
            log.warning("%s: closing the dashboard failed: %s", self.name, e)
        if self._reader is not None:
            self._reader.close()
        self._ctl = self._rcv = self._dash = self._reader = None
        self._release_retired(wait=True)

    def _retire_links(self) -> None:
        """Set the RTDE interfaces aside after a failure (see the module doc)."""
        if self._kicker is not None:
            self._kicker.stop()
            self._kicker = None
        release_at = time.monotonic() + RETIRE_SETTLE_S
        self._lost = True
        for iface in (self._ctl.raw if self._ctl is not None else None, self._rcv):
            if iface is not None:
                self._retired.append((release_at, iface))
        self._ctl = self._rcv = None

    def _release_retired(self, wait: bool) -> None:
        for item in list(self._retired):      # (release no earlier than, interface)
            remaining = item[0] - time.monotonic()
            if remaining > 0:
                if not wait:
                    continue
                time.sleep(remaining)
            self._retired.remove(item)   # the destructor disconnects
        if wait:
            self._retired.clear()

    def _reconnect(self, control: bool) -> bool:
        """One attempt at new links, while idle."""
        self._retire_links()
        self._release_retired(wait=True)
        if self._reader is not None:
            self._reader.close()
            self._reader = None
        try:
            self._dashboard(reconnect=True)
            self._open_receive()
            if control:
                self.open_control()
            return True
        except Exception as e:  # the caller raises its own, clearer error
            log.warning("%s: reconnect failed: %s", self.name, e)
            self._retire_links()
            return False

    def _dashboard(self, reconnect: bool):
        """The dashboard client, reconnected first if asked (ur_rtde raises on a dead one)."""
        import dashboard_client
        if self._dash is None:
            self._dash = dashboard_client.DashboardClient(self.host)
            reconnect = True
        if reconnect:
            try:
                self._dash.disconnect()
            except Exception:
                pass
            self._dash.connect(1500)
        return self._dash

    def _dashboard_stop(self) -> bool:
        """``stop`` on the dashboard (True when it answered ``Stopped``); if its socket is dead,
        reconnect and retry for up to ``stop_retry_s``."""
        t_end = time.monotonic() + self.stop_retry_s
        reconnect = False
        while True:
            try:
                dash = self._dashboard(reconnect)
                dash.send("stop\n")
                reply = dash.receive().strip()
                if reply.lower().startswith("stopped"):
                    return True
                log.warning("%s: dashboard 'stop' answered '%s'", self.name, reply)
                return False
            except Exception as e:
                log.info("%s: dashboard stop failed: %s", self.name, e)
            if time.monotonic() > t_end:
                return False
            if reconnect:
                time.sleep(0.2)
            reconnect = True
