"""Helpers shared by the ground-station tests (bounded polling)."""

from __future__ import annotations

import time
from collections.abc import Callable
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
