"""The Keyence DL-RS1A, Panasonic HL-G1 and SICK OD Mini Pro emulators, written from their
manuals: the manuals' literal request bytes are answered as the manuals show, the real serial
driver (and ``cellcal sensor read``) reads a known distance, and error replies, no target and
out-of-range readings map to the driver's error or to no point."""

import json
import os
import select
import time
import tty

import numpy as np
import pytest

from cellcal.drivers.sensors import make_sensor, start_emulator
from cellcal.drivers.sensors.decode import BadFrame, decode_ascii_line
from cellcal.drivers.sensors.profile import load_profile
from cellcal.errors import DeviceErrorReply
from cellcal.procedures.cli import main


def point(d_m):
    return lambda: np.array([[0.0, 0.0, d_m]])


def nothing():
    return np.zeros((0, 3))


class Raw:
    """The pty seen from the host side: write request bytes, read until a whole reply."""

    def __init__(self, port):
        self.fd = os.open(port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.fd)

    def ask(self, request: bytes, done, timeout_s: float = 10.0) -> bytes:
        """Send ``request``; bytes until ``done(bytes)``: the reply decides, the generous
        time-out only ends a test whose reply never comes."""
        os.write(self.fd, request)
        out, deadline = b"", time.monotonic() + timeout_s
        while not done(out) and (left := deadline - time.monotonic()) > 0:
            if select.select([self.fd], [], [], left)[0]:
                out += os.read(self.fd, 4096)
        return out

    def close(self):
        os.close(self.fd)


def line_end(end: bytes):
    return lambda b: b.endswith(end)


def six_bytes(b):
    return len(b) >= 6


def cli_read_mm(capsys, profile, port, *extra):
    assert main(["sensor", "read", "--profile", profile, "--port", port, "--json",
                 *extra]) == 0
    readings = json.loads(capsys.readouterr().out)["readings"]
    return [[z * 1e3 for _, _, z in r["points"]] for r in readings]


# Keyence IL via DL-RS1A ------------------------------------------------------------------------

def test_keyence_m0_answers_one_field_per_amplifier_to_cr_lf_and_to_cr():
    # three amplifiers, ID 01 faces the world at 64.433 mm: -0.567 mm from the IL-065's 65 mm
    with start_emulator("keyence-il-dlrs1a", point(0.064433), device_id=2, channels=3,
                        pace=False) as em:
        raw = Raw(em.port)
        try:
            crlf = raw.ask(b"M0\r\n", line_end(b"\r\n"))
            cr = raw.ask(b"M0\r", line_end(b"\r\n"))
            ms = raw.ask(b"MS\r\n", line_end(b"\r\n"))
        finally:
            raw.close()
    assert crlf == cr == b"M0,+01.000,-00.567,+03.000\r\n"
    assert ms == b"MS,00,+01.000,00,-00.567,00,+03.000\r\n"


def test_keyence_error_responses_name_the_command_received():
    with start_emulator("keyence-il-dlrs1a", point(0.07), pace=False) as em:
        raw = Raw(em.port)
        try:
            invalid = raw.ask(b"M9\r\n", line_end(b"\r\n"))
            params = raw.ask(b"M0,01\r\n", line_end(b"\r\n"))
            no_id = raw.ask(b"SR,01,136\r\n", line_end(b"\r\n"))  # the manual's example
        finally:
            raw.close()
        assert em.requests == 0  # none of them was a measurement
    assert invalid == b"ER,M9,00\r\n"
    assert params == b"ER,M0,21\r\n"
    assert no_id == b"ER,SR,65\r\n"  # one amplifier: ID 00 only


@pytest.mark.parametrize("profile, distance_m", [("keyence-il-dlrs1a", 0.071234),
                                                 ("panasonic-hl-g1", 0.0312345)])
def test_driver_and_cli_read_a_known_distance(capsys, profile, distance_m):
    with start_emulator(profile, point(distance_m)) as em:
        assert cli_read_mm(capsys, profile, em.port) == [[pytest.approx(distance_m * 1e3)]]
        with make_sensor(load_profile(profile), em.port) as s:
            assert s.read_points(1.0)[0, 2] == pytest.approx(distance_m, abs=1e-9)


def test_keyence_out_of_range_is_no_point_and_a_failing_amplifier_is_an_error():
    state = {"source": point(0.2)}  # beyond the IL-065's 105 mm
    p = load_profile("keyence-il-dlrs1a")
    with start_emulator(p, lambda: state["source"]()) as em, make_sensor(p, em.port) as s:
        assert s.read_points(1.0).shape == (0, 3) and s.saturated == 1
        state["source"] = nothing
        assert s.read_points(1.0).shape == (0, 3) and s.saturated == 2

        def broken():
            raise RuntimeError("no pose yet")
        state["source"] = broken
        with pytest.raises(DeviceErrorReply, match="amplifier reports an error"):
            s.read_points(1.0)
        assert em.source_errors


def test_keyence_number_format_per_model():
    from cellcal.drivers.sensors.device_keyence_il import amplifier_error, reading
    assert reading(1.2344, 3) == "+01.234" and reading(-0.567, 3) == "-00.567"
    assert reading(12.3456, 2) == "+012.35" and reading(-123.45, 1) == "-0123.5"
    assert reading(150.0, 3) == "+99.999" and reading(-150.0, 3) == "-99.999"
    assert reading(None, 2) == "+999.99"
    assert amplifier_error(3) == "+EE.EEE" and amplifier_error(1) == "+EEEE.E"
    # the profile is for the IL-030/065/100 format: an IL-300's reading is not a number of it
    p = load_profile("keyence-il-dlrs1a")
    with pytest.raises(BadFrame):
        decode_ascii_line(p, "M0," + reading(12.3456, 2), 1)


# Panasonic HL-G1 ---------------------------------------------------------------------------

def xor_hex(text: str) -> str:
    out = 0
    for c in text.encode():
        out ^= c
    return f"{out:02X}"


def test_hlg1_answers_the_manuals_rmd_example():
    # station 03, -12.3456 mm (p.94 / p.4-10): an HL-G112 (120 mm) sees a target at 107.6544 mm
    with start_emulator("panasonic-hl-g1", point(0.1076544), device_id=3, model="HL-G112",
                        pace=False) as em:
        raw = Raw(em.port)
        try:
            reply = raw.ask(b"%03#RMD**\r", line_end(b"\r"))
        finally:
            raw.close()
    assert reply == b"%03$RMD-0123456**\r"


def test_hlg1_bcc_is_checked_and_sent_when_the_request_carries_one():
    p = load_profile("panasonic-hl-g1")
    with start_emulator(p, point(0.0325), pace=False) as em:
        raw = Raw(em.port)
        try:
            wildcard = raw.ask(b"%01#RMD**\r", line_end(b"\r"))
            good = raw.ask(f"%01#RMD{xor_hex('%01#RMD')}\r".encode(), line_end(b"\r"))
            bad = raw.ask(b"%01#RMD00\r", line_end(b"\r"))
            undefined = raw.ask(b"%01#RXX**\r", line_end(b"\r"))
        finally:
            raw.close()
        assert em.bcc_errors == 1
    assert wildcard == b"%01$RMD+0025000**\r"  # sensor-protocols.md's example: 2.5 mm
    assert good == f"%01$RMD+0025000{xor_hex('%01$RMD+0025000')}\r".encode()
    assert decode_ascii_line(p, good.decode().rstrip("\r"), 1)[0, 2] == pytest.approx(0.0325)
    assert bad == f"%01!04{xor_hex('%01!04')}\r".encode()
    assert undefined == b"%01!01**\r"


@pytest.mark.parametrize("name, beyond_m, good_m, reply", [
    ("panasonic-hl-g1", 0.040, 0.029, "22: execution error"),  # beyond the HL-G103's 30 +/- 5
    ("sick-od-mini", 0.060, 0.030, "0x05: command error"),      # beyond 35 +/- 15 mm
])
def test_no_target_is_no_point_and_an_error_reply_names_its_code(name, beyond_m, good_m, reply):
    state = {"source": nothing}
    p = load_profile(name)
    with start_emulator(p, lambda: state["source"]()) as em, make_sensor(p, em.port) as s:
        assert s.read_points(1.0).shape == (0, 3)
        state["source"] = point(beyond_m)               # the alarm value: out of range
        assert s.read_points(1.0).shape == (0, 3)
        state["source"] = point(good_m)
        em.faults.inject("error")
        with pytest.raises(DeviceErrorReply, match=reply):
            s.read_points(1.0)
        assert s.read_points(1.0)[0, 2] == pytest.approx(good_m)


# SICK OD Mini Pro ----------------------------------------------------------------------------

def test_od_mini_answers_the_manuals_request_bytes():
    # 36.234 mm: +1234 um from the B035's 35 mm centre = 04 D2; BCC 06 ^ 04 ^ D2 = D0
    with start_emulator("sick-od-mini", point(0.036234), pace=False) as em:
        raw = Raw(em.port)
        try:
            value = raw.ask(bytes.fromhex("02 43 B0 01 03 F2"), six_bytes)
            status = raw.ask(bytes.fromhex("02 43 B0 02 03 F1"), six_bytes)
            bad_bcc = raw.ask(bytes.fromhex("02 43 B0 01 03 F3"), six_bytes)
            bad_cmd = raw.ask(bytes.fromhex("02 58 B0 01 03 E9"), six_bytes)  # 'X'
        finally:
            raw.close()
    assert value == bytes.fromhex("02 06 04 D2 03 D0")
    assert status == bytes.fromhex("02 06 00 00 03 06")  # output off
    assert bad_bcc == bytes.fromhex("02 15 04 00 03 11")  # NAK, 04H BCC invalid
    assert bad_cmd == bytes.fromhex("02 15 05 00 03 10")  # NAK, 05H invalid command


def test_od_mini_driver_and_cli_read_known_distances_either_side_of_the_centre(capsys):
    state = {"d": 0.033}
    with start_emulator("sick-od-mini", lambda: point(state["d"])()) as em:
        assert cli_read_mm(capsys, "sick-od-mini", em.port) == [[pytest.approx(33.0)]]
        with make_sensor(load_profile("sick-od-mini"), em.port) as s:
            state["d"] = 0.048765
            assert s.read_points(1.0)[0, 2] == pytest.approx(0.048765, abs=1e-9)


# the contract --------------------------------------------------------------------------------

@pytest.mark.parametrize("name, module", [
    ("keyence-il-dlrs1a", "device_keyence_il"), ("panasonic-hl-g1", "device_panasonic_hlg1"),
    ("sick-od-mini", "device_sick_odmini")])
def test_the_emulator_is_the_manuals_and_reads_nothing_of_the_profiles_protocol(name, module):
    import ast
    import importlib
    from cellcal.drivers.sensors import device_emulator_class
    p = load_profile(name)
    cls = device_emulator_class(p.emulator.device)
    assert cls.__module__ == f"cellcal.drivers.sensors.{module}"
    source = open(importlib.import_module(cls.__module__).__file__).read()
    imported = {n.module for n in ast.walk(ast.parse(source)) if isinstance(n, ast.ImportFrom)}
    assert not imported & {"cellcal.drivers.sensors.encode", "cellcal.drivers.sensors.decode"}
    assert "profile.protocol" not in source and "_template" not in source
