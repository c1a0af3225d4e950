"""The UR link as safe as the controller allows (issue 12), real ur_rtde client against the
emulator: stops that hold, the right robot, strict safety words, reduced mode, the slider,
upper registers, no dashboard. Every test ends with the program stopped or playing ur_rtde's
script (never paused: checked after each test)."""

import numpy as np
import pytest

from cellcal.drivers.ur.emu_client import EmulatorControl
from cellcal.errors import ConnectionLost, RobotFault
from cellcal.geometry import Pose

from conftest import HOME_Q, free_host, make_robot, start_emulator, wait_sim_time, wait_truth

HOST = free_host()
PAUSED, STOPPED, PLAYING = 4, 1, 2


@pytest.fixture(scope="module")
def emulator():
    emu = start_emulator(HOST)
    yield emu
    emu.stop()


@pytest.fixture(autouse=True)
def never_left_paused(request):
    yield
    if "emulator" in request.fixturenames:
        truth = EmulatorControl(HOST).truth()
        assert truth["runtime_state"] != PAUSED and not truth["moving"], truth["events"]


def test_a_paused_program_resumes_the_move_when_play_is_pressed(emulator, control, robot):
    """The hazard itself, with ur_rtde alone: after a protective stop the program is paused and
    Play finishes the interrupted move (what cellcal must never leave behind)."""
    start = robot.read_state().T_base_flange
    target = Pose(start.R, start.t + [0.0, 0.0, -0.1])
    control.fault("protective_stop", at=0.3)     # the emulator stops this move at 30 %
    assert robot._ctl.moveL(target.as_ur().tolist(), 0.05, 0.5, True)
    truth = wait_truth(control, lambda t: not t["moving"] and t["safety"] == "protective_stop")
    assert truth["runtime_state"] == PAUSED and truth["paused_move"]
    assert start.t[2] - 0.09 < truth["flange_reported"][2] < start.t[2] - 0.01  # part-way
    control.dashboard("unlock protective stop")
    assert control.dashboard("play") == "Starting program"
    truth = wait_truth(control, lambda t: not t["moving"] and t["runtime_state"] == PLAYING)
    assert abs(truth["flange_reported"][2] - target.t[2]) < 1e-6     # it went all the way
    robot.move_l(start, 0.25, 1.0)


@pytest.mark.parametrize("kind", ["protective_stop", "safeguard_stop", "three_position_stop"])
def test_a_safety_stop_mid_move_ends_the_program_so_play_cannot_resume(emulator, control,
                                                                      robot, kind):
    start = robot.read_state().T_base_flange
    target = Pose(start.R, start.t + [0.0, 0.0, -0.1])
    control.fault(kind, at=0.5)
    with pytest.raises(RobotFault, match="interrupted"):
        robot.move_l(target, 0.1, 0.5)
    truth = control.truth()
    assert truth["safety"] == kind
    assert truth["runtime_state"] == STOPPED and not truth["paused_move"]   # confirmed stopped
    assert any("dashboard stop" in e for e in truth["events"])
    held = truth["flange_reported"]
    control.clear()                                  # the operator clears the stop
    assert control.dashboard("play").startswith("Failed")
    later = wait_sim_time(control, 1.0)              # 1 s of the emulated arm's time later
    assert later["flange_reported"] == held and not later["moving"]


def test_a_fault_at_the_second_move_and_close_leaves_nothing_paused(emulator, control):
    robot = make_robot(HOST)
    try:
        start = robot.read_state().T_base_flange
        control.fault("protective_stop", at=0.5, move=2)
        robot.move_l(Pose(start.R, start.t + [0.0, 0.02, 0.0]), 0.1, 0.5)   # move 1: fine
        with pytest.raises(RobotFault, match="protective stop"):
            robot.move_l(start, 0.1, 0.5)                                  # move 2: stopped
    finally:
        robot.close()
    truth = control.truth()
    assert truth["runtime_state"] == STOPPED and not truth["paused_move"]


def test_the_wrong_model_is_refused_before_anything_opens(emulator, control):
    robot = make_robot(HOST, control=False, expected_model="UR3e", known_serial="20235500099")
    try:
        problems, q = robot.check_before_motion()
        assert any("reports a UR5e" in p and "UR3e" in p for p in problems)
        assert any("serial number 20235500042 differs" in w for w in robot.warnings)
        events = control.truth()["events"]
        with pytest.raises(RobotFault, match="reports a UR5e"):
            robot.move_j(HOME_Q, 0.5, 1.0)
        # nothing was uploaded: the control link never opened
        assert not any("playing" in e for e in control.truth()["events"] if e not in events)
    finally:
        robot.close()


def test_reduced_mode_is_refused_before_the_first_move_never_after(emulator, control):
    control.fault("reduced", at=None)
    strict = make_robot(HOST, control=False)
    try:
        problems, _ = strict.check_before_motion()
        assert any("reduced mode" in p for p in problems)
        with pytest.raises(RobotFault, match="reduced mode"):
            strict.move_j(HOME_Q, 0.5, 1.0)
    finally:
        strict.close()
    control.clear()
    robot = make_robot(HOST)                          # allow_reduced False, normal at start
    try:
        start = robot.read_state().T_base_flange
        robot.move_l(Pose(start.R, start.t + [0.0, 0.02, 0.0]), 0.1, 0.5)
        control.fault("reduced", at=None)              # the run has started: it goes on
        state = robot.move_l(start, 0.1, 0.5)
        assert state.safety == "reduced"
    finally:
        robot.close()
        control.clear()
    lenient = make_robot(HOST, control=False, allow_reduced=True)
    try:
        control.fault("reduced", at=None)
        assert lenient.check_before_motion()[0] == []
    finally:
        lenient.close()
        control.clear()


def test_power_off_and_unknown_states_are_not_safe(emulator, control):
    control.fault("power_off", at=None)
    robot = make_robot(HOST, control=False)
    try:
        problems, _ = robot.check_before_motion()
        assert any("powered off" in p for p in problems)
        assert robot.read_state().safety == "power_off"
    finally:
        robot.close()
        control.clear()


def test_upper_registers_carry_the_commands_and_the_watchdog(emulator, control):
    robot = make_robot(HOST, upper_registers=True)
    try:
        start = robot.read_state().T_base_flange
        robot.move_l(Pose(start.R, start.t + [0.0, 0.02, 0.0]), 0.1, 0.5)
        robot.move_l(start, 0.1, 0.5)
        assert control.truth()["watchdog"]["variable"] == "input_int_register_24"
    finally:
        robot.close()


def test_without_a_dashboard_the_message_says_which_and_what_to_do():
    host = free_host()
    emu = start_emulator(host, extra_args=["--no-dashboard"])
    try:
        with pytest.raises(ConnectionLost, match="dashboard server .* refuses connections: "
                                                 "enable it on the pendant"):
            make_robot(host, control=False)
    finally:
        emu.stop()
    emu = start_emulator(host, extra_args=["--no-dashboard", "--version", "10.7.0.0"])
    try:
        with pytest.raises(ConnectionLost, match="PolyScope X 10.7.0.0: it has no dashboard"):
            make_robot(host, control=False)
    finally:
        emu.stop()


@pytest.mark.slow
def test_a_low_speed_slider_stretches_the_deadline_and_is_reported():
    host = free_host()
    emu = start_emulator(host, speedup=1.0, extra_args=["--slider", "0.3"])
    try:
        robot = make_robot(host, move_margin_s=0.3)
        control = EmulatorControl(host)
        try:
            start = robot.read_state().T_base_flange
            target = Pose(start.R, start.t + [0.0, 0.0, -0.04])
            t0 = control.truth()["clock_s"]
            robot.move_l(target, 0.1, 0.5)        # 0.6 s at full speed, 2 s at 30 %
            took = control.truth()["rest"]["clock_s"] - t0
            assert took > 1.5 * 0.6 + 0.3               # longer than the unscaled deadline
            assert any("speed slider is at 30 %" in w for w in robot.warnings)
            robot.move_l(start, 0.25, 1.0)
        finally:
            robot.close()
    finally:
        emu.stop()


@pytest.mark.slow
def test_steady_pose_is_averaged_and_a_ringing_pose_measured_again():
    host = free_host()
    emu = start_emulator(host, speedup=1.0, extra_args=["--noise-rad", "2e-6", "--ring-rad", "4e-4",
                                           "--ring-hz", "8", "--ring-tau-s", "0.3",
                                           "--seed", "3"])
    try:
        # steadiness by speed alone would pass at once (0.05 rad/s): the spread catches it
        robot = make_robot(host, settle_s=0.0, pose_window_s=0.1, max_pose_spread_m=3e-5,
                           pose_retries=8, settle_speed_rad_s=0.05)
        control = EmulatorControl(host)
        try:
            start = robot.read_state().T_base_flange
            robot.move_j(np.array(HOME_Q) + [0.2, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0, 2.0)
            state = robot.steady_state()
            truth = Pose.from_ur(control.truth()["flange_reported"])
            # the ringing after the move was seen and measured again until it died down
            assert robot.last_pose_tries > 1
            assert robot.last_pose_spread_m <= 3e-5
            avg_err = state.T_base_flange.distance_to(truth)[0]
            assert avg_err < 2e-5
            # until the next move, read_state gives the averaged pose (what the engine records)
            assert robot.read_state().T_base_flange.distance_to(state.T_base_flange)[0] == 0.0
            one = robot._state().T_base_flange.distance_to(truth)[0]
            assert one > 0.0                           # a single packet carries the noise
            robot.move_l(start, 0.1, 0.5)
        finally:
            robot.close()
    finally:
        emu.stop()


def test_load_installation_through_the_dashboard(emulator, control, robot):
    robot.load_installation("cellcal-tcp.installation")
    assert control.truth()["installation"] == "cellcal-tcp.installation"
