"""The cell's history: one JSON line per calibrate and verify run, next to the cell file
(``CELL.history.jsonl`` beside ``CELL.yaml``), and the drift read from it.

A line (metres, radians, ISO 8601 UTC times)::

    {"time": ..., "kind": "calibrate", "pose": [x, y, z, rx, ry, rz], "std": {...} (the larger),
     "rms": m, "ok": bool, "written_back": bool, "dataset": path,
     "robot_noise": {"position": m, "orientation": rad} (the solve's estimate from the data)}
    {"time": ..., "kind": "verify", "rms": m, "max_abs": m, "pass": bool,
     "tolerance": m (the rms one), "dataset": path}

``load`` checks every line (``check_line``: the fields above that are read, their types,
lengths and finite values); a line that is not UTF-8, not JSON or not a history line is
skipped with a ``file:line`` warning naming the field.

``drift_warning`` fits a straight line to the verify rms over time (the last ``TREND_RUNS``
verifies, at least 3) and warns when it reaches the verify rms tolerance within
``tolerances.drift_horizon_days``. Dry runs are not recorded (they measure nothing real). ``robot_error`` turns the calibrations'
robot noise estimates into the empirical robot error a plan is designed for.
"""

from __future__ import annotations

import json
import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Optional

import numpy as np

from cellcal.errors import ConfigError
from cellcal.geometry import Pose
from cellcal.procedures.history_lines import check_line

TREND_RUNS = 10
MIN_TREND_RUNS = 3


def history_path(config_path: str | Path) -> Path:
    p = Path(config_path)
    return p.with_name(p.stem + ".history.jsonl")


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def append(config_path: str | Path, entry: dict) -> Path:
    """Append one line (flushed and fsynced); ``time`` is added when missing."""
    path = history_path(config_path)
    line = {"time": _now(), **entry}
    text = json.dumps(line, allow_nan=False) + "\n"
    try:
        with open(path, "a", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:  # a directory, permission denied, a full disk ...
        raise ConfigError(str(path), None, f"cannot write: {e.strerror or e}") from None
    return path


def record_calibration(config_path, spec: dict, ok: bool, written_back: bool, dataset) -> Path:
    return append(config_path, {"kind": "calibrate", "pose": [float(x) for x in spec["sensor_pose"]],
                                "std": spec.get("std_larger") or spec.get("std"),
                                "rms": spec.get("rms"), "ok": bool(ok),
                                "written_back": bool(written_back),
                                "dataset": str(Path(dataset).resolve()),
                                "robot_noise": _robot_noise(spec)})


def _robot_noise(spec: dict) -> Optional[dict]:
    """The per-pose noise model's robot part the solve estimated from the data (m, rad)."""
    n = spec.get("noise_model") or spec.get("noise") or {}
    p, o = n.get("robot_position"), n.get("robot_orientation")
    if p is None or not p > 0:
        return None
    # an orientation part estimated at (about) 0 says "not seen", not "none": the data sheet's
    # stays (below 1 µrad the variance-component estimate has hit its floor)
    return {"position": float(p), "orientation": float(o) if o is not None and o > 1e-6 else None}


#: calibrations a plan needs in the history before it trusts their robot noise
MIN_CALIBRATIONS = 2


def robot_error(config_path: str | Path):
    """The empirical robot error of the cell (median over its calibrations' robot noise
    estimates) as a ``cellcal.plan_noise.RobotError``, or ``None`` with fewer than
    ``MIN_CALIBRATIONS`` calibrations that estimated one."""
    from cellcal.plan_noise import RobotError  # noqa: PLC0415

    entries, _problems = load(config_path)
    found = [e["robot_noise"] for e in entries
             if e["kind"] == "calibrate" and isinstance(e.get("robot_noise"), dict)]
    if len(found) < MIN_CALIBRATIONS:
        return None
    pos = float(np.median([f["position"] for f in found]))
    ors = [f["orientation"] for f in found if f.get("orientation") is not None]
    return RobotError(pos, float(np.median(ors)) if ors else None,
                      f"cell history: median of {len(found)} calibrations' robot noise")


def record_verify(config_path, rms: float, max_abs: float, passed: bool, tolerance: float,
                  dataset) -> Path:
    return append(config_path, {"kind": "verify", "rms": float(rms), "max_abs": float(max_abs),
                                "pass": bool(passed), "tolerance": float(tolerance),
                                "dataset": str(Path(dataset).resolve())})


def _read_lines(path: Path) -> list[bytes]:
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:  # a directory, permission denied, an I/O error ...
        raise ConfigError(str(path), None, f"cannot read: {e.strerror or e}") from None
    return raw.split(b"\n")


def load(config_path: str | Path) -> tuple[list[dict], list[str]]:
    """(entries in file order, each with ``_t`` a datetime; warnings ``file:line: ...`` for
    the lines skipped: not UTF-8, not JSON, or JSON but not a history line (``check_line``,
    naming the field)). A history file that cannot be read is a ``ConfigError``."""
    path = history_path(config_path)
    entries, warnings = [], []
    if not path.exists():
        return entries, warnings
    for n, raw in enumerate(_read_lines(path), 1):
        if not raw.strip():
            continue
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError:
            warnings.append(f"{path}:{n}: not a history line (not UTF-8 text), skipped")
            continue
        try:
            e = json.loads(line)
        except (ValueError, RecursionError):
            warnings.append(f"{path}:{n}: not a history line (not JSON), skipped")
            continue
        try:
            t = check_line(e)
        except (ValueError, RecursionError) as err:
            warnings.append(f"{path}:{n}: not a history line ({err}), skipped")
            continue
        e["_t"] = t
        entries.append(e)
    return entries, warnings


def tool_change(entries: list[dict]) -> list[tuple[datetime, float, float]]:
    """(time, mm, deg) of each calibration's tool frame from the first one's."""
    cals = [e for e in entries if e["kind"] == "calibrate" and e.get("pose")]
    if not cals:
        return []
    T0 = Pose.from_ur(cals[0]["pose"])
    out = []
    for e in cals:
        T = Pose.from_ur(e["pose"])
        d = T0.inverse() @ T
        out.append((e["_t"], float(np.linalg.norm(T.t - T0.t)) * 1000.0,
                    float(np.degrees(np.linalg.norm(d.log()[3:])))))
    return out


def series(entries: list[dict]) -> dict:
    """Drift plot series (report): name -> [(datetime, mm)]."""
    return {"verify rms (mm)": [(e["_t"], e["rms"] * 1000.0) for e in entries
                                if e["kind"] == "verify"],
            "tool frame change from the first calibration (mm)":
                [(t, mm) for t, mm, _ in tool_change(entries)]}


def drift_warning(entries: list[dict], tolerance_mm: float, horizon_days: float
                  ) -> Optional[str]:
    """A sentence when the verify rms trend reaches ``tolerance_mm`` within ``horizon_days``."""
    ver = [e for e in entries if e["kind"] == "verify"][-TREND_RUNS:]
    if len(ver) < MIN_TREND_RUNS:
        return None
    t0 = ver[0]["_t"]
    days = np.array([(e["_t"] - t0).total_seconds() / 86400.0 for e in ver])
    rms_mm = np.array([e["rms"] * 1000.0 for e in ver])
    if np.ptp(days) < 1e-6:
        return None
    slope, icept = np.polyfit(days, rms_mm, 1)
    if slope <= 0:
        return None
    now_fit = icept + slope * days[-1]
    if now_fit >= tolerance_mm:
        return (f"the verify error has grown by {slope:.4f} mm a day over the last {len(ver)} "
                f"verifies and is at the tolerance ({tolerance_mm:g} mm) already: recalibrate")
    left = (tolerance_mm - now_fit) / slope
    if left > horizon_days:
        return None
    when = f"{left:.0f} days" if left >= 1.5 else f"{left * 24:.0f} hours"
    return (f"at this rate the error reaches {tolerance_mm:g} mm in about {when} (verify rms "
            f"grows {slope * 1000:.1f} um a day over the last {len(ver)} verifies): plan a "
            "recalibration")


def _kept(write, *args) -> str:
    """``write(*args)``; ``""``, or the sentence saying the run is not in the history (a history
    file that cannot be written: the run's result stands)."""
    try:
        write(*args)
    except ConfigError as e:
        return f"this run is not recorded in the history: {e}"
    return ""


def _entries(config_path) -> list[dict]:
    try:
        return load(config_path)[0]
    except ConfigError:          # said when it was written; the report has no drift plot
        return []


def after_verify(config_path, cell, rms: float, max_abs: float, passed: bool, dataset,
                 dry_run: bool, facts=None) -> tuple[Optional[str], str]:
    """Record a verify (not a dry run), fill the report's drift plot; (the drift warning or
    None, ``""`` or the sentence saying the verify could not be recorded)."""
    tol = cell.tolerances
    problem = "" if dry_run else _kept(record_verify, config_path, rms, max_abs, passed,
                                       tol.verify_rms_mm / 1000.0, dataset)
    entries = _entries(config_path)
    if facts is not None:
        facts.history, facts.history_tolerance_mm = series(entries), tol.verify_rms_mm
    if dry_run:
        return None, problem
    return drift_warning(entries, tol.verify_rms_mm, tol.drift_horizon_days), problem


def finish_calibration(facts, config_path, cell, spec: dict, ok: bool, written_back: bool,
                       dry_run: bool, dataset) -> str:
    """Record a calibration (not a dry run) and fill the report's write-back and drift facts;
    ``""`` or the sentence saying it could not be recorded."""
    if dry_run:
        facts.write_back_text = "dry run: nothing written back"
    elif written_back:
        from cellcal import frames  # noqa: PLC0415

        facts.write_back_text = (f"robot TCP and {config_path}"
                                 if frames.sensor_is_tool(cell.mount) else str(config_path))
    else:
        facts.write_back_text = "the cell file and the robot are unchanged"
    problem = "" if dry_run else _kept(record_calibration, config_path, spec, ok,
                                       written_back, dataset)
    facts.history = series(_entries(config_path))
    return problem
