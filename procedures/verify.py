"""``cellcal verify``: a short plan with the stored tool frame and reference, judged by the
point-to-surface error of every measured point.

A point is taken into the reference's frame (``cellcal.frames.points_in_carrier``: the base for
``mount: flange``, the flange for ``mount: cell``) and its error is its signed distance to the
stored reference. Isolated spikes (beyond 6 robust sigmas of the median error, the outlier rule
of ``cellcal.drivers.sensors.averaging.robust_keep``) are left out and counted. Pass:
``rms <= tolerances.verify_rms_mm`` and ``max_abs <= tolerances.verify_max_mm`` over the inliers,
and at most ``MAX_OUTLIER_SHARE`` (5 %) of the points left out: the same judgement of a fit as a
calibration's (``cellcal.procedures.present.fit_problems``); and the sensor not moved by the
shift test (``cellcal.verify_power``: a shift detected with the stored frame's own one-sigma
counted, at least half the one a verify must catch). Nothing moves before the plan is
shown and approved (``--yes``). The early checks and the retry/replacement of empty poses are a
calibration's (``cellcal.procedures.checks``, ``steps.measure_poses``); a verify that is not a
dry run goes into the cell's history, which warns of drift (``cellcal.procedures.history``). Exit status 0 pass, 1 fail, 2 could not run. Metres inside; mm
on screen.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from cellcal import frames
from cellcal.cell import start_reference, start_tool_pose
from cellcal.config import CellConfig, load_cell
from cellcal.dataset import Dataset, read_dataset
from cellcal.drivers.sensors.averaging import robust_keep
from cellcal.errors import Aborted, ConfigError
from cellcal.geometry import Pose
from cellcal import verify_power
from cellcal.planning import resolve_home
from cellcal.procedures import checks, history, report_facts, retry, run
from cellcal.procedures.drivers_factory import Devices, open_devices
from cellcal.procedures.present import (MAX_OUTLIER_SHARE, PointFit,  # noqa: F401
                                        fit_problems, fit_rows, plan_table, rows_table)
from cellcal.procedures.steps import check_devices, run_poses
from cellcal.procedures.ui import Ui


@dataclass
class VerifyOutcome:
    passed: bool
    rms: float
    max_abs: float
    tolerance: float
    dataset_path: str
    report_path: Optional[str] = None
    max_tolerance: Optional[float] = None
    outlier_share_limit: Optional[float] = None
    shift: Optional[dict] = None

    @property
    def exit_code(self) -> int:
        return 0 if self.passed else 1

    def to_json_dict(self) -> dict:
        """``pass``, ``rms`` / ``max_abs`` (inliers, m), ``tolerance`` (the rms one, m),
        ``tolerances`` (every limit judged against, m and share), ``shift`` (the shift test,
        ``ShiftTest.to_dict``; None when it could not be computed), ``dataset`` and ``report``
        (paths)."""
        return {"pass": bool(self.passed), "rms": float(self.rms),
                "max_abs": float(self.max_abs), "tolerance": float(self.tolerance),
                "tolerances": {"rms_m": float(self.tolerance),
                               "max_abs_m": self.max_tolerance,
                               "outlier_share": self.outlier_share_limit},
                "shift": self.shift, "dataset": self.dataset_path, "report": self.report_path}


SPIKE_SIGMAS = 6.0


def inliers(e: np.ndarray, floor_m: float) -> np.ndarray:
    """Points that are not isolated spikes: within ``SPIKE_SIGMAS`` robust sigmas (at least
    ``floor_m``) of the median error. A sensor that moved shifts the errors coherently, which
    widens the MAD and is not rejected; a reflection or a speck of dust is."""
    return robust_keep(np.asarray(e, dtype=float), SPIKE_SIGMAS, floor_m)


def point_errors(mount: str, ds: Dataset, X: Pose, reference) -> list[np.ndarray]:
    """Signed point-to-surface distances (m), one array per sample."""
    out = []
    for s in ds.samples:
        if len(s.points) == 0:
            out.append(np.zeros(0))
            continue
        p = frames.points_in_carrier(mount, s.flange, X, s.points)
        out.append(np.asarray(reference.distance(p)).reshape(-1))
    return out


def verify(config: str, ui: Ui, dry_run: bool = False, out_dir: Optional[str] = None,
           devices: Optional[Devices] = None) -> VerifyOutcome:
    """Run a verify as described in the module docstring."""
    cell = load_cell(config)
    if cell.tool.calibrated is None and not dry_run:
        raise ConfigError(config, "tool.calibrated",
                          "no calibrated tool frame stored: run `cellcal calibrate` first")
    X, reference = start_tool_pose(cell), start_reference(cell)
    folder = Path(out_dir) if out_dir else run.default_out_dir(cell, "verify")
    ds_path = folder / "verify.jsonl"
    run.require_new(ds_path, resumable=False)
    if cell.tool.calibrated is not None and cell.tool.calibrated.reference is None:
        ui.print(f"[yellow]{config}: no reference stored with the calibrated tool frame "
                 "(tool.calibrated.reference): the verify judges against the drawing's "
                 "`reference`, which no solve has confirmed; a FAIL may be the reference's "
                 "error, not the sensor's[/yellow]")
    if dry_run:
        ui.print("[bold]dry run[/bold]: the cell's robot and sensor are replaced by simulated ones")
        if cell.tool.calibrated is None:
            ui.print("dry run: no calibrated tool frame stored, so the drawing's tool.initial "
                     "is verified")
    if devices is None:
        checks.check_driver_mix(cell, config, dry_run)
    dev = devices or open_devices(cell, dry_run)
    try:
        engine = run.engine_for(cell, dev, None, ui)
        info = engine.run(check_devices(cell.sensor.timeout_s))
        plan = run.make_plan(cell, resolve_home(cell), n_poses=cell.tolerances.verify_poses,
                             seed=cell.plan.seed + 1, config_path=config)
        stored = cell.tool.calibrated.time if cell.tool.calibrated else "nowhere (tool.initial)"
        ui.print(plan_table(plan, cell, f"Verify plan for {cell.name}: {len(plan.poses)} poses "
                                        f"with the tool frame stored {stored}"))
        caps, waypoints = run.check_paths(cell, dev, plan, config=config)
        ui.print(retry.REPLACEMENT_RULE)
        if not ui.confirm("Start the verify run (the robot will move)?"):
            raise Aborted("plan declined: nothing moved")
        writer = run.start_dataset(cell, dev, info, ds_path, plan, purpose="verify")
        notes: dict = {}
        skipped: list = []
        try:
            run.engine_for(cell, dev, writer, ui).run(
                run_poses(plan.home, plan.poses, set(), cell.sensor.timeout_s, config, skipped,
                          retry.SpareCandidates(cell, plan), ui.print, notes, caps, waypoints),
                observers=[ui.progress(len(plan.poses), label="verify pose"),
                           checks.ReadingsWatch(cell, X, reference, ds_path)])
        finally:
            writer.close()
        for pose_id, why in skipped:
            ui.print(f"[yellow]pose #{pose_id} skipped[/yellow]: {why}")
            notes.setdefault(pose_id, f"skipped: {why}")
    finally:
        dev.close()
    return judge_verify(cell, ds_path, X, reference, ui, folder, config, dry_run, notes)


def judge_verify(cell: CellConfig, ds_path: Path, X: Pose, reference, ui: Ui,
                 folder: Path, config: str = "CELL.yaml", dry_run: bool = False,
                 pose_notes: Optional[dict] = None) -> VerifyOutcome:
    """Judge a verify dataset (module docstring); ``config`` names the cell file in the
    messages and the history (none for a ``dry_run``), ``pose_notes`` go into the report."""
    ds = read_dataset(ds_path)
    errors = point_errors(cell.mount, ds, X, reference)
    allp = np.concatenate(errors) if errors else np.zeros(0)
    if allp.size == 0:
        raise ConfigError(str(ds_path), None, "no pose of the verify plan saw the reference")
    tol = cell.tolerances
    keep = inliers(allp, tol.verify_rms_mm / 1000.0)
    fit = PointFit.of(errors, keep)
    problems = fit_problems(fit, tol.verify_rms_mm, tol.verify_max_mm)
    shift = verify_power.verify_shift(cell, ds, X, reference)
    if shift is not None and shift.moved(cell):
        problems.append(shift.moved_text(cell))
    passed = not problems
    rows = fit_rows(fit, tol.verify_rms_mm, tol.verify_max_mm)
    if problems:
        rows.append(("not within the tolerances", "; ".join(problems)))
    rows += verify_power.verify_rows(cell, shift)
    rows.append(("verdict", "PASS" if passed else "FAIL"))
    ui.print(rows_table(rows, f"Verify {cell.name}"))
    verdict = "PASS: the stored tool frame still fits" if passed else \
        "FAIL: the stored tool frame no longer fits the measurements"
    facts = report_facts.verify_facts(cell, config, ds.header, MAX_OUTLIER_SHARE, dry_run)
    facts.pose_notes = dict(pose_notes or {})
    warning, unrecorded = history.after_verify(config, cell, fit.rms_inliers,
                                               fit.max_abs_inliers, passed, ds_path, dry_run,
                                               facts)
    if unrecorded:
        ui.print(f"[yellow]{unrecorded}[/yellow]")
    report = run.report_for(f"cellcal verify: {cell.name}", cell, ds, X, reference.to_dict(),
                            errors, rows, verdict, folder, "verify-report", facts=facts)
    if passed:
        ui.print("[green]PASS[/green]")
    else:
        start = "the stored frame" if cell.tool.calibrated is not None else \
            "the drawing's tool.initial"
        ui.print(f"[red]FAIL[/red]: recalibrate, starting from {start}: "
                 f"`cellcal calibrate --config {config}`")
    if warning:
        ui.print(f"[yellow]drift: {warning}[/yellow]")
    ui.print(f"dataset: {ds_path}\nreport: {report}")
    return VerifyOutcome(passed, fit.rms_inliers, fit.max_abs_inliers,
                         tol.verify_rms_mm / 1000.0, str(ds_path), str(report),
                         tol.verify_max_mm / 1000.0, MAX_OUTLIER_SHARE,
                         None if shift is None else shift.to_dict(cell))
