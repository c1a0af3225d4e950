"""RTDE framing and data types (port 30004), as pure functions on bytes.

Wire format (big-endian): ``uint16 size`` (including the 3-byte header), ``uint8 type``,
payload. Data packages (``U``) carry a ``uint8`` recipe id followed by the recipe's fields
packed back to back. Nothing here does I/O; ``PacketReader`` turns a byte stream into packets
and keeps partial packets across ``feed`` calls.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

HEADER = struct.Struct(">HB")
HEADER_SIZE = HEADER.size  # 3

# packet types
REQUEST_PROTOCOL_VERSION = ord("V")  # 86
GET_URCONTROL_VERSION = ord("v")  # 118
TEXT_MESSAGE = ord("M")  # 77
DATA_PACKAGE = ord("U")  # 85
CONTROL_PACKAGE_SETUP_OUTPUTS = ord("O")  # 79
CONTROL_PACKAGE_SETUP_INPUTS = ord("I")  # 73
CONTROL_PACKAGE_START = ord("S")  # 83
CONTROL_PACKAGE_PAUSE = ord("P")  # 80

# RTDE type name -> struct format
TYPE_FORMATS: dict[str, str] = {
    "DOUBLE": "d",
    "INT32": "i",
    "UINT32": "I",
    "UINT64": "Q",
    "UINT8": "B",
    "BOOL": "?",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}

_V6D = ("target_q target_qd target_qdd target_current target_moment actual_q actual_qd actual_qdd "
        "actual_current actual_current_as_torque actual_moment joint_control_output actual_TCP_pose "
        "actual_TCP_speed actual_TCP_force target_TCP_pose target_TCP_speed joint_temperatures "
        "actual_joint_voltage ft_raw_wrench payload_inertia tcp_offset").split()
_V3D = "actual_tool_accelerometer payload_cog elbow_position elbow_velocity".split()
_DOUBLE = ("timestamp actual_execution_time speed_scaling target_speed_fraction actual_momentum "
           "actual_main_voltage actual_robot_voltage actual_robot_current standard_analog_input0 "
           "standard_analog_input1 standard_analog_output0 standard_analog_output1 payload").split()

#: The controller's output variables this emulator knows, with their RTDE types.
OUTPUT_TYPES: dict[str, str] = {
    **{n: "VECTOR6D" for n in _V6D},
    **{n: "VECTOR3D" for n in _V3D},
    **{n: "DOUBLE" for n in _DOUBLE},
    "actual_digital_input_bits": "UINT64",
    "actual_digital_output_bits": "UINT64",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "runtime_state": "UINT32",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    **{f"output_int_register_{i}": "INT32" for i in range(48)},
    **{f"output_double_register_{i}": "DOUBLE" for i in range(48)},
}

#: The controller's input variables this emulator accepts, with their RTDE types.
INPUT_TYPES: dict[str, str] = {
    **{f"input_int_register_{i}": "INT32" for i in range(48)},
    **{f"input_double_register_{i}": "DOUBLE" for i in range(48)},
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": "VECTOR6D",
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
}


def pack_packet(ptype: int, payload: bytes = b"") -> bytes:
    """One framed packet: header (size includes the 3 header bytes) then the payload."""
    return HEADER.pack(HEADER_SIZE + len(payload), ptype) + payload


class PacketReader:
    """Splits a byte stream into ``(type, payload)`` packets; keeps partial data between feeds."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        self._buf += data
        out = []
        while len(self._buf) >= HEADER_SIZE:
            size, ptype = HEADER.unpack_from(self._buf, 0)
            if size < HEADER_SIZE:
                raise ValueError(f"RTDE packet size {size} is below the header size")
            if len(self._buf) < size:
                break
            out.append((ptype, bytes(self._buf[HEADER_SIZE:size])))
            del self._buf[:size]
        return out


@dataclass
class Recipe:
    """A negotiated recipe: id, variable names and their RTDE types (all known)."""

    recipe_id: int
    names: list[str]
    types: list[str]
    _struct: struct.Struct = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._struct = struct.Struct(">" + "".join(TYPE_FORMATS[t] for t in self.types))

    @property
    def size(self) -> int:
        return self._struct.size

    def pack(self, values: dict) -> bytes:
        """The payload of a data package (recipe id then fields) from ``values[name]``."""
        flat: list = []
        for name, typ in zip(self.names, self.types):
            v = values[name]
            if typ.startswith("VECTOR"):
                flat.extend(v)
            else:
                flat.append(v)
        return bytes([self.recipe_id]) + self._struct.pack(*flat)

    def unpack(self, payload: bytes) -> dict:
        """Field values by name from a data package payload (the recipe id byte included)."""
        if len(payload) != 1 + self._struct.size:
            raise ValueError(f"recipe {self.recipe_id}: expected {1 + self._struct.size} bytes, "
                             f"got {len(payload)}")
        flat = self._struct.unpack_from(payload, 1)
        out, i = {}, 0
        for name, typ in zip(self.names, self.types):
            n = {"VECTOR3D": 3, "VECTOR6D": 6, "VECTOR6INT32": 6, "VECTOR6UINT32": 6}.get(typ, 1)
            out[name] = list(flat[i:i + n]) if n > 1 else flat[i]
            i += n
        return out


def parse_names(payload: bytes) -> list[str]:
    """The comma-separated variable names of a setup request (a trailing comma is allowed)."""
    text = payload.decode("ascii", errors="replace")
    return [n.strip() for n in text.split(",") if n.strip()]


def parse_output_setup(payload: bytes) -> tuple[float, list[str]]:
    """``O`` request: ``(frequency Hz, names)``."""
    if len(payload) < 8:
        raise ValueError("output setup shorter than its frequency field")
    (freq,) = struct.unpack_from(">d", payload, 0)
    return freq, parse_names(payload[8:])


def setup_reply(recipe_id: int, types: list[str]) -> bytes:
    """Payload of the reply to ``O``/``I``: recipe id then the comma-separated types."""
    return bytes([recipe_id]) + ",".join(types).encode("ascii")


def version_reply(major: int, minor: int, bugfix: int, build: int) -> bytes:
    return struct.pack(">IIII", major, minor, bugfix, build)
