"""The dependency rule of ARCHITECTURE.md: flight <- bench <- groundstation.

A package may import only packages to its left; ``qrbp`` (the CLI) sits above all three. The test
reads the imports of every module with ``ast``, so a lazy import inside a function counts too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["flight", "bench", "groundstation"]
# IO libraries that must not appear in pure modules (model, control, trajectory, fitting, plans).
IO_LIBS = {"pymavlink", "mavsdk", "can", "cantools", "mcap", "viser", "serial", "socket"}
PURE_DIRS = [
    "flight/model",
    "flight/control",
    "flight/trajectory",
    "flight/guidance",
    "bench/fitting",
    "bench/plans",
]


def imported_top_levels(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def forbidden_for(layer: str) -> set[str]:
    i = LAYERS.index(layer)
    return set(LAYERS[i + 1 :]) | {"qrbp"}


@pytest.mark.parametrize("layer", LAYERS)
def test_layer_imports_only_to_its_left(layer: str) -> None:
    offenders = []
    for path in sorted((ROOT / layer).rglob("*.py")):
        bad = imported_top_levels(path) & forbidden_for(layer)
        if bad:
            offenders.append(f"{path.relative_to(ROOT)} imports {sorted(bad)}")
    assert not offenders, "dependency rule broken:\n" + "\n".join(offenders)


@pytest.mark.parametrize("pure_dir", PURE_DIRS)
def test_pure_modules_do_no_io(pure_dir: str) -> None:
    offenders = []
    for path in sorted((ROOT / pure_dir).rglob("*.py")):
        bad = imported_top_levels(path) & IO_LIBS
        if bad:
            offenders.append(f"{path.relative_to(ROOT)} imports {sorted(bad)}")
    assert not offenders, "pure module does IO:\n" + "\n".join(offenders)


def test_rule_detects_a_violation(tmp_path: Path) -> None:
    bad = tmp_path / "m.py"
    bad.write_text("def f():\n    from groundstation.services import x\n")
    assert "groundstation" in imported_top_levels(bad) & forbidden_for("flight")
