"""An emulated real cell: the UR controller emulator and the cell's sensor profile emulated over
one simulated world, at the addresses the cell file gives (``robot.host``, ``sensor.port``).

The UR emulator runs as its own process (``cellcal.drivers.ur.emulator --cell CELL``; its world
settles the true flange pose with the cell's repeatability). The sensor emulator runs in this
process and measures the simulated world (``SimWorld`` of the same cell: the ``simulation``
section is the truth, or the stored values when there is none) at the emulator's *true* flange
pose, read over the emulator's dashboard control channel at every request. So a sensor reading
follows the emulated arm, and ``cellcal calibrate --config CELL`` with the cell's real drivers
runs the whole real path (ur_rtde, pymodbus / pyserial).

``sensor.port``: Modbus TCP ``host:port``; Modbus RTU and serial profiles ``socket://host:port``
(a serial device server; pyserial opens the URL). A local device path (``/dev/ttyUSB0``) cannot
be emulated at that path: a ``ConfigError`` says so.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from cellcal.config import CellConfig, load_cell
from cellcal.errors import ConfigError, DeviceError
from cellcal.geometry import Pose

#: the UR emulator's start joints when the cell gives its home as a flange pose (rad)
DEFAULT_Q = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]


@dataclass
class WorldAtTrueFlange:
    """The sensor emulator's source: the world seen from the UR emulator's true flange pose."""

    world: object     # cellcal.drivers.sim.world.SimWorld
    control: object   # cellcal.drivers.ur.emu_client.EmulatorControl

    def __call__(self) -> np.ndarray:
        flange = Pose.from_ur(self.control.truth()["flange_true"])
        return self.world.measure(flange)


def sensor_listen_address(cell: CellConfig, path: str) -> tuple[str, int]:
    """(host, port) the sensor emulator listens on, from ``sensor.port`` of the cell."""
    port = cell.sensor.port or ""
    text = port.removeprefix("tcp://").removeprefix("socket://")
    if cell.sensor.driver == "serial" and not port.startswith("socket://"):
        raise ConfigError(path, "sensor.port",
                          f"'{port}' is a local serial device, which cannot be emulated at that "
                          "path: give the sensor as a serial device server, "
                          "socket://127.0.0.1:PORT")
    host, _, num = text.rpartition(":")
    try:
        number = int(num)
        ipaddress.ip_address(host)
    except ValueError:
        raise ConfigError(path, "sensor.port", f"'{port}': expected HOST:PORT with a numeric "
                                               "loopback address, e.g. 127.0.0.1:15020") from None
    if not 1 <= number <= 65535:
        raise ConfigError(path, "sensor.port", f"port {number} is outside 1..65535")
    return host, number


def check_emulatable(cell: CellConfig, path: str) -> None:
    """An emulated cell needs the real drivers: ``robot.driver: ur`` with a loopback host and a
    serial or Modbus sensor with a profile and a port."""
    if cell.robot.driver != "ur":
        raise ConfigError(path, "robot.driver", "an emulated cell emulates the real UR driver: "
                                                "set robot.driver: ur and robot.host")
    if cell.sensor.driver == "sim":
        raise ConfigError(path, "sensor.driver", "an emulated cell emulates the sensor's "
                                                 "profile: set sensor.driver (serial or modbus), "
                                                 "sensor.profile and sensor.port")
    try:
        loop = ipaddress.ip_address(cell.robot.host).is_loopback
    except ValueError:
        loop = False
    if not loop:
        raise ConfigError(path, "robot.host", f"'{cell.robot.host}' is not a loopback address "
                                              "(127.x.y.z): the emulator only listens on loopback")


class EmulatedCellRunner:
    """Both emulators of a cell file. ``start()`` (raises ``ConfigError`` / ``DeviceError``),
    ``stop()``; ``.sensor_port`` and ``.ur_banner`` say where they listen."""

    def __init__(self, config_path: str | Path, speedup: float = 1.0, seed: Optional[int] = None):
        self.path = str(config_path)
        self.cell = load_cell(self.path)
        check_emulatable(self.cell, self.path)
        self.speedup, self.seed = float(speedup), seed
        self.ur = None
        self.sensor = None
        self.sensor_port = ""
        self.ur_banner = ""

    def start(self, timeout_s: float = 20.0) -> "EmulatedCellRunner":
        from cellcal.drivers.sensors import start_emulator  # noqa: PLC0415
        from cellcal.drivers.sensors.profile import load_profile  # noqa: PLC0415
        from cellcal.drivers.sim.world import SimWorld  # noqa: PLC0415
        from cellcal.drivers.ur.emu_client import EmulatorControl, EmulatorProcess  # noqa: PLC0415

        cell = self.cell
        host, port = sensor_listen_address(cell, self.path)
        profile = load_profile(cell.sensor.profile)
        control = EmulatorControl(cell.robot.host)
        source = WorldAtTrueFlange(SimWorld.from_cell(cell, seed=self.seed), control)
        options = {"device_id": cell.sensor.device_id, "host": host, "port": port}
        if profile.link.transport == "serial":
            options["link"] = "tcp"
        try:
            self.sensor = start_emulator(profile, source, **options)
        except (OSError, RuntimeError) as e:
            raise DeviceError(f"sensor emulator on {host}:{port}",
                              f"cannot listen: {getattr(e, 'strerror', None) or e}") from None
        self.sensor_port = str(self.sensor.port)
        q_start = cell.home.q if cell.home.q is not None else DEFAULT_Q
        args = ["--cell", self.path, "--q-start", *[repr(float(q)) for q in q_start]]
        if self.seed is not None:
            args += ["--seed", str(self.seed)]
        try:
            self.ur = EmulatorProcess(cell.robot.host, cell.robot.model, self.speedup,
                                      extra_args=args).start(timeout_s)
        except BaseException:
            self.stop()
            raise
        self.ur_banner = self.ur.banner
        return self

    def stop(self) -> str:
        """Stop both emulators; what the sensor's served, in words ("" when it never ran)."""
        said = ""
        if self.ur is not None:
            self.ur.stop()
            self.ur = None
        if self.sensor is not None:
            self.sensor.stop()
            said = f"the sensor emulator served {self.sensor.requests} request(s)"
            self.sensor = None
        return said
