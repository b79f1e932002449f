"""Run the independent MCAP checker (npm @mcap/core + @mcap/support under node)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

JS_DIR = Path(__file__).resolve().parents[1] / "js"


def ensure_node_modules() -> None:
    """``npm install`` in tests/js once if node_modules is missing (CI does it before pytest)."""
    if shutil.which("node") is None:
        pytest.fail("node is not installed; the MCAP acceptance tests need node 20 + npm")
    if not (JS_DIR / "node_modules" / "@mcap" / "core").is_dir():
        subprocess.run(
            ["npm", "install", "--no-audit", "--no-fund", "--silent"],
            cwd=JS_DIR,
            check=True,
            timeout=300,
        )


def node_check(path: Path) -> dict[str, Any]:
    """The checker's JSON report for ``path`` (``ok`` False on CRC or format errors)."""
    ensure_node_modules()
    proc = subprocess.run(
        ["node", str(JS_DIR / "check_mcap.js"), str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1, f"checker printed {proc.stdout!r} / {proc.stderr!r}"
    report = json.loads(lines[0])
    assert report["ok"] == (proc.returncode == 0)
    return report
