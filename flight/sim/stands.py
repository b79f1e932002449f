"""The stands the flight model knows: the one list every front end offers.

``qrbp sim --stand``, ``qrbp simulate --stand``, ``sim:?stand=``, ``qrbp bench fixture --stand``
and the ground station's stand drawings all take their names from :data:`STANDS` (or
:data:`FIXTURE_STANDS`, the attitude fixtures of Ch. 4.3). What each stand constrains is in
:class:`flight.sim.Simulator`'s docstring; the compiled kernel knows a stand by its code.
"""

from __future__ import annotations

from dataclasses import dataclass

from flight.errors import ConfigError
from flight.sim import _kernel as k


@dataclass(frozen=True)
class StandParams:
    """Joint of a stand: pivot (body FRD, m), viscous (N m s/rad) and Coulomb (N m) friction.

    ``pendulum``: steel stand of Ch. 4.3.3, tie-rod end 0.2 m below the centre of mass in hover
    (along -x body), light friction. ``pendulum-wood``: the first wooden stand, whose joint friction
    made the attitude gains about 4 times the flight gains; modelled as joint friction an order of
    magnitude above the steel stand's plus a Coulomb torque of 0.25 N m (a quarter of the roll
    authority), which a controller can only fight with much higher gains.
    """

    pivot_frd_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    viscous_nms: float = 0.0
    coulomb_nm: float = 0.0


@dataclass(frozen=True)
class Stand:
    """One stand: the kernel's constraint code, its joint, and whether it is an attitude fixture
    (Ch. 4.3: the gimbal configurations and the pendulums, ``qrbp bench fixture``)."""

    kernel_code: int
    joint: StandParams
    fixture: bool


STAND_TABLE: dict[str, Stand] = {
    "free": Stand(k.STAND_FREE, StandParams(), fixture=False),
    "thrust": Stand(k.STAND_CLAMPED, StandParams(), fixture=False),
    "gimbal-long": Stand(
        k.STAND_GIMBAL_LONG, StandParams(viscous_nms=0.002, coulomb_nm=0.002), fixture=True
    ),
    "gimbal-rollyaw": Stand(
        k.STAND_GIMBAL_ROLLYAW, StandParams(viscous_nms=0.002, coulomb_nm=0.002), fixture=True
    ),
    "pendulum": Stand(
        k.STAND_PENDULUM,
        StandParams((-0.2, 0.0, 0.0), viscous_nms=0.003, coulomb_nm=0.005),
        fixture=True,
    ),
    "pendulum-wood": Stand(
        k.STAND_PENDULUM,
        StandParams((-0.2, 0.0, 0.0), viscous_nms=0.08, coulomb_nm=0.25),
        fixture=True,
    ),
}

STANDS: tuple[str, ...] = tuple(STAND_TABLE)
"""Every stand name, ``free`` (no stand: free flight) first."""

FIXTURE_STANDS: tuple[str, ...] = tuple(name for name, s in STAND_TABLE.items() if s.fixture)
"""The attitude fixtures of Ch. 4.3 (what ``qrbp bench fixture`` runs on)."""

STAND_JOINTS: dict[str, StandParams] = {name: s.joint for name, s in STAND_TABLE.items()}


def stand_code(stand: str) -> int:
    """The kernel's code of ``stand`` (raises :class:`ConfigError` for an unknown name)."""
    if stand not in STAND_TABLE:
        raise ConfigError(f"stand {stand!r}: expected one of {', '.join(STANDS)}")
    return STAND_TABLE[stand].kernel_code
