"""Exception tree of qrbp.

Every user-facing error derives from :class:`QrbpError` and from the matching built-in, so callers
can catch either. The CLI prints ``str(err)`` as one line; messages must name the file, field or
value and say what was expected.
"""

from __future__ import annotations


class QrbpError(Exception):
    """Root of all qrbp errors that the CLI reports as one line without a traceback."""


class ConfigError(QrbpError, ValueError):
    """A hand-edited file (TOML, CSV, trajectory, ...) is missing a field or has a bad value."""


class CalibrationError(QrbpError, ValueError):
    """A calibration file is invalid, or a map is used outside its valid range."""


class LinkError(QrbpError, ConnectionError):
    """The vehicle link failed (cannot open, lost, refused)."""


class LinkTimeout(LinkError, TimeoutError):
    """No answer from the vehicle within the allowed time."""


class SafetyError(QrbpError, RuntimeError):
    """A safety limit or watchdog stopped a procedure or flight (outputs were made safe)."""


class LogFormatError(QrbpError, ValueError):
    """A log file is empty, truncated beyond recovery, corrupted or of an unknown format."""
