"""Reference objects (plane, sphere) as value types, with their spec dictionaries.

A reference is given in the frame the mount names: the base frame for ``mount: flange``, the
flange frame for ``mount: cell``. Metres throughout.

* ``Plane(normal, offset)``: ``{x : n . x = offset}``, ``n`` unit; signed distance ``n . x - offset``.
* ``Sphere(center, radius, radius_known)``: signed distance ``|x - c| - r``; radius 0 is a
  fixed point (a pivot target), the distance then ``|x - c|``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Union

import numpy as np

SPHERE_RADIUS_MAX_M = 1.0   # no reference sphere is larger: a radius beyond is in another unit


@dataclass(frozen=True)
class Plane:
    normal: np.ndarray
    offset: float

    def __post_init__(self):
        n = np.asarray(self.normal, dtype=float).reshape(3)
        norm = float(np.linalg.norm(n))
        if not np.isfinite(norm) or norm < 1e-12:
            raise ValueError("a plane's normal must be a finite, non-zero vector")
        object.__setattr__(self, "normal", n / norm)
        object.__setattr__(self, "offset", float(self.offset))

    kind = "plane"

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distances (m) of points (N, 3)."""
        return np.asarray(p) @ self.normal - self.offset

    def to_dict(self) -> dict:
        return {"kind": "plane", "normal": self.normal.tolist(), "offset": self.offset}

    def transformed(self, T) -> "Plane":
        """The same plane expressed in the frame a, given ``T = T_a_this``."""
        n = T.R @ self.normal
        return Plane(n, self.offset + float(n @ T.t))


@dataclass(frozen=True)
class Sphere:
    center: np.ndarray
    radius: float
    radius_known: bool = True

    def __post_init__(self):
        object.__setattr__(self, "center", np.asarray(self.center, dtype=float).reshape(3))
        object.__setattr__(self, "radius", float(self.radius))
        if not self.radius >= 0:
            raise ValueError("a sphere's radius must not be negative (0: a fixed point)")

    kind = "sphere"

    def distance(self, p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.asarray(p) - self.center, axis=-1) - self.radius

    def to_dict(self) -> dict:
        return {"kind": "sphere", "center": self.center.tolist(), "radius": self.radius,
                "radius_known": self.radius_known}

    def transformed(self, T) -> "Sphere":
        return Sphere(T @ self.center, self.radius, self.radius_known)


Reference = Union[Plane, Sphere]


def reference_from_dict(d: dict) -> Reference:
    """From the spec's dictionary (``kind`` plus fields). Raises KeyError/ValueError/TypeError."""
    kind = d["kind"]
    if kind == "plane":
        return Plane(d["normal"], d["offset"])
    if kind == "sphere":
        return Sphere(d["center"], d["radius"], bool(d.get("radius_known", True)))
    if kind == "point":                      # a fixed point: a sphere of radius 0
        return Sphere(d["center"], 0.0, True)
    raise ValueError(f"unknown reference kind '{kind}' (plane or sphere)")


class ReferenceFieldError(ValueError):
    """A reference object that is not valid; ``field`` is the dotted field, ``reference.radius``."""

    def __init__(self, field: str, message: str):
        self.field, self.message = field, message
        super().__init__(f"{field}: {message}")


def _numbers(value: Any, field: str, n: int) -> list[float]:
    if not isinstance(value, (list, tuple)) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
        raise ReferenceFieldError(field, "expected a list of numbers")
    if len(value) != n:
        raise ReferenceFieldError(field, f"expected {n} numbers, got {len(value)}")
    if not all(math.isfinite(x) for x in value):
        raise ReferenceFieldError(field, "numbers must be finite (no NaN or infinity)")
    return [float(x) for x in value]


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ReferenceFieldError(field, "expected a number")
    return _numbers([value], field, 1)[0]


def parse_reference(value: Any, field: str = "reference") -> Reference:
    """Parse and check a reference object (the dataset's header and the cell config share it):
    ``{"kind": "plane", "normal": [3], "offset"}``, ``{"kind": "sphere", "center": [3],
    "radius" >= 0, "radius_known": bool}`` (radius 0: a fixed point) or ``{"kind": "point",
    "center": [3]}`` (the same fixed point), m. Raises ``ReferenceFieldError`` naming the field."""
    if not isinstance(value, dict):
        raise ReferenceFieldError(field, "expected an object")
    kind = value.get("kind")
    if kind == "plane":
        allowed = {"kind", "normal", "offset"}
        for k in ("normal", "offset"):
            if k not in value:
                raise ReferenceFieldError(f"{field}.{k}", "missing")
        normal = _numbers(value["normal"], f"{field}.normal", 3)
        offset = _number(value["offset"], f"{field}.offset")
        if math.hypot(*normal) < 1e-12:
            raise ReferenceFieldError(f"{field}.normal", "must not be zero")
        ref: Reference = Plane(normal, offset)
    elif kind == "sphere":
        allowed = {"kind", "center", "radius", "radius_known"}
        for k in ("center", "radius"):
            if k not in value:
                raise ReferenceFieldError(f"{field}.{k}", "missing")
        center = _numbers(value["center"], f"{field}.center", 3)
        radius = _number(value["radius"], f"{field}.radius")
        if radius < 0:
            raise ReferenceFieldError(f"{field}.radius", "must not be negative (0: a fixed point)")
        known = value.get("radius_known", True)
        if not isinstance(known, bool):
            raise ReferenceFieldError(f"{field}.radius_known", "expected true or false")
        ref = Sphere(center, radius, known)
    elif kind == "point":                      # a fixed point: a sphere of radius 0
        allowed = {"kind", "center"}
        if "center" not in value:
            raise ReferenceFieldError(f"{field}.center", "missing")
        ref = Sphere(_numbers(value["center"], f"{field}.center", 3), 0.0, True)
    else:
        raise ReferenceFieldError(f"{field}.kind",
                                  f"expected 'plane', 'sphere' or 'point', got {kind!r}")
    unknown = set(value) - allowed
    if unknown:
        raise ReferenceFieldError(f"{field}.{sorted(unknown)[0]}", "unknown field")
    return ref
