"""The layering rule: procedures -> drivers -> core; the core never imports a driver or a
procedure, drivers never import a procedure."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"core": ROOT / "cellcal", "drivers": ROOT / "drivers", "procedures": ROOT / "procedures"}
FORBIDDEN = {"core": ("cellcal.drivers", "cellcal.procedures"),
             "drivers": ("cellcal.procedures",), "procedures": ()}


def imported_modules(path: Path, package: str):
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:                     # relative import: resolve against the package
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                yield node.lineno, ".".join(base + ([node.module] if node.module else []))
            elif node.module:
                yield node.lineno, node.module


def package_of(layer: str, path: Path) -> str:
    rel = path.relative_to(LAYERS[layer]).with_suffix("")
    prefix = {"core": "cellcal", "drivers": "cellcal.drivers",
              "procedures": "cellcal.procedures"}[layer]
    parts = [prefix] + list(rel.parts[:-1])
    return ".".join(parts + [rel.parts[-1]])


def test_imports_only_point_down():
    bad = []
    for layer, folder in LAYERS.items():
        for path in folder.rglob("*.py"):
            pkg = package_of(layer, path)
            for lineno, mod in imported_modules(path, pkg):
                if any(mod == f or mod.startswith(f + ".") for f in FORBIDDEN[layer]):
                    bad.append(f"{path.relative_to(ROOT)}:{lineno} imports {mod}")
    assert not bad, "layering broken:\n" + "\n".join(bad)


def test_the_check_sees_a_violation(tmp_path):
    f = tmp_path / "x.py"
    f.write_text("from cellcal.drivers.sim import world\nimport cellcal.procedures.engine\n")
    mods = [m for _, m in imported_modules(f, "cellcal.x")]
    assert "cellcal.drivers.sim" in mods and "cellcal.procedures.engine" in mods
