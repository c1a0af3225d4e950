"""Values a cell in metres and radians cannot have, refused at load with the field and the
likely unit: a TCP of 60 mm given as 60, home joints in degrees, a plane offset, a range or a
radius in millimetres (each had ended as "home pose cannot see the reference", naming no file
or field).

Units: m and rad.
"""

from __future__ import annotations

import math

import numpy as np

from cellcal.errors import ConfigError
from cellcal.references import SPHERE_RADIUS_MAX_M

TOOL_REACH_M = {"flange": 1.0, "cell": 10.0}   # a sensor pose farther than this from its parent
CELL_REACH_M = 5.0        # a reference, home flange pose or range beyond this: another unit
TWO_PI = 2.0 * math.pi + 1e-9
ROBOT_LIMIT_M = 0.002               # a per-pose robot error beyond these (a UR repeats to
ROBOT_LIMIT_RAD = np.radians(1.0)   # 0.03-0.1 mm) says the flange poses do not fit the points,
SENSOR_LIMIT_M = {"stripe": 0.001,  # as a sensor noise beyond these does (a profiler's is
                  "cloud": 0.005,   # 1-50 um, a camera's up to a few mm at a metre, a
                  "point": 0.005}   # distance sensor's up to 1-3 mm by time of flight)


def units_plausible(cell, path: str) -> None:
    """Values a cell in metres and radians cannot have (a TCP 60 mm given as 60, home joints
    in degrees, a radius of 25 m): a ``ConfigError`` naming the field and the likely unit."""
    def pose(fld: str, v, reach: float) -> None:
        t, w = np.asarray(v[:3], dtype=float), np.asarray(v[3:], dtype=float)
        if np.linalg.norm(t) > reach:
            raise ConfigError(path, fld, f"a position {np.linalg.norm(t):g} m from its frame's "
                                         f"origin (more than {reach:g} m): metres expected "
                                         "(millimetres given?)")
        if np.linalg.norm(w) > TWO_PI:
            raise ConfigError(path, fld, f"a rotation vector {np.linalg.norm(w):g} long: rx, ry, "
                                         "rz are a rotation vector in radians, at most 2 pi long "
                                         "(degrees given?)")

    reach = TOOL_REACH_M[cell.mount]
    pose("tool.initial", cell.tool.initial, reach)
    if cell.tool.calibrated is not None:
        pose("tool.calibrated.pose", cell.tool.calibrated.pose, reach)
    if cell.home.q is not None:
        k = int(np.argmax(np.abs(cell.home.q)))
        if abs(cell.home.q[k]) > TWO_PI:
            raise ConfigError(path, "home.q", f"joint {k + 1} at {cell.home.q[k]:g} rad, beyond a "
                                              "UR's +-2 pi (+-360 deg): radians expected "
                                              "(degrees given?)")
    if cell.home.flange is not None:
        pose("home.flange", cell.home.flange, CELL_REACH_M)
    for fld, ref in (("reference", cell.reference),
                     ("tool.calibrated.reference",
                      cell.tool.calibrated.reference if cell.tool.calibrated else None)):
        r = None if ref is None else ref.to_reference()
        where = None if r is None else (abs(r.offset) if r.kind == "plane"
                                        else float(np.linalg.norm(r.center)))
        if where is not None and where > CELL_REACH_M:
            part = ".offset" if r.kind == "plane" else ".center"
            raise ConfigError(path, fld + part, f"{where:g} m from the origin (more than "
                                         f"{CELL_REACH_M:g} m): metres expected (millimetres "
                                         "given?)")
        if r is not None and r.kind == "sphere" and r.radius > SPHERE_RADIUS_MAX_M:
            raise ConfigError(path, f"{fld}.radius",
                              f"{r.radius:g} m (no reference sphere is larger than "
                              f"{SPHERE_RADIUS_MAX_M:g} m): metres expected (millimetres given?)")
    if cell.sensor.range_m[1] > CELL_REACH_M:
        raise ConfigError(path, "sensor.range_m", f"up to {cell.sensor.range_m[1]:g} m (more "
                                                  f"than {CELL_REACH_M:g} m): metres expected "
                                                  "(millimetres given?)")
    _noise_plausible(cell, path)


def _noise_plausible(cell, path: str) -> None:
    """A noise beyond any sensor's or arm's (the limits the solver's diagnostics judge its
    estimates by, too): another unit. A sensor noise of 0.01 (10 mm) had ended as
    "frozen registers ... or a sensor looking at nothing" (an outside audit)."""
    kind = cell.sensor.kind
    checks = (("sensor.noise_m", cell.sensor.noise_m, SENSOR_LIMIT_M[kind],
               f"a {kind} sensor's"),
              ("robot.repeatability_m", cell.robot.repeatability_m, ROBOT_LIMIT_M, "an arm's"))
    for fld, v, limit, whose in checks:
        if v > limit:
            raise ConfigError(path, fld, f"{v:g} m ({v * 1e3:g} mm), beyond {whose} noise (at "
                                         f"most {limit * 1e3:g} mm): metres expected "
                                         "(millimetres given?)")
    if cell.robot.repeatability_rad > ROBOT_LIMIT_RAD:
        raise ConfigError(path, "robot.repeatability_rad",
                          f"{cell.robot.repeatability_rad:g} rad, beyond an arm's noise (at most "
                          f"{math.degrees(ROBOT_LIMIT_RAD):g} deg): radians expected (degrees "
                          "given?)")
