"""A direction the poses see only at second order is held, not given the one-sigma of the
information at the minimum (``cellcal.cost_profile``; found by an outside audit: a stripe on a
plane turned about one axis, turns 3-5 sigma off with exit 3)."""

from pathlib import Path

import numpy as np
import pytest

import cellcal.cost_profile as cost_profile
from cellcal.dataset import read_dataset
from cellcal.geometry import Pose
from cellcal.local_fit import local_fit
from cellcal.model import Batch, Problem, State, retract
from cellcal.noise import NoiseModel
from cellcal.references import Plane
from cellcal.solver import solve
from synthetic import make_dataset, pose_error

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("seed,optimistic", [(10, False), (22, False), (13, True), (22, True)])
def test_turns_seen_only_at_second_order_are_held(seed, optimistic):
    """The flange turned about the plane's normal alone: the turns about the sensor's x and z
    axes had one-sigmas of 0.5 degrees and errors of 2-2.5 degrees (3.5-5.2 sigma; also with
    the header's orientation noise three times too small). Along them the cost, the rest
    refitted, rises at three one-sigma by far less than the quadratic says on one side, or
    less than half of what it rises on the other: they are held, and every component that
    keeps a one-sigma is within it."""
    ds = make_dataset(kind="stripe", reference="plane", tilt_deg=0.0, seed=seed, n_points=160,
                      n_poses=15, initial_error=(0.004, 4.0),
                      noise=NoiseModel(1e-5, 3e-5, 6e-5 if optimistic else 2e-5))
    if optimistic:
        ds.header.noise = {"sensor": 1e-5, "robot_position": 3e-5, "robot_orientation": 2e-5}
    res = solve(ds)
    assert res.exit_code == 3, res.message
    assert any("rotation" in d.text for d in res.unobservable)
    _, _, e = pose_error(ds, res.sensor_pose)
    sigma = res.std_position_larger + res.std_orientation_larger
    z = [abs(e[k]) / s for k, s in enumerate(sigma) if s]
    assert z and max(z) < 3.0, z


def _fit_at_truth(ds):
    """(problem, batch, a converged local fit from the truth) of ``ds``."""
    problem = Problem.from_header(ds.header)
    batch = Batch.from_samples(ds.header.mount, ds.samples).for_reference(ds.header.reference)
    truth = ds.header.truth
    ref = ds.header.reference
    if truth.get("reference", {}).get("kind") == "plane":
        ref = Plane(np.array(truth["reference"]["normal"]), truth["reference"]["offset"])
    state = State(Pose.from_ur(truth["sensor_pose"]), ref)
    return problem, batch, local_fit(problem, batch, state, NoiseModel(1e-5, 3e-5, 2e-5),
                                     False, max_iter=30, loss0="tukey")


def test_a_well_determined_fit_has_a_quadratic_cost_along_every_direction(monkeypatch):
    """Every direction of a stripe on a tilted plane probed (no floor): none is flat."""
    monkeypatch.setattr(cost_profile, "PROBE_FLOOR_M", 0.0)
    problem, batch, fit = _fit_at_truth(make_dataset(kind="stripe", reference="plane", seed=4))
    assert fit.converged and not fit.obs.null_space.shape[1]
    assert cost_profile.flat_directions(problem, batch, fit).shape[1] == 0


def test_a_flat_direction_is_found_where_the_cost_is_flat(monkeypatch):
    """The same fit probed at half the distance its rise is judged at (the rise is a quarter
    of the quadratic's): every direction is flat."""
    monkeypatch.setattr(cost_profile, "PROBE_FLOOR_M", 0.0)
    problem, batch, fit = _fit_at_truth(make_dataset(kind="stripe", reference="plane", seed=4))
    monkeypatch.setattr(cost_profile, "retract",
                        lambda problem_, state, dx_all: retract(problem_, state, 0.5 * dx_all))
    assert cost_profile.flat_directions(problem, batch, fit).shape[1] == problem.n_params


def test_a_skewed_cost_is_no_quadratic(monkeypatch):
    """Probed at 0.8 of the distance on one side and 1.5 on the other, the rises are 5.8 and
    20 (neither below half of 9): the cost is skewed, and every direction is held."""
    monkeypatch.setattr(cost_profile, "PROBE_FLOOR_M", 0.0)
    problem, batch, fit = _fit_at_truth(make_dataset(kind="stripe", reference="plane", seed=4))
    sides = iter([0.8, 1.5] * problem.n_params)
    monkeypatch.setattr(cost_profile, "retract", lambda problem_, state, dx_all: retract(
        problem_, state, next(sides) * dx_all))
    assert cost_profile.flat_directions(problem, batch, fit).shape[1] == problem.n_params


def test_a_probe_holds_its_direction_in_the_metric_of_the_one_sigma():
    """A point sensor on a sphere (the bundled example): its weakest direction (a translation
    with a turn, 0.19 mm metre-equivalent) refitted in the complement taken in raw units (m
    beside rad) slid back along itself, the cost rose by 1.4 at three one-sigma instead of 9,
    and the direction was held, its one-sigma lost. Refitted in the complement in the metric
    of the one-sigma (turns weighed by the lever arm) it is quadratic: the example keeps its
    one held direction (the beam) and one-sigmas under a millimetre."""
    res = solve(read_dataset(ROOT / "config" / "datasets" / "point-sphere.jsonl"))
    assert res.exit_code == 3
    assert [d.text for d in res.unobservable] == ["rotation about the sensor's z axis (the beam)"]
    assert all(s is not None and s < 1e-3 for s in res.std_position)
