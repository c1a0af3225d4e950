"""Averaging per pose: outliers rejected by MAD, spread kept, out of range when mostly empty."""

import numpy as np
import pytest

from cellcal.drivers.sensors.averaging import AveragingSensor, average_reads


def pt(d):
    return np.array([[0.0, 0.0, d]])


def test_point_average_rejects_a_spike_and_keeps_spread():
    rng = np.random.default_rng(3)
    d = 0.1 + 1e-5 * rng.standard_normal(9)
    reads = [pt(v) for v in d] + [pt(0.13)]
    avg = average_reads(reads, "point")
    assert avg.rejected == 1 and avg.used == 9 and avg.reads == 10
    assert avg.points[0, 2] == pytest.approx(d.mean(), abs=1e-12)
    assert avg.spread_m == pytest.approx(np.std(d, ddof=1), rel=1e-9)
    assert avg.to_extra()["spread_m"] == pytest.approx(avg.spread_m)


def test_mostly_empty_is_no_point_and_few_empties_are_ignored():
    assert average_reads([pt(0.1), np.zeros((0, 3)), np.zeros((0, 3))], "point").points.shape == (0, 3)
    avg = average_reads([pt(0.1), pt(0.1), np.zeros((0, 3))], "point")
    assert avg.points[0, 2] == pytest.approx(0.1) and avg.empty == 1


def test_quantised_identical_reads_do_not_reject_each_other():
    avg = average_reads([pt(0.07)] * 5 + [pt(0.070001)], "point")
    assert avg.rejected == 0 and avg.used == 6


def test_stripe_average_point_by_point():
    rng = np.random.default_rng(1)
    x = np.linspace(-0.02, 0.02, 50)
    base = np.column_stack([x, np.zeros(50), 0.2 + 0.1 * x])
    reads = [base + np.column_stack([np.zeros(50), np.zeros(50), 5e-6 * rng.standard_normal(50)])
             for _ in range(6)]
    spiky = base.copy()
    spiky[:, 2] += 0.003
    short = base[:40]
    avg = average_reads(reads + [spiky, short], "stripe")
    assert avg.used == 6 and avg.rejected == 2
    np.testing.assert_allclose(avg.points, np.mean(reads, axis=0), atol=1e-12)
    assert 2e-6 < avg.spread_m < 1e-5


class CountingSensor:
    name, kind = "fake", "point"

    def __init__(self):
        self.calls = 0

    def connect(self):
        pass

    def close(self):
        pass

    def read_points(self, timeout_s):
        self.calls += 1
        return pt(0.1 + 1e-6 * self.calls)


def test_averaging_sensor_reads_n_times_and_keeps_last():
    inner = CountingSensor()
    s = AveragingSensor(inner, 4)
    got = s.read_points(0.5)
    assert inner.calls == 4
    assert got[0, 2] == pytest.approx(0.1 + 2.5e-6)
    assert s.last.reads == 4 and s.last.spread_m > 0
