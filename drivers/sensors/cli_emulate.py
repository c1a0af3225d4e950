"""``cellcal emulate sensor --profile NAME``: a loopback emulator of a sensor profile.

Prints the port to connect to as the first line on stdout (a pty path for serial profiles, a
``socket://`` URL for Modbus RTU, ``host:port`` for Modbus TCP), then serves until Ctrl-C or
SIGTERM. Faults are drawn at random: ``--fault garbage:0.1 --fault timeout:0.05``.
"""

from __future__ import annotations

import math
import signal
import sys
import threading

from cellcal.drivers.sensors import start_emulator
from cellcal.drivers.sensors.emulator_common import FAULT_KINDS, Faults, parse_fault_rates
from cellcal.drivers.sensors.profile import check_device_id, load_profile
from cellcal.errors import ConfigError


def register(kinds) -> None:
    parser = kinds.add_parser("sensor", help="a serial (pty) or Modbus sensor of a profile")
    parser.add_argument("--profile", required=True, help="profile name or YAML path")
    parser.add_argument("--device-id", type=int, default=None, help="device id / station")
    parser.add_argument("--fault", action="append", default=[], metavar="KIND:RATE",
                        help=f"inject faults at a rate 0..1; KIND is one of {', '.join(FAULT_KINDS)}")
    parser.add_argument("--seed", type=int, default=0, help="noise and fault seed")
    parser.add_argument("--distance-m", type=float, default=None,
                        help="distance measured (m; default from the profile)")
    parser.add_argument("--link", choices=("pty", "tcp"), default="pty",
                        help="serial profiles: a pseudo-terminal (default) or a TCP serial "
                             "device server (socket:// URL)")
    parser.add_argument("--host", default="127.0.0.1", help="TCP: address to listen on")
    parser.add_argument("--listen-port", type=int, default=0, help="TCP: port (0: a free one)")
    parser.set_defaults(handler=run_emulate)


def _refuse(message: str) -> int:
    print(f"cellcal emulate sensor: {message}", file=sys.stderr)
    return 2


def run_emulate(args) -> int:
    if not 0 <= args.listen_port <= 65535:
        return _refuse(f"--listen-port {args.listen_port}: a port is 0..65535 (0: a free one)")
    for spec in args.fault:
        if ":" not in spec:
            return _refuse(f"--fault {spec}: give the rate too, e.g. --fault {spec}:0.1 "
                           "(a fraction 0..1 of the replies)")
    profile = load_profile(args.profile)
    if args.distance_m is not None:
        # a profile whose readings start inside its range (a profiler's centred coordinates)
        # reads below 0 too
        lowest = min(profile.range_m[0], 0.0)
        d = args.distance_m
        if not (math.isfinite(d) and (d > 0.0 if lowest == 0.0 else d >= lowest)):
            return _refuse(f"--distance-m {args.distance_m:g}: a finite distance "
                           + ("above 0 m" if lowest == 0.0 else f"from {lowest:g} m") +
                           f" (the profile's range is {profile.range_m[0]:g}..."
                           f"{profile.range_m[1]:g} m)")
    if args.device_id is not None:
        check_device_id(profile, args.device_id, "--device-id")
    if args.distance_m is not None:
        profile = profile.model_copy(update={"emulator": profile.emulator.model_copy(
            update={"distance_m": args.distance_m})})
    try:
        faults = Faults(parse_fault_rates(args.fault), seed=args.seed)
    except ValueError as e:
        raise ConfigError("--fault", None, str(e)) from None
    if faults.rates.get("error") and profile.emulator.error_code == "none":
        return _refuse(f"--fault error: the {profile.name} has no error reply to inject (its "
                       "manual gives none: see the profile's unverified facts)")
    options = {"device_id": args.device_id, "seed": args.seed}
    if profile.link.transport != "serial":
        options.update(host=args.host, port=args.listen_port)
    elif args.link == "tcp":
        options.update(link="tcp", host=args.host, port=args.listen_port)
    done = threading.Event()
    previous = {s: signal.signal(s, lambda *_: done.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        emulator = start_emulator(profile, None, faults, **options)
    except (OSError, OverflowError, RuntimeError, ValueError) as e:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        text = str(e).split(": ", 1)[-1] if isinstance(e, RuntimeError) else str(e)
        return _refuse(f"cannot listen on {args.host}:{args.listen_port or 'a free port'} "
                       f"({text.strip() or type(e).__name__}): is the address this machine's "
                       "and the port free?")
    try:
        print(emulator.port, flush=True)
        print(f"{profile.name} emulator on {emulator.port} ({profile.description}); "
              "Ctrl-C to stop", file=sys.stderr, flush=True)
        done.wait()
    finally:
        emulator.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    print(f"served {emulator.requests} request(s); faults {faults.served}", file=sys.stderr)
    return 0
