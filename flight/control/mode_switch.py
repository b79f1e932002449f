"""Quadcopter / biplane mode switch with hysteresis and a dwell time (Sec. 3.1, 3.4, 3.5.2).

The thesis switches by pitch angle; the laboratory's code switches at a single threshold with no
hysteresis and no dwell, which chatters when the pitch sits at the threshold and breaks the dwell
-time assumption of Sec. 3.4 (eq. 3.25ff). Decision (docs/thesis-decisions.md): the vehicle
enters biplane mode (sigma = 1) when pitch < ``to_biplane_below_rad`` and returns to quadcopter
mode (sigma = 2) when pitch > ``to_quad_above_rad`` (> the first); after any switch the mode is
held for at least ``dwell_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flight.control.gains import ModeSwitchGains

BIPLANE = 1
QUAD = 2


@dataclass(frozen=True)
class ModeState:
    """Active mode sigma (1 biplane, 2 quadcopter), time since the last switch, switch count."""

    mode: int = QUAD
    time_in_mode_s: float = 1e9
    switches: int = 0


def next_mode(
    gains: ModeSwitchGains,
    state: ModeState,
    pitch_rad: float,
    dt_s: float,
    speed_m_s: float = math.inf,
) -> ModeState:
    """Mode for this tick given the measured longitudinal pitch (hysteresis + dwell).

    Biplane mode is entered only at ``gains.to_biplane_min_speed_m_s`` of airspeed or more: after
    the back-transition a quadcopter slowing down at a low pitch (nose forward, braking done
    by the wings) would otherwise switch straight back to biplane mode.
    """
    elapsed = state.time_in_mode_s + dt_s
    if elapsed >= gains.dwell_s:
        fast = speed_m_s >= gains.to_biplane_min_speed_m_s
        if state.mode == QUAD and pitch_rad < gains.to_biplane_below_rad and fast:
            return ModeState(BIPLANE, 0.0, state.switches + 1)
        if state.mode == BIPLANE and pitch_rad > gains.to_quad_above_rad:
            return ModeState(QUAD, 0.0, state.switches + 1)
    return ModeState(state.mode, elapsed, state.switches)
