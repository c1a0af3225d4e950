"""Pure decoders: one reply (bytes, a text line or registers) -> points in the sensor frame (m).

Every function is a pure function of the profile and the reply. Results are (N, 3) arrays: a
point sensor gives ``[[0, 0, d]]`` (d = zero_offset_m + raw * unit_m) or an empty array when the
device reports its out-of-range marker; a stripe gives ``(x, 0, z)`` rows, invalid points left
out. A reply that is not a valid frame raises ``BadFrame`` (never a number); a device error reply
raises ``ReplyError`` with the code and its meaning from the profile.
"""

from __future__ import annotations

import math
import re

import numpy as np
from pymodbus.client.mixin import ModbusClientMixin

from cellcal.drivers.sensors.profile import (WORDS, AsciiProtocol, BinaryFrame, BinaryProtocol,
                                             ChunkedStripeProtocol, ModbusPointProtocol,
                                             ModbusStripeProtocol, RegisterValue, SensorProfile)

NO_POINTS = np.zeros((0, 3))
_DT = ModbusClientMixin.DATATYPE


class BadFrame(ValueError):
    """A reply that is not a valid frame of the profile (garbage, cut off, wrong checksum)."""


class ReplyError(Exception):
    """The device answered with an error code."""

    def __init__(self, code: str, meaning: str):
        self.code, self.meaning = code, meaning
        super().__init__(f"{code}: {meaning}")


def reply_error(codes: dict[str, str], code: str) -> ReplyError:
    return ReplyError(code, codes.get(code, "unknown error code (not in the profile)"))


def point(d_m: float) -> np.ndarray:
    return np.array([[0.0, 0.0, float(d_m)]])


def xor(data: bytes) -> int:
    out = 0
    for b in data:
        out ^= b
    return out


# ASCII --------------------------------------------------------------------------------------

def render(template: str, proto: AsciiProtocol, device_id: int) -> str:
    """Put the device id into a request, template or regex (``{device_id}``)."""
    return template.replace("{device_id}", format(device_id, proto.device_id_format))


def ascii_request(proto: AsciiProtocol, device_id: int) -> bytes:
    return render(proto.request, proto, device_id).encode("ascii")


def ascii_bcc(text: str) -> str:
    """The XOR of the characters as two upper-case hex digits (MEWTOCOL BCC)."""
    return f"{xor(text.encode('latin-1')):02X}"


def decode_ascii_line(profile: SensorProfile, line: str, device_id: int) -> np.ndarray:
    """One reply line without its terminator -> (N, 3) points."""
    proto = profile.protocol
    assert isinstance(proto, AsciiProtocol)
    if proto.error:
        m = re.fullmatch(render(proto.error.pattern, proto, device_id), line)
        if m:
            code = m.group("code")
            if code in proto.error.no_point_codes:
                return NO_POINTS.copy()
            raise reply_error(proto.error.codes, code)
    m = re.fullmatch(render(proto.reply, proto, device_id), line)
    if not m:
        raise BadFrame(f"reply {line!r} does not match the profile")
    if proto.checksum:
        bcc = m.group("bcc")
        if bcc != proto.checksum.wildcard:
            expected = ascii_bcc(line[:m.start("bcc")])
            if bcc.upper() != expected:
                raise BadFrame(f"checksum {bcc!r} in {line!r}, expected {expected!r}")
    if "value" in m.groupdict():
        text = m.group("value")
    else:
        fields = m.group("fields").split(proto.separator)
        index = device_id - 1 if proto.channel == "device_id" else proto.channel
        if not 0 <= index < len(fields):
            raise BadFrame(f"reply {line!r} has {len(fields)} field(s), no field {index + 1}")
        text = fields[index]
    if any(re.fullmatch(p, text) for p in proto.no_point):
        return NO_POINTS.copy()
    if not re.fullmatch(proto.number, text):
        raise BadFrame(f"value {text!r} in {line!r} is not a number of the profile's format")
    return point(profile.zero_offset_m + float(text) * proto.unit_m)


# binary -------------------------------------------------------------------------------------

def frame_length(spec: BinaryFrame, head: bytes) -> int | None:
    """Total length of the frame starting at ``head[0]`` (STX), or None if not yet known."""
    if spec.length is not None:
        return spec.length
    if len(head) <= spec.length_offset:
        return None
    return head[spec.length_offset] * spec.length_unit + spec.length_overhead


def check_frame(spec: BinaryFrame, frame: bytes) -> None:
    """Raise ``BadFrame`` unless ``frame`` is one whole STX..ETX BCC frame with a good BCC."""
    n = frame_length(spec, frame)
    if len(frame) < 4 or frame[0] != spec.stx or n is None or len(frame) != n:
        raise BadFrame(f"not a whole frame: {frame.hex(' ')}")
    if frame[-2] != spec.etx:
        raise BadFrame(f"no ETX where expected: {frame.hex(' ')}")
    if spec.checksum == "xor" and xor(frame[spec.checksum_from:-2]) != frame[-1]:
        raise BadFrame(f"checksum 0x{frame[-1]:02X} wrong, expected "
                       f"0x{xor(frame[spec.checksum_from:-2]):02X}: {frame.hex(' ')}")


def build_frame(spec: BinaryFrame, payload: bytes) -> bytes:
    """``STX payload ETX BCC`` (the BCC over the bytes from ``checksum_from`` to ETX)."""
    body = bytes([spec.stx]) + payload
    bcc = xor(body[spec.checksum_from:]) if spec.checksum == "xor" else 0
    return body + bytes([spec.etx, bcc])


def _int(data: bytes, kind: str, byteorder: str) -> int:
    return int.from_bytes(data, byteorder, signed=kind.startswith("int"))


def decode_binary_frame(profile: SensorProfile, frame: bytes) -> np.ndarray:
    """One whole binary reply frame (checked here too) -> (N, 3) points."""
    proto = profile.protocol
    assert isinstance(proto, BinaryProtocol)
    check_frame(proto.frame, frame)
    status = frame[proto.status_offset]
    if status == proto.error_status:
        raise reply_error(proto.codes, f"0x{frame[proto.error_code_offset]:02X}")
    if status != proto.ok_status:
        raise BadFrame(f"status byte 0x{status:02X} is neither ok nor error")
    v = proto.value
    size = 2 if v.type.endswith("16") else 4
    if v.offset + size > len(frame) - 2:
        raise BadFrame("frame too short for its value")
    raw = _int(frame[v.offset:v.offset + size], v.type, v.byteorder)
    if raw in proto.invalid:
        return NO_POINTS.copy()
    return point(profile.zero_offset_m + raw * proto.unit_m)


def chunk_request(proto: ChunkedStripeProtocol, start: int) -> bytes:
    """Request points from index ``start``: LEN=2 words (command, start)."""
    bo = proto.byteorder
    payload = bytes([2]) + proto.command.to_bytes(2, bo) + start.to_bytes(2, bo)
    return build_frame(proto.frame, payload)


def decode_chunk(profile: SensorProfile, frame: bytes) -> tuple[int, int, int, np.ndarray]:
    """One chunk reply -> (total points, start index, points in the chunk, (n, 3) valid ones)."""
    proto = profile.protocol
    assert isinstance(proto, ChunkedStripeProtocol)
    check_frame(proto.frame, frame)
    bo = proto.byteorder
    words = frame[1]
    command = int.from_bytes(frame[2:4], bo)
    if command == proto.command | proto.error_flag and words == 2:
        raise reply_error(proto.codes, f"0x{int.from_bytes(frame[4:6], bo):04X}")
    if command != proto.command:
        raise BadFrame(f"command 0x{command:04X} in reply, expected 0x{proto.command:04X}")
    if words < 3 or (words - 3) % 2:
        raise BadFrame(f"length {words} words is not 3 + 2 per point")
    total = int.from_bytes(frame[4:6], bo)
    start = int.from_bytes(frame[6:8], bo)
    n = (words - 3) // 2
    if n > proto.max_points_per_chunk or start + n > total:
        raise BadFrame(f"chunk of {n} points at {start} does not fit a profile of {total}")
    raw = np.frombuffer(frame[8:8 + 4 * n], dtype=(">i2" if bo == "big" else "<i2")).reshape(-1, 2)
    keep = (raw[:, 0] != proto.invalid) & (raw[:, 1] != proto.invalid)
    xz = raw[keep].astype(float) * proto.unit_m
    pts = np.column_stack([xz[:, 0], np.zeros(len(xz)), xz[:, 1] + profile.zero_offset_m])
    return total, start, n, pts.reshape(-1, 3)


# Modbus registers ---------------------------------------------------------------------------

def register_value(regs: list[int], rv: RegisterValue) -> float:
    """The value at ``rv.offset`` of a register block, via pymodbus ``convert_from_registers``."""
    words = regs[rv.offset:rv.offset + WORDS[rv.type]]
    if len(words) != WORDS[rv.type]:
        raise BadFrame(f"{len(regs)} registers, too few for a {rv.type} at offset {rv.offset}")
    return ModbusClientMixin.convert_from_registers(words, _DT[rv.type.upper()],
                                                    word_order=rv.word_order)


def decode_point_registers(profile: SensorProfile, regs: list[int]) -> np.ndarray:
    """The register block read for a Modbus point sensor -> (N, 3) points."""
    proto = profile.protocol
    assert isinstance(proto, ModbusPointProtocol)
    if len(regs) != proto.count:
        raise BadFrame(f"{len(regs)} registers, expected {proto.count}")
    if proto.quality is not None:
        if int(register_value(regs, proto.quality.value)) in proto.quality.no_point_values:
            return NO_POINTS.copy()
    raw = float(register_value(regs, proto.value))
    if math.isnan(raw) and proto.no_point_nan:
        return NO_POINTS.copy()
    if not math.isfinite(raw):
        raise BadFrame(f"distance register holds {raw}")
    if raw in proto.no_point_values or (proto.max_raw is not None and raw > proto.max_raw):
        return NO_POINTS.copy()
    value_m = raw * proto.unit_m
    if proto.scale is not None:
        value_m *= register_value(regs, proto.scale.value) / proto.scale.divisor
    return point(profile.zero_offset_m + value_m)


def decode_stripe_registers(profile: SensorProfile, regs: list[int]) -> np.ndarray:
    """The register block of N (x, z) pairs -> (n, 3) valid points, x then z per pair."""
    proto = profile.protocol
    assert isinstance(proto, ModbusStripeProtocol)
    if len(regs) != proto.count:
        raise BadFrame(f"{len(regs)} registers, expected {proto.count}")
    w = WORDS[proto.type]
    rows = []
    for i in range(proto.pairs):
        x, z = (register_value(regs, RegisterValue(offset=(2 * i + k) * w, type=proto.type,
                                                   word_order=proto.word_order))
                for k in (0, 1))
        if x in proto.invalid or z in proto.invalid or not (math.isfinite(x) and math.isfinite(z)):
            continue
        rows.append([x * proto.unit_m, 0.0, z * proto.unit_m + profile.zero_offset_m])
    return np.array(rows, dtype=float).reshape(-1, 3)
