"""Issue 10 pieces on synthetic data: a fixed point (pivot) as the reference, the ambiguity
verdict, the header's noise checked against the residuals, the jackknife beside the model
one-sigma, and the exit codes and fields of ``cellcal solve``."""

import json

import numpy as np
import pytest

from cellcal.dataset import write_dataset
from cellcal.geometry import so3_log
from cellcal.noise import NoiseModel
from cellcal.procedures.cli import main
from cellcal.model import Problem
from cellcal.references import Plane, Sphere
from cellcal.candidates import Candidate, ambiguity as _ambiguity
from cellcal.solver import solve
from synthetic import add_clutter, make_dataset, make_pivot, pose_error


def test_pivot_recovers_the_beam_origin_and_the_point():
    ds = make_pivot(seed=2)
    res = solve(ds)
    assert res.converged and res.exit_code == 3            # rotation about the beam: open
    assert "beam" in res.unobservable[0].text
    err_m, _, e = pose_error(ds, res.sensor_pose)
    assert err_m < 2e-4
    assert np.linalg.norm(res.reference.center - ds.header.truth["reference"]["center"]) < 2e-4
    assert res.reference.radius == 0.0
    assert res.std_orientation[2] is None and res.std_position[0] is not None


def test_pivot_is_solved_on_the_three_components_of_each_offset():
    """The distance from a fixed point is not smooth where it is zero, and its Gauss-Newton
    information misses two of the three offsets: solved on it, the fit stopped 0.01-0.02 mm
    short with beam-axis noise of 0.02 mm, its one-sigma 10 times too large."""
    errors, z = [], []
    for seed in range(8):
        ds = make_pivot(seed=seed)
        res = solve(ds)
        _, _, e = pose_error(ds, res.sensor_pose)
        errors.append(e[:3])
        z += [abs(e[k]) / s for k, s in enumerate(res.std_position_larger) if s]
        assert res.rms == pytest.approx(np.sqrt(np.mean(np.concatenate(
            res.residuals_per_pose) ** 2)))                   # distances from the point
        assert all(len(r) == 1 and r[0] >= 0 for r in res.residuals_per_pose)
    assert np.sqrt(np.mean(np.square(errors))) < 6e-6
    assert max(z) < 3.0


def test_pivot_readings_with_rounding_off_the_beam_solve_as_exact_ones():
    """A point sensor's reading written as [5.6e-17, 0, d] (a simulator's or converter's
    rounding) gives the turn about the beam a column of rounding, not information: it was
    taken for a barely-seen direction and held together with the translation it is correlated
    with, so the flange's y was called undetermined (and moved 4 mm while "held") or stayed at
    the first guess with a one-sigma of 0.4 mm (4-6 sigma off)."""
    from cellcal.dataset import Dataset, Sample
    for seed in (0, 1, 2):
        exact = make_pivot(seed=seed, noise_m=2e-4)
        rng = np.random.default_rng(seed)
        rounded = Dataset(exact.header, [
            Sample(s.flange, s.points + np.c_[rng.choice([-1, 1], (1, 2)) * 5.55e-17, 0.0],
                   id=s.id) for s in exact.samples], exact.path)
        a, b = solve(exact), solve(rounded)
        assert [d.text for d in b.unobservable] == [d.text for d in a.unobservable]
        assert len(b.unobservable) == 1 and "beam" in b.unobservable[0].text
        assert all(s is not None for s in b.std_position)
        assert np.allclose(b.sensor_pose.t, a.sensor_pose.t, atol=1e-6)
        assert np.allclose(b.std_position, a.std_position, rtol=1e-3)
        _, _, e = pose_error(rounded, b.sensor_pose)
        assert max(abs(e[k]) / s for k, s in enumerate(b.std_position_larger)) < 3.5


def test_point_reference_kind_reads_as_radius_zero(tmp_path):
    from cellcal.references import reference_from_dict
    ref = reference_from_dict({"kind": "point", "center": [0.1, 0.2, 0.3]})
    assert ref.radius == 0.0 and np.allclose(ref.center, [0.1, 0.2, 0.3])
    p = tmp_path / "pivot.jsonl"
    write_dataset(p, make_pivot(seed=3))
    from cellcal.dataset import read_dataset
    assert read_dataset(p).header.reference.radius == 0.0


def _fake(pose_ur, score, label):
    ds = make_dataset(seed=1)
    from cellcal.geometry import Pose
    from cellcal.model import State

    class F:
        pass
    f = F()
    f.state = State(Pose.from_ur(pose_ur), ds.header.reference)
    f.converged = True
    return Candidate(label, f, score)


def test_two_distinct_equally_good_solutions_are_ambiguous_and_named():
    res = solve(make_dataset(seed=1))
    X = res.sensor_pose.as_ur()
    best = _fake(X, 1e-4, "first guess")
    far = X.copy()
    far[1] += 0.01                                           # 10 mm away
    rival = _fake(far, 1.1e-4, "sphere centre on the sensor's +y side of the laser plane")
    _ambiguity(res, best, [best, rival], __import__("cellcal.model").model.Problem(
        "flange", "stripe", "sphere"))
    assert res.exit_code == 4 and res.ambiguous.startswith("ambiguous:")
    assert "+y side" in res.ambiguous and "would separate them" in res.ambiguous
    assert len(res.alternatives) == 1
    # a rival that fits clearly worse, or one that is the same solution, is no ambiguity
    res2 = solve(make_dataset(seed=1))
    worse = _fake(far, 3e-4, "x")
    same = _fake(X + 1e-6, 1.0e-4, "y")
    _ambiguity(res2, best, [best, worse, same], None)
    assert res2.exit_code == 0 and not res2.ambiguous
    # carried to convergence, a rival that stays apart is named; one that reaches the best
    # start's own fit is not
    for refined, verdict in ((lambda st: st, 4), (lambda st: best.fit.state, 0)):
        res3 = solve(make_dataset(seed=1))
        _ambiguity(res3, best, [best, rival], Problem("flange", "stripe", "sphere"),
                   refine=refined, anchor=best.fit.state)
        assert res3.exit_code == verdict


def test_search_fits_stopped_along_one_valley_are_no_ambiguity():
    """80 % clutter, three poses empty: the three starts' search fits stopped 0.66 mm apart
    with scores within 1e-4 of each other; carried to convergence they meet (exit 4 before)."""
    ds = add_clutter(make_dataset(seed=17, reference="sphere", n_points=60, n_poses=15,
                                  initial_error=(0.02, 15.0), reference_error=(0.02, 0.0)),
                     0.8, empty_poses=(2, 7, 11), seed=117)
    res = solve(ds)
    assert len(res.starts) == 3
    assert res.exit_code == 0 and not res.ambiguous and not res.alternatives
    assert pose_error(ds, res.sensor_pose)[0] < 1e-3


@pytest.mark.parametrize("factor", [1 / 10, 1 / 3, 3.0])
def test_header_noise_is_checked_and_the_estimate_used(factor):
    true = NoiseModel(1e-5, 3e-5, 2e-5)
    ds = make_dataset(seed=31, noise=true)
    ds.header.noise = true.scaled(factor, factor).to_dict()
    res = solve(ds)
    assert res.noise_check is not None and res.noise_check["agrees"] is False
    assert any("header's noise" in w for w in res.warnings)
    _, _, e = pose_error(ds, res.sensor_pose)
    s = np.array(res.std_position_larger + res.std_orientation_larger, dtype=float)
    assert np.all(np.abs(e / s) < 4.0)
    assert res.outliers <= 2                       # good points are not rejected


def test_header_noise_that_fits_is_not_flagged():
    ds = make_dataset(seed=32)
    res = solve(ds)
    assert res.noise_check["agrees"] is True
    assert not any("header's noise" in w for w in res.warnings)


def test_jackknife_beside_the_model_one_sigma():
    ds = make_dataset(seed=33, n_poses=30)
    res = solve(ds)
    for m, e in zip(res.std_position + res.std_orientation,
                    res.std_position_empirical + res.std_orientation_empirical):
        assert m is not None and e is not None and 0.3 < e / m < 3.0
    pe = res.prediction_error
    assert pe["model_m"] > 0 and pe["plain_m"] > 0 and pe["chosen"] in ("model", "plain")


def test_cli_exit_5_mostly_clutter_and_json_fields(capsys, tmp_path):
    kw = dict(reference="sphere", n_points=60, n_poses=12)
    ds = add_clutter(make_dataset(seed=6, **kw), 0.8, empty_poses=tuple(range(12)), seed=4)
    p = tmp_path / "clutter.jsonl"
    write_dataset(p, ds)
    code = main(["solve", str(p)])
    out = capsys.readouterr()
    assert code == 5 and "clutter" in (out.out + out.err) and "Traceback" not in out.err
    ds2 = add_clutter(make_dataset(seed=6, **kw), 0.75, empty_poses=(3,), seed=4)
    p2 = tmp_path / "some.jsonl"
    write_dataset(p2, ds2)
    code = main(["solve", str(p2), "--json"])
    out = capsys.readouterr()
    res = json.loads(out.out)
    assert code == res["exit"] == 0
    assert res["skipped_poses"][0]["id"] == 3 and res["rejected_share"] > 0.6
    assert res["std_empirical"]["position"][0] > 0 and res["weights"] in ("model", "plain")
    assert "left out" in out.err


def test_held_beam_rotation_stays_at_the_first_guess_after_a_far_start():
    from cellcal.geometry import Pose
    ds = make_dataset(kind="point", reference="sphere", n_poses=30, seed=4,
                      initial_error=(0.1, 120.0), reference_error=(0.02, 0.0))
    res = solve(ds)
    assert res.exit_code == 3 and "beam" in res.unobservable[0].text
    w = Pose(ds.header.initial.R.T @ res.sensor_pose.R, np.zeros(3)).log()[3:]
    assert abs(w[2]) < 1e-6                      # no drift about the beam


def test_neighbours_of_held_directions_account_for_them():
    """Translations only: the rotations that lean on the held translation directions get a
    one-sigma that covers their error."""
    zs = []
    for seed in range(8):
        ds = make_dataset(seed=90 + seed, n_poses=10, initial_error=(0.001, 0.5),
                          fixed_orientation=True)
        res = solve(ds)
        assert res.unobservable
        _, _, e = pose_error(ds, res.sensor_pose)
        s = np.array(res.std_position_larger + res.std_orientation_larger, dtype=float)
        zs.append(np.abs(e / s))
    z = np.array(zs)
    assert np.isfinite(z[:, 3:6]).any(axis=1).all()    # some rotation keeps a one-sigma
    assert np.nanmax(z) < 5.0                          # issue: 26-30 sigma before



@pytest.mark.parametrize("kind,reference,axis,name", [
    ("stripe", "plane", 0, "along the stripe"), ("stripe", "sphere", 0, "along the stripe"),
    ("cloud", "plane", 0, "along sensor x"), ("point", "sphere", 2, "distance scale")])
def test_a_sensor_that_reads_3_percent_long_is_named(kind, reference, axis, name):
    """Points 3 % long along one sensor axis: the distortion is named with about its size
    (the noise estimated from the data, which then also grows); the same poses unscaled raise
    nothing."""
    n_poses, n_points = (40, 1) if kind == "point" else (20, 60)

    def data(scale):
        ds = make_dataset(kind=kind, reference=reference, n_poses=n_poses, n_points=n_points,
                          seed=21, noise=NoiseModel(1e-5, 1e-5, 1e-5))
        f = np.ones(3)
        f[axis] = scale
        for s in ds.samples:
            s.points = s.points * f
        return ds
    assert solve(data(1.0)).sensor_distortions == []
    res = solve(data(1.03))
    named = [d for d in res.sensor_distortions if name in d["name"]]
    assert len(named) == 1 and 0.015 < -named[0]["amplitude"] < 0.06
    assert any("the sensor model looks wrong" in w and name in w for w in res.warnings)


def test_all_poses_the_same_is_unobservable_never_a_small_one_sigma():
    """Twenty copies of one pose: exit 3, the directions named, and no one-sigma at all
    (a number there would be a small one-sigma on an arbitrary answer)."""
    ds = make_dataset(seed=3)
    rng = np.random.default_rng(1)
    for s in ds.samples[1:]:
        s.flange = ds.samples[0].flange
        s.points = ds.samples[0].points + rng.normal(0, 1e-5, s.points.shape)
    res = solve(ds)
    assert res.exit_code == 3 and len(res.unobservable) >= 3
    assert res.std_position_larger == [None] * 3 and res.std_orientation_larger == [None] * 3


@pytest.mark.parametrize("flip", ["normal", "behind"])
def test_a_plane_stated_on_the_wrong_side_still_gives_the_answer(flip):
    """The header's plane with its normal flipped, or half a metre behind the sensor: the
    answer is the truth within three of its one-sigma (or the solve says it is not sure)."""
    ds = make_dataset(seed=3, n_poses=30)
    ref = ds.header.reference
    ds.header.reference = Plane(-ref.normal, -ref.offset) if flip == "normal" else \
        Plane(ref.normal, ref.offset - 0.5)
    res = solve(ds)
    if res.exit_code == 0:
        _, _, e = pose_error(ds, res.sensor_pose)
        sig = np.array(res.std_position_larger + res.std_orientation_larger)
        assert np.all(np.abs(e) < 3 * sig)
    else:
        assert res.warnings or res.ambiguous


def test_a_sphere_guessed_on_the_wrong_side_of_the_laser_plane_still_gives_the_answer():
    """The header's sphere centre mirrored across the first guess's laser plane (the sensor's
    x-z plane at the first pose): the same answer as from the right side."""
    ds = make_dataset(seed=5, reference="sphere", n_points=60, n_poses=15)
    res0 = solve(ds)
    T_base_sensor = ds.samples[0].flange @ ds.header.initial
    c = ds.header.reference.center
    c_sensor = T_base_sensor.R.T @ (c - T_base_sensor.t)
    mirrored = make_dataset(seed=5, reference="sphere", n_points=60, n_poses=15)
    mirrored.header.reference = Sphere(T_base_sensor.R @ (c_sensor * [1, -1, 1])
                                       + T_base_sensor.t, ds.header.reference.radius, True)
    res = solve(mirrored)
    assert res.exit_code == res0.exit_code == 0
    dp, dr = res.sensor_pose.distance_to(res0.sensor_pose)
    assert dp < 1e-4 and dr < np.radians(0.01)


def test_all_poses_alike_is_said_and_no_pose_is_printed(capsys, tmp_path):
    ds = make_dataset(seed=3)
    first = ds.samples[0]
    ds.samples = [type(first)(first.flange, first.points, id=i) for i in range(20)]
    res = solve(ds)
    assert res.exit_code == 3 and not res.ambiguous
    assert all(v is None for v in res.std_position_larger + res.std_orientation_larger)
    # (one reading repeated number for number: counted once, and said so)
    assert any("19 pose(s) repeat an earlier one" in w for w in res.warnings)
    rng = np.random.default_rng(3)             # the same pose measured again: not repeated
    ds.samples = [type(first)(first.flange, first.points + rng.normal(0, 1e-5, first.points.shape),
                              id=i) for i in range(20)]
    res = solve(ds)
    assert res.exit_code == 3 and not res.ambiguous
    assert any("all 20 poses with points are the same flange pose" in w for w in res.warnings)
    assert any("determine none of the sensor pose's six components" in w for w in res.warnings)
    p = tmp_path / "same.jsonl"
    write_dataset(p, ds)
    assert main(["solve", str(p)]) == 3
    out = capsys.readouterr().out
    assert "no pose is given" in out and "UR pose" not in out


def test_random_points_are_mostly_clutter_not_an_ambiguity():
    """Random points in the laser plane: some poses' searches find a circle in them, the joint
    fit then determines nothing; that is clutter (exit 5), not two solutions (it was exit 4)."""
    ds = make_dataset(seed=4, reference="sphere", n_points=60, n_poses=15)
    rng = np.random.default_rng(1)
    ds.samples = [type(s)(s.flange, rng.uniform([-0.05, 0, 0.1], [0.05, 0, 0.3], (60, 3)),
                          id=s.id) for s in ds.samples]
    res = solve(ds)
    assert res.exit_code == 5 and res.clutter.startswith("mostly clutter")
    assert not res.ambiguous
    # no one-sigma on a pose fitted to clutter (the JSON carried 1-2 mm for a pose 250 mm off),
    # nor the noise its fit estimated
    assert res.std_position_larger == [None] * 3 and res.std_orientation_larger == [None] * 3
    assert res.noise is None and res.model_noise is None and res.noise_check is None
    assert not any(w.startswith("the header's noise") for w in res.warnings)


def test_a_cloud_solves_the_same_whatever_the_order_of_its_points():
    """A camera's points listed in another order: the same result to the last digit (the
    subsample and the shape search used to pick by place in the list)."""
    from cellcal.dataset import Dataset, Sample
    ds = add_clutter(make_dataset(kind="cloud", reference="sphere", n_poses=12, n_points=300,
                                  seed=5), 0.5, seed=5)
    rng = np.random.default_rng(2)
    shuffled = Dataset(ds.header, [Sample(s.flange, s.points[rng.permutation(len(s.points))],
                                          id=s.id) for s in ds.samples], ds.path)
    a, b = solve(ds), solve(shuffled)
    assert a.exit_code == b.exit_code == 0
    assert np.allclose(b.sensor_pose.as_ur(), a.sensor_pose.as_ur(), rtol=0, atol=1e-12)
    assert b.rejected_share == a.rejected_share


def test_a_point_sensors_pose_subsets_do_not_depend_on_the_order_of_its_poses():
    """The random halves of the poses a point sensor's global search fits were drawn by place
    in the file: with the lines shuffled the result moved by up to 0.02 of its one-sigma."""
    from dataclasses import replace

    from cellcal.dataset import Dataset
    ds = make_dataset(kind="point", reference="sphere", n_poses=30, seed=2,
                      initial_error=(0.02, 15.0), reference_error=(0.02, 0.0))
    wild = np.random.default_rng(2).choice(30, 3, replace=False)     # three wild readings
    ds = Dataset(ds.header, [replace(s, points=s.points + 0.02 * (i in wild) * np.eye(3)[2])
                             for i, s in enumerate(ds.samples)], ds.path)
    a = solve(ds, global_start=True)
    sigma = np.array(a.std_position_larger, dtype=float)
    for seed in (100, 101):
        order = np.random.default_rng(seed).permutation(len(ds.samples))
        b = solve(Dataset(ds.header, [ds.samples[i] for i in order], ds.path),
                  global_start=True)
        assert np.abs((b.sensor_pose.t - a.sensor_pose.t) / sigma).max() < 1e-6


def test_a_cluttered_set_solves_the_same_whatever_the_order_of_its_poses():
    """The shape search's random draws came from one stream over all poses, so a pose's draws
    depended on the poses listed before it: with the lines shuffled, a stripe on a sphere in
    75 % clutter moved by 0.36 of its one-sigma and rejected other points."""
    from cellcal.dataset import Dataset
    ds = add_clutter(make_dataset(kind="stripe", reference="sphere", n_poses=15, n_points=100,
                                  seed=6), 0.75, seed=4)
    a = solve(ds)
    sigma = np.array(a.std_position_larger + a.std_orientation_larger, dtype=float)
    for seed in (0, 2):
        order = np.random.default_rng(seed).permutation(len(ds.samples))
        b = solve(Dataset(ds.header, [ds.samples[i] for i in order], ds.path))
        assert b.rejected_share == a.rejected_share
        dp = b.sensor_pose.t - a.sensor_pose.t
        dr = so3_log(a.sensor_pose.R.T @ b.sensor_pose.R)
        assert np.abs(np.r_[dp, dr] / sigma).max() < 1e-3
