"""Where a command's results go: checked before anything runs, never replaced unless asked.

Every output a command writes (a flight log, a run folder, a report, a plot, a calibration) goes
through one of these checks before the command connects, simulates or spins anything:

- :func:`check_file`: the name ends with one of the extensions the writer writes (``fly --out x.csv``
  is refused: the flight log is MCAP), the folder exists and is writable, the path is no folder
  and no device, and an existing file is refused unless ``overwrite`` (``--overwrite``).
- :func:`check_folder`: a run folder that holds an earlier result (one of the files the command
  writes there), or an export folder with anything in it, is refused unless ``overwrite`` (or
  the command continues it, ``--resume``); its nearest existing parent must be a writable folder
  (missing folders are created).
- :func:`time_named`: the default name of a log kept for every armed flight,
  ``logs/2026-12-21T201500Z-hover.mcap`` (:func:`logs_dir`), never an existing one.
- :func:`keep_previous`: versioning of files kept at a fixed name (a cell's calibration): the
  previous one is copied to ``history/NAME.YYYYmmddTHHMMSS.EXT`` beside it before the new one is
  written (``docs/outputs.md``).

Refusals are :class:`flight.errors.ConfigError` (one line naming the option and the path, exit 2).
"""

from __future__ import annotations

import os
import re
import shutil
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

from flight.errors import ConfigError

LOGS_ENV = "QRBP_LOG_DIR"
"""Environment variable naming the folder of the flight logs kept by default (default ``logs``)."""


def logs_dir() -> Path:
    """Folder of the flight logs kept by default: ``$QRBP_LOG_DIR``, else ``logs`` (relative to
    the working folder)."""
    return Path(os.environ.get(LOGS_ENV) or "logs")


HISTORY_DIR = "history"
"""Sub-folder of a versioned file's folder that keeps its previous versions."""
OVERWRITE_HINT = "give --overwrite to replace it, or another name"


def check_file(
    path: Path | str,
    *,
    option: str,
    what: str,
    suffixes: Sequence[str],
    overwrite: bool = False,
) -> Path:
    """Refuse an output file that cannot or must not be written (module docstring); returns it.

    ``suffixes``: the accepted extensions, lower case with the dot (``(".mcap",)``).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffixes and suffix not in suffixes:
        accepted = " or ".join(suffixes)
        got = f"'{path.suffix}'" if path.suffix else "no extension"
        raise ConfigError(f"{option} {path}: the {what} is written as {accepted}; got {got}")
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a folder; expected a {what} file name")
    if path.exists() or path.is_symlink():
        if not path.is_file():
            raise ConfigError(f"{option} {path}: not a regular file; expected a {what} file name")
        if not overwrite:
            raise ConfigError(f"{option} {path}: the {what} already exists; {OVERWRITE_HINT}")
    _check_writable_folder(path.parent, option, path, create=False)
    return path


def check_folder(
    path: Path | str,
    *,
    option: str,
    what: str,
    overwrite: bool = False,
    resume: bool = False,
    writes: Sequence[str] | None = None,
) -> Path:
    """Refuse an output folder that holds an earlier result (unless ``overwrite`` or
    ``resume``), is a file, or cannot be created; returns it (not created here).

    ``writes``: glob patterns of what the command writes into the folder; the folder is refused
    when one of them matches (other files in it are left alone and do not matter). Without it,
    a folder with anything in it is refused.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {path}: is a file; expected a folder for the {what}")
    if path.is_dir():
        if writes is None:
            earlier = next(iter(sorted(path.iterdir())), None)
        else:
            earlier = next((m for pattern in writes for m in sorted(path.glob(pattern))), None)
        if not (overwrite or resume) and earlier is not None:
            raise ConfigError(
                f"{option} {path}: the {what} already holds a result ({earlier.name}); "
                "give --overwrite to replace it, or another folder"
            )
        _check_writable_folder(path, option, path, create=False)
    else:
        _check_writable_folder(path.parent, option, path, create=True)
    return path


def check_not_existing(
    paths: Iterable[Path], *, what: str, overwrite: bool, elsewhere: str = "another name"
) -> None:
    """Refuse when any of ``paths`` (the fixed file names a command writes into a folder)
    exists and ``overwrite`` is off; ``elsewhere`` says how to write them somewhere else."""
    if overwrite:
        return
    for p in paths:
        if Path(p).exists():
            raise ConfigError(
                f"{p}: the {what} already exists; give --overwrite to replace it, or {elsewhere}"
            )


def _check_writable_folder(folder: Path, option: str, path: Path, *, create: bool) -> None:
    folder = folder if str(folder) else Path(".")
    if create:
        # missing folders are created: the nearest one that exists must be a writable folder
        probe = folder
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        if not probe.is_dir():
            raise ConfigError(f"{option} {path}: {probe} is not a folder")
        folder = probe
    elif not folder.is_dir():
        raise ConfigError(f"{option} {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: the folder {folder} is not writable")


_LABEL = re.compile(r"[^A-Za-z0-9_.-]+")


def time_named(
    folder: Path | str, label: str, suffix: str = ".mcap", now: float | None = None
) -> Path:
    """``folder/YYYY-mm-ddTHHMMSSZ-label.suffix`` (UTC), ``-2``, ``-3``... if taken."""
    stamp = time.strftime("%Y-%m-%dT%H%M%SZ", time.gmtime(now))
    safe = _LABEL.sub("_", label).strip("_.-") or "flight"
    folder = Path(folder)
    path = folder / f"{stamp}-{safe}{suffix}"
    n = 2
    while path.exists():
        path = folder / f"{stamp}-{safe}-{n}{suffix}"
        n += 1
    return path


def keep_previous(path: Path | str, now: float | None = None) -> Path | None:
    """Copy an existing ``path`` to ``history/STEM.YYYYmmddTHHMMSS.EXT`` beside it (the time it
    was last written, UTC) before it is replaced; returns the copy (None: nothing to keep)."""
    path = Path(path)
    if not path.is_file():
        return None
    mtime = path.stat().st_mtime if now is None else now
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(mtime))
    history = path.parent / HISTORY_DIR
    history.mkdir(parents=True, exist_ok=True)
    kept = history / f"{path.stem}.{stamp}{path.suffix}"
    n = 2
    while kept.exists():
        kept = history / f"{path.stem}.{stamp}-{n}{path.suffix}"
        n += 1
    tmp = kept.with_name(f".{kept.name}.tmp")
    shutil.copy2(path, tmp)
    os.replace(tmp, kept)
    return kept


def history_of(path: Path | str) -> list[Path]:
    """The kept previous versions of ``path``, oldest first."""
    path = Path(path)
    history = path.parent / HISTORY_DIR
    if not history.is_dir():
        return []
    return sorted(history.glob(f"{path.stem}.*{path.suffix}"), key=lambda p: p.name)
