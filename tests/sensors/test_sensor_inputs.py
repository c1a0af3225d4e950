"""What an outside audit of the device layer found: readings outside the measuring range taken
as valid, device ids and ports the drivers sent or opened without a check, and failures that
did not say why."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from cellcal.drivers.sensors import make_sensor, start_emulator
from cellcal.drivers.sensors.profile import load_profile
from cellcal.errors import ConfigError, ConnectionLost
from cellcal.procedures.cli import main


def point(d):
    return lambda: np.array([[0.0, 0.0, d]])


@pytest.mark.parametrize("distance_m, seen", [(0.040, False), (0.015, False), (0.0195, False),
                                              (0.0305, False), (0.025, True), (0.0205, True)])
def test_the_optoncdt_1420_gives_no_point_outside_its_measuring_range(distance_m, seen):
    """A target 10 mm beyond the end read 30.1 mm, 5 mm before the start 19.9 mm (the start and
    end reserves were inside the profile's range)."""
    profile = load_profile("me-optoncdt1420")
    with start_emulator(profile, point(distance_m)) as em:
        sensor = make_sensor(profile, em.port)
        try:
            pts = sensor.read_points(2.0)
        finally:
            sensor.close()
    if seen:
        assert pts.shape == (1, 3) and pts[0, 2] == pytest.approx(distance_m, abs=2e-5)
    else:
        assert len(pts) == 0 and sensor.out_of_range == 1


@pytest.mark.parametrize("profile, device_id, allowed", [
    ("gocator-modbus", -1, "0..255"), ("baumer-om30-modbus", 0, "1..247"),
    ("baumer-om30-modbus", 248, "1..247"), ("keyence-il-dlrs1a", 99, "1..15")])
def test_a_device_id_outside_the_profiles_is_refused(profile, device_id, allowed, capsys):
    with pytest.raises(ConfigError, match=f"device id {device_id} outside {allowed}"):
        make_sensor(load_profile(profile), "127.0.0.1:1", device_id)
    assert main(["emulate", "sensor", "--profile", profile, "--device-id", str(device_id)]) == 2
    err = capsys.readouterr().err
    assert f"--device-id {device_id} outside {allowed}" in err and "listen" not in err


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("port, why", [
    (None, "Connection refused"), ("127.0.0.1:99999", "a TCP port is 1..65535"),
    ("/dev/ttyUSB0", "port is host:port"), ("socket://127.0.0.1:502", "port is host:port")])
def test_a_modbus_tcp_link_that_cannot_open_says_why(port, why):
    port = port or f"127.0.0.1:{_closed_port()}"
    sensor = make_sensor(load_profile("gocator-modbus"), port)
    with pytest.raises(ConnectionLost, match=why):
        sensor.connect()


def test_a_network_serial_port_without_its_number_is_named(capsys):
    assert main(["sensor", "read", "--profile", "keyence-il-dlrs1a", "--port",
                 "socket://127.0.0.1"]) == 2
    err = capsys.readouterr().err
    assert "the port number is missing" in err and "NoneType" not in err


@pytest.mark.parametrize("option", [["--timeout-s", "nan"], ["--timeout-s", "inf"]])
def test_a_timeout_that_is_no_number_is_refused(option, capsys):
    assert main(["sensor", "read", "--profile", "keyence-il-dlrs1a", "--port", "/dev/null",
                 *option]) == 2
    assert "--timeout-s > 0" in capsys.readouterr().err


def test_the_emulator_refuses_an_infinite_distance_and_takes_a_profilers_negative_one(capsys):
    assert main(["emulate", "sensor", "--profile", "me-optoncdt1420", "--distance-m", "inf"]) == 2
    assert "a finite distance above 0 m" in capsys.readouterr().err
    profile = load_profile("sick-profiler2")          # readings centred on its range
    with start_emulator(profile, lambda: np.array([[0.0, 0.0, -0.0105]])) as em:
        sensor = make_sensor(profile, em.port)
        try:
            pts = sensor.read_points(2.0)
        finally:
            sensor.close()
    assert len(pts) and np.median(pts[:, 2]) == pytest.approx(-0.0105, abs=5e-4)


def test_a_no_target_reading_is_counted():
    profile = load_profile("panasonic-hl-g1")
    with start_emulator(profile, point(0.5)) as em:            # far beyond its range
        sensor = make_sensor(profile, em.port)
        try:
            assert len(sensor.read_points(2.0)) == 0
        finally:
            sensor.close()
    assert sensor.no_target == 1 and sensor.out_of_range == 0


def test_an_error_fault_a_device_cannot_send_is_refused(capsys):
    """The Leuze ODSL 30 has no error reply in its manual: ``--fault error:1`` served normal
    readings, and the fault was counted as served."""
    assert main(["emulate", "sensor", "--profile", "leuze-odsl30", "--fault", "error:1"]) == 2
    assert "has no error reply to inject" in capsys.readouterr().err


def test_a_reply_without_the_asked_amplifier_says_so():
    """A one-amplifier Keyence asked for amplifier 2 said only "no valid reply (4 bad frames so
    far)": the reason the frames were thrown away is named."""
    from cellcal.errors import DeviceTimeout
    profile = load_profile("keyence-il-dlrs1a")
    with start_emulator(profile, point(0.005)) as em:
        sensor = make_sensor(profile, em.port, 2)
        try:
            with pytest.raises(DeviceTimeout, match=r"the last: reply .* has 1 field\(s\), no "
                                                    r"field 2"):
                sensor.read_points(0.5)
        finally:
            sensor.close()
