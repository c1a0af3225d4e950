"""Held directions stay where the first guess put them, their neighbours' one-sigma says so,
a turn about an unobservable beam is no second solution, and a result that determines
nothing gives the first guess (issue 10, item 7; found by an outside audit)."""

from pathlib import Path

import numpy as np
import pytest

from cellcal.dataset import read_dataset
from cellcal.geometry import Pose
from cellcal.model import Problem, State, local_coordinates, retract
from cellcal.noise import NoiseModel
from cellcal.references import Plane, Sphere
from cellcal.solver import solve
from synthetic import make_dataset, pose_error

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("reference", ["plane", "sphere"])
def test_local_coordinates_invert_retract(reference):
    rng = np.random.default_rng(5)
    problem = Problem("flange", "stripe", reference, radius_free=reference == "sphere")
    for _ in range(20):
        X = Pose.from_ur(np.r_[rng.normal(0, 0.1, 3), rng.normal(0, 1.0, 3)])
        ref = Plane(rng.normal(size=3), 0.3) if reference == "plane" else \
            Sphere(rng.normal(0, 0.2, 3), 0.04, False)
        if reference == "plane":
            ref = Plane(ref.normal / np.linalg.norm(ref.normal), 0.3)
        state = State(X, ref)
        tail = np.r_[rng.normal(0, 0.2, 2), rng.normal(0, 0.01, 1)] if reference == "plane" \
            else rng.normal(0, 0.01, 4)                  # tilts and offset; centre and radius
        dx = np.r_[rng.normal(0, 0.01, 3), rng.normal(0, 0.3, 3), tail]
        target = retract(problem, state, dx)
        back = local_coordinates(problem, state, target)
        again = retract(problem, state, back)
        dp, dr = again.X.distance_to(target.X)
        assert dp < 1e-12 and dr < 1e-9
        if reference == "plane":
            assert np.allclose(again.reference.normal, target.reference.normal, atol=1e-9)
            assert abs(again.reference.offset - target.reference.offset) < 1e-12
        else:
            assert np.allclose(again.reference.center, target.reference.center, atol=1e-12)
            assert abs(again.reference.radius - target.reference.radius) < 1e-12


def test_held_translations_stay_at_an_exact_first_guess():
    """A camera translated only (one flange orientation, 0.01 deg of robot orientation noise):
    the sensor position is held, so from the exact first guess it stays there (it drifted
    12-91 mm as the fit chased the orientation noise), and no rotation is off by more than
    three of its one-sigma."""
    for seed in range(300, 305):
        ds = make_dataset(kind="cloud", seed=seed, n_poses=20, n_points=100,
                          initial_error=(0.0, 0.0), fixed_orientation=True,
                          noise=NoiseModel(2e-5, 3e-5, np.radians(0.01)))
        res = solve(ds)
        assert res.exit_code == 3 and res.std_position_larger == [None] * 3
        assert np.linalg.norm(res.sensor_pose.t - ds.header.initial.t) < 1e-3, seed
        _, _, e = pose_error(ds, res.sensor_pose)
        s = np.array(res.std_orientation_larger, dtype=float)
        assert np.isfinite(s).any() and np.nanmax(np.abs(e[3:] / s)) < 3.0, seed


def test_a_turn_about_the_beam_is_no_second_solution():
    """A point sensor on a sphere with the orientation search: two starts that differ by half a
    turn about the (unobservable) beam are one solution, not exit 4."""
    ds = read_dataset(ROOT / "config" / "datasets" / "point-sphere.jsonl")
    res = solve(ds, global_start=True)
    assert not res.ambiguous and res.exit_code == 3
    assert "beam" in " ".join(d.text for d in res.unobservable)


def test_a_result_that_determines_nothing_is_the_first_guess():
    ds = make_dataset(seed=3, reference="sphere", n_points=60, n_poses=12)
    first = ds.samples[0]
    ds.samples = [type(first)(first.flange, first.points, id=i) for i in range(12)]
    res = solve(ds)
    assert res.determines_nothing
    dp, dr = res.sensor_pose.distance_to(ds.header.initial)
    assert dp == 0.0 and dr == 0.0
    assert np.allclose(res.reference.center, ds.header.reference.center)


@pytest.mark.parametrize("factor", [1.08, 0.92])
def test_a_wrong_sphere_radius_is_named(factor):
    """A 3D camera on a sphere whose stated radius is 8 % off: the warning names the radius
    the points fit (near the true one), not the sensor; the right radius raises nothing."""
    ds = make_dataset(kind="cloud", reference="sphere", n_points=100, n_poses=15, seed=7)
    right = solve(ds)
    assert not any("radius looks wrong" in w for w in right.warnings)
    true_r = ds.header.reference.radius
    ref = ds.header.reference
    ds.header.reference = Sphere(ref.center, true_r * factor, True)
    res = solve(ds)
    named = [w for w in res.warnings if "radius looks wrong" in w]
    assert len(named) == 1
    # no result on a radius the points reject (the pose was several one-sigma off)
    assert res.exit_code == 1 and res.failure.startswith(named[0])
    assert res.std_position_larger == [None] * 3
    assert abs(res.radius_check["fitted_m"] - true_r) < 0.01 * true_r
    assert res.radius_check["stated_m"] == pytest.approx(true_r * factor)
    assert res.radius_check["wrong"]
    assert right.radius_check["wrong"] is False
    from cellcal.config import TolerancesConfig
    from cellcal.procedures.present import judge
    verdict = judge(res.to_spec_dict(), TolerancesConfig(), "cloud")
    assert not verdict.ok and any("radius looks wrong" in p for p in verdict.problems)


@pytest.mark.parametrize("seed", [400, 403, 414])
def test_a_point_sensor_with_three_wild_readings_rejects_them(seed):
    """A laser distance sensor on a plane, 20 poses, three of them reading 10-100 mm long:
    the three are rejected and the rest solves near the truth (from each of these seeds the
    robust fit of all poses was pulled away and determined nothing)."""
    ds = make_dataset(kind="point", reference="plane", n_poses=20, n_points=1, seed=seed,
                      initial_error=(0.002, 2.0))
    rng = np.random.default_rng(seed)
    for i in (2, 9, 15):
        p = ds.samples[i].points
        ds.samples[i].points = p + np.array([0, 0, rng.uniform(0.01, 0.1)]) * np.sign(p[0, 2])
    res = solve(ds)
    assert not res.determines_nothing and res.outliers >= 3
    _, _, e = pose_error(ds, res.sensor_pose)
    s = np.array(res.std_position_larger + res.std_orientation_larger, dtype=float)
    assert np.nanmax(np.abs(e / s)) < 4.0


def test_one_pose_repeated_with_robot_noise_is_named():
    """One flange pose recorded 20 times by a robot with 0.03 mm / 0.01 deg of noise: still
    "the same flange pose" (it was said in 1 of 12 such runs), and nothing determined."""
    ds = make_dataset(seed=5)
    rng = np.random.default_rng(5)
    f0, p0 = ds.samples[0].flange, ds.samples[0].points
    for s in ds.samples:
        turn = Pose.from_ur([0, 0, 0, *rng.normal(0, np.radians(0.01), 3)])
        s.flange = Pose(f0.R @ turn.R, f0.t + rng.normal(0, 3e-5, 3))
        s.points = p0 + rng.normal(0, 1e-5, p0.shape)
    res = solve(ds)
    assert any("are the same flange pose" in w for w in res.warnings)
    assert res.exit_code in (3, 5)


def test_random_point_readings_give_no_pose_with_a_one_sigma():
    """A point sensor whose 20 readings are random: a fit that keeps only a part of them (9 of
    20 left out) is no result with a one-sigma (it was exit 4 with 1-2 mm one-sigmas, 130 mm
    off)."""
    for seed in (60, 61):
        ds = make_dataset(kind="point", reference="plane", n_poses=20, n_points=1, seed=seed,
                          initial_error=(0.005, 5.0), noise=NoiseModel(2e-5, 3e-5,
                                                                       np.radians(0.01)))
        rng = np.random.default_rng(seed)
        d0 = np.mean([s.points[0, 2] for s in ds.samples])
        for s in ds.samples:
            s.points = np.array([[0.0, 0.0, rng.uniform(0.5, 1.5) * d0]])
        res = solve(ds)
        # (1: a sensor noise of centimetres, which no sensor has, gives no result either)
        assert res.exit_code in (1, 3, 5) and not res.ambiguous, seed
        assert res.exit_code != 1 or res.failure.startswith("the flange poses do not fit"), seed
        assert res.std_position_larger == [None] * 3, seed
        assert res.std_orientation_larger == [None] * 3, seed


@pytest.mark.parametrize("seed", [60, 61, 65])
def test_a_translated_stripe_names_no_distortion(seed):
    """A stripe sensor translated only (its position held): a depth scale trades off against
    the held directions without bound, and must not be named (it was, at 60-120 %, moving the
    result by metres)."""
    ds = make_dataset(kind="stripe", seed=seed, n_poses=20, n_points=40,
                      initial_error=(0.005, 5.0), fixed_orientation=True,
                      noise=NoiseModel(2e-5, 3e-5, np.radians(0.01)))
    res = solve(ds)
    assert res.exit_code == 3 and res.sensor_distortions == []
    assert not any("sensor model looks wrong" in w for w in res.warnings)


@pytest.mark.parametrize("seed", [201, 204, 207])
def test_the_rotation_between_two_held_ones_carries_their_product(seed):
    """A stripe translated only, first guess 5 mm / 5 deg off: the rotations about the sensor's
    x and z are held at the first guess, off by a and b; that turns the y component by about
    a b / 2, which its one-sigma must hold (seed 204: 0.13 deg off at 4.5 of a 0.029 deg
    one-sigma)."""
    ds = make_dataset(kind="stripe", seed=seed, n_poses=12, n_points=40,
                      initial_error=(0.005, 5.0), fixed_orientation=True)
    res = solve(ds)
    _, _, e = pose_error(ds, res.sensor_pose)
    s = np.array(res.std_position_larger + res.std_orientation_larger, dtype=float)
    assert np.isfinite(s).any() and np.nanmax(np.abs(e / s)) < 3.5


def _wild_point_set(seed: int):
    """A point sensor on a sphere from a first guess 20 mm / 15 degrees off, 8 of its 40
    readings 10-100 mm off along the beam."""
    ds = make_dataset(kind="point", reference="sphere", n_poses=40, n_points=1, seed=500 + seed,
                      initial_error=(0.02, 15.0), reference_error=(0.02, 0.0))
    rng = np.random.default_rng(seed)
    for i in rng.choice(40, 8, replace=False):
        p = ds.samples[i].points
        ds.samples[i].points = p + np.array([0, 0, rng.uniform(0.01, 0.1)]) * np.sign(p[0, 2])
    return ds


def test_a_rival_that_fits_the_inliers_worse_is_no_second_solution():
    """A point sensor on a sphere, 8 of 40 readings wild: with so many outliers clipped, every
    start's score is about the same; a rival that fits the best's inliers worse than chance
    allows is not called a second solution (it was exit 4)."""
    seed = 25
    ds = _wild_point_set(seed)
    res = solve(ds)
    assert not res.ambiguous and res.exit_code == 3
    _, _, e = pose_error(ds, res.sensor_pose)
    s = np.array(res.std_position_larger + res.std_orientation_larger, dtype=float)
    assert np.nanmax(np.abs(e / s)) < 4.0


@pytest.mark.parametrize("seed", [1, 8, 39])
def test_a_point_sensor_with_a_fifth_of_its_readings_wild_finds_the_clean_fit(seed):
    """8 of 40 readings 10-100 mm off, the first guess 20 mm / 15 degrees off: no start had
    left every wild reading out (a half of the poses hardly ever does), and the fit that bent
    to a few of them came out 4-5 one-sigma off (seeds 8, 39), or determined nothing (1)."""
    ds = _wild_point_set(seed)
    res = solve(ds)
    assert res.exit_code == 3 and "beam" in res.unobservable[0].text
    _, _, e = pose_error(ds, res.sensor_pose)
    s = np.array(res.std_position_larger + res.std_orientation_larger, dtype=float)
    assert np.isfinite(s).sum() == 5 and np.nanmax(np.abs(e / s)) < 3.0


@pytest.mark.parametrize("initial_error", [(0.003, 3.0), (0.010, 5.0)])
def test_a_stripe_turned_about_one_axis_holds_and_says_so(initial_error):
    """A stripe on a plane, the flange turned only about the plane's normal: the fit is exit 3
    (or 4, naming both solutions), never exit 1, and what it gives a one-sigma is within it.
    A fit moved back to the first guess along its held directions, then analysed afresh at
    that state, gave the turns it had not moved a one-sigma (5-14 sigma off); a polish that ran
    along a barely seen direction ended in exit 1 with no other word (an outside audit)."""
    worst = []
    for seed in range(8):
        ds = make_dataset(kind="stripe", reference="plane", tilt_deg=0.0, seed=seed,
                          n_points=100, initial_error=initial_error)
        res = solve(ds)
        assert res.exit_code in (3, 4), (seed, res.exit_code, res.message)
        if res.exit_code == 3:
            _, _, e = pose_error(ds, res.sensor_pose)
            sigma = res.std_position_larger + res.std_orientation_larger
            worst.append(max([abs(e[k]) / s for k, s in enumerate(sigma) if s], default=0.0))
    assert worst and max(worst) < 4.0, worst


@pytest.mark.parametrize("seed", [3, 13])
def test_a_polish_that_runs_along_a_barely_seen_direction_keeps_the_subsample_fit(seed):
    """The same one-axis stripe, the arm's turns three times noisier than its header says: the
    per-pose covariance grows with the sensor's lever arm, and the polish on all points ran
    along a barely seen direction (its cost falling step by step) until its iterations ran out:
    exit 1, "did not converge", and nothing else said. The subsample's converged fit is kept."""
    ds = make_dataset(kind="stripe", reference="plane", tilt_deg=0.0, seed=seed, n_points=160,
                      n_poses=15, initial_error=(0.004, 4.0), noise=NoiseModel(1e-5, 3e-5, 6e-5))
    ds.header.noise = {"sensor": 1e-5, "robot_position": 3e-5, "robot_orientation": 2e-5}
    res = solve(ds)
    assert res.converged and res.exit_code == 3, res.message
    assert res.unobservable


def test_two_fits_apart_only_along_an_unobservable_direction_are_one_solution():
    """Fits 690 mm apart along a translation the data cannot see (and a reference moved with
    it) were named "two distinct solutions" (exit 4, an outside audit): the difference along
    the unobservable directions is taken out before the distance is judged; what is left
    over still counts."""
    from cellcal.candidates import along_the_seen
    from cellcal.observability import Direction
    v = np.array([0.280, 0.064, -0.646])
    v /= np.linalg.norm(v)
    null = [Direction(np.r_[v, 0, 0, 0], v.tolist(), [0.0, 0.0, 0.0], "translation")]
    Y = Pose.from_ur([0.04, -0.02, 0.11, 0.1, -0.2, 0.5])
    X = Pose(Y.R, Y.t + 0.69 * v)
    assert along_the_seen(X, Y, [], 0.2)[0] == pytest.approx(0.69)
    assert along_the_seen(X, Y, null, 0.2)[0] < 1e-12
    off = Pose(Y.R, Y.t + 0.69 * v + [0.0, 0.0, 0.002] - 0.002 * v[2] * v)
    assert along_the_seen(off, Y, null, 0.2)[0] == pytest.approx(0.002 * np.sqrt(1 - v[2] ** 2))


def test_a_fit_that_does_not_converge_names_what_the_poses_barely_see():
    """Exit 1 said only "did not converge within the iteration limit" (an outside audit): where
    the fit holds directions, they are named with what would determine them."""
    from cellcal.local_fit import local_fit
    from cellcal.model import Batch
    from cellcal.refine import _result
    ds = make_dataset(kind="stripe", seed=60, n_poses=20, n_points=40,
                      initial_error=(0.010, 5.0), fixed_orientation=True)
    problem = Problem.from_header(ds.header)
    batch = Batch.from_samples(ds.header.mount, ds.samples).for_reference(ds.header.reference)
    fit = local_fit(problem, batch, State(ds.header.initial, ds.header.reference),
                    NoiseModel(3e-5, 0.0, 0.0), False, max_iter=1)
    assert not fit.converged and fit.obs.unobservable
    res = _result(problem, batch, ds, fit, False)
    assert res.exit_code == 1
    assert "the poses barely see the translation of the sensor" in res.message
    assert "more poses with different tilts about all three axes" in res.message


def test_a_fit_that_keeps_going_is_replaced_by_its_converged_start():
    """The per-pose model's fit (and the polish) may run along what the poses barely see (an
    outside audit: 47 mm in 40 steps, then exit 1): where it has not stopped and its start had,
    the start's minimum is kept, with the noise estimated there."""
    from dataclasses import replace
    from cellcal.local_fit import converged_or_start, local_fit
    from cellcal.model import Batch
    ds = make_dataset(seed=3, n_poses=12)
    problem = Problem.from_header(ds.header)
    batch = Batch.from_samples(ds.header.mount, ds.samples).for_reference(ds.header.reference)
    start = local_fit(problem, batch, State(ds.header.initial, ds.header.reference),
                      NoiseModel(3e-5, 0.0, 0.0), True)
    assert start.converged
    model = NoiseModel(1e-5, 3e-5, 2e-5)
    ran = replace(local_fit(problem, batch, start.state, model, True, max_iter=3),
                  converged=False)
    kept = converged_or_start(problem, batch, ran, start, model, True)
    assert kept.converged and kept.state is start.state and kept.noise != model
    done = local_fit(problem, batch, start.state, model, True)
    assert converged_or_start(problem, batch, done, start, model, True) is done
    unstarted = replace(start, converged=False)
    assert converged_or_start(problem, batch, ran, unstarted, model, True) is ran
