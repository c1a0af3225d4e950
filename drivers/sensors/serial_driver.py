"""The generic serial sensor driver: any ASCII or binary profile, over pyserial ``serial_for_url``.

``port`` is anything pyserial opens: ``/dev/ttyUSB0``, a pty path, ``socket://host:port``,
``rfc2217://host:port``, ``spy:///dev/ttyUSB0`` (traffic log). ``read_points(timeout_s)``
returns the points of one measurement in the sensor frame (m). A request whose reply is missing,
garbled or cut off is sent again until the monotonic deadline (``reply_timeout_s`` runs from the
last byte received, so a long reply still arriving is not taken for a missing one); each frame
thrown away is counted in ``bad_frames``. A device that cancels a measurement on a new command (``link.
measurement_max_s``) is never sent a request again while a measurement may be running. With
``link.local_echo`` the request's own bytes, echoed by the RS-485 adapter, are read back and
dropped before the reply. Saturated readings (``saturated``) and readings outside ``range_m``
(``out_of_range``) are no point and counted. Reads block in the OS (select), never poll.
"""

from __future__ import annotations

import os
import termios
import time
from typing import Callable
from urllib.parse import urlsplit

import numpy as np
import serial

from cellcal.drivers.sensors.decode import (BadFrame, ReplyError, Saturated, ascii_request,
                                            decode_ascii_line, decode_binary_frame,
                                            decode_me_value, in_range, me_values,
                                            p2_address_request, p2_decode_address,
                                            p2_decode_read, p2_points, p2_read_request)
from cellcal.drivers.sensors.framing import AsciiFramer, BinaryFramer, Profiler2Framer
from cellcal.drivers.sensors.profile import (AsciiProtocol, BinaryProtocol, MEStreamProtocol,
                                             SensorProfile, check_device_id)
from cellcal.errors import ConnectionLost, DeviceErrorReply, DeviceTimeout


def _has_port(url: str) -> bool:
    try:
        return urlsplit(url).port is not None
    except ValueError:            # not a number: pyserial says so itself
        return True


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
        self.saturated = 0
        self.out_of_range = 0
        self.no_target = 0             # readings the device itself marked "no target"
        self._last_bad = ""            # why the last frame was thrown away
        self._decode_bad = 0
        self._ser: serial.SerialBase | None = None
        check_device_id(profile, self.device_id)
        proto = profile.protocol
        if isinstance(proto, AsciiProtocol):
            self._framer = AsciiFramer(proto.terminator, proto.max_line)
        elif isinstance(proto, BinaryProtocol):
            self._framer = BinaryFramer(proto.frame)
        elif isinstance(proto, MEStreamProtocol):
            self._framer = AsciiFramer("\n")  # unused: a stream has no reply frames
        else:
            self._framer = Profiler2Framer(proto)

    def _bad_said(self) -> str:
        """`` (N bad frames so far; the last: why)`` or ``""``."""
        bad = self.bad_frames
        if not bad:
            return ""
        last = f"; the last: {self._last_bad[:120]}" if self._last_bad else ""
        return f" ({bad} bad frame{'s' * (bad != 1)} so far{last})"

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
        if urlsplit(self.port).scheme in ("socket", "rfc2217") and not _has_port(self.port):
            raise ConnectionLost(self.name, "a network serial port is socket://host:port (or "
                                            "rfc2217://host:port): the port number is missing")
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
        try:
            if isinstance(proto, AsciiProtocol):
                request = ascii_request(proto, self.device_id)
                pts = self._transact(request, lambda line: decode_ascii_line(
                    self.profile, line, self.device_id), deadline, timeout_s)
            elif isinstance(proto, BinaryProtocol):
                request = bytes.fromhex(proto.request_hex)
                pts = self._transact(request, lambda frame: decode_binary_frame(
                    self.profile, frame), deadline, timeout_s)
            elif isinstance(proto, MEStreamProtocol):
                pts = self._read_stream(deadline, timeout_s)
            else:
                pts = self._read_profiler2(deadline, timeout_s)
        except Saturated:
            self.saturated += 1
            return np.zeros((0, 3))
        self.no_target += not len(pts)
        pts, dropped = in_range(self.profile, pts)
        self.out_of_range += dropped
        return pts

    def _read_stream(self, deadline: float, timeout_s: float) -> np.ndarray:
        """The first whole value the sensor streams after the input buffer was emptied (the
        first bytes may be the end of an older value: skipped, not counted)."""
        ser = self._ser
        first = True
        try:
            ser.reset_input_buffer()
            data = b""
            while (left := deadline - time.monotonic()) > 0:
                ser.timeout = left
                chunk = ser.read(max(1, ser.in_waiting))
                if not chunk:
                    continue
                buf = data + chunk
                lead = first and buf[0] >> 6 != 0  # the tail of an older value
                values, data, skipped = me_values(buf)
                self._decode_bad += max(0, skipped - lead)
                first = False
                if values:
                    self.requests += 1
                    try:
                        return decode_me_value(self.profile, values[0])
                    except ReplyError as e:
                        raise DeviceErrorReply(self.name, e.code, e.meaning) from None
        except (serial.SerialException, OSError, termios.error) as e:
            raise ConnectionLost(self.name, f"port failed ({e})") from None
        raise DeviceTimeout(self.name, timeout_s, "no value streamed" + self._bad_said())

    def _read_profiler2(self, deadline: float, timeout_s: float) -> np.ndarray:
        """The profile's address (one request), its size from the header, then the points in
        reads of at most ``max_points_per_read``."""
        proto = self.profile.protocol
        address = self._transact(p2_address_request(proto),
                                 lambda f: p2_decode_address(proto, f), deadline, timeout_s)
        header = self._transact(p2_read_request(proto, address, 1, 1),
                                lambda f: p2_decode_read(proto, f, address), deadline, timeout_s)
        if len(header) < 2:
            raise BadFrame("header read returned no size word")
        total = int.from_bytes(header[:2], "big") // proto.size_divisor
        parts, done = [], 0
        start = address + proto.header_bytes
        while done < total:
            n = min(proto.max_points_per_read, total - done)
            at = start + done * proto.address_step_per_point
            raw = self._transact(p2_read_request(proto, at, n, proto.item_words, proto.thinning),
                                 lambda f, at=at: p2_decode_read(proto, f, at), deadline,
                                 timeout_s)
            parts.append(p2_points(self.profile, raw, n))
            done += n
        return np.concatenate(parts).reshape(-1, 3) if parts else np.zeros((0, 3))

    def _transact(self, request: bytes, decode: Callable, deadline: float, timeout_s: float):
        """Send ``request`` and decode the first good reply; resend after a missing or bad one
        (for a device that cancels a measurement on a new command, only after a reply or once
        ``measurement_max_s`` has passed)."""
        ser = self._ser
        assert ser is not None
        link = self.profile.link
        reply_timeout = max(link.reply_timeout_s, link.measurement_max_s or 0.0)
        while True:
            now = time.monotonic()
            if now >= deadline:
                raise DeviceTimeout(self.name, timeout_s, "no valid reply" + self._bad_said())
            try:
                ser.reset_input_buffer()
                self._framer.flush()
                ser.write(request)
                self.requests += 1
                echo = request if link.local_echo else b""
                attempt_end = min(deadline, now + reply_timeout)
                while (left := attempt_end - time.monotonic()) > 0:
                    ser.timeout = left
                    data = ser.read(max(1, ser.in_waiting))
                    if not data:
                        break
                    # a reply still arriving is not missing: the time-out runs from its last byte
                    attempt_end = min(deadline, max(attempt_end,
                                                    time.monotonic() + link.reply_timeout_s))
                    if echo:  # the adapter's echo of our own request comes first
                        k = 0
                        while k < min(len(echo), len(data)) and echo[k] == data[k]:
                            k += 1
                        if k < min(len(echo), len(data)):
                            echo = b""  # not our echo: the framer sorts it out
                        else:
                            echo, data = echo[k:], data[k:]
                        if not data:
                            continue
                    for frame in self._framer.feed(data):
                        try:
                            return decode(frame)
                        except BadFrame as e:
                            self._decode_bad += 1
                            self._last_bad = str(e)
                        except ReplyError as e:
                            raise DeviceErrorReply(self.name, e.code, e.meaning) from None
            except (serial.SerialException, OSError, termios.error) as e:
                raise ConnectionLost(self.name, f"port failed ({e})") from None
            self._framer.flush()  # silence mid-frame: a cut-off reply is dropped and counted
