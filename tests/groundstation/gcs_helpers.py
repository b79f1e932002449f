"""Helpers shared by the ground-station tests (bounded polling)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest


def wait_until(
    predicate: Callable[[], Any],
    timeout_s: float = 10.0,
    what: str | Callable[[], str] = "condition",
) -> Any:
    """Poll ``predicate`` until truthy (bounded); returns its value or fails naming ``what``
    (a callable ``what`` is evaluated at the failure, to report the state then)."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(
                f"timed out after {timeout_s:g} s waiting for {what() if callable(what) else what}"
            )
        time.sleep(0.05)


@contextmanager
def serving(station: Any, *, vehicle: bool = True) -> Iterator[Any]:
    """A real viser ground-station server on 127.0.0.1 (any free port) for ``station``, with its
    embedded simulated vehicle opened when ``vehicle``; both closed after."""
    from groundstation.panels.app import GcsServer

    if vehicle:
        station.open_vehicle()
    server = GcsServer(station, port=0)
    try:
        yield server
    finally:
        server.close()
        station.close()


def open_page(browser: Any, url: str, *, height: int = 800) -> Any:
    """A Chromium tab on the ground station, loaded (the E-STOP button drawn)."""
    page = browser.new_page(viewport={"width": 1280, "height": height})
    page.set_default_timeout(60_000)  # software WebGL on a busy 2-core machine is slow
    page.goto(url)
    page.get_by_role("button", name="EMERGENCY STOP").wait_for(timeout=90_000)
    return page


def take_control(page: Any) -> None:
    page.get_by_role("button", name="Take control").click()
    page.get_by_text("You hold control.").wait_for(timeout=10_000)


@contextmanager
def page_in_control(browser: Any, url: str, *, height: int = 800) -> Iterator[Any]:
    """:func:`open_page` holding control; the tab closed after."""
    page = open_page(browser, url, height=height)
    try:
        take_control(page)
        yield page
    finally:
        page.close()
