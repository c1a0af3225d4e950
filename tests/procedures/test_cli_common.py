"""The one command line: building the parser imports nothing heavy, a closed stdout ends
quietly, SIGTERM ends any command with 143 (nothing moved before approval), and a saved plan
runs with ``calibrate --plan`` only on the cell it was made for."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from cellcal.procedures.cli import main

from proc_helpers import make_cell

REPO = Path(__file__).resolve().parents[2]
CELLS = REPO / "config" / "cells"
HEAVY = ("matplotlib", "pymodbus", "serial", "rtde_control", "rtde_receive", "pydantic",
         "pinocchio", "scipy")


def _cellcal(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "cellcal.procedures.cli", *args], **kw)


def test_building_the_parser_imports_no_heavy_module():
    code = ("import sys; from cellcal.procedures.cli import build_parser; build_parser(); "
            "print(' '.join(sorted(m for m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    loaded = {m.split(".")[0] for m in out}
    assert not loaded & set(HEAVY), loaded & set(HEAVY)
    assert not [m for m in out if m.startswith("cellcal.procedures.")
                and not m.startswith("cellcal.procedures.cli")]
    assert "cellcal.procedures.cli.solve" in out          # the commands were registered


@pytest.mark.parametrize("args", [
    ("plan", "--config", str(CELLS / "point-sphere.yaml"), "--json", "--candidates", "200"),
    ("solve", str(CELLS.parent / "datasets" / "stripe-plane.jsonl")),     # rich's tables
])
def test_a_closed_stdout_ends_quietly(args):
    r, w = os.pipe()
    os.close(r)                                             # nobody reads: the write fails
    p = _cellcal(*args, stdout=w, stderr=subprocess.PIPE)
    os.close(w)
    err = p.communicate(timeout=300)[1].decode()
    assert p.returncode == 141, err
    assert "Traceback" not in err and "BrokenPipe" not in err


def test_sigterm_at_the_question_ends_with_143_and_nothing_moved(tmp_path):
    cell = make_cell(tmp_path)
    out = tmp_path / "r"
    p = _cellcal("calibrate", "--config", str(cell), "--out", str(out),
                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen = b""
    while b"Start the calibration run" not in seen:        # waits for the person's answer
        chunk = p.stdout.read1(4096)
        assert chunk, (seen.decode(), p.stderr.read().decode())
        seen += chunk
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143
    assert "cellcal calibrate: terminated" in err.decode() and "Traceback" not in err.decode()
    assert not (out / "calibration.jsonl").exists()


def test_calibrate_runs_a_saved_plan_of_its_own_cell_only(tmp_path, capsys):
    cell = make_cell(tmp_path)
    plan_path = tmp_path / "p.json"
    assert main(["plan", "--config", str(cell), "--out", str(plan_path)]) in (0, 3)
    saved = json.loads(plan_path.read_text())
    assert saved["format"] == "cellcal-plan" and saved["version"] == 2
    assert saved["fingerprint"].startswith("sha256:")
    assert main(["calibrate", "--config", str(cell), "--plan", str(plan_path), "--yes",
                 "--dry-run", "--out", str(tmp_path / "r")]) == 0
    lines = (tmp_path / "r" / "calibration.jsonl").read_text().splitlines()
    assert [json.loads(s)["id"] for s in lines[1:]] == [p["id"] for p in saved["poses"]]
    kept = json.loads((tmp_path / "r" / "calibration.jsonl.plan.json").read_text())
    assert [p["id"] for p in kept["poses"]] == [p["id"] for p in saved["poses"]]
    assert np.allclose([p["q"] for p in kept["poses"]], [p["q"] for p in saved["poses"]])
    # another cell (other workspace): refused before anything moves, one line naming the file
    other = make_cell(tmp_path, {"limits": {"workspace": {"min": [-0.8, -0.5, 0.25]}}},
                      filename="other.yaml")
    capsys.readouterr()
    assert main(["calibrate", "--config", str(other), "--plan", str(plan_path), "--yes",
                 "--dry-run", "--out", str(tmp_path / "r2")]) == 2
    err = capsys.readouterr().err.strip()
    assert "p.json" in err and "fingerprint" in err and len(err.splitlines()) == 1
    # the field that changed is named, not the list of every field a plan depends on
    assert "limits differs" in err and "reference" not in err and "mount" not in err
    assert not (tmp_path / "r2").exists()
    # the noise the poses were chosen for: a plan for another noise showed its old prediction
    # beside a run that achieved 2.7 times it (an outside audit)
    noisier = make_cell(tmp_path, {"sensor": {"noise_m": 5e-5}}, filename="noisier.yaml")
    assert main(["calibrate", "--config", str(noisier), "--plan", str(plan_path), "--yes",
                 "--dry-run", "--out", str(tmp_path / "r3")]) == 2
    assert "sensor.noise_m 1e-05 in the plan, 5e-05 now" in capsys.readouterr().err


def test_a_refused_plan_names_a_short_setting_with_both_values(tmp_path, capsys):
    cell = make_cell(tmp_path)
    plan_path = tmp_path / "p.json"
    assert main(["plan", "--config", str(cell), "--out", str(plan_path)]) in (0, 3)
    other = make_cell(tmp_path, {"robot": {"model": "UR10e"}}, filename="other.yaml")
    capsys.readouterr()
    assert main(["calibrate", "--config", str(other), "--plan", str(plan_path), "--yes",
                 "--dry-run", "--out", str(tmp_path / "r2")]) == 2
    err = capsys.readouterr().err
    assert 'robot.model "UR5e" in the plan, "UR10e" now' in err and "limits" not in err
    # a plan that does not say what it was made for (its settings dropped or edited): every
    # field it depends on is listed
    saved = json.loads(plan_path.read_text())
    saved["settings"]["limits"] = "edited"
    plan_path.write_text(json.dumps(saved))
    assert main(["calibrate", "--config", str(other), "--plan", str(plan_path), "--yes",
                 "--dry-run", "--out", str(tmp_path / "r3")]) == 2
    err = capsys.readouterr().err
    assert "mount, robot.model" in err and "must be the same" in err


def test_a_saved_plan_whose_home_is_not_the_cells_says_so(tmp_path, capsys):
    """A cell whose home was changed after its plan was saved: the plan still fits the cell
    (the home is not part of the fingerprint), but its run starts at the plan's home, and the
    person approving it is told before anything moves."""
    cell = make_cell(tmp_path)
    plan_path = tmp_path / "p.json"
    assert main(["plan", "--config", str(cell), "--out", str(plan_path)]) in (0, 3)
    q = yaml.safe_load(cell.read_text())["home"]["q"]
    moved = make_cell(tmp_path, {"home": {"q": [q[0] + 0.05] + q[1:]}}, filename="moved.yaml")
    capsys.readouterr()
    assert main(["calibrate", "--config", str(moved), "--plan", str(plan_path), "--yes",
                 "--dry-run", "--out", str(tmp_path / "r")]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "this plan's home is not the cell's home" in out and "deg apart" in out
    # its own cell: no such sentence
    assert main(["calibrate", "--config", str(cell), "--plan", str(plan_path), "--yes",
                 "--dry-run", "--out", str(tmp_path / "r2")]) == 0
    assert "plan's home" not in capsys.readouterr().out


def test_a_yes_no_question_shows_its_hint():
    """The ``[y/N]`` hint was read as rich markup and dropped: the question gave no hint of
    the default or of what to type (an outside audit)."""
    import io

    from rich.console import Console

    from cellcal.procedures.ui import Ui
    for default, hint in ((False, "[y/N]"), (True, "[Y/n]")):
        out = io.StringIO()
        ui = Ui(answers=[""], console=Console(file=out, width=200))
        assert ui.confirm("Start the run?", default) is default
        assert f"Start the run? {hint}" in out.getvalue()


@pytest.mark.parametrize("edit, field, words", [
    (lambda d: d["poses"][3].update(q=d["poses"][3]["q"][:5]), "poses[3].q", "5 values"),
    (lambda d: d["poses"][2].update(flange=[1, 2]), "poses[2].flange", "2 values"),
    (lambda d: d["poses"][1]["q"].__setitem__(1, "x"), "poses[1].q", "not all finite"),
    (lambda d: d.pop("home"), "home", "missing"),
    (lambda d: d.pop("criterion"), "criterion", "missing"),
    # the table approved is drawn from the flange poses, the robot driven by the joints: a file
    # where they disagree (by 1.5 m here) ran other poses than the ones shown (an outside audit)
    (lambda d: d["poses"][2]["flange"].__setitem__(0, -2.0), "poses[2].q", "from the pose's"),
    (lambda d: d["home"]["q"].__setitem__(0, d["home"]["q"][0] + 0.01), "home.q", "mm /"),
])
def test_a_damaged_plan_file_names_the_pose_and_field(tmp_path, capsys, edit, field, words):
    """A hand-edited plan had given a numpy reshape message ("cannot reshape array of size 5
    into shape (6,)") naming no pose."""
    cell = make_cell(tmp_path)
    plan_path = tmp_path / "p.json"
    assert main(["plan", "--config", str(cell), "--out", str(plan_path)]) in (0, 3)
    saved = json.loads(plan_path.read_text())
    edit(saved)
    plan_path.write_text(json.dumps(saved))
    capsys.readouterr()
    assert main(["calibrate", "--config", str(cell), "--plan", str(plan_path), "--yes",
                 "--dry-run", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert f"field '{field}'" in err and words in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_the_plan_table_says_what_the_speed_limit_caps(tmp_path, capsys, monkeypatch):
    """"max speed 250 mm/s linear" read as a cap on the flange, which joint moves exceed (0.33
    m/s measured by an outside audit): the table says the sensor is what is capped."""
    monkeypatch.setenv("COLUMNS", "250")              # the table's row on one line
    cell = make_cell(tmp_path, {"limits": {"sensor_speed_m_s": 0.08}})
    main(["calibrate", "--config", str(cell), "--dry-run", "--out", str(tmp_path / "r")])
    out = " ".join(capsys.readouterr().out.split())
    assert "the sensor at most 80 mm/s (the flange may be faster on joint moves)" in out


def test_plan_says_when_calibrate_would_refuse_its_paths(tmp_path, capsys):
    # seed 2 of the example stripe cell: "reached", exit 0, and then refused by calibrate's
    # path check ("the move to pose #6: the sensor body leaves the workspace box"; an outside
    # audit). The plan now says so, exit 3, and calibrate's refusal says what to do.
    cell = "config/cells/stripe-plane.yaml"
    out = tmp_path / "s2.json"
    assert main(["plan", "--config", cell, "--seed", "2", "--sim-seeds", "0",
                 "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "the move to pose #6" in err and "`cellcal calibrate` will refuse this plan" in err
    assert main(["calibrate", "--config", cell, "--plan", str(out), "--yes", "--dry-run",
                 "--out", str(tmp_path / "r")]) == 2
    assert "another plan (plan.seed, or `cellcal plan --seed`) gives other poses" in \
        capsys.readouterr().err
