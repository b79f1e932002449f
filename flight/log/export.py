"""Every topic of a log (and its normalized state groups) written as CSV or Parquet tables."""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from functools import partial
from pathlib import Path
from typing import Any

from flight.errors import QrbpError

FORMATS = ("csv", "parquet")


def table_name(topic: str) -> str:
    """A file name for a topic: path separators and odd characters become ``__``."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "__", topic.strip("/")) or "topic"


def tables(log: Any) -> list[tuple[str, Callable[[], Any]]]:
    """(name, loader) of every topic and normalized group; loaders read lazily, one at a time."""
    out: list[tuple[str, Callable[[], Any]]] = [
        (table_name(t), partial(log.topics.__getitem__, t)) for t in log.topics
    ]
    out += [(f"normalized_{g}", partial(log.normalized, g)) for g in log.normalized_groups()]
    return out


def export_tables(
    log: Any,
    out_dir: Path,
    kind: str,
    wrap: Callable[[list[tuple[str, Callable[[], Any]]]], Iterable[Any]] = iter,
) -> int:
    """Write one ``kind`` file per table into ``out_dir`` (each atomically); returns how many.

    ``wrap`` wraps the list of tables (a progress bar, e.g. ``tqdm``).
    """
    if kind not in FORMATS:
        raise QrbpError(f"export format {kind!r}: expected one of {', '.join(FORMATS)}")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise QrbpError(f"{out_dir}: cannot create output folder ({err.strerror})") from err
    written = 0
    for name, get in wrap(tables(log)):
        frame = get()
        if frame is None:
            continue
        target = out_dir / f"{name}.{kind}"
        tmp = target.with_name(target.name + ".tmp")
        if kind == "csv":
            frame.to_csv(tmp, index_label="t_s")
        else:
            frame.rename(columns=str).to_parquet(tmp)
        tmp.replace(target)
        written += 1
    return written
