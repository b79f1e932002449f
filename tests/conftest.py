"""Shared test options and fixtures.

Hardware tests are opt-in: ``pytest --hardware-url udpin:0.0.0.0:14540`` runs the contract suites
against a real vehicle; without the option they are skipped (and only they are).
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--hardware-url",
        default=None,
        help="MAVLink URL of a real vehicle; enables tests marked 'hardware'",
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--hardware-url"):
        return
    skip = pytest.mark.skip(reason="hardware test: pass --hardware-url URL to run")
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The read-only ../shared folder (thesis, data)."""
    if not SHARED.is_dir():
        pytest.fail(f"shared data folder not found at {SHARED}")
    return SHARED
