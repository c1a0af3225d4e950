"""The device emulators written from the manuals refuse what the devices refuse, and the profiles
read them: Baumer partial reads, Dimetix cancelled measurements, Profiler 2 frames and two-step
read, RIFTEK parity and protocol switch, RS-485 local echo, ``cellcal sensor setup``."""

import os
import select
import socket
import time

import numpy as np
import pytest
from pymodbus.client import ModbusTcpClient

from cellcal.drivers.sensors import make_sensor, start_emulator
from cellcal.drivers.sensors.profile import load_profile
from cellcal.errors import DeviceErrorReply, DeviceTimeout
from cellcal.procedures.cli import main


def crc16(data: bytes) -> bytes:
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return bytes([crc & 0xFF, crc >> 8])


def rtu_exchange(port_url: str, pdu: bytes, want: int, timeout_s: float = 2.0) -> bytes:
    """Send one RTU frame (device 1) over the emulator's socket:// link, read ``want`` bytes."""
    host, port = port_url.removeprefix("socket://").rsplit(":", 1)
    frame = b"\x01" + pdu
    with socket.create_connection((host, int(port)), timeout=timeout_s) as s:
        s.sendall(frame + crc16(frame))
        out = b""
        deadline = time.monotonic() + timeout_s
        while len(out) < want and time.monotonic() < deadline:
            chunk = s.recv(want - len(out))
            if not chunk:
                break
            out += chunk
    return out


def point(d):
    return lambda: np.array([[0.0, 0.0, d]])


# Baumer OM -------------------------------------------------------------------------------

def test_baumer_refuses_a_partial_read_of_the_block_at_200():
    with start_emulator("baumer-om30-modbus", point(0.0697)) as em:
        reply = rtu_exchange(em.port, bytes.fromhex("04 00 C8 00 05"), 5)  # 200, count 5
        assert reply[:3] == bytes.fromhex("01 84 03") and reply[3:] == crc16(reply[:3])
        whole = rtu_exchange(em.port, bytes.fromhex("04 00 C8 00 0D"), 3 + 26 + 2)
        assert whole[:3] == bytes.fromhex("01 04 1A") and whole[-2:] == crc16(whole[:-2])
        distance = rtu_exchange(em.port, bytes.fromhex("04 00 CA 00 02"), 3 + 4 + 2)
        assert distance[:3] == bytes.fromhex("01 04 04")  # 202 alone, count 2, is allowed
        assert whole[7:11] == distance[3:7]
        assert em.reads_refused == 1


def test_a_baumer_profile_reading_part_of_the_block_gets_an_error_not_a_number(tmp_path):
    import yaml
    from cellcal.drivers.sensors.profile import PROFILES_DIR
    data = yaml.safe_load((PROFILES_DIR / "baumer-om30-modbus.yaml").read_text())
    data["protocol"]["count"] = 5  # what the profile read before it was checked
    path = tmp_path / "old.yaml"
    path.write_text(yaml.safe_dump(data))
    p = load_profile(path)
    with start_emulator(p, point(0.0697)) as em, make_sensor(p, em.port) as s:
        with pytest.raises(DeviceErrorReply, match="3: illegal data value"):
            s.read_points(1.0)


# Dimetix ---------------------------------------------------------------------------------

def pty_read(fd, done, timeout_s=10.0):
    """Bytes from the pty until ``done(bytes)`` (a whole reply): the reply decides, the
    generous time-out only ends a test whose reply never comes."""
    out, deadline = b"", time.monotonic() + timeout_s
    while not done(out) and (left := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select([fd], [], [], left)
        if ready:
            out += os.read(fd, 4096)
    return out


def pty_line(fd):
    """Up to and including the first CR LF."""
    return pty_read(fd, lambda b: b"\r\n" in b)


def pty_p2_frame(fd):
    """One Profiler 2 frame: STX, LEN, ..., 2 * LEN + 6 bytes in all."""
    return pty_read(fd, lambda b: len(b) >= 2 and len(b) >= 2 * b[1] + 6)


def test_dimetix_a_new_command_cancels_the_measurement():
    p = load_profile("dimetix-dls")
    # a measurement longer than the test: the stop/clear surely arrives while it runs
    with start_emulator(p, point(1.2345), measure_s=60.0) as em:
        fd = os.open(em.port, os.O_RDWR | os.O_NOCTTY)
        try:
            import tty
            tty.setraw(fd)
            os.write(fd, b"s0g\r\n")
            t_end = time.monotonic() + 10.0
            while not em.measuring:                      # the device took the command
                assert time.monotonic() < t_end, "the measurement never started"
                time.sleep(0.01)
            os.write(fd, b"s0c\r\n")  # stop/clear while measuring
            got = pty_line(fd)
            measuring = em.measuring
        finally:
            os.close(fd)
    # only the clear was answered; the measurement is gone, never to be answered
    assert got == b"g0?\r\n" and em.aborted == 1 and not measuring


def test_dimetix_driver_waits_for_a_slow_measurement_instead_of_resending():
    p = load_profile("dimetix-dls")
    with start_emulator(p, point(1.2345), measure_s=0.8) as em, make_sensor(p, em.port) as s:
        got = s.read_points(3.0)
    assert got[0, 2] == pytest.approx(1.2345) and s.requests == 1 and em.aborted == 0


def test_dimetix_resending_every_reply_timeout_never_completes_a_slow_measurement():
    p = load_profile("dimetix-dls")
    impatient = p.model_copy(update={"link": p.link.model_copy(
        update={"measurement_max_s": None})})  # what the driver did before the fix
    with start_emulator(p, point(1.2345), measure_s=0.8) as em, \
            make_sensor(impatient, em.port) as s:
        with pytest.raises(DeviceTimeout):
            s.read_points(1.5)
        assert s.requests >= 3 and em.aborted >= 2


def test_dimetix_module_id_is_in_the_command():
    p = load_profile("dimetix-dls")
    with start_emulator(p, point(2.0), device_id=3) as em:
        with make_sensor(p, em.port, device_id=3) as s:
            assert s.read_points(2.0)[0, 2] == pytest.approx(2.0)
        with make_sensor(p, em.port, device_id=0) as other:
            with pytest.raises(DeviceTimeout):
                other.read_points(0.5)


# SICK Profiler 2 ---------------------------------------------------------------------------

def test_profiler2_answers_the_manuals_address_request_with_the_manuals_reply():
    p = load_profile("sick-profiler2")
    x = np.linspace(-0.005, 0.005, 200)
    pts = np.column_stack([x, 0 * x, 0.001 + 0 * x])
    with start_emulator(p, lambda: pts, pace=False) as em:
        fd = os.open(em.port, os.O_RDWR | os.O_NOCTTY)
        try:
            import tty
            tty.setraw(fd)
            os.write(fd, bytes.fromhex("02 00 40 0B 03 4B"))
            assert pty_p2_frame(fd) == bytes.fromhex("02 02 40 0B 03 06 20 00 03 6C")
            os.write(fd, bytes.fromhex("02 03 00 02 03 06 20 04 7E 21 03 7F"))
            reply = pty_p2_frame(fd)
            os.write(fd, bytes.fromhex("02 00 40 0B 03 4C"))  # a wrong sum
            bad = pty_p2_frame(fd)
        finally:
            os.close(fd)
    assert reply[1] == 2 + 126 * 2 and len(reply) == 2 * reply[1] + 6
    assert reply[4:8] == bytes.fromhex("03 06 20 04")
    assert bad[1:4] == bytes.fromhex("00 E0 04")  # E004 checksum error, length 0


def test_profiler2_driver_reads_more_than_126_points_in_several_reads():
    p = load_profile("sick-profiler2")
    x = np.linspace(-0.005, 0.005, 300)
    pts = np.column_stack([x, 0 * x, 0.002 * np.sin(300 * x)])
    with start_emulator(p, lambda: pts) as em, make_sensor(p, em.port) as s:
        got = s.read_points(2.0)
        assert em.requests == 2 + 3  # address, header, 126 + 126 + 48 points
    np.testing.assert_allclose(got, pts, atol=1e-6)


# RIFTEK ----------------------------------------------------------------------------------

def test_riftek_answers_only_on_even_parity_and_only_after_modbus_is_on(capsys):
    p = load_profile("riftek-rf60x-modbus")
    with start_emulator(p, point(0.055)) as em:
        assert em.port.startswith("rfc2217://")
        with make_sensor(p, em.port) as s:  # 8E1, but the factory protocol is RIFTEK
            with pytest.raises(DeviceTimeout):
                s.read_points(0.6)
        assert main(["sensor", "setup", "--profile", "riftek-rf60x-modbus", "--port", em.port,
                     "--yes"]) == 0
        assert "3. done" in capsys.readouterr().out
        assert em.protocol == em.stored_protocol == 2
        with make_sensor(p, em.port) as s:
            assert s.read_points(1.0)[0, 2] == pytest.approx(0.055, abs=5e-5)
            assert s.read_identity() == {"model": "603", "firmware": "40", "serial": "19999"}
        no_parity = p.model_copy(update={"link": p.link.model_copy(update={"parity": "N"})})
        refused = em.refused_line
        with make_sensor(no_parity, em.port) as s:
            with pytest.raises(DeviceTimeout):
                s.read_points(0.6)
        assert em.refused_line > refused


def test_sensor_setup_asks_first_and_sends_nothing_when_declined(capsys):
    with start_emulator("riftek-rf60x-modbus", point(0.055)) as em:
        assert main(["sensor", "setup", "--profile", "riftek-rf60x-modbus",
                     "--port", em.port]) == 1  # not interactive, no --yes
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "--yes" in err
        assert em.protocol == 0  # still the RIFTEK protocol: nothing was sent
        assert main(["sensor", "read", "--profile", "riftek-rf60x-modbus", "--port", em.port,
                     "--timeout-s", "0.4"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "needs set-up first: cellcal sensor setup" in err
    assert main(["sensor", "setup", "--profile", "sick-od-mini", "--port", "/dev/null"]) == 0
    assert "no set-up steps" in capsys.readouterr().out


# RS-485 local echo -----------------------------------------------------------------------

@pytest.mark.parametrize("name", ["keyence-il-dlrs1a", "sick-od-mini", "sick-profiler2"])
def test_serial_local_echo_is_read_back_and_dropped(name):
    p = load_profile(name)
    echoing = p.model_copy(update={"link": p.link.model_copy(update={"local_echo": True})})
    lo, hi = p.range_m
    d = p.emulator.distance_m if p.kind == "stripe" else lo + 0.4 * (hi - lo)
    source = point(d) if p.kind == "point" else (
        lambda: np.array([[x, 0.0, d] for x in np.linspace(-0.004, 0.004, 10)]))
    with start_emulator(p, source, echo=True) as em, make_sensor(echoing, em.port) as s:
        got = s.read_points(1.5)
        assert len(got) and got[0, 2] == pytest.approx(d, abs=2e-6) and s.bad_frames == 0


def test_modbus_rtu_local_echo():
    p = load_profile("riftek-rf60x-modbus")
    echoing = p.model_copy(update={"link": p.link.model_copy(update={"local_echo": True})})
    with start_emulator(p, point(0.055), modbus=True, echo=True) as em:
        with make_sensor(echoing, em.port) as s:
            assert s.read_points(1.0)[0, 2] == pytest.approx(0.055, abs=5e-5)
            assert s.bad_frames == 0
        # (without handle_local_echo, pymodbus 3.16's RTU framer happens to skip the echoed
        # request on this link; the profile does not rely on that)


# Gocator, Baumer OX ------------------------------------------------------------------------

def test_gocator_answers_any_unit_id_and_refuses_unmapped_registers():
    p = load_profile("gocator-modbus")
    pts = np.array([[-0.01, 0, 0.1], [0.0, 0, 0.11], [0.01, 0, 0.12], [0.02, 0, 0.13]])
    with start_emulator(p, lambda: pts) as em:
        with make_sensor(p, em.port, device_id=9) as s:
            np.testing.assert_allclose(s.read_points(1.0), pts, atol=1e-6)
        host, port = em.port.rsplit(":", 1)
        c = ModbusTcpClient(host, port=int(port), timeout=1, retries=0)
        c.connect()
        try:
            assert c.read_holding_registers(200, count=2, device_id=1).isError()
            rr = c.read_input_registers(1012, count=3, device_id=1)  # ID 4: high, low, decision
            assert not rr.isError() and rr.registers == [0, 10000, 1]  # x of 3rd feature: 10 mm
            rr = c.read_input_registers(1024, count=3, device_id=1)  # ID 8: no 5th feature
            assert rr.registers == [0x8000, 0, 1 << 1]  # invalid value
        finally:
            c.close()


def test_baumer_ox_reads_and_identity():
    p = load_profile("baumer-ox-modbus")
    pts = np.array([[-0.01, 0, 0.1], [0.0, 0, 0.11], [0.01, 0, 0.12]])
    with start_emulator(p, lambda: pts) as em, make_sensor(p, em.port) as s:
        np.testing.assert_allclose(s.read_points(1.0), pts, atol=1e-7)
        assert s.read_identity()["vendor"] == "Baumer Electric AG"
        em.faults.inject("out_of_range")
        assert s.read_points(1.0).shape == (0, 3)


# Leuze ODSL, Micro-Epsilon optoNCDT 1420 -----------------------------------------------------

def test_leuze_manual_format_and_markers():
    from cellcal.drivers.sensors.decode import Saturated, ascii_request, decode_ascii_line
    p = load_profile("leuze-odsl30")
    assert ascii_request(p.protocol, 0) == b"*0m#" and ascii_request(p.protocol, 12) == b"*Cm#"
    assert decode_ascii_line(p, "*0123456" + "0", 0)[0, 2] == pytest.approx(12.3456)
    assert decode_ascii_line(p, "*06553500", 0).shape == (0, 3)   # no object (p.19)
    with pytest.raises(Saturated):
        decode_ascii_line(p, "*06500100", 0)                       # beyond 65000 mm
    with start_emulator(p, point(1.2345), device_id=12) as em:
        with make_sensor(p, em.port, device_id=12) as s:
            assert s.read_points(1.0)[0, 2] == pytest.approx(1.2345, abs=1e-4)
        with make_sensor(p, em.port, device_id=0) as other:  # another address: silent
            with pytest.raises(DeviceTimeout):
                other.read_points(0.4)


def test_optoncdt1420_value_bytes_and_formula():
    from cellcal.drivers.sensors.decode import decode_me_value, me_values
    p = load_profile("me-optoncdt1420")
    x = 32760  # L 00 111000, M 01 111111, H 10 000111
    data = bytes([0b00111000, 0b01111111, 0b10000111])
    assert me_values(b"\x81" + data)[:2] == ([x], b"")  # a stray H-byte first is skipped
    d_mm = (102 / 65520 * x - 1) * 10 / 100  # §7.5.2.1, MR = 10 mm
    assert decode_me_value(p, x)[0, 2] == pytest.approx(0.020 + d_mm / 1000)
    assert decode_me_value(p, 643)[0, 2] == pytest.approx(0.020, abs=2e-6)  # start of range
    assert decode_me_value(p, 262075).shape == (0, 3)


def test_optoncdt1420_stream_read_no_target_error_and_noise():
    from cellcal.drivers.sensors.emulator_common import Faults
    p = load_profile("me-optoncdt1420")
    state = {"points": np.array([[0, 0, 0.0251]]), "fail": False}

    def source():
        if state["fail"]:
            raise RuntimeError("no pose yet")
        return state["points"]
    with start_emulator(p, source) as em, make_sensor(p, em.port) as s:
        assert s.read_points(1.0)[0, 2] == pytest.approx(0.0251, abs=1e-6)
        state["points"] = np.zeros((0, 3))
        assert s.read_points(1.0).shape == (0, 3)
        state["fail"] = True
        with pytest.raises(DeviceErrorReply, match="262076"):
            s.read_points(1.0)
        state["fail"], state["points"] = False, np.array([[0, 0, 0.0251]])
        em.faults.rates = {"cutoff": 1.0}
        with pytest.raises(DeviceTimeout, match="bad frame"):
            s.read_points(0.3)
        em.faults.rates = {}
        assert s.read_points(1.0)[0, 2] == pytest.approx(0.0251, abs=1e-6)
    assert isinstance(em.faults, Faults)
