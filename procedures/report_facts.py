"""The facts a report states besides the result: what the run was made with (cell file, robot,
sensor, from the dataset header), what it was judged against (tolerances), what the plan
predicted against what the solve achieved, the controller values and the write-back.

Units: metres and radians in; mm and degrees in the texts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from cellcal.config import CellConfig
from cellcal.procedures.report import ReportFacts


def about_rows(cell: CellConfig, config_path: str, header, dry_run: bool = False
               ) -> list[tuple[str, str]]:
    """Date is added by the report; here: cell file, robot and sensor identity."""
    robot = (header.robot or {}) if header is not None else {}
    sensor = (header.sensor or {}) if header is not None else {}
    where = cell.robot.host if cell.robot.driver == "ur" and not dry_run else "simulated"
    rows = [("cell file", f"{Path(config_path).resolve()} (cell '{cell.name}', mount "
                          f"{cell.mount})"),
            ("robot", f"{robot.get('model', cell.robot.model)} at {where}"),
            ("robot serial", str(robot.get("serial", "unknown"))),
            ("robot software version", str(robot.get("version", "unknown"))),
            ("sensor", f"{cell.sensor.kind} sensor: {sensor.get('name', '?')}"),
            ("sensor profile", str(cell.sensor.profile or "none (simulated sensor)")),
            ("sensor port", str(cell.sensor.port or "none (simulated sensor)"))]
    if dry_run:
        rows.append(("dry run", "yes: the cell's robot and sensor were simulated"))
    return rows


def calibration_tolerances(cell: CellConfig, outlier_share: Optional[float] = None
                           ) -> list[tuple[str, str]]:
    t = cell.tolerances
    rows = [("position one-sigma", f"at most {t.position_std_mm:g} mm per axis"),
            ("orientation one-sigma", f"at most {t.orientation_std_deg:g} deg per axis"),
            ("rms of residuals", f"at most {t.rms_mm:g} mm")]
    if outlier_share is not None:
        rows.append(("outliers", f"at most {outlier_share:.0%} of the points"))
    return rows


def verify_tolerances(cell: CellConfig, outlier_share: float) -> list[tuple[str, str]]:
    t = cell.tolerances
    return [("rms point-to-surface error", f"at most {t.verify_rms_mm:g} mm"),
            ("largest error", f"at most {t.verify_max_mm:g} mm"),
            ("outliers (spikes) left out", f"at most {outlier_share:.0%} of the points"),
            ("verify poses", str(t.verify_poses))]


def _mm(v) -> str:
    return "n/a" if v is None else f"{v * 1000:.4f} mm"


def _deg(v) -> str:
    return "n/a" if v is None else f"{np.degrees(v):.4f} deg"


def sigma_rows(predicted: dict, spec: dict) -> list[tuple[str, str, str]]:
    """(component, predicted, achieved); ``predicted`` is the plan's
    (``Plan.to_dict()['predicted_std']``), achieved the result's ``std_larger`` (what the
    tolerances are judged on and the cell file stores; the model's had been shown)."""
    std = (spec or {}).get("std_larger") or (spec or {}).get("std") or {}
    rows = []
    for key, fmt, axes in (("position", _mm, "position along "),
                           ("orientation", _deg, "rotation about ")):
        pred = (predicted or {}).get(key) or [None] * 3
        got = std.get(key) or [None] * 3
        for i, a in enumerate("xyz"):
            rows.append((f"{axes}{a}", fmt(pred[i]), fmt(got[i])))
    return rows


def predicted_of(ds_path) -> dict:
    """The plan's prediction kept beside the dataset (``{"position": [3], "orientation": [3]}``,
    m and rad), or {} when there is no readable plan file."""
    import json  # noqa: PLC0415

    try:
        with open(str(ds_path) + ".plan.json", encoding="utf-8") as f:
            std = json.load(f).get("predicted_std") or {}
    except (OSError, ValueError, AttributeError):
        return {}
    return std if isinstance(std, dict) else {}


def calibration_facts(cell: CellConfig, config_path: str, header, ds_path, spec: dict,
                      exports: list[str], dry_run: bool) -> ReportFacts:
    t = cell.tolerances
    return ReportFacts(about=about_rows(cell, config_path, header, dry_run),
                       tolerances=calibration_tolerances(cell),
                       sigma_rows=sigma_rows(predicted_of(ds_path), spec), exports=exports,
                       tolerance_m=t.rms_mm / 1000.0,
                       tolerance_label=f"rms tolerance ±{t.rms_mm:g} mm")


def verify_facts(cell: CellConfig, config_path: str, header, outlier_share: float,
                 dry_run: bool = False) -> ReportFacts:
    t = cell.tolerances
    return ReportFacts(about=about_rows(cell, config_path, header, dry_run),
                       tolerances=verify_tolerances(cell, outlier_share),
                       tolerance_m=t.verify_max_mm / 1000.0,
                       tolerance_label=f"largest-error tolerance ±{t.verify_max_mm:g} mm",
                       write_back_text="verify never writes back")
