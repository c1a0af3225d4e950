"""The README's layout section names every module of the three layers, and only modules that
exist: the module map matches the code."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"cellcal": ROOT / "cellcal", "drivers": ROOT / "drivers",
          "procedures": ROOT / "procedures"}


def _layout() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return text.split("\n## Layout", 1)[1].split("\n## ", 1)[0]


def _modules() -> set[str]:
    """Paths relative to their layer (``ur/robot.py``), packages' ``__init__`` left out."""
    found = set()
    for base in LAYERS.values():
        for p in base.rglob("*.py"):
            if p.name not in ("__init__.py", "__main__.py") and "__pycache__" not in p.parts:
                found.add(p.relative_to(base).as_posix())
    return found


def test_every_module_is_named_in_the_layout():
    named = set(re.findall(r"`([\w/*]+\.py)`", _layout()))
    patterns = [re.compile(n.replace("*", r"\w+") + "$") for n in named if "*" in n]
    missing = sorted(m for m in _modules() if m not in named and
                     not any(p.match(m) for p in patterns) and
                     not m.startswith("cli/"))            # procedures/cli: one entry, `cli/`
    assert not missing, f"modules the README's layout does not name: {missing}"


def test_the_layout_names_no_module_that_is_gone():
    modules = _modules()
    named = {n for n in re.findall(r"`([\w/]+\.py)`", _layout()) if "/" in n or
             not n.startswith("test")}
    gone = sorted(n for n in named if n not in modules and not n.startswith("tests/"))
    assert not gone, f"the README's layout names modules that do not exist: {gone}"
