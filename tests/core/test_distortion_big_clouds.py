"""Many points a pose on a plane (the per-pose moments' path): the distortion test raises
nothing on clean data and still names a real scale error.

A signature taken at the measured point holds the residual itself (a cloud's three scale
signatures add up to ``g . p = r - const``), so a scale's score grew with the points a pose while
what tells a distortion shared by every pose from the robot's per-pose error is bounded by the
poses: every clean 40 x 10,000 cloud was reported as a depth scale of about 0.2 % at 8 sigma
(and an x scale of a few % that "moved the result by 160 sigma"). Noise as the audit's: 0.03 mm
sensor, 0.03 mm / 0.01 deg robot.
"""

import numpy as np
import pytest

import cellcal.distortion as distortion
from cellcal.geometry import Pose
from cellcal.model import Batch, Problem, State, evaluate, point_gradient_sensor
from cellcal.noise import NoiseModel
from cellcal.solver import solve
from synthetic import make_dataset

NOISE = NoiseModel(3e-5, 3e-5, np.radians(0.01))


def _data(kind="cloud", n_poses=40, n_points=10000, seed=0, scale=(1.0, 1.0, 1.0), **kw):
    """A synthetic plane dataset whose sensor reads each axis ``scale`` times too long."""
    ds = make_dataset(kind=kind, reference="plane", n_poses=n_poses, n_points=n_points,
                      seed=seed, noise=NOISE, **kw)
    for s in ds.samples:
        s.points = s.points * np.asarray(scale)
    return ds


def _no_distortion(res) -> bool:
    return res.sensor_distortions == [] and \
        not any("the sensor model looks wrong" in w for w in res.warnings)


# each of these raised a distortion before (seeds chosen among those that did)
@pytest.mark.parametrize("n_poses, n_points, seed", [
    (40, 10000, 0), (40, 10000, 1), (40, 10000, 2), (20, 2500, 302), (20, 2500, 309),
    (20, 2500, 336)])
def test_a_clean_big_cloud_raises_no_distortion(n_poses, n_points, seed):
    res = solve(_data(n_poses=n_poses, n_points=n_points, seed=seed))
    assert res.exit_code == 0
    assert _no_distortion(res), [(d["name"], d["z"]) for d in res.sensor_distortions]


@pytest.mark.parametrize("seed", [0, 3])
def test_a_clean_long_stripe_raises_no_distortion(seed):
    """The same for a laser line of 2,000 points (a depth scale at 6 sigma before)."""
    res = solve(_data("stripe", n_poses=40, n_points=2000, seed=seed))
    assert _no_distortion(res), [(d["name"], d["z"]) for d in res.sensor_distortions]


def test_the_signatures_do_not_move_with_the_residual():
    """Off the solution by a millimetre and a tenth of a degree, the three scale signatures of
    a cloud add up to one constant a pose (the plane's distance in the sensor frame, ``g . p
    - r``) however the residuals spread."""
    ds = _data(n_poses=5, n_points=400)
    problem = Problem.from_header(ds.header)
    batch = Batch.from_samples(ds.header.mount, ds.samples)
    X = Pose.from_ur(ds.header.truth["sensor_pose"]) @ Pose.exp(
        np.array([1e-3, -5e-4, 8e-4, 2e-3, -1e-3, 1.5e-3]))
    state = State(X, ds.header.reference)
    r = evaluate(problem, batch, state)[0]
    g = point_gradient_sensor(batch, state)
    names, S = distortion._signatures(batch, g, r, "cloud")
    assert len(names) == 3
    total, m = S.sum(axis=-1), batch.mask
    for i in range(len(total)):
        spread_r = np.ptp(r[i][m[i]])
        assert spread_r > 1e-4
        assert np.ptp(total[i][m[i]]) < 1e-9 * spread_r
        assert np.allclose(total[i][m[i]], ((g[i] * batch.p_s[i]).sum(-1) - r[i])[m[i]],
                           atol=1e-12)


@pytest.mark.parametrize("n_poses, n_points, axis, factor, name", [
    (40, 10000, 0, 1.005, "a scale error along sensor x"),
    (40, 10000, 1, 1.005, "a scale error along sensor y"),
    (40, 10000, 2, 1.002, "a depth scale error (sensor z)"),
    (20, 2500, 0, 1.005, "a scale error along sensor x"),
    (20, 2500, 2, 1.002, "a depth scale error (sensor z)")])
def test_a_real_scale_in_a_big_cloud_is_named_with_its_size(n_poses, n_points, axis, factor,
                                                            name):
    scale = np.ones(3)
    scale[axis] = factor
    res = solve(_data(n_poses=n_poses, n_points=n_points, seed=5, scale=scale))
    assert [d["name"] for d in res.sensor_distortions] == [name]
    assert -res.sensor_distortions[0]["amplitude"] == pytest.approx(factor - 1.0, rel=0.15)
    assert any("the sensor model looks wrong" in w and name in w for w in res.warnings)


def test_a_real_scale_that_moves_little_is_not_named_as_another():
    """A 0.5 % x scale, significant but moving the result by less than ``SHIFT_LIMIT``: it is
    freed before the others are judged, so the depth scale that imitates part of it is not
    reported in its place (it was: -0.19 % at 6 sigma)."""
    res = solve(_data(seed=2, tilt_deg=45.0, scale=(1.005, 1.0, 1.0)))
    assert all("sensor x" in d["name"] for d in res.sensor_distortions), \
        [(d["name"], d["amplitude"], d["z"]) for d in res.sensor_distortions]


def test_a_distortion_is_judged_on_the_larger_of_its_one_sigmas():
    """The amplitude's one-sigma is the larger of the jackknife's and the model's (its noise
    scaled to what the distortion leaves): on the jackknife's alone, 2.7 times below the
    model's with 15 poses, clean data were told of a depth scale at 8 sigma (an outside
    audit); a distortion that takes most of the misfit away is judged on the noise it leaves."""
    from cellcal.distortion import _most_significant
    noise_alike = {"_i": 0, "amplitude": 8e-4, "std_model": 2.7e-4, "rms_explained": 0.01}
    assert _most_significant([noise_alike], 5.0, lambda i: 1.0e-4) is None
    assert noise_alike["std"] == pytest.approx(2.7e-4 * 0.99)
    real = {"_i": 0, "amplitude": 0.026, "std_model": 5.6e-3, "rms_explained": 0.7}
    assert _most_significant([real], 5.0, lambda i: 2.8e-3) is real
    assert real["z"] == pytest.approx(0.026 / 2.8e-3)
