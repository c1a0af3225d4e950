"""``cellcal init``: write a commented cell file for a real cell in a few minutes.

Asks for the robot's address and the sensor's profile and port (or takes them from the
options), reads the robot's model, serial, version and current joints **read-only** (dashboard
and RTDE receive only: the control interface is never opened, so a running program is left
alone and nothing can move), reads one sensor value, and writes a cell file with the current
pose as home, the reference plane placed where the sensor sees it (a first guess: the sensor
assumed on the flange axis, looking along it), a workspace box around home, and every other
field at its default, each with a comment giving its unit. The file is checked with
``load_cell`` before it is written; an existing file is never overwritten.

Units: metres and radians in the file; mm and degrees on screen.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import numpy as np

from cellcal.config import load_cell
from cellcal.procedures import drivers_factory  # noqa: F401 (registers the profile check)
from cellcal.errors import ConfigError, UsageError
from cellcal.kinematics import UrArm
from cellcal.drivers.sensors.cell_check import centred_range
from cellcal.procedures.ui import Ui

#: first guess of the sensor on the flange when nothing better is known: on the flange axis (m)
GUESS_TOOL_Z_M = 0.05
#: the workspace box around the home flange position (m): half widths in x, y; below, above
BOX_XY_M, BOX_BELOW_M, BOX_ABOVE_M = 0.30, 0.15, 0.30


def _ask(ui: Ui, given: Optional[str], question: str) -> str:
    if given:
        return given
    reply = ui._input(f"{question}: ")  # noqa: SLF001 - the Ui's one input path
    if reply is None or not reply.strip():
        raise UsageError(f"no answer to '{question}'")
    return reply.strip()


def _yaml_str(v: str) -> str:
    """``v`` as a YAML scalar that reads back as the same string (a JSON string is one):
    ``yes``, ``12``, ``my: cell`` or ``#cell`` unquoted would not."""
    return json.dumps(str(v))


def check_profile_range(profile) -> None:
    """A profile that cannot give a cell's ``sensor.range_m`` (``centred_range``): a
    ``ConfigError`` saying what to do, raised before any device is touched."""
    centred = centred_range(profile)
    if centred:
        raise ConfigError(f"profile {profile.name}", "range_m",
                          f"{centred}, then run init again with --profile COPY.yaml")


def _reserve(out: str) -> str:
    """Create ``out``'s folder and an empty temporary file beside it (its path), so that a
    path that cannot be written is said before any device is touched."""
    folder = os.path.dirname(os.path.abspath(out))
    tmp = os.path.join(folder, f".{Path(out).name}.tmp")
    try:
        os.makedirs(folder, exist_ok=True)
        with open(tmp, "w", encoding="utf-8"):
            pass
    except OSError as e:
        raise ConfigError(out, None, f"cannot write the cell file here ({e.strerror}): "
                                     "choose another --out") from None
    return tmp


def read_robot(host: str) -> dict:
    """Model, serial, version and joints (rad) of the robot at ``host``, read-only."""
    from cellcal.drivers.ur.robot import UrRobot  # noqa: PLC0415

    robot = UrRobot(host)
    try:
        robot.connect(control=False)
        st = robot.status()
    finally:
        robot.close()
    return {"model": st["model"], "serial": st["serial"], "version": st["version"],
            "q": [float(x) for x in st["q"]], "safety": st["safety"], "program": st["program"]}


def read_sensor(profile_name: str, port: str, timeout_s: float = 1.0):
    """(profile, points (N, 3) m in the sensor frame) of one reading."""
    from cellcal.drivers.sensors import load_profile, make_sensor  # noqa: PLC0415

    profile = load_profile(profile_name)
    sensor = make_sensor(profile, port)
    sensor.connect()
    try:
        pts = np.asarray(sensor.read_points(timeout_s), dtype=float).reshape(-1, 3)
    finally:
        sensor.close()
    return profile, pts


def _l(v, nd: int = 4) -> str:
    return "[" + ", ".join(f"{round(float(x), nd) + 0.0:g}" for x in v) + "]"


def cell_text(name: str, host: str, robot: dict, profile, port: str, pts: np.ndarray) -> str:
    """The commented cell file (YAML text)."""
    from cellcal.drivers.sensors.cell_check import DRIVER_OF_TRANSPORT, profile_points  # noqa: PLC0415

    arm = UrArm(robot["model"])
    T_home = arm.fk(np.asarray(robot["q"]))
    depth = float(np.median(pts[:, 2])) if len(pts) else None
    tool = [0.0, 0.0, GUESS_TOOL_Z_M, 0.0, 0.0, 0.0]
    if depth is not None:   # the flange's z axis points down at home: the plate below it
        p_base = T_home.t + T_home.R[:, 2] * (GUESS_TOOL_Z_M + depth)
        offset = float(p_base[2])
        seen = f"seen at {depth * 1000:.1f} mm from the sensor"
    else:
        offset = float(T_home.t[2] - GUESS_TOOL_Z_M - np.mean(profile.range_m))
        seen = "NOT seen at init (out of range): offset guessed from the profile's range"
    points = profile_points(profile) or 10
    lo = T_home.t - np.array([BOX_XY_M, BOX_XY_M, BOX_BELOW_M])
    hi = T_home.t + np.array([BOX_XY_M, BOX_XY_M, BOX_ABOVE_M])
    near, far = profile.range_m
    return f"""# Cell file written by `cellcal init` for {robot['model']} serial {robot['serial']}
# (PolyScope {robot['version']}) with a {profile.name} sensor. Check every value marked CHECK.
# Metres and radians; poses are UR [x, y, z, rx, ry, rz] (rotation vector).
# Every field, its unit and its default: README, "Your own cell".
name: {_yaml_str(name)}
mount: flange                    # flange: the sensor rides on the flange; cell: it stands in the cell
robot:
  driver: ur                     # ur: a real controller (ur_rtde); sim: simulated
  model: {robot['model']}
  host: {_yaml_str(host)}                   # the controller's address (RTDE 30004, dashboard 29999)
  repeatability_m: 3.0e-5        # one-sigma flange position noise, m (data sheet: 0.03 mm)
  repeatability_rad: 2.0e-5      # one-sigma flange orientation noise, rad
  settle_packets: 5              # RTDE packets at rest before a pose counts as settled
sensor:
  kind: {profile.kind}
  driver: {DRIVER_OF_TRANSPORT[profile.link.transport]}
  profile: {profile.name}        # config/sensors/{profile.name}.yaml
  port: {_yaml_str(port)}
  device_id: {profile.link.default_device_id}                   # Modbus id / station number
  noise_m: 1.0e-5                # one-sigma noise per point, m (CHECK: data sheet)
  range_m: [{near:g}, {far:g}]        # measuring range along the sensor's z axis, m
  fov_deg: 30.0                  # stripe opening angle, deg (CHECK: data sheet)
  points: {points}                     # points per reading (the profile's)
  averaging: 1                   # readings averaged per pose
  timeout_s: 1.0                 # per read, s
reference:                       # CHECK: the plate under the sensor, base frame ({seen})
  kind: plane
  normal: [0.0, 0.0, 1.0]
  offset: {offset:.4f}                 # m, along the normal
tool:
  initial: {_l(tool)}   # CHECK: first guess of T_flange_sensor (bracket drawing), m, rad
home:
  q: {_l(robot['q'], 5)}   # read from the robot at init (rad)
limits:
  speed_m_s: 0.1                 # largest linear speed, m/s
  accel_m_s2: 0.5                # m/s^2
  joint_speed_rad_s: 0.5         # rad/s per joint
  joint_accel_rad_s2: 1.0        # rad/s^2
  workspace:                     # CHECK: box for the flange position, base frame, m
    min: {_l(lo, 3)}
    max: {_l(hi, 3)}
  min_singularity: 0.02          # smallest allowed manipulability
plan:
  poses: 15                      # poses of a calibration run
  candidates: 2000               # candidate poses the planner draws
  tilt_deg: 25.0                 # largest tilt from home, deg
  roll_deg: 60.0                 # largest roll about the flange axis, deg
  standoff_m: 0.03               # height variation around home, m
  target_std_mm: 0.05            # goal one-sigma, mm
  target_std_deg: 0.02           # goal one-sigma, deg
tolerances:
  position_std_mm: 0.1           # largest acceptable one-sigma of the result, mm
  orientation_std_deg: 0.05      # deg
  rms_mm: 0.1                    # largest acceptable solve rms, mm
  verify_rms_mm: 0.2             # verify passes below this rms, mm
  verify_max_mm: 0.6             # and below this largest error, mm
  verify_poses: 8                # poses of a verify run
"""


def init_cell(out: str, ui: Ui, host: Optional[str] = None, profile: Optional[str] = None,
              port: Optional[str] = None, name: Optional[str] = None) -> str:
    """Ask, read, write ``out``; returns its path."""
    if os.path.exists(out):
        raise ConfigError(out, None, "the file exists already: choose another --out")
    host = _ask(ui, host, "robot address (e.g. 192.168.1.10)")
    from cellcal.drivers.sensors import list_profiles  # noqa: PLC0415
    if not profile:
        ui.print("sensor profiles: " + ", ".join(list_profiles()))
    profile = _ask(ui, profile, "sensor profile")
    from cellcal.drivers.sensors import load_profile  # noqa: PLC0415
    check_profile_range(load_profile(profile))
    port = _ask(ui, port, "sensor port (/dev/ttyUSB0, socket://host:port, or host:port)")
    tmp = _reserve(out)
    try:
        robot = read_robot(host)
        ui.print(f"robot: {robot['model']} at {host}, serial {robot['serial']}, PolyScope "
                 f"{robot['version']}, safety {robot['safety']}, program {robot['program']} "
                 "(read only: nothing was uploaded, nothing moved)")
        ui.print("joints: " + ", ".join(f"{np.degrees(q):.2f}" for q in robot["q"]) + " deg")
        prof, pts = read_sensor(profile, port)
        if len(pts):
            ui.print(f"sensor: {prof.name} on {port}: {len(pts)} point(s), depth "
                     f"{np.median(pts[:, 2]) * 1000:.3f} mm")
        else:
            ui.print(f"[yellow]sensor: {prof.name} on {port} answers but sees nothing (out of "
                     "range)[/yellow]: move the robot until it sees the reference and run init "
                     "again, or correct reference.offset by hand")
        name = name or Path(out).stem
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(cell_text(name, host, robot, prof, port, pts))
        try:
            load_cell(tmp)
        except ConfigError as e:      # named as the file the person asked for
            raise ConfigError(out, e.field, e.message) from None
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    ui.print(f"cell file written: {out} (home = the robot's current pose). Check the lines "
             f"marked CHECK, then: cellcal plan --config {out}")
    return out
