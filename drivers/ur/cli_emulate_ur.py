"""``cellcal emulate ur --host 127.0.0.5 --model UR5e [--speedup N] [--fault KIND[@AT]]``.

Runs the loopback UR controller in this process (no ur_rtde client lives here) and prints one
line saying where it listens; serves until Ctrl-C or SIGTERM. Faults can also be armed while it
runs, over the dashboard port: ``emulator fault protective_stop at=0.5``, ``emulator truth``,
``emulator clear`` (see ``cellcal.drivers.ur.emu_dashboard``).
"""

from __future__ import annotations

from .emulator import build_parser, serve


def register(kinds) -> None:
    parser = kinds.add_parser("ur", help="a UR controller (RTDE, dashboard, script port) for ur_rtde")
    build_parser(parser)
    parser.set_defaults(handler=serve)
