"""The solver on the three measured sets in ``../shared/data/real`` (skipped, with the reason,
when that folder is absent): the same answer from three first guesses, the sphere centre on the
side of the laser plane the README states, the ball either right or a non-zero exit, and a
leave-one-pose-out prediction no worse than plain per-point least squares."""

from pathlib import Path

import numpy as np
import pytest

from cellcal.dataset import read_dataset
from cellcal.geometry import Pose, so3_exp
from cellcal.solver import solve

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real"
SETS = {
    "r40": ("robcalibrator-sphere-r40/sphere-r40-15poses.jsonl",
            [-0.14994, 0.71456, 0.48243, 2.19825, -2.20975, 0.00062], -1.0),
    "r40-second": ("robcalibrator-sphere-r40-second/sphere-r40-15poses-second.jsonl",
                   [-0.14939, 0.70992, 0.48599, 2.17665, -2.25284, -0.02409], -1.0),
    "ball": ("robcalibrator-ball-r12.7/ball-r12.7-10poses.jsonl",
             [0.07846, -0.01234, 0.26446, -1.29445, -2.82245, 0.07811], 1.0),
}

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not REAL.is_dir(), reason=f"real data folder {REAL} absent")]


def _load(name, guess=None, centre_off_m=0.0):
    ds = read_dataset(REAL / SETS[name][0])
    if guess is not None:
        mm, deg = guess
        P = Pose.from_ur(SETS[name][1])
        rng = np.random.default_rng(7)
        d, a = rng.normal(size=3), rng.normal(size=3)
        ds.header.initial = Pose(P.R @ so3_exp(a / np.linalg.norm(a) * np.radians(deg)),
                                 P.t + d / np.linalg.norm(d) * mm / 1000)
        ref = ds.header.reference
        ds.header.reference = type(ref)(ref.center + [centre_off_m, -centre_off_m, 0],
                                        ref.radius, ref.radius_known)
    return ds


@pytest.mark.parametrize("name", list(SETS))
def test_same_answer_from_three_first_guesses(name):
    results = [solve(_load(name)), solve(_load(name, (5, 5), 0.01)),
               solve(_load(name, (20, 15), 0.05))]
    codes = {r.exit_code for r in results}
    assert codes <= {0, 4, 5}, codes
    if name == "ball" and codes != {0}:
        assert all(r.warnings or r.ambiguous for r in results)   # never a silent failure
        return
    assert codes == {0}
    X0 = results[0].sensor_pose
    for r in results[1:]:
        dp, dr = r.sensor_pose.distance_to(X0)
        assert dp < 1e-4 and dr < np.radians(0.1), (dp, np.degrees(dr))
        sp = max(results[0].std_position_larger)
        assert dp < 0.1 * sp


@pytest.mark.parametrize("name", list(SETS))
def test_centre_on_the_stated_side_and_near_the_published_answer(name):
    res = solve(_load(name))
    assert res.exit_code == 0
    # the sphere centre in the sensor frame of the first pose
    s = read_dataset(REAL / SETS[name][0]).samples[0]
    c_s = (s.flange @ res.sensor_pose).inverse() @ res.reference.center
    assert np.sign(c_s[1]) == SETS[name][2]
    dp, dr = res.sensor_pose.distance_to(Pose.from_ur(SETS[name][1]))
    # the READMEs: the joint point-wise solve lies 1.0-1.7 mm / 1.0-2.4 deg from the published
    # answer on the 40 mm sets, 1.6 mm / 6.9 deg on the ball
    assert dp < 2.5e-3 and dr < np.radians(8.0), (dp, np.degrees(dr))
    # the larger one-sigma covers that scatter: never a small one-sigma on a doubtful answer
    assert max(res.std_position_larger) > 2e-4


@pytest.mark.parametrize("name", ["r40", "r40-second"])
def test_held_out_prediction_no_worse_than_plain_least_squares(name):
    res = solve(_load(name))
    pe = res.prediction_error
    # no worse than plain least squares: by more than twice the paired comparison's own
    # standard error over the pose groups (15 poses: the figures differ by chance too)
    gap, se = pe["model_minus_plain_m"], pe["model_minus_plain_se_m"]
    assert se is not None and se > 0
    assert abs(gap - (pe["model_m"] - pe["plain_m"])) < 1e-12
    if res.weights == "model":
        assert gap <= 2 * se + 0.02 * pe["plain_m"], (gap, se)
    else:
        assert gap > 0                             # plain chosen only when it predicts better
    # with plain weights (sandwich covariance) model and jackknife agree within a factor
    # 2.5; otherwise a disagreement beyond 2x is said in words
    ratios = [e / m for m, e in zip(res.std_position, res.std_position_empirical)]
    if res.weights == "plain":
        assert all(0.4 < r < 2.5 for r in ratios)
    if max(ratios) > 2.0:
        assert any("not explained by the noise model" in w for w in res.warnings)


def test_ball_clutter_is_left_out_by_the_shape_search():
    res = solve(_load("ball"))
    assert res.rejected_segmentation > 1000            # speckle and background
    assert 0.15 < res.rejected_share < 0.6
    assert any("rejected" in w for w in res.warnings)
    assert res.rms < 4e-4


@pytest.mark.parametrize("name", ["r40", "ball"])
def test_the_order_of_a_poses_points_does_not_matter(name):
    """The shape search and the subsample pick points by their place in the list: with each
    pose's points shuffled, the 40 mm sphere's result moved by up to 0.17 of its one-sigma."""
    from cellcal.dataset import Dataset, Sample
    ds = _load(name)
    rng = np.random.default_rng(1)
    shuffled = Dataset(ds.header, [Sample(s.flange, s.points[rng.permutation(len(s.points))],
                                          id=s.id) for s in ds.samples], ds.path)
    a, b = solve(ds), solve(shuffled)
    assert a.exit_code == b.exit_code
    assert np.allclose(b.sensor_pose.as_ur(), a.sensor_pose.as_ur(), rtol=0, atol=1e-9)
    assert b.std_position_larger == pytest.approx(a.std_position_larger, rel=1e-6)
