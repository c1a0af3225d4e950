"""A plane seen in many points: the residual trend test and the distortion test run on each
pose's moments (``cellcal.linearization``), and agree with the same sums over every point."""

import numpy as np
import pytest

import cellcal.diagnostics as diagnostics
import cellcal.distortion as distortion
from cellcal.linearization import AFFINE_MIN_POINTS
from cellcal.model import Batch, Problem, State
from cellcal.noise import NoiseModel
from cellcal.solver import solve
from synthetic import make_dataset


@pytest.fixture(scope="module")
def scaled():
    """60 poses x 400 points of a cloud on a plane, the sensor reading x 0.3 % long."""
    ds = make_dataset(kind="cloud", n_poses=60, n_points=400, seed=21, reference="plane",
                      noise=NoiseModel(1e-5, 3e-5, 2e-5))
    for s in ds.samples:
        s.points[:, 0] *= 1.003
    res = solve(ds)
    problem = Problem.from_header(ds.header)
    batch = Batch.from_samples(ds.header.mount, ds.samples)
    assert batch.n_points >= AFFINE_MIN_POINTS
    return ds, res, problem, batch, State(res.sensor_pose, res.reference)


def test_trend_sums_from_moments_equal_the_sums_over_points(scaled, monkeypatch):
    ds, res, problem, batch, state = scaled
    inliers = res.inliers.copy()
    inliers[:, ::7] = False
    for axes in ([0], [0, 1]):
        fast = diagnostics._trend_sums(problem, batch, state, res.model_noise, inliers, axes)
        with monkeypatch.context() as m:
            m.setattr(diagnostics, "affine", lambda p, b: False)
            slow = diagnostics._trend_sums(problem, batch, state, res.model_noise, inliers, axes)
        for a, b in zip(fast, slow):
            assert np.allclose(a, b, rtol=1e-5, atol=1e-12 * np.abs(b).max())


def test_distortions_from_moments_equal_the_dense_test(scaled, monkeypatch):
    ds, res, problem, batch, state = scaled
    assert res.sensor_distortions[0]["name"] == "a scale error along sensor x"
    assert res.sensor_distortions[0]["amplitude"] == pytest.approx(-0.003, rel=0.1)
    std = res.std_position_larger + res.std_orientation_larger
    fast = distortion.sensor_distortions(problem, batch, state, res.model_noise, res.inliers,
                                         std)
    monkeypatch.setattr(distortion, "affine", lambda p, b: False)
    monkeypatch.setattr(distortion, "MAX_POINTS", 10 ** 9)         # every point, densely
    slow = distortion.sensor_distortions(problem, batch, state, res.model_noise, res.inliers,
                                         std)
    assert [d["name"] for d in fast] == [d["name"] for d in slow]
    for a, b in zip(fast, slow):
        for key in ("amplitude", "std", "z", "effect_m", "rms_explained", "shift_sigmas"):
            assert a[key] == pytest.approx(b[key], rel=1e-5), key
