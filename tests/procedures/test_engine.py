"""The engine on the simulated cell: averaged measurements keep their spread, every pose is on
disk as soon as it is finished, and a failure mid-run stops the robot."""

from pathlib import Path

import numpy as np
import pytest

from cellcal.config import load_cell
from cellcal.dataset import DatasetWriter, Header, read_dataset
from cellcal.errors import DeviceTimeout
from cellcal.geometry import Pose
from cellcal.procedures.drivers_factory import open_devices
from cellcal.procedures.engine import Engine
from cellcal.planning import PlannedPose
from cellcal.procedures.steps import measure_poses
from cellcal.references import Plane

CELL = Path(__file__).resolve().parents[2] / "config" / "cells" / "stripe-plane.yaml"


class CountingStops:
    def __init__(self, robot):
        self.robot, self.stops = robot, 0

    def __getattr__(self, name):
        return getattr(self.robot, name)

    def stop(self):
        self.stops += 1
        self.robot.stop()


def make_engine(tmp_path, sensor=None):
    cell = load_cell(CELL)
    dev = open_devices(cell, dry_run=True)
    dev.robot.connect()
    dev.sensor.connect()
    home = dev.robot.read_state().T_base_flange
    poses = [PlannedPose(i, home @ Pose.from_ur([0.005 * i, 0, 0, 0, 0.02 * i, 0]))
             for i in range(4)]
    header = Header("flange", {"kind": "stripe"}, Plane([0, 0, 1], 0), Pose.identity())
    writer = DatasetWriter.create(tmp_path / "run.jsonl", header)
    robot = CountingStops(dev.robot)
    engine = Engine(robot, sensor or dev.sensor, writer, speed_m_s=0.1, accel_m_s2=0.5,
                    joint_speed_rad_s=0.5, joint_accel_rad_s2=1.0)
    return engine, robot, poses, writer


def test_averaged_measurements_keep_their_spread(tmp_path):
    engine, robot, poses, writer = make_engine(tmp_path)
    n = engine.run(measure_poses(poses, set(), averaging=3))
    writer.close()
    assert n == 4 and robot.stops == 1
    ds = read_dataset(tmp_path / "run.jsonl")
    assert [s.id for s in ds.samples] == [0, 1, 2, 3]
    for s in ds.samples:
        assert len(s.points) > 0
        assert s.extra["reads"] == 3 and s.extra["spread_m"] >= 0


def test_a_sensor_that_fails_mid_run_stops_the_robot_and_keeps_the_poses(tmp_path):
    cell = load_cell(CELL)
    inner = open_devices(cell, dry_run=True).sensor
    inner.connect()
    calls = {"n": 0}

    class FailingSensor:
        name, kind = "flaky", "stripe"

        def connect(self):
            inner.connect()

        def close(self):
            pass

        def read_points(self, timeout_s):
            calls["n"] += 1
            if calls["n"] > 2:
                raise DeviceTimeout("flaky on /dev/null", timeout_s)
            return inner.read_points(timeout_s)

    engine, robot, poses, writer = make_engine(tmp_path, FailingSensor())
    with pytest.raises(DeviceTimeout, match="flaky"):
        engine.run(measure_poses(poses, set()))
    writer.close()
    assert robot.stops == 1
    assert [s.id for s in read_dataset(tmp_path / "run.jsonl").samples] == [0, 1]
    assert np.isfinite(read_dataset(tmp_path / "run.jsonl").samples[0].points).all()


def test_an_unreachable_pose_is_thrown_into_the_procedure_and_skipped(tmp_path):
    engine, robot, poses, writer = make_engine(tmp_path)
    far = PlannedPose(9, Pose.from_ur([3.0, 0.0, 0.5, 0.0, 3.14159, 0.0]))   # out of reach
    skipped: list = []
    n = engine.run(measure_poses([poses[0], far, poses[1]], set(), skipped=skipped))
    writer.close()
    assert n == 2 and robot.stops == 1
    assert [s.id for s in read_dataset(tmp_path / "run.jsonl").samples] == [0, 1]
    assert skipped and skipped[0][0] == 9 and "out of reach" in skipped[0][1]


def test_steps_go_through_the_table_and_observers_see_each_step(tmp_path):
    engine, robot, poses, writer = make_engine(tmp_path)
    seen = []

    class Observer:
        def step_done(self, step, result):
            seen.append(type(step).__name__)

        def close(self):
            seen.append("closed")

    engine.run(measure_poses(poses[:1], set()), observers=[Observer()])
    writer.close()
    assert seen == ["Move", "Settle", "Measure", "Record", "closed"]

    def unknown():
        yield object()
    with pytest.raises(TypeError, match="does not know the step"):
        engine.run(unknown())


def test_a_simulated_averaging_sensor_records_spread_and_read_counts(tmp_path):
    import yaml

    data = yaml.safe_load(CELL.read_text())
    data["sensor"]["averaging"] = 4
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data))
    dev = open_devices(load_cell(path), dry_run=True)
    dev.robot.connect()
    dev.sensor.connect()
    header = Header("flange", {"kind": "stripe"}, Plane([0, 0, 1], 0), Pose.identity())
    writer = DatasetWriter.create(tmp_path / "avg.jsonl", header)
    home = dev.robot.read_state().T_base_flange
    engine = Engine(dev.robot, dev.sensor, writer, speed_m_s=0.1, accel_m_s2=0.5,
                    joint_speed_rad_s=0.5, joint_accel_rad_s2=1.0)
    engine.run(measure_poses([PlannedPose(0, home)], set()))
    writer.close()
    s = read_dataset(tmp_path / "avg.jsonl").samples[0]
    assert s.extra["reads"] == 4 and s.extra["used"] + s.extra["rejected"] <= 4
    assert s.extra["spread_m"] > 0


class InterruptedStops(CountingStops):
    """A robot whose first ``interrupted`` stops are cut short by a signal (as SIGTERM at the
    end of the last pose, an outside audit: the run went on, wrote the tool frame back, exit 0)."""

    def __init__(self, robot, interrupted=1, signal=KeyboardInterrupt):
        super().__init__(robot)
        self.interrupted, self.signal = interrupted, signal

    def stop(self):
        self.stops += 1
        if self.stops <= self.interrupted:
            raise self.signal("terminated")
        self.robot.stop()


@pytest.mark.parametrize("interrupted", [1, 3])
def test_a_signal_while_the_robot_is_stopped_ends_the_run_once_it_is(tmp_path, interrupted):
    """The stop cut short is tried again (three tries in all), and the signal is raised after
    it: nothing the procedure would do after its last step runs, every pose is kept."""
    from cellcal.procedures.cli import Terminated
    engine, robot, poses, writer = make_engine(tmp_path)
    engine.robot = robot = InterruptedStops(robot.robot, interrupted, Terminated)
    after = []

    def procedure():
        n = yield from measure_poses(poses, set(), averaging=1)
        after.append(n)                    # e.g. solving and writing the tool frame back
        return n
    with pytest.raises(Terminated):
        engine.run(procedure())
    writer.close()
    assert robot.stops == min(interrupted + 1, 3)
    assert after == [4]                    # the procedure finished its steps before the stop ...
    assert len(read_dataset(tmp_path / "run.jsonl").samples) == 4
    # ... and the caller, which would write back, never gets its result: the signal is raised


def test_a_signal_during_a_move_is_the_one_raised_not_a_second_one_during_the_stop(tmp_path):
    """Ctrl-C during a move, then SIGTERM during the stop it causes: the Ctrl-C ends the run
    (exit 130, the first signal), and the stop is tried again."""
    from cellcal.procedures.cli import Terminated
    engine, robot, poses, writer = make_engine(tmp_path)
    engine.robot = robot = InterruptedStops(robot.robot, 1, Terminated)
    moves = {"n": 0}

    def interrupted_at_the_third(real):
        def move(*a, **k):
            moves["n"] += 1
            if moves["n"] == 3:
                raise KeyboardInterrupt
            return real(*a, **k)
        return move
    robot.move_j = interrupted_at_the_third(robot.robot.move_j)
    robot.move_l = interrupted_at_the_third(robot.robot.move_l)
    with pytest.raises(KeyboardInterrupt) as caught:
        engine.run(measure_poses(poses, set(), averaging=1))
    writer.close()
    assert not isinstance(caught.value, Terminated)
    assert robot.stops == 2
