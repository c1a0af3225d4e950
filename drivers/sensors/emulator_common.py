"""What every sensor emulator shares: the measurement source and the faults it can inject.

A source is a callable ``source() -> (N, 3) points in the sensor frame, m`` (empty = nothing in
range): the simulated world (``SimWorld.measure`` bound to the current flange pose) or the
standalone ``default_source`` (the profile's fixed distance plus noise; a stripe is a slightly
tilted line across ``stripe_width_m``).
"""

from __future__ import annotations

import random
import threading
from typing import Callable, Iterable

import numpy as np

from cellcal.drivers.sensors.profile import SensorProfile

Source = Callable[[], np.ndarray]

#: timeout: no reply; garbage: noise bytes before the reply; cutoff: the reply's first half, then
#: silence; error: the device's error reply; out_of_range: the out-of-range marker.
FAULT_KINDS = ("timeout", "garbage", "cutoff", "error", "out_of_range")


def default_source(profile: SensorProfile, seed: int = 0) -> Source:
    """The profile's ``emulator.distance_m`` plus Gaussian noise (``noise_m``), seeded."""
    rng = np.random.default_rng(seed)
    em = profile.emulator
    lock = threading.Lock()

    def measure() -> np.ndarray:
        with lock:
            if profile.kind == "point":
                return np.array([[0.0, 0.0, em.distance_m + em.noise_m * rng.standard_normal()]])
            n = max(em.stripe_points, 1)
            x = np.linspace(-em.stripe_width_m / 2, em.stripe_width_m / 2, n)
            z = em.distance_m + 0.05 * x + em.noise_m * rng.standard_normal(n)
            return np.column_stack([x, np.zeros(n), z])

    return measure


class Faults:
    """Which reply gets which fault. ``inject(kind, count)`` queues faults for the next replies
    (deterministic, for tests); ``rates`` draws faults at random (seeded) when the queue is
    empty. ``served`` counts the faults actually applied. Thread-safe."""

    def __init__(self, rates: dict[str, float] | None = None, seed: int = 0):
        rates = dict(rates or {})
        for kind, rate in rates.items():
            if kind not in FAULT_KINDS:
                raise ValueError(f"unknown fault '{kind}' (known: {', '.join(FAULT_KINDS)})")
            if not 0 <= rate <= 1:
                raise ValueError(f"fault rate for '{kind}' must be within 0..1, got {rate}")
        if sum(rates.values()) > 1:
            raise ValueError("fault rates add up to more than 1")
        self.rates = rates
        self._rng = random.Random(seed)
        self._queue: list[str] = []
        self._lock = threading.Lock()
        self.served = {kind: 0 for kind in FAULT_KINDS}

    def inject(self, kind: str, count: int = 1) -> None:
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault '{kind}' (known: {', '.join(FAULT_KINDS)})")
        with self._lock:
            self._queue.extend([kind] * count)

    def inject_sequence(self, kinds: Iterable[str | None]) -> None:
        """Queue a fault (or ``None``: a good reply) for each of the next replies in turn."""
        with self._lock:
            self._queue.extend(k or "" for k in kinds)

    def clear(self) -> None:
        """Forget the queued faults (rates stay)."""
        with self._lock:
            self._queue.clear()

    def next(self) -> str | None:
        with self._lock:
            if self._queue:
                kind = self._queue.pop(0) or None
            else:
                kind, u = None, self._rng.random()
                for k, rate in self.rates.items():
                    if u < rate:
                        kind = k
                        break
                    u -= rate
            if kind:
                self.served[kind] += 1
            return kind


def parse_fault_rates(specs: Iterable[str]) -> dict[str, float]:
    """``["garbage:0.1", "timeout:0.05"]`` -> ``{"garbage": 0.1, "timeout": 0.05}``."""
    rates: dict[str, float] = {}
    for spec in specs:
        kind, _, rate = spec.partition(":")
        try:
            rates[kind] = float(rate) if rate else 0.1
        except ValueError:
            raise ValueError(f"fault '{spec}': expected KIND:RATE such as garbage:0.1") from None
    return rates


def garbage_bytes(rng: random.Random, n: int = 12) -> bytes:
    """Line noise that is no frame of any profile: no STX, CR or LF, no digits or signs."""
    alphabet = bytes(b for b in range(256) if b not in b"\x02\r\n+-0123456789%gM")
    return bytes(rng.choice(alphabet) for _ in range(n))
