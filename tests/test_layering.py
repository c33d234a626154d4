"""The dependency direction of design.md, read from every import in the packages' source."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("storage", "scene", "lidar", "completion", "experiments")
ALLOWED = {
    "storage": set(),
    "scene": {"storage"},
    "lidar": {"scene", "storage"},
    "completion": {"storage"},
    "experiments": {"storage", "scene", "lidar", "completion"},
}


def imported_packages(path: Path) -> set[str]:
    """Our top-level packages that a file imports, at module level or inside functions."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found |= {n.split(".")[0] for n in names if n.split(".")[0] in PACKAGES}
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_each_package_imports_only_what_design_md_allows(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    wrong = {
        str(f.relative_to(ROOT)): sorted(imported_packages(f) - ALLOWED[package] - {package}) for f in files
    }
    assert {f: w for f, w in wrong.items() if w} == {}


def test_the_checker_sees_imports_inside_functions(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("import numpy\n\ndef f():\n    from lidar.scan import scan\n    import scene.model\n")
    assert imported_packages(source) == {"lidar", "scene"}
