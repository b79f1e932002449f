"""What every panel of one browser shares: the client handle, the services, the action guard."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import viser

from flight.errors import QrbpError
from groundstation.services.notifications import Level, Notice
from groundstation.services.station import Station

LEVEL_COLORS: dict[Level, Any] = {
    Level.INFO: "blue",
    Level.SUCCESS: "green",
    Level.WARNING: "yellow",
    Level.ERROR: "red",
}


@dataclass
class ClientContext:
    """One browser: its viser handle and the station; ``act`` runs guarded actions for it."""

    client: viser.ClientHandle
    station: Station

    @property
    def client_id(self) -> int:
        return int(self.client.client_id)

    def act(self, action: str, fn: Callable[[], Any], needs_control: bool = True) -> bool:
        """Run ``fn`` for this browser; refusals and errors become a notification, never a crash.

        Returns True when the action ran without error.
        """
        try:
            if needs_control:
                self.station.session.require(self.client_id, action)
            fn()
        except QrbpError as err:
            # through the notification centre: this browser sees it, the history keeps it
            self.station.notices.error(f"{action}: refused", str(err), client_id=self.client_id)
            return False
        return True

    def on_click(
        self, action: str, fn: Callable[[], Any], needs_control: bool = True
    ) -> Callable[[Any], None]:
        """A viser click callback that runs :meth:`act` (viser's callbacks return None)."""

        def callback(_event: Any) -> None:
            self.act(action, fn, needs_control)

        return callback

    def notify(self, notice: Notice) -> None:
        self.client.add_notification(
            notice.title,
            notice.body,
            color=LEVEL_COLORS[notice.level],
            auto_close_seconds=10.0 if notice.level is Level.ERROR else 5.0,
        )


def fmt(value: float, spec: str = ".2f", unit: str = "") -> str:
    """A number for display, or an em dash when unknown (NaN)."""
    if value != value:  # NaN
        return "—"
    return f"{value:{spec}}{unit}"
