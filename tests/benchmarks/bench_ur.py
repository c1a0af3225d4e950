"""Figures of the UR driver against the emulator (real ur_rtde client): connect time, the RTDE
rate the client receives, the emulator's CPU use (idle, and streaming to a connected driver),
and a 20-pose move-and-read cycle at sped-up motion.

Run: ``.venv/bin/python tests/benchmarks/bench_ur.py`` (about 20 s).
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np

from cellcal.drivers.ur.emu_client import EmulatorControl, EmulatorProcess
from cellcal.drivers.ur.robot import UrRobot
from cellcal.geometry import Pose

HOST = "127.0.91.1"


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_share(pid: int, seconds: float) -> float:
    c0, t0 = cpu_seconds(pid), time.monotonic()
    time.sleep(seconds)
    return (cpu_seconds(pid) - c0) / (time.monotonic() - t0)


def received_rate(robot: UrRobot, seconds: float) -> tuple[float, float]:
    """(distinct packets per wall second seen by the client, emulator time per wall time)."""
    rcv = robot._rcv
    stamps = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        ts = rcv.getTimestamp()
        if not stamps or ts != stamps[-1]:
            stamps.append(ts)
        time.sleep(0.0002)
    wall = time.monotonic() - t0
    return len(stamps) / wall, (stamps[-1] - stamps[0]) / wall


def main() -> None:
    with EmulatorProcess(HOST, speedup=1.0) as emu:
        idle = cpu_share(emu.pid, 3.0)
        times = []
        for _ in range(3):
            robot = UrRobot(HOST)
            t0 = time.monotonic()
            robot.connect()
            times.append(time.monotonic() - t0)
            robot.close()
        robot = UrRobot(HOST)
        robot.connect()
        try:
            busy = cpu_share(emu.pid, 2.0)
            rate, clock = received_rate(robot, 2.0)
        finally:
            robot.close()
    print(f"connect (dashboard + RTDE receive + control, script upload): "
          f"median {statistics.median(times) * 1e3:.0f} ms of {len(times)}")
    print(f"RTDE rate received by the client: {rate:.0f} packets/s "
          f"(emulator clock {clock:.3f} x wall; 500 Hz nominal)")
    print(f"emulator CPU: idle {idle * 100:.1f} % of a core, "
          f"streaming to one driver (2 RTDE sessions, 500 Hz) {busy * 100:.1f} %")

    speedup = 20.0
    with EmulatorProcess(HOST, speedup=speedup) as emu:
        robot = UrRobot(HOST)
        robot.connect()
        try:
            start = robot.read_state().T_base_flange
            rng = np.random.default_rng(0)
            poses = [Pose(start.R @ Pose.exp([0, 0, 0, *rng.uniform(-0.15, 0.15, 3)]).R,
                          start.t + rng.uniform(-0.04, 0.04, 3)) for _ in range(20)]
            worst = 0.0
            t0 = time.monotonic()
            for T in poses:
                robot.move_l(T, 0.1, 0.5)
                state = robot.read_state()
                worst = max(worst, state.T_base_flange.distance_to(T)[0])
            cycle = time.monotonic() - t0
            sim = EmulatorControl(HOST).truth()["sim_time"]
            robot.move_l(start, 0.1, 0.5)
        finally:
            robot.close()
    print(f"20-pose move_l + read_state cycle at speedup {speedup:g} (0.1 m/s, 0.5 m/s^2): "
          f"{cycle:.2f} s, {cycle / 20 * 1e3:.0f} ms per pose; worst position error "
          f"{worst * 1e3:.4f} mm (emulator clock at {sim:.1f} s)")


if __name__ == "__main__":
    main()
