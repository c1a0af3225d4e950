"""What a sensor's beams see: rays in the sensor frame and their hits on a plane or a sphere.

Conventions
-----------
* Sensor frame: the sensor looks along its +z axis. Rays start at the sensor origin.
* ``point``: one beam along +z.
* ``stripe``: a fan of ``points`` rays in the sensor's x-z plane, evenly spread over the full
  opening angle ``fov_deg`` (symmetric about +z; one ray along +z when ``points == 1``).
* ``cloud``: a pinhole camera, an ``n x n`` grid with ``n = round(sqrt(points))`` (at least 2),
  evenly spaced on the image plane ``z = 1`` so that the grid spans ``fov_deg`` across x and
  across y.
* Measuring range ``range_m = (near, far)`` is the **depth along the sensor's z axis** of the
  hit point (what triangulation sensors and depth cameras specify); for the point sensor this
  is the distance along the beam. A hit outside [near, far] gives no point.
* Reference objects given in the sensor frame (``Plane``/``Sphere`` from cellcal.references).
  Only the first surface crossing in front of the sensor counts (for a sphere, the near side).
  Units: metres.

The low-level ``ray_plane`` / ``ray_sphere`` broadcast over leading axes of the reference
parameters, so the planner can intersect thousands of candidate poses at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellcal.references import Plane, Reference, Sphere

__all__ = ["Rays", "sensor_rays", "ray_plane", "ray_sphere", "in_range", "ideal_points",
           "ideal_points_batch"]


@dataclass(frozen=True)
class Rays:
    """Beams in the sensor frame: ``origins`` (N, 3) m and unit ``directions`` (N, 3)."""

    origins: np.ndarray
    directions: np.ndarray

    def __len__(self) -> int:
        return len(self.directions)


def sensor_rays(kind: str, points: int = 1, fov_deg: float = 30.0) -> Rays:
    """The rays of a ``point``, ``stripe`` or ``cloud`` sensor (see the module conventions)."""
    half = np.radians(fov_deg) / 2.0
    if kind == "point":
        d = np.array([[0.0, 0.0, 1.0]])
    elif kind == "stripe":
        ang = np.zeros(1) if points == 1 else np.linspace(-half, half, points)
        d = np.stack([np.sin(ang), np.zeros_like(ang), np.cos(ang)], axis=1)
    elif kind == "cloud":
        n = max(2, int(round(np.sqrt(points))))
        u = np.linspace(-np.tan(half), np.tan(half), n)
        X, Y = np.meshgrid(u, u, indexing="xy")
        d = np.stack([X.ravel(), Y.ravel(), np.ones(n * n)], axis=1)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
    else:
        raise ValueError(f"unknown sensor kind '{kind}' (point, stripe or cloud)")
    return Rays(np.zeros_like(d), d)


def ray_plane(rays: Rays, normal: np.ndarray, offset) -> np.ndarray:
    """Ray parameter ``t`` (m) of the hit with ``{x : n.x = offset}``; NaN when none ahead.

    ``normal`` (..., 3), ``offset`` (...) -> ``t`` (..., N).
    """
    n = np.asarray(normal, dtype=float)[..., None, :]
    off = np.asarray(offset, dtype=float)[..., None]
    denom = np.sum(n * rays.directions, axis=-1)
    num = off - np.sum(n * rays.origins, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / denom
    return np.where((np.abs(denom) > 1e-12) & (t > 0), t, np.nan)


def ray_sphere(rays: Rays, center: np.ndarray, radius) -> np.ndarray:
    """Ray parameter ``t`` (m) of the first hit ahead with a sphere; NaN when it misses.

    ``center`` (..., 3), ``radius`` (...) -> ``t`` (..., N).
    """
    c = np.asarray(center, dtype=float)[..., None, :]
    r = np.asarray(radius, dtype=float)[..., None]
    oc = rays.origins - c
    b = np.sum(oc * rays.directions, axis=-1)
    disc = b * b - (np.sum(oc * oc, axis=-1) - r * r)
    with np.errstate(invalid="ignore"):
        root = np.sqrt(disc)
    t_near, t_far = -b - root, -b + root
    t = np.where(t_near > 0, t_near, np.where(t_far > 0, t_far, np.nan))
    return np.where(disc >= 0, t, np.nan)


def in_range(rays: Rays, t: np.ndarray, range_m) -> tuple[np.ndarray, np.ndarray]:
    """Hit points ``(..., N, 3)`` and the mask of those whose z depth is inside ``range_m``."""
    pts = rays.origins + t[..., None] * rays.directions
    near, far = range_m
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(t) & (pts[..., 2] >= near) & (pts[..., 2] <= far)
    return pts, ok


def ideal_points(rays: Rays, reference_sensor: Reference, range_m) -> np.ndarray:
    """The noise-free points (M, 3), sensor frame, of the rays' hits inside the range.

    ``reference_sensor`` is the reference expressed in the sensor frame.
    """
    if isinstance(reference_sensor, Plane):
        t = ray_plane(rays, reference_sensor.normal, reference_sensor.offset)
    elif isinstance(reference_sensor, Sphere):
        t = ray_sphere(rays, reference_sensor.center, reference_sensor.radius)
    else:
        raise TypeError(f"not a reference object: {type(reference_sensor).__name__}")
    pts, ok = in_range(rays, t, range_m)
    return pts[ok]


def ideal_points_batch(rays: Rays, reference_carrier: Reference, T_sensor_carrier: np.ndarray,
                       range_m) -> tuple[np.ndarray, np.ndarray]:
    """Hits for K sensor poses at once: ``(points (K, N, 3), ok (K, N))``, sensor frames.

    ``reference_carrier`` is given in the frame that carries it (base or flange) and
    ``T_sensor_carrier`` (K, 4, 4) maps that frame into each sensor frame.
    """
    R = T_sensor_carrier[:, :3, :3]
    p = T_sensor_carrier[:, :3, 3]
    if isinstance(reference_carrier, Plane):
        n = R @ reference_carrier.normal
        t = ray_plane(rays, n, reference_carrier.offset + np.sum(n * p, axis=1))
    elif isinstance(reference_carrier, Sphere):
        c = R @ reference_carrier.center + p
        t = ray_sphere(rays, c, np.full(len(p), reference_carrier.radius))
    else:
        raise TypeError(f"not a reference object: {type(reference_carrier).__name__}")
    return in_range(rays, t, range_m)
