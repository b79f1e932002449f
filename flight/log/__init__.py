"""Flight and bench logs: the MCAP recorder and readers for MCAP, PX4 ULog and the lab's logs.

``from flight.log import read_log`` stays cheap for the recorder's users: the readers (pandas,
pyarrow, pyulog) are imported only when ``read_log`` is called.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from flight.log.table import LogTable


def read_log(path: str | Path) -> LogTable:
    """Read MCAP, PX4 ULog or a laboratory log (format from the content); see flight.log.reader."""
    from flight.log.reader import read_log as _read_log

    return _read_log(path)


__all__ = ["read_log"]
