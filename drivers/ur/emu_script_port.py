"""The emulator's script port (30003): URScript programs arrive here as text.

A program is ``def NAME():`` ... a line ``end`` at column 0. Each complete program is handed to
``Controller.load_program(NAME, text)``; ur_rtde's control script is ``rtde_control``. Text that
is not a program (single script lines) is logged and ignored.
"""

from __future__ import annotations

import logging
import re
import socket

from .emu_controller import Controller

log = logging.getLogger(__name__)

_DEF = re.compile(r"^(?:def|sec)\s+([A-Za-z_][A-Za-z0-9_]*)\s*\(\s*\)\s*:", re.M)
_END = re.compile(r"^end[ \t]*\r?(?:\n|\Z)", re.M)


def split_programs(buffer: str) -> tuple[list[tuple[str, str]], str]:
    """Complete programs ``[(name, text)]`` at the front of ``buffer`` and the rest."""
    out = []
    while True:
        m = _DEF.search(buffer)
        if m is None:
            if buffer.strip() and "\n" in buffer:
                log.info("script port: text outside a program ignored: %r", buffer[:60])
                buffer = buffer[buffer.rfind("\n") + 1:]
            return out, buffer
        end = _END.search(buffer, m.end())
        if end is None:
            return out, buffer[m.start():]
        out.append((m.group(1), buffer[m.start():end.end()]))
        buffer = buffer[end.end():]


class ScriptPortServer:
    def __init__(self, ctl: Controller) -> None:
        self.ctl = ctl

    def handler(self, sock: socket.socket) -> None:
        buffer = ""
        while True:
            data = sock.recv(65536)
            if not data:
                return
            buffer += data.decode("utf-8", errors="replace")
            programs, buffer = split_programs(buffer)
            for name, text in programs:
                log.info("script port: program '%s' (%d bytes)", name, len(text))
                self.ctl.load_program(name, text)
