"""Shared test options and fixtures.

Browser tests share one session-wide headless Chromium (``browser``): Playwright's sync API
allows one instance per thread, so a second ``sync_playwright()`` in another test would fail
while the shared one is open.

Hardware tests are opt-in: ``pytest --hardware-url udpin:0.0.0.0:14540`` runs the contract suites
against a real vehicle; without the option they are skipped (and only they are).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

DATA = Path(__file__).resolve().parent / "data"


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--hardware-url",
        default=None,
        help="MAVLink URL of a real vehicle; enables tests marked 'hardware'",
    )


def pytest_configure(config: pytest.Config) -> None:
    # flights armed without --out are logged by default (flight.outputs.logs_dir): into a
    # temporary folder during the tests (subprocesses inherit it), never the working folder
    if not os.environ.get("QRBP_LOG_DIR"):
        import tempfile

        os.environ["QRBP_LOG_DIR"] = tempfile.mkdtemp(prefix="qrbp-test-logs-")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--hardware-url"):
        return
    skip = pytest.mark.skip(reason="hardware test: pass --hardware-url URL to run")
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """tests/data: the real logs, trajectories and tables the tests read (docs/data-sources.md)."""
    return DATA


# Debian's Chromium driven by Playwright through ``executable_path``; never ``playwright
# install``. When it is missing the browser tests fail in CI (env CI set) and are skipped
# elsewhere.
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def require_chromium() -> None:
    if CHROMIUM.exists():
        return
    if os.environ.get("CI"):
        pytest.fail(
            f"{CHROMIUM} is missing: CI must install Debian's chromium for the browser tests"
        )
    pytest.skip(f"{CHROMIUM} not installed (browser tests run in CI)")


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    require_chromium()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()
