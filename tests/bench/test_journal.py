"""The journal: fsync'd JSON lines, torn last line tolerated and cut, resume checks identity."""

from __future__ import annotations

import pytest

from bench.journal import Journal, read_journal
from flight.errors import ConfigError

HEADER = {"rig": "sim-4cell", "plan": "thrust", "fingerprint": "abc", "steps": 3}


def test_roundtrip_and_refuse_overwrite(tmp_path) -> None:
    p = tmp_path / "j.jsonl"
    j = Journal.create(p, HEADER)
    j.original_params({"COM_DISARM_PRFLT": 10.0})
    j.step_done(0, {"type": "Mark"}, None)
    j.step_done(1, {"type": "Sample"}, {"mean": [1.0]})
    j.close()
    s = read_journal(p)
    assert s.header["fingerprint"] == "abc" and sorted(s.completed) == [0, 1]
    assert s.params == {"COM_DISARM_PRFLT": 10.0} and not s.finished
    with pytest.raises(ConfigError, match="already exists"):
        Journal.create(p, HEADER)


def test_torn_last_line_is_cut_on_resume(tmp_path) -> None:
    p = tmp_path / "j.jsonl"
    j = Journal.create(p, HEADER)
    j.step_done(0, {"type": "Mark"}, None)
    j.close()
    with p.open("ab") as fh:
        fh.write(b'{"type":"step","index":1,"st')  # killed mid-write
    s = read_journal(p)
    assert sorted(s.completed) == [0] and s.torn_bytes > 0
    j = Journal.resume(p, {"fingerprint": "abc"})
    j.step_done(1, {"type": "Settle"}, None)
    j.finish()
    j.close()
    s = read_journal(p)
    assert sorted(s.completed) == [0, 1] and s.finished and s.torn_bytes == 0


def test_resume_refuses_other_plan_and_corruption(tmp_path) -> None:
    p = tmp_path / "j.jsonl"
    Journal.create(p, HEADER).close()
    with pytest.raises(ConfigError, match="fingerprint"):
        Journal.resume(p, {"fingerprint": "other"})
    p.write_text(p.read_text() + "not json\n" + '{"type":"finished"}\n')
    with pytest.raises(ConfigError, match="line 2 is corrupt"):
        read_journal(p)
    (tmp_path / "e.jsonl").write_text('{"type":"step","index":0}\n')
    with pytest.raises(ConfigError, match="no header"):
        read_journal(tmp_path / "e.jsonl")
