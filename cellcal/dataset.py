"""The cellcal dataset, version 1 (``docs/format.md``): JSON Lines, header then samples.

Units: metres and radians. Poses are UR ``[x, y, z, rx, ry, rz]``; points ``[x, y, z]`` in the
sensor frame. Reading is strict: anything that is not the format raises ``DatasetError`` naming
the file, the line (1-based) and the field. A last line cut off mid-write is skipped and reported
in ``Dataset.warnings``.

Samples are read in two tiers. simdjson parses a line and hands its number arrays over as
buffers of doubles (no Python number per coordinate); a check of the arrays' shape and types
accepts a well-formed line at once. A line the quick tier does not accept goes through ``json``
and the exact per-field check, which names the line and the field (or accepts a line the quick
tier was unsure of).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np
import simdjson

from cellcal.errors import DatasetError
from cellcal.geometry import Pose
from cellcal.references import Reference, ReferenceFieldError, parse_reference

FORMAT = "cellcal-dataset"
VERSION = 1
HOLDABLE = ("position", "orientation", "reference")
SENSOR_KINDS = ("point", "stripe", "cloud")


@dataclass
class Sample:
    """One robot pose with the points seen there. ``points`` is (N, 3), sensor frame, m."""

    flange: Pose
    points: np.ndarray
    q: Optional[list[float]] = None
    t: Optional[str] = None
    id: Any = None
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"flange": _floats(self.flange.as_ur()),
                             "points": [_floats(p) for p in np.asarray(self.points).reshape(-1, 3)]}
        if self.q is not None:
            d["q"] = _floats(self.q)
        if self.t is not None:
            d["t"] = self.t
        if self.id is not None:
            d["id"] = self.id
        d.update(self.extra)
        return d


@dataclass
class Header:
    mount: str
    sensor: dict
    reference: Reference
    initial: Pose
    hold: list[str] = field(default_factory=list)
    robot: Optional[dict] = None
    noise: Optional[dict] = None
    created: Optional[str] = None
    truth: Optional[dict] = None

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"format": FORMAT, "version": VERSION, "mount": self.mount,
                             "sensor": self.sensor, "reference": self.reference.to_dict(),
                             "initial": _floats(self.initial.as_ur())}
        for key in ("hold", "robot", "noise", "created", "truth"):
            value = getattr(self, key)
            if value:
                d[key] = value
        return d


@dataclass
class Dataset:
    header: Header
    samples: list[Sample]
    path: str = "<memory>"
    warnings: list[str] = field(default_factory=list)


def _floats(v) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=float).reshape(-1)]


# reading ------------------------------------------------------------------------------------

class _Line:
    """Field checks for one parsed line; every failure names file, line and field."""

    def __init__(self, path: str, lineno: int, obj: dict):
        self.path, self.lineno, self.obj = path, lineno, obj

    def fail(self, fld: str | None, msg: str) -> DatasetError:
        return DatasetError(self.path, self.lineno, fld, msg)

    def numbers(self, value: Any, fld: str, n: int | None = None) -> list[float]:
        if not isinstance(value, list) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
            raise self.fail(fld, "expected a list of numbers")
        if n is not None and len(value) != n:
            raise self.fail(fld, f"expected {n} numbers, got {len(value)}")
        if not all(math.isfinite(x) for x in value):
            raise self.fail(fld, "numbers must be finite (no NaN or infinity)")
        return [float(x) for x in value]

    def pose(self, value: Any, fld: str) -> Pose:
        return Pose.from_ur(self.numbers(value, fld, 6))

    def required(self, key: str) -> Any:
        if key not in self.obj:
            raise self.fail(key, "missing")
        return self.obj[key]


def _parse_reference(line: _Line, value: Any, fld: str) -> Reference:
    try:
        return parse_reference(value, fld)
    except ReferenceFieldError as e:
        raise line.fail(e.field, e.message) from None


def _parse_header(path: str, obj: Any) -> Header:
    if not isinstance(obj, dict):
        raise DatasetError(path, 1, None, "the header must be a JSON object")
    line = _Line(path, 1, obj)
    if obj.get("format") != FORMAT:
        raise line.fail("format", f"expected \"{FORMAT}\", got {obj.get('format')!r}: "
                                  "not a cellcal dataset")
    version = line.required("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise line.fail("version", f"expected an integer, got {version!r}")
    if version != VERSION:
        raise line.fail("version", f"version {version} is not supported (this cellcal reads "
                                   f"version {VERSION})")
    mount = line.required("mount")
    if mount not in ("flange", "cell"):
        raise line.fail("mount", f"expected 'flange' or 'cell', got {mount!r}")
    sensor = line.required("sensor")
    if not isinstance(sensor, dict):
        raise line.fail("sensor", "expected an object")
    if sensor.get("kind") not in SENSOR_KINDS:
        raise line.fail("sensor.kind", f"expected one of {', '.join(SENSOR_KINDS)}, "
                                       f"got {sensor.get('kind')!r}")
    if "name" in sensor and not isinstance(sensor["name"], str):
        raise line.fail("sensor.name", "expected a string")
    reference = _parse_reference(line, line.required("reference"), "reference")
    initial = line.pose(line.required("initial"), "initial")
    hold = obj.get("hold", [])
    if not isinstance(hold, list) or not all(h in HOLDABLE for h in hold):
        raise line.fail("hold", f"expected a list of {', '.join(HOLDABLE)}")
    noise = obj.get("noise")
    if noise is not None:
        if not isinstance(noise, dict):
            raise line.fail("noise", "expected an object")
        for k, v in noise.items():
            if k not in ("sensor", "robot_position", "robot_orientation"):
                raise line.fail(f"noise.{k}", "unknown field")
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not v >= 0 \
                    or not math.isfinite(v):
                raise line.fail(f"noise.{k}", "expected a finite number >= 0")
    robot = obj.get("robot")
    if robot is not None and not isinstance(robot, dict):
        raise line.fail("robot", "expected an object")
    created = obj.get("created")
    if created is not None and not isinstance(created, str):
        raise line.fail("created", "expected an ISO 8601 string")
    truth = obj.get("truth")
    if truth is not None:
        if not isinstance(truth, dict):
            raise line.fail("truth", "expected an object")
        if "sensor_pose" in truth:
            line.pose(truth["sensor_pose"], "truth.sensor_pose")
        if "reference" in truth:
            _parse_reference(line, truth["reference"], "truth.reference")
    known = {"format", "version", "mount", "sensor", "reference", "initial", "hold", "robot",
             "noise", "created", "truth"}
    unknown = set(obj) - known
    if unknown:
        raise line.fail(sorted(unknown)[0], "unknown field")
    return Header(mount, sensor, reference, initial, list(hold), robot, noise, created, truth)


def _parse_sample(path: str, lineno: int, obj: Any) -> Sample:
    if not isinstance(obj, dict):
        raise DatasetError(path, lineno, None, "a sample must be a JSON object")
    line = _Line(path, lineno, obj)
    flange = line.pose(line.required("flange"), "flange")
    raw = line.required("points")
    if not isinstance(raw, list):
        raise line.fail("points", "expected a list of points")
    pts = [line.numbers(p, f"points[{i}]", 3) for i, p in enumerate(raw)]
    points = np.array(pts, dtype=float).reshape(-1, 3)
    q = line.numbers(obj["q"], "q", 6) if "q" in obj else None
    t = obj.get("t")
    if t is not None and not isinstance(t, str):
        raise line.fail("t", "expected an ISO 8601 string")
    sid = obj.get("id")
    if sid is not None and (not isinstance(sid, (int, str)) or isinstance(sid, bool)):
        raise line.fail("id", "expected an integer or a string")
    extra = {k: v for k, v in obj.items() if k not in _SAMPLE_KEYS}
    return Sample(flange, points, q, t, sid, extra)


_SAMPLE_KEYS = ("flange", "points", "q", "t", "id")


_NUMBER_BYTES = b"0123456789.-+eE \t\r"     # number characters and JSON whitespace but newline


def structure(text: bytes) -> bytes:
    """``text`` with the number characters and whitespace deleted: its brackets, commas and
    strings (lines stay lines)."""
    return text.translate(None, _NUMBER_BYTES)


def _is_n_by_3(shape: bytes, n: int) -> bool:
    """The ``points`` value of a line whose ``structure`` is ``shape`` is an array of ``n``
    arrays of exactly three values each, none nested (its values are known to be numbers): from
    its opening bracket it reads ``[[,,],...,[,,]]``. False when the key cannot be found
    unambiguously."""
    key = shape.find(b'"points"')
    if key < 0 or shape.find(b'"points"', key + 1) >= 0:
        return False
    return shape.startswith(b":[" + b"[,,]," * (n - 1) + b"[,,]]", key + 8)


def _doubles(value: Any, n: int | None) -> np.ndarray | None:
    """A flat simdjson array of ``n`` numbers (None: any) as float64, else None."""
    if not isinstance(value, simdjson.Array) or (n is not None and len(value) != n):
        return None
    a = np.frombuffer(value.as_buffer(of_type="d"), dtype=float) if len(value) else np.zeros(0)
    # as many numbers as elements, and none of them an array: not nested
    ok = len(a) == len(value) and not any(isinstance(x, simdjson.Array) for x in value)
    return a if ok and np.isfinite(a).all() else None


def _plain(value: Any) -> Any:
    """A simdjson value as plain Python (dict, list, number, string, None)."""
    if isinstance(value, simdjson.Object):
        return value.as_dict()
    if isinstance(value, simdjson.Array):
        return value.as_list()
    return value


def _quick_sample(parser, line, shape: bytes) -> Sample | None:
    """The sample of a well-formed line (bytes or a memoryview; ``shape``: its ``structure``),
    checked on whole arrays; None to let ``_parse_sample`` decide (and name the line and field).
    Holds no simdjson value after it returns (the parser is reused for the next line)."""
    doc = parser.parse(line)
    if not isinstance(doc, simdjson.Object):
        return None
    keys = list(doc.keys())
    if len(set(keys)) != len(keys) or "flange" not in keys or "points" not in keys:
        return None
    flange = _doubles(doc["flange"], 6)
    raw = doc["points"]
    if not isinstance(raw, simdjson.Array) or flange is None:
        return None
    n = len(raw)
    if n == 0:
        points = np.zeros((0, 3))
    else:
        if not _is_n_by_3(shape, n):
            return None
        points = np.frombuffer(raw.as_buffer(of_type="d"), dtype=float).reshape(n, 3)
        if not np.isfinite(points).all():
            return None
    q = None
    if "q" in keys:
        q = _doubles(doc["q"], 6)
        if q is None:
            return None
    t, sid = doc.get("t"), doc.get("id")
    if (t is not None and not isinstance(t, str)) or (sid is not None and (
            not isinstance(sid, (int, str)) or isinstance(sid, bool))):
        return None
    extra = {k: _plain(doc[k]) for k in keys if k not in _SAMPLE_KEYS}
    return Sample(Pose.from_ur(flange), points, None if q is None else [float(x) for x in q],
                  t, sid, extra)


class QuickTier:
    """The quick tier over the lines of one file (one simdjson parser, renewed after a line it
    could not take, whose values a traceback may still hold)."""

    def __init__(self):
        self._parser = simdjson.Parser()

    def sample(self, line, shape: bytes | None = None) -> Sample | None:
        """The line's sample, or None: the exact tier says what is wrong, or accepts it.
        ``shape``: the line's ``structure``, when the caller has it."""
        try:
            return _quick_sample(self._parser, line, structure(bytes(line)) if shape is None
                                 else shape)
        except (ValueError, TypeError, RuntimeError, KeyError):
            self._parser = simdjson.Parser()
            return None


def _text(path: str, lineno: int, line: bytes) -> str:
    try:
        return line.decode("utf-8")
    except UnicodeDecodeError:
        raise DatasetError(path, lineno, None, "not UTF-8 text") from None


class _Constant(float):
    """A NaN / Infinity read from a line, kept to name its field (they are not JSON)."""


def _loads(path: str, lineno: int, text: str) -> Any:
    found: list[str] = []

    def keep(name):
        found.append(name)
        return _Constant("nan")
    obj = json.loads(text, parse_constant=keep)
    if found:
        field = _field_of_constant(obj)
        raise DatasetError(path, lineno, field, f"{found[0]} is not a finite number")
    return obj


def _field_of_constant(obj: Any, where: str = "") -> str | None:
    """The dotted / indexed name of the first ``_Constant`` in ``obj`` (``flange[2]``,
    ``noise.sensor``), None when there is none."""
    if isinstance(obj, _Constant):
        return where or None
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) \
        if isinstance(obj, list) else ()
    for k, v in items:
        name = f"{where}[{k}]" if isinstance(k, int) else (f"{where}.{k}" if where else k)
        hit = _field_of_constant(v, name)
        if hit:
            return hit
    return None


def _lines(raw: bytes) -> list[tuple[int, memoryview, bytes]]:
    """(1-based number, text, structure) of each line of ``raw`` that is not blank: the text a
    view into ``raw`` (no copy), the structures from one pass over the whole file."""
    view = memoryview(raw)
    out = []
    start = 0
    for i, shape in enumerate(structure(raw).split(b"\n")):
        end = raw.find(b"\n", start)
        end = len(raw) if end < 0 else end
        # blank: whitespace only (a line of numbers has an empty structure too)
        if shape.strip() or raw[start:end].strip():
            out.append((i + 1, view[start:end], shape))
        start = end + 1
    return out


def read_dataset(path: str | Path) -> Dataset:
    """Read and check a dataset file. Raises ``DatasetError`` (file, line, field)."""
    path = str(path)
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise DatasetError(path, None, None, "no such file") from None
    except OSError as e:
        raise DatasetError(path, None, None, f"cannot read: {e.strerror}") from None
    ends_with_newline = raw.endswith(b"\n")
    numbered = _lines(raw)
    if not numbered:
        raise DatasetError(path, 1, None, "empty file: no header")
    first_no, first, _ = numbered[0]
    if first_no != 1:
        raise DatasetError(path, 1, None, "line 1 must be the header")
    try:
        header_obj = _loads(path, 1, _text(path, 1, bytes(first)))
    except json.JSONDecodeError as e:
        raise DatasetError(path, 1, None, f"not JSON ({e.msg}): not a cellcal dataset") from None
    header = _parse_header(path, header_obj)
    samples: list[Sample] = []
    warnings: list[str] = []
    last_no = numbered[-1][0]
    quick_tier = QuickTier()
    for lineno, s, shape in numbered[1:]:
        quick = quick_tier.sample(s, shape)
        if quick is not None:
            samples.append(quick)
            continue
        try:
            obj = _loads(path, lineno, _text(path, lineno, bytes(s)))
        except json.JSONDecodeError as e:
            if lineno == last_no and not ends_with_newline:
                warnings.append(f"{path}, line {lineno}: cut off mid-write ({e.msg}); skipped")
                continue
            raise DatasetError(path, lineno, None, f"not JSON ({e.msg})") from None
        samples.append(_parse_sample(path, lineno, obj))
    return Dataset(header, samples, path, warnings)


# writing ------------------------------------------------------------------------------------

class DatasetWriter:
    """Appends samples one line at a time, flushed and fsynced, so a dead run keeps every pose.

    ``DatasetWriter.create(path, header)`` starts a new file; ``DatasetWriter.resume(path)``
    re-opens one for appending (a cut-off last line is removed first).
    """

    def __init__(self, path: str, fh):
        self.path = path
        self._fh = fh

    @classmethod
    def create(cls, path: str | Path, header: Header) -> "DatasetWriter":
        path = str(path)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fh = open(path, "x", encoding="utf-8")
        writer = cls(path, fh)
        writer._write_line(header.to_dict())
        return writer

    @classmethod
    def resume(cls, path: str | Path) -> tuple["DatasetWriter", Dataset]:
        path = str(path)
        ds = read_dataset(path)
        if ds.warnings:  # drop the cut-off tail so the next line starts clean
            with open(path, "rb+") as f:
                data = f.read()
                cut = data.rstrip(b"\n").rfind(b"\n") + 1
                f.truncate(cut)
        fh = open(path, "a", encoding="utf-8")
        return cls(path, fh), ds

    def append(self, sample: Sample) -> None:
        self._write_line(sample.to_dict())

    def _write_line(self, obj: dict) -> None:
        self._fh.write(json.dumps(obj, allow_nan=False) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_dataset(path: str | Path, dataset: Dataset) -> None:
    """Write a whole dataset (header and samples) to a new file."""
    with DatasetWriter.create(path, dataset.header) as w:
        for s in dataset.samples:
            w.append(s)
