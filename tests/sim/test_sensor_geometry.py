"""Rays of each sensor kind and their hits on planes and spheres, with the measuring range."""

import numpy as np
import pytest

from cellcal.geometry import Pose, so3_exp
from cellcal.references import Plane, Sphere
from cellcal.sensor_geometry import (ideal_points, ideal_points_batch, ray_plane, ray_sphere,
                                     sensor_rays)


def test_point_has_one_beam_along_z():
    r = sensor_rays("point")
    assert len(r) == 1 and np.allclose(r.directions, [[0, 0, 1]]) and np.allclose(r.origins, 0)


def test_stripe_is_a_fan_in_the_xz_plane_spanning_the_fov():
    r = sensor_rays("stripe", 11, 40.0)
    ang = np.degrees(np.arctan2(r.directions[:, 0], r.directions[:, 2]))
    assert np.allclose(r.directions[:, 1], 0)
    assert ang[0] == pytest.approx(-20) and ang[-1] == pytest.approx(20)
    assert np.allclose(np.diff(ang), 4.0)
    assert np.allclose(np.linalg.norm(r.directions, axis=1), 1)


def test_cloud_is_a_square_pinhole_grid():
    r = sensor_rays("cloud", 100, 60.0)
    assert len(r) == 100
    d = r.directions
    tx, ty = d[:, 0] / d[:, 2], d[:, 1] / d[:, 2]
    assert tx.max() == pytest.approx(np.tan(np.radians(30))) and ty.min() == pytest.approx(
        -np.tan(np.radians(30)))
    assert len(np.unique(np.round(tx, 9))) == 10


def test_unknown_kind():
    with pytest.raises(ValueError, match="laser"):
        sensor_rays("laser")


def test_plane_hits_and_range_along_z():
    r = sensor_rays("stripe", 5, 60.0)
    pts = ideal_points(r, Plane([0, 0, 1], 0.2), (0.1, 0.3))
    assert len(pts) == 5 and np.allclose(pts[:, 2], 0.2)
    assert np.allclose(pts[:, 0], 0.2 * np.tan(np.radians([-30, -15, 0, 15, 30])))
    # outer rays are 0.23 m long but only 0.2 deep: the range is along z, so all are kept
    assert len(ideal_points(r, Plane([0, 0, 1], 0.2), (0.1, 0.21))) == 5
    assert len(ideal_points(r, Plane([0, 0, 1], 0.35), (0.1, 0.3))) == 0      # too far
    assert len(ideal_points(r, Plane([0, 0, 1], -0.2), (0.0, 0.3))) == 0      # behind


def test_sphere_near_side_and_misses():
    r = sensor_rays("point")
    pts = ideal_points(r, Sphere([0, 0, 0.3], 0.05), (0.1, 0.5))
    assert np.allclose(pts, [[0, 0, 0.25]])
    assert len(ideal_points(r, Sphere([0.06, 0, 0.3], 0.05), (0.1, 0.5))) == 0
    t = ray_sphere(sensor_rays("stripe", 3, 90.0), np.array([0.0, 0, 0.3]), 0.05)
    assert np.isnan(t[0]) and np.isnan(t[2]) and t[1] == pytest.approx(0.25)


def test_every_hit_lies_on_the_surface():
    r = sensor_rays("cloud", 49, 50.0)
    s = Sphere([0.01, -0.02, 0.2], 0.06)
    pts = ideal_points(r, s, (0.0, 1.0))
    assert len(pts) > 10 and np.allclose(s.distance(pts), 0, atol=1e-12)
    p = Plane([0.2, 0.1, 1.0], 0.25)
    assert np.allclose(p.distance(ideal_points(r, p, (0, 1))), 0, atol=1e-12)


def test_batch_matches_single_poses():
    r = sensor_rays("stripe", 15, 30.0)
    ref = Sphere([0.1, 0.0, 0.0], 0.03)        # in a carrier frame
    rng = np.random.default_rng(3)
    Ts = []
    for _ in range(6):
        T_carrier_sensor = Pose(so3_exp(rng.normal(0, 0.1, 3)), [0.1, 0, -0.2] + rng.normal(
            0, 0.01, 3))
        Ts.append(T_carrier_sensor.inverse().as_matrix())
    pts, ok = ideal_points_batch(r, ref, np.array(Ts), (0.05, 0.5))
    for k, T in enumerate(Ts):
        single = ideal_points(r, ref.transformed(Pose.from_matrix(T)), (0.05, 0.5))
        assert np.allclose(pts[k][ok[k]], single)
    plane = Plane([0, 0, 1], 0.0)
    pts, ok = ideal_points_batch(r, plane, np.array(Ts), (0.05, 0.5))
    assert ok.all() and np.allclose(pts[0], ideal_points(
        r, plane.transformed(Pose.from_matrix(Ts[0])), (0.05, 0.5)))


def test_ray_plane_parallel_gives_nan():
    r = sensor_rays("point")
    assert np.isnan(ray_plane(r, np.array([1.0, 0, 0]), 0.5)[0])
