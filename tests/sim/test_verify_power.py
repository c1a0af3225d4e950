"""Verify plans with stated power: the stated detection limit is checked by simulated verify
runs (simulated world, the shift test on their data), and the false-alarm rate too."""

from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from cellcal import verify_power
from cellcal.config import load_cell
from cellcal.dataset import Dataset, Header, Sample
from cellcal.drivers.sim.world import SimWorld
from cellcal.geometry import Pose, so3_exp
from cellcal.references import reference_from_dict

CELLS = Path(__file__).resolve().parents[2] / "config" / "cells"


def test_lambda_star_by_monte_carlo():
    """Independent of scipy's non-central chi-square: normal draws around a mean of length
    sqrt(lambda*) exceed the 1 % critical value in 95 % of the cases."""
    rng = np.random.default_rng(0)
    for df in (5, 6):
        lam = verify_power.lambda_star(df, 0.01, 0.95)
        z = rng.normal(size=(40000, df))
        z[:, 0] += np.sqrt(lam)
        rate = np.mean((z ** 2).sum(axis=1) > stats.chi2.ppf(0.99, df))
        assert abs(rate - 0.95) < 0.006, (df, rate)


def _run(cell, world, poses, seed):
    world.rng = np.random.default_rng(seed)
    samples = [Sample(T, world.measure(world.settle(T)), id=k) for k, T in enumerate(poses)]
    noise = {"sensor": cell.sensor.noise_m, "robot_position": cell.robot.repeatability_m,
             "robot_orientation": cell.robot.repeatability_rad}
    return Dataset(Header(cell.mount, {"kind": cell.sensor.kind}, world.reference,
                          Pose.from_ur(cell.tool.initial), noise=noise), samples)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stripe-plane", "point-sphere"])
def test_stated_detection_limit_holds_in_simulation(name):
    cell = load_cell(CELLS / f"{name}.yaml")
    plan, lim = verify_power.verify_plan(cell)
    assert len(plan.poses) >= cell.tolerances.verify_poses
    assert lim.meets(cell) and plan.target_met          # tolerances' shift is detected
    text = lim.text()
    assert f"this {len(plan.poses)}-pose verify detects a shift of" in text
    assert "with 95% probability at a 1% false-alarm rate" in text
    X = Pose.from_ur(cell.simulation.sensor_pose)
    ref = reference_from_dict(cell.simulation.reference.model_dump())
    poses = [p.T_base_flange for p in plan.poses]
    world = SimWorld.from_cell(cell, seed=0)
    n = 60

    def rate(shift):
        world.sensor_pose = Pose(X.R @ so3_exp(shift[3:]), X.t + shift[:3])
        return np.mean([verify_power.shift_test(cell, _run(cell, world, poses, 900 + s), X,
                                                ref).detected for s in range(n)])
    assert rate(np.zeros(6)) <= 0.05                              # false alarms ~1 %
    # a shift of 1.3x the limit, along every axis in turn, is caught nearly always
    for axis in (0, 1, 2):
        d = np.zeros(6)
        d[axis] = 1.3 * lim.position_m
        assert rate(d) >= 0.9, axis
    d = np.zeros(6)
    d[3] = 1.3 * lim.orientation_rad
    assert rate(d) >= 0.9
    # and a shift of a third of the limit mostly is not
    d = np.zeros(6)
    d[2] = lim.position_m / 3
    assert rate(d) < 0.5


def test_verify_rows_name_the_limit_and_the_test():
    cell = load_cell(CELLS / "stripe-plane.yaml")
    plan, lim = verify_power.verify_plan(cell, n_poses=6)
    assert len(plan.poses) == 6
    X = Pose.from_ur(cell.simulation.sensor_pose)
    ref = reference_from_dict(cell.simulation.reference.model_dump())
    world = SimWorld.from_cell(cell, seed=0)
    world.sensor_pose = Pose(X.R, X.t + np.array([0, 0, 0.5e-3]))      # a 0.5 mm shift
    ds = _run(cell, world, [p.T_base_flange for p in plan.poses], 1)
    rows = dict(verify_power.verify_rows(cell, verify_power.verify_shift(cell, ds, X, ref)))
    assert "this 6-pose verify detects a shift of" in rows["detection limit"]
    shown_mm = float(rows["estimated shift"].split(" mm")[0])
    assert abs(shown_mm - 0.5) < 0.1
    assert "the sensor has moved" in rows["estimated shift"]
    t = verify_power.shift_test(cell, ds, X, ref)
    assert abs(t.shift_m - 0.5e-3) < 0.1e-3


@pytest.mark.slow
def test_cellcal_verify_prints_the_detection_limit_beside_its_verdict(tmp_path, capsys):
    from cellcal.procedures.cli import main
    text = (CELLS / "stripe-plane.yaml").read_text()
    marker = "  initial: [0.0, 0.060, 0.085, 0.1745, 0.0, 0.0]"
    assert marker in text
    text = text.replace(marker, marker + "\n  calibrated:\n    pose: [0.0023, 0.0628, 0.0817, "
                        "0.2094, -0.0175, 0.0262]\n    time: '2026-12-16T10:00:00Z'\n"
                        "    reference: {kind: plane, normal: [0.002, -0.003, 1.0], "
                        "offset: 0.2012}", 1)
    cell = tmp_path / "cell.yaml"
    cell.write_text(text)
    rc = main(["verify", "--config", str(cell), "--dry-run", "--yes", "--out",
               str(tmp_path / "v")])
    out = " ".join(capsys.readouterr().out.split())
    assert rc == 0
    assert "detection limit" in out and "verify detects a shift of" in out
    assert "estimated shift" in out and "PASS" in out


def test_shift_test_on_a_pivot_uses_the_three_offset_components():
    """A fixed point (sphere of radius 0): the test's information comes from the three
    components of each point's offset, as the solve's; from the distance alone it missed two of
    them and stated a detection limit of 10^150 mm."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))    # tests/: synthetic data
    from synthetic import make_pivot

    from cellcal.noise import NoiseModel

    cell = load_cell(CELLS / "point-sphere.yaml")
    noise = NoiseModel(2e-5, 1e-5, 1e-5)
    detected = []
    for seed in range(10):
        ds = make_pivot(seed=seed)
        X = Pose.from_ur(ds.header.truth["sensor_pose"])
        ref = reference_from_dict(ds.header.truth["reference"])
        still = verify_power.shift_test(cell, ds, X, ref, noise)
        moved = verify_power.shift_test(cell, ds, Pose(X.R, X.t + [0.0, 2e-4, 0.0]), ref, noise)
        assert still.limit.position_m < 1e-4 and still.limit.orientation_rad < np.radians(0.05)
        detected.append((still.detected, moved.detected))
    assert not any(s for s, _ in detected) and all(m for _, m in detected)


def test_the_stored_frames_one_sigma_is_counted_in_the_verdicts_test():
    """A stored frame off by its own one-sigma (stored with it) is not a moved sensor: the
    shift test with that one-sigma counted rejects about as often as its false-alarm rate, the
    test for an exact frame nearly always."""
    cell = load_cell(CELLS / "stripe-plane.yaml")
    plan, _ = verify_power.verify_plan(cell, n_poses=8)
    truth = Pose.from_ur(cell.simulation.sensor_pose)
    ref = reference_from_dict(cell.simulation.reference.model_dump())
    std_m, std_rad = 5e-5, np.radians(0.02)
    stored = np.diag([std_m ** 2] * 3 + [std_rad ** 2] * 3)
    rng = np.random.default_rng(3)
    exact = counted = 0
    runs = 40
    for k in range(runs):
        world = SimWorld.from_cell(cell, seed=k)
        ds = _run(cell, world, [p.T_base_flange for p in plan.poses], 100 + k)
        off = Pose.from_ur(np.r_[rng.normal(0, std_m, 3), 0, 0, 0]) @ Pose.from_ur(
            np.r_[0, 0, 0, rng.normal(0, std_rad, 3)])
        X = Pose(truth.R @ off.R, truth.t + off.t)          # the stored frame's own error
        exact += verify_power.shift_test(cell, ds, X, ref).detected
        counted += verify_power.shift_test(cell, ds, X, ref, stored=stored).detected
    assert exact >= runs * 0.8
    assert counted <= runs * 0.1
