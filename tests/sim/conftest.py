import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CELLS = ROOT / "config" / "cells"
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture
def cells_dir() -> Path:
    return CELLS
