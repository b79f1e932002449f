"""Link-specific errors (rooted at :class:`flight.errors.LinkError`)."""

from __future__ import annotations

from flight.errors import LinkError


class CommandDenied(LinkError):
    """The vehicle answered a command, parameter or mission request with a refusal.

    ``result`` is the MAV_RESULT / MAV_MISSION_RESULT number; the message includes the vehicle's
    STATUSTEXT reason when one arrived.
    """

    def __init__(self, message: str, result: int = -1) -> None:
        super().__init__(message)
        self.result = result
