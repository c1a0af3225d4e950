"""What an outside audit of the UR link found (real ur_rtde client against the emulator): a
status read or a refused run ended a program cellcal never started, and a controller that died
mid-move hung the stop for minutes, deaf to Ctrl-C (ur_rtde resends on a lost link without end,
holding the GIL)."""

import re
import threading

import pytest
import rtde_control

from cellcal.drivers.ur.emu_client import EmulatorControl
from conftest import free_host, make_robot, start_emulator, wait_truth

PAUSED, PLAYING = 4, 2


def _pendant_program(host: str) -> tuple:
    """A program of someone else's playing on the controller (ur_rtde's own script, started by
    another client), and the thread that keeps its client alive."""
    ready, done = threading.Event(), threading.Event()
    held = {}

    def hold():
        held["ctl"] = rtde_control.RTDEControlInterface(host)
        ready.set()
        done.wait(60)
    t = threading.Thread(target=hold, daemon=True)
    t.start()
    assert ready.wait(30)
    return t, done, held


@pytest.mark.parametrize("state", ["paused", "reduced"])
def test_a_read_only_session_leaves_a_pendant_program_as_it_was(state):
    host = free_host()
    emu = start_emulator(host)
    try:
        control = EmulatorControl(host)
        t, done, held = _pendant_program(host)
        if state == "paused":
            assert control.dashboard("pause").startswith("Pausing")
            want = PAUSED
        else:
            control.command("emulator fault reduced at=now")
            want = PLAYING
        wait_truth(control, lambda tr: tr["runtime_state"] == want, f"the program {state}")
        robot = make_robot(host, control=False)     # `cellcal robot status`, a device check
        try:
            robot.read_state()
            problems, _ = robot.check_before_motion()
        finally:
            robot.close()
        truth = control.truth()
        assert truth["runtime_state"] == want, truth["events"]
        assert not any("dashboard stop" in e for e in truth["events"])
        if state == "paused":
            assert any("paused" in p and "pendant" in p for p in problems)
        done.set()
        held["ctl"].stopScript()
    finally:
        emu.stop()


DIES_MID_MOVE = """
import os, signal, sys, time
sys.path.insert(0, sys.argv[1])
from conftest import free_host, make_robot, start_emulator
from cellcal.geometry import Pose
host = free_host()
emu = start_emulator(host)
robot = make_robot(host)
start = robot.read_state().T_base_flange
target = Pose(start.R, start.t + [0.0, 0.0, -0.15])
assert robot._ctl.moveL(target.as_ur().tolist(), 0.02, 0.5, True)   # asynchronous
time.sleep(0.5)
os.kill(emu.pid, signal.SIGKILL)                 # the controller is gone mid-move
emu.proc.wait(10)
time.sleep(0.05)                                 # its last packets still look fresh
t0 = time.monotonic()
robot.stop()                                     # never raises; must return
t1 = time.monotonic()
robot.close()
print(f"stop {t1 - t0:.2f} s, close {time.monotonic() - t1:.2f} s")
emu.stop()
"""


def test_a_controller_that_dies_mid_move_does_not_hang_the_stop():
    """In a process of its own: a stop that hangs holds the GIL, nothing in-process could time
    it out."""
    import subprocess
    import sys
    from pathlib import Path
    try:
        out = subprocess.run([sys.executable, "-c", DIES_MID_MOVE, str(Path(__file__).parent)],
                             capture_output=True, text=True, timeout=90)
    except subprocess.TimeoutExpired:
        pytest.fail("the stop (or the close) after the controller died did not return in 90 s")
    assert out.returncode == 0, out.stderr[-2000:]
    found = re.search(r"^stop ([\d.]+) s, close ([\d.]+) s$", out.stdout, re.M)
    assert found, out.stdout[-2000:]
    stop_s, close_s = float(found[1]), float(found[2])
    assert stop_s < 10.0 and close_s < 15.0, out.stdout


def test_reduced_mode_that_came_during_the_run_does_not_refuse_the_write_back():
    """Reduced mode never ends a run that started (README): a run that finished in it had its
    write-back refused as a pre-flight problem (exit 2, nothing written back)."""
    from cellcal.geometry import Pose

    from conftest import HOME_Q
    host = free_host()
    emu = start_emulator(host)
    robot = make_robot(host)
    try:
        robot.move_j(HOME_Q, 1.0, 2.0)
        control = EmulatorControl(host)
        control.command("emulator fault reduced at=now")
        wait_truth(control, lambda tr: tr["safety"] == "reduced", "reduced mode")
        robot.stop()                       # the run is over: the control link is set aside
        tcp = Pose.from_ur([0.01, -0.02, 0.08, 0.0, 0.0, 0.1])
        robot.set_tcp(tcp)                 # opens the control link again: no motion
        assert control.truth()["tcp"] == pytest.approx(tcp.as_ur().tolist(), abs=1e-9)
    finally:
        robot.close()
        emu.stop()


def test_a_polyscope_without_tcp_offset_is_said_at_the_device_check():
    """PolyScope 5.5.0 streams no tcp_offset: calibrate showed the whole plan and only then
    stopped, with no remedy; the device check says it before anything is shown."""
    host = free_host()
    emu = start_emulator(host, extra_args=["--version", "5.5.0.0"])
    robot = make_robot(host, control=False)
    try:
        problems, _ = robot.check_before_motion()
        assert any("tcp_offset" in p and "update PolyScope" in p for p in problems), problems
    finally:
        robot.close()
        emu.stop()
