"""Errors of the ground station services (rooted at :class:`flight.errors.QrbpError`)."""

from __future__ import annotations

from flight.errors import QrbpError


class NotInControl(QrbpError, PermissionError):
    """A browser that only watches tried to act; the message says who holds control."""


class ControlBusy(QrbpError, PermissionError):
    """Control is held by another browser, which must release it first."""


class ActionRefused(QrbpError, RuntimeError):
    """An action is not possible in the current state (not connected, nothing selected, ...)."""
