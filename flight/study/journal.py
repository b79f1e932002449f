"""The run journal: every completed step written durably (fsync'd JSON lines) so ``--resume``
continues an interrupted run. One format for the stand's plans (``bench.runner``), the fixtures'
gain sweeps and every study of :mod:`flight.study.executor` (Monte Carlo, uncertainty suite).

Line 1 is a header naming what runs (a stand plan's fingerprint and rig, or a study's kind and
parameters) and the total number of steps; every later line is one completed step
``{"type": "step", "index": i, "step": {...}, "result": {...}}``.
A line is written, flushed and fsync'd before the runner goes on, so after a crash or a kill the
journal holds every step that finished; a torn last line (killed mid-write) is ignored and cut off
when the journal is reopened for resuming.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flight.errors import ConfigError

JOURNAL_VERSION = 1


@dataclass
class JournalState:
    """What a journal on disk says: header and completed steps (index -> record)."""

    header: dict[str, Any]
    completed: dict[int, dict[str, Any]] = field(default_factory=dict)
    torn_bytes: int = 0
    params: dict[str, Any] = field(default_factory=dict)
    """The vehicle's parameter values before the first attempt (restored at the very end)."""

    @property
    def finished(self) -> bool:
        return bool(self.header.get("finished"))


def read_journal(path: Path) -> JournalState:
    """Parse a journal; a torn (incomplete or undecodable) last line is reported, not fatal."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(f"journal {path}: cannot read: {err}") from err
    *complete, fragment = data.split(b"\n")
    records: list[dict[str, Any]] = []
    for i, raw in enumerate(complete):
        if not raw.strip():
            continue
        try:
            records.append(json.loads(raw))
        except json.JSONDecodeError as err:
            raise ConfigError(f"journal {path}: line {i + 1} is corrupt: {err}") from err
    if not records or records[0].get("type") != "header":
        raise ConfigError(f"journal {path}: no header line (not a qrbp journal)")
    state = JournalState(records[0], torn_bytes=len(fragment))
    for rec in records[1:]:
        if rec.get("type") == "step":
            state.completed[int(rec["index"])] = rec
        elif rec.get("type") == "params" and not state.params:
            state.params = dict(rec.get("values", {}))
        elif rec.get("type") == "finished":
            state.header["finished"] = True
    return state


class Journal:
    """Append-only, fsync'd JSON-lines journal of one run."""

    def __init__(self, path: Path, fh: Any, state: JournalState) -> None:
        self.path = Path(path)
        self._fh = fh
        self.state = state

    @classmethod
    def create(cls, path: Path, header: dict[str, Any]) -> Journal:
        """Start a new journal (refuses to overwrite an existing one)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.exists():
            raise ConfigError(
                f"journal {path} already exists: use --resume to continue it or another --out"
            )
        head = {"type": "header", "version": JOURNAL_VERSION, **header}
        fh = path.open("ab")
        j = cls(path, fh, JournalState(head))
        j._append(head)
        return j

    @classmethod
    def resume(cls, path: Path, expect: dict[str, Any]) -> Journal:
        """Reopen ``path`` for appending after checking it belongs to the same plan and rig."""
        state = read_journal(path)
        for key, value in expect.items():
            if state.header.get(key) != value:
                raise ConfigError(
                    f"journal {path}: {key} is {state.header.get(key)!r}, this run has {value!r}; "
                    "resume needs the same rig, plan and grids"
                )
        if state.torn_bytes:
            with Path(path).open("r+b") as fh:
                fh.truncate(fh.seek(0, os.SEEK_END) - state.torn_bytes)
        return cls(path, Path(path).open("ab"), state)

    def _append(self, record: dict[str, Any]) -> None:
        self._fh.write(json.dumps(record, separators=(",", ":")).encode() + b"\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def step_done(self, index: int, step: dict[str, Any], result: dict[str, Any] | None) -> None:
        rec = {"type": "step", "index": index, "step": step, "result": result}
        self._append(rec)
        self.state.completed[index] = rec

    def original_params(self, values: dict[str, Any]) -> None:
        """Record the vehicle's parameters as found by the first attempt (kept over resumes)."""
        if not self.state.params:
            self._append({"type": "params", "values": values})
            self.state.params = dict(values)

    def event(self, text: str, **extra: Any) -> None:
        self._append({"type": "event", "text": text, **extra})

    def finish(self) -> None:
        self._append({"type": "finished"})
        self.state.header["finished"] = True

    def close(self) -> None:
        self._fh.close()


# ----- the journal of a study -----------------------------------------------------------------


def fingerprint(header: dict[str, Any]) -> str:
    """A short stable hash of a study's header (its kind and parameters)."""
    import hashlib

    text = json.dumps(header, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def default_journal_path(header: dict[str, Any]) -> Path:
    """Where a study's journal goes when no file is named: the user's cache folder
    (``$XDG_CACHE_HOME/qrbp/studies``, else ``.cache/qrbp/studies`` in the home folder), one
    file per study named by the header's fingerprint, so the same command with ``--resume``
    finds it."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    kind = str(header.get("kind", "study"))
    return Path(base) / "qrbp" / "studies" / f"{kind}-{fingerprint(header)}.jsonl"


def open_study_journal(path: Path | None, header: dict[str, Any], resume: bool) -> Journal:
    """The journal of a study: ``resume`` continues ``path`` (it must exist and have the same
    header), otherwise a new journal is started. Without ``path`` the journal lives at
    :func:`default_journal_path`, where a new study replaces an old journal of the same one."""
    named = path is not None
    path = Path(path) if path is not None else default_journal_path(header)
    if resume:
        if not path.is_file():
            raise ConfigError(
                f"--resume: no journal of this study at {path} (run it first without --resume, "
                "with the same options)"
            )
        return Journal.resume(path, header)
    if not named:
        path.unlink(missing_ok=True)
    return Journal.create(path, header)
