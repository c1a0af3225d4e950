"""``cellcal history`` over a history file with lines that are JSON but not history lines (a
field missing, of the wrong type, not finite, a pose of the wrong length): each is skipped with
a ``file:line`` warning naming the field, the good lines are still shown, ``--json`` prints
strict JSON (no NaN / Infinity) with only the good lines; never a traceback."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cellcal.procedures import history
from cellcal.procedures.cli import main

CELL = Path(__file__).resolve().parents[2] / "config" / "cells" / "stripe-plane.yaml"
T = "2024-01-01T00:00:00+00:00"

GOOD_VERIFY = {"time": "2024-01-02T00:00:00+00:00", "kind": "verify", "rms": 2e-5,
               "max_abs": 3e-5, "pass": True, "tolerance": 5e-5, "dataset": "/v.jsonl"}
GOOD_CALIBRATE = {"time": T, "kind": "calibrate", "pose": [0.01, 0, 0.15, 0, 0, 0.1],
                  "std": {"position": [1e-5, 2e-5, None], "orientation": [1e-5, 1e-5, 1e-5]},
                  "rms": 2e-5, "ok": True, "written_back": True, "dataset": "/c.jsonl",
                  "robot_noise": {"position": 3e-5, "orientation": None}}

# (a line, the field its warning names)
BAD = [
    ('{"time": "%s", "kind": "verify", "pass": true}' % T, "rms"),
    ('{"time": "%s", "kind": "verify", "rms": null, "max_abs": 1e-5, "pass": true}' % T, "rms"),
    ('{"time": "%s", "kind": "verify", "rms": "0.1", "max_abs": 1e-5, "pass": true}' % T, "rms"),
    ('{"time": "%s", "kind": "verify", "rms": true, "max_abs": 1e-5, "pass": true}' % T, "rms"),
    ('{"time": "%s", "kind": "verify", "rms": NaN, "max_abs": 1e-5, "pass": true}' % T, "rms"),
    ('{"time": "%s", "kind": "verify", "rms": 1e-5, "max_abs": Infinity, "pass": true}' % T,
     "max_abs"),
    ('{"time": "%s", "kind": "verify", "rms": 1e999, "max_abs": 1e-5, "pass": true}' % T, "rms"),
    ('{"time": "%s", "kind": "verify", "rms": -1e-5, "max_abs": 1e-5, "pass": true}' % T, "rms"),
    ('{"time": "%s", "kind": "verify", "rms": 1e-5, "max_abs": 1e-5}' % T, "pass"),
    ('{"time": "%s", "kind": "verify", "rms": 1e-5, "max_abs": 1e-5, "pass": "yes"}' % T, "pass"),
    ('{"time": "%s", "kind": "calibrate", "pose": [0, 0, 0.15], "ok": true, '
     '"written_back": true}' % T, "pose"),
    ('{"time": "%s", "kind": "calibrate", "pose": ["0", "0", "0.15", "0", "0", "0"], '
     '"ok": true, "written_back": true}' % T, "pose[0]"),
    ('{"time": "%s", "kind": "calibrate", "pose": [0, 0, 0.15, 1e300, 1e300, 0], '
     '"ok": true, "written_back": true}' % T, "pose[3]"),
    ('{"time": "%s", "kind": "calibrate", "ok": true, "written_back": true}' % T, "pose"),
    ('{"time": "%s", "kind": "calibrate", "pose": [0, 0, 0.15, 0, 0, 0], "ok": true, '
     '"written_back": true, "std": {"position": [1e-5, NaN, null]}}' % T, "std.position[1]"),
    ('{"time": "%s", "kind": "calibrate", "pose": [0, 0, 0.15, 0, 0, 0], "ok": true, '
     '"written_back": true, "robot_noise": {"orientation": 1e-4}}' % T, "robot_noise.position"),
    ('{"time": "%s", "kind": "calibrate", "pose": [0, 0, 0.15, 0, 0, 0], "ok": true, '
     '"written_back": true, "robot_noise": 3}' % T, "robot_noise"),
    ('{"time": 20240101, "kind": "verify", "rms": 1e-5, "max_abs": 1e-5, "pass": true}', "time"),
    ('{"time": "%s", "kind": "solve", "rms": 1e-5}' % T, "kind"),
]


def _cell(tmp_path) -> Path:
    path = tmp_path / "cell.yaml"
    shutil.copy(CELL, path)
    return path


def _write(cell: Path, lines: list[str]) -> Path:
    path = history.history_path(cell)
    path.write_text("".join(x + "\n" for x in lines), encoding="utf-8")
    return path


def _strict(text: str):
    def refuse(name):
        raise ValueError(f"{name} is not JSON")
    return json.loads(text, parse_constant=refuse)


def _warnings(err: str) -> list[str]:
    assert "Traceback" not in err
    return [x for x in err.splitlines() if x.strip()]


@pytest.mark.parametrize("line,field", BAD, ids=[f"{i}-{f}" for i, (_, f) in enumerate(BAD)])
def test_a_json_line_that_is_not_a_history_line_is_skipped_and_named(tmp_path, capsys, line,
                                                                     field):
    cell = _cell(tmp_path)
    path = _write(cell, [json.dumps(GOOD_CALIBRATE), line, json.dumps(GOOD_VERIFY)])
    rc = main(["history", "--config", str(cell)])
    out, err = capsys.readouterr()
    warnings = _warnings(err)
    assert rc == 0
    assert len(warnings) == 1
    assert warnings[0].startswith(f"{path}:2: ") and f"field '{field}'" in warnings[0]
    assert "skipped" in warnings[0]
    assert "calibrate  tool [10.000, 0.000, 150.000] mm" in out    # the good lines still shown
    assert "verify     rms 0.0200 mm, largest 0.0300 mm  PASS" in out

    rc = main(["history", "--config", str(cell), "--json"])
    out, err = capsys.readouterr()
    assert rc == 0
    assert _warnings(err) == warnings
    obj = _strict(out)
    assert obj["history"] == [GOOD_CALIBRATE, GOOD_VERIFY]        # the bad line not echoed


def test_json_output_is_strict_json_whatever_the_file_holds(tmp_path, capsys):
    cell = _cell(tmp_path)
    _write(cell, [line for line, _ in BAD] + [json.dumps(GOOD_VERIFY)])
    rc = main(["history", "--config", str(cell), "--json"])
    out, err = capsys.readouterr()
    assert rc == 0
    assert len(_warnings(err)) == len(BAD)
    assert _strict(out)["history"] == [GOOD_VERIFY]


def test_only_bad_lines_is_no_history(tmp_path, capsys):
    cell = _cell(tmp_path)
    path = _write(cell, [line for line, _ in BAD])
    assert main(["history", "--config", str(cell)]) == 2
    err = capsys.readouterr().err
    warnings = _warnings(err)
    assert len(warnings) == len(BAD) + 1 and "no history yet" in warnings[-1]
    assert all(w.startswith(f"{path}:") for w in warnings[:-1])
    assert main(["history", "--config", str(cell), "--json"]) == 2
    out, err = capsys.readouterr()
    assert _strict(out)["history"] == []


def test_lines_not_json_or_not_utf8_are_still_skipped(tmp_path, capsys):
    cell = _cell(tmp_path)
    path = history.history_path(cell)
    path.write_bytes(b"not json\n[1, 2]\n" + b'{"time": "2024\xff"}\n'
                     + json.dumps(GOOD_VERIFY).encode() + b"\n")
    assert main(["history", "--config", str(cell)]) == 0
    out, err = capsys.readouterr()
    warnings = _warnings(err)
    assert [w.split(": ")[0] for w in warnings] == [f"{path}:1", f"{path}:2", f"{path}:3"]
    assert "not UTF-8" in warnings[2]
    assert "verify     rms 0.0200 mm" in out


def test_a_history_file_that_is_a_directory(tmp_path, capsys):
    cell = _cell(tmp_path)
    history.history_path(cell).mkdir()
    assert main(["history", "--config", str(cell)]) == 2
    lines = _warnings(capsys.readouterr().err)
    assert len(lines) == 1 and str(history.history_path(cell)) in lines[0]
    assert "cannot read" in lines[0]


def test_the_drift_warning_ignores_bad_lines(tmp_path, capsys):
    cell = _cell(tmp_path)
    good = [json.dumps({**GOOD_VERIFY, "time": f"2024-01-0{d}T00:00:00+00:00",
                        "rms": 1e-5 + d * 4e-5}) for d in range(1, 6)]
    _write(cell, good[:2] + [BAD[4][0], BAD[2][0]] + good[2:])
    assert main(["history", "--config", str(cell), "--json"]) == 0
    out, err = capsys.readouterr()
    obj = _strict(out)
    assert len(obj["history"]) == 5 and obj["drift_warning"]
    assert len(_warnings(err)) == 2


def test_written_lines_pass_the_check_and_bad_ones_do_not_reach_the_plan(tmp_path):
    cell = _cell(tmp_path)
    history.record_verify(cell, 1e-5, 2e-5, True, 5e-5, tmp_path / "v.jsonl")
    history.record_calibration(cell, {"sensor_pose": [0, 0, 0.15, 0, 0, 0], "rms": 1e-5,
                                      "std": {"position": [1e-5] * 3,
                                              "orientation": [1e-5] * 3},
                                      "noise_model": {"robot_position": 2e-5,
                                                      "robot_orientation": 0.0}},
                               True, False, tmp_path / "c.jsonl")
    entries, warnings = history.load(cell)
    assert warnings == [] and [e["kind"] for e in entries] == ["verify", "calibrate"]

    bad_noise = {**GOOD_CALIBRATE, "robot_noise": {"position": "3e-5"}}
    _write(cell, [json.dumps(GOOD_CALIBRATE), json.dumps(bad_noise),
                  json.dumps(GOOD_CALIBRATE)])
    err = history.robot_error(cell)                # a TypeError in np.median before
    assert abs(err.position_m - 3e-5) < 1e-15 and "2 calibrations" in err.source


def test_the_program_itself(tmp_path):
    """The installed command, in its own process: warnings on stderr, strict JSON on stdout."""
    cell = _cell(tmp_path)
    path = _write(cell, [BAD[4][0], BAD[10][0], json.dumps(GOOD_VERIFY)])
    out = subprocess.run([sys.executable, "-m", "cellcal.procedures.cli", "history", "--config",
                          str(cell), "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr
    assert out.stderr.splitlines() == [
        f"{path}:1: not a history line (field 'rms': not a finite number), skipped",
        f"{path}:2: not a history line (field 'pose': List should have at least 6 items "
        "after validation, not 3), skipped"]
    assert _strict(out.stdout)["history"] == [GOOD_VERIFY]


def test_a_history_that_cannot_be_written_does_not_undo_a_calibration(tmp_path, capsys,
                                                                      monkeypatch):
    """A history file that cannot be written at the end of a run (a full disk; permissions
    cannot be tested as root) ended a finished calibration in a traceback after its
    write-back; now the result stands and a sentence says it is not in the history."""
    import yaml

    from cellcal.config import load_cell
    from cellcal.errors import ConfigError
    sys.path.insert(0, str(Path(__file__).parent))
    from proc_helpers import make_cell

    def full_disk(config_path, entry):
        raise ConfigError(str(history.history_path(config_path)), None,
                          "cannot write: No space left on device")
    monkeypatch.setattr(history, "append", full_disk)
    cell = make_cell(tmp_path)
    code = main(["calibrate", "--config", str(cell), "--yes", "--out", str(tmp_path / "r")])
    out = " ".join(capsys.readouterr().out.split())
    assert "this run is not recorded in the history" in out and "No space left" in out
    assert code == 0 and load_cell(cell).tool.calibrated is not None
    assert yaml.safe_load(cell.read_text())["tool"]["calibrated"]
