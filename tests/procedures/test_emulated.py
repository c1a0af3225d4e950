"""The procedures end to end on the loopback emulators, through the real ur_rtde and pymodbus
clients: the demo, Ctrl-C mid-move, a run killed mid-way and resumed, a failing device check."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cellcal.dataset import read_dataset
from cellcal.geometry import Pose
from cellcal.procedures.cli import main
from cellcal.procedures.demo import SENSOR_TRUTH
from cellcal.solver import solve

from emulated import emulated_cell
from free_address import free_address

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def _calibrate_process(cell: Path, out: Path, *extra: str,
                       sigint_ignored: bool = False) -> subprocess.Popen:
    """``sigint_ignored``: started as a script's or a background job's child is, with SIGINT
    ignored (cellcal must still take Ctrl-C)."""
    return subprocess.Popen([sys.executable, "-m", "cellcal.procedures.cli", "calibrate",
                             "--config", str(cell), "--yes", "--out", str(out), *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=ENV, preexec_fn=(lambda: signal.signal(
                                signal.SIGINT, signal.SIG_IGN)) if sigint_ignored else None)


def _wait(cond, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.slow
def test_demo_json_and_truth_within_reported_sigma(tmp_path, capsys):
    rc = main(["demo", "--json", "--out", str(tmp_path / "demo")])
    out = capsys.readouterr().out.strip().splitlines()
    assert rc == 0
    summary = json.loads(out[-1])
    assert set(summary) == {"pass", "calibration", "verify_before_swap", "verify_after_swap",
                            "recalibration", "dataset", "report"}
    assert summary["pass"] is True
    assert summary["verify_before_swap"] == {"pass": True}
    assert summary["verify_after_swap"] == {"pass": False}
    for stage in ("calibration", "recalibration"):
        assert set(summary[stage]) == {"error_mm", "error_deg"}
        assert 0 < summary[stage]["error_mm"] < 0.3 and summary[stage]["error_deg"] < 0.03
    assert Path(summary["report"]).exists()
    # the first calibration, solved again from its dataset: truth within 3 reported sigma
    res = solve(read_dataset(summary["dataset"]))
    spec, truth = res.to_spec_dict(), Pose.from_ur(SENSOR_TRUTH)
    # the error in the covariance's own terms: position along the flange's axes, orientation
    # about the sensor's (estimate = truth moved by err)
    err = np.concatenate([res.sensor_pose.t - truth.t,
                          (truth.inverse() @ res.sensor_pose).log()[3:]])
    # judged, as calibrate judges its tolerances, on the larger of the model and the jackknife
    # one-sigma (the figure cellcal reports as how far to trust the result), with the model's
    # correlations: the error's Mahalanobis distance inside the chi-square(6) 99.9 % bound. A
    # sum of squared per-component z is not chi-square(6) here: x and the rotation about y are
    # correlated at about -0.8, and with honest one-sigmas that sum passed 22.46 in 1 of 40
    # simulated runs of this plan
    larger = np.array(spec["std_larger"]["position"] + spec["std_larger"]["orientation"])
    C = res.covariance[:6, :6]
    scale = larger / np.sqrt(np.diag(C))
    assert float(err @ np.linalg.solve(C * np.outer(scale, scale), err)) <= 22.46, err / larger
    assert np.all(np.abs(err / larger) <= 4.0), err / larger
    # the dataset came through the real drivers: UR model and version from the emulator
    header = json.loads(Path(summary["dataset"]).read_text().splitlines()[0])
    assert header["robot"]["version"].startswith("5.") and "truth" not in header


@pytest.mark.slow
def test_ctrl_c_mid_move_leaves_the_robot_stopped(tmp_path):
    with emulated_cell(tmp_path, speedup=0.5) as cell:
        proc = _calibrate_process(cell.path, tmp_path / "run", sigint_ignored=True)
        try:
            # wait for a plan move (after the first recorded pose, so not the move home)
            ds = tmp_path / "run" / "calibration.jsonl"

            def moving():
                if not ds.exists() or len(ds.read_text().splitlines()) < 2:
                    return None
                t = cell.control.truth()
                far = np.max(np.abs(np.subtract(t["q"], t["q_target"]))) > 0.05
                return t if t["moving"] and far else None
            during = _wait(moving, 30, "a move")
            proc.send_signal(signal.SIGINT)
            rc = proc.wait(15)
        finally:
            if proc.poll() is None:
                proc.kill()
        err = proc.stderr.read()
        assert rc == 130, err
        assert "interrupted" in err and "Traceback" not in err
        t1 = cell.control.truth()
        # a while of the emulator's own time later (not a wall-clock sleep: a busy machine
        # slows the emulator down as much as the test)
        t2 = _wait(lambda: (t := cell.control.truth())["sim_time"] >= t1["sim_time"] + 0.15
                   and t, 60, "the emulator's clock to advance")
        assert not t1["moving"] and not t2["moving"]
        assert np.allclose(t1["q"], t2["q"], atol=1e-9)                  # it stays put
        # stopped short of the target the move was heading for
        assert np.max(np.abs(np.subtract(t2["q"], during["q_target"]))) > 1e-3


@pytest.mark.slow
def test_killed_run_resumes_losing_no_finished_pose(tmp_path):
    # the solver's one-sigma uses the noise estimated from the residuals (issue 10), which on
    # 20 poses can put z just above the demo's 0.1 mm; this test is about the resume, so its
    # cell allows 0.2 mm (the judgement itself is tested in test_calibrate_sim); its watchdog
    # runs at 1 Hz, as a machine running the whole suite can starve this process for 0.25 s
    # (the default 4 Hz watchdog then stops the program, as it should: tests/ur test that)
    with emulated_cell(tmp_path, speedup=8.0,
                       changes={"tolerances": {"position_std_mm": 0.2},
                                "robot": {"watchdog_hz": 1.0}}) as cell:
        ds = tmp_path / "run" / "calibration.jsonl"
        proc = _calibrate_process(cell.path, tmp_path / "run")
        try:
            _wait(lambda: ds.exists() and len(ds.read_text().splitlines()) >= 1 + 4, 60,
                  "4 recorded poses")
            proc.send_signal(signal.SIGKILL)
            proc.wait(10)
        finally:
            if proc.poll() is None:
                proc.kill()
        kept = ds.read_bytes()
        kept_lines = [s for s in kept.decode().split("\n") if s]
        assert 1 + 4 <= len(kept_lines) < 1 + 20
        rc = main(["calibrate", "--config", str(cell.path), "--yes", "--resume", str(ds)])
        assert rc == 0
        lines = ds.read_text().splitlines()
        complete = kept_lines if kept.endswith(b"\n") else kept_lines[:-1]
        assert lines[:len(complete)] == complete                       # nothing lost
        plan = json.loads(Path(str(ds) + ".plan.json").read_text())
        ids = [json.loads(s)["id"] for s in lines[1:]]
        assert ids == [p["id"] for p in plan["poses"]]                 # each pose exactly once


def test_failing_devices_stop_the_run_before_any_motion(tmp_path, capsys):
    with emulated_cell(tmp_path, speedup=20.0, changes={}) as cell:
        cell.control.fault("protective_stop", at=None)
        nobody = free_address()
        text = cell.path.read_text().replace(cell.sensor.port, nobody)
        cell.path.write_text(text)
        before = cell.control.truth()
        rc = main(["calibrate", "--config", str(cell.path), "--yes", "--out",
                   str(tmp_path / "run")])
        err = capsys.readouterr().err
        assert rc == 2
        assert len(err.strip().splitlines()) == 1 and "nothing moved" in err
        assert "robot" in err and "sensor" in err and nobody in err
        after = cell.control.truth()
        assert after["q"] == before["q"] and not after["moving"]
        assert not (tmp_path / "run" / "calibration.jsonl").exists()


@pytest.mark.slow
def test_protective_stop_mid_run_is_reported_and_the_run_resumes(tmp_path):
    with emulated_cell(tmp_path, speedup=20.0) as cell:
        ds = tmp_path / "run" / "calibration.jsonl"
        proc = _calibrate_process(cell.path, tmp_path / "run")
        try:
            _wait(lambda: ds.exists() and len(ds.read_text().splitlines()) >= 1 + 3, 60,
                  "3 recorded poses")
            cell.control.fault("protective_stop", at=0.5)      # during the next move
            rc = proc.wait(30)
        finally:
            if proc.poll() is None:
                proc.kill()
        err = proc.stderr.read().strip()
        assert rc == 2, err
        # the cellcal message is one line (ur_rtde's C++ may print its own lines before it)
        last = err.splitlines()[-1]
        assert last.startswith("cellcal calibrate: ") and "protective stop" in last
        assert "Traceback" not in err
        recorded = len(ds.read_text().splitlines()) - 1
        assert 3 <= recorded < 20
        assert cell.control.truth()["safety"] != "normal" and not cell.control.truth()["moving"]
        cell.control.clear()                                   # the operator clears the stop
        assert main(["calibrate", "--config", str(cell.path), "--yes", "--resume", str(ds)]) == 0
        ids = [json.loads(s)["id"] for s in ds.read_text().splitlines()[1:]]
        assert sorted(ids) == list(range(len(ids))) and len(ids) == len(set(ids))
