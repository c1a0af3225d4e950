"""Every example the manuals print, as literal bytes/text, checked with this file's own arithmetic
(struct, XOR, CRC written here) against the profiles' fields and through the drivers' decoders.

A profile change that breaks a manual fact (word order, count, parity, frame length, scaling,
codes) fails here without relying on the profile's own decoding rules: the expected values come
from the manual and from the arithmetic below, never from ``decode``/``encode``.
"""

import struct

import numpy as np
import pytest

from cellcal.drivers.sensors.decode import (BadFrame, ReplyError, Saturated, decode_ascii_line,
                                            decode_measurement_registers, decode_point_registers,
                                            p2_address_request, p2_check, p2_decode_address,
                                            p2_decode_read, p2_points, p2_read_request)
from cellcal.drivers.sensors.profile import load_profile


def xor_sum(data: bytes) -> int:
    out = 0
    for b in data:
        out ^= b
    return out


def frame_ok(frame: bytes) -> bool:
    """Profiler 2 (§8.1.3): 2*LEN + 6 bytes, ETX second to last, XOR of LEN..DATA last."""
    return (len(frame) == 2 * frame[1] + 6 and frame[0] == 0x02 and frame[-2] == 0x03
            and xor_sum(frame[1:-2]) == frame[-1])


# Baumer OM20/OM30 (Modbus manual V1) ---------------------------------------------------------

def test_baumer_distance_example_p23():
    p = load_profile("baumer-om30-modbus")
    lo, hi = 0x7C37, 0x428B  # 202 = 7C37, 203 = 428B: evaluated as 42 8B 7C 37
    (mm,) = struct.unpack(">f", bytes.fromhex("428B7C37"))
    assert mm == pytest.approx(69.743, abs=5e-4)
    block = [0, 0, lo, hi] + [0] * 9
    assert decode_point_registers(p, block)[0, 2] == pytest.approx(mm / 1000, abs=1e-9)
    assert decode_point_registers(p, [0, 0, hi, lo] + [0] * 9)[0, 2] != pytest.approx(mm / 1000)


def test_baumer_profile_matches_the_manual_tables():
    p = load_profile("baumer-om30-modbus")
    proto, link = p.protocol, p.link
    assert (proto.table, proto.address, proto.count) == ("input", 200, 13)  # p.22
    assert (proto.value.offset, proto.value.type, proto.value.word_order) == (2, "float32",
                                                                              "little")
    assert proto.quality.value.offset == 0 and proto.quality.ok_value == 0  # 0 = ok (p.22)
    assert 0 not in proto.quality.no_point_values and 1 not in proto.quality.no_point_values
    assert (link.baudrate, link.bytesize, link.parity, link.stopbits) == (57600, 8, "E", 1)
    assert link.default_device_id == 1
    ident = {f.name: (f.address, f.count) for f in p.identity}  # p.14
    assert ident == {"vendor": (0, 16), "model": (32, 26), "serial": (95, 10),
                     "firmware": (110, 5)}


# SICK Profiler 2 (8017035/ZMO9/2017-06-08, chapter 8) ---------------------------------------

ADDRESS_REQUEST = bytes.fromhex("02 00 40 0B 03 4B")                    # p.114
ADDRESS_REPLY = bytes.fromhex("02 02 40 0B 03 06 20 00 03 6C")          # p.114
SIZE_REQUEST = bytes.fromhex("02 03 00 02 03 06 20 00 01 11 03 34")     # p.115
SIZE_REPLY_PRINTED = bytes.fromhex("02 03 00 02 03 06 20 00 68 00 10 0E 03 4C")  # p.115
POINTS_REQUEST = bytes.fromhex("02 03 00 02 03 06 20 04 7E 21 03 7F")   # p.115
THINNED_REQUEST = bytes.fromhex("02 03 00 02 03 06 20 04 7E 22 03 7C")  # p.116
CHECKSUM_EXAMPLE = bytes.fromhex("02 00 20 1B 03 3B")                   # p.112


@pytest.mark.parametrize("frame", [ADDRESS_REQUEST, ADDRESS_REPLY, SIZE_REQUEST, POINTS_REQUEST,
                                   THINNED_REQUEST, CHECKSUM_EXAMPLE])
def test_profiler_manual_frames_are_2len_plus_6_with_xor(frame):
    assert frame_ok(frame)
    p = load_profile("sick-profiler2")
    p2_check(p.protocol, frame)  # the driver's frame check accepts every one of them


def test_profiler_requests_the_driver_sends_are_the_manuals():
    proto = load_profile("sick-profiler2").protocol
    assert p2_address_request(proto) == ADDRESS_REQUEST
    assert p2_read_request(proto, 0x03062000, 1, 1) == SIZE_REQUEST
    assert p2_read_request(proto, 0x03062004, 126, 2, 1) == POINTS_REQUEST
    assert p2_read_request(proto, 0x03062004, 126, 2, 2) == THINNED_REQUEST
    assert (proto.address_command, proto.read_command) == (0x400B, 0x0002)
    assert proto.max_points_per_read == 0x7E and proto.item_words == 2
    assert proto.header_bytes == 4 and proto.invalid == 0x7FFF
    assert {f"0xE00{k}" for k in range(1, 9)} == set(proto.codes)


def test_profiler_address_reply_and_the_inconsistent_size_reply():
    proto = load_profile("sick-profiler2").protocol
    assert int.from_bytes(ADDRESS_REPLY[4:8], "big") == 0x03062000
    assert p2_decode_address(proto, ADDRESS_REPLY) == 0x03062000
    # printed with 4 bytes (10 0E) that its LEN 3 and its sum 4C leave out
    assert not frame_ok(SIZE_REPLY_PRINTED)
    fixed = SIZE_REPLY_PRINTED[:10] + SIZE_REPLY_PRINTED[12:]
    assert frame_ok(fixed)
    with pytest.raises(BadFrame):
        p2_check(proto, SIZE_REPLY_PRINTED)
    size = int.from_bytes(p2_decode_read(proto, fixed, 0x03062000)[:2], "big")
    assert size == 0x6800 and size // proto.size_divisor == 832


def test_profiler_point_bytes_are_signed_x_then_y():
    p = load_profile("sick-profiler2")
    x0, y0 = struct.unpack(">hh", bytes.fromhex("CC F9 10 35"))  # p.115: X0 Y0
    assert (x0, y0) == (-13063, 4149)
    pts = p2_points(p, bytes.fromhex("CC F9 10 35"), 1)
    assert pts[0, 0] == pytest.approx(x0 * p.protocol.unit_m)
    assert pts[0, 2] == pytest.approx(p.zero_offset_m + p.direction * y0 * p.protocol.unit_m)
    link = p.link
    assert (link.bytesize, link.parity, link.stopbits) == (8, "N", 1)  # §8.1.1


def test_profiler_error_reply_has_length_zero():
    p = load_profile("sick-profiler2")
    body = bytes([0x00, 0xE0, 0x04])
    frame = b"\x02" + body + bytes([0x03, xor_sum(body)])
    assert frame_ok(frame)
    with pytest.raises(ReplyError) as e:
        p2_check(p.protocol, frame)
    assert e.value.code == "0xE004" and "checksum" in e.value.meaning.lower()


# RIFTEK RF602 (Rev 1.2.0) -------------------------------------------------------------------

def test_riftek_input_register_example_p18():
    p = load_profile("riftek-rf60x-modbus")
    regs = [63, 40, 19999, 125, 500, 15894]  # type, firmware, serial, base, range, value
    mm = 125 + 15894 * 500 / 0x4000          # base + D * S / 4000h (§11.7.7)
    assert decode_point_registers(p, regs)[0, 2] == pytest.approx(mm / 1000, abs=1e-9)


def test_riftek_profile_matches_the_manual():
    p = load_profile("riftek-rf60x-modbus")
    link, proto = p.link, p.protocol
    assert (link.bytesize, link.parity, link.stopbits, link.baudrate) == (8, "E", 1, 9600)
    assert (proto.table, proto.address, proto.count) == ("input", 1, 6)
    assert (proto.value.offset, proto.scale.value.offset, proto.base.offset) == (5, 4, 3)
    assert proto.scale.divisor == 0x4000 and p.zero_offset_m == 0.0
    kinds = [s.kind for s in p.setup]
    assert kinds == ["riftek_write_parameter", "modbus_check", "modbus_write"]
    assert (p.setup[0].address, p.setup[0].value) == (0x8A, 2)   # §11.7.6
    assert (p.setup[1].address, p.setup[1].value) == (39, 2)      # §11.8.2
    assert (p.setup[2].address, p.setup[2].value) == (40, 0xAA)   # §11.8.2


def test_riftek_binary_answer_example_p16():
    from cellcal.drivers.sensors.sensor_setup import riftek_answer_bytes
    # "A4h A0h": one byte 04h, low tetrad first, CNT = 2 in bits 4-5, bit 7 set
    assert riftek_answer_bytes(bytes.fromhex("A4 A0")) == (bytes([0x04]), 2)


# LMI Gocator (2300 & 2880 manual p.347) and Baumer OX (OX100 manual V2 p.20) ---------------

def test_gocator_register_rule_and_example():
    p = load_profile("gocator-modbus")
    proto = p.protocol
    assert (proto.address, proto.table) == (1000, "holding")
    for i, v in enumerate(proto.values):  # measurement ID i at 1000 + 3 i
        assert proto.address + v.offset == 1000 + 3 * i
        assert v.decision_offset == v.offset + 2
        assert (v.type, v.word_order, v.unit_m) == ("int32", "big", 1e-6)
        assert v.invalid == [-0x80000000]
    assert proto.address + proto.values[4].offset == 1012  # ID 4: high word at 1012
    regs = [0x8000, 0x0000, 1 << 1] * (proto.count // 3)  # every measurement invalid
    regs[0:3] = [0x0001, 0x86A0, 1]          # 0x000186A0 = 100000 um, decision pass
    regs[3:6] = [0xFFFE, 0x7960, 1]          # -100000 um
    assert decode_measurement_registers(p, regs).tolist() == [pytest.approx([0.1, 0, -0.1])]
    regs[3:6] = [0x8000, 0x0000, 1 << 1]     # invalid value
    assert decode_measurement_registers(p, regs).shape == (0, 3)


def test_baumer_ox_offsets_from_the_manual():
    proto = load_profile("baumer-ox-modbus").protocol
    assert (proto.table, proto.address, proto.count) == ("input", 200, 24)
    assert proto.status.offset == 0 and proto.status.valid_bit == 2
    assert proto.quality.value.offset == 1 and proto.quality.no_point_values == [2]
    assert [v.offset for v in proto.values] == [3, 5, 7, 9, 11, 13]
    assert all(v.word_order == "little" and v.type == "float32" for v in proto.values)


# Keyence DL-RS1A, Dimetix, Panasonic HL-G1, SICK OD Mini --------------------------------------

def test_keyence_specific_values():
    p = load_profile("keyence-il-dlrs1a")
    assert p.protocol.request == "M0\r\n"
    with pytest.raises(Saturated):
        decode_ascii_line(p, "M0,+99.999", 1)
    with pytest.raises(Saturated):
        decode_ascii_line(p, "M0,-99.999", 1)
    with pytest.raises(ReplyError):
        decode_ascii_line(p, "M0,+EE.EEE", 1)
    with pytest.raises(ReplyError) as e:
        decode_ascii_line(p, "ER,M0,66", 1)
    assert "expansion line" in e.value.meaning


def test_dimetix_commands_and_units():
    p = load_profile("dimetix-dls")
    from cellcal.drivers.sensors.decode import ascii_request
    assert ascii_request(p.protocol, 0) == b"s0g\r\n"
    assert ascii_request(p.protocol, 3) == b"s3g\r\n"  # the module id N is in the command
    assert decode_ascii_line(p, "g3g+00012345", 3)[0, 2] == pytest.approx(1234.5e-3)
    with pytest.raises(BadFrame):
        decode_ascii_line(p, "g0g+00012345", 3)  # another module's reply
    assert p.link.measurement_max_s >= 1.0  # never re-sent while a measurement may run


def test_panasonic_rmd_example_p4_10():
    p = load_profile("panasonic-hl-g1")
    from cellcal.drivers.sensors.decode import ascii_request
    assert ascii_request(p.protocol, 3) == b"%03#RMD**\r"
    z = decode_ascii_line(p, "%03$RMD-0123456**", 3)[0, 2]
    assert z == pytest.approx(p.zero_offset_m - 12.3456e-3, abs=1e-10)
    assert set(p.protocol.error.codes) == {"01", "02", "03", "04", "11", "21", "22", "31",
                                           "32", "33"}  # p.4-16
    assert "BCC" in p.protocol.error.codes["04"]


def test_od_mini_codes_and_request_checksum():
    p = load_profile("sick-od-mini")
    req = bytes.fromhex(p.protocol.request_hex)
    assert req == bytes.fromhex("02 43 B0 01 03 F2") and xor_sum(req[1:-2]) == req[-1]
    assert set(p.protocol.codes) == {"0x02", "0x04", "0x05", "0x06", "0x07"}
    assert "BCC" in p.protocol.codes["0x04"] and "command" in p.protocol.codes["0x05"]
    assert np.isclose(p.protocol.unit_m, 1e-6)


def test_optoncdt1420_measuring_range_is_the_manuals_643_to_64877():
    """Manual §7.5.2.1 p.65: d [mm] = (102/65520 x - 1) MR / 100, and x in [643, 64877] is the
    measuring range (below and above: the start and end reserves). The expected distances are
    worked out here from that formula (ILD1420-10: SMR 20 mm, MR 10 mm); a reading in a reserve
    is no point, one inside is kept."""
    from cellcal.drivers.sensors.decode import decode_me_value, in_range
    p = load_profile("me-optoncdt1420")

    def mm(x):
        return 20.0 + (102.0 / 65520.0 * x - 1.0) * 10.0 / 100.0

    for x, kept in ((0, False), (600, False), (643, True), (32760, True), (64877, True),
                    (64950, False), (65520, False)):
        pts, dropped = in_range(p, decode_me_value(p, x))
        assert (len(pts) == 1) is kept and dropped == (not kept), x
        if kept:
            assert pts[0, 2] * 1000 == pytest.approx(mm(x), abs=1e-9)


def test_keyence_asked_for_an_amplifier_the_reply_lacks():
    """sensor-protocols.md (DL-RS1A): M0 answers one field per amplifier, `M0,+01.234,-00.567`
    for two. Amplifier 3 of that reply is no number of a field that is not there."""
    p = load_profile("keyence-il-dlrs1a")
    # amplifier 2 reads the second field (-0.567 mm from the head's reference distance)
    z = decode_ascii_line(p, "M0,+01.234,-00.567", 2)[0, 2]
    assert z == pytest.approx(p.zero_offset_m + p.direction * -0.000567, abs=1e-9)
    with pytest.raises(BadFrame, match=r"has 2 field\(s\), no field 3"):
        decode_ascii_line(p, "M0,+01.234,-00.567", 3)
