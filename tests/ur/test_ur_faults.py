"""Each emulator fault ends in its clear error, with the robot stopped (real ur_rtde client)."""

import re
import _thread
import signal
import threading
import time

import numpy as np
import pytest

from cellcal.drivers.ur.emu_arm import trapezoid
from cellcal.errors import ConnectionLost, DeviceTimeout, RobotFault
from cellcal.geometry import Pose

from conftest import free_host, make_robot, start_emulator, wait_truth, wait_until

HOST = free_host()


@pytest.fixture(scope="module")
def emulator():
    emu = start_emulator(HOST)
    yield emu
    emu.stop()


def _target(robot, dz=-0.1) -> tuple[Pose, Pose]:
    start = robot.read_state().T_base_flange
    return start, Pose(start.R, start.t + [0.0, 0.0, dz])


def _wait_still(control) -> dict:
    """The truth once the emulated arm is at rest (its ports may refuse for a while: drop)."""
    return wait_truth(control, lambda t: not t["moving"], "the emulated arm at rest")


def _part_way(truth, start: Pose, target: Pose) -> bool:
    z = truth["flange_reported"][2]
    return min(start.t[2], target.t[2]) + 1e-3 < z < max(start.t[2], target.t[2]) - 1e-3


@pytest.mark.parametrize("kind,words", [("protective_stop", "protective stop"),
                                        ("emergency_stop", "emergency stop")])
def test_safety_stop_mid_move(emulator, control, robot, kind, words):
    start, target = _target(robot)
    control.fault(kind, at=0.5)
    with pytest.raises(RobotFault, match=words):
        robot.move_l(target, 0.1, 0.5)
    truth = _wait_still(control)
    assert truth["safety"] == kind and _part_way(truth, start, target)
    assert robot.read_state().safety == kind
    # a new connection refuses at once, saying why
    with pytest.raises(RobotFault, match=words):
        make_robot(HOST)


def test_a_move_that_never_finishes_times_out_and_is_stopped(emulator, control, robot):
    start, target = _target(robot, dz=-0.03)        # short: the deadline is in real time
    control.fault("stall", at=0.4)
    t0 = time.monotonic()
    outcome: dict = {}

    def move():
        try:
            outcome["state"] = robot.move_l(target, 0.1, 0.5)
        except BaseException as e:  # noqa: BLE001 - judged below
            outcome["error"] = e

    worker = threading.Thread(target=move, daemon=True)  # a move that never ends fails the
    worker.start()                                       # test instead of hanging it
    worker.join(60)
    assert not worker.is_alive(), "move_l still waits for a move that never finishes"
    err = outcome.get("error")
    assert isinstance(err, DeviceTimeout) and "move_l did not finish within" in str(err), outcome
    assert "it is stopped now" in str(err) and re.search(r"within \d+(\.\d{1,2})? s", str(err))
    # the move's own deadline: 1.5 x its duration at the commanded speed + the margin (0.5 s)
    assert err.seconds == pytest.approx(1.5 * trapezoid(0.03, 0.1, 0.5)[1] + 0.5)
    assert time.monotonic() - t0 >= err.seconds     # not given up before it
    truth = _wait_still(control)
    assert _part_way(truth, start, target) and not truth["stalled"]
    robot.move_l(start, 0.1, 0.5)                   # the robot is usable again


def test_data_that_stops_flowing_is_a_lost_link_and_the_robot_stops(emulator, control, robot):
    start, target = _target(robot)
    control.fault("data_stop", at=0.2)
    # slow: 50 s of emulated motion (5 s of wall time), far longer than noticing the silence
    # (stale_s, 0.3 s) and stopping, however busy the machine
    with pytest.raises(ConnectionLost, match=f"no RTDE data from {HOST}.*stopped through the dash"):
        robot.move_l(target, 0.002, 0.5)
    truth = _wait_still(control)
    assert _part_way(truth, start, target)
    state = robot.read_state()                      # idle: one reconnect, then fresh data
    np.testing.assert_allclose(state.q, control.truth()["q"], atol=1e-12)


def test_connection_dropped_mid_move_reconnects_once_and_stops(emulator, control, robot):
    robot.stop_retry_s = 5.0          # the ports (0.4 s down) surely back within the retries
    start, target = _target(robot)
    control.fault("drop", at=0.2, down_s=0.4)
    with pytest.raises(ConnectionLost, match=f"RTDE link to {HOST}.*lost.*stopped through the"):
        robot.move_l(target, 0.002, 0.5)            # 50 s of emulated motion: stopped mid-way
    truth = _wait_still(control)
    assert _part_way(truth, start, target)


def test_connection_gone_for_good_the_watchdog_stops_the_arm(emulator, control, robot):
    start, target = _target(robot)
    control.fault("drop", at=0.2, down_s=4.0)      # longer than detection + stop_retry_s
    with pytest.raises(ConnectionLost, match=f"{HOST}.*does not answer.*watchdog"):
        robot.move_l(target, 0.005, 0.5)           # 2 s of wall time at speedup 10
    truth = _wait_still(control)
    # nobody could reach the controller, yet the arm did not finish the move: the watchdog
    # (1 Hz in these tests) stopped the program once the kicks stopped arriving
    assert _part_way(truth, start, target), truth["flange_reported"]
    assert truth["watchdog"]["fired_s"] is not None and truth["runtime_state"] == 1


def test_program_stopped_mid_move_and_between_moves(emulator, control, robot):
    start, target = _target(robot)
    control.fault("program_stop", at=0.5)
    with pytest.raises(RobotFault, match="control program stopped"):
        robot.move_l(target, 0.1, 0.5)
    truth = _wait_still(control)
    assert _part_way(truth, start, target) and truth["runtime_state"] == 1
    # between moves the reason names the watchdog too (it stops the program the same way)
    with pytest.raises(RobotFault, match="control program is not running.*RTDE watchdog"):
        robot.move_l(start, 0.1, 0.5)
    assert control.truth()["flange_reported"] == truth["flange_reported"]


def test_not_in_remote_control(emulator, control):
    control.fault("not_remote", at=None)
    with pytest.raises(RobotFault, match="not in remote control"):
        make_robot(HOST)


def test_ctrl_c_during_a_move_stops_the_robot(emulator, control, robot):
    start, target = _target(robot)
    left_move = threading.Event()

    def ctrl_c_mid_move():
        # Ctrl-C once the emulated arm has covered 5 mm of the 100: a condition on the
        # emulator's state, not a wall-clock delay (the move takes 50 s of emulated time)
        try:
            wait_truth(control, lambda t: left_move.is_set()
                       or t["flange_reported"][2] < start.t[2] - 0.005, "5 mm of the move")
        except AssertionError:
            return
        if not left_move.is_set():
            _thread.interrupt_main()

    # Python's own Ctrl-C handler, whatever this process inherited (a job started in the
    # background of a shell ignores SIGINT, and interrupt_main then does nothing)
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    watcher = threading.Thread(target=ctrl_c_mid_move, daemon=True)
    watcher.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            robot.move_l(target, 0.002, 0.5)
    finally:
        left_move.set()
        watcher.join()
        signal.signal(signal.SIGINT, inherited)
    truth = _wait_still(control)
    assert _part_way(truth, start, target)
    # a packet from after the arm came to rest has reached the client: it reads the truth
    rest_ts = truth["rest"]["sim_time"]
    wait_until(lambda: robot._rcv.getTimestamp() > rest_ts, "a packet after the stop")
    np.testing.assert_allclose(robot.read_state().q, truth["q"], atol=1e-12)


def test_status_in_a_protective_stop_shows_what_it_can(emulator, control, capsys):
    import json
    from cellcal.procedures.cli import main as cli_main
    control.fault("protective_stop", at=None)
    assert cli_main(["robot", "status", "--host", HOST, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["safety"] == "protective_stop" and out["tcp_source"] == "RTDE tcp_offset"
    np.testing.assert_allclose(out["q"], control.truth()["q"], atol=1e-12)
    np.testing.assert_allclose(out["flange"], control.truth()["flange_reported"], atol=1e-9)
    assert cli_main(["robot", "status", "--host", HOST]) == 0
    text = capsys.readouterr().out
    assert "safety:  protective_stop" in text and "(mm, deg)" in text


def test_an_unreachable_target_is_refused_by_the_controller(emulator, control, robot):
    q0 = control.truth()["q"]
    start = robot.read_state().T_base_flange
    far = Pose(start.R, np.array([0.95, 0.95, 0.9]))       # inside the box, beyond the reach
    with pytest.raises(RobotFault, match="out of reach"):
        robot.move_l(far, 0.1, 0.5)
    truth = control.truth()
    assert truth["q"] == q0 and truth["runtime_state"] == 1
    assert any("no inverse kinematics" in e for e in truth["events"])
