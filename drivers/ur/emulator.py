"""A loopback UR controller that the real ur_rtde client talks to; run it as its own process.

``python -m cellcal.drivers.ur.emulator --host 127.0.0.5 --model UR5e [--speedup 10]
[--fault protective_stop@0.5#2] [--cell CELL.yaml] [--slider 0.5] [--noise-rad R]
[--ring-rad R] [--no-dashboard]`` (or ``cellcal emulate ur``). It listens on RTDE 30004,
dashboard 29999 (unless ``--no-dashboard``: a controller whose dashboard server is disabled, or
PolyScope X) and script 30003 of ``--host`` (any 127.x.y.z), prints one line saying so, and
runs until SIGINT/SIGTERM. The ur_rtde constructors hold the GIL, so the
emulator must not share a process with the client.

Time: the ticker wakes every 2 ms (8 ms for a 3.x version), sleeping to the next tick; each
tick advances simulated time by ``tick * speedup``, so motion is ``speedup`` times faster while
RTDE still streams at 500 Hz (125 Hz) of wall-clock time.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
import time

from cellcal.errors import CellcalError

from .emu_controller import FAULT_KINDS, Controller
from .emu_faults import parse_fault_spec
from .emu_ringing import Ringing
from .emu_dashboard import DashboardServer
from .emu_net import TcpService
from .emu_rtde import RtdeServer
from .emu_script_port import ScriptPortServer

RTDE_PORT, DASHBOARD_PORT, SCRIPT_PORT = 30004, 29999, 30003
IDLE_TICKS = 10
log = logging.getLogger(__name__)


class Emulator:
    """The controller plus its three services on ``host``. ``start()``, ``run()``, ``close()``."""

    def __init__(self, host: str, ctl: Controller, dashboard: bool = True) -> None:
        self.host, self.ctl = host, ctl
        self.rtde = RtdeServer(ctl)
        self.services = [
            TcpService(host, RTDE_PORT, self.rtde.handler, "rtde"),
            TcpService(host, SCRIPT_PORT, ScriptPortServer(ctl).handler, "script"),
        ]
        if dashboard:
            self.services.insert(1, TcpService(host, DASHBOARD_PORT,
                                               DashboardServer(ctl).handler, "dashboard"))
        ctl.on_drop = self._drop
        ctl.on_data_stop = self._data_stop
        self._stop = threading.Event()

    def _drop(self, down_s: float) -> None:
        # a pulled cable takes every port at once: the RTDE link (the one a client watches)
        # goes last, so that no client learns of the drop while another port still answers
        # (a dashboard stop sent at once got through before its port closed, under load)
        for s in reversed(self.services):
            s.drop(down_s)

    def _data_stop(self, down_s: float) -> None:
        self.rtde.stop_data()
        self.services[0].refuse(down_s)

    def start(self) -> None:
        for s in self.services:
            try:
                s.start()
            except OSError as e:
                self.close()
                raise OSError(f"cannot listen on {self.host}:{s.port}: {e.strerror or e}") from None

    def run(self) -> None:
        """Tick until ``stop()``: sleep to each tick's deadline, never busy-poll.

        One tick per controller period (2 ms; 8 ms for 3.x) and one data package per tick to
        each streaming client. With no client streaming and the arm at rest the loop wakes
        only every ``IDLE_TICKS`` periods. A late wake-up advances the clock by the whole
        periods missed (at most 25), so simulated time keeps pace with wall time."""
        tick_s = self.ctl.tick_s
        last_t = time.monotonic()
        n = 0
        while not self._stop.is_set():
            now = time.monotonic()
            due = min(max(int((now - last_t) / tick_s + 1e-6), 1), 25)
            last_t = now if now - last_t > 25 * tick_s else last_t + due * tick_s
            self.ctl.tick(due)
            self.rtde.broadcast(n)
            n += 1
            idle = not self.ctl.arm.moving and not self.rtde.active()
            delay = last_t + (IDLE_TICKS if idle else 1) * tick_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        self._stop.set()
        for s in self.services:
            s.close()


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = parser or argparse.ArgumentParser(prog="cellcal emulate ur",
                                          description="a loopback UR controller for ur_rtde")
    p.add_argument("--host", default="127.0.0.5", help="a 127.x.y.z address to listen on")
    p.add_argument("--model", default="UR5e", help="UR3e, UR5e, UR10e, UR16e, UR20, UR30")
    p.add_argument("--version", default="5.11.1.108318",
                   help="PolyScope version reported (>= 5.11, or 3.x for 125 Hz)")
    p.add_argument("--serial", default="20235500042", help="serial number (digits)")
    p.add_argument("--speedup", type=float, default=1.0, help="simulated time per wall time")
    p.add_argument("--fault", action="append", default=[], metavar="KIND[@AT][#N]",
                   help=f"arm a fault ({', '.join(FAULT_KINDS)}), firing at path fraction AT "
                        "(default 0.5) of the N-th move (default 1); may repeat")
    p.add_argument("--slider", type=float, default=1.0, help="speed slider fraction 0..1")
    p.add_argument("--noise-rad", type=float, default=0.0,
                   help="encoder noise at rest, rad (one sigma per joint and packet)")
    p.add_argument("--ring-rad", type=float, default=0.0,
                   help="amplitude of the settling transient after each move, rad")
    p.add_argument("--ring-hz", type=float, default=6.0, help="its frequency, Hz")
    p.add_argument("--ring-tau-s", type=float, default=0.15, help="its decay time, s")
    p.add_argument("--no-dashboard", action="store_true",
                   help="no dashboard server (disabled on the pendant, or PolyScope X)")
    p.add_argument("--down-s", type=float, default=None,
                   help="drop / data_stop faults: seconds the ports refuse connections "
                        "(default 1 / 3)")
    p.add_argument("--cell", help="a cell YAML: its simulation truth (repeatability) is used")
    p.add_argument("--seed", type=int, default=None, help="seed of the truth's random source")
    p.add_argument("--q-start", type=float, nargs=6, default=None, metavar="Q",
                   help="start joints (rad)")
    p.add_argument("--log", default="WARNING", help="log level (INFO shows the events)")
    return p


def controller_from_args(args) -> Controller:
    world = None
    model = args.model
    if args.cell:
        from cellcal.config import load_cell
        from cellcal.drivers.sim.world import SimWorld
        cell = load_cell(args.cell)
        world = SimWorld.from_cell(cell, seed=args.seed)
        model = cell.robot.model
    if not all(c.isdigit() for c in args.serial):
        raise ValueError(f"--serial must be digits, got '{args.serial}'")
    if not 0.0 < args.slider <= 1.0:
        raise ValueError(f"--slider is a fraction in (0, 1], got {args.slider}")
    ringing = Ringing(args.noise_rad, args.ring_rad, args.ring_hz, args.ring_tau_s, args.seed)
    ctl = Controller(model=model, version=args.version, serial=args.serial,
                     speedup=args.speedup, q_start=args.q_start, world=world,
                     slider=args.slider, ringing=ringing)
    for spec in args.fault:
        kind, fraction, n = parse_fault_spec(spec)
        ctl.arm_fault(kind, at=fraction, down_s=args.down_s, move=n)
    return ctl


def serve(args) -> int:
    """Start, print where it listens, tick until a signal. Exit status 0, or 2 on a bad start."""
    logging.basicConfig(level=getattr(logging, str(args.log).upper(), logging.WARNING),
                        format="%(asctime)s emulator %(message)s", stream=sys.stderr)
    try:
        ctl = controller_from_args(args)
    except (ValueError, CellcalError) as e:
        print(f"cellcal emulate ur: {e}", file=sys.stderr)
        return 2
    emu = Emulator(args.host, ctl, dashboard=not args.no_dashboard)
    try:
        emu.start()
    except OSError as e:
        print(f"cellcal emulate ur: {e}", file=sys.stderr)
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: emu.stop())
    v = ".".join(str(x) for x in ctl.version)
    print(f"UR emulator {ctl.model} (PolyScope {v}, {ctl.rate_hz:g} Hz, speedup {ctl.speedup:g}) "
          f"listening on {args.host}: RTDE {RTDE_PORT}, "
          + ("" if args.no_dashboard else f"dashboard {DASHBOARD_PORT}, ")
          + f"script {SCRIPT_PORT}", flush=True)
    try:
        emu.run()
    finally:
        emu.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    return serve(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
