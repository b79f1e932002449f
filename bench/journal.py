"""The run journal of the stand and the fixtures: :mod:`flight.study.journal` (one format for
every resumable run, the studies' too), under the name the bench has always imported."""

from __future__ import annotations

from flight.study.journal import JOURNAL_VERSION, Journal, JournalState, read_journal

__all__ = ["JOURNAL_VERSION", "Journal", "JournalState", "read_journal"]
