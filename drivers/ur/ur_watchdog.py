"""ur_rtde's RTDE watchdog, kept alive by a thread that lives and dies with this process.

``setWatchdog(min_hz)`` makes ur_rtde's control script call ``rtde_set_watchdog`` on its command
register with the action ``stop``: when no RTDE input package refreshes that register for
``1 / min_hz`` seconds, the controller stops the program and the arm. ``kickWatchdog()`` sends
one package. ``Kicker`` is a daemon thread that kicks every ``period_s`` while the program
plays; if the process dies (SIGKILL, a crash in the client library, a dropped SSH login
taking the process with it) the kicks stop with it and the arm stops within
``1 / min_hz`` plus its deceleration.

The kick writes 0 ("no command") into the same register that carries commands, so a kick must
never fall between a command and its acknowledgement: every call on the control interface
goes through ``LockedControl`` (one lock for the kicker and the driver).

Choosing ``min_hz``: 4 Hz by default: a dead process stops the program 0.25 s after its last
kick, which leaves 0.25 s of the 0.5 s budget for the stop ramp (at a calibration's speeds a
UR stops in well under that). Kicks go at ``KICKS_PER_PERIOD`` per watchdog period (every 25 ms
at 4 Hz), so a thread delayed by up to ~0.2 s does not stop a healthy run. On a machine so
loaded that the process is not scheduled for 0.25 s the controller stops the program: a safe
failure, reported as such (``--resume`` continues).

ur_rtde 1.6.5's destructors sleep 0.5 s holding the GIL: an interface destroyed while the
watchdog runs starves the kicker and stops the program. The driver destroys them only after
the program has stopped (``UrLinks.close``), and other ur_rtde clients (``cellcal robot
status``) belong in another process.
"""

from __future__ import annotations

import logging
import threading

log = logging.getLogger(__name__)

KICKS_PER_PERIOD = 10
DEFAULT_WATCHDOG_HZ = 4.0


class LockedControl:
    """Every method of the wrapped ``RTDEControlInterface`` called under one lock."""

    def __init__(self, ctl, lock: threading.RLock | None = None) -> None:
        self._ctl = ctl
        self.lock = lock or threading.RLock()

    @property
    def raw(self):
        return self._ctl

    def __getattr__(self, name):
        attr = getattr(self._ctl, name)
        if not callable(attr):
            return attr
        lock = self.lock

        def call(*args, **kwargs):
            with lock:
                return attr(*args, **kwargs)
        return call


def control_up(ctl: LockedControl) -> bool:
    """ur_rtde's own view of the control link (a getter: read without the lock, which a call
    on a dying link may hold)."""
    try:
        return bool(ctl.raw.isConnected())
    except Exception:  # noqa: BLE001 - an interface being torn down is not up
        return False


class Kicker:
    """``Kicker(locked_ctl, playing, min_hz)``: ``start()`` / ``stop()``. ``playing()`` says
    whether the program plays (no kick otherwise: ur_rtde would complain on stderr)."""

    def __init__(self, ctl: LockedControl, playing, min_hz: float) -> None:
        self.ctl, self.playing = ctl, playing
        self.min_hz = float(min_hz)
        self.period_s = 1.0 / (self.min_hz * KICKS_PER_PERIOD)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="ur-watchdog-kicker")
        self.kicks = 0

    def start(self) -> "Kicker":
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            try:
                ctl = self.ctl
                if ctl is not None and self.playing():
                    ctl.kickWatchdog()
                    self.kicks += 1
            except Exception as e:  # noqa: BLE001 - the driver sees a lost link itself
                log.debug("watchdog kick failed: %s", e)

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(1.0)
        self.ctl = None        # no reference cycle keeps ur_rtde's interface alive
