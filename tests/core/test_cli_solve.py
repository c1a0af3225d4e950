"""``cellcal solve`` and ``cellcal convert`` as a user runs them: exit codes, one-line errors."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cellcal.dataset import write_dataset
from cellcal.procedures.cli import main
from synthetic import make_dataset

ROOT = Path(__file__).resolve().parents[2]


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_solve_json_follows_the_spec(capsys, tmp_path):
    p = tmp_path / "d.jsonl"
    write_dataset(p, make_dataset(seed=3))
    code, out, _ = run(capsys, "solve", str(p), "--json")
    assert code == 0
    res = json.loads(out)
    spec = {"sensor_pose", "reference", "converged", "iterations", "rms", "max_abs", "std",
            "unobservable", "outliers"}
    added = {"exit", "std_empirical", "std_larger", "weights", "prediction_error", "noise",
             "noise_model", "noise_check", "noise_dof", "rejected_share", "skipped_poses",
             "silent_poses", "residual_patterns", "sensor_distortions", "radius_check",
             "warnings", "ambiguous", "alternatives", "clutter", "failure"}
    assert set(res) == spec | added
    assert res["exit"] == 0 and res["ambiguous"] is None and res["clutter"] is None
    assert res["failure"] is None
    assert all(e >= m for e, m in zip(res["std_larger"]["position"], res["std"]["position"]))
    assert len(res["sensor_pose"]) == 6 and res["converged"] is True
    assert len(res["std"]["position"]) == 3 and all(v > 0 for v in res["std"]["orientation"])
    truth = np.array(make_dataset(seed=3).header.truth["sensor_pose"])
    assert np.abs(np.array(res["sensor_pose"][:3]) - truth[:3]).max() < 1e-3


def test_solve_for_people_and_unobservable_exit_3(capsys):
    """The table people read shows the numbers of the JSON result, in mm and degrees, with the
    beam rotation of a point sensor shown as undetermined and named."""
    path = str(ROOT / "config" / "datasets" / "point-sphere.jsonl")
    code, out, _ = run(capsys, "solve", path)
    assert code == 3
    code_json, out_json, _ = run(capsys, "solve", path, "--json")
    res = json.loads(out_json)
    assert code_json == 3
    # one row per component: the noise model's, the jackknife's and the larger one-sigma
    cell = r"([0-9.]+ (?:mm|deg)|n/a)"
    rows = {m[1]: m.groups()[1:] for m in re.finditer(
        rf"│ (r?[xyz])\b[^│]*│ {cell}\s+│ {cell}\s+│ {cell}\s+│", out)}
    assert sorted(rows) == ["rx", "ry", "rz", "x", "y", "z"], out
    for k, axis in enumerate(["x", "y", "z", "rx", "ry", "rz"]):
        scale, unit = (1000.0, "mm") if k < 3 else (np.degrees(1.0), "deg")
        part = "position" if k < 3 else "orientation"
        for shown, key in zip(rows[axis], ("std", "std_empirical", "std_larger")):
            value = res[key][part][k % 3]
            if value is None:
                assert shown == "n/a" and axis == "rz"
                continue
            number, shown_unit = shown.split()
            assert shown_unit == unit
            digits = len(number.split(".")[1])
            assert float(number) == pytest.approx(value * scale, abs=0.51 * 10 ** -digits)
            assert value * scale >= 10 ** (-digits + 1)        # two significant digits at least
    m = re.search(r"Residuals: rms ([0-9.]+) mm, max ([0-9.]+) mm", out)
    assert float(m[1]) == pytest.approx(res["rms"] * 1000, abs=6e-5)
    assert float(m[2]) == pytest.approx(res["max_abs"] * 1000, abs=6e-5)
    assert "rotation about the sensor's z axis (the beam) (held at its first guess)" in out
    flat = " ".join(out.replace("│", " ").split())         # table cells may wrap
    for a, v in zip("XYZ", res["sensor_pose"]):             # the pendant row, in mm
        assert f"{a} {v * 1000:.3f}" in flat, (a, out)


@pytest.mark.parametrize("content,where", [
    ("not json\n", "line 1"),
    ('{"format": "cellcal-dataset", "version": 9}\n', "version 9"),
    ("", "empty"),
])
def test_unreadable_files_exit_2_with_one_line(capsys, tmp_path, content, where):
    p = tmp_path / "bad.jsonl"
    p.write_text(content)
    code, out, err = run(capsys, "solve", str(p))
    assert code == 2 and where in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_header_only_dataset_exits_2(capsys, tmp_path):
    p = tmp_path / "h.jsonl"
    ds = make_dataset(seed=1)
    ds.samples = []
    write_dataset(p, ds)
    code, _, err = run(capsys, "solve", str(p))
    assert code == 2 and "points" in err


def test_five_number_pose_names_line_and_field(capsys, tmp_path):
    p = tmp_path / "five.jsonl"
    write_dataset(p, make_dataset(seed=1))
    lines = p.read_text().splitlines()
    s = json.loads(lines[3])
    s["flange"] = s["flange"][:5]
    lines[3] = json.dumps(s)
    p.write_text("\n".join(lines) + "\n")
    code, _, err = run(capsys, "solve", str(p))
    assert code == 2 and "line 4" in err and "'flange'" in err


def test_convert_round_trips(capsys):
    code, out, _ = run(capsys, "convert", "--kuka", "100", "20", "300", "90", "0", "0", "--json")
    assert code == 0
    d = json.loads(out)
    assert np.allclose(d["ur"][:3], [0.1, 0.02, 0.3])
    assert np.allclose(d["ur"][3:], [0, 0, np.pi / 2])
    code, out, _ = run(capsys, "convert", "--ur", *map(str, d["ur"]), "--json")
    assert np.allclose(json.loads(out)["kuka"], [100, 20, 300, 90, 0, 0])
    code, _, err = run(capsys, "convert", "--abb", "0", "0", "0", "0", "0", "0", "0")
    assert code == 2 and "quaternion" in err


def test_console_script_is_installed():
    exe = Path(sys.executable).parent / "cellcal"
    out = subprocess.run([str(exe), "solve", str(ROOT / "config" / "datasets" / "stripe-plane.jsonl"),
                          "--json"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["converged"] is True
