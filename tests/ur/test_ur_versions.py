"""A CB3 (PolyScope 3.x) emulator at 125 Hz with a fault armed on its command line, and the
``cellcal emulate ur`` command itself."""

import subprocess
import sys

import numpy as np
import pytest
import rtde_receive

from cellcal.errors import RobotFault

from conftest import SPEEDUP, free_host, make_robot, sampled_timestamps, start_emulator


def test_cb3_streams_at_125_hz_and_a_command_line_fault_fires():
    host = free_host()
    emu = start_emulator(host, extra_args=["--version", "3.15.0.106"],
                         faults=["protective_stop@0.5"])
    try:
        robot = make_robot(host)
        try:
            assert robot.info.version == "3.15.0.106" and robot.info.model == "UR5"
            stamps = sampled_timestamps(robot._rcv, 40)
            steps = np.diff(stamps) / SPEEDUP / 0.008       # in 125 Hz periods
            assert steps.min() == pytest.approx(1.0, abs=1e-6)
            np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)  # whole periods
            start = robot.read_state().T_base_flange
            with pytest.raises(RobotFault, match="protective stop"):
                robot.move_l(start @ type(start).from_ur([0, 0, 0.05, 0, 0, 0]), 0.1, 0.5)
        finally:
            robot.close()
    finally:
        emu.stop()


def test_cellcal_emulate_ur_says_where_it_listens():
    host = free_host()
    proc = subprocess.Popen([sys.executable, "-m", "cellcal.procedures.cli", "emulate", "ur",
                             "--host", host, "--speedup", "5"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert f"listening on {host}: RTDE 30004, dashboard 29999, script 30003" in line
        rcv = rtde_receive.RTDEReceiveInterface(host)
        assert rcv.isConnected() and len(rcv.getActualQ()) == 6
        rcv.disconnect()
    finally:
        proc.terminate()
        assert proc.wait(5) == 0


def test_cellcal_emulate_ur_on_an_address_it_cannot_bind():
    out = subprocess.run([sys.executable, "-m", "cellcal.procedures.cli", "emulate", "ur",
                          "--host", "10.254.254.254"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 2
    err = out.stderr.strip().splitlines()
    assert len(err) == 1 and "cannot listen on 10.254.254.254:30004" in err[0]


def test_with_a_cell_the_truth_differs_from_the_report_by_the_repeatability():
    from pathlib import Path

    from cellcal.drivers.ur.emu_client import EmulatorControl
    from cellcal.geometry import Pose

    host = free_host()
    cell = Path(__file__).resolve().parents[2] / "config" / "cells" / "point-sphere.yaml"
    emu = start_emulator(host, extra_args=["--cell", str(cell), "--seed", "5"])
    try:
        robot = make_robot(host)
        control = EmulatorControl(host)
        try:
            errors = []
            start = robot.read_state().T_base_flange
            for k in range(3):
                robot.move_l(Pose(start.R, start.t + [0.0, 0.01 * (k + 1), 0.0]), 0.1, 0.5)
                truth = control.truth()
                reported = Pose.from_ur(truth["flange_reported"])
                errors.append(reported.distance_to(Pose.from_ur(truth["flange_true"]))[0])
            # repeatability 3e-5 m per axis: a few tens of micrometres, never zero
            assert all(1e-7 < e < 3e-4 for e in errors) and len(set(errors)) == 3
        finally:
            robot.close()
    finally:
        emu.stop()
