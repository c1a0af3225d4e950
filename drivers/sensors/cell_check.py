"""Cross-checks of a cell's ``sensor`` section against the sensor profile it names.

Registered with ``cellcal.config.register_cell_check`` when ``cellcal.drivers.sensors`` is
imported, so ``load_cell`` (and with it ``cellcal plan``, ``calibrate``, ``verify``) refuses
a cell whose profile does not exist, whose profile's kind or transport does not fit
``sensor.kind`` / ``sensor.driver``, whose ``sensor.points`` differs from the number of
points the profile delivers (a Modbus stripe's pairs; one for a point sensor), or whose
profile measures from a zero inside its range (``centred_range``).
"""

from __future__ import annotations

from cellcal.config import CellConfig
from cellcal.errors import ConfigError

#: which cell ``sensor.driver`` each profile transport is read with
DRIVER_OF_TRANSPORT = {"serial": "serial", "modbus_rtu": "modbus", "modbus_tcp": "modbus"}


def profile_points(profile) -> int | None:
    """Points one reading of ``profile`` delivers, when the profile fixes it."""
    if profile.kind == "point":
        return 1
    pairs = getattr(profile.protocol, "pairs", None)
    return int(pairs) if pairs is not None else None


def centred_range(profile) -> str | None:
    """Why ``profile`` cannot serve a cell as it is, or None: its readings measured from a
    zero inside its measuring range (``range_m`` starting below 0: a profiler's coordinates
    centred on its range), while a cell's sensor frame starts at the sensor (``sensor.range_m``
    is the depth from it, and the planner's rays start there)."""
    near, far = profile.range_m
    if near >= 0:
        return None
    return (f"[{near:g}, {far:g}] m: this sensor's readings are measured from a zero inside its "
            "measuring range, and a cell's sensor frame starts at the sensor (sensor.range_m is "
            "the depth from it, 0 <= near < far). Copy the profile, set zero_offset_m to the "
            "distance from the sensor to the zero of its readings (data sheet: the clearance "
            "distance plus half the measuring range) and range_m to the depths that gives")


def check_cell_sensor(cell: CellConfig, path: str) -> None:
    from cellcal.drivers.sensors.profile import load_profile  # noqa: PLC0415

    s = cell.sensor
    if s.driver == "sim" or s.profile is None:
        return
    try:
        profile = load_profile(s.profile)
    except ConfigError as e:
        raise ConfigError(path, "sensor.profile", str(e)) from None
    if profile.kind != s.kind:
        raise ConfigError(path, "sensor.kind", f"'{s.kind}', but the profile {profile.name} is "
                                               f"a {profile.kind} sensor")
    want = DRIVER_OF_TRANSPORT[profile.link.transport]
    if want != s.driver:
        raise ConfigError(path, "sensor.driver", f"'{s.driver}', but the profile "
                                                 f"{profile.name} talks {profile.link.transport}"
                                                 f": use driver: {want}")
    n = profile_points(profile)
    explicit = "points" in s.model_fields_set
    if n is not None and s.points != n and (explicit or s.kind != "point"):
        raise ConfigError(path, "sensor.points", f"{s.points}, but the profile {profile.name} "
                                                 f"delivers {n} point{'s' * (n != 1)} a reading")
    centred = centred_range(profile)
    if centred:
        raise ConfigError(path, "sensor.profile", f"'{s.profile}': the profile's range_m is "
                                                  f"{centred}, and name the copy here")
