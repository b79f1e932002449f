"""Read the samples of a stand run back: from its MCAP log (channel ``/bench/step``) or from its
journal (``journal.jsonl``). ``qrbp bench fit LOG`` refits from either."""

from __future__ import annotations

import json
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from bench.fitting.reduce import PointResult
from bench.journal import read_journal
from bench.runner import result_from_record
from flight.errors import LogFormatError

STEP_CHANNEL = "/bench/step"


def read_results(path: Path) -> tuple[list[PointResult], dict[str, str]]:
    """(samples, metadata) of a run log (.mcap) or journal (.jsonl)."""
    path = Path(path)
    if not path.is_file():
        raise LogFormatError(f"{path}: no such file")
    if path.suffix == ".jsonl":
        state = read_journal(path)
        results = [
            result_from_record(r["result"]) for r in state.completed.values() if r.get("result")
        ]
        meta = {"rig": str(state.header.get("rig", "")), "plan": str(state.header.get("plan", ""))}
        if isinstance(state.header.get("expected_samples"), dict):
            meta["expected_samples"] = json.dumps(state.header["expected_samples"])
        return results, meta
    return _read_mcap(path)


def _read_mcap(path: Path) -> tuple[list[PointResult], dict[str, str]]:
    records: list[dict] = []
    meta: dict[str, str] = {}
    try:
        with path.open("rb") as fh:
            reader = make_reader(fh)
            for _schema, _channel, message in reader.iter_messages(topics=[STEP_CHANNEL]):
                records.append(json.loads(message.data))
            for m in reader.iter_metadata():
                meta.update({f"{m.name}.{k}": v for k, v in m.metadata.items()})
    except (McapError, ValueError, OSError, KeyError, AssertionError, EOFError):
        records, meta = _read_linear(path)  # cut-off file: recover every complete chunk
    if not records:
        raise LogFormatError(f"{path}: no {STEP_CHANNEL} samples (not a qrbp bench run log?)")
    return [result_from_record(r) for r in records], meta


def _read_linear(path: Path) -> tuple[list[dict], dict[str, str]]:
    """The samples and the metadata (written first: a cut file keeps it) of every complete chunk."""
    from mcap.records import Channel, Message, Metadata

    ids: set[int] = set()
    out: list[dict] = []
    meta: dict[str, str] = {}
    with path.open("rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, Channel) and rec.topic == STEP_CHANNEL:
                    ids.add(rec.id)
                elif isinstance(rec, Message) and rec.channel_id in ids:
                    out.append(json.loads(rec.data))
                elif isinstance(rec, Metadata):
                    meta.update({f"{rec.name}.{k}": v for k, v in rec.metadata.items()})
        except (McapError, ValueError, EOFError, OSError, AssertionError):
            pass
    return out, meta
