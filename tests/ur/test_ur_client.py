"""The real ur_rtde client (through UrRobot and directly) against the emulator process."""

import json
import subprocess
import sys

import numpy as np
import pytest
import rtde_receive

from cellcal.drivers.ur.emu_arm import trapezoid
from cellcal.errors import ConnectionLost, DeviceError
from cellcal.geometry import Pose
from cellcal.procedures.cli import main as cli_main

from conftest import SPEEDUP, free_host, sampled_timestamps, start_emulator, wait_truth

HOST = free_host()


@pytest.fixture(scope="module")
def emulator():
    emu = start_emulator(HOST)
    yield emu
    emu.stop()


def _offset(T: Pose, dp, dw=(0.0, 0.0, 0.0)) -> Pose:
    return Pose(T.R @ Pose.exp([0, 0, 0, *dw]).R, T.t + np.asarray(dp))


def test_connect_reports_model_version_serial(robot):
    assert robot.info.model == "UR5e"
    assert robot.info.version == "5.11.1.108318"
    assert robot.info.serial.isdigit()
    assert robot.name == f"UR5e at {HOST}"


def test_read_state_matches_the_emulator(robot, control):
    state = robot.read_state()
    truth = control.truth()
    np.testing.assert_allclose(state.q, truth["q"], atol=1e-12)
    np.testing.assert_allclose(state.T_base_flange.as_ur(), truth["flange_reported"], atol=1e-9)
    assert state.safety == "normal" and state.speed == 0.0


def test_move_l_takes_finite_time_and_settles_on_target(robot, control):
    start = robot.read_state().T_base_flange
    target = _offset(start, [0.03, -0.04, -0.05], [0.0, 0.05, 0.0])
    t0 = control.truth()["sim_time"]
    state = robot.move_l(target, 0.1, 0.5)
    truth = control.truth()
    d, r = state.T_base_flange.distance_to(target)
    assert d < 1e-6 and r < 1e-6
    assert not truth["moving"] and state.speed == 0.0
    length = np.linalg.norm(target.t - start.t) + 0.1 * 0.05
    assert truth["sim_time"] - t0 >= trapezoid(length, 0.1, 0.5)[1] * 0.99


def test_speed_is_capped_by_the_cell_limits(robot, control):
    start = robot.read_state().T_base_flange
    target = _offset(start, [0.0, 0.1, 0.0])
    t0 = control.truth()["sim_time"]
    robot.move_l(target, 2.0, 20.0)          # limits: 0.25 m/s, 1.0 m/s^2
    assert control.truth()["sim_time"] - t0 >= trapezoid(0.1, 0.25, 1.0)[1] * 0.99
    robot.move_l(start, 0.25, 1.0)


def test_set_tcp_reads_back_and_the_flange_does_not_change(robot, control):
    before = robot.read_state().T_base_flange
    T_flange_tcp = Pose.from_ur([0.01, -0.02, 0.15, 0.1, -0.2, 0.3])
    try:
        robot.set_tcp(T_flange_tcp)
        np.testing.assert_allclose(control.truth()["tcp"], T_flange_tcp.as_ur(), atol=1e-12)
        state = robot.read_state()
        assert state.T_base_flange.distance_to(before)[0] < 1e-9
        np.testing.assert_allclose(state.T_flange_tcp.as_ur(), T_flange_tcp.as_ur(), atol=1e-12)
        # the controller's own TCP pose is the flange carried by the new TCP
        raw = Pose.from_ur(robot._rcv.getActualTCPPose())
        assert raw.distance_to(before @ T_flange_tcp)[0] < 1e-9
        # a flange target is reached with the TCP active
        target = _offset(before, [0.02, 0.0, -0.02])
        robot.move_l(target, 0.1, 0.5)
        assert Pose.from_ur(control.truth()["flange_reported"]).distance_to(target)[0] < 1e-6
    finally:
        robot.set_tcp(Pose.identity())


def test_move_j_reaches_the_joints(robot, control):
    q0 = robot.read_state().q
    q1 = q0 + np.array([0.1, -0.05, 0.08, 0.0, 0.1, -0.2])
    state = robot.move_j(q1, 0.8, 2.0)
    np.testing.assert_allclose(state.q, q1, atol=1e-9)
    robot.move_j(q0, 0.8, 2.0)
    np.testing.assert_allclose(control.truth()["q"], q0, atol=1e-9)


def test_stop_an_async_move_with_the_ur_rtde_client(robot, control):
    ctl = robot._ctl                           # the real rtde_control.RTDEControlInterface
    start = robot.read_state().T_base_flange
    target = _offset(start, [0.0, 0.0, -0.15])
    # slow: 50 s of emulated motion (5 s of wall time at speedup 10); stopped once the emulated
    # arm has covered 5 mm, so the stop lands mid-move however busy the machine is
    assert ctl.moveL(target.as_ur().tolist(), 0.003, 0.5, True)
    wait_truth(control, lambda t: t["flange_reported"][2] < start.t[2] - 0.005,
               "5 mm of the move")
    assert ctl.getAsyncOperationProgress() >= 0
    ctl.stopL(2.0, False)                     # void in ur_rtde: returns None
    truth = control.truth()
    assert not truth["moving"] and ctl.getAsyncOperationProgress() < 0
    z = truth["flange_reported"][2]
    assert start.t[2] - 0.14 < z < start.t[2] - 0.005   # stopped part-way
    robot.move_l(start, 0.25, 1.0)


def test_a_target_outside_the_workspace_is_refused_without_moving(robot, control):
    q0 = control.truth()["q"]
    start = robot.read_state().T_base_flange
    with pytest.raises(DeviceError, match="outside the workspace"):
        robot.move_l(_offset(start, [0.0, 0.0, -1.0]), 0.1, 0.5)
    assert control.truth()["q"] == q0


def test_rtde_rate_and_timestamps(emulator):
    rcv = rtde_receive.RTDEReceiveInterface(HOST)
    try:
        stamps = sampled_timestamps(rcv, 100)
    finally:
        rcv.disconnect()
    steps = np.diff(stamps) / SPEEDUP / 0.002                      # in 500 Hz periods
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)  # stamped in whole periods
    assert steps.min() == pytest.approx(1.0, abs=1e-6)             # a packet per 2 ms period
    # (how many the client sees per wall-clock second depends on the machine's load: see
    # tests/benchmarks/bench_ur.py)


def test_cli_status_json_and_text(emulator, control, capsys):
    assert cli_main(["robot", "status", "--host", HOST, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"flange", "q", "tcp", "model", "version", "serial", "safety",
                        "robot_mode", "program", "speed_fraction", "tcp_source"}
    assert out["serial"] == "20235500042" and out["program"] in ("stopped", "playing")
    assert len(out["flange"]) == 6 and len(out["q"]) == 6 and out["model"] == "UR5e"
    np.testing.assert_allclose(out["q"], control.truth()["q"], atol=1e-12)
    np.testing.assert_allclose(out["flange"], control.truth()["flange_reported"], atol=1e-9)
    assert out["tcp_source"] == "RTDE tcp_offset" and out["serial"] == "20235500042"
    assert cli_main(["robot", "status", "--host", HOST]) == 0
    text = capsys.readouterr().out
    assert f"UR5e at {HOST}" in text and "(mm, deg)" in text and "safety:  normal" in text


def test_status_reads_the_active_tcp_without_touching_a_running_program(robot, control,
                                                                       capsys):
    T_flange_tcp = Pose.from_ur([0.01, -0.02, 0.15, 0.1, -0.2, 0.3])
    try:
        robot.set_tcp(T_flange_tcp)                    # a program runs with this TCP
        moves_before = control.truth()["move_count"]
        events_before = control.truth()["events"]
        # another process, as on a cell (ur_rtde's destructors hold the GIL for 0.5 s, which
        # would starve this process's watchdog kicker)
        done = subprocess.run([sys.executable, "-m", "cellcal.procedures.cli", "robot",
                               "status", "--host", HOST, "--json"], capture_output=True,
                              text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        out = json.loads(done.stdout)
        truth = control.truth()
        # read from RTDE tcp_offset, flange = actual_TCP_pose o inverse(tcp_offset)
        np.testing.assert_allclose(out["tcp"], T_flange_tcp.as_ur(), atol=1e-12)
        np.testing.assert_allclose(out["flange"], truth["flange_reported"], atol=1e-9)
        # nothing uploaded, nothing stopped: the program plays on and still moves the arm
        assert truth["runtime_state"] == 2 and truth["program"] == "rtde_control"
        assert not any("playing" in e or "stopped" in e for e in truth["events"]
                       if e not in events_before)
        start = robot.read_state().T_base_flange
        robot.move_l(_offset(start, [0.0, 0.01, 0.0]), 0.1, 0.5)
        assert control.truth()["move_count"] == moves_before + 1
    finally:
        robot.set_tcp(Pose.identity())


def test_unreachable_host_is_one_line_exit_2(capsys):
    nobody = free_host()                       # nothing listens there
    with pytest.raises(ConnectionLost, match=nobody.replace(".", r"\.")):
        from cellcal.drivers.ur.robot import UrRobot
        UrRobot(nobody).connect()
    assert cli_main(["robot", "status", "--host", nobody]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and nobody in err[0]


def test_recipes_are_negotiated_names_and_frequency(emulator):
    with pytest.raises(RuntimeError, match=r"not found by the controller: \[bogus_variable\]"):
        rtde_receive.RTDEReceiveInterface(HOST, 100.0, ["timestamp", "bogus_variable"])
    rcv = rtde_receive.RTDEReceiveInterface(HOST, 100.0, ["timestamp", "actual_q"])
    try:
        stamps = sampled_timestamps(rcv, 50, poll_s=0.001)
        assert len(rcv.getActualQ()) == 6
    finally:
        rcv.disconnect()
    # 100 Hz asked of a 500 Hz controller: every fifth tick, never more often (a step of more
    # than five is an emulator that woke late and caught up; one on-time run of five shows it)
    ticks = np.diff(stamps) / SPEEDUP / 0.002
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)
    assert ticks.min() == pytest.approx(5.0, abs=1e-6)
