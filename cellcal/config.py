"""The cell configuration (YAML), validated with pydantic.

Units: metres and radians unless a field's name says otherwise (``_deg``, ``_mm``, ``_s``).
Poses are UR ``[x, y, z, rx, ry, rz]``. Unknown fields are errors, and every error names the
file and the dotted field (``ConfigError``).
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Callable, Literal, Optional, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from cellcal.errors import ConfigError
from cellcal.references import Reference, ReferenceFieldError, parse_reference
from cellcal.units_check import units_plausible

PoseList = list[float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _check_pose(v: list[float]) -> list[float]:
    if len(v) != 6 or not all(math.isfinite(x) for x in v):
        raise ValueError("a pose is 6 finite numbers [x, y, z, rx, ry, rz] (m, rad)")
    return v


class _ReferenceSection(_Strict):
    """A reference section; its values are checked by ``cellcal.references.parse_reference``,
    the same rules a dataset header's reference meets."""

    @model_validator(mode="after")
    def _valid(self):
        parse_reference(self.model_dump(), "reference")   # ReferenceFieldError names the field
        return self

    def to_reference(self) -> Reference:
        """This section as a ``cellcal.references`` value (``Plane`` / ``Sphere``)."""
        return parse_reference(self.model_dump(), "reference")


class PlaneConfig(_ReferenceSection):
    kind: Literal["plane"]
    normal: list[float] = Field(min_length=3, max_length=3)
    offset: float


class SphereConfig(_ReferenceSection):
    kind: Literal["sphere"]
    center: list[float] = Field(min_length=3, max_length=3)
    radius: float
    radius_known: bool = True


ReferenceConfig = Union[PlaneConfig, SphereConfig]


class RobotConfig(_Strict):
    driver: Literal["sim", "ur"] = "sim"
    model: str = "UR5e"
    host: Optional[str] = Field(None, description="the controller's address (driver ur)")
    repeatability_m: float = Field(3e-5, ge=0, description="one-sigma flange position noise")
    repeatability_rad: float = Field(2e-5, ge=0, description="one-sigma flange orientation noise")
    settle_packets: int = Field(5, ge=1)
    # --- UR link safety (issue 12): the arm this cell is for, and how the link may run ---
    serial: Optional[str] = Field(
        None, description="serial number of the arm the cell was set up on (a different one "
                          "is a warning: recalibrate)")
    allow_reduced_mode: bool = Field(
        False, description="calibration may run in the controller's reduced mode; if false it "
                           "is refused before the first move (never aborted after it)")
    watchdog_hz: float = Field(
        4.0, ge=0, le=100, description="ur_rtde RTDE watchdog: a dead cellcal stops the arm "
                                       "within 1/watchdog_hz s plus the stop ramp (0: off)")
    upper_registers: bool = Field(
        False, description="ur_rtde uses RTDE registers 24-47 (fieldbus adapters use 0-23)")
    # --- steady poses (issue 12): settle, then average the flange over the window ---
    settle_s: float = Field(0.3, ge=0, description="wait after the arm is still, s")
    pose_window_s: float = Field(0.2, ge=0, description="average actual_TCP_pose over this, s")
    max_pose_spread_m: float = Field(2e-5, gt=0, description="re-measure above this spread, m")
    pose_retries: int = Field(3, ge=0, description="re-measurements of a pose that rings")
    # --- end of the UR link fields ---


class SensorConfig(_Strict):
    kind: Literal["point", "stripe", "cloud"]
    driver: Literal["sim", "serial", "modbus"] = "sim"
    profile: Optional[str] = None
    port: Optional[str] = None
    device_id: int = 1
    noise_m: float = Field(1e-5, ge=0)
    range_m: tuple[float, float] = (0.05, 0.5)
    fov_deg: float = Field(30.0, gt=0, lt=180)
    points: int = Field(10, ge=1)
    averaging: int = Field(1, ge=1)
    timeout_s: float = Field(1.0, gt=0)

    @model_validator(mode="after")
    def _profile_needed(self):
        if self.driver != "sim" and (self.profile is None or self.port is None):
            raise ValueError(f"driver '{self.driver}' needs 'profile' and 'port'")
        if not 0 <= self.range_m[0] < self.range_m[1]:
            raise ValueError("range_m is [near, far] with 0 <= near < far")
        return self


class CalibratedTool(_Strict):
    pose: PoseList
    time: str
    rms_m: Optional[float] = None
    source: Optional[str] = None
    reference: Optional[ReferenceConfig] = Field(
        None, discriminator="kind", description="the reference as solved with this pose")
    std_position_mm: Optional[list[Optional[float]]] = Field(
        None, min_length=3, max_length=3, description="this pose's one-sigma along the parent "
        "frame's axes (the larger of the model's and the jackknife's), mm; null where held")
    std_orientation_deg: Optional[list[Optional[float]]] = Field(
        None, min_length=3, max_length=3, description="about the sensor's own axes, deg")

    _pose = field_validator("pose")(classmethod(lambda cls, v: _check_pose(v)))


class ToolConfig(_Strict):
    initial: PoseList = Field(description="first guess of the unknown sensor pose")
    calibrated: Optional[CalibratedTool] = None
    history: list[CalibratedTool] = Field(default_factory=list)

    _pose = field_validator("initial")(classmethod(lambda cls, v: _check_pose(v)))


class HomeConfig(_Strict):
    q: Optional[list[float]] = Field(None, min_length=6, max_length=6)
    flange: Optional[PoseList] = None

    @model_validator(mode="after")
    def _one(self):
        if self.q is None and self.flange is None:
            raise ValueError("give the home pose as joints 'q' (rad) or as a 'flange' pose")
        if self.flange is not None:
            _check_pose(self.flange)
        return self


class WorkspaceBox(_Strict):
    min: list[float] = Field(min_length=3, max_length=3)
    max: list[float] = Field(min_length=3, max_length=3)

    @model_validator(mode="after")
    def _ordered(self):
        if any(a >= b for a, b in zip(self.min, self.max)):
            raise ValueError("workspace 'min' must be below 'max' on every axis")
        return self


class LimitsConfig(_Strict):
    speed_m_s: float = Field(0.1, gt=0, le=1.0)
    accel_m_s2: float = Field(0.5, gt=0, le=5.0)
    joint_speed_rad_s: float = Field(0.5, gt=0, le=3.2)
    joint_accel_rad_s2: float = Field(1.0, gt=0, le=10.0)
    workspace: WorkspaceBox = Field(description="box for the flange position, base frame, m")
    min_singularity: float = Field(0.02, ge=0, description="smallest allowed manipulability")
    # --- paths between poses (issue 12, cellcal.paths) ---
    reference_clearance_m: float = Field(
        0.03, ge=0, description="the sensor body stays this far from the reference on every path")
    sensor_radius_m: float = Field(
        0.0, ge=0, description="the sensor body: a sphere of this radius around its origin")
    sensor_speed_m_s: Optional[float] = Field(
        None, gt=0, description="largest sensor speed on a path (default: speed_m_s)")
    # --- end of the path fields ---


class PlanConfig(_Strict):
    poses: int = Field(15, ge=3)
    candidates: int = Field(2000, ge=10)
    tilt_deg: float = Field(25.0, ge=0, le=80)
    roll_deg: float = Field(60.0, ge=0, le=180)
    standoff_m: float = Field(0.03, ge=0)
    seed: int = 0
    target_std_mm: float = Field(0.05, gt=0)
    target_std_deg: float = Field(0.02, gt=0)
    # the plan's promise (cellcal.planning, cellcal.design)
    margin: float = Field(0.15, ge=0, lt=1, description="plans predict one-sigma at most "
                          "(1 - margin) x the target")
    hold: list[Literal["position", "orientation", "reference"]] = Field(
        default_factory=list, description="parts held at their first guess, not designed for")
    time_budget_s: float = Field(4.0, gt=0, description="safety deadline of the selection")
    check_seeds: int = Field(30, ge=0, description="simulated solves `cellcal plan` shows")


class TolerancesConfig(_Strict):
    position_std_mm: float = Field(0.1, gt=0, description="largest acceptable one-sigma, mm")
    orientation_std_deg: float = Field(0.05, gt=0)
    rms_mm: float = Field(0.1, gt=0, description="largest acceptable solve rms, mm")
    verify_rms_mm: float = Field(0.2, gt=0, description="verify passes below this rms, mm")
    verify_max_mm: float = Field(0.6, gt=0)
    verify_poses: int = Field(8, ge=3)
    # what a verify must detect (cellcal.verify_power)
    verify_detect_mm: Optional[float] = Field(
        None, gt=0, description="sensor shift a verify must catch (default position_std_mm)")
    verify_detect_deg: Optional[float] = Field(None, gt=0,
                                               description="default orientation_std_deg")
    verify_power: float = Field(0.95, gt=0, lt=1, description="probability of catching it")
    verify_false_alarm: float = Field(0.01, gt=0, lt=0.5)
    drift_horizon_days: float = Field(30.0, gt=0, description="verify warns when the error "
                                      "trend reaches verify_rms_mm within this many days")


class SimulationConfig(_Strict):
    """The truth of the simulated world (sim drivers and emulators)."""

    seed: int = 1
    sensor_pose: PoseList
    reference: ReferenceConfig = Field(discriminator="kind")
    spike_rate: float = Field(0.0, ge=0, le=1)
    dropout_rate: float = Field(0.0, ge=0, le=1)
    quantum_m: float = Field(0.0, ge=0)

    _pose = field_validator("sensor_pose")(classmethod(lambda cls, v: _check_pose(v)))


class CellConfig(_Strict):
    name: str
    mount: Literal["flange", "cell"]
    robot: RobotConfig
    sensor: SensorConfig
    reference: ReferenceConfig = Field(discriminator="kind")
    tool: ToolConfig
    home: HomeConfig
    limits: LimitsConfig
    plan: PlanConfig = Field(default_factory=PlanConfig)
    tolerances: TolerancesConfig = Field(default_factory=TolerancesConfig)
    simulation: Optional[SimulationConfig] = None


def _field_path(loc: tuple) -> str:
    parts = []
    for p in loc:
        if isinstance(p, int):
            parts.append(f"[{p}]")
        elif p in ("plane", "sphere"):  # discriminator tags
            continue
        else:
            parts.append(("." if parts else "") + str(p))
    return "".join(parts)


def _model_of(annotation):
    """The pydantic model classes an annotation can hold (through Optional/Union/list)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    if get_origin(annotation) is not None:
        return [m for a in get_args(annotation) for m in _model_of(a)]
    return []


def known_fields(model: type, loc: tuple) -> list[str]:
    """The field names valid where ``loc`` (a pydantic error location, its last part the bad
    key) points, inside ``model``."""
    models = [model]
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        nxt = []
        for m in models:
            if part in m.model_fields:
                nxt += _model_of(m.model_fields[part].annotation)
            else:  # a discriminator tag such as 'plane'
                nxt += [m]
        models = nxt
        tagged = [m for m in models if "kind" in m.model_fields and
                  part in get_args(m.model_fields["kind"].annotation)]
        models = tagged or models
    return sorted({name for m in models for name in m.model_fields})


def unknown_field_message(model: type, loc: tuple) -> str:
    key = str(loc[-1])
    names = known_fields(model, loc)
    close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
    if close:
        return f"unknown field '{key}': did you mean '{close[0]}'?"
    return f"unknown field '{key}' (known here: {', '.join(names)})"


def validation_error_to_config_error(path: str, err: ValidationError,
                                     model: type = None) -> ConfigError:
    """The first pydantic error as a ``ConfigError`` naming the file and the dotted field. An
    unknown field comes first (a misspelled key also makes its right name "missing") and is
    named with the closest valid name."""
    errors = err.errors()
    extra = [e for e in errors if e["type"] == "extra_forbidden"]
    first = extra[0] if extra else errors[0]
    field = _field_path(first["loc"])
    msg = first["msg"].removeprefix("Value error, ")
    cause = (first.get("ctx") or {}).get("error")
    if isinstance(cause, ReferenceFieldError):       # the shared reference rules name the field
        field = ".".join([field] + cause.field.split(".")[1:])
        msg = cause.message
    if first["type"] == "extra_forbidden":
        msg = unknown_field_message(model or CellConfig, first["loc"])
    elif first["type"] == "missing":
        msg = "missing field"
    if extra:  # a misspelled key's right name, reported "missing", is not another problem
        typos = {(tuple(e["loc"][:-1]), str(e["loc"][-1])) for e in extra}
        errors = [e for e in errors if not (e["type"] == "missing" and any(
            parent == tuple(e["loc"][:-1]) and difflib.get_close_matches(
                str(e["loc"][-1]), [key], n=1, cutoff=0.6) for parent, key in typos))]
    more = len(errors) - 1
    if more:
        msg += f" (and {more} more problem{'s' if more > 1 else ''})"
    return ConfigError(path, field, msg)


def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping; a file that cannot be read (missing, a directory, not permitted,
    not UTF-8 text, any ``OSError``) or a YAML syntax error is a ``ConfigError`` naming the
    file."""
    path = str(path)
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise ConfigError(path, None, "no such file") from None
    except OSError as e:  # a directory, permission denied, an I/O error ...
        raise ConfigError(path, None, f"cannot read: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw.count(b"\n", 0, e.start) + 1
        raise ConfigError(path, None, f"not UTF-8 text at line {line}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ConfigError(path, None, f"not valid YAML{where}") from None
    if not isinstance(data, dict):
        raise ConfigError(path, None, "expected a mapping at the top level")
    return data


#: further checks of a loaded cell, ``check(cell, path)`` raising ``ConfigError``; the layers
#: that know more (the sensor profiles) register theirs here (``register_cell_check``)
CELL_CHECKS: list[Callable[[CellConfig, str], None]] = []


def register_cell_check(check: Callable[[CellConfig, str], None]) -> None:
    if check not in CELL_CHECKS:
        CELL_CHECKS.append(check)


def load_cell(path: str | Path) -> CellConfig:
    """Load and validate a cell config, then run the registered cross-checks (``CELL_CHECKS``);
    errors name the file and field."""
    data = load_yaml(path)
    try:
        cell = CellConfig.model_validate(data)
    except ValidationError as e:
        raise validation_error_to_config_error(str(path), e) from None
    if cell.robot.driver == "ur" and not cell.robot.host:
        raise ConfigError(str(path), "robot.host", "missing: a real robot (driver: ur) needs "
                                                   "the controller's address")
    units_plausible(cell, str(path))
    for check in CELL_CHECKS:
        check(cell, str(path))
    return cell

