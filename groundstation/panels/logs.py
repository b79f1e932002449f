"""Logs panel (placeholder until LOGS' log_library lands)."""

from __future__ import annotations

from groundstation.panels.common import ClientContext


class LogsPanel:
    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        ctx.client.gui.add_markdown("Log review: coming with the log library.")
