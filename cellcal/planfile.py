"""The plan file: one JSON object, the header then the plan's body (``Plan.to_dict``).

``{"format": "cellcal-plan", "version": 2, "cell": NAME, "fingerprint": "sha256:...",
"purpose": "calibrate" | "verify", "settings": {field: value}, "home": pose, "poses": [pose...],
"predicted_std": {...}, "unobservable": [...], ...}`` (no ``purpose``: a calibration's); a pose
is ``{"id", "flange": UR pose (m, rad), "q": joints (rad)}``. ``cellcal plan`` writes it,
``cellcal calibrate --plan FILE`` runs it, and every run keeps its plan beside its dataset
(``DATASET.plan.json``) so that ``--resume`` visits the same poses. ``fingerprint`` is
``cellcal.cell.fingerprint`` of the cell it was made for: a plan is only run on a cell whose
robot, sensor geometry, reference and limits are the same; ``settings`` holds those fields'
values, so that a refusal names the ones that changed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from cellcal.cell import FINGERPRINT_FIELDS, fingerprint, fingerprint_of, fingerprint_settings
from cellcal.errors import CellcalError, ConfigError, PlanError
from cellcal.planning import Plan, resolve_home

HOME_SAME_M = 1e-3            # a plan's home this close to the cell's (position, rotation) is
HOME_SAME_RAD = np.radians(0.5)   # the same home
JOINTS_FLANGE_M = 1e-4        # a pose's joints reach its flange pose this closely (the file
JOINTS_FLANGE_RAD = 1e-4      # holds both to 1e-16; the robot model's own fk: the same arm)

FORMAT = "cellcal-plan"
VERSION = 2


PURPOSES = ("calibrate", "verify")


def plan_document(plan: Plan, cell, purpose: str = "calibrate") -> dict:
    """The file's object: header (format, version, cell name, fingerprint, purpose) and the
    plan."""
    return {"format": FORMAT, "version": VERSION, "cell": cell.name,
            "fingerprint": fingerprint(cell), "purpose": purpose,
            "settings": fingerprint_settings(cell), **plan.to_dict()}


def write_plan(path: str | Path, plan: Plan, cell, purpose: str = "calibrate") -> str:
    """Write the plan file atomically (flushed and fsynced); returns its path. ``purpose``:
    ``calibrate`` or ``verify`` (a verify's poses are chosen for detection, not estimation)."""
    if purpose not in PURPOSES:
        raise ValueError(f"purpose {purpose!r}: one of {PURPOSES}")
    path = str(path)
    tmp = path + ".tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(plan_document(plan, cell, purpose), f, indent=1)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        raise CellcalError(f"{path}: cannot write the plan ({e.strerror})") from None
    return path


def _changed(data: dict, cell) -> str:
    """What differs between the plan's cell and ``cell``: the fields named, with both values
    where they are short; every fingerprinted field where the plan does not say (an older
    plan, or settings that do not match its own fingerprint)."""
    was = data.get("settings")
    if not isinstance(was, dict) or fingerprint_of(was) != data.get("fingerprint"):
        return f"{', '.join(FINGERPRINT_FIELDS)} must be the same"
    now = fingerprint_settings(cell)
    parts = []
    for name in FINGERPRINT_FIELDS:
        if name not in was:         # a field an earlier cellcal did not fingerprint
            parts.append(f"{name} not recorded in the plan, made by an earlier cellcal")
        elif was.get(name) != now[name]:
            a, b = json.dumps(was.get(name)), json.dumps(now[name])
            parts.append(f"{name} {a} in the plan, {b} now" if len(a) + len(b) <= 80
                         else f"{name} differs")
    return "; ".join(parts)


def _numbers(v, n: int) -> bool:
    return isinstance(v, list) and len(v) == n and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x) for x in v)


def _what(v) -> str:
    if isinstance(v, list):
        return f"{len(v)} values" if len(v) != 6 else "not all finite numbers"
    return "missing" if v is None else f"{type(v).__name__} {str(v)[:40]!r}"


def _named(home, poses) -> list:
    """[(``home`` / ``poses[k]``: the field's name in the file, the pose)...]."""
    return [("home", home)] + [(f"poses[{k}]", p) for k, p in enumerate(poses)]


def _check_poses(path: str, data: dict) -> None:
    """The home and every pose a dict with an ``id``, a ``flange`` UR pose (6 numbers: m, rad)
    and optional ``q`` (6 joint angles, rad): a ``ConfigError`` naming the pose and field."""
    poses = data.get("poses")
    if not isinstance(poses, list):
        raise ConfigError(path, "poses", "missing or not a list of poses")
    for where, pose in _named(data.get("home"), poses):
        if not isinstance(pose, dict):
            raise ConfigError(path, where, "missing or not a pose object")
        pid = pose.get("id")
        if not isinstance(pid, int) or isinstance(pid, bool):
            raise ConfigError(path, f"{where}.id", f"{pid!r}: a whole number expected")
        if not _numbers(pose.get("flange"), 6):
            raise ConfigError(path, f"{where}.flange", f"{_what(pose.get('flange'))}: a UR pose "
                                                       "of 6 finite numbers (m, rad) expected")
        if pose.get("q") is not None and not _numbers(pose["q"], 6):
            raise ConfigError(path, f"{where}.q", f"{_what(pose['q'])}: 6 finite joint angles "
                                                  "(rad) expected")


def home_notice(plan: Plan, cell) -> str:
    """A sentence when the plan's home is not the cell's configured one (the run goes to the
    plan's home, where its poses start), else ``""``."""
    try:
        home = resolve_home(cell)
    except PlanError:
        return ""
    a = plan.home.T_base_flange
    dt, dr = a.distance_to(home.T_base_flange)
    if dt <= HOME_SAME_M and dr <= HOME_SAME_RAD:
        return ""
    return (f"this plan's home is not the cell's home ({dt * 1e3:.1f} mm, "
            f"{np.degrees(dr):.1f} deg apart): the run goes to the plan's home, flange "
            f"{np.round(a.as_ur(), 4).tolist()}; make the plan again with `cellcal plan` to "
            "start from the cell's")


def read_plan(path: str | Path, cell=None, missing: str = "no such file",
              mismatch: str | None = None, purpose: str | None = "calibrate") -> Plan:
    """Read a plan file; with ``cell``, check it was made for this cell (``ConfigError``
    naming the file and what differs, after ``mismatch`` when given), and with ``purpose``
    that it was made for that (a file without one is a calibration's). ``missing`` is the
    message for a file not there."""
    path = str(path)
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except FileNotFoundError:
        raise ConfigError(path, None, missing) from None
    except (OSError, ValueError) as e:
        raise ConfigError(path, None, f"not a cellcal plan file ({e})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(path, "format", f"not a cellcal plan file (expected \"{FORMAT}\")")
    if data.get("version") != VERSION:
        raise ConfigError(path, "version", f"plan version {data.get('version')!r} is not "
                                           f"supported (this cellcal reads version {VERSION}): "
                                           "make the plan again with `cellcal plan`")
    made_for = data.get("purpose", "calibrate")
    if purpose is not None and made_for != purpose:
        raise ConfigError(path, "purpose", f"this is a {made_for} plan, not a {purpose} one "
                                           f"(its poses were chosen for a {made_for} run): "
                                           f"start a new {purpose} run instead")
    if cell is not None and not data.get("fingerprint"):
        raise ConfigError(path, "fingerprint", "missing: this plan says nothing of the cell it "
                                               "was made for: make the plan again with "
                                               "`cellcal plan`")
    if cell is not None and data.get("fingerprint") != fingerprint(cell):
        made = (f"the cell '{data.get('cell')}' with other settings than '{cell.name}' has now "
                f"({_changed(data, cell)})")
        raise ConfigError(path, "fingerprint", f"{mismatch} (its plan was made for {made})"
                          if mismatch else f"this plan was made for {made}: make the plan "
                          "again with `cellcal plan`")
    _check_poses(path, data)
    try:
        plan = Plan.from_dict(data)
    except KeyError as e:
        raise ConfigError(path, str(e.args[0]), "missing: not a whole cellcal plan file; make "
                                                "the plan again with `cellcal plan`") from None
    except (ValueError, TypeError) as e:
        raise ConfigError(path, None, f"not a cellcal plan file ({type(e).__name__}: {e})"
                          ) from None
    if not plan.poses:
        raise ConfigError(path, "poses", "the plan has no pose")
    if cell is not None:
        _check_joints_give_flange(path, plan, cell)
    return plan


def _check_joints_give_flange(path: str, plan: Plan, cell) -> None:
    """Every pose's ``q`` reaches its ``flange`` (forward kinematics of the cell's robot, within
    ``JOINTS_FLANGE_M`` / ``JOINTS_FLANGE_RAD``): the table shown for approval is drawn from the
    flange poses, the robot is driven by the joints, and a file where they disagree would run
    other poses than the ones approved."""
    from cellcal.kinematics import UrArm  # noqa: PLC0415

    arm = UrArm(cell.robot.model)
    for where, pose in _named(plan.home, plan.poses):
        if pose.q is None:
            continue
        dt, dr = arm.fk(pose.q).distance_to(pose.T_base_flange)
        if dt > JOINTS_FLANGE_M or dr > JOINTS_FLANGE_RAD:
            raise ConfigError(path, f"{where}.q", f"its joints put the flange {dt * 1e3:.1f} mm "
                                                  f"/ {np.degrees(dr):.2f} deg from the pose's "
                                                  "flange: the plan was edited or made for "
                                                  "another robot; make it again with "
                                                  "`cellcal plan`")
