"""The shop-floor run through the command line, in an emulated cell: ``cellcal emulate cell`` in
its own process, ``calibrate`` / ``verify`` / ``history`` / ``init`` as a second process, as a
person would type them; the early checks; the report's fields; the history and its drift."""

from __future__ import annotations

import json
import os
import re
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from cellcal.procedures.cli import main
from cellcal.procedures.demo import pick_host
from proc_helpers import make_cell

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "config" / "cells" / "emulated-stripe-plane.yaml"
TRUTH = [0.0125, -0.0185, 0.0815]


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def cellcal(*args, timeout: float = 400.0, cwd=None, input=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cellcal.procedures.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd, input=input,
                          env={**os.environ, "COLUMNS": "200"})


def example_cell(folder: Path, name: str = "cell.yaml") -> tuple[Path, str, int]:
    """The README's example cell with a free loopback host and sensor port (text edit, so its
    comments stay)."""
    host, port = pick_host(), free_port()
    text = EXAMPLE.read_text().replace("127.0.0.5 ", f"{host} ").replace(
        "127.0.0.1:15020", f"127.0.0.1:{port}")
    path = folder / name
    path.write_text(text)
    return path, host, port


class Background:
    """A ``cellcal emulate ...`` process; waits for its first stdout line."""

    def __init__(self, *args):
        self.proc = subprocess.Popen([sys.executable, "-m", "cellcal.procedures.cli", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.line = ""

    def wait_line(self, timeout_s: float = 60.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.2)
            if ready:
                self.line = self.proc.stdout.readline().strip()
                return self.line
            if self.proc.poll() is not None:
                raise AssertionError(f"emulator exited: {self.proc.stderr.read()}")
        raise AssertionError("no line from the emulator")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


@pytest.fixture
def emulated(tmp_path):
    cell, host, port = example_cell(tmp_path)
    emu = Background("emulate", "cell", "--config", str(cell), "--speedup", "20")
    try:
        line = emu.wait_line()
        assert host in line and f"127.0.0.1:{port}" in line
        yield cell, host, port
    finally:
        emu.stop()


def _truth_q(host: str) -> list[float]:
    from cellcal.drivers.ur.emu_client import EmulatorControl
    return EmulatorControl(host).truth()["q"]


@pytest.mark.slow
def test_emulated_cell_calibrate_verify_history_resume_init(emulated, tmp_path):
    cell, host, port = emulated
    before = cell.read_text()
    r = cellcal("calibrate", "--config", cell, "--yes", "--out", tmp_path / "run")
    assert r.returncode == 0, r.stderr + r.stdout
    ds = tmp_path / "run" / "calibration.jsonl"
    lines = ds.read_text().splitlines()
    header = json.loads(lines[0])
    assert len(lines) == 21
    # the header names the cell, the robot serial and the sensor profile and port
    assert header["robot"]["cell"] == "emulated-stripe-plane"
    assert header["robot"]["serial"] == "20235500042"
    assert header["sensor"]["profile"] == "modbus-tcp-stripe"
    assert header["sensor"]["port"] == f"127.0.0.1:{port}"
    # the tool frame came through the real drivers and is right
    stored = yaml.safe_load(cell.read_text())["tool"]["calibrated"]["pose"]
    assert np.linalg.norm(np.array(stored[:3]) - TRUTH) < 3e-4
    # write-back kept every comment of the cell file
    comments = [ln.strip() for ln in before.splitlines() if ln.strip().startswith("#")]
    after = cell.read_text()
    assert all(c in after for c in comments)
    assert "# the controller's address (RTDE 30004, dashboard 29999)" in after

    # the report states everything it was made with and judged against
    html = (tmp_path / "run" / "report.html").read_text()
    for text in ("date (UTC)", str(cell.resolve()), "UR5e at " + host, "20235500042",
                 "5.11.1", "modbus-tcp-stripe", f"127.0.0.1:{port}", "Tolerances judged against",
                 "at most 0.1 mm per axis", "predicted by the plan and achieved", "<th>pose</th>",
                 "UR pendant (Installation &gt; General &gt; TCP)", "KUKA: TOOL_DATA", "written back",
                 "<figcaption>Figure 1.", "rms tolerance ±0.1 mm"):
        assert text in html, text
    assert html.count("<tr><td>") >= 20 + 6   # 20 pose rows and 6 one-sigma rows
    assert "src=\"data:image/png;base64," in html and "src=\"report-" not in html

    # verify passes, appends to the history (answering yes should it ask first)
    r = cellcal("verify", "--config", cell, "--out", tmp_path / "v", input="y\n")
    assert r.returncode == 0, r.stderr + r.stdout
    hist = [json.loads(x) for x in (tmp_path / "cell.history.jsonl").read_text().splitlines()]
    assert [h["kind"] for h in hist] == ["calibrate", "verify"]
    assert hist[0]["written_back"] is True and hist[1]["pass"] is True
    r = cellcal("history", "--config", cell)
    assert r.returncode == 0 and "verify" in r.stdout, r.stdout
    m = re.search(r"calibrate  tool \[([-0-9.]+)", r.stdout)   # x of the tool frame, mm
    assert m and abs(float(m.group(1)) - 12.5) < 0.3, r.stdout    # the emulator's truth: 12.5

    # resuming the complete dataset solves without moving the robot
    q_before = _truth_q(host)
    r = cellcal("calibrate", "--config", cell, "--yes", "--resume", ds)
    assert f"all 20 poses are already in {ds}: solving" in " ".join(r.stdout.split())
    assert np.allclose(_truth_q(host), q_before, atol=1e-9)

    # a dataset recorded with another cell is not resumed
    other = tmp_path / "other.yaml"
    other.write_text(cell.read_text().replace("name: emulated-stripe-plane", "name: other-cell"))
    r = cellcal("calibrate", "--config", other, "--yes", "--resume", ds)
    assert r.returncode == 2
    assert "recorded with other devices: cell 'emulated-stripe-plane' (now 'other-cell')" in r.stderr

    # init reads the robot read-only and one sensor value, and writes a cell that loads
    runtime = _control_state(host)
    out = tmp_path / "mine.yaml"
    r = cellcal("init", "--out", out, input=f"{host}\nmodbus-tcp-stripe\n127.0.0.1:{port}\n")
    assert r.returncode == 0, r.stderr + r.stdout
    assert "robot address" in r.stdout and "sensor profile" in r.stdout   # it asked
    assert _control_state(host) == runtime            # no control script was uploaded
    data = yaml.safe_load(out.read_text())
    assert np.allclose(data["home"]["q"], _truth_q(host), atol=1e-4)
    assert data["robot"] == {**data["robot"], "driver": "ur", "host": host, "model": "UR5e"}
    assert data["sensor"]["points"] == 16 and data["sensor"]["port"] == f"127.0.0.1:{port}"
    assert "# CHECK" in out.read_text() and "serial 20235500042" in out.read_text()
    assert cellcal("init", "--host", host, "--profile", "modbus-tcp-stripe", "--port",
                   f"127.0.0.1:{port}", "--out", out).returncode == 2   # never overwritten


def _control_state(host: str) -> tuple:
    from cellcal.drivers.ur.emu_client import EmulatorControl
    t = EmulatorControl(host).truth()
    return t["program"], t["runtime_state"], t["remote"]


@pytest.mark.slow
def test_unlinked_emulators_stop_the_run_with_a_plain_message(tmp_path):
    """The issue's case: `emulate ur` and `emulate sensor` on their own; the sensor's reading
    does not follow the arm. The run stops after 3 poses, saying why."""
    cell, host, port = example_cell(tmp_path)
    ur = Background("emulate", "ur", "--host", host, "--speedup", "20", "--q-start",
                    "0", "-1.57", "1.57", "-1.57", "-1.57", "0")
    sensor = Background("emulate", "sensor", "--profile", "modbus-tcp-stripe", "--listen-port",
                        str(port))
    try:
        assert "listening on" in ur.wait_line()
        assert sensor.wait_line() == f"127.0.0.1:{port}"
        r = cellcal("calibrate", "--config", cell, "--yes", "--out", tmp_path / "r")
    finally:
        ur.stop()
        sensor.stop()
    assert r.returncode == 2
    assert "readings did not change over the first 3 poses" in r.stderr
    assert "frozen registers" in r.stderr and "Traceback" not in r.stderr
    assert len((tmp_path / "r" / "calibration.jsonl").read_text().splitlines()) == 4


# config and plan-time checks (no device) --------------------------------------------------

def _write(folder: Path, change) -> Path:
    data = yaml.safe_load(EXAMPLE.read_text())
    change(data)
    path = folder / "c.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize("change, expected", [
    (lambda d: d.__setitem__("limts", d.pop("limits")),
     "field 'limts': unknown field 'limts': did you mean 'limits'?"),
    (lambda d: d["sensor"].__setitem__("profle", d["sensor"].pop("profile")),
     "unknown field 'profle': did you mean 'profile'?"),
    (lambda d: d["reference"].__setitem__("ofset", d["reference"].pop("offset")),
     "field 'reference.ofset': unknown field 'ofset': did you mean 'offset'?"),
    (lambda d: d["robot"].pop("host"), "field 'robot.host': missing: a real robot (driver: ur) "
                                       "needs the controller's address"),
    (lambda d: d["sensor"].__setitem__("profile", "no-such-sensor"),
     "no sensor profile 'no-such-sensor'"),
    (lambda d: d["sensor"].__setitem__("profile", "keyence-il-dlrs1a"),
     "field 'sensor.kind': 'stripe', but the profile keyence-il-dlrs1a is a point sensor"),
    (lambda d: d["sensor"].__setitem__("profile", "sick-profiler2"),
     "field 'sensor.driver': 'modbus', but the profile sick-profiler2 talks serial"),
    # noise in millimetres: it had ended as "frozen registers ... or a sensor looking at
    # nothing" (an outside audit)
    (lambda d: d["sensor"].__setitem__("noise_m", 0.01),
     "field 'sensor.noise_m': 0.01 m (10 mm), beyond a stripe sensor's noise (at most 1 mm): "
     "metres expected (millimetres given?)"),
    (lambda d: d["robot"].__setitem__("repeatability_rad", 0.05),
     "field 'robot.repeatability_rad': 0.05 rad, beyond an arm's noise (at most 1 deg)"),
    (lambda d: d["sensor"].__setitem__("points", 20),
     "field 'sensor.points': 20, but the profile modbus-tcp-stripe delivers 16 points"),
    # a profiler measuring from the middle of its range: the planner's depths would be wrong
    (lambda d: d["sensor"].update(profile="gocator-modbus", points=8),
     "field 'sensor.profile': 'gocator-modbus': the profile's range_m is [-0.5, 0.5] m: this "
     "sensor's readings are measured from a zero inside its measuring range"),
])
def test_plan_time_config_checks(tmp_path, capsys, change, expected):
    path = _write(tmp_path, change)
    assert main(["plan", "--config", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and len(err.splitlines()) == 1


def test_a_misspelled_key_is_one_problem_not_two(tmp_path, capsys):
    path = _write(tmp_path, lambda d: d.__setitem__("limts", d.pop("limits")))
    main(["plan", "--config", str(path)])
    assert "more problem" not in capsys.readouterr().err


@pytest.mark.parametrize("robot, sensor, field", [
    ({"driver": "ur", "host": "127.0.0.99"}, {"driver": "sim"}, "sensor.driver"),
    ({"driver": "sim"}, {}, "robot.driver"),
])
def test_real_and_simulated_devices_are_not_mixed(tmp_path, capsys, robot, sensor, field):
    def change(d):
        d["robot"].update(robot)
        d["sensor"].update(sensor)
    path = _write(tmp_path, change)
    assert main(["calibrate", "--config", str(path), "--yes", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert f"field '{field}'" in err and "--dry-run" in err
    assert not (tmp_path / "r").exists()
    # the same cell as a dry run is fine: everything simulated
    assert main(["plan", "--config", str(path), "--out", str(tmp_path / "p.json")]) in (0, 3)


# small items -----------------------------------------------------------------------------

@pytest.mark.parametrize("args, expected", [
    (["--listen-port", "99999"], "--listen-port 99999: a port is 0..65535"),
    (["--host", "no.such.host.invalid"], "cannot listen on no.such.host.invalid"),
    (["--fault", "error"], "--fault error: give the rate too"),
    (["--distance-m", "-1"], "--distance-m -1: a finite distance above 0 m"),
])
def test_emulate_sensor_refuses_bad_options_in_one_line(args, expected):
    r = cellcal("emulate", "sensor", "--profile", "modbus-tcp-stripe", *args, timeout=120)
    assert r.returncode == 2
    assert expected in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_emulate_sensor_on_a_busy_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = cellcal("emulate", "sensor", "--profile", "modbus-tcp-stripe", "--listen-port",
                    port, timeout=120)
    assert r.returncode == 2 and f"cannot listen on 127.0.0.1:{port}" in r.stderr
    assert "Traceback" not in r.stderr


def test_emulate_cell_refuses_a_simulated_cell():
    r = cellcal("emulate", "cell", "--config", ROOT / "config" / "cells" / "stripe-plane.yaml",
                timeout=120)
    assert r.returncode == 2 and "field 'robot.driver'" in r.stderr
    assert "Traceback" not in r.stderr


def test_observability_text_says_axes():
    from types import SimpleNamespace

    from cellcal.observability import describe
    problem = SimpleNamespace(mount="flange", sensor_kind="stripe", reference_names=[])
    text = describe(problem, np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.0]))
    assert "x/y axes" in text and "axises" not in text


def test_a_closed_pipe_is_no_traceback(tmp_path):
    cell = ROOT / "config" / "cells" / "stripe-plane.yaml"
    r = subprocess.run(f"{sys.executable} -m cellcal.procedures.cli plan --config {cell} --json "
                       "| head -c 300", shell=True, capture_output=True, text=True, timeout=300,
                       cwd=tmp_path)
    assert len(r.stdout) == 300 and "Traceback" not in r.stderr


def test_verify_with_a_workspace_that_leaves_no_plan_says_so(tmp_path):
    """A workspace box that a home outside it leaves one candidate or none in: verify spun at
    100 % CPU for good (one candidate, fewer than the poses asked) or ended in an
    OverflowError traceback with exit 1, which reads as "the sensor moved" (an outside
    audit). Now exit 2 with the counts and the home named, as plan and calibrate say."""
    for top in (0.26, 0.30):
        cell = make_cell(tmp_path, {"limits": {"workspace": {"max": [-0.15, 0.25, top]}}},
                         filename=f"cell{top}.yaml")
        r = subprocess.run([sys.executable, "-m", "cellcal.procedures.cli", "verify",
                            "--config", str(cell), "--yes", "--dry-run",
                            "--out", str(tmp_path / f"v{top}")],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, r.stderr
        assert "too few reachable poses" in r.stderr
        assert "the home pose itself is outside limits.workspace" in r.stderr


@pytest.mark.parametrize("command", ["calibrate", "verify", "simulate"])
def test_an_out_folder_that_cannot_be_made_is_said_before_the_run(tmp_path, capsys, command):
    # a plain file where a folder must go: a NotADirectoryError traceback with exit 1 after
    # the run was approved (calibrate, verify), or exit 1 (simulate; an outside audit)
    cell = make_cell(tmp_path)
    (tmp_path / "afile").write_text("")
    out = tmp_path / "afile" / ("x.jsonl" if command == "simulate" else "x")
    extra = ["--dry-run"] if command != "simulate" else []
    code = main([command, "--config", str(cell), *extra, "--out", str(out)]
                + (["--yes"] if command != "simulate" else []))
    err = capsys.readouterr().err
    assert code == 2, err
    assert "cannot write the run's folder here (Not a directory): choose another --out" in err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "cell.yaml"]


def test_the_emulated_cell_says_what_it_served_when_stopped(tmp_path):
    # the README: the emulators end on Ctrl-C with exit 0 "after saying what they served";
    # the cell's had said nothing (an outside audit)
    cell, _, _ = example_cell(tmp_path)
    emu = Background("emulate", "cell", "--config", str(cell), "--speedup", "20")
    try:
        emu.wait_line()
        emu.proc.send_signal(signal.SIGINT)
        _, err = emu.proc.communicate(timeout=30)
    finally:
        emu.stop()
    assert emu.proc.returncode == 0
    assert "stopped: the sensor emulator served 0 request(s)" in err
