"""``cellcal sensor read``: read a sensor through its profile, for commissioning.

Prints the device's identity (where the profile has identity registers), each reading (mm on
screen), the readings dropped (saturated, outside ``range_m``, no target), and the profile's unverified facts
with the check to do on a real unit; ``--json`` prints ``{"readings": [{"points": [[x, y, z],
...]}, ...]}`` in metres in the sensor frame, nothing else on stdout (the rest goes to stderr).
"""

from __future__ import annotations

import json
import sys
from typing import TYPE_CHECKING

from cellcal.errors import CellcalError, DeviceTimeout

if TYPE_CHECKING:
    import numpy as np


def register(subparsers) -> None:
    parser = subparsers.add_parser("sensor", help="talk to a sensor through its profile")
    actions = parser.add_subparsers(dest="sensor_action", metavar="ACTION", required=True)
    read = actions.add_parser("read", help="read points from a serial or Modbus sensor")
    read.add_argument("--profile", required=True,
                      help="profile name (config/sensors/NAME.yaml) or path to a YAML file")
    read.add_argument("--port", required=True,
                      help="serial URL (/dev/ttyUSB0, socket://h:p, rfc2217://, spy://) or, "
                           "for Modbus TCP, host:port")
    read.add_argument("--device-id", type=int, default=None,
                      help="Modbus device id, station number or amplifier (profile default)")
    read.add_argument("--count", type=int, default=1, help="readings to take (default 1)")
    read.add_argument("--average", type=int, default=1,
                      help="reads averaged into each reading, outliers rejected (default 1)")
    read.add_argument("--timeout-s", type=float, default=1.0, help="per read (default 1 s)")
    read.add_argument("--json", action="store_true", help="JSON on stdout, metres")
    read.set_defaults(handler=run_read)
    from cellcal.drivers.sensors.cli_setup import register_action  # noqa: PLC0415
    register_action(actions)


def describe(points: np.ndarray, kind: str) -> str:
    if len(points) == 0:
        return "no point (out of range)"
    if kind == "point":
        return f"{points[0, 2] * 1e3:.4f} mm"
    x, z = points[:, 0] * 1e3, points[:, 2] * 1e3
    return (f"{len(points)} points, x {x.min():.3f}..{x.max():.3f} mm, "
            f"z {z.min():.3f}..{z.max():.3f} mm")


def run_read(args) -> int:
    if args.count < 1 or args.average < 1 or not 0 < args.timeout_s < float("inf"):
        print("cellcal sensor: --count and --average must be >= 1, --timeout-s > 0",
              file=sys.stderr)
        return 2
    from cellcal.drivers.sensors import make_sensor  # noqa: PLC0415 (imports follow the command)
    from cellcal.drivers.sensors.averaging import read_averaged  # noqa: PLC0415
    from cellcal.drivers.sensors.profile import load_profile  # noqa: PLC0415

    profile = load_profile(args.profile)
    sensor = make_sensor(profile, args.port, args.device_id)
    readings = []
    note = sys.stderr if args.json else sys.stdout
    sensor.connect()
    try:
        if not args.json:
            print(f"{sensor.name} ({profile.kind})")
        if profile.template:
            print("note: this profile is a TEMPLATE, not a real device's layout", file=note)
        if profile.identity and hasattr(sensor, "read_identity"):
            try:
                ident = sensor.read_identity()
                print("identity: " + ", ".join(f"{k} '{v}'" for k, v in ident.items()),
                      file=note)
            except CellcalError as e:
                print(f"identity: not read ({e})", file=note)
        for i in range(args.count):
            try:
                avg = read_averaged(sensor, args.average, args.timeout_s)
            except DeviceTimeout as e:
                if not profile.setup:
                    raise
                raise DeviceTimeout(e.device, e.seconds, str(e).split(": ", 1)[-1].rsplit(
                    " within", 1)[0] + f" (this device needs set-up first: cellcal sensor setup "
                    f"--profile {args.profile} --port {args.port})") from None
            readings.append(avg.points)
            if not args.json:
                spread = (f", spread {avg.spread_m * 1e3:.4f} mm ({avg.rejected} rejected)"
                          if args.average > 1 and len(avg.points) else "")
                print(f"reading {i + 1}: {describe(avg.points, profile.kind)}{spread}",
                      flush=True)
    finally:
        sensor.close()
    if args.json:
        print(json.dumps({"readings": [{"points": [[float(v) for v in p] for p in pts]}
                                       for pts in readings]}))
    if sensor.bad_frames:
        print(f"({sensor.bad_frames} bad frame(s) thrown away and resynchronised)",
              file=sys.stderr)
    dropped = [f"{n} {what}" for n, what in ((getattr(sensor, "saturated", 0), "saturated"), (
        getattr(sensor, "out_of_range", 0), "outside range_m"), (
        getattr(sensor, "no_target", 0), "no target (the device's own marker)")) if n]
    if dropped:
        print(f"dropped, no point: {', '.join(dropped)}", file=note)
    unverified = profile.unverified
    if unverified:
        print(f"{len(unverified)} unverified fact(s) in profile {profile.name}; check on the "
              "real unit:", file=note)
        for f in unverified:
            print(f"  - {f.what}: {f.unverified}", file=note)
    return 0
