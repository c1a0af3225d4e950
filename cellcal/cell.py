"""What follows from a cell config, in one place each: the tool frame and reference to start
from, the noise model, the dataset header, and the fingerprint a plan file carries.

Units: metres and radians; poses ``cellcal.geometry.Pose``. The start rule: a recalibration,
a verify and the simulator all start from the stored calibrated frame (``tool.calibrated``,
with the reference solved with it) when there is one, else from the drawing's ``tool.initial``
and the config's ``reference``.
"""

from __future__ import annotations

import hashlib
import json
from datetime import datetime, timezone
from typing import Optional

import numpy as np

from cellcal.dataset import Header
from cellcal.geometry import Pose
from cellcal.noise import NoiseModel
from cellcal.references import Reference


def start_tool_pose(cell) -> Pose:
    """``T_flange_sensor`` (flange mount) or ``T_base_sensor`` (cell mount) to start from:
    the stored calibrated frame if there is one, else the drawing's ``tool.initial``."""
    return Pose.from_ur(cell.tool.calibrated.pose if cell.tool.calibrated else cell.tool.initial)


def start_reference_config(cell):
    """The reference section to start from (the one solved with the calibrated frame when it
    is stored, else ``reference``), as the config's model."""
    if cell.tool.calibrated is not None and cell.tool.calibrated.reference is not None:
        return cell.tool.calibrated.reference
    return cell.reference


def start_reference(cell) -> Reference:
    """The reference to start from (see ``start_reference_config``), in the frame the mount
    names (base for ``flange``, flange for ``cell``)."""
    return reference_of(start_reference_config(cell))


def reference_of(section) -> Reference:
    """A config reference section (``PlaneConfig``/``SphereConfig``) as a ``Reference``."""
    return section.to_reference()


def noise_model(cell) -> NoiseModel:
    """One-sigma noise of a measurement: the sensor's ``noise_m`` reduced by
    ``sqrt(averaging)``, the robot's repeatability (m, rad)."""
    return NoiseModel(cell.sensor.noise_m / np.sqrt(cell.sensor.averaging),
                      cell.robot.repeatability_m, cell.robot.repeatability_rad)


def dataset_header(cell, *, sensor_name: Optional[str] = None, robot: Optional[dict] = None,
                   truth: Optional[dict] = None, initial: Optional[Pose] = None,
                   reference: Optional[Reference] = None, hold=()) -> Header:
    """The dataset header of a run on ``cell``: mount, sensor kind (and name), the start tool
    frame and reference (``start_tool_pose``/``start_reference`` unless given), the noise model,
    the parts held at their first guess (``hold``), the robot's identity and, for a simulated
    run, the truth."""
    sensor = {"kind": cell.sensor.kind}
    if sensor_name:
        sensor["name"] = sensor_name
    return Header(mount=cell.mount, sensor=sensor,
                  reference=reference if reference is not None else start_reference(cell),
                  initial=initial if initial is not None else start_tool_pose(cell),
                  robot=robot or {"model": cell.robot.model}, noise=noise_model(cell).to_dict(),
                  created=datetime.now(timezone.utc).isoformat(timespec="seconds"), truth=truth,
                  hold=sorted(hold))


#: the config sections a plan depends on: change one and a saved plan no longer fits the cell
#: (the noise too: the poses were chosen for it, and the approval table showed a prediction
#: for the old noise beside a run that achieved 2.7 times it; an outside audit)
FINGERPRINT_FIELDS = ("mount", "robot.model", "robot.repeatability_m", "robot.repeatability_rad",
                      "sensor.kind", "sensor.range_m", "sensor.fov_deg", "sensor.points",
                      "sensor.noise_m", "reference", "limits")


def fingerprint_settings(cell) -> dict:
    """{field: value} of the fields in ``FINGERPRINT_FIELDS`` (the config's JSON values): what
    the fingerprint is taken of, and what a plan file keeps so that a refusal names the field
    that changed."""
    data = cell.model_dump(mode="json")
    picked = {}
    for name in FINGERPRINT_FIELDS:
        v = data
        for part in name.split("."):
            v = v[part]
        picked[name] = v
    return picked


def fingerprint_of(settings: dict) -> str:
    """``sha256:<hex>`` of ``settings`` (``fingerprint_settings``) as canonical JSON."""
    text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def fingerprint(cell) -> str:
    """``sha256:<hex>`` of the fields in ``FINGERPRINT_FIELDS``: the robot, the sensor's
    geometry, the noise designed for, the reference and the limits a plan was checked against.
    The tool frame is left out, so a plan stays valid across a recalibration of the same
    cell."""
    return fingerprint_of(fingerprint_settings(cell))
