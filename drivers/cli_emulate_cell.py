"""``cellcal emulate cell --config CELL.yaml [--speedup X]``: the UR emulator and the cell's
sensor emulated over one simulated world, at the cell file's ``robot.host`` and
``sensor.port`` (``cellcal.drivers.emulated_cell``). Serves until Ctrl-C or SIGTERM; then run
``cellcal calibrate --config CELL.yaml`` from a second terminal.
"""

from __future__ import annotations

import signal
import sys
import threading

from cellcal.errors import CellcalError


def register(kinds) -> None:
    parser = kinds.add_parser(
        "cell", help="a whole cell: the UR emulator and the cell's sensor over one world",
        description="Start the UR controller emulator at robot.host and the sensor profile's "
                    "emulator at sensor.port of the cell file, the sensor's readings following "
                    "the emulated arm's pose.")
    parser.add_argument("--config", required=True, metavar="CELL.yaml",
                        help="a cell file with robot.driver: ur and a serial/modbus sensor")
    parser.add_argument("--speedup", type=float, default=1.0,
                        help="emulated robot time per wall-clock time (default 1)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the world's noise")
    parser.set_defaults(handler=run_emulate_cell)


def run_emulate_cell(args) -> int:
    from cellcal.drivers.emulated_cell import EmulatedCellRunner  # noqa: PLC0415

    if not args.speedup > 0:
        print("cellcal emulate cell: --speedup must be above 0", file=sys.stderr)
        return 2
    done = threading.Event()
    previous = {s: signal.signal(s, lambda *_: done.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    runner = None
    try:
        runner = EmulatedCellRunner(args.config, args.speedup, args.seed).start()
        cell = runner.cell
        print(f"emulated cell {cell.name}: robot {cell.robot.model} at {cell.robot.host}, "
              f"sensor {cell.sensor.profile} on {runner.sensor_port}", flush=True)
        print(f"   {runner.ur_banner}", file=sys.stderr)
        print(f"   now, in a second terminal: cellcal calibrate --config {args.config}; "
              "Ctrl-C here to stop", file=sys.stderr, flush=True)
        done.wait()
    except CellcalError as e:
        print(f"cellcal emulate cell: {e}", file=sys.stderr)
        return e.exit_code
    finally:
        said = runner.stop() if runner is not None else ""
        for s, handler in previous.items():
            signal.signal(s, handler)
    # (the README's "exit 0 after saying what they served"; the cell's had said nothing)
    print(f"stopped: {said or 'nothing served'}", file=sys.stderr)
    return 0
