"""Micro-Epsilon optoNCDT 1420 RS-422 output, emulated from its operating instructions (§7.5.2.1
p.65, §8.2 p.84), not from the profile.

- The sensor streams: every ``period_s`` one value of three bytes, L ``00 D5..D0``,
  M ``01 D11..D6``, H ``10 D17..D12``, sent L, M, H; no request is needed.
- x = (d / MR * 100 + 1) * 65520 / 102, d from the start of the measuring range (SMR), so that
  d = (102/65520 x - 1) MR / 100; x is clipped to [0, 65520] (unverified: what a real unit
  sends for a target beyond its start and end reserves; the manual gives only the ranges).
- Nothing in range: the error value ``NO_TARGET`` (the emulator's choice; see the profile).
- This emulator's model: ILD1420-10, SMR 20 mm, MR 10 mm. It paces itself (``period_s``),
  which is far slower than the real 4 kHz but keeps the machine idle.
"""

from __future__ import annotations

import select
import threading

from cellcal.drivers.sensors.emulator_serial import SerialEmulator
from cellcal.drivers.sensors.framing import AsciiFramer

SMR_MM, MR_MM = 20.0, 10.0
FULL = 65520
NO_TARGET = 262075


def value_bytes(x: int) -> bytes:
    return bytes([x & 0x3F, 0x40 | (x >> 6) & 0x3F, 0x80 | (x >> 12) & 0x3F])


def counts(d_mm_from_smr: float) -> int:
    return min(max(round((d_mm_from_smr / MR_MM * 100.0 + 1.0) * FULL / 102.0), 0), FULL)


class ILD1420Emulator(SerialEmulator):

    def __init__(self, profile, source=None, faults=None, period_s: float = 0.005, **options):
        options.pop("channels", None)
        super().__init__(profile, source, faults, **options)
        self.period_s = period_s
        self._streamer: threading.Thread | None = None

    def start(self):
        super().start()
        self._streamer = threading.Thread(target=self._stream, daemon=True,
                                          name=f"stream {self.profile.name}")
        self._streamer.start()
        return self

    def stop(self):
        self._stop.set()
        if self._streamer is not None:
            self._streamer.join(timeout=2)
            self._streamer = None
        super().stop()

    def _new_framer(self):
        return AsciiFramer("\n")  # ASCII commands end in LF

    def _answer(self, request) -> bytes | None:
        return None  # ASCII commands are not emulated

    def _value(self) -> bytes:
        fault = self.faults.next()
        self.requests += 1
        if fault == "timeout":
            return b""
        if fault == "error":
            return value_bytes(int(self.profile.emulator.error_code))
        try:
            pts = self._measure(fault == "out_of_range")
        except Exception as e:
            self.source_errors.append(f"{type(e).__name__}: {e}")
            return value_bytes(int(self.profile.emulator.error_code))
        data = value_bytes(NO_TARGET if len(pts) == 0 else counts(pts[0, 2] * 1000.0 - SMR_MM))
        if fault == "garbage":
            return bytes([0xC5, 0xFF]) + data  # top bits 11: no byte of a value
        if fault == "cutoff":
            return data[:2]
        return data

    def _stream(self) -> None:
        while not self._stop.wait(self.period_s):
            if self.link == "pty":
                # a pty buffers: do not fill it while nobody reads
                _, writable, _ = select.select([], [self._master], [], 0)
                if not writable:
                    continue
            data = self._value()
            if data:
                self._write(data)
