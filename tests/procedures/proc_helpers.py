"""Helpers for the procedure tests: a copy of the simulated test cell with fields changed."""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

CELLS = Path(__file__).parent / "cells"


def _merge(base: dict, changes: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in changes.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def make_cell(folder: Path, changes: dict | None = None, name: str = "stripe-plane-sim",
              filename: str = "cell.yaml") -> Path:
    """Write ``cells/NAME.yaml`` with ``changes`` merged in (nested dicts) to ``folder``."""
    src = CELLS / f"{name}.yaml"
    path = Path(folder) / filename
    if not changes:
        path.write_text(src.read_text())
        return path
    data = _merge(yaml.safe_load(src.read_text()), changes)
    path.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    return path
