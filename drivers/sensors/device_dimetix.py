"""Dimetix DLS laser distance meter, emulated from its Technical Reference Manual (not from the
profile): DLS-A(H) manual §8.1-8.2 p.19, DLS-C(H) manual §9.1 p.29.

- Commands are ASCII, terminated CR LF; the module id N (0..9) is in every command and reply.
- ``sNg``: one distance measurement, reply ``gNg+xxxxxxxx`` (1/10 mm) after the measurement
  time, or ``gN@Ezzz``. **Each new command cancels an active measurement** (§8.2.2): a command
  arriving while a measurement runs aborts it; that measurement is never answered.
- ``sNc``: stop/clear, reply ``gN?``.
- The measurement time (``measure_s``) is the emulator's own choice: the manual gives none here.
"""

from __future__ import annotations

from cellcal.drivers.sensors.emulator_serial import SerialEmulator
from cellcal.drivers.sensors.framing import AsciiFramer

TRM = b"\r\n"
UNIT_MM = 0.1           # 1/10 mm per count (§8.2.2)
NO_TARGET = "255"       # "received signal too weak" (the profile's table; unverified there)
SYNTAX = "203"


class DimetixEmulator(SerialEmulator):
    """``measure_s``: how long one measurement takes. ``aborted`` counts measurements a new
    command cancelled."""

    def __init__(self, profile, source=None, faults=None, measure_s: float = 0.02, **options):
        options.pop("channels", None)
        super().__init__(profile, source, faults, **options)
        self.measure_s = measure_s
        self.aborted = 0

    @property
    def measuring(self) -> bool:
        """A measurement is running (its reply not yet sent, not cancelled)."""
        return self._pending is not None

    def _new_framer(self):
        return AsciiFramer("\r\n")

    def _on_request_bytes(self) -> None:
        if self._pending is not None:  # a new command cancels the active measurement
            self._pending = None
            self.aborted += 1

    def _answer(self, request: str) -> bytes | None:
        n = str(self.device_id)
        if len(request) < 3 or request[0] != "s" or request[1] != n:
            return None  # another module's command (or noise): not for us
        command = request[2:]
        if command == "c":
            return f"g{n}?".encode() + TRM
        if command != "g":
            return f"g{n}@E{SYNTAX}".encode() + TRM
        self.requests += 1
        fault = self.faults.next()
        if fault == "timeout":
            return None
        if fault == "error":
            return f"g{n}@E{self.profile.emulator.error_code}".encode() + TRM
        try:
            points = self._measure(fault == "out_of_range")
        except Exception as e:  # the world could not measure
            self.source_errors.append(f"{type(e).__name__}: {e}")
            return f"g{n}@E{self.profile.emulator.error_code}".encode() + TRM
        if len(points) == 0:
            reply = f"g{n}@E{NO_TARGET}".encode() + TRM
        else:
            counts = round(points[0, 2] * 1000.0 / UNIT_MM)
            if not 0 <= counts <= 99_999_999:
                reply = f"g{n}@E{NO_TARGET}".encode() + TRM
            else:
                reply = f"g{n}g+{counts:08d}".encode() + TRM
        reply = self._fault_reply(reply, fault, text=True)
        if reply is not None:
            self._due_reply(reply, self.measure_s)
        return None
