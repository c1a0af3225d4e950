"""``cellcal plan`` and ``cellcal simulate``: output, files, exit codes, one-line errors;
a simulated dataset solved recovers its truth within the reported one-sigma."""

import json
import re

import numpy as np
import pytest

from cellcal.dataset import read_dataset
from cellcal.geometry import Pose, so3_log
from cellcal.procedures.cli import main
from cellcal.solver import solve


def test_plan_prints_and_writes(cells_dir, tmp_path, capsys):
    out = tmp_path / "p.json"
    rc = main(["plan", "--config", str(cells_dir / "stripe-plane.yaml"), "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "poses chosen" in text
    assert "rejected candidates: unreachable" in text
    assert "target 0.05 mm / 0.02 deg with a 15% margin: reached" in text
    # the prediction beside a quick simulation of the plan (simulated world + solver)
    m = re.search(r"position +predicted ([0-9.]+) mm, simulated ([0-9.]+) mm, target 0.05 mm",
                  text)
    assert m, text
    predicted, simulated = float(m.group(1)), float(m.group(2))
    assert predicted <= 0.0425 + 1e-4
    assert 0.6 * predicted < simulated < 1.5 * predicted
    assert re.search(r"time of the run: about \d+ s \(moves \d+ s", text)
    assert "designed for the noise: sensor 0.0100 mm per point (data sheet)" in text
    data = json.loads(out.read_text())
    # the printed one-sigma is the written one, in mm and degrees
    for line, values, scale, unit in (
            ("position", data["predicted_std"]["position"], 1000.0, "mm"),
            ("orientation", data["predicted_std"]["orientation"], 180.0 / np.pi, "deg")):
        expected = ", ".join(f"{a} {v * scale:.4f} {unit}" for a, v in zip("xyz", values))
        assert f"  {line} " in text and expected in text, text
    data = json.loads(out.read_text())
    assert data["format"] == "cellcal-plan" and len(data["poses"]) >= 6
    assert set(data["rejected"]) >= {"workspace", "out_of_range", "singularity"}


def test_plan_json_and_a_point_sensors_beam_rotation_is_not_a_failure(cells_dir, capsys):
    rc = main(["plan", "--config", str(cells_dir / "point-sphere.yaml"), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert rc == 0            # only what a point sensor cannot see is left open
    assert data["predicted_std"]["orientation"][2] is None
    assert "beam" in data["unobservable"][0]["text"]
    # what the people's summary says beside the plan (CI had seen only target_met)
    assert data["noise_designed_for"]["robot_source"] == "data sheet"
    assert data["time_s"] > 0 and data["paths_refused"] == [] and data["held"] == []
    assert data["check"]["solved"] > 0 and len(data["check"]["spread_position_m"]) == 3


def test_plan_bad_input_is_one_line(cells_dir, tmp_path, capsys):
    rc = main(["plan", "--config", str(tmp_path / "missing.yaml")])
    err = capsys.readouterr().err
    assert rc == 2 and "missing.yaml" in err and "no such file" in err and "Traceback" not in err
    bad = tmp_path / "bad.yaml"
    bad.write_text((cells_dir / "stripe-plane.yaml").read_text().replace("model: UR5e",
                                                                         "model: UR6"))
    rc = main(["plan", "--config", str(bad)])
    err = capsys.readouterr().err
    assert rc == 2 and "UR6" in err and len(err.strip().splitlines()) == 1
    rc = main(["plan", "--config", str(cells_dir / "stripe-plane.yaml"), "--candidates", "3"])
    assert rc == 2 and "--candidates" in capsys.readouterr().err


def _errors(result, truth_pose):
    T = Pose.from_ur(truth_pose)
    dp = result.sensor_pose.t - T.t
    dw = so3_log(T.R.T @ result.sensor_pose.R)
    return np.concatenate([dp, dw])


@pytest.mark.parametrize("name", ["stripe-plane", "cell-stripe-plane"])
def test_simulate_writes_a_dataset_whose_solve_recovers_the_truth(cells_dir, tmp_path, capsys,
                                                                  name):
    out = tmp_path / "d.jsonl"
    rc = main(["simulate", "--config", str(cells_dir / f"{name}.yaml"), "--out", str(out),
               "--seed", "11"])
    assert rc == 0 and "poses" in capsys.readouterr().out
    ds = read_dataset(out)
    assert ds.header.truth is not None and ds.header.mount in ("flange", "cell")
    assert len(ds.samples) >= 6 and all(len(s.points) > 3 for s in ds.samples)
    assert [s.id for s in ds.samples] == list(range(len(ds.samples)))
    r = solve(ds)
    assert r.converged and not r.unobservable
    err = _errors(r, ds.header.truth["sensor_pose"])
    std = np.array(r.std_position + r.std_orientation, dtype=float)
    assert np.all(np.abs(err) < 4 * std), (err, std)
    # the initial guess was mm off: the solve really moved
    init = _errors(type("R", (), {"sensor_pose": ds.header.initial})(),
                   ds.header.truth["sensor_pose"])
    assert np.max(np.abs(init[:3])) > 1e-3


def test_simulate_refuses_to_overwrite(cells_dir, tmp_path, capsys):
    out = tmp_path / "d.jsonl"
    out.write_text("keep me\n")
    rc = main(["simulate", "--config", str(cells_dir / "point-sphere.yaml"), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "already exists" in err and out.read_text() == "keep me\n"


@pytest.mark.slow
def test_simulate_seed_changes_the_noise_only(cells_dir, tmp_path):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    cfg = str(cells_dir / "point-sphere.yaml")
    assert main(["simulate", "--config", cfg, "--out", str(a), "--seed", "1"]) in (0,)
    assert main(["simulate", "--config", cfg, "--out", str(b), "--seed", "2"]) in (0,)
    da, db = read_dataset(a), read_dataset(b)
    assert [s.q for s in da.samples] == [s.q for s in db.samples]
    pa = np.concatenate([s.points for s in da.samples])
    pb = np.concatenate([s.points for s in db.samples])
    assert pa.shape == pb.shape and not np.allclose(pa, pb)
