"""Flange poses that do not belong to the points, and noise statements no device makes: a
clear word and no result, never a confident pose (an outside audit: rotations in degrees or a
recorder one line off gave exit 0 with a pose 40-270 mm off; one flange line in mm made a
plane set "determine none of the six"; a header noise of 0 and an 8-pose point sensor on a
plane ended in tracebacks)."""

from pathlib import Path

import numpy as np
import pytest

from cellcal.dataset import read_dataset
from cellcal.geometry import Pose
from cellcal.solver import solve
from synthetic import make_dataset, pose_error

DATA = Path(__file__).resolve().parent / "data"


def _degrees(ds):
    for s in ds.samples:
        ur = s.flange.as_ur()
        s.flange = Pose.from_ur(np.r_[ur[:3], np.degrees(ur[3:])])
    return ds


def _one_line_off(ds):
    flanges = [s.flange for s in ds.samples]
    for s, f in zip(ds.samples, flanges[1:] + flanges[:1]):
        s.flange = f
    return ds


@pytest.mark.parametrize("corrupt", [_degrees, _one_line_off])
@pytest.mark.parametrize("kind,reference", [("cloud", "plane"), ("stripe", "sphere")])
def test_flange_poses_that_do_not_fit_the_points_give_no_result(corrupt, kind, reference):
    ds = corrupt(make_dataset(kind=kind, reference=reference, n_poses=15, n_points=60, seed=0))
    res = solve(ds)
    assert res.exit_code == 1
    assert res.failure.startswith("the flange poses do not fit the points")
    assert all(v is None for v in res.std_position_larger + res.std_orientation_larger)
    assert res.sensor_pose.distance_to(ds.header.initial)[0] < 1e-12     # the first guess
    assert res.to_spec_dict()["failure"] == res.failure


@pytest.mark.parametrize("kind,reference", [("stripe", "plane"), ("cloud", "plane"),
                                            ("stripe", "sphere")])
def test_one_flange_pose_in_millimetres_is_left_out_and_named(kind, reference):
    """On a plane the pose 500 m away tilted the plane through its points; now it is left out
    before the fit, named, and the rest solves."""
    ds = make_dataset(kind=kind, reference=reference, n_poses=20, n_points=60, seed=1)
    bad = ds.samples[7]
    ur = bad.flange.as_ur()
    bad.flange = Pose.from_ur(np.r_[ur[:3] * 1000, ur[3:]])
    res = solve(ds)
    assert res.exit_code == 0, res.message
    assert [p["id"] for p in res.skipped_poses] == [bad.id]
    assert any("far from every other pose" in w for w in res.warnings)
    _, _, e = pose_error(ds, res.sensor_pose)
    sigma = res.std_position_larger + res.std_orientation_larger
    assert max(abs(e[k]) / s for k, s in enumerate(sigma)) < 4.0


def test_a_noise_statement_of_an_exact_sensor_is_not_used():
    ds = make_dataset(kind="stripe", reference="sphere", seed=2)
    for noise in ({"sensor": 0.0}, {"sensor": 0.0, "robot_position": 0.0,
                                    "robot_orientation": 0.0}):
        ds.header.noise = noise
        res = solve(ds)
        assert res.exit_code == 0
        assert any("says the sensor is exact" in w for w in res.warnings)
        assert res.noise_check is None


def test_an_eight_pose_point_sensor_on_a_plane_gives_a_result_not_a_traceback():
    """A variance the data know exactly made its degrees of freedom infinite, and inf / inf
    a noise of NaN (an outside audit's dataset)."""
    res = solve(read_dataset(DATA / "point-plane-8-poses.jsonl"))
    assert res.exit_code in (0, 3)
    assert res.noise is not None and np.isfinite(res.noise.sensor_m)


def test_a_run_recorded_twice_counts_once():
    """Every line twice (a run appended twice) shrank every one-sigma by 1/sqrt(2) without a
    word (an outside audit): the repeats are named and counted once."""
    from dataclasses import replace
    ds = make_dataset(kind="stripe", reference="plane", n_poses=15, n_points=60, seed=4)
    once = solve(ds)
    ds.samples = ds.samples + [replace(s) for s in ds.samples]
    twice = solve(ds)
    assert twice.std_position_larger == pytest.approx(once.std_position_larger, rel=1e-6)
    assert len(twice.skipped_poses) == 15
    assert any("15 pose(s) repeat an earlier one" in w for w in twice.warnings)
    assert twice.rejected_share == pytest.approx(once.rejected_share)


@pytest.mark.parametrize("slip,words", [("points", "the points lie a median"),
                                        ("radius", "the reference sphere's radius is")])
def test_a_dataset_in_millimetres_is_said_to_be(slip, words):
    """Points in mm were "mostly clutter: no pose shows the expected circle", a radius in mm
    the same: the message now names the unit."""
    from cellcal.errors import SolveError
    from cellcal.references import Sphere
    ds = make_dataset(kind="stripe", reference="sphere", seed=5)
    if slip == "points":
        for s in ds.samples:
            s.points = s.points * 1000.0
    else:
        ref = ds.header.reference
        ds.header.reference = Sphere(ref.center, ref.radius * 1000.0, True)
    with pytest.raises(SolveError, match=words + ".*millimetres given"):
        solve(ds)


def test_a_fit_that_breaks_down_numerically_is_a_message_not_a_traceback(monkeypatch):
    """Rotations in degrees once drove a per-pose covariance singular deep inside a polish
    (numpy's LinAlgError, a traceback; an outside audit): the solve says what to check."""
    import cellcal.local_fit as local_fit_module
    from cellcal.errors import SolveError

    def broken(*a, **k):
        raise np.linalg.LinAlgError("Singular matrix")
    monkeypatch.setattr(local_fit_module, "_lm", broken)
    with pytest.raises(SolveError, match="broke down numerically.*radians"):
        solve(make_dataset(kind="stripe", reference="plane", seed=6))
