"""Every profile end to end: the real driver (pyserial / pymodbus client) against its emulator
(pty / pymodbus server), with every fault."""

import time

import numpy as np
import pytest

from cellcal.drivers.sensors import make_sensor, start_emulator
from cellcal.drivers.sensors.profile import load_profile
from cellcal.errors import DeviceError, DeviceErrorReply, DeviceTimeout

PROFILES = ["keyence-il-dlrs1a", "dimetix-dls", "panasonic-hl-g1", "sick-od-mini",
            "baumer-om30-modbus", "riftek-rf60x-modbus", "modbus-tcp-stripe", "sick-profiler2",
            "gocator-modbus", "baumer-ox-modbus", "leuze-odsl30"]


def emulator_options(p):
    """RIFTEK: the emulator as after ``cellcal sensor setup`` (Modbus switched on)."""
    return {"modbus": True} if p.name.startswith("riftek") else {}


class Truth:
    """A settable source, as the simulated world would be: returns ``points`` (copied)."""

    def __init__(self, points):
        self.points = np.asarray(points, float)
        self.calls = 0

    def __call__(self):
        self.calls += 1
        return self.points.copy()


def truth_points(p):
    lo, hi = p.range_m
    if p.kind == "point":
        return np.array([[0.0, 0.0, lo + 0.37 * (hi - lo)]])
    n = p.emulator.stripe_points
    x = np.linspace(-0.01, 0.01, n)
    return np.column_stack([x, np.zeros(n), p.emulator.distance_m + 0.02 * x])


def tolerance(p):
    proto = p.protocol
    if getattr(proto, "scale", None) is not None:
        return (p.range_m[1] - p.range_m[0]) / proto.scale.divisor
    if proto.format == "modbus_point" and proto.value.type == "float32":
        return 1e-7
    if proto.format == "modbus_measurements":
        return max(v.unit_m for v in proto.values) * (1e-4 if proto.values[0].type == "float32"
                                                      else 1)
    return proto.unit_m


@pytest.fixture(params=PROFILES, scope="module")
def rig(request):
    p = load_profile(request.param)
    truth = Truth(truth_points(p))
    em = start_emulator(p, truth, seed=5, **emulator_options(p))
    sensor = make_sensor(p, em.port)
    sensor.connect()
    yield p, em, sensor, truth
    sensor.close()
    em.stop()


def check_good(p, sensor, truth, timeout_s=1.5):
    got = sensor.read_points(timeout_s)
    assert got.shape == truth.points.shape
    np.testing.assert_allclose(got, truth.points, atol=tolerance(p) + 1e-12)
    return got


def test_good_read_measures_the_source(rig):
    p, em, sensor, truth = rig
    calls = truth.calls
    check_good(p, sensor, truth)
    assert truth.calls > calls  # the emulator measured afresh
    truth.points = truth.points + np.array([0, 0, 0.002])
    check_good(p, sensor, truth)
    truth.points = truth_points(p)


@pytest.mark.parametrize("fault", ["garbage", "cutoff"])
def test_garbled_or_cut_off_reply_is_resynchronised_and_counted(rig, fault):
    p, em, sensor, truth = rig
    bad, requests = sensor.bad_frames, sensor.requests
    em.faults.inject(fault)
    check_good(p, sensor, truth, timeout_s=1.5 + (p.link.measurement_max_s or 0))
    assert sensor.bad_frames >= bad + 1
    assert em.faults.served[fault] >= 1
    if fault == "cutoff":
        assert sensor.requests >= requests + 2  # the request was sent again


def test_missing_reply_is_requested_again(rig):
    p, em, sensor, truth = rig
    requests = sensor.requests
    em.faults.inject("timeout")
    if p.link.measurement_max_s and p.link.measurement_max_s > 1.0:
        # a new command would cancel the measurement: never resent within measurement_max_s
        with pytest.raises(DeviceTimeout):
            sensor.read_points(1.0)
        assert sensor.requests == requests + 1
        check_good(p, sensor, truth, timeout_s=p.link.measurement_max_s + 1.5)
        return
    check_good(p, sensor, truth)
    assert sensor.requests >= requests + 2


def test_out_of_range_is_no_point(rig):
    p, em, sensor, truth = rig
    em.faults.inject("out_of_range")
    assert sensor.read_points(1.5).shape == (0, 3)
    truth.points = np.zeros((0, 3))  # the world: nothing in front of the sensor
    try:
        assert sensor.read_points(1.5).shape == (0, 3)
    finally:
        truth.points = truth_points(p)
    check_good(p, sensor, truth)


def test_error_reply_names_device_code_and_meaning(rig):
    p, em, sensor, truth = rig
    em.faults.inject("error")
    if p.protocol.format == "ascii" and p.protocol.error is None:  # Leuze: no error replies
        check_good(p, sensor, truth)
        return
    with pytest.raises(DeviceErrorReply) as e:
        sensor.read_points(1.5)
    code = p.emulator.error_code
    assert e.value.code == str(int(code, 0)) or e.value.code == code
    codes = p.protocol.error.codes if p.protocol.format == "ascii" else p.protocol.codes
    assert e.value.meaning == codes[e.value.code]
    assert p.name in str(e.value) and em.port in str(e.value)
    check_good(p, sensor, truth)  # and the link carries on


def wait_until(cond, what, timeout_s=30.0):
    """Poll ``cond()`` until true: the condition decides, the generous time-out only ends a
    test that would otherwise hang."""
    t_end = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < t_end, f"{what} not reached in {timeout_s:g} s"
        time.sleep(0.01)


def test_silent_device_times_out_naming_port_and_seconds(rig):
    """The deadline is honoured without a wall-clock window: not before it (a busy machine can
    only make a read later), and no request after it. A request waits at least the reply
    time-out (or, for a device that cancels a measurement, ``measurement_max_s``) before it is
    sent again, so at most ``n_max`` fit in the deadline; the device stays silent for exactly
    ``n_max`` requests and answers the next, so a driver that asks once more than its deadline
    allows gets a number instead of the time-out."""
    p, em, sensor, truth = rig
    timeout_s = 0.6
    wait_s = max(p.link.reply_timeout_s, p.link.measurement_max_s or 0.0)
    n_max = int(timeout_s / wait_s) + 1
    requests, silent = sensor.requests, em.faults.served["timeout"]
    em.faults.inject("timeout", n_max)
    t0 = time.monotonic()
    try:
        with pytest.raises(DeviceTimeout) as e:
            sensor.read_points(timeout_s)
        elapsed = time.monotonic() - t0
        asked = sensor.requests - requests
        # the device got every request the driver counted (the last may still be on its way:
        # it stays unanswered until the device has taken it)
        wait_until(lambda: em.faults.served["timeout"] - silent >= asked, "the device's count")
    finally:
        em.faults.clear()
    assert elapsed >= timeout_s                    # not given up before the deadline
    assert 1 <= asked <= n_max
    assert em.faults.served["timeout"] - silent == asked
    assert em.port in str(e.value) and f"{timeout_s:g} s" in str(e.value)
    check_good(p, sensor, truth, timeout_s=1.5 + (p.link.measurement_max_s or 0))


def test_garbage_on_every_reply_never_gives_a_number(rig):
    p, em, sensor, truth = rig
    em.faults.inject("garbage" if p.link.transport != "serial" else "cutoff", 1000)
    # a device that cancels a measurement is not re-asked within 0.5 s: it only times out
    what = "no valid reply" if p.link.measurement_max_s else "bad frame"
    try:
        with pytest.raises(DeviceTimeout, match=what):
            sensor.read_points(0.5)
    finally:
        em.faults.clear()
    check_good(p, sensor, truth, timeout_s=1.5 + (p.link.measurement_max_s or 0))


# profile-specific ----------------------------------------------------------------------------

def test_keyence_several_amplifiers_by_device_id():
    p = load_profile("keyence-il-dlrs1a")
    truth = Truth([[0, 0, 0.07]])
    with start_emulator(p, truth, device_id=2, channels=3) as em:
        with make_sensor(p, em.port, device_id=2) as second:
            assert second.read_points(1.0)[0, 2] == pytest.approx(0.07)
        with make_sensor(p, em.port, device_id=1) as first:
            assert first.read_points(1.0)[0, 2] != pytest.approx(0.07)
        with make_sensor(p, em.port, device_id=5) as absent:
            with pytest.raises(DeviceTimeout, match="bad frame"):  # M0 has only 3 fields
                absent.read_points(0.4)


def test_panasonic_station_number_and_spy_url(tmp_path):
    p = load_profile("panasonic-hl-g1")
    truth = Truth([[0, 0, 0.0312345]])
    log = tmp_path / "traffic.txt"
    with start_emulator(p, truth, device_id=2) as em:
        with make_sensor(p, f"spy://{em.port}?file={log}", device_id=2) as s:
            assert s.read_points(1.0)[0, 2] == pytest.approx(0.0312345, abs=1e-7)
        with make_sensor(p, em.port, device_id=1) as other:  # another station stays silent
            with pytest.raises(DeviceTimeout):
                other.read_points(0.3)
    assert "RMD" in log.read_text()


def test_profiler_fault_in_a_later_read():
    p = load_profile("sick-profiler2")
    truth = Truth(truth_points(p))
    with start_emulator(p, truth) as em, make_sensor(p, em.port) as s:
        for fault in ("garbage", "cutoff", "timeout"):
            em.faults.inject_sequence([None, None, fault])  # address, header, then points
            got = s.read_points(1.5)
            assert len(got) == len(truth.points) == 300
            np.testing.assert_allclose(got, truth.points, atol=1e-6 + 1e-12)
        em.faults.inject_sequence([None, None, "error"])
        with pytest.raises(DeviceErrorReply, match="0xE008"):
            s.read_points(1.5)
        pts = truth_points(p)
        pts[10:20, 2] = 1.0  # beyond the int16 um range: invalid on the wire
        truth.points = pts
        assert len(s.read_points(1.5)) == 290


def test_modbus_wrong_device_id():
    p = load_profile("modbus-tcp-stripe")  # a TCP gateway answers exception 11
    with start_emulator(p) as em, make_sensor(p, em.port, device_id=7) as s:
        with pytest.raises(DeviceErrorReply, match="device 7.*11: gateway target"):
            s.read_points(0.5)
    p = load_profile("baumer-om30-modbus")  # on an RTU line nobody answers
    with start_emulator(p) as em, make_sensor(p, em.port, device_id=7) as s:
        with pytest.raises(DeviceTimeout, match="device 7"):
            s.read_points(0.4)


def test_emulator_stopped_means_timeout_or_lost_link_not_a_number():
    p = load_profile("baumer-om30-modbus")
    em = start_emulator(p)
    s = make_sensor(p, em.port)
    s.connect()
    assert len(s.read_points(1.0)) == 1
    em.stop()
    with pytest.raises(DeviceError):
        s.read_points(0.4)
    s.close()


@pytest.mark.parametrize("name", ["sick-od-mini", "baumer-om30-modbus"])
def test_a_failing_source_is_a_device_error_and_the_emulator_carries_on(name):
    state = {"fail": True}

    def source():
        if state["fail"]:
            raise RuntimeError("the simulated robot has not reported a pose yet")
        return np.array([[0, 0, 0.036]])

    p = load_profile(name)
    with start_emulator(p, source) as em, make_sensor(p, em.port) as s:
        with pytest.raises(DeviceErrorReply):
            s.read_points(1.0)
        assert em.source_errors and "not reported a pose" in em.source_errors[0]
        state["fail"] = False
        assert s.read_points(1.0)[0, 2] == pytest.approx(0.036, abs=1e-6)


@pytest.mark.parametrize("name", ["panasonic-hl-g1", "modbus-tcp-stripe", "gocator-modbus"])
def test_emulator_backed_by_the_simulated_world(name):
    """The world's ``measure_now`` is the source: the driver reads what the world measures."""
    from cellcal.drivers.sim.world import SimWorld
    from cellcal.geometry import Pose
    from cellcal.references import Plane
    from cellcal.sensor_geometry import sensor_rays

    p = load_profile(name)
    n = {"point": 1}.get(p.kind, p.protocol.pairs if p.protocol.format == "modbus_stripe" else 4)
    d = p.emulator.distance_m or 0.2
    world = SimWorld(mount="flange", sensor_pose=Pose.identity(),
                     reference=Plane([0.0, 0.0, 1.0], d),
                     rays=sensor_rays(p.kind, n, 10.0), range_m=(0.01, 0.5) if p.kind == "stripe"
                     else p.range_m, noise_m=0.0,
                     repeatability_m=0.0, repeatability_rad=0.0, seed=1)
    world.settle(Pose.identity())
    expected = world.measure_now()
    assert len(expected) == n
    with start_emulator(p, world.measure_now) as em, make_sensor(p, em.port) as s:
        got = s.read_points(1.5)
    np.testing.assert_allclose(got, expected, atol=tolerance(p) + 1e-12)


@pytest.mark.parametrize("name", ["keyence-il-dlrs1a", "sick-profiler2"])
def test_serial_profile_over_a_socket_url(name):
    """The serial driver opens ``socket://`` like a tty: the emulator as a device server."""
    p = load_profile(name)
    truth = Truth(truth_points(p))
    with start_emulator(p, truth, link="tcp") as em:
        assert em.port.startswith("socket://127.0.0.1:")
        with make_sensor(p, em.port) as s:
            check_good(p, s, truth)
            em.faults.inject("garbage")
            check_good(p, s, truth)
            assert s.bad_frames >= 1
        with make_sensor(p, em.port) as again:  # a second client after the first left
            check_good(p, again, truth)
