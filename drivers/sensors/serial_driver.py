"""The generic serial sensor driver: any ASCII or binary profile, over pyserial ``serial_for_url``.

``port`` is anything pyserial opens: ``/dev/ttyUSB0``, a pty path, ``socket://host:port``,
``rfc2217://host:port``, ``spy:///dev/ttyUSB0`` (traffic log). ``read_points(timeout_s)``
returns the points of one measurement in the sensor frame (m). A request whose reply is missing,
garbled or cut off is sent again until the monotonic deadline; each frame thrown away is counted
in ``bad_frames``. Reads block in the OS (select), never poll.
"""

from __future__ import annotations

import os
import termios
import time
from typing import Callable

import numpy as np
import serial

from cellcal.drivers.sensors.decode import (BadFrame, ReplyError, ascii_request, chunk_request,
                                            decode_ascii_line, decode_binary_frame, decode_chunk)
from cellcal.drivers.sensors.framing import AsciiFramer, BinaryFramer
from cellcal.drivers.sensors.profile import AsciiProtocol, BinaryProtocol, SensorProfile
from cellcal.errors import ConnectionLost, DeviceErrorReply, DeviceTimeout


class SerialSensor:
    """A sensor of a serial profile. ``name`` is ``"<profile> on <port>"``."""

    def __init__(self, profile: SensorProfile, port: str, device_id: int | None = None):
        if profile.link.transport != "serial":
            raise ValueError(f"profile {profile.name} is not a serial profile")
        self.profile, self.port = profile, port
        self.device_id = profile.link.default_device_id if device_id is None else device_id
        self.name = f"{profile.name} on {port}"
        self.kind = profile.kind
        self.requests = 0
        self._decode_bad = 0
        self._ser: serial.SerialBase | None = None
        proto = profile.protocol
        if isinstance(proto, AsciiProtocol):
            self._framer = AsciiFramer(proto.terminator, proto.max_line)
        else:
            self._framer = BinaryFramer(proto.frame)

    @property
    def bad_frames(self) -> int:
        """Frames thrown away so far: garbage, failed checks, cut off."""
        return self._framer.bad + self._decode_bad

    def connect(self) -> None:
        link = self.profile.link
        framing = dict(bytesize=link.bytesize, parity=link.parity, stopbits=link.stopbits)
        if os.path.realpath(self.port).startswith("/dev/pts/"):
            # a pseudo-terminal (an emulator) has no line framing and refuses 7-bit settings
            framing = dict(bytesize=8, parity="N", stopbits=1)
        try:
            self._ser = serial.serial_for_url(
                self.port, baudrate=link.baudrate, timeout=link.reply_timeout_s,
                write_timeout=link.reply_timeout_s, **framing)
        except (serial.SerialException, OSError, ValueError, termios.error) as e:
            raise ConnectionLost(self.name, f"cannot open the port ({e})") from None

    def close(self) -> None:
        if self._ser is not None:
            try:
                self._ser.close()
            finally:
                self._ser = None

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc):
        self.close()

    def read_points(self, timeout_s: float) -> np.ndarray:
        """One measurement: (N, 3) points in the sensor frame, m; empty when out of range."""
        if self._ser is None:
            self.connect()
        deadline = time.monotonic() + timeout_s
        proto = self.profile.protocol
        if isinstance(proto, AsciiProtocol):
            request = ascii_request(proto, self.device_id)
            return self._transact(request, lambda line: decode_ascii_line(
                self.profile, line, self.device_id), deadline, timeout_s)
        if isinstance(proto, BinaryProtocol):
            request = bytes.fromhex(proto.request_hex)
            return self._transact(request, lambda frame: decode_binary_frame(self.profile, frame),
                                  deadline, timeout_s)
        return self._read_chunked(deadline, timeout_s)

    def _read_chunked(self, deadline: float, timeout_s: float) -> np.ndarray:
        """A stripe in chunks: request from index 0 until the reported total is covered."""
        parts: list[np.ndarray] = []
        start, total = 0, None
        while total is None or start < total:
            def decode(frame: bytes, want=start):
                got_total, got_start, n_raw, pts = decode_chunk(self.profile, frame)
                if got_start != want or (total is not None and got_total != total):
                    raise BadFrame(f"chunk at {got_start} of {got_total}, asked for {want}"
                                   f" of {total}")
                if n_raw == 0 and got_total > want:
                    raise BadFrame(f"empty chunk at {want} of {got_total}")
                return got_total, n_raw, pts
            total, n_raw, pts = self._transact(chunk_request(self.profile.protocol, start),
                                               decode, deadline, timeout_s)
            parts.append(pts)
            start += n_raw
        return np.concatenate(parts).reshape(-1, 3) if parts else np.zeros((0, 3))

    def _transact(self, request: bytes, decode: Callable, deadline: float, timeout_s: float):
        """Send ``request`` and decode the first good reply; resend after a missing or bad one."""
        ser = self._ser
        assert ser is not None
        reply_timeout = self.profile.link.reply_timeout_s
        while True:
            now = time.monotonic()
            if now >= deadline:
                bad = self.bad_frames
                what = "no valid reply" + (f" ({bad} bad frame{'s' * (bad != 1)} so far)"
                                           if bad else "")
                raise DeviceTimeout(self.name, timeout_s, what)
            try:
                ser.reset_input_buffer()
                self._framer.flush()
                ser.write(request)
                self.requests += 1
                attempt_end = min(deadline, now + reply_timeout)
                while (left := attempt_end - time.monotonic()) > 0:
                    ser.timeout = left
                    data = ser.read(max(1, ser.in_waiting))
                    if not data:
                        break
                    for frame in self._framer.feed(data):
                        try:
                            return decode(frame)
                        except BadFrame:
                            self._decode_bad += 1
                        except ReplyError as e:
                            raise DeviceErrorReply(self.name, e.code, e.meaning) from None
            except (serial.SerialException, OSError, termios.error) as e:
                raise ConnectionLost(self.name, f"port failed ({e})") from None
            self._framer.flush()  # silence mid-frame: a cut-off reply is dropped and counted
