"""The ``cellcal`` command: the one place its subcommands are registered and its errors handled.

Each module in ``COMMANDS`` has ``register(subparsers)``, which adds its parser with
``set_defaults(handler=...)``; a handler takes the parsed ``argparse.Namespace`` and returns the
exit status. Modules import only what building their parser needs; everything heavy
(matplotlib, pymodbus, serial, ur_rtde, the pydantic config, the procedures) is imported inside
the handler, so ``cellcal --help`` stays cheap.

Errors, the same for every command (``run_command``): a ``CellcalError`` becomes one line on
stderr and its ``exit_code`` (a command may set ``error_exit``/``error_prefix``, as ``verify``
does: 2 "could not run"); Ctrl-C exits 130, SIGTERM 143 (both raise ``KeyboardInterrupt`` inside,
so every ``finally`` that stops the robot runs); a closed stdout (``| head``) ends quietly, 141.
What client libraries print on their own (ur_rtde's C++ lines) is kept off a person's terminal
while a handler runs (``cellcal.drivers.client_output``).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading

from cellcal import __version__
from cellcal.errors import CellcalError

COMMANDS = [
    "cellcal.procedures.cli.calibrate",
    "cellcal.procedures.cli.verify",
    "cellcal.procedures.cli.demo",
    "cellcal.procedures.cli.plan",
    "cellcal.procedures.cli.simulate",
    "cellcal.procedures.cli.solve",
    "cellcal.procedures.cli.convert",
    "cellcal.procedures.cli.robot",
    "cellcal.procedures.cli.sensor",
    "cellcal.procedures.cli.emulate",
    "cellcal.procedures.cli.init",
    "cellcal.procedures.cli.history",
]

EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141
EXIT_TERMINATED = 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is so that every ``finally`` runs."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cellcal",
        description="Find where a contactless sensor really sits on a Universal Robots arm.")
    parser.add_argument("--version", action="version", version=f"cellcal {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def delegate(subparsers, name: str, module: str, help: str, prefix: str = "cellcal") -> None:
    """Register ``name`` whose real parser is ``module.register`` (a driver's own command
    line), built only when the command runs: its dependencies stay unimported until then."""
    p = subparsers.add_parser(name, help=help, add_help=False)
    p.set_defaults(handler=lambda args: _run_delegated(args, name, module, prefix),
                   accepts_extra=True)


def _run_delegated(args, name: str, module: str, prefix: str) -> int:
    parser = argparse.ArgumentParser(prog=prefix)
    sub = parser.add_subparsers(dest="delegated", metavar="COMMAND", required=True)
    importlib.import_module(module).register(sub)
    inner = parser.parse_args([name, *args.extra])
    return int(inner.handler(inner) or 0)


def _on_sigterm(signum, frame):
    raise Terminated("terminated")


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the exit flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def run_command(args) -> int:
    """Run the command's handler under the common error handling (see the module doc)."""
    name = args.command
    old = old_int = None
    if threading.current_thread() is threading.main_thread():
        old = signal.signal(signal.SIGTERM, _on_sigterm)
        # a run started from a script or a background job inherits SIGINT ignored: Ctrl-C
        # (or kill -INT) must still stop the robot and keep the dataset
        old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    from cellcal.drivers.client_output import quiet_client_output  # noqa: PLC0415

    try:
        with quiet_client_output():
            return int(args.handler(args) or 0)
    except CellcalError as e:
        prefix = getattr(args, "error_prefix", "")
        print(f"cellcal {name}: {prefix}{e}", file=sys.stderr)
        return getattr(args, "error_exit", None) or e.exit_code
    except Terminated:
        print(f"cellcal {name}: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"cellcal {name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
        if old_int is not None:
            signal.signal(signal.SIGINT, old_int)


def main(argv: list[str] | None = None, program: bool = False) -> int:
    """Run one command; the exit status. ``program``: this is the ``cellcal`` process itself
    (``entry``), which a command that holds no device and writes no file
    (``set_defaults(quick_exit=True)``: ``solve``) ends at once: after a large solve Python's
    teardown (freeing every array, finalising numpy and rich) takes 20-30 ms, and there is
    nothing to finalise once stdout and stderr are flushed."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 2
    if extra and not getattr(args, "accepts_extra", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.extra = extra
    code = run_command(args)
    if code != EXIT_BROKEN_PIPE:
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            _quiet_stdout()
            return EXIT_BROKEN_PIPE
    if program and getattr(args, "quick_exit", False):
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)
    return code


def entry() -> None:
    """The ``cellcal`` program."""
    sys.exit(main(program=True))


if __name__ == "__main__":
    entry()
