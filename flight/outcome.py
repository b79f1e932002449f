"""Did a run do what it was for? (pure) The one rule behind ``qrbp simulate``'s and ``qrbp fly``'s
"completed" (decisions in docs/thesis-decisions.md "Honest outcomes").

:func:`judge` returns why a run that flew to its end failed its purpose, or None: on the free stand
(a vehicle that may move) it must leave the ground when asked to climb and track within the
profile's position bound; when the trajectory commands the attitude, the attitude RMS must stay
within :data:`ATTITUDE_BOUND_DEG` on any stand.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

TRACKING_BOUND_M = {"hover": 1.0, "forward": 2.5, "transition": 6.0}
"""Largest per-axis position RMS (truth minus command) of a run that did what it was for, on the
free stand, per built-in profile. Decision (docs/thesis-decisions.md "Honest outcomes"): hover
1 m, its own height (the default controller: 0.014 m; the uncertainty scenarios' baseline drifts
up to 0.5 m sideways with a rotor at 75 % and still hovers); the forward step 1.5x the 1.71 m of the
6 m step's transient; the transition 1.5x the 4.41 m of the baseline's z. Any other trajectory:
:data:`TRACKING_BOUND_FRACTION` of its largest distance from the start, at least
:data:`TRACKING_BOUND_MIN_M`."""
TRACKING_BOUND_FRACTION = 0.4
TRACKING_BOUND_MIN_M = 0.5
ATTITUDE_BOUND_DEG = 10.0
"""Largest per-axis attitude RMS of a run whose trajectory commands the attitude (the stand
profiles; measured 2.5-3.3 deg for pendulum-sine on the pendulum, 41.6 deg on the free stand,
where the vehicle sits on the ground and cannot roll 60 deg)."""
CLIMB_ASKED_M = 0.2
CLIMB_REACHED_FRACTION = 0.5
"""On the free stand, a trajectory that climbs more than CLIMB_ASKED_M must reach at least this
fraction of its highest commanded altitude, or the run never left the ground."""


def tracking_bound_m(profile: str, pos_sp_ned_m: Array) -> float:
    """The position RMS bound of :data:`TRACKING_BOUND_M` for ``profile``'s commanded positions
    (relative to the start point)."""
    if profile in TRACKING_BOUND_M:
        return TRACKING_BOUND_M[profile]
    extent = float(np.max(np.linalg.norm(pos_sp_ned_m, axis=1), initial=0.0))
    return max(TRACKING_BOUND_MIN_M, TRACKING_BOUND_FRACTION * extent)


def judge(
    profile: str,
    stand: str,
    pos_ned_m: Array,
    pos_sp_ned_m: Array,
    attitude_rms_deg: Mapping[str, float] | None = None,
    climb_known: bool = True,
) -> str | None:
    """Why the run failed its purpose, or None. Positions (n, 3) NED relative to the start point;
    ``attitude_rms_deg`` per axis when the trajectory commands the attitude; ``climb_known``
    False when the positions are only the end of the run (the climb check is then skipped)."""
    if attitude_rms_deg:
        axis = max(attitude_rms_deg, key=lambda k: attitude_rms_deg[k])
        if attitude_rms_deg[axis] > ATTITUDE_BOUND_DEG:
            return (
                f"did not follow the commanded attitude: {axis} RMS {attitude_rms_deg[axis]:.1f} "
                f"deg exceeds the bound {ATTITUDE_BOUND_DEG:g} deg on the {stand} stand"
            )
    if stand != "free" or not len(pos_ned_m):
        return None  # a stand holds the position: only the attitude is flown
    asked = float(np.max(-pos_sp_ned_m[:, 2]))
    reached = float(np.max(-pos_ned_m[:, 2])) + 0.0  # no "-0.00"
    if climb_known and asked > CLIMB_ASKED_M and reached < CLIMB_REACHED_FRACTION * asked:
        return (
            f"never left the ground: reached {reached:.2f} m of the commanded {asked:.2f} m "
            f"(at least {CLIMB_REACHED_FRACTION * asked:.2f} m expected)"
        )
    err = pos_ned_m - pos_sp_ned_m
    rms = np.sqrt(np.mean(err**2, axis=0))
    i = int(np.argmax(rms))
    bound = tracking_bound_m(profile, pos_sp_ned_m)
    if rms[i] > bound:
        return f"tracked outside the bound: {'xyz'[i]} RMS {rms[i]:.3f} m exceeds {bound:.3g} m"
    return None
