"""A cell file that cannot be read (a directory, not UTF-8 text, permission denied, any other
OSError) is one line on stderr naming the file, exit 2, in every command that loads a cell;
never a traceback."""

import errno
import os
import shutil
from pathlib import Path

import pytest

from cellcal import config
from cellcal.errors import ConfigError
from cellcal.procedures.cli import main

CELL = Path(__file__).resolve().parents[2] / "config" / "cells" / "stripe-plane.yaml"

COMMANDS = [
    ["history", "--config"],
    ["plan", "--config"],
    ["verify", "--dry-run", "--yes", "--config"],
    ["robot", "status", "--cell"],
]


def _one_error_line(err: str, path) -> str:
    assert "Traceback" not in err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert str(path) in lines[0]
    return lines[0]


def _not_utf8(tmp_path) -> Path:
    path = tmp_path / "latin1.yaml"
    text = CELL.read_text(encoding="utf-8")
    path.write_bytes(b"# caf\xe9 on line 1\n" + text.encode("utf-8"))
    return path


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: " ".join(c[:2]))
def test_a_directory_as_the_cell_file(tmp_path, capsys, cmd):
    path = tmp_path / "cell.yaml"
    path.mkdir()
    rc = main([*cmd, str(path)])
    line = _one_error_line(capsys.readouterr().err, path)
    assert rc == 2
    assert "cannot read" in line and "directory" in line


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: " ".join(c[:2]))
def test_a_cell_file_that_is_not_utf8(tmp_path, capsys, cmd):
    path = _not_utf8(tmp_path)
    rc = main([*cmd, str(path)])
    line = _one_error_line(capsys.readouterr().err, path)
    assert rc == 2
    assert "not UTF-8 text at line 1" in line


def test_the_loader_names_the_file_and_line_not_utf8(tmp_path):
    path = tmp_path / "cell.yaml"
    path.write_bytes(CELL.read_bytes() + b"\n# \xff\n")
    line_no = path.read_bytes().count(b"\n")
    with pytest.raises(ConfigError) as e:
        config.load_cell(path)
    assert str(e.value) == f"{path}: not UTF-8 text at line {line_no}"
    # the other cases still say what they said, and a readable cell still loads
    with pytest.raises(ConfigError, match="no such file"):
        config.load_cell(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML at line"):
        config.load_cell(bad)
    assert config.load_cell(CELL).name


@pytest.mark.parametrize("code", [errno.EACCES, errno.EIO, errno.ENAMETOOLONG])
def test_any_oserror_opening_the_cell_file(tmp_path, capsys, monkeypatch, code):
    """Permission denied among them, raised by the loader's ``open`` (a real ``chmod 000``
    proves nothing where the tests run as root, who reads any file)."""
    path = tmp_path / "cell.yaml"
    shutil.copy(CELL, path)

    def refuse(file, *args, **kwargs):
        if str(file) == str(path):
            raise OSError(code, os.strerror(code), str(file))
        return open(file, *args, **kwargs)

    monkeypatch.setattr(config, "open", refuse, raising=False)  # the loader's open only
    rc = main(["verify", "--dry-run", "--yes", "--config", str(path)])
    line = _one_error_line(capsys.readouterr().err, path)
    assert rc == 2 and f"cannot read: {os.strerror(code)}" in line
