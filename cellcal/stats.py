"""Order statistics and row picks without numpy's extras: ``np.median`` imports ``numpy.ma`` on first use
(about 50 ms at start-up), which a one-shot ``cellcal solve`` pays for every run."""

from __future__ import annotations

import numpy as np


def median(a, axis: int | None = None):
    """The median of finite values (``axis`` None: of all), as ``np.median`` gives it; nan
    for an empty input."""
    a = np.asarray(a, dtype=float)
    if axis is None:
        a, axis = a.reshape(-1), 0
    n = a.shape[axis]
    if n == 0:
        return np.full(np.delete(a.shape, axis), np.nan) if a.ndim > 1 else float("nan")
    k = n // 2
    if n % 2:
        return np.partition(a, k, axis=axis).take(k, axis=axis)
    part = np.partition(a, [k - 1, k], axis=axis)
    return (part.take(k - 1, axis=axis) + part.take(k, axis=axis)) / 2


def spread_rows(n: int, k: int) -> np.ndarray:
    """At most ``k`` row indices spread evenly over ``n`` (sorted, distinct; no ``np.unique``,
    which imports ``numpy.ma`` too)."""
    return np.arange(n) if n <= k else np.linspace(0, n - 1, k).round().astype(int)
