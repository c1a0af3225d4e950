"""The header's noise checked against the residuals (``cellcal.noise_check``): a statement the
residuals do not reject is the one used (a few poses' estimate of the robot's noise can be
several times low by chance), one they reject is named per component and which way, and a
noise estimated from few degrees of freedom is said to be uncertain."""

import random

import numpy as np
import pytest

from cellcal import gls
from cellcal.dataset import read_dataset, write_dataset
from cellcal.geometry import Pose
from cellcal.linearization import linearize
from cellcal.local_fit import inlier_grams, local_fit
from cellcal.model import Batch, Problem, State
from cellcal.noise import NoiseModel
from cellcal.solver import solve
from synthetic import add_clutter, make_dataset, pose_error

TRUE = NoiseModel(1e-5, 3e-5, 2e-5)


def test_the_score_test_is_calibrated_when_the_statement_is_true():
    # residuals of fits weighted with the true noise: each component's distance from its
    # statement is a standard normal variable (mean 0, spread 1), over many data sets
    zs = []
    for seed in range(40):
        ds = make_dataset(kind="cloud", n_points=25, n_poses=12, seed=seed, noise=TRUE)
        problem = Problem.from_header(ds.header)
        batch = Batch.from_samples(ds.header.mount, ds.samples)
        state = State(Pose.from_ur(ds.header.truth["sensor_pose"]), ds.header.reference)
        fit = local_fit(problem, batch, state, TRUE, False)
        lin = linearize(problem, batch, fit.state)
        Z1, counts = inlier_grams(batch, lin, TRUE)
        theta, se = gls.minque_step(Z1, counts, lin.P, TRUE)
        theta0 = np.array([TRUE.sensor_m, TRUE.robot_position_m,
                           TRUE.robot_orientation_rad]) ** 2
        zs.append((theta - theta0) / se)
    zs = np.array(zs)
    # the robot parts: exactly as stated; the sensor part is smaller than stated here (the
    # synthetic noise lies along the ray, its part along the surface normal is smaller)
    assert np.all(np.abs(zs[:, 1:].mean(axis=0)) < 0.5), zs.mean(axis=0)
    assert np.all((zs[:, 1:].std(axis=0) > 0.7) & (zs[:, 1:].std(axis=0) < 1.3)), zs.std(axis=0)


@pytest.mark.parametrize("seed", range(6))
def test_a_true_statement_stands_with_few_poses(seed):
    # six poses of a camera on a plane: the estimate of the robot's position noise rests on
    # about two degrees of freedom and came out 3-7 times low in some seeds, which made the
    # one-sigma 3-5 times too small (errors of 6-11 sigma, exit 0): the header's noise, which
    # the residuals do not reject, is now the one used
    ds = make_dataset(kind="cloud", n_points=100, n_poses=6, seed=seed, noise=TRUE)
    res = solve(ds)
    assert res.noise_check["agrees"] is True, res.noise_check
    assert res.weights == "plain" or res.noise == TRUE
    assert res.model_noise == TRUE
    assert not any("header's noise" in w for w in res.warnings)
    assert res.noise_dof is None                   # no estimate is used


def test_few_poses_without_a_statement_say_the_one_sigma_is_uncertain():
    ds = make_dataset(kind="cloud", n_points=100, n_poses=6, seed=1, noise=TRUE,
                      header_noise=False)
    res = solve(ds)
    assert res.noise_dof is not None and res.noise_dof < 5
    assert any(w.startswith("the noise is estimated from 6 poses") for w in res.warnings)
    many = solve(make_dataset(kind="cloud", n_points=100, n_poses=30, seed=1, noise=TRUE,
                              header_noise=False))
    assert many.noise_dof > 5
    assert not any("noise is estimated" in w for w in many.warnings)


def test_six_poses_whose_robot_noise_comes_out_as_none_keep_an_honest_one_sigma():
    # six poses of a stripe without a statement: the robot's part came out as none or near
    # none in some seeds, 81 "degrees of freedom" were reported (the points' less the
    # parameters) and no warning given, and the one-sigma, from the sensor's noise alone, was
    # 4-13 times too small (an outside audit; here 6 % of the components beyond 3 sigma)
    zs, floored = [], 0
    for seed in range(30):
        ds = make_dataset(kind="stripe", n_poses=6, seed=seed, header_noise=False)
        res = solve(ds)
        assert res.exit_code in (0, 3)
        err = pose_error(ds, res.sensor_pose)[2]
        sd = [np.nan if v is None else v for v in res.std_position_larger +
              res.std_orientation_larger]
        zs.append(err / np.array(sd, dtype=float))
        if any("came out below a typical arm's" in w for w in res.warnings):
            floored += 1
            assert res.noise_dof < 5
            assert res.model_noise.robot_position_m >= 3e-5
    zs = np.array(zs)
    assert floored >= 5
    assert np.nanmax(np.abs(zs)) < 4.0, np.nanmax(np.abs(zs))
    assert np.all(np.sqrt(np.nanmean(zs ** 2, axis=0)) < 1.4), np.sqrt(np.nanmean(zs ** 2, 0))


def test_an_optimistic_orientation_statement_is_named():
    # sensor and robot position stated right, the robot's orientation 10 times too small: the
    # total check passed it before (a ratio of 10 unsaid)
    true = NoiseModel(1e-5, 3e-5, 3e-4)
    ds = make_dataset(kind="cloud", reference="sphere", n_points=60, n_poses=20, seed=4,
                      noise=true)
    ds.header.noise = NoiseModel(1e-5, 3e-5, 3e-5).to_dict()
    res = solve(ds)
    assert res.noise_check["agrees"] is False
    # (a sphere's points move alike under a turn and a shift: the position part is named too)
    assert "robot_orientation" in res.noise_check["disagree"]
    assert "sensor" not in res.noise_check["disagree"]
    w = next(w for w in res.warnings if "header's noise" in w)
    assert "robot orientation" in w and "is optimistic" in w


def test_a_pessimistic_robot_statement_is_called_pessimistic():
    # the robot 3 times better than stated, the sensor as stated: the sentence called such a
    # header "optimistic" (its total was compared, not its parts)
    ds = make_dataset(kind="cloud", n_points=25, n_poses=40, seed=5, noise=TRUE)
    ds.header.noise = NoiseModel(1e-5, 9e-5, 2e-5).to_dict()
    res = solve(ds)
    assert "robot_position" in res.noise_check["disagree"]
    assert res.noise_check["z"]["robot_position"] < -3.5
    w = next(w for w in res.warnings if "header's noise" in w)
    assert "is pessimistic" in w and "robot position" in w


def test_the_one_sigma_does_not_depend_on_the_order_of_the_lines(tmp_path):
    # 40 poses: the jackknife's 30 pose groups followed the file's order, and the reported
    # one-sigma moved by up to 23 % when the lines were shuffled
    ds = make_dataset(n_poses=40, seed=6, noise=TRUE)
    a = tmp_path / "a.jsonl"
    write_dataset(a, ds)
    lines = a.read_text().splitlines()
    body = lines[1:]
    random.Random(0).shuffle(body)
    b = tmp_path / "b.jsonl"
    b.write_text("\n".join([lines[0]] + body) + "\n")
    ra, rb = solve(read_dataset(a)), solve(read_dataset(b))
    np.testing.assert_allclose(ra.std_position_empirical, rb.std_position_empirical, rtol=1e-6)
    np.testing.assert_allclose(ra.std_orientation_empirical, rb.std_orientation_empirical,
                               rtol=1e-6)
    np.testing.assert_allclose(ra.std_position_larger, rb.std_position_larger, rtol=1e-6)


def test_a_free_radius_is_not_taken_from_the_background():
    # the radius to be fitted and a background plane behind the sphere in every pose: the
    # per-pose search took the plane (an infinite circle holds more points) and the solve
    # returned a sphere of metres
    ds = add_clutter(make_dataset(reference="sphere", n_points=60, n_poses=15, seed=7,
                                  radius_known=False), 0.6, seed=7)
    res = solve(ds)
    truth = ds.header.truth["reference"]["radius"]
    assert abs(res.reference.radius - truth) < 1e-3, res.reference.radius
    assert pose_error(ds, res.sensor_pose)[0] < 1e-3


def test_a_statement_that_would_reject_good_poses_disagrees():
    # the robot's position stated 5 times too small: under it whole good poses were rejected,
    # and the test on what was left agreed (30 % of the points lost, the header kept)
    ds = make_dataset(kind="cloud", n_points=25, n_poses=20, seed=9,
                      noise=NoiseModel(1e-5, 1.5e-4, 2e-5))
    ds.header.noise = TRUE.to_dict()
    res = solve(ds)
    assert res.noise_check["agrees"] is False
    assert res.rejected_share < 0.05
    assert any("header's noise is optimistic" in w for w in res.warnings)


def test_the_skew_of_a_few_degrees_of_freedom_is_taken_out():
    # chi-square with 2 degrees of freedom: its upper 2.3e-4 quantile over 2 is 8.38, which
    # the plain (ratio - 1) / sqrt(2 / dof) puts at 7.4 standard errors; its tail at 3.5
    from cellcal.noise_check import _skew_free_z
    q = -2.0 * np.log(2.3e-4) / 2.0
    assert abs(_skew_free_z(q, 2.0) - 3.5) < 0.01
    assert abs(_skew_free_z(1.0 + 3.5 * np.sqrt(2 / 1e4), 1e4) - 3.5) < 0.1    # many: Gaussian
    # below the statement the plain form: a one-step estimate at 0 with 6 degrees of freedom
    # is 1.7 standard errors, not the chi-square's 4.2 (which called true headers pessimistic)
    assert abs(_skew_free_z(0.0, 6.0) + np.sqrt(3.0)) < 1e-9


def test_the_one_sigma_of_an_agreeing_statement_is_raised_by_the_residuals_size():
    # a point sensor, the sphere's radius 5 % off: the residuals are larger than the true noise
    # says, but on 15 poses not significantly. The statement weights the fit, and its
    # one-sigma is scaled by the residuals' overall size (the Birge ratio): with the statement
    # alone, a radius 10 % off gave a 6.7 sigma error
    from cellcal.references import Sphere
    ds = make_dataset(kind="point", reference="sphere", n_points=1, n_poses=15, seed=0)
    ref = ds.header.reference
    ds.header.reference = Sphere(ref.center, ref.radius * 1.05, True)
    res = solve(ds)
    nc = res.noise_check
    assert nc["agrees"] is True
    f = np.array(list(nc["one_sigma_noise"].values())) / np.array(list(nc["stated"].values()))
    assert np.allclose(f, f[0]) and f[0] > 1.5                       # one common scale
    given = solve(ds, noise=NoiseModel.from_header(nc["stated"]))   # trusted as given
    s, g = (np.array(r.std_position + r.std_orientation, dtype=float) for r in (res, given))
    ok = np.isfinite(s) & np.isfinite(g)
    assert np.allclose(s[ok], f[0] * g[ok], rtol=0.05)


def test_a_statement_the_residuals_are_smaller_than_is_not_raised():
    ds = make_dataset(n_poses=20, seed=11, noise=TRUE)
    res = solve(ds)
    assert res.noise_check["agrees"] is True
    assert res.noise_check["one_sigma_noise"] == TRUE.to_dict()


@pytest.mark.parametrize("factor", [10.0, 30.0])
def test_a_point_sensors_pessimistic_statement_is_rejected(factor):
    """One point a pose: the common scale below its statement was judged in the plain form,
    which cannot pass 3.5 standard errors on fewer than 24.5 degrees of freedom, so a stated
    noise 10-30 times too large always "agreed" and its one-sigma came out 3-30 times too large
    (an outside audit). Judged on its chi-square lower tail it is rejected, and the one-sigma
    is about the true statement's."""
    ds = make_dataset(kind="point", reference="sphere", n_points=1, n_poses=30, seed=8)
    truth = solve(ds)
    ds.header.noise = {k: v * factor for k, v in ds.header.noise.items()}
    res = solve(ds)
    assert res.noise_check["agrees"] is False and "scale" in res.noise_check["disagree"]
    assert res.noise_check["z"]["scale"] < -3.5
    for a, b in zip(res.std_position_larger, truth.std_position_larger):
        assert b is not None and a is not None and 0.5 < a / b < 2.0


@pytest.mark.parametrize("factor", [10.0, 100.0, 1000.0])
def test_a_far_pessimistic_statement_does_not_lose_the_robot_noise(factor):
    """Started from a statement ten times too large or more, the per-pose model's estimate lost
    the robot's part (0 instead of 20-30 um) and the one-sigma went wrong by up to 2.5 times
    (an outside audit: 5.5 sigma with exit 0). Started from the statement scaled to the plain
    fit's size, it is the estimate the data give without any statement."""
    for seed in range(3):
        ds = make_dataset(kind="stripe", reference="plane", n_poses=20, n_points=40, seed=seed)
        stated = ds.header.noise
        ds.header.noise = None
        free = solve(ds)
        ds.header.noise = {k: v * factor for k, v in stated.items()}
        res = solve(ds)
        assert res.noise_check["agrees"] is False
        assert res.model_noise.robot_position_m == pytest.approx(
            free.model_noise.robot_position_m, rel=0.05)
        assert res.std_position_larger == pytest.approx(free.std_position_larger, rel=0.05)


def test_a_true_statement_is_not_called_pessimistic_by_the_jackknife():
    # the leave-one-pose-out one-sigma below half the model's in some component said "the
    # noise model may be pessimistic" in 10 of 20 ten-pose sets and 4 of 20 twenty-pose sets
    # whose header stated the true noise (an outside audit): one component is below half by
    # chance with few poses; a pessimistic model puts every component there
    said = sum(any("may be pessimistic" in w for w in solve(
        make_dataset(kind="stripe", n_poses=n, seed=seed)).warnings)
        for n in (10, 20) for seed in range(20))
    assert said <= 2, said


def test_a_robot_error_ten_times_the_sensor_noise_is_estimated_not_lost():
    # robot 0.1 mm, sensor 0.01 mm, no statement: the sensor variance, a small difference of
    # large numbers, came out below 0 in the first step of the estimate, which was then given
    # up: the robot's part was estimated as none in 4 of 12 sets (and in 9 of 20 of an outside
    # audit's, whose orientation came out 2-5 times as far off)
    for seed in range(12):
        ds = make_dataset(kind="stripe", n_poses=20, n_points=30, seed=seed,
                          noise=NoiseModel(1e-5, 1e-4, 2e-5), header_noise=False)
        res = solve(ds)
        assert 0.05e-3 < res.model_noise.robot_position_m < 0.2e-3, (seed, res.model_noise)
        assert res.model_noise.sensor_m < 3e-5, (seed, res.model_noise)


def test_the_fit_is_the_minimum_under_the_noise_it_reports():
    # robot 0.1 mm, ten times the sensor's noise, no statement: the per-pose model's fit ran
    # under the noise estimated at the plain fit and reported the one estimated at its end; its
    # rotations were 1.2-1.8 times their one-sigma (rms over 30 sets), where the same noise
    # given gave 0.9. It is refitted under its own estimate until that stays.
    zs = []
    for seed in range(30):
        ds = make_dataset(kind="stripe", n_poses=20, n_points=30, seed=seed,
                          noise=NoiseModel(1e-5, 1e-4, 2e-5), header_noise=False)
        res = solve(ds)
        sd = np.array(res.std_position_larger + res.std_orientation_larger, dtype=float)
        zs.append(pose_error(ds, res.sensor_pose)[2] / sd)
    rms = np.sqrt(np.mean(np.array(zs) ** 2, axis=0))
    assert np.all(rms < 1.3), rms
