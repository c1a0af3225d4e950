"""Plans keep their promise: the margin, the fewest poses, held parts, what a point sensor cannot
see, the tour and its time, the noise designed for. Where a prediction is checked, it is
checked against the spread of simulated solves (simulated world + solver), not the planner's
own formulas."""

import re

import numpy as np
import pytest

from cellcal import design, planning, tour
from cellcal.config import load_cell
from cellcal.drivers.sim.plan_check import simulate_plan
from cellcal.errors import PlanError
from cellcal.plan_noise import RobotError, design_noise
from cellcal.procedures.cli import main


def _cell(cells_dir, name):
    return load_cell(cells_dir / f"{name}.yaml")


def _update(cell, section, **kw):
    return cell.model_copy(update={section: getattr(cell, section).model_copy(update=kw)})


@pytest.fixture(scope="module")
def cells():
    from pathlib import Path
    return Path(__file__).resolve().parents[2] / "config" / "cells"


@pytest.mark.slow
def test_margin_plan_is_kept_by_simulated_solves(cells):
    cell = load_cell(cells / "stripe-plane.yaml")
    bare = planning.plan(cell, margin=0.0)
    p = planning.plan(cell)                                     # plan.margin default 15 %
    assert cell.plan.margin == 0.15
    assert p.target_met and len(p.poses) > len(bare.poses)
    target_m, target_rad = 0.05e-3, np.radians(0.02)
    assert max(p.predicted_std_position) <= 0.85 * target_m * (1 + 1e-9)
    assert max(p.predicted_std_orientation) <= 0.85 * target_rad * (1 + 1e-9)
    check = simulate_plan(cell, [pp.T_base_flange for pp in p.poses], seeds=60)
    assert check.solved >= 55
    # the promise: the simulated spread stays within the target, for every component
    assert np.all(check.spread[:3] <= target_m), check.spread
    assert np.all(check.spread[3:] <= target_rad), check.spread
    # and the prediction is honest (not a loose bound): spread 0.6-1.4 x the prediction
    pred = np.array(p.predicted_std_position + p.predicted_std_orientation)
    worst = np.argmax(pred[:3])
    assert 0.6 < check.spread[worst] / pred[worst] < 1.4


def test_fewest_poses_from_the_same_candidates(cells):
    """Without the margin the example cells reach their targets with the issue's counts."""
    cs = load_cell(cells / "cell-stripe-plane.yaml")
    ps = load_cell(cells / "point-sphere.yaml")
    a = planning.plan(cs, margin=0.0)
    b = planning.plan(ps, margin=0.0)
    assert a.target_met and 6 <= len(a.poses) <= 13
    assert b.target_met and 6 <= len(b.poses) <= 18
    # one pose fewer, exchanged as well as the selection can, misses the target
    pool = planning.build_pool(cs)
    t = planning.targets_with_margin(cs, 0.0)
    sel = design.select_fewest(pool.information, pool.problem, t, len(a.poses) - 1,
                               len(a.poses) - 1)
    assert not sel.met and sel.worst > 1.0


def test_margin_is_checked(cells):
    with pytest.raises(PlanError, match="plan.margin"):
        planning.targets_with_margin(load_cell(cells / "stripe-plane.yaml"), 1.2)


@pytest.mark.slow
def test_held_position_is_not_designed_for(cells):
    cell = _update(load_cell(cells / "stripe-plane.yaml"), "plan", hold=["position"])
    p = planning.plan(cell)
    assert p.predicted_std_position == [None, None, None]
    assert p.target_met and p.unobservable == []
    assert max(p.predicted_std_orientation) <= 0.85 * np.radians(0.02) * (1 + 1e-9)
    free = planning.plan(load_cell(cells / "stripe-plane.yaml"))
    assert len(p.poses) <= len(free.poses)
    # the held position starts at the truth; the free orientation's spread keeps the promise
    check = simulate_plan(cell, [pp.T_base_flange for pp in p.poses], seeds=40,
                          hold=["position"])
    assert check.solved >= 36
    assert np.allclose(check.errors[:, :3], 0.0, atol=1e-12)
    assert np.all(check.spread[3:] <= np.radians(0.02)), np.degrees(check.spread[3:])
    # a dataset's hold joins the cell's
    q = planning.plan(load_cell(cells / "stripe-plane.yaml"), hold=["orientation"],
                      n_candidates=600)
    assert q.predicted_std_orientation == [None, None, None]
    assert all(s is not None for s in q.predicted_std_position)


def test_point_sensor_beam_rotation_is_named_not_a_failure(cells, tmp_path, capsys):
    rc = main(["plan", "--config", str(cells / "point-sphere.yaml"), "--out",
               str(tmp_path / "p.json"), "--sim-seeds", "0"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "left open (the sensor kind cannot see it; not a plan failure):" in text
    assert "rotation about the sensor's z axis (the beam)" in text
    assert "unobservable directions:" not in text
    # a stripe sensor has nothing it cannot see: its unobservable directions stay failures
    ps = load_cell(cells / "point-sphere.yaml")
    p = planning.plan(ps, n_candidates=500)
    problem = planning.problem_for(ps)
    assert [planning.blind(problem, u) for u in p.unobservable] == [True]
    stripe = planning.problem_for(_update(ps, "sensor", kind="stripe", points=20))
    assert not planning.blind(stripe, p.unobservable[0])


def test_cli_margin_hold_and_robot_error(cells, tmp_path, capsys):
    rc = main(["plan", "--config", str(cells / "stripe-plane.yaml"), "--out",
               str(tmp_path / "p.json"), "--margin", "0.3", "--hold", "reference",
               "--robot-error-mm", "0.05", "--sim-seeds", "0", "--candidates", "600"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "with a 30% margin: reached" in text
    assert "held at the first guess: reference" in text
    assert "robot 0.0500 mm" in text and "empirical, given with --robot-error-mm" in text
    assert "promises <= 0.035 mm" in text
    m = re.search(r"position +predicted ([0-9.]+) mm, target 0.05 mm", text)
    assert m and float(m.group(1)) <= 0.035 + 1e-4
    rc = main(["plan", "--config", str(cells / "stripe-plane.yaml"), "--margin", "1.5"])
    err = capsys.readouterr().err
    assert rc == 2 and "--margin" in err and len(err.strip().splitlines()) == 1


def test_noise_source_and_a_larger_empirical_robot_error_needs_more_poses(cells):
    cell = load_cell(cells / "stripe-plane.yaml")
    sheet = design_noise(cell)
    assert sheet.robot_source == "data sheet"
    assert sheet.noise.robot_position_m == cell.robot.repeatability_m
    est = RobotError(6e-5, None, "history: 3 calibrations")
    emp = design_noise(cell, est)
    assert emp.robot_source == "history: 3 calibrations" and "history" in emp.text()
    assert emp.noise.robot_position_m == 6e-5
    assert emp.noise.robot_orientation_rad == cell.robot.repeatability_rad
    a = planning.plan(cell, n_candidates=800)
    b = planning.plan(cell, n_candidates=800, robot_error=est)
    assert len(b.poses) > len(a.poses)
    with pytest.raises(ValueError, match="position_m"):
        RobotError(-1.0)


def test_move_time_on_literal_numbers():
    v, a = 0.5, 1.0
    # 1 rad: trapezoid 1/0.5 + 0.5/1 = 2.5 s; 0.1 rad: triangle 2 sqrt(0.1) s
    t = tour.move_time_s(np.zeros((2, 6)), np.array([[1.0, 0, 0, 0, 0, 0],
                                                     [0, 0, 0, -0.1, 0.05, 0]]), v, a)
    assert np.allclose(t, [2.5, 2 * np.sqrt(0.1)])
    pt = tour.plan_time(np.zeros(6), np.array([[1.0, 0, 0, 0, 0, 0]]), v, a, 5, 2)
    assert np.isclose(pt.moves_s, 2.5)
    assert np.isclose(pt.settle_s, 2 * (tour.SETTLE_S + 5 / tour.RTDE_HZ))
    assert np.isclose(pt.reads_s, 2 * 2 * tour.READ_S)


def test_tour_order_is_short(cells):
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, (14, 6))
    home = np.zeros(6)
    order = tour.order_poses(home, q, 0.5, 1.0)
    assert sorted(order) == list(range(14))

    def length(o):
        Q = np.vstack([home, q[o]])
        return float(tour.move_time_s(Q[:-1], Q[1:], 0.5, 1.0).sum())
    random = [length(list(rng.permutation(14))) for _ in range(200)]
    assert length(order) < min(random)
    # the plan's own order is its tour: no shorter by swapping two poses
    cell = load_cell(cells / "stripe-plane.yaml")
    p = planning.plan(cell, n_candidates=600)
    qs = np.array([pp.q for pp in p.poses])
    T0 = planning.plan_time(cell, p).moves_s
    v, a = cell.limits.joint_speed_rad_s, cell.limits.joint_accel_rad_s2
    for i in range(len(qs) - 1):
        s = qs.copy()
        s[[i, i + 1]] = s[[i + 1, i]]
        assert tour.plan_time(p.home.q, s, v, a, 5, 1).moves_s >= T0 - 1e-9


def test_the_simulated_check_uses_the_robot_error_designed_for(cells, tmp_path, capsys):
    # with --robot-error-mm 0.1 the simulation beside the prediction had used the data
    # sheet's 0.03 mm: "predicted 0.0967 mm, simulated 0.0308 mm" (an outside audit)
    rc = main(["plan", "--config", str(cells / "stripe-plane.yaml"), "--out",
               str(tmp_path / "p.json"), "--robot-error-mm", "0.1", "--sim-seeds", "8",
               "--candidates", "600"])
    text = capsys.readouterr().out
    assert rc in (0, 3)
    m = re.search(r"position +predicted ([0-9.]+) mm, simulated ([0-9.]+) mm", text)
    assert m, text
    predicted, simulated = float(m.group(1)), float(m.group(2))
    assert 0.6 * predicted < simulated < 1.6 * predicted, (predicted, simulated)


def test_reached_says_when_the_simulation_contradicts_it():
    # "reached" beside a simulated spread above the promise read as a contradiction (an
    # outside audit); beyond the spread's own sampling error (30 runs: 26 %) it is said so
    from types import SimpleNamespace

    from cellcal.procedures.cli.plan import _simulated_over
    promise = 0.05e-3 * 0.85
    far = SimpleNamespace(solved=30, spread=np.array([1.4 * promise] + [1e-6] * 5))
    near = SimpleNamespace(solved=30, spread=np.array([1.1 * promise] + [1e-6] * 5))
    assert _simulated_over((0.05, 0.02), 0.15, [], False, far) == ["position"]
    assert _simulated_over((0.05, 0.02), 0.15, [], False, near) == []
    assert _simulated_over((0.05, 0.02), 0.15, ["position"], False, far) == []
