"""Per-pose segmentation and the solver on simulated scans made like real ones: speckle and a
background plane behind a sphere (70-80 % clutter), a small sphere in view, a plane with a
pocket, poses where nothing is found, a dataset that is all clutter."""

import numpy as np
import pytest

from cellcal.errors import SolveError
from cellcal.geometry import Pose
from cellcal.segment import segment
from cellcal.solver import solve
from synthetic import add_background_cloud, add_clutter, add_pocket, make_dataset, pose_error

SPHERE = dict(reference="sphere", n_points=60, n_poses=15, initial_error=(0.02, 15.0),
              reference_error=(0.02, 0.0))


def within(ds, res, k=4.0):
    _, _, e = pose_error(ds, res.sensor_pose)
    s = np.array(res.std_position_larger + res.std_orientation_larger, dtype=float)
    return np.abs(e / s)


def test_circle_found_among_80_percent_clutter():
    ds = add_clutter(make_dataset(seed=3, **SPHERE), 0.8, seed=1)
    shapes = segment(ds.samples, "stripe", ds.header.reference)
    assert all(s.found and s.shape == "circle" for s in shapes)
    clean = make_dataset(seed=3, **SPHERE)
    X = Pose.from_ur(ds.header.truth["sensor_pose"])
    centre = np.array(ds.header.truth["reference"]["center"])
    radius = ds.header.truth["reference"]["radius"]
    for s, c, shp in zip(ds.samples, clean.samples, shapes):
        kept = np.asarray(s.points)[shp.inliers]
        # nearly every kept point lies on the true sphere (a speckle point next to the arc may
        # stay: the joint fit's weights handle it), and nearly all arc points are kept
        p_base = (s.flange @ X) @ kept
        off = np.abs(np.linalg.norm(p_base - centre, axis=1) - radius) > 2.5e-4
        assert off.sum() <= max(2, 0.1 * len(kept))
        assert shp.inliers.sum() >= 0.9 * len(c.points)


@pytest.mark.parametrize("share", [0.7, 0.8])
def test_sphere_behind_speckle_and_background(share):
    ds = add_clutter(make_dataset(seed=5, **SPHERE), share, seed=2)
    res = solve(ds)
    assert res.exit_code == 0
    assert res.rejected_share > share - 0.05
    assert np.all(within(ds, res) < 4.0)
    assert any("rejected" in w for w in res.warnings)


@pytest.mark.parametrize("seed", [6, 8])
def test_camera_sphere_in_front_of_a_background_plane(seed):
    """A 3D camera: three quarters of every pose's points on a background plane and speckle.
    Before a known radius was sampled by three points (and the refined threshold bounded), a
    third of the poses' searches missed the sphere and grew their threshold until the whole
    pose was an "inlier" (seed 6: 58 mm off, nothing determined)."""
    ds = add_background_cloud(make_dataset(seed=seed, kind="cloud", reference="sphere",
                                           n_points=100, n_poses=15, initial_error=(0.01, 5.0),
                                           reference_error=(0.01, 0.0)), seed=seed + 50)
    shapes = segment(ds.samples, "cloud", ds.header.reference)
    assert all(s.found and s.sigma_m < 1e-4 for s in shapes)
    res = solve(ds)
    assert res.exit_code == 0 and res.rejected_share > 0.7
    assert np.all(within(ds, res) < 4.0)


def test_camera_sphere_on_a_twentieth_of_the_view_is_solved_not_called_clutter():
    """A 100 degree view: the sphere is 4-9 % of each pose's points, 94 % of all points are
    not on it, under the camera's 95 % limit. With 5 % asked of each pose, 7 poses whose
    sphere held 4-5 % were left out, their points counted as clutter, and the set ended as
    mostly clutter (96 %, exit 5; an outside audit). A pose of speckle alone, whose best
    sphere holds a few of its points by chance, is still left out."""
    ds = add_background_cloud(make_dataset(kind="cloud", reference="sphere", n_poses=20,
                                           seed=2), n_rays=1600, fov_deg=100.0, speckle=0.05)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.08, 0.4, 600)
    speckle = np.column_stack([rng.uniform(-1, 1, (600, 2)) * depth[:, None], depth])
    ds.samples.append(type(ds.samples[0])(ds.samples[0].flange, speckle, id="speckle"))
    res = solve(ds)
    assert res.exit_code == 0, res.clutter
    assert [p["id"] for p in res.skipped_poses] == ["speckle"]
    assert 0.9 < res.rejected_share < 0.95
    assert np.all(within(ds, res) < 4.0)


def test_camera_small_sphere_in_a_wide_view_keeps_every_pose():
    """A 50 degree view: the sphere is 15-20 % of each pose's points (some poses under 10 %),
    the rest background plane and speckle. Every pose's sphere is found (three-point samples,
    as many as the share needs, a surface holding 2.5 % of a pose's points and 30 counts) and
    keeps its points: with four-point samples, 600 at most and 10 % asked, poses were left
    out."""
    ds = add_background_cloud(make_dataset(seed=0, kind="cloud", reference="sphere",
                                           n_points=100, n_poses=15, initial_error=(0.01, 5.0),
                                           reference_error=(0.01, 0.0)),
                              speckle=0.05, fov_deg=50.0, seed=50)
    X = Pose.from_ur(ds.header.truth["sensor_pose"])
    centre = np.array(ds.header.truth["reference"]["center"])
    radius = ds.header.truth["reference"]["radius"]
    shapes = segment(ds.samples, "cloud", ds.header.reference)
    for s, shp in zip(ds.samples, shapes):
        p = (s.flange @ X) @ np.asarray(s.points)
        on = np.abs(np.linalg.norm(p - centre, axis=1) - radius) < 1e-4
        assert shp.found and (shp.inliers & on).sum() >= 0.98 * on.sum()
    res = solve(ds)
    assert res.exit_code == 0 and not res.skipped_poses and res.rejected_share > 0.8
    assert np.all(within(ds, res) < 4.0)


def test_small_sphere_in_a_wide_view():
    kw = dict(SPHERE, n_points=240, radius_known=True)
    ds = make_dataset(seed=8, **kw)
    # keep only a small sphere's worth of the arc: the points within 12 mm of the stripe's
    # middle hit; the rest of the field of view is background and speckle
    ds = add_clutter(ds, 0.75, seed=3, fov_deg=60.0)
    res = solve(ds)
    assert res.exit_code == 0 and np.all(within(ds, res) < 4.0)


def test_plane_with_a_pocket():
    ds = add_pocket(make_dataset(seed=4, n_points=40))
    res = solve(ds)
    assert res.exit_code == 0
    assert 0.25 < res.rejected_share < 0.5          # the pocket floor is left out
    err_m, err_rad, _ = pose_error(ds, res.sensor_pose)
    assert err_m < 5e-4 and np.all(within(ds, res) < 4.0)


def test_poses_where_nothing_is_found_are_named_and_left_out():
    ds = add_clutter(make_dataset(seed=6, **SPHERE), 0.75, empty_poses=(2, 7), seed=4)
    res = solve(ds)
    assert {d["id"] for d in res.skipped_poses} == {2, 7}
    assert any("left out" in w and "2, 7" in w for w in res.warnings)
    assert res.exit_code == 0 and np.all(within(ds, res) < 4.0)
    assert res.to_spec_dict()["skipped_poses"][0]["reason"]


def test_all_clutter_is_exit_5_never_a_number():
    ds = add_clutter(make_dataset(seed=6, **SPHERE), 0.8, empty_poses=tuple(range(15)), seed=4)
    try:
        res = solve(ds)
    except SolveError as e:
        assert e.exit_code == 5 and "clutter" in str(e)
        return
    assert res.exit_code == 5 and "mostly clutter" in res.clutter


def test_a_shape_on_too_small_a_share_of_every_pose_is_said_so():
    # every pose shows its arc, on 7 % of its points: "no pose shows the expected circle"
    # and "aim the sensor at the reference" were not true (an outside audit)
    ds = add_clutter(make_dataset(seed=6, **SPHERE), 0.93, seed=4)
    with pytest.raises(SolveError) as e:
        solve(ds)
    assert e.value.exit_code == 5
    text = str(e.value)
    assert "in no pose does the expected circle hold enough of the points" in text
    assert "must hold at least 10.0% of them" in text and "fill more of the view" in text


def test_clean_data_loses_no_point():
    ds = make_dataset(seed=21)
    res = solve(ds)
    assert res.outliers == 0 and res.rejected_share == 0.0 and not res.skipped_poses


@pytest.mark.parametrize("seed", [1, 2])
def test_camera_sphere_a_tenth_of_a_wide_view_is_solved(seed):
    """A 70 degree view of 1,600 rays with 15 % speckle: the sphere holds 5-10 % of each
    pose's points (about 92 % clutter, as a camera over a calibration sphere on a table
    sees it). Samples of a point and its neighbours find every pose's patch (uniform
    three-point samples came up clean 0.07^3 of the time and left 3-8 poses out), and a
    camera's result is not refused as mostly clutter below 95 % (it was exit 5 at 85 %)."""
    ds = add_background_cloud(make_dataset(seed=seed, kind="cloud", reference="sphere",
                                           n_points=100, n_poses=15, initial_error=(0.005, 5.0),
                                           reference_error=(0.01, 0.0)),
                              n_rays=1600, speckle=0.15, fov_deg=70.0, seed=seed + 60)
    res = solve(ds)
    assert res.rejected_share > 0.86
    assert res.exit_code == 0 and not res.skipped_poses, (res.exit_code, res.skipped_poses)
    assert np.all(within(ds, res) < 4.0)


def test_poses_the_sensor_gave_nothing_in_are_named_as_such():
    """An empty pose is no shape missed in clutter: the warning says the sensor gave nothing
    (it said "the expected circle not found")."""
    ds = make_dataset(seed=6, **SPHERE)
    for i in (4, 9):
        ds.samples[i].points = np.zeros((0, 3))
    res = solve(ds)
    assert [d["reason"] for d in res.skipped_poses] == ["no points", "no points"]
    assert any("the sensor gave no points: 4, 9" in w for w in res.warnings)
    assert not any("not found" in w for w in res.warnings)
    assert res.exit_code == 0 and np.all(within(ds, res) < 4.0)
