"""What a line of a cell's history file must hold to be read (``procedures.history``): a
pydantic model per kind, the fields the history code reads, their types and finite values.

Units: metres, radians; ``time`` ISO 8601 (UTC when no zone is given). Numbers are strict (a
string or true/false is no number) and at most ``LARGEST`` in size; fields not read here are
kept as they are, but no value anywhere in a line may be NaN or infinite (``--json`` prints
strict JSON).
"""

from __future__ import annotations

import math
from datetime import datetime, timezone
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator

#: the largest magnitude a number of a line may have (m, rad): no cell has a distance or an
#: error of a kilometre, and larger values overflow the arithmetic done on them
LARGEST = 1e3

Number = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-LARGEST, le=LARGEST)]
Size = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=LARGEST)]
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=LARGEST)]
Flag = Annotated[bool, Field(strict=True)]


class _Line(BaseModel):
    model_config = ConfigDict(extra="allow")

    time: str
    dataset: Optional[str] = None

    @field_validator("time")
    @classmethod
    def _iso_time(cls, v: str) -> str:
        if parse_time(v) is None:
            raise ValueError("not an ISO 8601 time")
        return v


class VerifyLine(_Line):
    kind: Literal["verify"]
    rms: Size
    max_abs: Size
    passed: Flag = Field(alias="pass")
    tolerance: Optional[Positive] = None


class RobotNoise(BaseModel):
    model_config = ConfigDict(extra="allow")

    position: Positive
    orientation: Optional[Size] = None


class CalibrateLine(_Line):
    kind: Literal["calibrate"]
    pose: Annotated[list[Number], Field(min_length=6, max_length=6)]
    ok: Flag
    written_back: Flag
    rms: Optional[Size] = None
    std: Optional[dict[str, Any]] = None
    robot_noise: Optional[RobotNoise] = None


_LINE = TypeAdapter(Annotated[Union[VerifyLine, CalibrateLine], Field(discriminator="kind")])


def parse_time(text: str) -> Optional[datetime]:
    """An ISO 8601 time as an aware datetime (UTC when it gives no zone), or None."""
    try:
        t = datetime.fromisoformat(str(text))
    except ValueError:
        return None
    return t if t.tzinfo else t.replace(tzinfo=timezone.utc)


def _place(loc: tuple) -> str:
    """pydantic's location as ``pose[3]`` / ``robot_noise.position`` (the kind tag left out)."""
    out = ""
    for part in loc[1:] if loc and loc[0] in ("verify", "calibrate") else loc:
        out += f"[{part}]" if isinstance(part, int) else (("." if out else "") + str(part))
    return out


def _non_finite(v, where: str = "") -> Optional[str]:
    """Where the first value in ``v`` that is not a finite number is (NaN, Infinity, a number
    too large for a float), or None."""
    if isinstance(v, float) and not math.isfinite(v):
        return where
    items = v.items() if isinstance(v, dict) else enumerate(v) if isinstance(v, list) else ()
    for k, x in items:
        found = _non_finite(x, f"{where}[{k}]" if isinstance(k, int) else
                            (f"{where}.{k}" if where else str(k)))
        if found:
            return found
    return None


def check_line(line) -> datetime:
    """The time of a parsed history line (aware), or ``ValueError`` naming the field that is
    wrong (``field 'rms': missing``)."""
    if not isinstance(line, dict):
        raise ValueError("not a JSON object")
    bad = _non_finite(line)
    if bad:
        raise ValueError(f"field '{bad}': not a finite number")
    if "kind" not in line or line["kind"] not in ("verify", "calibrate"):
        raise ValueError("field 'kind': " + ("missing" if "kind" not in line else
                                             "not 'calibrate' or 'verify'"))
    try:
        _LINE.validate_python(line)
    except ValidationError as e:
        first = e.errors()[0]
        msg = "missing" if first["type"] == "missing" else first["msg"].removeprefix(
            "Value error, ")
        raise ValueError(f"field '{_place(first['loc'])}': {msg}") from None
    return parse_time(line["time"])
