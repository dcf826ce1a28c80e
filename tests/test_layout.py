"""The house plan's import rules (README, Layout): each package imports only the layers below it, so that the
pure algorithms stay free of I/O and the autopilot and the simulator stay two programs."""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = {"geometry", "configs", "guidance", "drivers", "autopilot", "sitl", "harness", "benchmarks"}
ALLOWED = {
    "geometry": set(),
    "configs": {"geometry"},
    "guidance": {"geometry"},
    "drivers": {"configs", "geometry"},
    "autopilot": {"guidance", "drivers", "configs", "geometry"},
    "sitl": {"drivers", "configs", "geometry"},
    "harness": {"sitl", "drivers", "configs", "geometry"},  # and autopilot in inproc.py alone (below)
}
THIRD_PARTY = {"geometry": {"numpy"}, "guidance": {"numpy", "scipy"}}  # the pure layers' only libraries


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_each_package_imports_only_the_layers_below(package):
    for path in sorted((ROOT / package).rglob("*.py")):
        mine = _imports(path) & OURS - {package}
        allowed = ALLOWED[package] | ({"autopilot"} if path.name == "inproc.py" and package == "harness" else set())
        assert mine <= allowed, f"{path.relative_to(ROOT)} imports {sorted(mine - allowed)}"
        if package in THIRD_PARTY:
            libs = _imports(path) - OURS - set(sys.stdlib_module_names) - {"__future__"}
            assert libs <= THIRD_PARTY[package], f"{path.relative_to(ROOT)} imports {sorted(libs)}"


def test_the_rule_table_can_fail():
    """The checker sees a forbidden import (a guard against an ast walk that finds nothing)."""
    assert "autopilot" in _imports(ROOT / "harness" / "inproc.py")
    assert "geometry" in _imports(ROOT / "guidance" / "homing.py")
