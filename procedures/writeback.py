"""Write a calibrated tool frame back into the cell YAML (``tool.calibrated``, the previous
value kept in ``tool.history``), comments and order kept. The values to type into a controller
are ``cellcal.formatting.export_lines``; the robot's active TCP is set by the engine
(``SetTcp``). The pose is UR ``[x, y, z, rx, ry, rz]`` (m, rad): ``T_flange_sensor`` for
``mount: flange``, ``T_base_sensor`` for ``mount: cell``.
"""

from __future__ import annotations

import os
import tempfile
from datetime import datetime, timezone
from pathlib import Path
from typing import Optional

import numpy as np

from cellcal.config import load_cell, load_yaml
from cellcal.errors import ConfigError
from cellcal.geometry import Pose


def _round(v, nd: int = 9) -> list[float]:
    return [round(float(x), nd) for x in v]


def _flow(value):
    """Lists as ``[a, b, c]`` (flow style) inside a round-trip document, mappings as blocks."""
    from ruamel.yaml.comments import CommentedMap, CommentedSeq  # noqa: PLC0415

    if isinstance(value, dict):
        m = CommentedMap()
        for k, v in value.items():
            m[k] = _flow(v)
        return m
    if isinstance(value, (list, tuple)):
        seq = CommentedSeq([_flow(v) for v in value])
        if all(not isinstance(v, (dict, list, tuple)) for v in value):
            seq.fa.set_flow_style()
        return seq
    return value


def replace_tool_block(text: str, tool: dict, robot_serial: Optional[str] = None) -> str:
    """The YAML ``text`` with its top-level ``tool`` mapping's ``calibrated`` and ``history``
    replaced by those of ``tool`` (and ``robot.serial`` set to ``robot_serial`` when given and
    the file names none); everything else (keys, comments, order, the comments inside
    ``tool`` such as the one on ``initial``) is kept (ruamel.yaml round trip)."""
    import io  # noqa: PLC0415

    from ruamel.yaml import YAML  # noqa: PLC0415
    from ruamel.yaml.comments import CommentedMap  # noqa: PLC0415

    rt = YAML()
    rt.preserve_quotes = True
    rt.width = 200
    doc = rt.load(text)
    block = doc.get("tool")
    if not isinstance(block, CommentedMap):
        block = CommentedMap()
        doc["tool"] = block
    for key, value in tool.items():
        if key == "initial" and key in block:
            continue  # the user's first guess stays as written
        block[key] = _flow(value)
    robot = doc.get("robot")
    if robot_serial and isinstance(robot, CommentedMap) and not robot.get("serial"):
        robot["serial"] = str(robot_serial)
    out = io.StringIO()
    rt.dump(doc, out)
    return out.getvalue()


def save_tool_frame(config_path: str | Path, pose: Pose, *, rms_m: Optional[float],
                    source: Optional[str], reference: Optional[dict] = None,
                    time: Optional[str] = None, robot_serial: Optional[str] = None,
                    std: Optional[dict] = None) -> dict:
    """Store ``pose`` as ``tool.calibrated`` in the cell YAML, the previous calibrated value
    moved to the end of ``tool.history``; ``robot_serial`` (the arm it was measured on) goes
    into ``robot.serial`` when the file has none (a later run on another arm is warned);
    ``std`` (``{"position": 3 x m, "orientation": 3 x rad}``, None where held): the pose's
    one-sigma, stored in mm and degrees (a verify tells a moved sensor from the frame's own
    error by it). The new file is checked with ``load_cell`` before it replaces the old one
    (atomically). Returns the new ``tool`` mapping."""
    path = str(config_path)
    data = load_yaml(path)
    tool = dict(data.get("tool") or {})
    if "initial" not in tool:
        raise ConfigError(path, "tool.initial", "missing field")
    history = list(tool.get("history") or [])
    if tool.get("calibrated"):
        history.append(tool["calibrated"])
    entry: dict = {"pose": _round(pose.as_ur()),
                   "time": time or datetime.now(timezone.utc).isoformat(timespec="seconds")}
    if rms_m is not None:
        entry["rms_m"] = round(float(rms_m), 9)
    if source:
        entry["source"] = str(source)
    if std:
        entry["std_position_mm"] = [None if v is None else round(float(v) * 1e3, 6)
                                    for v in std["position"]]
        entry["std_orientation_deg"] = [None if v is None else round(float(np.degrees(v)), 6)
                                        for v in std["orientation"]]
    if reference:
        entry["reference"] = {k: (_round(v) if isinstance(v, (list, tuple, np.ndarray))
                                  else (round(v, 9) if isinstance(v, float) else v))
                              for k, v in reference.items()}
    new_tool = {"initial": tool["initial"], "calibrated": entry, "history": history}
    with open(path, encoding="utf-8") as f:
        text = f.read()
    new_text = replace_tool_block(text, new_tool, robot_serial)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".cellcal-", suffix=".yaml", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(new_text)
            f.flush()
            os.fsync(f.fileno())
        try:
            load_cell(tmp)
        except ConfigError as e:
            raise ConfigError(path, e.field, f"the updated file would not load: {e}") from None
        try:
            os.chmod(tmp, os.stat(path).st_mode & 0o777)
        except OSError:
            pass
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return new_tool
