"""What every run (calibrate, verify, simulate) shares: the output folder, the engine, the
plan, the dataset (header from the cell, writer, the plan file beside it) and the report.

Files of a run: ``DATASET.jsonl`` (``cellcal.dataset``), ``DATASET.jsonl.plan.json``
(``cellcal.planfile``: ``--resume`` visits the same poses), and the HTML report with its PNGs.
Units: m and rad.
"""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path
from typing import Optional

import numpy as np

from cellcal import frames, planfile
from cellcal.cell import dataset_header
from cellcal.config import CellConfig
from cellcal.dataset import Dataset, DatasetWriter
from cellcal.errors import CellcalError, ConfigError, PlanError
from cellcal.geometry import Pose
from cellcal.planning import Plan, PlannedPose
from cellcal.procedures.drivers_factory import Devices
from cellcal.procedures.engine import Engine


def default_out_dir(cell: CellConfig, kind: str) -> Path:
    """``runs/<time>-<kind>-<cell name>``."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}-{kind}-{cell.name}".replace(" ", "_")


def require_new(ds_path: Path, resumable: bool = True) -> None:
    """A run never overwrites a dataset: refuse a folder that has one already (``resumable``:
    the command has ``--resume``, and the message offers it)."""
    if Path(ds_path).exists():
        raise ConfigError(str(ds_path), None, "a dataset is there already: choose another "
                          "--out folder" + (", or continue it with --resume" if resumable
                                            else ""))
    check_creatable(Path(ds_path).parent)


def check_creatable(folder: Path) -> None:
    """A ``ConfigError`` naming ``folder`` when it cannot be created or written, said before
    anything moves (it was a traceback after the run's approval); what this made to find out
    is removed again."""
    made = []
    probe = folder / f".cellcal-write-check-{os.getpid()}"
    try:
        for d in reversed([folder, *folder.parents]):
            if not d.exists():
                d.mkdir()
                made.append(d)
        probe.touch()
        probe.unlink()
    except OSError as e:
        raise ConfigError(str(folder), None, f"cannot write the run's folder here "
                          f"({e.strerror}): choose another --out") from None
    finally:
        for d in reversed(made):
            try:
                d.rmdir()
            except OSError:
                pass


def engine_for(cell: CellConfig, dev: Devices, writer: Optional[DatasetWriter], ui) -> Engine:
    """The engine of a run on ``dev``, its motion capped by the cell's limits."""
    lim = cell.limits
    return Engine(dev.robot, dev.sensor, writer, speed_m_s=lim.speed_m_s,
                  accel_m_s2=lim.accel_m_s2, joint_speed_rad_s=lim.joint_speed_rad_s,
                  joint_accel_rad_s2=lim.joint_accel_rad_s2,
                  prompt=ui.answer if ui is not None else None,
                  settle_packets=cell.robot.settle_packets)


def make_plan(cell: CellConfig, home: Optional[PlannedPose] = None,
              n_poses: Optional[int] = None, seed: Optional[int] = None,
              config_path: Optional[str] = None) -> Plan:
    """A checked plan from ``home`` (default: the config's home); ``n_poses``: a verify plan of
    at least that many poses, chosen for detection (``cellcal.verify_power``); ``config_path``: the
    cell file, whose history (``procedures.history.robot_error``) gives the robot error.
    Raises ``PlanError`` naming what failed."""
    from cellcal import planning  # noqa: PLC0415

    kw = {} if n_poses is None else {"min_poses": n_poses, "detect": True}
    if config_path is not None:       # the cell's history, once it has one, sets the robot error
        from cellcal.procedures import history  # noqa: PLC0415

        kw["robot_error"] = history.robot_error(config_path)
    plan = planning.plan(cell, T_base_flange_home=home.T_base_flange if home else None,
                         q_home=home.q if home else None, seed=seed, **kw)
    if not plan.poses:
        raise PlanError("the planner returned no pose")
    return plan


def check_paths(cell: CellConfig, dev: Devices, plan: Plan, done: set = frozenset(),
                config: str = "the cell file") -> tuple[dict, tuple]:
    """Check every path the run will take (``cellcal.paths``: from where the arm is to home,
    then pose to pose) before anything moves; raises ``PlanError`` naming each move that leaves
    the workspace or comes too close to the reference. Returns the joint speed caps (pose id ->
    rad/s) that keep the sensor within the cell's speed limit, for the ``Move`` steps, and the
    waypoints (``cellcal.paths.Waypoint``) for the controller's own check after approval."""
    from cellcal import paths  # noqa: PLC0415

    todo = [p for p in plan.poses if p.id not in done]
    stops = [plan.home] + todo
    waypoints = [paths.Waypoint("home" if p is plan.home else f"pose #{p.id}",
                                p.T_base_flange, p.q) for p in stops]
    q_now = dev.robot.read_state().q
    problems, caps = paths.check_cell_run(cell, q_now, waypoints)
    if problems:
        between = any(p.startswith("the move to pose") for p in problems)
        raise PlanError(f"{config}: the run's paths break the cell's limits, nothing moved: "
                        + "; ".join(problems)
                        + ("; another plan (plan.seed, or `cellcal plan --seed`) gives other "
                           "poses" if between else ""))
    return {p.id: c for p, c in zip(stops, caps) if c is not None}, tuple(waypoints)


def plan_path_for(dataset_path: str | Path) -> str:
    return str(dataset_path) + ".plan.json"


def load_run_plan(dataset_path: str | Path, cell: CellConfig) -> Plan:
    """The plan kept beside a dataset (checked to belong to ``cell`` and to a calibration)."""
    if not Path(dataset_path).is_file():        # (it was "no plan file beside the dataset")
        raise ConfigError(str(dataset_path), None, "no such dataset: nothing to resume")
    return planfile.read_plan(plan_path_for(dataset_path), cell,
                              missing="no plan file beside the dataset: cannot resume (it is "
                                      "written when a run starts)",
                              mismatch="this dataset was not recorded with this cell config")


def start_dataset(cell: CellConfig, dev: Devices, info, ds_path: Path, plan: Plan,
                  purpose: str = "calibrate") -> DatasetWriter:
    """Create the run's folder and dataset (header from the cell, the robot's identity, the
    simulated truth) and keep the plan beside it (``purpose``: the run's, in the plan file);
    returns the open writer."""
    Path(ds_path).parent.mkdir(parents=True, exist_ok=True)
    from cellcal.procedures.checks import identity  # noqa: PLC0415

    robot_id, sensor_id = identity(cell)      # what a resume checks (``check_resume_header``)
    robot = {"model": info.model, "serial": info.serial, "version": info.version,
             "name": dev.robot.name, **robot_id}
    # a calibration solves what its plan was designed for: the parts the plan held stay held
    # (a plan made with the reference held had it solved anyway: 6 poses designed for the
    # sensor alone gave 0.7 mm where 0.02 was predicted; an outside audit)
    hold = plan.hold if purpose == "calibrate" else ()
    header = dataset_header(cell, sensor_name=dev.sensor.name, robot=robot, truth=dev.truth(),
                            hold=hold)
    header.sensor.update(sensor_id)
    writer = DatasetWriter.create(ds_path, header)
    planfile.write_plan(plan_path_for(ds_path), plan, cell, purpose)
    return writer


def resume_hint(ds_path: Path, plan: Plan, config: str, command: str) -> str:
    """What an interrupted run tells the person: how many poses are safe on disk, and how to
    go on from there."""
    from cellcal.dataset import read_dataset  # noqa: PLC0415

    try:
        ids = {s.id for s in read_dataset(ds_path).samples}
    except CellcalError:
        ids = set()
    saved = len(ids & {p.id for p in plan.poses})
    return (f"{saved} of {len(plan.poses)} poses saved in {ds_path}; go on with "
            f"`cellcal {command} --config {config} --resume {ds_path}`")


def report_for(title: str, cell: CellConfig, ds: Dataset, X: Pose, reference: dict,
               residuals: list, rows, verdict: str, out_dir: Path, stem: str,
               history=None, notes=(), facts=None) -> Path:
    """Write the HTML report of a run (``X`` the tool frame judged or found; ``facts`` a
    ``cellcal.procedures.report.ReportFacts``: what it was made with and judged against)."""
    from cellcal.procedures.report import ReportData, ReportFacts, write_report  # noqa: PLC0415

    flanges = [s.flange for s in ds.samples]
    pts = [frames.points_in_base(cell.mount, s.flange, X, s.points)
           for s in ds.samples if len(s.points)]
    sensors = [frames.T_base_sensor(cell.mount, F, X) for F in flanges]
    if not frames.sensor_is_tool(cell.mount):
        sensors = sensors[:1]
    data = ReportData(title=title, dataset_path=str(Path(ds.path).resolve()), rows=rows,
                      pose_ids=[s.id for s in ds.samples], residuals_per_pose=residuals,
                      flange_positions=np.array([F.t for F in flanges]).reshape(-1, 3),
                      points_base=np.vstack(pts) if pts else np.zeros((0, 3)),
                      sensor_poses_base=sensors, reference=reference, mount=cell.mount,
                      history=history, verdict=verdict, notes=list(notes),
                      facts=facts or ReportFacts())
    return write_report(data, out_dir, stem)
