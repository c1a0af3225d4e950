"""The guided calibration run (``cellcal calibrate``).

Order, nothing moving before the plan is accepted: load the cell config; check every device
(one message listing all that fail); find the home pose (the config's, or jog there and press
Enter); plan (or read the saved plan ``--plan FILE``, checked to belong to this cell) and show
the plan; ask to start (``--yes``); move home and check the sensor sees the reference; visit
every pose (each appended to the dataset at once); solve; show and judge the result; write the
report; ask before writing back. ``--resume DATASET`` continues a run from its first
unfinished pose (the plan is kept beside the dataset; a dataset recorded with other devices is
refused, a complete one is solved without moving). Every device action is a step of the engine
(``cellcal.procedures.steps``). Early checks (``cellcal.procedures.checks``): a real robot with
a simulated sensor (or the reverse) is refused, frozen or absent readings stop the run after
the first poses. A pose where nothing was seen is measured again, then replaced
(``steps.measure_poses``). Every run that is not a dry run goes into the cell's history
(``cellcal.procedures.history``).

Exit status: 0 a result within the tolerances; 1 a result outside them, or the user declined
(the plan, or the write-back); 2 the config, a device or the plan is wrong (nothing moved).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from cellcal import frames, planfile
from cellcal.cell import start_reference, start_tool_pose
from cellcal.config import load_cell
from cellcal.dataset import DatasetWriter, read_dataset
from cellcal.errors import Aborted, CellcalError, ConfigError, SolveError
from cellcal.formatting import export_lines
from cellcal.planning import resolve_home
from cellcal.procedures import checks, history, report_facts, retry, run
from cellcal.procedures.drivers_factory import Devices, open_devices
from cellcal.procedures.present import (PointFit, fit_rows, judge, plan_table, result_rows,
                                        rows_table)
from cellcal.procedures.steps import check_devices, jogged_home, run_poses, set_tcp
from cellcal.procedures.ui import Ui
from cellcal.procedures.writeback import save_tool_frame


@dataclass
class CalibrateOptions:
    config: str
    yes: bool = False
    dry_run: bool = False
    resume: Optional[str] = None
    out_dir: Optional[str] = None
    jog: bool = False
    method: str = "gls"
    plan: Optional[str] = None       # a saved plan file (``cellcal plan``) to run


@dataclass
class CalibrationOutcome:
    exit_code: int
    dataset_path: str
    result: Any = None                   # cellcal.solver.SolveResult
    spec: Optional[dict] = None          # the spec's result dictionary
    ok: bool = False
    problems: list[str] = field(default_factory=list)
    report_path: Optional[str] = None
    written_back: bool = False


def calibrate(opts: CalibrateOptions, ui: Ui, devices: Optional[Devices] = None
              ) -> CalibrationOutcome:
    """Run a calibration as described in the module docstring."""
    cell = load_cell(opts.config)
    if opts.resume and (opts.plan or opts.jog):
        raise ConfigError(opts.resume, None, "--resume runs the plan kept beside the dataset: "
                                             "leave out --plan and --jog")
    if opts.resume:
        ds_path = Path(opts.resume)
        out_dir = ds_path.parent
        if opts.out_dir and Path(opts.out_dir).resolve() != out_dir.resolve():
            raise ConfigError(opts.resume, None, "--resume goes on in the dataset's own folder "
                                                 f"({out_dir}): leave out --out")
        plan = run.load_run_plan(ds_path, cell)
    else:
        out_dir = Path(opts.out_dir) if opts.out_dir else run.default_out_dir(cell, "calibrate")
        ds_path = out_dir / "calibration.jsonl"
        run.require_new(ds_path)
        plan = planfile.read_plan(opts.plan, cell) if opts.plan else None
    if opts.plan and not opts.resume:
        notice = planfile.home_notice(plan, cell)
        if notice:
            ui.print(f"[yellow]{opts.plan}: {notice}[/yellow]")
    if opts.dry_run:
        ui.print("[bold]dry run[/bold]: the cell's robot and sensor are replaced by simulated ones")
    if devices is None:
        checks.check_driver_mix(cell, opts.config, opts.dry_run)
    dev = devices or open_devices(cell, opts.dry_run)
    try:
        engine = run.engine_for(cell, dev, None, ui)
        info = engine.run(check_devices(cell.sensor.timeout_s))
        ui.print(f"devices ready: {dev.robot.name} ({info.model}, {info.version}), "
                 f"{dev.sensor.name}")
        if plan is None:
            home = None
            if opts.jog:
                home = engine.run(jogged_home(cell.sensor.timeout_s))
                if home is None:
                    raise Aborted("no home pose given (no Enter): nothing moved")
                ui.print("home read from the robot: flange "
                         f"{np.round(home.T_base_flange.as_ur(), 5)}")
            plan = run.make_plan(cell, home or resolve_home(cell), config_path=opts.config)
        return _run_plan(opts, ui, cell, dev, info, plan, ds_path, out_dir)
    finally:
        dev.close()


def _run_plan(opts, ui, cell, dev, info, plan, ds_path: Path, out_dir: Path
              ) -> CalibrationOutcome:
    ui.print(plan_table(plan, cell, f"Calibration plan for {cell.name}"))
    if opts.resume:
        writer, old = DatasetWriter.resume(ds_path)
        for w in old.warnings:          # a line cut off mid-write is dropped: said so
            ui.print(f"[yellow]{ds_path}: {w}[/yellow]")
        if old.header.mount != cell.mount or old.header.sensor.get("kind") != cell.sensor.kind:
            writer.close()
            raise ConfigError(str(ds_path), "mount",
                              "this dataset was not recorded with this cell config")
        try:
            checks.check_resume_header(old.header, cell, dev.sensor.name, info.serial, ds_path)
        except ConfigError:
            writer.close()
            raise
        done = {s.id for s in old.samples}
        if {p.id for p in plan.poses} <= done:
            writer.close()
            ui.print(f"all {len(plan.poses)} poses are already in {ds_path}: solving "
                     "(the robot does not move)")
            return _solve_and_finish(opts, ui, cell, dev, ds_path, out_dir)
        ui.print(f"resuming {ds_path}: {len(done & {p.id for p in plan.poses})} of "
                 f"{len(plan.poses)} poses already recorded")
        question = "Move to home and continue the run?"
    else:
        done = set()
        question = "Start the calibration run (the robot will move)?"
    try:
        caps, waypoints = run.check_paths(cell, dev, plan, done, opts.config)
    except CellcalError:
        if opts.resume:
            writer.close()
        raise
    ui.print(retry.REPLACEMENT_RULE)
    if not ui.confirm(question):
        if opts.resume:
            writer.close()
        raise Aborted("plan declined: nothing moved")
    if not opts.resume:
        writer = run.start_dataset(cell, dev, info, ds_path, plan)
    ui.print(f"dataset: {ds_path}")
    skipped: list = []
    notes: dict = {}
    try:
        todo = [p for p in plan.poses if p.id not in done]
        run.engine_for(cell, dev, writer, ui).run(
            run_poses(plan.home, plan.poses, done, cell.sensor.timeout_s, opts.config, skipped,
                      retry.SpareCandidates(cell, plan), ui.print, notes, caps, waypoints),
            observers=[ui.progress(len(plan.poses), len(plan.poses) - len(todo)),
                       checks.ReadingsWatch(cell, start_tool_pose(cell), start_reference(cell),
                                            ds_path)])
    except (KeyboardInterrupt, CellcalError):
        writer.close()
        ui.print(run.resume_hint(ds_path, plan, opts.config, "calibrate"), soft_wrap=True)
        raise
    finally:
        writer.close()
    for pose_id, why in skipped:
        ui.print(f"[yellow]pose #{pose_id} skipped[/yellow]: {why}")
        notes.setdefault(pose_id, f"skipped: {why}")
    return _solve_and_finish(opts, ui, cell, dev, ds_path, out_dir, notes)


def _solve_and_finish(opts, ui, cell, dev, ds_path: Path, out_dir: Path,
                      pose_notes: Optional[dict] = None) -> CalibrationOutcome:
    from cellcal.solver import solve  # noqa: PLC0415

    ds = read_dataset(ds_path)
    for w in ds.warnings:
        ui.print(f"[yellow]{w}[/yellow]")
    if sum(1 for s in ds.samples if len(s.points)) < 3:
        raise SolveError(f"{ds_path}: fewer than 3 poses saw the reference: nothing to solve")
    result = solve(ds, method=opts.method)
    spec = result.to_spec_dict()
    fit = solve_fit(result)
    verdict = judge(spec, cell.tolerances, cell.sensor.kind, fit)
    rows = result_rows(spec, cell.mount, fit_rows(fit, cell.tolerances.rms_mm))
    ui.print(rows_table(rows, "Calibration result"))
    per_pose = [f"#{smp.id} {np.sqrt(np.mean(np.square(r))) * 1000:.3f}" if len(r) else
                f"#{smp.id} -" for smp, r in zip(ds.samples, result.residuals_per_pose)]
    ui.print("residual rms per pose (mm; - = nothing seen): " + ", ".join(per_pose),
             soft_wrap=True)
    for n in verdict.notes:
        ui.print(f"note: {n}")
    if verdict.ok:
        text = "within the cell's tolerances"
        ui.print(f"[green]result {text}[/green]")
    else:
        text = "NOT within the cell's tolerances: " + "; ".join(verdict.problems)
        ui.print(f"[red]result {text}[/red]")
    out = CalibrationOutcome(0 if verdict.ok else 1, str(ds_path), result, spec, verdict.ok,
                             verdict.problems)
    facts = report_facts.calibration_facts(cell, opts.config, ds.header, ds_path, spec,
                                           export_lines(result.sensor_pose, cell.mount),
                                           opts.dry_run)
    facts.pose_notes = dict(pose_notes or {})
    try:
        out.written_back = _write_back(opts, ui, cell, dev, result, spec, verdict.ok, ds_path,
                                       ds.header)
        facts.written_back = out.written_back
        if not out.written_back and not opts.dry_run:
            out.exit_code = 1   # declined (or refused): the help says 1
    finally:
        unrecorded = history.finish_calibration(facts, opts.config, cell, spec, verdict.ok,
                                                out.written_back, opts.dry_run, ds_path)
        if unrecorded:
            ui.print(f"[yellow]{unrecorded}[/yellow]")
        report = run.report_for(f"cellcal calibration: {cell.name}", cell, ds,
                                result.sensor_pose, spec["reference"],
                                result.residuals_per_pose, rows, f"Result {text}", out_dir,
                                "report", result.history, verdict.notes, facts)
        out.report_path = str(report)
        ui.print(f"report: {report}")
    return out


def solve_fit(result) -> PointFit:
    """The fit of a solve, for the common judgement: every residual, the solver's inliers."""
    res = [np.asarray(r, dtype=float).reshape(-1) for r in result.residuals_per_pose]
    allr = np.concatenate(res) if res else np.zeros(0)
    return PointFit(int(allr.size), sum(1 for r in res if r.size), int(result.outliers),
                    float(np.sqrt(np.mean(allr ** 2))) if allr.size else float("nan"),
                    float(result.rms), float(result.max_abs))


def _write_back(opts, ui, cell, dev, result, spec, ok: bool, ds_path, header) -> bool:
    """Export lines, then (asked) the robot TCP and the cell file; ``header``: the dataset's,
    whose robot serial a real arm leaves in ``robot.serial``."""
    X = result.sensor_pose
    for line in export_lines(X, cell.mount):
        ui.print(line, soft_wrap=True)
    if opts.dry_run:
        ui.print("dry run: nothing written back (robot TCP and cell config unchanged)")
        return False
    tool = frames.sensor_is_tool(cell.mount)
    what = "set the robot's TCP and save the tool frame to " if tool else \
        "save the sensor frame to "
    if ok:
        if not ui.confirm(f"Write back: {what}{opts.config}?"):
            ui.print("not written back")
            return False
    elif not ui.explicit_yes(f"The result is outside the tolerances. Write back: {what}"
                             f"{opts.config} anyway?"):
        ui.print("[red]not written back[/red]: the result is outside the tolerances")
        return False
    if tool:
        run.engine_for(cell, dev, None, ui).run(set_tcp(X))
        from cellcal.drivers.ur.pendant import write_back_text  # noqa: PLC0415

        ui.print(write_back_text(X), soft_wrap=True)
    previous = start_tool_pose(cell)
    serial = (header.robot or {}).get("serial")
    save_tool_frame(opts.config, X, rms_m=spec["rms"], source=str(Path(ds_path).resolve()),
                    reference=spec["reference"], std=spec.get("std_larger"),
                    robot_serial=None if dev.truth() is not None else serial)
    d_mm, d_deg = previous.distance_to(X)
    # (a first calibration has no stored frame to keep: "previous value kept in tool.history"
    # beside an empty history; an outside audit)
    if cell.tool.calibrated is not None:
        kept, since = "previous value kept in tool.history", "the stored frame"
    else:
        kept, since = "the first stored frame; tool.initial is unchanged", "tool.initial"
    ui.print(f"tool frame saved to {opts.config} ({kept}; it moved {d_mm * 1000:.3f} mm, "
             f"{np.degrees(d_deg):.4f} deg from {since})")
    return True
