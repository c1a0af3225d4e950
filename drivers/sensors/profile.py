"""Sensor profiles: the wire protocol of one sensor family as YAML data (``config/sensors/*.yaml``).

A profile says how to reach the device (``link``), what to send and how to read the reply
(``protocol``, one of seven formats), the device's error codes, its no-target, saturation and
error markers, its set-up steps and identity registers, and where every fact comes from
(``facts``: a document, edition and page/section, or ``unverified`` with the one check to do on
a real unit). ``direction`` is the device's sign: +1 when its reading grows away from the head.
Units: every ``unit_m`` is metres per count of the raw value on the wire; the distance (point) or
z (stripe) is ``zero_offset_m + direction * raw * unit_m``, so a point sensor gives ``[0, 0, d]``
along its beam and a stripe gives ``(x, 0, z)`` pairs, all in the sensor frame. Readings outside
``range_m`` are no point (the drivers count them).

Loading is strict: a missing or unknown field is a ``ConfigError`` naming the file and the field.
"""

from __future__ import annotations

import re
from importlib.resources import as_file, files
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from cellcal.config import load_yaml
from cellcal.errors import ConfigError

#: The shipped profiles: ``config/sensors/`` of the repository, installed as the package data
#: ``cellcal.data/sensors`` (pyproject maps ``cellcal.data`` to ``config/``), so an editable
#: and a normal install read the same files through ``importlib.resources``.
PROFILES_DIR: Traversable = files("cellcal.data") / "sensors"

RegisterType = Literal["int16", "uint16", "int32", "uint32", "float32"]
WORDS = {"int16": 1, "uint16": 1, "int32": 2, "uint32": 2, "float32": 2}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Link(_Strict):
    """How the port is opened. ``reply_timeout_s`` bounds one request; a read retries within
    the caller's timeout after a bad or missing reply."""

    transport: Literal["serial", "modbus_rtu", "modbus_tcp"]
    baudrate: int = Field(9600, gt=0)
    bytesize: Literal[7, 8] = 8
    parity: Literal["N", "E", "O"] = "N"
    stopbits: Literal[1, 2] = 1
    reply_timeout_s: float = Field(0.25, gt=0)
    default_device_id: int = Field(1, ge=0, le=255)
    device_ids: tuple[int, int] = (0, 255)
    local_echo: bool = Field(False, description=(
        "the RS-485 adapter echoes what the host sends: the driver reads its own request back "
        "before the reply"))
    measurement_max_s: Optional[float] = Field(None, gt=0, description=(
        "the longest one measurement can take; a device that cancels a measurement on a new "
        "command (Dimetix) is never sent a request again before this has passed"))


def _regex(v: str) -> str:
    try:
        re.compile(v)
    except re.error as e:
        raise ValueError(f"not a valid regular expression: {e}") from None
    return v


class AsciiChecksum(_Strict):
    """BCC as two hex digits in the reply group ``bcc``: XOR of every character before it.
    ``wildcard`` (e.g. ``**``) in its place means "not checked"."""

    kind: Literal["xor_hex"]
    wildcard: Optional[str] = "**"


class AsciiError(_Strict):
    """An error reply: ``pattern`` has a group ``code``; ``codes`` gives each code's meaning;
    ``no_point_codes`` are errors that only mean "nothing in range" (no point, not a failure)."""

    pattern: str
    codes: dict[str, str]
    no_point_codes: list[str] = Field(default_factory=list)
    _re = field_validator("pattern")(classmethod(lambda cls, v: _regex(v)))


class AsciiProtocol(_Strict):
    """A text request and a text reply line.

    ``request`` and the regexes may contain ``{device_id}``, replaced by the device id formatted
    with ``device_id_format``. ``reply`` matches the line without its terminator and has either a
    group ``value`` or a group ``fields`` (split on ``separator``; the field used is
    ``channel``, or ``device_id - 1`` when ``channel`` is ``"device_id"``).
    """

    format: Literal["ascii"]
    request: str
    terminator: str = "\r\n"
    reply: str
    separator: str = ","
    channel: Union[Literal["device_id"], int] = 0
    number: str = r"^[+-]?\d+(\.\d+)?$"
    unit_m: float = Field(gt=0)
    digits: int = Field(ge=1, description="digits the device prints (the emulator's format)")
    decimals: int = Field(0, ge=0)
    sign: bool = True
    no_point: list[str] = Field(default_factory=list, description="value texts meaning no target")
    saturation: list[str] = Field(default_factory=list, description=(
        "value texts meaning beyond the measuring/display range: no point, counted as saturated"))
    device_error: dict[str, str] = Field(default_factory=dict, description=(
        "value text regex -> meaning: the device (amplifier) reports an error; raised, not "
        "a missing point"))
    checksum: Optional[AsciiChecksum] = None
    error: Optional[AsciiError] = None
    device_id_format: str = "02d"
    max_line: int = Field(256, ge=8)
    reply_template: str = Field(description="emulator: the reply with {value} or {fields}, "
                                            "{device_id}, {bcc}")
    error_template: Optional[str] = Field(None, description="emulator: error reply with {code}")
    no_point_text: Optional[str] = Field(None, description="emulator: the no-target value")
    saturation_text: Optional[str] = Field(None, description="emulator: the beyond-range value")

    @field_validator("reply", "number")
    @classmethod
    def _re(cls, v):
        return _regex(v)

    @field_validator("no_point", "saturation")
    @classmethod
    def _res(cls, v):
        return [_regex(x) for x in v]

    @field_validator("device_error")
    @classmethod
    def _red(cls, v):
        for x in v:
            _regex(x)
        return v

    @model_validator(mode="after")
    def _groups(self):
        if "(?P<value>" not in self.reply and "(?P<fields>" not in self.reply:
            raise ValueError("'reply' needs a group (?P<value>...) or (?P<fields>...)")
        if self.checksum and "(?P<bcc>" not in self.reply:
            raise ValueError("a checksum needs a group (?P<bcc>..) in 'reply'")
        return self


class BinaryFrame(_Strict):
    """``STX ... ETX BCC``. Total length is ``length`` bytes, or read from the byte at
    ``length_offset``: total = value * ``length_unit`` + ``length_overhead``. BCC is the XOR of
    the bytes from ``checksum_from`` up to (not including) ETX."""

    stx: int = Field(0x02, ge=0, le=255)
    etx: int = Field(0x03, ge=0, le=255)
    length: Optional[int] = Field(None, ge=4)
    length_offset: Optional[int] = Field(None, ge=1)
    length_unit: int = Field(1, ge=1)
    length_overhead: int = Field(0, ge=0)
    checksum: Literal["xor", "none"] = "xor"
    checksum_from: int = Field(1, ge=0)
    max_length: int = Field(1024, ge=4)

    @model_validator(mode="after")
    def _one(self):
        if (self.length is None) == (self.length_offset is None):
            raise ValueError("give either 'length' or 'length_offset'")
        return self


class BinaryValue(_Strict):
    offset: int = Field(ge=0)
    type: Literal["int16", "uint16", "int32", "uint32"]
    byteorder: Literal["big", "little"] = "big"


class BinaryProtocol(_Strict):
    """One fixed request (hex bytes), one framed reply with a status byte and one value."""

    format: Literal["binary"]
    request_hex: str
    frame: BinaryFrame
    status_offset: int = Field(1, ge=0)
    ok_status: int
    error_status: int
    error_code_offset: int = Field(ge=0)
    value: BinaryValue
    unit_m: float = Field(gt=0)
    invalid: list[int] = Field(default_factory=list, description="raw values meaning no point")
    codes: dict[str, str] = Field(default_factory=dict)

    @field_validator("request_hex")
    @classmethod
    def _hex(cls, v):
        try:
            bytes.fromhex(v)
        except ValueError:
            raise ValueError("not hex bytes such as '02 43 B0 01 03 F2'") from None
        return v


class Profiler2Protocol(_Strict):
    """SICK Profiler 2 serial framing and two-step profile read (big-endian words).

    Frame: ``STX LEN CMD(2) DATA ETX BCC``; LEN counts the data words only (a frame is
    ``2*LEN + 6`` bytes); BCC is the XOR of LEN..DATA. First ``address_command`` (no data) gives
    the profile's 4-byte address; the header there (``header_bytes``) starts with the size word
    (points = size / ``size_divisor``); then ``read_command`` with data ``address(4) count(1)
    (item_words << 4 | thinning)(1)`` returns ``address(4)`` and up to ``max_points_per_read``
    items of X, Y int16. An error reply has LEN 0 and a command in ``codes``."""

    format: Literal["profiler2"]
    stx: int = 0x02
    etx: int = 0x03
    address_command: int = Field(0x400B, ge=0, le=0xFFFF)
    read_command: int = Field(0x0002, ge=0, le=0xFFFF)
    header_bytes: int = Field(4, ge=0)
    size_divisor: int = Field(32, ge=1)
    item_words: int = Field(2, ge=1, le=15)
    thinning: int = Field(1, ge=1, le=15)
    max_points_per_read: int = Field(126, ge=1, le=126)
    address_step_per_point: int = Field(4, ge=1, description="address units per point read")
    unit_m: float = Field(gt=0)
    invalid: int = Field(description="raw X or Y marking an invalid point")
    codes: dict[str, str] = Field(default_factory=dict)


class MEStreamProtocol(_Strict):
    """Micro-Epsilon optoNCDT 1420 RS-422 output: the sensor streams values, no request. Each
    value is 3 bytes, low first: ``00 D5..D0``, ``01 D11..D6``, ``10 D17..D12`` (the top two bits
    tell the byte). d = (``scale_num`` / ``scale_den`` * x - 1) * MR / 100 from the start of the
    measuring range (``start_m``, ``range_mm`` = MR); x above ``max_valid`` is an error value."""

    format: Literal["me_stream"]
    range_mm: float = Field(gt=0)
    start_m: float = Field(ge=0)
    scale_num: float = 102.0
    scale_den: float = 65520.0
    max_valid: int = Field(65520, ge=1)
    no_point_values: list[int] = Field(default_factory=list, description=(
        "error values meaning no target (no point)"))
    codes: dict[str, str] = Field(default_factory=dict, description="other error values")


class RegisterValue(_Strict):
    """A value at ``offset`` registers from the start of the block read."""

    offset: int = Field(ge=0)
    type: RegisterType
    word_order: Literal["big", "little"] = "big"


class Quality(_Strict):
    value: RegisterValue
    no_point_values: list[int]
    ok_value: int = Field(description="emulator: the quality it reports with a valid distance")


class RegisterScale(_Strict):
    """Scaled integer: metres = raw * register(``value``) / ``divisor`` * ``unit_m``."""

    value: RegisterValue
    divisor: float = Field(gt=0)


class ModbusPointProtocol(_Strict):
    """A point distance in a register block (FC04 input or FC03 holding registers)."""

    format: Literal["modbus_point"]
    table: Literal["input", "holding"]
    address: int = Field(ge=0, le=65535)
    count: int = Field(ge=1, le=125)
    value: RegisterValue
    unit_m: float = Field(gt=0)
    scale: Optional[RegisterScale] = None
    base: Optional[RegisterValue] = Field(None, description=(
        "a register holding the base distance (counts of unit_m) added to the value"))
    no_point_values: list[float] = Field(default_factory=list)
    no_point_nan: bool = True
    quality: Optional[Quality] = None
    max_raw: Optional[float] = Field(None, description="raw values above this are saturated "
                                                     "(no point, counted)")
    codes: dict[str, str]
    constants: dict[int, int] = Field(default_factory=dict, description=(
        "emulator: fixed registers (offset in the block -> value), e.g. type, serial, base"))

    @model_validator(mode="after")
    def _fits(self):
        for offset in self.constants:
            if not 0 <= offset < self.count:
                raise ValueError(f"constant register offset {offset} lies outside the "
                                 f"{self.count} registers read")
        for name, rv in (("value", self.value), ("scale.value", self.scale and self.scale.value),
                         ("quality.value", self.quality and self.quality.value),
                         ("base", self.base)):
            if rv is not None and rv.offset + WORDS[rv.type] > self.count:
                raise ValueError(f"'{name}' lies outside the {self.count} registers read")
        return self


class ModbusStripeProtocol(_Strict):
    """N (x, z) pairs in consecutive registers from ``address``, each pair x then z."""

    format: Literal["modbus_stripe"]
    table: Literal["input", "holding"]
    address: int = Field(ge=0, le=65535)
    pairs: int = Field(ge=1, le=62)
    type: RegisterType
    word_order: Literal["big", "little"] = "big"
    unit_m: float = Field(gt=0)
    invalid: list[float] = Field(default_factory=list, description="raw x or z meaning no point")
    codes: dict[str, str]

    @property
    def count(self) -> int:
        return 2 * self.pairs * WORDS[self.type]

    @model_validator(mode="after")
    def _fits(self):
        if self.count > 125:
            raise ValueError(f"{self.pairs} pairs of {self.type} need {self.count} registers; "
                             "one read takes at most 125")
        return self


class MeasuredValue(_Strict):
    """One measurement in a register block: ``offset`` from the block start, its own unit, the
    raw values meaning invalid and, for Gocator, a decision register (bits 1-7 non-zero:
    invalid)."""

    name: str
    offset: int = Field(ge=0)
    type: RegisterType
    word_order: Literal["big", "little"] = "big"
    unit_m: float = Field(gt=0)
    invalid: list[float] = Field(default_factory=list)
    decision_offset: Optional[int] = Field(None, ge=0)


class StatusBit(_Strict):
    offset: int = Field(ge=0)
    valid_bit: int = Field(ge=0, le=15, description="the bit that says the values are valid")


class ModbusMeasurementsProtocol(_Strict):
    """Named measurements in one register block (LMI Gocator, Baumer OX): ``points`` lists the
    (x, z) measurement-name pairs of a stripe, or the one z name of a point sensor."""

    format: Literal["modbus_measurements"]
    table: Literal["input", "holding"]
    address: int = Field(ge=0, le=65535)
    count: int = Field(ge=1, le=125)
    values: list[MeasuredValue] = Field(min_length=1)
    points: list[list[str]] = Field(min_length=1)
    status: Optional[StatusBit] = None
    quality: Optional[Quality] = None
    codes: dict[str, str]

    @model_validator(mode="after")
    def _fits(self):
        names = {v.name for v in self.values}
        for v in self.values:
            end = max(v.offset + WORDS[v.type], (v.decision_offset or 0) + 1)
            if end > self.count:
                raise ValueError(f"value '{v.name}' lies outside the {self.count} registers read")
        for pair in self.points:
            for n in pair:
                if n not in names:
                    raise ValueError(f"points name '{n}', not one of the values")
        return self


Protocol = Annotated[
    Union[AsciiProtocol, BinaryProtocol, Profiler2Protocol, MEStreamProtocol,
          ModbusPointProtocol, ModbusStripeProtocol, ModbusMeasurementsProtocol],
    Field(discriminator="format")]


class EmulatorDefaults(_Strict):
    """What the standalone emulator measures without a world: a fixed distance plus noise; a
    stripe spans ``stripe_width_m`` with ``stripe_points`` points. ``error_code`` is sent by the
    error fault."""

    distance_m: float
    noise_m: float = Field(2e-6, ge=0)
    stripe_points: int = Field(0, ge=0)
    stripe_width_m: float = Field(0.0, ge=0)
    error_code: str
    out_of_range_code: Optional[str] = None
    device: Optional[str] = Field(None, description=(
        "the manual-based emulator of this device (drivers/sensors/device_NAME.py); without "
        "one the generic emulator built from the profile is used"))


class Fact(_Strict):
    """One fact the profile relies on: ``source`` (document, edition, page/section) or
    ``unverified`` (the one check to do on a real unit)."""

    what: str
    source: Optional[str] = None
    unverified: Optional[str] = None

    @model_validator(mode="after")
    def _one(self):
        if (self.source is None) == (self.unverified is None):
            raise ValueError(f"fact '{self.what}': give either 'source' or 'unverified' (the "
                             "check to do on a real unit)")
        return self


class IdentityField(_Strict):
    """A register field of the device's own identity (vendor, model, serial, firmware).
    ``string``: two ASCII characters per register, ``byte_order`` first."""

    name: str
    table: Literal["input", "holding"] = "input"
    address: int = Field(ge=0, le=65535)
    count: int = Field(1, ge=1, le=125)
    type: Literal["string", "uint16", "uint32"] = "string"
    word_order: Literal["big", "little"] = "big"
    byte_order: Literal["big", "little"] = "big"


class SetupStep(_Strict):
    """One step ``cellcal sensor setup`` carries out (after asking): ``modbus_write`` a holding
    register; ``modbus_check`` read one back and require ``value``; ``riftek_write_parameter``
    writes a parameter in the RIFTEK binary protocol (before Modbus is switched on)."""

    kind: Literal["modbus_write", "modbus_check", "riftek_write_parameter"]
    what: str
    address: Optional[int] = Field(None, ge=0, le=65535)
    value: Optional[int] = Field(None, ge=0, le=65535)
    parity: Optional[Literal["N", "E", "O"]] = Field(None, description=(
        "line parity for this step, when it differs from link.parity"))


class SensorProfile(_Strict):
    name: str
    kind: Literal["point", "stripe"]
    description: str
    zero_offset_m: float = 0.0
    range_m: tuple[float, float]
    link: Link
    protocol: Protocol
    emulator: EmulatorDefaults
    direction: Literal[1, -1] = Field(1, description=(
        "+1: the device's value grows away from the head; -1: toward it"))
    source: str = Field("", description="the documents the facts come from")
    facts: list[Fact] = Field(default_factory=list)
    identity: list[IdentityField] = Field(default_factory=list)
    setup: list[SetupStep] = Field(default_factory=list)
    template: bool = Field(False, description="a layout to adapt, not a real device")

    @property
    def unverified(self) -> list[Fact]:
        return [f for f in self.facts if f.unverified]

    @model_validator(mode="after")
    def _consistent(self):
        fmt = self.protocol.format
        modbus = fmt.startswith("modbus")
        if modbus != self.link.transport.startswith("modbus"):
            raise ValueError(f"protocol format '{fmt}' does not fit transport "
                             f"'{self.link.transport}'")
        if fmt == "modbus_measurements":
            sizes = {len(p) for p in self.protocol.points}
            if sizes != ({1} if self.kind == "point" else {2}) or (
                    self.kind == "point" and len(self.protocol.points) != 1):
                raise ValueError("protocol.points: one [z] for a point sensor, [x, z] pairs for "
                                 "a stripe")
        else:
            stripe = fmt in ("profiler2", "modbus_stripe")
            if stripe != (self.kind == "stripe"):
                raise ValueError(f"protocol format '{fmt}' does not fit kind '{self.kind}'")
        if not self.template and not self.facts:
            raise ValueError("facts: a real device's profile names the source of its facts")
        if not self.range_m[0] < self.range_m[1]:
            raise ValueError("range_m is [near, far] with near < far")
        return self


def resolve_profile_path(name_or_path: str | Path,
                         profiles_dir: str | Path | None = None) -> Path | Traversable:
    """``NAME`` -> ``<profiles_dir>/NAME.yaml`` (default: the shipped profiles,
    ``PROFILES_DIR``); a path stays a path."""
    text = str(name_or_path)
    if text.endswith((".yaml", ".yml")) or "/" in text:
        return Path(text)
    folder = Path(profiles_dir) if profiles_dir else PROFILES_DIR
    return folder / f"{text}.yaml"


def check_device_id(profile: SensorProfile, device_id: int, what: str = "device id") -> None:
    """A ``ConfigError`` when ``device_id`` is outside the profile's ``link.device_ids`` (``what``:
    how the person gave it, e.g. ``--device-id``)."""
    lo, hi = profile.link.device_ids
    if not lo <= device_id <= hi:
        raise ConfigError(f"profile {profile.name}", "link.device_ids",
                          f"{what} {device_id} outside {lo}..{hi}")


def load_profile(name_or_path: str | Path, profiles_dir: str | Path | None = None) -> SensorProfile:
    """Load and validate a profile; errors name the file and the field."""
    path = resolve_profile_path(name_or_path, profiles_dir)
    if not path.is_file() and "/" not in str(name_or_path) and not str(name_or_path).endswith(
            (".yaml", ".yml")):
        known = ", ".join(list_profiles(profiles_dir)) or "none"
        raise ConfigError(str(path), None, f"no sensor profile '{name_or_path}' (known: {known})")
    with as_file(path) as real_path:  # a real file even if the package is zipped
        data = load_yaml(real_path)
    try:
        profile = SensorProfile.model_validate(data)
    except ValidationError as e:
        raise _config_error(str(path), e) from None
    return profile


_FORMATS = {"ascii", "binary", "profiler2", "me_stream", "modbus_point", "modbus_stripe",
            "modbus_measurements"}


def _config_error(path: str, err: ValidationError) -> ConfigError:
    """The first error as a ``ConfigError`` naming the file and the dotted field (the protocol
    format tag that pydantic puts in the location is left out)."""
    first = err.errors()[0]
    field = ""
    for i, part in enumerate(first["loc"]):
        if i == 1 and first["loc"][0] == "protocol" and part in _FORMATS:
            continue
        field += f"[{part}]" if isinstance(part, int) else ("." if field else "") + str(part)
    msg = {"missing": "missing field", "extra_forbidden": "unknown field"}.get(
        first["type"], first["msg"].removeprefix("Value error, "))
    more = len(err.errors()) - 1
    if more:
        msg += f" (and {more} more problem{'s' * (more > 1)})"
    return ConfigError(path, field or None, msg)


def list_profiles(profiles_dir: str | Path | None = None) -> list[str]:
    """The profile names in ``profiles_dir`` (default: the shipped profiles)."""
    folder = Path(profiles_dir) if profiles_dir else PROFILES_DIR
    if not folder.is_dir():
        return []
    return sorted(p.name[:-len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))
