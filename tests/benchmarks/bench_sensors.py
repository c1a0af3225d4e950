"""Read latency of every sensor profile through its emulator (pty or pymodbus server).

Prints, per profile, the median and worst time of one ``read_points`` (ms) over N reads, and the
same with a 10 % garbage-and-cutoff fault rate (each fault costs a resend). Run:
``.venv/bin/python tests/benchmarks/bench_sensors.py [N]``.
"""

import sys
import time

import numpy as np

from cellcal.drivers.sensors import Faults, list_profiles, make_sensor, start_emulator


def bench(name: str, n: int, rates: dict) -> tuple[float, float, int]:
    em = start_emulator(name, faults=Faults(rates, seed=1))
    s = make_sensor(em.profile, em.port)
    s.connect()
    times = []
    try:
        for _ in range(n):
            t0 = time.monotonic()
            s.read_points(2.0)
            times.append(time.monotonic() - t0)
    finally:
        s.close()
        em.stop()
    return float(np.median(times)) * 1e3, float(np.max(times)) * 1e3, s.bad_frames


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    print(f"{'profile':24s} {'median ms':>10s} {'max ms':>8s} | with faults: "
          f"{'median ms':>10s} {'max ms':>8s} {'bad':>4s}")
    for name in list_profiles():
        med, worst, _ = bench(name, n, {})
        fmed, fworst, bad = bench(name, n, {"garbage": 0.05, "cutoff": 0.05})
        print(f"{name:24s} {med:10.1f} {worst:8.1f} | {'':13s}{fmed:10.1f} {fworst:8.1f} {bad:4d}")


if __name__ == "__main__":
    main()
