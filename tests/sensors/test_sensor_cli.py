"""``cellcal sensor read`` and ``cellcal emulate sensor``; ``open_sensor`` from a cell section."""

import itertools
import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from cellcal.config import SensorConfig
from cellcal.drivers.sensors import AveragingSensor, open_sensor, start_emulator
from cellcal.drivers.sensors.modbus_driver import ModbusSensor
from cellcal.drivers.sensors.profile import load_profile
from cellcal.drivers.sensors.serial_driver import SerialSensor
from cellcal.errors import ConfigError
from cellcal.procedures.cli import main


def test_read_json_exact_shape(capsys):
    with start_emulator("sick-od-mini", lambda: np.array([[0, 0, 0.0371]])) as em:
        assert main(["sensor", "read", "--profile", "sick-od-mini", "--port", em.port,
                     "--count", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out) == ["readings"] and len(out["readings"]) == 3
    for r in out["readings"]:
        assert list(r) == ["points"]
        assert r["points"] == [[0.0, 0.0, pytest.approx(0.0371, abs=1e-9)]]


def test_read_stripe_json_and_out_of_range(capsys):
    with start_emulator("modbus-tcp-stripe") as em:
        em.faults.inject_sequence([None, "out_of_range"])
        assert main(["sensor", "read", "--profile", "modbus-tcp-stripe", "--port", em.port,
                     "--count", "2", "--json"]) == 0
    readings = json.loads(capsys.readouterr().out)["readings"]
    assert len(readings[0]["points"]) == 16 and readings[1]["points"] == []
    assert all(len(p) == 3 and p[1] == 0.0 for p in readings[0]["points"])


READING = re.compile(r"^reading (\d+): (-?[\d.]+) mm, spread ([\d.]+) mm \((\d+) rejected\)$")
STRIPE = re.compile(r"^reading (\d+): (\d+) points, x (-?[\d.]+)\.\.(-?[\d.]+) mm, "
                    r"z (-?[\d.]+)\.\.(-?[\d.]+) mm$")


def test_read_text_in_mm_with_averaging(capsys):
    """Each reading's line carries the average and the spread of the kept reads in mm and the
    number rejected, against what the emulated device measured (three reads within 10 um and
    one 5 mm away, per reading)."""
    good_m = [0.055, 0.05501, 0.05499]
    seq = itertools.cycle(good_m + [0.060])
    p = load_profile("riftek-rf60x-modbus")
    step_mm = (p.range_m[1] - p.range_m[0]) / p.protocol.scale.divisor * 1e3  # the wire's step
    with start_emulator(p, lambda: np.array([[0, 0, next(seq)]]), modbus=True) as em:
        assert main(["sensor", "read", "--profile", p.name, "--port", em.port,
                     "--average", "4", "--count", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"{p.name} on {em.port} (device 1) (point)"
    rows = [m.groups() for m in map(READING.match, lines) if m]
    assert [r[0] for r in rows] == ["1", "2"]
    for _, mean_mm, spread_mm, rejected in rows:
        assert float(mean_mm) == pytest.approx(np.mean(good_m) * 1e3, abs=step_mm)
        assert float(spread_mm) == pytest.approx(np.std(good_m, ddof=1) * 1e3, abs=step_mm)
        assert rejected == "1"


def test_read_text_of_a_stripe_gives_its_extent_in_mm(capsys):
    p = load_profile("modbus-tcp-stripe")
    n = p.protocol.pairs
    x = np.linspace(-0.012, 0.009, n)
    pts = np.column_stack([x, np.zeros(n), 0.2 + 0.03 * x])
    with start_emulator(p, lambda: pts.copy()) as em:
        assert main(["sensor", "read", "--profile", p.name, "--port", em.port,
                     "--count", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"{p.name} on {em.port} (device 1) (stripe)"
    rows = [m.groups() for m in map(STRIPE.match, lines) if m]
    assert [r[0] for r in rows] == ["1", "2"]
    want = [x.min(), x.max(), pts[:, 2].min(), pts[:, 2].max()]
    for row in rows:
        assert int(row[1]) == n
        np.testing.assert_allclose([float(v) for v in row[2:]], np.multiply(want, 1e3),
                                   atol=p.protocol.unit_m * 1e3 + 5e-4)


def test_read_errors_are_one_line(capsys):
    with start_emulator("dimetix-dls") as em:
        em.faults.inject("error")
        assert main(["sensor", "read", "--profile", "dimetix-dls", "--port", em.port]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "252" in err and "temperature too high" in err
        em.faults.inject("timeout", 100)
        assert main(["sensor", "read", "--profile", "dimetix-dls", "--port", em.port,
                     "--timeout-s", "0.4"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and em.port in err and "0.4 s" in err
    assert main(["sensor", "read", "--profile", "nope", "--port", "/dev/null"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "nope" in err
    assert main(["sensor", "read", "--profile", "sick-od-mini", "--port", "/dev/no-such-tty"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "/dev/no-such-tty" in err


@pytest.mark.parametrize("profile", ["panasonic-hl-g1", "baumer-om30-modbus"])
def test_emulate_sensor_subprocess_prints_port_and_stops_on_sigterm(profile, capsys):
    proc = subprocess.Popen([sys.executable, "-m", "cellcal.procedures.cli", "emulate", "sensor",
                             "--profile", profile, "--distance-m", "0.0333" if "hl" in profile
                             else "0.1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().strip()
        assert port
        assert main(["sensor", "read", "--profile", profile, "--port", port, "--json"]) == 0
        z = json.loads(capsys.readouterr().out)["readings"][0]["points"][0][2]
        assert z == pytest.approx(0.0333 if "hl" in profile else 0.1, abs=2e-5)
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "served 1 request" in err


def test_emulate_bad_fault_is_one_line(capsys):
    assert main(["emulate", "sensor", "--profile", "sick-od-mini", "--fault", "smoke:0.1"]) == 2
    assert "unknown fault 'smoke'" in capsys.readouterr().err


def test_open_sensor_from_cell_section(tmp_path):
    cfg = SensorConfig(kind="point", driver="serial", profile="keyence-il-dlrs1a",
                       port="/dev/ttyUSB0")
    assert isinstance(open_sensor(cfg), SerialSensor)
    cfg = SensorConfig(kind="stripe", driver="modbus", profile="modbus-tcp-stripe",
                       port="127.0.0.1:5020", device_id=3, averaging=4)
    s = open_sensor(cfg)
    assert isinstance(s, AveragingSensor) and isinstance(s.inner, ModbusSensor)
    assert s.inner.device_id == 3 and s.kind == "stripe"
    with pytest.raises(ConfigError, match="kind"):
        open_sensor(SensorConfig(kind="stripe", driver="serial", profile="dimetix-dls",
                                 port="/dev/ttyUSB0"))
    with pytest.raises(ConfigError, match="transport"):
        open_sensor(SensorConfig(kind="point", driver="modbus", profile="dimetix-dls",
                                 port="/dev/ttyUSB0"))
    profile_file = tmp_path / "mine.yaml"
    profile_file.write_text(open(os.path.join(os.path.dirname(__file__), "..", "..", "config",
                                              "sensors", "sick-od-mini.yaml")).read())
    assert open_sensor(SensorConfig(kind="point", driver="serial", profile=str(profile_file),
                                    port="/dev/ttyUSB0")).profile.name == "sick-od-mini"


def test_open_sensor_reads_through_emulator_with_averaging():
    good = [0.07, 0.070002, 0.069999, 0.070001]
    truth = iter((good + [0.08]) * 4)
    with start_emulator("keyence-il-dlrs1a", lambda: np.array([[0, 0, next(truth)]])) as em:
        s = open_sensor(SensorConfig(kind="point", driver="serial", profile="keyence-il-dlrs1a",
                                     port=em.port, averaging=5))
        s.connect()
        try:
            d = s.read_points(1.0)
        finally:
            s.close()
    assert s.last.rejected == 1 and s.last.used == 4
    assert d[0, 2] == pytest.approx(np.mean(good), abs=1e-9)
    assert s.last.spread_m == pytest.approx(np.std(good, ddof=1), rel=1e-6)


def test_read_prints_identity_and_unverified_checks(capsys):
    with start_emulator("baumer-om30-modbus", lambda: np.array([[0, 0, 0.0697]])) as em:
        assert main(["sensor", "read", "--profile", "baumer-om30-modbus", "--port",
                     em.port]) == 0
    out = capsys.readouterr().out
    assert "identity: vendor 'Baumer'" in out and "firmware '1.2.3'" in out
    assert "unverified fact(s)" in out
    assert "move a target toward the head: the distance must fall" in out


def test_read_json_keeps_stdout_clean_and_counts_saturated(capsys):
    with start_emulator("keyence-il-dlrs1a", lambda: np.array([[0, 0, 0.2]])) as em:
        assert main(["sensor", "read", "--profile", "keyence-il-dlrs1a", "--port", em.port,
                     "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out) == {"readings": [{"points": []}]}
    assert "1 saturated" in captured.err and "unverified" in captured.err
