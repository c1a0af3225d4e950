"""The links of the UR driver: dashboard (29999), RTDE receive and RTDE control (30004, with
the control script on 30003), opened, checked, retired after a failure, reconnected.

What ur_rtde 1.6.5 does on a broken link, and how this module lives with it:

* the receive interface keeps its last values and only drops ``isConnected()`` after a 2.5 s
  read deadline (``getActualQ()`` is ``[]`` if nothing ever arrived): ``_fresh`` watches the
  packet timestamps instead and calls a link lost after ``stale_s`` without a new packet;
* the control interface reconnects by itself on its own thread; when that reconnect succeeds it
  keeps reconnecting on every pass of its loop, and destroying it meanwhile crashes the
  process. So after a failure the interfaces are set aside (``_retire_links``) and released
  only ``RETIRE_SETTLE_S`` later; the robot is stopped through the dashboard, which has its own
  socket; a new connection is made once, while idle (``_reconnect``);
* the destructors disconnect (sleeping 0.5 s each), so interfaces are released, not
  disconnected twice.
"""

from __future__ import annotations

import logging
import time

from cellcal.errors import ConnectionLost, DeviceError, RobotFault
from cellcal.geometry import Pose
from cellcal.protocols import RobotInfo

from . import ur_status as st

log = logging.getLogger(__name__)

RETIRE_SETTLE_S = 3.0  # ur_rtde's 2.5 s read deadline, then its own reconnect


class UrLinks:
    """The three links to the controller at ``host``; ``UrRobot`` builds on it."""

    def __init__(self, host: str, stale_s: float = 0.5, stop_retry_s: float = 1.0) -> None:
        self.host = host
        self.name = f"UR at {host}"
        self.stale_s = float(stale_s)
        self.stop_retry_s = float(stop_retry_s)
        self.info: RobotInfo | None = None
        self.T_flange_tcp = Pose.identity()
        self._rcv = None
        self._ctl = None
        self._dash = None
        self._last_ts: float | None = None
        self._last_ts_wall = 0.0
        self._retired: list = []
        self._lost = False
        self._has_remote = True

    def connect(self, control: bool = True) -> RobotInfo:
        """Dashboard checks (safety, remote), then RTDE receive and control; reads the TCP.

        ``control=False``: dashboard and RTDE receive only, no checks (nothing is uploaded,
        nothing can move; ``status()`` works, the active TCP is unknown)."""
        import dashboard_client
        self._dash = dashboard_client.DashboardClient(self.host)
        try:
            self._dash.connect(1500)
        except RuntimeError:
            self._dash = None
            raise ConnectionLost(self.name, f"cannot connect to {self.host}:29999 (dashboard): "
                                            "no controller answers at this address") from None
        try:
            version_text = self._dash.polyscopeVersion()
            version = st.parse_version(version_text)
            if version is None:
                raise DeviceError(self.name, f"unexpected PolyscopeVersion reply '{version_text}'")
            serial = "unknown"
            if version[0] > 5 or (version[0] == 5 and version[1] > 5):
                serial = self._dash.getSerialNumber()
            model = st.model_name(self._dash.getRobotModel(), version[0])
        except RuntimeError as e:
            raise ConnectionLost(self.name, f"dashboard of {self.host} failed: {e}") from None
        self.info = RobotInfo(model=model, serial=serial, version=".".join(map(str, version)))
        self.name = f"{model} at {self.host}"
        # remote control exists (and is reported) from PolyScope 5.6 on; CB3 has none
        self._has_remote = version[0] > 5 or (version[0] == 5 and version[1] > 5)
        if not control:
            self._open_receive()
            return self.info
        self._check_dashboard(need_remote=self._has_remote)
        self._open_rtde()
        return self.info

    def status(self) -> dict:
        """``{"flange", "q", "tcp", "model", "version", "serial", "safety", "program"}`` (m, rad;
        UR poses). ``flange`` and ``tcp`` are None when the control link (which knows the
        active TCP) is not open."""
        self._fresh()
        rcv = self._rcv
        q, tcp_pose = rcv.getActualQ(), rcv.getActualTCPPose()
        if len(q) != 6 or len(tcp_pose) != 6:
            raise ConnectionLost(self.name, f"RTDE link to {self.host}:30004 gives no data")
        known = self._ctl is not None
        T_base_flange = Pose.from_ur(tcp_pose) @ self.T_flange_tcp.inverse()
        runtime = rcv.getRuntimeState()
        return {"flange": T_base_flange.as_ur().tolist() if known else None, "q": list(q),
                "tcp": self.T_flange_tcp.as_ur().tolist() if known else None,
                "model": self.info.model, "version": self.info.version,
                "serial": self.info.serial,
                "safety": st.safety_word(rcv.getSafetyStatusBits()),
                "program": st.RUNTIME_WORDS.get(runtime, str(runtime))}

    def _open_receive(self) -> None:
        import rtde_receive
        try:
            self._rcv = rtde_receive.RTDEReceiveInterface(self.host)
        except RuntimeError as e:
            raise ConnectionLost(self.name, f"RTDE {self.host}:30004: {e}") from None
        if not self._rcv.isConnected() or len(self._rcv.getActualQ()) != 6:
            raise ConnectionLost(self.name, f"no RTDE data from {self.host}:30004 "
                                            "(connected, but the controller sends nothing)")
        self._last_ts = None

    def _open_rtde(self) -> None:
        import rtde_control
        self._open_receive()
        try:
            self._ctl = rtde_control.RTDEControlInterface(self.host)
        except RuntimeError as e:
            kind = st.classify_connect_error(str(e))
            if kind == "remote":
                raise RobotFault(self.name, "not in remote control: switch the pendant to "
                                            "Remote Control and retry") from None
            if kind == "program":
                raise RobotFault(self.name, f"the ur_rtde control script does not run: {e}") from None
            raise ConnectionLost(self.name, f"RTDE control at {self.host}: {e}") from None
        tcp = self._ctl.getTCPOffset()
        if len(tcp) != 6:
            raise ConnectionLost(self.name, f"no answer to getTCPOffset from {self.host}")
        self.T_flange_tcp = Pose.from_ur(tcp)
        self._last_ts = None
        self._lost = False

    def close(self) -> None:
        """Stop the control script and close every link; never raises.

        ur_rtde's destructors disconnect (and sleep 0.5 s each), so the interfaces are
        released rather than disconnected twice. Links retired after a failure are released
        once ur_rtde's own reconnect has had time to settle (up to ``RETIRE_SETTLE_S``)."""
        try:
            if self._ctl is not None and self._rcv is not None and self._rcv.isConnected() \
                    and self._rcv.getRuntimeState() == st.RUNTIME_PLAYING:
                self._ctl.stopScript()
        except Exception as e:  # closing must not hide the error that led here
            log.warning("%s: stopping the control script failed: %s", self.name, e)
        try:
            if self._dash is not None:
                self._dash.disconnect()
        except Exception as e:
            log.warning("%s: closing the dashboard failed: %s", self.name, e)
        self._ctl = self._rcv = self._dash = None
        self._release_retired(wait=True)

    def _retire_links(self) -> None:
        """Set the RTDE interfaces aside after a failure. ur_rtde's control interface then
        reconnects by itself on its own thread (after its 2.5 s read deadline when data
        stalls); destroying it during that reconnect crashes the process, so it is kept until
        ``RETIRE_SETTLE_S`` have passed."""
        now = time.monotonic()
        self._lost = True
        for iface in (self._ctl, self._rcv):
            if iface is not None:
                self._retired.append((now, iface))
        self._ctl = self._rcv = None

    def _release_retired(self, wait: bool) -> None:
        for item in list(self._retired):
            remaining = item[0] + RETIRE_SETTLE_S - time.monotonic()
            if remaining > 0:
                if not wait:
                    continue
                time.sleep(remaining)
            self._retired.remove(item)   # the destructor disconnects
        if wait:
            self._retired.clear()

    def _check_dashboard(self, need_remote: bool) -> None:
        try:
            word = st.dashboard_safety_word(self._dash.safetystatus())
            remote = self._dash.isInRemoteControl() if need_remote else True
        except RuntimeError as e:
            raise ConnectionLost(self.name, f"dashboard of {self.host} stopped answering: {e}") from None
        if word in st.SAFETY_ADVICE:
            raise RobotFault(self.name, st.SAFETY_ADVICE[word])
        if not remote:
            raise RobotFault(self.name, "not in remote control: switch the pendant to Remote "
                                        "Control and retry")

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

    def _reconnect(self) -> bool:
        """One attempt at new links, while idle (ur_rtde's control connect stops a running
        script and uploads it again)."""
        self._retire_links()
        self._release_retired(wait=True)
        try:
            self._dashboard(reconnect=True)
            self._open_rtde()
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
        """``stop`` on the dashboard; if its socket is dead, reconnect and retry for up to
        ``stop_retry_s`` (a controller restarting its servers answers again quickly)."""
        t_end = time.monotonic() + self.stop_retry_s
        reconnect = False
        while True:
            try:
                self._dashboard(reconnect).stop()
                return True
            except Exception as e:
                log.info("%s: dashboard stop failed: %s", self.name, e)
            if time.monotonic() > t_end:
                return False
            if reconnect:
                time.sleep(0.2)
            reconnect = True
