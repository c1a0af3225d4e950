"""The calibrate / verify procedures end to end on the in-process simulated cell."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from cellcal.config import load_cell
from cellcal.errors import Aborted, ConfigError
from cellcal.geometry import Pose
from cellcal.procedures.calibrate import CalibrateOptions, calibrate
from cellcal.procedures.cli import main
from cellcal.errors import DeviceCheckError
from cellcal.procedures.drivers_factory import Devices, open_sim
from cellcal.procedures.ui import Ui
from cellcal.procedures.verify import verify
from cellcal.drivers.sim.sensor import SimSensor

from proc_helpers import make_cell
from free_address import free_address, free_loopback_host

REPO = Path(__file__).resolve().parents[2]


def _truth(cell_path) -> Pose:
    return Pose.from_ur(load_cell(cell_path).simulation.sensor_pose)


@pytest.mark.slow
def test_calibration_recovers_truth_within_reported_sigma(tmp_path):
    cell = make_cell(tmp_path)
    out = calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "run")),
                    Ui(yes=True))
    assert out.exit_code == 0 and out.ok and out.written_back
    X, T = out.result.sensor_pose, _truth(cell)
    std_p = np.array(out.spec["std"]["position"])
    std_o = np.array(out.spec["std"]["orientation"])
    err_p = X.t - T.t                                # parent-frame axes, as std.position
    err_o = (X.inverse() @ T).log()[3:]              # about the sensor's own axes
    assert np.all(np.abs(err_p) <= 3 * std_p), (err_p, std_p)
    assert np.all(np.abs(err_o) <= 3 * std_o), (err_o, std_o)
    assert np.linalg.norm(err_p) < 0.5e-3
    # the dataset has every plan pose once, in plan order, and the report exists
    lines = (tmp_path / "run" / "calibration.jsonl").read_text().splitlines()
    ids = [json.loads(s)["id"] for s in lines[1:]]
    plan = json.loads((tmp_path / "run" / "calibration.jsonl.plan.json").read_text())
    assert ids == [p["id"] for p in plan["poses"]]
    html = (tmp_path / "run" / "report.html").read_text()
    assert "data:image/png;base64," in html and "calibration.jsonl" in html
    assert (tmp_path / "run" / "report-residuals.png").stat().st_size > 1000


@pytest.mark.slow
def test_write_back_keeps_previous_value_and_comments(tmp_path):
    cell = make_cell(tmp_path)
    first = calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "a")),
                      Ui(yes=True))
    second = calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "b")),
                       Ui(yes=True))
    assert first.written_back and second.written_back
    text = cell.read_text()
    assert text.startswith("# A simulated cell")          # comments kept
    tool = yaml.safe_load(text)["tool"]
    assert len(tool["history"]) == 1
    assert tool["history"][0]["pose"] == pytest.approx(list(first.spec["sensor_pose"]), abs=1e-8)
    assert tool["calibrated"]["pose"] == pytest.approx(list(second.spec["sensor_pose"]),
                                                       abs=1e-8)
    assert tool["calibrated"]["source"].endswith("b/calibration.jsonl")
    assert load_cell(cell).tool.calibrated.reference.kind == "plane"


@pytest.mark.slow
def test_verify_passes_then_fails_after_swap_and_recalibration_fixes(tmp_path):
    cell = make_cell(tmp_path)
    assert calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "c1")),
                     Ui(yes=True)).exit_code == 0
    before = verify(str(cell), Ui(yes=True), out_dir=str(tmp_path / "v1"))
    assert before.passed and before.exit_code == 0
    # the sensor swap: the simulated sensor now sits 2 mm and 0.3 deg elsewhere
    data = yaml.safe_load(cell.read_text())
    pose = data["simulation"]["sensor_pose"]
    data["simulation"]["sensor_pose"] = [pose[0] + 0.002, pose[1] - 0.001, pose[2],
                                         pose[3] + 0.005, pose[4], pose[5]]
    cell.write_text(yaml.safe_dump(data, sort_keys=False))
    after = verify(str(cell), Ui(yes=True), out_dir=str(tmp_path / "v2"))
    assert not after.passed and after.exit_code == 1
    assert after.rms > before.rms * 5
    again = calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "c2")),
                      Ui(yes=True))
    assert again.exit_code == 0
    err_mm = np.linalg.norm(again.result.sensor_pose.t - _truth(cell).t) * 1000
    assert err_mm < 0.5
    assert verify(str(cell), Ui(yes=True), out_dir=str(tmp_path / "v3")).passed


@pytest.mark.slow
def test_verify_json_cli(tmp_path, capsys):
    cell = make_cell(tmp_path)
    calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "c")), Ui(yes=True))
    capsys.readouterr()
    rc = main(["verify", "--config", str(cell), "--json", "--yes", "--out", str(tmp_path / "v")])
    out = capsys.readouterr().out.strip().splitlines()
    assert rc == 0
    obj = json.loads(out[-1])
    assert set(obj) == {"pass", "rms", "max_abs", "tolerance", "tolerances", "shift",
                        "dataset", "report"} and len(out) == 1
    assert obj["shift"]["moved"] is False and obj["shift"]["position_m"] < 1e-4
    assert obj["pass"] is True and 0 < obj["rms"] <= obj["tolerance"] == 5e-5
    assert obj["tolerances"]["rms_m"] == 5e-5 and obj["tolerances"]["outlier_share"] == 0.05
    assert obj["max_abs"] <= obj["tolerances"]["max_abs_m"]
    assert obj["dataset"] == str(tmp_path / "v" / "verify.jsonl")
    assert Path(obj["report"]).exists()


@pytest.mark.slow
def test_verify_fails_a_sensor_moved_three_times_the_shift_that_matters(tmp_path, capsys):
    """A sensor moved 0.3 mm (a verify must catch 0.1 mm): the residuals' rms stayed just
    within its tolerance and the verify passed, its own shift estimate (0.36 mm) printed
    beside the PASS (an outside audit). The shift test, the stored frame's one-sigma (written
    back with it) counted, now fails it; the unchanged sensor still passes."""
    cell = make_cell(tmp_path)
    assert calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "c")),
                     Ui(yes=True)).exit_code == 0
    stored = yaml.safe_load(cell.read_text())["tool"]["calibrated"]
    assert len(stored["std_position_mm"]) == 3 and len(stored["std_orientation_deg"]) == 3
    assert all(0 < v < 0.1 for v in stored["std_position_mm"])
    before = verify(str(cell), Ui(yes=True), out_dir=str(tmp_path / "v1"))
    assert before.passed and not before.shift["moved"]
    data = yaml.safe_load(cell.read_text())
    pose = data["simulation"]["sensor_pose"]
    data["simulation"]["sensor_pose"] = [pose[0] + 0.0003] + pose[1:]
    cell.write_text(yaml.safe_dump(data, sort_keys=False))
    capsys.readouterr()
    after = verify(str(cell), Ui(yes=True), out_dir=str(tmp_path / "v2"))
    out = " ".join(capsys.readouterr().out.split())
    assert not after.passed and after.exit_code == 1
    assert after.shift["moved"] and abs(after.shift["position_m"] - 3e-4) < 1e-4
    assert "the sensor has moved" in out


def test_verify_without_calibrated_frame_cannot_run(tmp_path, capsys):
    cell = make_cell(tmp_path)
    assert main(["verify", "--config", str(cell), "--json"]) == 2
    err = capsys.readouterr().err
    assert "tool.calibrated" in err and "cellcal calibrate" in err


def test_bad_result_with_yes_is_not_written_back(tmp_path):
    cell = make_cell(tmp_path, {"tolerances": {"position_std_mm": 0.001}})
    before = cell.read_text()
    out = calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "r")),
                    Ui(yes=True))
    assert out.exit_code == 1 and not out.ok and not out.written_back
    assert any("one-sigma" in p for p in out.problems)
    assert cell.read_text() == before


@pytest.mark.slow
def test_bad_result_written_only_after_explicit_yes(tmp_path):
    cell = make_cell(tmp_path, {"tolerances": {"position_std_mm": 0.001}})
    # start: "y"; write back anyway: "y" is not the word yes -> not written
    out = calibrate(CalibrateOptions(str(cell), out_dir=str(tmp_path / "r1")),
                    Ui(answers=["y", "y"]))
    assert not out.written_back and load_cell(cell).tool.calibrated is None
    out = calibrate(CalibrateOptions(str(cell), out_dir=str(tmp_path / "r2")),
                    Ui(answers=["y", "yes"]))
    assert out.written_back and out.exit_code == 1
    assert load_cell(cell).tool.calibrated is not None


def _sim(cell_path) -> Devices:
    return open_sim(load_cell(cell_path))


def test_declined_plan_moves_nothing(tmp_path):
    cell = make_cell(tmp_path)
    dev = _sim(cell)
    with pytest.raises(Aborted, match="declined: nothing moved"):
        calibrate(CalibrateOptions(str(cell), out_dir=str(tmp_path / "r")), Ui(answers=["n"]),
                  devices=dev)
    assert dev.robot.moves == 0
    assert not (tmp_path / "r" / "calibration.jsonl").exists()


def test_failing_devices_are_all_listed_before_any_motion(tmp_path):
    cell = make_cell(tmp_path)
    dev = _sim(cell)
    dev.robot.safety = "protective_stop"
    dev.sensor = SimSensor(dev.world, "stripe", name="sensor on /dev/ttyX", fail_after=0)
    with pytest.raises(DeviceCheckError) as info:
        calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "r")),
                  Ui(yes=True), devices=dev)
    msg = str(info.value)
    assert "protective_stop" in msg and "/dev/ttyX" in msg and "nothing moved" in msg
    assert dev.robot.moves == 0
    assert info.value.exit_code == 2


def test_wrong_config_field_gives_one_line_and_no_run(tmp_path, capsys):
    cell = make_cell(tmp_path, {"limits": {"speed_mm_s": 100}})
    rc = main(["calibrate", "--config", str(cell), "--yes", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "limits.speed_mm_s" in err and "unknown field" in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("change,field,unit", [
    ({"tool": {"initial": [0.0, 60.0, 85.0, 10.0, 0.0, 0.0]}}, "tool.initial", "millimetres"),
    ({"tool": {"initial": [0.0, 0.06, 0.085, 10.0, 0.0, 0.0]}}, "tool.initial", "degrees"),
    ({"home": {"q": [0.0, -90.0, 90.0, -90.0, -90.0, 0.0]}}, "home.q", "degrees"),
    ({"reference": {"offset": 200.0}}, "reference.offset", "millimetres"),
    ({"sensor": {"range_m": [120.0, 350.0]}}, "sensor.range_m", "millimetres"),
])
def test_a_value_in_another_unit_is_named_with_the_unit(tmp_path, capsys, change, field, unit):
    """A TCP in mm, home joints in degrees, a plane offset or a range in mm: each was "home
    pose cannot see the reference: 0 of 30 rays ..." naming neither file nor field (an outside
    audit); now one line names both and the likely unit."""
    cell = make_cell(tmp_path, change)
    rc = main(["calibrate", "--config", str(cell), "--yes", "--dry-run",
               "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and f"field '{field}'" in err and f"{unit} given?" in err, err
    assert str(cell.name) in err and len(err.splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_a_home_outside_the_workspace_is_said_so(tmp_path, capsys):
    """Advice to jog the arm near home cannot help when home itself is outside the box."""
    cell = make_cell(tmp_path, {"limits": {"workspace": {"max": [-0.15, 0.25, 0.45]}}})
    rc = main(["calibrate", "--config", str(cell), "--yes", "--dry-run",
               "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "home itself is outside the workspace box" in err, err
    assert "limits.workspace" in err and str(cell.name) in err and "jog" not in err


def test_home_that_sees_nothing_stops_with_a_message(tmp_path):
    # the truth plane far below the sensor's range: nothing seen at home
    cell = make_cell(tmp_path, {"simulation": {"reference": {"offset": -0.3}}})
    with pytest.raises(Exception) as info:
        calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "r")),
                  Ui(yes=True))
    assert "home" in str(info.value) and "sees no point" in str(info.value)


def test_dry_run_of_a_hardware_cell(tmp_path):
    cell = make_cell(tmp_path, {"robot": {"driver": "ur", "host": free_loopback_host()},
                                "sensor": {"driver": "modbus", "profile": "modbus-tcp-stripe",
                                           "port": "127.0.0.1:9", "points": 16}})
    before = cell.read_text()
    rc = main(["calibrate", "--config", str(cell), "--yes", "--dry-run",
               "--out", str(tmp_path / "r")])
    assert rc == 0
    assert cell.read_text() == before                      # a dry run writes nothing back
    assert (tmp_path / "r" / "report.html").exists()
    header = json.loads((tmp_path / "r" / "calibration.jsonl").read_text().splitlines()[0])
    assert header["robot"]["version"] == "sim"


@pytest.mark.slow
def test_resume_continues_from_first_unfinished_pose(tmp_path):
    cell = make_cell(tmp_path)
    dev = _sim(cell)
    dev.sensor.fail_after = 2 + 5   # device check, home check, 5 poses; then it times out
    with pytest.raises(Exception, match="within"):
        calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "r")),
                  Ui(yes=True), devices=dev)
    ds = tmp_path / "r" / "calibration.jsonl"
    kept = ds.read_text().splitlines()
    assert len(kept) == 1 + 5
    out = calibrate(CalibrateOptions(str(cell), yes=True, resume=str(ds)), Ui(yes=True))
    lines = ds.read_text().splitlines()
    assert lines[:len(kept)] == kept                       # nothing finished was lost
    plan = json.loads((tmp_path / "r" / "calibration.jsonl.plan.json").read_text())
    assert [json.loads(s)["id"] for s in lines[1:]] == [p["id"] for p in plan["poses"]]
    assert out.exit_code == 0


@pytest.mark.slow
def test_resume_refuses_a_dataset_of_another_cell(tmp_path):
    cell = make_cell(tmp_path)
    calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "r")), Ui(yes=True))
    other = make_cell(tmp_path, {"sensor": {"kind": "point", "points": 1}}, filename="o.yaml")
    with pytest.raises(ConfigError, match="not recorded with this cell") as e:
        calibrate(CalibrateOptions(str(other), yes=True,
                                   resume=str(tmp_path / "r" / "calibration.jsonl")),
                  Ui(yes=True))
    # which cell it was, and what differs (it had said only "made for other settings")
    assert "the cell 'test-stripe-plane'" in str(e.value) and "sensor.kind" in str(e.value)
    # a dataset that is not there is said so (it was "no plan file beside the dataset")
    with pytest.raises(ConfigError, match="no such dataset: nothing to resume"):
        calibrate(CalibrateOptions(str(cell), yes=True, resume=str(tmp_path / "none.jsonl")),
                  Ui(yes=True))


def _example_cell(tmp_path, name: str, **tolerances):
    data = yaml.safe_load((REPO / "config" / "cells" / f"{name}.yaml").read_text())
    data.setdefault("tolerances", {}).update(tolerances)
    data.setdefault("plan", {})["candidates"] = 800      # quicker planning for the tests
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.slow
def test_cell_mount_calibrate_and_verify_with_spikes(tmp_path):
    # the sensor stands in the cell, a plane rides on the flange; the simulation has spikes
    cell = _example_cell(tmp_path, "cell-stripe-plane", position_std_mm=0.5, rms_mm=0.2)
    out = calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "c")),
                    Ui(yes=True))
    assert out.exit_code == 0 and out.written_back
    err_mm = np.linalg.norm(out.result.sensor_pose.t - _truth(cell).t) * 1000
    assert err_mm < 3 * np.linalg.norm(out.spec["std"]["position"]) * 1000
    v = verify(str(cell), Ui(yes=True), out_dir=str(tmp_path / "v"))
    assert v.passed and v.rms < 5e-5


@pytest.mark.slow
def test_point_sensor_beam_rotation_is_expected_not_a_failure(tmp_path):
    cell = _example_cell(tmp_path, "point-sphere", position_std_mm=0.5)
    out = calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "c")),
                    Ui(yes=True))
    assert out.spec["unobservable"]                        # the solver names the beam roll
    assert out.exit_code == 0 and out.ok and not out.problems
    assert verify(str(cell), Ui(yes=True), out_dir=str(tmp_path / "v")).passed


@pytest.mark.slow
def test_jogged_home_is_read_from_the_robot(tmp_path):
    cell = make_cell(tmp_path)
    dev = _sim(cell)
    dev.robot.connect()
    q_jog = np.array([0.05, -1.6, 1.55, -1.52, -1.57, 0.1])
    dev.robot.move_j(q_jog, 1.0, 1.0)                    # the person jogs here
    out = calibrate(CalibrateOptions(str(cell), jog=True, out_dir=str(tmp_path / "r")),
                    Ui(answers=["", "y", "n"]), devices=dev)
    plan = json.loads((tmp_path / "r" / "calibration.jsonl.plan.json").read_text())
    assert np.allclose(plan["home"]["q"], q_jog)
    assert out.ok and not out.written_back               # the last answer declined write-back


def test_verify_dry_run_of_a_hardware_cell(tmp_path, capsys):
    cell = make_cell(tmp_path, {"robot": {"driver": "ur", "host": free_loopback_host()},
                                "sensor": {"driver": "modbus", "profile": "modbus-tcp-stripe",
                                           "port": free_address(), "points": 16},
                                "tool": {"calibrated": {"pose": [0.0125, -0.0185, 0.0815,
                                                                 0.012, -0.008, 0.115],
                                                        "time": "2026-01-01T00:00:00Z",
                                                        "reference": {
                                                            "kind": "plane",
                                                            "normal": [0.001, -0.002, 1.0],
                                                            "offset": 0.2013}}}})
    capsys.readouterr()
    rc = main(["verify", "--config", str(cell), "--dry-run", "--json", "--yes",
               "--out", str(tmp_path / "v")])
    obj = json.loads(capsys.readouterr().out.strip())
    assert rc == 0 and obj["pass"] is True
    assert (tmp_path / "v" / "verify-report.html").exists()


class _CountingRobot:
    """A simulated robot that counts stops and can fail its n-th move."""

    def __init__(self, inner, fail_move: int):
        self.inner, self.fail_move, self.stops, self.moves = inner, fail_move, 0, 0
        self.name = inner.name

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def move_j(self, q, v, a):
        self.moves += 1
        if self.moves == self.fail_move:
            raise KeyboardInterrupt
        return self.inner.move_j(q, v, a)

    def stop(self):
        self.stops += 1
        self.inner.stop()


def test_engine_stops_the_robot_on_interrupt_and_keeps_finished_poses(tmp_path):
    cell = make_cell(tmp_path)
    dev = _sim(cell)
    dev.robot = _CountingRobot(dev.robot, fail_move=1 + 4)    # home, 3 poses, then Ctrl-C
    with pytest.raises(KeyboardInterrupt):
        calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "r")),
                  Ui(yes=True), devices=dev)
    assert dev.robot.stops == 1
    lines = (tmp_path / "r" / "calibration.jsonl").read_text().splitlines()
    assert [json.loads(s)["id"] for s in lines[1:]] == [0, 1, 2]


@pytest.mark.slow
def test_a_run_never_overwrites_a_dataset(tmp_path, capsys):
    cell = make_cell(tmp_path)
    out = str(tmp_path / "r")
    assert main(["calibrate", "--config", str(cell), "--yes", "--dry-run", "--out", out]) == 0
    before = (tmp_path / "r" / "calibration.jsonl").read_text()
    capsys.readouterr()
    assert main(["calibrate", "--config", str(cell), "--yes", "--dry-run", "--out", out]) == 2
    err = capsys.readouterr().err
    assert "calibration.jsonl" in err and "--resume" in err
    assert (tmp_path / "r" / "calibration.jsonl").read_text() == before


def test_an_interrupted_run_says_what_is_saved_and_how_to_go_on(tmp_path, capsys):
    cell = make_cell(tmp_path)
    dev = _sim(cell)
    dev.robot = _CountingRobot(dev.robot, fail_move=1 + 4)    # home, 3 poses, then Ctrl-C
    with pytest.raises(KeyboardInterrupt):
        calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "r")),
                  Ui(yes=True), devices=dev)
    plan = json.loads((tmp_path / "r" / "calibration.jsonl.plan.json").read_text())
    out = " ".join(capsys.readouterr().out.split())
    ds = tmp_path / "r" / "calibration.jsonl"
    assert f"3 of {len(plan['poses'])} poses saved in {ds}" in out
    assert f"go on with `cellcal calibrate --config {cell} --resume {ds}`" in out


def test_verify_shows_its_plan_and_a_no_moves_nothing(tmp_path):
    cell = make_cell(tmp_path)
    calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "c")), Ui(yes=True))
    dev = _sim(cell)
    with pytest.raises(Aborted, match="declined: nothing moved"):
        verify(str(cell), Ui(answers=["n"]), out_dir=str(tmp_path / "v"), devices=dev)
    assert dev.robot.moves == 0
    assert not (tmp_path / "v" / "verify.jsonl").exists()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stripe-plane", "point-sphere", "cell-stripe-plane"])
def test_verify_dry_run_works_on_every_example_cell(tmp_path, capsys, name):
    cell = _example_cell(tmp_path, name)
    capsys.readouterr()
    rc = main(["verify", "--config", str(cell), "--dry-run", "--yes", "--json",
               "--out", str(tmp_path / "v")])
    obj = json.loads(capsys.readouterr().out.strip())
    assert rc in (0, 1) and rc == (0 if obj["pass"] else 1)     # it ran and judged
    assert obj["rms"] > 0 and (tmp_path / "v" / "verify-report.html").exists()


def test_calibrate_does_not_resume_a_verify(tmp_path, capsys):
    """A verify cut short, resumed as a calibration: it moved the robot through the rest of the
    verify plan and solved those poses as a calibration (an outside audit). The plan beside the
    dataset says what it was made for, and the resume is refused before anything moves."""
    cell = make_cell(tmp_path)
    main(["verify", "--config", str(cell), "--dry-run", "--yes", "--out", str(tmp_path / "v")])
    plan = json.loads((tmp_path / "v" / "verify.jsonl.plan.json").read_text())
    assert plan["purpose"] == "verify"
    capsys.readouterr()
    rc = main(["calibrate", "--config", str(cell), "--dry-run", "--yes",
               "--resume", str(tmp_path / "v" / "verify.jsonl")])
    err = capsys.readouterr().err
    assert rc == 2 and "this is a verify plan, not a calibrate one" in err, err


def test_parts_a_plan_holds_stay_held_in_the_calibration(tmp_path):
    """A plan made with the reference held (known, not designed for) had it solved anyway by
    the calibration that ran it: the header held nothing, and 6 poses designed for the sensor
    alone gave 0.7 mm where 0.02 mm was predicted, exit 1 (an outside audit)."""
    cell = make_cell(tmp_path)
    plan_file = tmp_path / "held.plan.json"
    assert main(["plan", "--config", str(cell), "--hold", "reference", "--sim-seeds", "0",
                 "--out", str(plan_file)]) in (0, 3)
    assert json.loads(plan_file.read_text())["hold"] == ["reference"]
    main(["calibrate", "--config", str(cell), "--yes", "--dry-run", "--plan", str(plan_file),
          "--out", str(tmp_path / "r")])
    header = json.loads((tmp_path / "r" / "calibration.jsonl").read_text().splitlines()[0])
    assert header["hold"] == ["reference"]
    # the cell's own plan.hold reaches a calibration that makes its own plan
    held = make_cell(tmp_path, {"plan": {"hold": ["reference"]}}, filename="held.yaml")
    main(["calibrate", "--config", str(held), "--yes", "--dry-run", "--out", str(tmp_path / "h")])
    header = json.loads((tmp_path / "h" / "calibration.jsonl").read_text().splitlines()[0])
    assert header["hold"] == ["reference"]


def test_the_first_write_back_keeps_no_previous_value(tmp_path, capsys):
    # "previous value kept in tool.history" had been said beside an empty history
    cell = make_cell(tmp_path)
    assert main(["calibrate", "--config", str(cell), "--yes", "--out", str(tmp_path / "a")]) == 0
    out = " ".join(capsys.readouterr().out.split())      # (rich wraps at 80 columns)
    assert "the first stored frame; tool.initial is unchanged" in out
    assert main(["calibrate", "--config", str(cell), "--yes", "--out", str(tmp_path / "b")]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "previous value kept in tool.history" in out and "from the stored frame" in out
    assert len(yaml.safe_load(cell.read_text())["tool"]["history"]) == 1


def test_the_report_and_history_give_the_one_sigma_the_tolerances_use(tmp_path):
    # the report's "achieved" column and the history line had the model's one-sigma, the cell
    # file the larger of model and jackknife (an outside audit)
    from cellcal.procedures.report_facts import sigma_rows
    spec = {"std": {"position": [1e-5] * 3, "orientation": [1e-6] * 3},
            "std_larger": {"position": [2e-5] * 3, "orientation": [3e-6] * 3}}
    rows = sigma_rows({}, spec)
    assert rows[0][2] == "0.0200 mm" and rows[3][2].startswith("0.0002 deg")
    cell = make_cell(tmp_path)
    out = calibrate(CalibrateOptions(str(cell), yes=True, out_dir=str(tmp_path / "r")),
                    Ui(yes=True))
    line = json.loads(cell.with_name("cell.history.jsonl").read_text().splitlines()[-1])
    assert line["std"] == out.spec["std_larger"]
