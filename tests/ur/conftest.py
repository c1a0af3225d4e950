"""Fixtures: a UR emulator process per test module on its own 127.x.y.z address, and a
connected ``UrRobot`` per test (closed afterwards)."""

import time

import numpy as np
import pytest

from cellcal.config import LimitsConfig, WorkspaceBox
from cellcal.drivers.ur.emu_client import EmulatorControl, EmulatorProcess, free_loopback_host
from cellcal.drivers.ur.robot import UrRobot
from cellcal.errors import DeviceError

SPEEDUP = 10.0
HOME_Q = [0.0, -1.3, 1.6, -1.87, -1.57, 0.0]   # the emulator's start joints (rad)
LIMITS = LimitsConfig(speed_m_s=0.25, accel_m_s2=1.0, joint_speed_rad_s=1.0,
                      joint_accel_rad_s2=2.0,
                      workspace=WorkspaceBox(min=[-1.0, -1.0, 0.0], max=[1.0, 1.0, 1.0]))


def free_host() -> str:
    """A loopback address of its own for each emulator (see ``free_loopback_host``)."""
    return free_loopback_host()


def start_emulator(host: str, **kw) -> EmulatorProcess:
    kw.setdefault("speedup", SPEEDUP)
    return EmulatorProcess(host, **kw).start()


def make_robot(host: str, **kw) -> UrRobot:
    kw.setdefault("limits", LIMITS)
    kw.setdefault("move_margin_s", 0.5)
    kw.setdefault("stale_s", 0.3)
    # the watchdog at 1 Hz here: this test machine is shared (2 cores, several suites), and a
    # process not scheduled for 0.25 s would be stopped by the product's 4 Hz; the watchdog's
    # own test (test_ur_safety.py) runs the default in a process of its own
    kw.setdefault("watchdog_hz", 1.0)
    control = kw.pop("control", True)
    robot = UrRobot(host, **kw)
    try:
        robot.connect(control=control)
    except BaseException:
        robot.close()
        raise
    return robot


def wait_until(cond, what: str, timeout_s: float = 30.0):
    """``cond()``'s first true value, polled: the condition decides, the generous time-out
    only ends a test that would otherwise hang."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        value = cond()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f"{what} not reached in {timeout_s:g} s")


def wait_truth(control: EmulatorControl, pred, what: str = "the condition",
               timeout_s: float = 30.0) -> dict:
    """The emulator's truth once ``pred(truth)`` holds (see ``wait_until``). A refused control
    connection (a dropped link coming back) is asked again."""
    def truth_if():
        try:
            truth = control.truth()
        except DeviceError:
            return None
        return truth if pred(truth) else None
    try:
        return wait_until(truth_if, what, timeout_s)
    except AssertionError as e:
        raise AssertionError(f"{e}: {control.truth()['events']}") from None


def wait_sim_time(control: EmulatorControl, seconds: float, since: dict | None = None) -> dict:
    """The truth once the emulator's own simulated time is ``seconds`` past ``since`` (a truth;
    default now): a while of the emulated arm's time, not a wall-clock sleep (a busy machine
    slows the emulator down as much as the test)."""
    t0 = (since or control.truth())["sim_time"]
    return wait_truth(control, lambda t: t["sim_time"] >= t0 + seconds,
                      what=f"{seconds:g} s of emulated time")


def sampled_timestamps(rcv, n: int, poll_s: float = 0.0005,
                       timeout_s: float = 30.0) -> np.ndarray:
    """The first ``n`` distinct RTDE timestamps ur_rtde's ``getTimestamp`` shows, polled: a
    count decides, not a wall-clock window (a busy test thread sees fewer of the packets, never
    other timestamps; the time-out only ends a dead stream). ur_rtde's ``startFileRecording``
    is no record of every packet: it writes one packet twice and skips the next."""
    stamps: list[float] = []
    t_end = time.monotonic() + timeout_s
    while len(stamps) < n:
        assert time.monotonic() < t_end, f"{len(stamps)} of {n} RTDE timestamps in {timeout_s:g} s"
        ts = rcv.getTimestamp()
        if not stamps or ts != stamps[-1]:
            stamps.append(ts)
        time.sleep(poll_s)
    return np.array(stamps)


@pytest.fixture
def control(emulator) -> EmulatorControl:
    c = EmulatorControl(emulator.host)
    c.clear()
    return c


@pytest.fixture
def robot(emulator, control):
    r = make_robot(emulator.host)
    r.move_j(HOME_Q, 1.0, 2.0)              # each test starts from the same pose
    yield r
    r.close()
    print("emulator events:", control.truth()["events"])
