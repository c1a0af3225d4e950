"""``cellcal init``'s checks before any device is touched, and the file it writes (an outside
audit: three of the four real stripe profiles failed after both devices were read, naming a
hidden temporary file; an unwritable --out was a traceback; a name like ``yes`` broke the
YAML)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from cellcal.drivers.sensors import load_profile
from cellcal.procedures.cli import main
from cellcal.procedures.init_cell import cell_text

#: an address nothing listens on: a check that reached the robot would fail on it instead
NOBODY = "127.0.0.1"


@pytest.mark.parametrize("profile", ["gocator-modbus", "baumer-ox-modbus", "sick-profiler2"])
def test_a_profile_measured_from_inside_its_range_is_refused_before_any_device(
        tmp_path, capsys, profile):
    out = tmp_path / "c.yaml"
    assert main(["init", "--host", NOBODY, "--profile", profile, "--port", "127.0.0.1:1",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"profile {profile}, field 'range_m'" in err and "zero_offset_m" in err
    assert "cannot connect" not in err and ".tmp" not in err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_an_out_that_cannot_be_written_is_refused_before_any_device(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")                       # a folder that is a file
    out = blocker / "c.yaml"
    assert main(["init", "--host", NOBODY, "--profile", "modbus-tcp-stripe", "--port",
                 "127.0.0.1:1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "cannot write the cell file here" in err
    assert "Traceback" not in err


def test_no_answer_is_said_once(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", open("/dev/null"))
    assert main(["init", "--out", str(tmp_path / "c.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.count("cellcal init:") == 1 and "no answer to 'robot address" in err


@pytest.mark.parametrize("name", ["yes", "12", "my: cell", "#cell", "[a, b]"])
def test_the_name_host_and_port_read_back_as_given(name):
    robot = {"model": "UR5e", "serial": "1", "version": "5.15",
             "q": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]}
    text = cell_text(name, "ur: 1", robot, load_profile("modbus-tcp-stripe"), "#port",
                     np.array([[0.0, 0.0, 0.2]]))
    data = yaml.safe_load(text)
    assert data["name"] == name and data["robot"]["host"] == "ur: 1"
    assert data["sensor"]["port"] == "#port"
