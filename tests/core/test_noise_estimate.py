"""The noise estimated from the data (``cellcal.gls.variance_components``) and the jackknife's
leverage correction (``cellcal.empirical``): separate sensor / robot position / robot
orientation parts, not biased by the degrees of freedom the fit takes, an orientation part the
poses cannot see not estimated as none, and one-sigmas from few poses not too small."""

import numpy as np
import pytest

from cellcal import gls
from cellcal.empirical import _calibrated
from cellcal.geometry import Pose
from cellcal.linearization import linearize
from cellcal.model import Batch, Problem, State
from cellcal.noise import NoiseModel
from cellcal.solver import solve
from synthetic import make_dataset, pose_error


def _estimates(noise, seeds, **kw):
    out = []
    for seed in seeds:
        ds = make_dataset(seed=seed, noise=noise, header_noise=False, **kw)
        res = solve(ds, weights="model")
        m = res.model_noise
        out.append([m.sensor_m, m.robot_position_m, m.robot_orientation_rad])
    return np.array(out)


def test_position_and_orientation_noise_estimated_separately():
    # a cloud on a plane sees both; an arm with 3x more orientation than the default ratio
    true = NoiseModel(1e-5, 2e-5, 1e-4)
    est = _estimates(true, range(6), kind="cloud", n_points=25, n_poses=40, tilt_deg=30)
    med = np.median(est, axis=0)
    # the sensor part is its mean along the normal (the synthetic noise lies along the ray)
    assert 0.85 * true.sensor_m < med[0] < 1.1 * true.sensor_m
    assert 0.75 * true.robot_position_m < med[1] < 1.35 * true.robot_position_m
    assert 0.75 * true.robot_orientation_rad < med[2] < 1.35 * true.robot_orientation_rad


def test_robot_position_noise_on_the_papers_setup():
    # 20 stripes on a plane, no orientation noise: the position part within 20 %
    true = NoiseModel(1e-5, 3e-5, 0.0)
    est = _estimates(true, range(100, 110))
    assert 0.8 * true.robot_position_m < np.median(est[:, 1]) < 1.2 * true.robot_position_m


def test_orientation_the_poses_cannot_see_is_not_estimated_as_none():
    # stripes on a plane barely see the orientation part: it is set at half its standard
    # error (well above the 1 urad the history reads as "hit its floor"), not at 0
    est = _estimates(NoiseModel(1e-5, 3e-5, 2e-5), range(200, 204), n_poses=8)
    assert np.all(est[:, 2] > 1e-6)


def test_variance_components_need_points_per_pose():
    # one point per pose cannot separate the sensor from the robot: None, the caller keeps
    # the prior's ratio
    ds = make_dataset(kind="point", reference="sphere", n_poses=30, seed=3)
    problem = Problem.from_header(ds.header)
    batch = Batch.from_samples(ds.header.mount, ds.samples)
    state = State(Pose.from_ur(ds.header.truth["sensor_pose"]), ds.header.reference)
    lin = linearize(problem, batch, state)
    Z1 = lin.grams(batch.mask.astype(float))
    assert gls.variance_components(Z1, batch.mask.sum(axis=1), lin.P, NoiseModel()) is None


def test_jackknife_correction_maps_its_model_expectation_to_the_model_covariance():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(5, 5))
    H = A @ A.T + 5 * np.eye(5)
    B = rng.normal(size=(5, 5))
    E = B @ B.T + np.eye(5)
    np.testing.assert_allclose(_calibrated(E, E, H), np.linalg.inv(H), rtol=1e-8, atol=1e-12)
    # a spread twice the model's expectation stays twice the model covariance
    np.testing.assert_allclose(_calibrated(2 * E, E, H), 2 * np.linalg.inv(H), rtol=1e-8,
                               atol=1e-12)


@pytest.mark.slow
def test_cloud_on_a_plane_one_sigma_neither_too_small_nor_too_large():
    # the Monte Carlo of the solver benchmark, reduced: rms(error / one-sigma) per component,
    # the model's and the one cellcal trusts (the larger of model and jackknife); with the
    # position / orientation split biased by the fit's degrees of freedom the model's z
    # one-sigma was 2.4 times too small
    zm, zl = [], []
    for seed in range(31000, 31040):
        ds = make_dataset(seed=seed, kind="cloud", n_points=25,
                          noise=NoiseModel(1e-5, 3e-5, 2e-5), header_noise=False)
        res = solve(ds)
        _, _, e = pose_error(ds, res.sensor_pose)
        zm.append(e / np.array(res.std_position + res.std_orientation, float))
        zl.append(e / np.array(res.std_position_larger + res.std_orientation_larger, float))
    for z in (zm, zl):
        rms = np.sqrt(np.mean(np.array(z) ** 2, axis=0))
        assert np.all(rms < 1.3) and np.all(rms > 0.7), rms
