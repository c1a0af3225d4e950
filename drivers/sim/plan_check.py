"""A plan checked by simulation: its poses measured in the simulated world, each dataset solved
by the solver, the spread of the solutions about the truth beside the plan's prediction.

For every seed the world (``SimWorld.from_cell(cell, seed)``: the cell's ``simulation`` truth,
noise, spikes, dropouts, quantisation) settles the flange at each commanded pose (the robot's
repeatability) and reads the sensor there; the dataset starts from the cell's start frame and
reference (``cellcal.cell.start_tool_pose`` / ``start_reference``), except that a held part
starts at the truth (a part is held because it is known). The spread of a component is the
root mean square of the solutions' errors against the truth (m; rad about the sensor's axes).
Units: m, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellcal.cell import dataset_header, start_reference, start_tool_pose
from cellcal.config import CellConfig
from cellcal.dataset import Dataset, Sample
from cellcal.errors import CellcalError
from cellcal.geometry import Pose, so3_log
from cellcal.solver import solve

from .world import SimWorld

__all__ = ["PlanCheck", "simulate_plan", "simulated_dataset"]


@dataclass
class PlanCheck:
    seeds: int
    solved: int
    errors: np.ndarray         # (solved, 6): m, then rad (sensor axes)
    spread: np.ndarray         # (6,) rms of errors (NaN if none solved)

    @property
    def worst_position_m(self) -> float:
        return float(np.nanmax(self.spread[:3]))

    def worst_orientation_rad(self, axes=(0, 1, 2)) -> float:
        return float(np.nanmax(self.spread[3:][list(axes)]))


def simulated_dataset(cell: CellConfig, flange_poses: list[Pose], seed: int,
                      hold=(), world: SimWorld | None = None,
                      robot: tuple[float, float] | None = None) -> Dataset:
    """One dataset of ``flange_poses`` measured in the cell's simulated world (``robot``: its
    repeatability (m, rad) instead of the cell's)."""
    world = world or SimWorld.from_cell(cell, seed=seed)
    if robot is not None:
        world.repeatability_m, world.repeatability_rad = map(float, robot)
    X0 = start_tool_pose(cell)
    ref0 = start_reference(cell)
    Xt = world.sensor_pose
    if "position" in hold:
        X0 = Pose(X0.R, Xt.t)
    if "orientation" in hold:
        X0 = Pose(Xt.R, X0.t)
    if "reference" in hold:
        ref0 = world.reference
    samples = []
    for k, T in enumerate(flange_poses):
        true = world.settle(T)
        samples.append(Sample(T, world.measure(true), id=k))
    header = dataset_header(cell, truth=world.truth(), initial=X0, reference=ref0)
    header.hold = list(hold)
    if robot is not None:           # the header states the noise the world has
        header.noise = {**header.noise, "robot_position": world.repeatability_m,
                        "robot_orientation": world.repeatability_rad}
    return Dataset(header, samples, path=f"<simulated seed {seed}>")


def simulate_plan(cell: CellConfig, flange_poses: list[Pose], seeds: int = 30,
                  first_seed: int = 1000, hold=(),
                  robot: tuple[float, float] | None = None) -> PlanCheck:
    """Measure and solve the plan ``seeds`` times (seeds ``first_seed ...``); ``robot``: the
    robot error (m, rad) the plan was designed for, where it is not the cell's data sheet."""
    errs = []
    for s in range(first_seed, first_seed + seeds):
        ds = simulated_dataset(cell, flange_poses, s, hold, robot=robot)
        try:
            r = solve(ds)
        except CellcalError:
            continue
        if not r.converged:
            continue
        truth = Pose.from_ur(ds.header.truth["sensor_pose"])
        errs.append(np.concatenate([r.sensor_pose.t - truth.t,
                                    so3_log(truth.R.T @ r.sensor_pose.R)]))
    E = np.array(errs).reshape(-1, 6)
    spread = np.sqrt(np.mean(E ** 2, axis=0)) if len(E) else np.full(6, np.nan)
    return PlanCheck(seeds, len(E), E, spread)
