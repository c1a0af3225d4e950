"""A serial sensor emulator on a pseudo-terminal: speaks an ASCII or binary profile.

``start_serial_emulator(profile, source, faults)`` opens a pty, answers requests on the master
side in a thread, and returns a handle whose ``.port`` is the slave's path (open it with the
serial driver, or any terminal program); ``.stop()`` ends it. With ``link="tcp"`` it is a serial
device server instead (raw bytes over TCP, one client at a time): ``.port`` is
``socket://host:port``. Replies are paced as the profile's
baud rate would (a pty itself ignores baud rate and buffers everything). The thread sleeps in
``select`` between requests: no polling.
"""

from __future__ import annotations

import os
import random
import select
import socket
import threading
import tty

import numpy as np

from cellcal.drivers.sensors.decode import BadFrame, ascii_request
from cellcal.drivers.sensors.emulator_common import Faults, Source, default_source, garbage_bytes
from cellcal.drivers.sensors.encode import (encode_ascii_error, encode_ascii_reply,
                                            encode_binary_error, encode_binary_reply,
                                            encode_chunk_error, encode_chunk_reply, stripe_raw)
from cellcal.drivers.sensors.framing import AsciiFramer, BinaryFramer
from cellcal.drivers.sensors.profile import (AsciiProtocol, BinaryProtocol, SensorProfile,
                                             load_profile)


class SerialEmulator:
    """One emulated serial device. ``requests`` counts the requests understood."""

    def __init__(self, profile: SensorProfile, source: Source | None = None,
                 faults: Faults | None = None, device_id: int | None = None,
                 channels: int = 1, pace: bool = True, seed: int = 0,
                 link: str = "pty", host: str = "127.0.0.1", port: int = 0):
        if profile.link.transport != "serial":
            raise ValueError(f"profile {profile.name} is not a serial profile")
        if link not in ("pty", "tcp"):
            raise ValueError(f"link is 'pty' or 'tcp', got {link!r}")
        self.link, self.host, self._want_port = link, host, port
        self._listener: socket.socket | None = None
        self._client: socket.socket | None = None
        self.profile = profile
        self.source = source or default_source(profile, seed)
        self.faults = faults or Faults()
        self.device_id = profile.link.default_device_id if device_id is None else device_id
        self.channels = channels
        self.pace = pace
        self.requests = 0
        self.source_errors: list[str] = []  # a source that raised: answered as a device error
        self._rng = random.Random(seed)
        self._stop = threading.Event()
        self._master = self._slave = -1
        self._wake_r = self._wake_w = -1
        self._thread: threading.Thread | None = None
        self._stripe: np.ndarray | None = None  # the profile being read out in chunks
        self.port = ""

    # lifecycle -------------------------------------------------------------------------------

    def start(self) -> "SerialEmulator":
        if self.link == "pty":
            self._master, self._slave = os.openpty()
            tty.setraw(self._slave)  # no echo, no CR/LF translation before the driver opens it
            self.port = os.ttyname(self._slave)
        else:  # a serial device server: raw bytes over TCP, one client at a time
            self._listener = socket.create_server((self.host, self._want_port))
            self.port = f"socket://{self.host}:{self._listener.getsockname()[1]}"
        self._wake_r, self._wake_w = os.pipe()
        self._thread = threading.Thread(target=self._run, name=f"emulator {self.profile.name}",
                                        daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._thread is None:
            return
        self._stop.set()
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=2)
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        for sock in (self._client, self._listener):
            if sock is not None:
                sock.close()
        self._thread = None

    def __enter__(self):
        return self if self._thread else self.start()

    def __exit__(self, *exc):
        self.stop()

    # serving ---------------------------------------------------------------------------------

    def _run(self) -> None:
        proto = self.profile.protocol

        def new_framer():
            return AsciiFramer(proto.terminator) if isinstance(proto, AsciiProtocol) \
                else BinaryFramer(proto.frame)
        framer = new_framer()
        while not self._stop.is_set():
            watch = [self._wake_r] + ([self._master] if self.link == "pty" else
                                      [s for s in (self._listener, self._client) if s])
            ready, _, _ = select.select(watch, [], [])
            if self._wake_r in ready:
                break
            if self._listener is not None and self._listener in ready:
                if self._client is not None:
                    self._client.close()
                self._client, _ = self._listener.accept()
                framer = new_framer()
                continue
            try:
                data = os.read(self._master, 4096) if self.link == "pty" else \
                    self._client.recv(4096)
            except OSError:
                if self.link == "pty":
                    break
                data = b""
            if not data and self.link == "tcp":  # the client went away
                self._client.close()
                self._client = None
                continue
            for request in framer.feed(data):
                reply = self._answer(request)
                if reply:
                    self._send(reply)

    def _send(self, data: bytes) -> None:
        if self.pace:
            bits = 1 + self.profile.link.bytesize + self.profile.link.stopbits + (
                self.profile.link.parity != "N")
            if self._stop.wait(len(data) * bits / self.profile.link.baudrate):
                return
        try:
            if self.link == "pty":
                os.write(self._master, data)
            elif self._client is not None:
                self._client.sendall(data)
        except OSError:
            pass

    def _answer(self, request) -> bytes | None:
        """The bytes to send for one request (None: stay silent)."""
        proto = self.profile.protocol
        if isinstance(proto, AsciiProtocol):
            expected = ascii_request(proto, self.device_id).decode().rstrip("\r\n")
            if request != expected:
                return None
            start = None
        elif isinstance(proto, BinaryProtocol):
            if request != bytes.fromhex(proto.request_hex):
                return None
            start = None
        else:
            try:
                start = self._chunk_start(request)
            except BadFrame:
                return None
        self.requests += 1
        fault = self.faults.next()
        if fault == "timeout":
            return None
        if fault == "error":
            return self._error_reply()
        try:
            good = self._reply(start, out_of_range=(fault == "out_of_range"))
        except Exception as e:  # the world could not measure: the device reports a failure
            self.source_errors.append(f"{type(e).__name__}: {e}")
            return self._error_reply()
        if good is None:  # out of range reported as an error code (Dimetix)
            return self._error_reply(self.profile.emulator.out_of_range_code)
        if fault == "garbage":
            noise = garbage_bytes(self._rng)
            if isinstance(proto, AsciiProtocol):
                noise += proto.terminator.encode()
            return noise + good
        if fault == "cutoff":
            return good[:max(1, len(good) // 2)]
        return good

    def _chunk_start(self, request: bytes) -> int:
        proto = self.profile.protocol
        bo = proto.byteorder
        if request[1] != 2 or int.from_bytes(request[2:4], bo) != proto.command:
            raise BadFrame("not a profile request")
        return int.from_bytes(request[4:6], bo)

    def _measure(self, out_of_range: bool) -> np.ndarray:
        return np.zeros((0, 3)) if out_of_range else np.asarray(self.source(), float).reshape(-1, 3)

    def _reply(self, start: int | None, out_of_range: bool) -> bytes | None:
        proto = self.profile.protocol
        if isinstance(proto, AsciiProtocol):
            points = self._measure(out_of_range)
            if len(points) == 0 and proto.no_point_text is None:
                return None
            try:
                return encode_ascii_reply(self.profile, points, self.device_id, self.channels)
            except ValueError:
                return None
        if isinstance(proto, BinaryProtocol):
            return encode_binary_reply(self.profile, self._measure(out_of_range))
        if start == 0 or self._stripe is None:  # a new profile is taken at the first chunk
            raw = stripe_raw(self.profile, self._measure(False))
            if out_of_range:
                raw[:] = proto.invalid
            self._stripe = raw
        if start > len(self._stripe) or (start == len(self._stripe) and start > 0):
            return encode_chunk_error(self.profile, "0x0002")
        return encode_chunk_reply(self.profile, self._stripe, start)

    def _error_reply(self, code: str | None = None) -> bytes:
        code = code or self.profile.emulator.error_code
        proto = self.profile.protocol
        if isinstance(proto, AsciiProtocol):
            return encode_ascii_error(self.profile, code, self.device_id)
        if isinstance(proto, BinaryProtocol):
            return encode_binary_error(self.profile, code)
        return encode_chunk_error(self.profile, code)


def start_serial_emulator(profile: SensorProfile | str, source: Source | None = None,
                          faults: Faults | None = None, **options) -> SerialEmulator:
    """Start an emulator of a serial profile (or profile name); ``.port`` is the path to open."""
    if not isinstance(profile, SensorProfile):
        profile = load_profile(profile)
    return SerialEmulator(profile, source, faults, **options).start()
