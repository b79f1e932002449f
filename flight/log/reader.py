"""``read_log(path)``: open any supported log, format detected from the content.

Detection looks at the first bytes, never at the extension: MCAP magic ``\\x89MCAP0\\r\\n``, ULog
magic ``ULog\\x01\\x12\\x35``, the laboratory's ``[time] [thread] [tag] [pid] [row] ,`` lines, or a
folder holding ``controller_log.log`` / ``mocap_log.log``.
"""

from __future__ import annotations

from pathlib import Path

from flight.errors import LogFormatError
from flight.log.acsl_reader import looks_like_acsl, read_acsl
from flight.log.mcap_reader import MCAP_MAGIC, read_mcap
from flight.log.table import LogTable
from flight.log.ulog_reader import ULOG_MAGIC, read_ulog


def detect_format(path: str | Path) -> str:
    """``"mcap"``, ``"ulog"`` or ``"acsl"``; LogFormatError for anything else."""
    path = Path(path)
    if path.is_dir():
        if (
            any(path.glob("controller_log.log"))
            or any(path.glob("*/controller_log.log"))
            or (path / "mocap_log.log").is_file()
        ):
            return "acsl"
        raise LogFormatError(f"{path}: folder holds no laboratory log (controller_log.log)")
    try:
        with path.open("rb") as fh:
            head = fh.read(256)
    except FileNotFoundError as err:
        raise LogFormatError(f"{path}: no such file") from err
    except OSError as err:
        raise LogFormatError(f"{path}: cannot read ({err.strerror})") from err
    if not head:
        raise LogFormatError(f"{path}: empty file; expected MCAP, PX4 ULog or a laboratory log")
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if looks_like_acsl(head):
        return "acsl"
    raise LogFormatError(
        f"{path}: unknown log format (first bytes {head[:8]!r}); expected MCAP, PX4 ULog or a "
        "laboratory log"
    )


def read_log(path: str | Path) -> LogTable:
    """Read a log of any supported format into a :class:`LogTable`.

    Raises
    ------
    LogFormatError
        Empty, unknown format, corrupted, or truncated beyond recovery; the message names the file.
    """
    kind = detect_format(path)
    if kind == "mcap":
        return read_mcap(path)
    if kind == "ulog":
        return read_ulog(path)
    return read_acsl(path)
