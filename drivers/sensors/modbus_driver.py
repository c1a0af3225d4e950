"""The generic Modbus sensor driver (pymodbus 3.16 sync clients): RTU and TCP register profiles.

``port``: for ``modbus_rtu`` a pyserial URL (``/dev/ttyUSB0``, ``socket://host:port``, ...); for
``modbus_tcp`` ``host:port`` or ``tcp://host:port`` (port 502 when left out). One measurement is
one register-block read (FC04 input or FC03 holding registers), decoded by ``decode``. A reply
that does not arrive, or arrives garbled or cut off (pymodbus's framer drops it), is requested
again until the monotonic deadline; replies that carried bytes but no valid frame are counted in
``bad_frames``. A Modbus exception reply is data (``isError()``) and becomes
``DeviceErrorReply`` with the code's meaning from the profile. With ``link.local_echo`` (an
RS-485 adapter that echoes what it sends) pymodbus reads the echo back first
(``handle_local_echo``). Saturated readings and readings outside ``range_m`` are no point and
counted (``saturated``, ``out_of_range``). ``read_identity()`` reads the profile's identity
registers.
"""

from __future__ import annotations

import logging
import socket
import time

import numpy as np
import serial
from pymodbus import FramerType
from pymodbus.client import ModbusSerialClient, ModbusTcpClient
from pymodbus.exceptions import ConnectionException, ModbusException

from cellcal.drivers.sensors.decode import (BadFrame, Saturated, decode_measurement_registers,
                                            decode_point_registers, decode_stripe_registers,
                                            in_range)
from cellcal.drivers.sensors.profile import (IdentityField, ModbusMeasurementsProtocol,
                                             ModbusPointProtocol, SensorProfile,
                                             check_device_id)
from cellcal.errors import ConnectionLost, DeviceErrorReply, DeviceTimeout

# pymodbus logs every retry at error level; our errors say what happened, in one line.
logging.getLogger("pymodbus").addHandler(logging.NullHandler())


def split_host_port(port: str, default: int = 502) -> tuple[str, int]:
    text = port.removeprefix("tcp://")
    if "/" in text or "://" in text:
        raise ConnectionLost(port, "a Modbus TCP sensor's port is host:port (a serial path or "
                                   "URL is for a serial or Modbus RTU profile)")
    host, _, num = text.rpartition(":")
    if not host:
        return text, default
    try:
        number = int(num)
    except ValueError:
        raise ConnectionLost(port, "expected host:port") from None
    if not 1 <= number <= 65535:
        raise ConnectionLost(port, f"port {number}: a TCP port is 1..65535")
    return host, number


def _why_not(transport: str, port: str, timeout_s: float) -> str:
    """Why a link that pymodbus could not open fails (its ``connect()`` says only False)."""
    try:
        if transport == "modbus_tcp":
            socket.create_connection(split_host_port(port), timeout=timeout_s).close()
        else:
            serial.serial_for_url(port, timeout=timeout_s).close()
    except (OSError, serial.SerialException, ValueError) as e:
        return getattr(e, "strerror", None) or str(e) or type(e).__name__
    return "it answered a second attempt: a flaky link?"


class ModbusSensor:
    """A sensor of a Modbus profile. ``name`` is ``"<profile> on <port> (device N)"``."""

    def __init__(self, profile: SensorProfile, port: str, device_id: int | None = None):
        if not profile.link.transport.startswith("modbus"):
            raise ValueError(f"profile {profile.name} is not a Modbus profile")
        self.profile, self.port = profile, port
        self.device_id = profile.link.default_device_id if device_id is None else device_id
        check_device_id(profile, self.device_id)
        self.name = f"{profile.name} on {port} (device {self.device_id})"
        self.kind = profile.kind
        self.bad_frames = 0
        self.requests = 0
        self.saturated = 0
        self.out_of_range = 0
        self.no_target = 0             # readings the device itself marked "no target"
        self._client: ModbusSerialClient | ModbusTcpClient | None = None
        self._rx_bytes = 0

    def _trace(self, sending: bool, data: bytes) -> bytes:
        if not sending:
            self._rx_bytes += len(data)
        return data

    def connect(self) -> None:
        link = self.profile.link
        if link.transport == "modbus_tcp":
            host, port = split_host_port(self.port)
            client = ModbusTcpClient(host, port=port, timeout=link.reply_timeout_s, retries=0,
                                     trace_packet=self._trace)
        else:
            client = ModbusSerialClient(self.port, framer=FramerType.RTU, baudrate=link.baudrate,
                                        bytesize=link.bytesize, parity=link.parity,
                                        stopbits=link.stopbits, timeout=link.reply_timeout_s,
                                        retries=0, trace_packet=self._trace,
                                        handle_local_echo=link.local_echo)
        if link.transport == "modbus_rtu" and self.port.startswith("rfc2217://"):
            # pyserial's RFC 2217 port refuses the write_timeout pymodbus passes: open it here
            # (line settings travel to the device server, parity included)
            try:
                client.socket = serial.serial_for_url(
                    self.port, baudrate=link.baudrate, bytesize=link.bytesize,
                    parity=link.parity, stopbits=link.stopbits, timeout=link.reply_timeout_s)
                client.socket.inter_byte_timeout = client.inter_byte_timeout
            except (serial.SerialException, OSError, ValueError) as e:
                raise ConnectionLost(self.name, f"cannot open the port ({e})") from None
        if not client.connect():
            client.close()
            raise ConnectionLost(self.name, "cannot connect ("
                                 f"{_why_not(link.transport, self.port, link.reply_timeout_s)})")
        self._client = client

    def close(self) -> None:
        if self._client is not None:
            try:
                self._client.close()
            finally:
                self._client = None

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc):
        self.close()

    def _reconnect(self) -> None:
        """Start the link afresh: drops whatever is left of a bad reply in the socket."""
        self.close()
        try:
            self.connect()
        except ConnectionLost:
            pass

    def read_points(self, timeout_s: float) -> np.ndarray:
        """One measurement: (N, 3) points in the sensor frame, m; empty when out of range."""
        if self._client is None:
            self.connect()
        proto = self.profile.protocol
        decode = (decode_point_registers if isinstance(proto, ModbusPointProtocol) else
                  decode_measurement_registers if isinstance(proto, ModbusMeasurementsProtocol)
                  else decode_stripe_registers)
        deadline = time.monotonic() + timeout_s
        reply_timeout = self.profile.link.reply_timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                bad = self.bad_frames
                what = "no valid reply" + (f" ({bad} bad frame{'s' * (bad != 1)} so far)"
                                           if bad else "")
                raise DeviceTimeout(self.name, timeout_s, what)
            client = self._client
            if client is None:
                self._reconnect()
                if self._client is None:
                    # the device does not accept connections: wait a little, then try again
                    time.sleep(min(left, reply_timeout))
                    continue
                client = self._client
            client.comm_params.timeout_connect = min(reply_timeout, left)
            self._rx_bytes = 0
            self.requests += 1
            try:
                if proto.table == "input":
                    rr = client.read_input_registers(proto.address, count=proto.count,
                                                     device_id=self.device_id)
                else:
                    rr = client.read_holding_registers(proto.address, count=proto.count,
                                                       device_id=self.device_id)
            except ConnectionException:
                self._reconnect()
                continue
            except ModbusException:
                if self._rx_bytes:
                    self.bad_frames += 1
                if self.profile.link.transport == "modbus_tcp":
                    self._reconnect()
                continue
            if rr.isError():
                raise self._error_reply(rr)
            try:
                pts = decode(self.profile, list(rr.registers))
            except BadFrame:
                self.bad_frames += 1
                continue
            except Saturated:
                self.saturated += 1
                return np.zeros((0, 3))
            self.no_target += not len(pts)
            pts, dropped = in_range(self.profile, pts)
            self.out_of_range += dropped
            return pts

    def _error_reply(self, rr) -> DeviceErrorReply:
        """A Modbus exception response as the device's error, named from the profile's codes."""
        code = str(rr.exception_code)
        return DeviceErrorReply(self.name, code, self.profile.protocol.codes.get(
            code, "unknown exception code (not in the profile)"))

    def read_registers(self, table: str, address: int, count: int) -> list[int]:
        """One register read; a device exception is ``DeviceErrorReply``, no reply
        ``DeviceTimeout``."""
        if self._client is None:
            self.connect()
        read = (self._client.read_input_registers if table == "input"
                else self._client.read_holding_registers)
        try:
            rr = read(address, count=count, device_id=self.device_id)
        except ModbusException as e:
            raise DeviceTimeout(self.name, self.profile.link.reply_timeout_s,
                                f"no valid reply to a read of {count} at {address} ({e})") from None
        if rr.isError():
            raise self._error_reply(rr)
        return list(rr.registers)

    def write_register(self, address: int, value: int) -> None:
        """Write one holding register (FC06)."""
        if self._client is None:
            self.connect()
        try:
            rr = self._client.write_register(address, value, device_id=self.device_id)
        except ModbusException as e:
            raise DeviceTimeout(self.name, self.profile.link.reply_timeout_s,
                                f"no valid reply to a write at {address} ({e})") from None
        if rr.isError():
            raise self._error_reply(rr)

    def read_identity(self) -> dict[str, str]:
        """The profile's identity fields as text (vendor, model, serial, firmware)."""
        return {f.name: identity_text(f, self.read_registers(f.table, f.address, f.count))
                for f in self.profile.identity}


def identity_text(field: IdentityField, regs: list[int]) -> str:
    """Registers of an identity field as text: a string (2 characters per register, NULs and
    padding stripped) or a number."""
    if field.type == "string":
        raw = b"".join(r.to_bytes(2, field.byte_order) for r in regs)
        return raw.split(b"\0")[0].decode("latin-1").strip()
    if field.type == "uint32" and len(regs) >= 2:
        hi, lo = (regs[0], regs[1]) if field.word_order == "big" else (regs[1], regs[0])
        return str(hi << 16 | lo)
    return str(regs[0])
