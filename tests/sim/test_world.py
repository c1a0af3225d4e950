"""The simulated world and its mock drivers: truth, noise, faults, protocol conformance."""

import numpy as np
import pytest

from cellcal.config import load_cell
from cellcal.drivers.sim.robot import SimRobot
from cellcal.drivers.sim.sensor import SimSensor
from cellcal.drivers.sim.world import SimWorld
from cellcal.errors import DeviceError, DeviceTimeout
from cellcal.geometry import Pose
from cellcal.protocols import Robot, Sensor
from cellcal.references import reference_from_dict


def _cell(cells_dir, name, **sim):
    cell = load_cell(cells_dir / f"{name}.yaml")
    if sim:
        cell = cell.model_copy(update={"simulation": cell.simulation.model_copy(update=sim)})
    return cell


def _quiet(cell, repeat_m=0.0, repeat_rad=0.0, noise=0.0):
    return cell.model_copy(update={
        "robot": cell.robot.model_copy(update={"repeatability_m": repeat_m,
                                                "repeatability_rad": repeat_rad}),
        "sensor": cell.sensor.model_copy(update={"noise_m": noise}),
        "simulation": cell.simulation.model_copy(update={"spike_rate": 0.0, "dropout_rate": 0.0,
                                                         "quantum_m": 0.0})})


def _home(cell):
    from cellcal.kinematics import UrArm
    return UrArm(cell.robot.model).fk(cell.home.q)


def _on_reference(world, T_bf, pts):
    """Distances of sensor-frame points to the true reference seen from ``T_bf``."""
    T_sensor_carrier = world.T_sensor_reference_frame(T_bf)
    return world.reference.transformed(T_sensor_carrier).distance(pts)


@pytest.mark.parametrize("name", ["stripe-plane", "point-sphere", "cell-stripe-plane"])
def test_noise_free_points_lie_on_the_true_reference(cells_dir, name):
    cell = _quiet(_cell(cells_dir, name))
    world = SimWorld.from_cell(cell, seed=0)
    assert world.mount == cell.mount
    assert np.allclose(world.sensor_pose.as_ur(), cell.simulation.sensor_pose)
    T = _home(cell)
    pts = world.measure(T)
    assert len(pts) >= 1
    assert np.allclose(_on_reference(world, T, pts), 0, atol=1e-12)
    # and not on the nominal (CAD) one: the truth is a few mm off
    nominal = reference_from_dict(cell.reference.model_dump())
    X0 = Pose.from_ur(cell.tool.initial)
    T_sc = (T @ X0).inverse() if cell.mount == "flange" else X0.inverse() @ T
    assert np.max(np.abs(nominal.transformed(T_sc).distance(pts))) > 2e-4


def test_seeded_and_noisy_along_the_rays(cells_dir):
    cell = _quiet(_cell(cells_dir, "stripe-plane"), noise=1e-4)
    T = _home(cell)
    a = SimWorld.from_cell(cell, seed=5).measure(T)
    b = SimWorld.from_cell(cell, seed=5).measure(T)
    c = SimWorld.from_cell(cell, seed=6).measure(T)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    w = SimWorld.from_cell(cell, seed=1)
    d = np.concatenate([_on_reference(w, T, w.measure(T)) for _ in range(100)])
    # noise is along each ray: the normal distance is noise * cos(incidence) ~ 0.95 sigma
    assert 0.8e-4 < np.std(d) < 1.1e-4
    # every point still on its beam: direction from the origin matches a ray
    p = w.measure(T)
    unit = p / np.linalg.norm(p, axis=1, keepdims=True)
    assert np.allclose(np.max(unit @ w.rays.directions.T, axis=1), 1.0)


def test_dropouts_spikes_and_quantisation(cells_dir):
    cell = _quiet(_cell(cells_dir, "stripe-plane"))
    T = _home(cell)
    full = len(SimWorld.from_cell(cell).measure(T))
    drop = cell.model_copy(update={"simulation": cell.simulation.model_copy(
        update={"dropout_rate": 0.5})})
    w = SimWorld.from_cell(drop, seed=2)
    counts = [len(w.measure(T)) for _ in range(200)]
    assert 0.4 * full < np.mean(counts) < 0.6 * full
    spiky = cell.model_copy(update={"simulation": cell.simulation.model_copy(
        update={"spike_rate": 0.1})})
    w = SimWorld.from_cell(spiky, seed=2)
    d = np.abs(np.concatenate([_on_reference(w, T, w.measure(T)) for _ in range(100)]))
    frac = np.mean(d > 1e-3)
    assert 0.05 < frac < 0.15 and d.max() < 0.021
    quant = cell.model_copy(update={"simulation": cell.simulation.model_copy(
        update={"quantum_m": 1e-4})})
    p = SimWorld.from_cell(quant).measure(T)
    assert np.allclose(p / 1e-4, np.round(p / 1e-4), atol=1e-6)


def test_out_of_range_gives_no_points(cells_dir):
    cell = _quiet(_cell(cells_dir, "point-sphere"))
    w = SimWorld.from_cell(cell)
    T = _home(cell)
    assert len(w.measure(Pose(T.R, T.t + [0, 0, 0.3]))) == 0      # too far up
    assert len(w.measure(Pose(T.R, T.t + [0.1, 0, 0]))) == 0      # beside the ball


def test_cell_mount_reference_rides_on_the_flange(cells_dir):
    cell = _quiet(_cell(cells_dir, "cell-stripe-plane"))
    w = SimWorld.from_cell(cell)
    T = _home(cell)
    a = w.measure(T)
    b = w.measure(Pose(T.R, T.t + [0, 0, 0.01]))          # lift the plate 10 mm
    assert len(a) == len(b) and np.allclose(b[:, 2] - a[:, 2], 0.01, atol=1e-3)


def test_without_simulation_section_the_nominal_is_the_truth(cells_dir):
    cell = _cell(cells_dir, "stripe-plane").model_copy(update={"simulation": None})
    w = SimWorld.from_cell(cell)
    assert np.allclose(w.sensor_pose.as_ur(), cell.tool.initial)
    assert w.truth()["reference"]["offset"] == pytest.approx(cell.reference.offset)


def test_mock_drivers_satisfy_the_protocols(cells_dir):
    cell = _cell(cells_dir, "stripe-plane")
    w = SimWorld.from_cell(cell)
    robot, sensor = SimRobot(w, q_start=cell.home.q), SimSensor(w, "stripe")
    assert isinstance(robot, Robot) and isinstance(sensor, Sensor)
    info = robot.connect()
    assert info.model == "UR5e"
    sensor.connect()
    state = robot.read_state()
    assert np.allclose(state.q, cell.home.q) and state.safety == "normal"
    assert len(sensor.read_points(1.0)) > 3


def test_reported_pose_differs_by_repeatability_and_the_sensor_sees_the_true_one(cells_dir):
    cell = _quiet(_cell(cells_dir, "stripe-plane"), repeat_m=1e-3, repeat_rad=1e-3)
    w = SimWorld.from_cell(cell, seed=3)
    robot = SimRobot(w, q_start=cell.home.q)
    sensor = SimSensor(w, "stripe")
    robot.connect(), sensor.connect()
    errs = []
    for k in range(60):
        q = np.array(cell.home.q) + [0, 0, 0, 0.02 * np.sin(k), 0.02 * np.cos(k), 0.01 * k]
        state = robot.move_j(q, 0.5, 1.0)
        assert np.allclose(state.T_base_flange.as_matrix(), robot.arm.fk(q).as_matrix())
        true = w.T_base_flange_true
        errs.append(true.t - state.T_base_flange.t)
        pts = sensor.read_points(1.0)
        assert np.allclose(_on_reference(w, true, pts), 0, atol=1e-12)
        assert np.max(np.abs(_on_reference(w, state.T_base_flange, pts))) > 1e-5
    assert 0.7e-3 < np.std(np.array(errs)) < 1.3e-3


def test_move_l_reaches_the_target_and_refuses_the_unreachable(cells_dir):
    cell = _quiet(_cell(cells_dir, "stripe-plane"))
    w = SimWorld.from_cell(cell)
    robot = SimRobot(w, q_start=cell.home.q)
    with pytest.raises(DeviceError, match="not connected"):
        robot.move_j(cell.home.q, 0.5, 1.0)
    robot.connect()
    T = _home(cell)
    target = Pose(T.R, T.t + [0.05, 0.02, -0.03])
    state = robot.move_l(target, 0.1, 0.5)
    assert np.allclose(state.T_base_flange.t, target.t, atol=1e-9)
    assert robot.moves == 1
    with pytest.raises(DeviceError, match="out of reach"):
        robot.move_l(Pose(T.R, [3.0, 0, 0.5]), 0.1, 0.5)
    with pytest.raises(DeviceError, match="outside the limits"):
        robot.move_j([7.0, 0, 0, 0, 0, 0], 0.5, 1.0)
    robot.stop()   # never raises


def test_sensor_averaging_and_timeout(cells_dir):
    cell = _quiet(_cell(cells_dir, "stripe-plane"), noise=1e-4)
    w = SimWorld.from_cell(cell, seed=1)
    robot = SimRobot(w, q_start=cell.home.q)
    single = SimSensor(w, "stripe")
    avg = SimSensor(w, "stripe", averaging=16)
    single.connect(), avg.connect()
    T = w.T_base_flange_true
    d1 = np.concatenate([_on_reference(w, T, single.read_points(1)) for _ in range(20)])
    d16 = np.concatenate([_on_reference(w, T, avg.read_points(1)) for _ in range(20)])
    assert np.std(d16) < 0.4 * np.std(d1)
    failing = SimSensor(w, "stripe", name="sim stripe", fail_after=1)
    failing.connect()
    failing.read_points(0.5)
    with pytest.raises(DeviceTimeout, match="sim stripe.*0.5 s"):
        failing.read_points(0.5)
    assert robot is not None
